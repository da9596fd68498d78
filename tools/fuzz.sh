#!/usr/bin/env bash
# cargo-fuzz (libFuzzer) campaigns on the fuzz/ targets, each seeded with the shipped files:
#   tools/fuzz.sh [SECONDS]     # per target, default 30; CI runs 20
# Needs the nightly toolchain (rustup) and cargo-fuzz (installed here if missing). A crash
# stops the run and leaves its input under fuzz/artifacts/<target>/; the corpora are
# scratch directories, removed at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-30}"
target_dir="${CARGO_TARGET_DIR:-$PWD/target}/fuzz"
if ! cargo fuzz --version >/dev/null 2>&1; then
  cargo install --locked cargo-fuzz
fi
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
mkdir -p "$scratch"/{frames,urdf,object,sim_config}
cp config/hand.urdf "$scratch/urdf/"
cp config/ffsim.toml "$scratch/sim_config/"
# An object seed: the door mirror's TOML, a NUL, its mesh (renamed part.obj).
{ sed 's/^mesh = .*/mesh = "part.obj"/' config/objects/door_mirror.toml; printf '\0'; cat config/objects/door_mirror.obj; } > "$scratch/object/door_mirror"
head -c 1024 /dev/zero > "$scratch/frames/zeros"
for t in frames urdf object sim_config; do
  echo "== cargo fuzz run $t (${secs} s)"
  log="$scratch/$t.log"
  if ! cargo +nightly fuzz run --fuzz-dir fuzz --target-dir "$target_dir" "$t" "$scratch/$t" -- \
      -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 >"$log" 2>&1; then
    tail -n 60 "$log"
    echo "fuzz target $t failed (its input is under fuzz/artifacts/$t/)" >&2
    exit 1
  fi
  grep -E "^(#[0-9]+ +DONE|stat::number_of_executed_units|stat::peak_rss_mb)" "$log" || tail -n 5 "$log"
done
