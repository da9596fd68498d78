#!/usr/bin/env bash
# Installs ffd as the service config/ffd.service runs: the binary (every part, the hand and
# the simulator's defaults are built into it), /etc/ffhand/ffd.toml (kept if present),
# /etc/ffhand/objects (a site's own parts), /var/lib/ffhand (recordings), the unit, and the
# `ffhand` system user.
#
#   tools/install.sh                 as root: into /usr/local, /etc, /var; then
#                                    systemctl daemon-reload && systemctl enable --now ffd
#   tools/install.sh --root DIR      the same tree under DIR (a package, a check), no user
#   tools/install.sh --bin FILE      install this ffd binary instead of building one
set -euo pipefail
cd "$(dirname "$0")/.."

root=""
bin=""
while [ $# -gt 0 ]; do
  case "$1" in
    --root) root="${2:?--root needs a directory}"; shift 2 ;;
    --bin) bin="${2:?--bin needs a file}"; shift 2 ;;
    -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "tools/install.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done

if [ -z "$bin" ]; then
  # cargo install builds the release binary with the workspace's lock file.
  cargo install --locked --path crates/ffd --root "${root}/usr/local" --force
else
  install -D -m 0755 "$bin" "${root}/usr/local/bin/ffd"
fi
install -d -m 0755 "${root}/etc/ffhand" "${root}/etc/ffhand/objects"
if [ ! -e "${root}/etc/ffhand/ffd.toml" ]; then
  install -m 0644 config/ffd.toml "${root}/etc/ffhand/ffd.toml"
fi
install -d -m 0750 "${root}/var/lib/ffhand"
install -D -m 0644 config/ffd.service "${root}/etc/systemd/system/ffd.service"
if [ -z "$root" ]; then
  if ! id ffhand >/dev/null 2>&1; then
    useradd --system --no-create-home --shell /usr/sbin/nologin ffhand
  fi
  chown ffhand:ffhand /var/lib/ffhand
  echo "installed; now: systemctl daemon-reload && systemctl enable --now ffd"
else
  echo "installed under ${root}"
fi
