#!/usr/bin/env bash
# The tests: every crate's, with the Python environment the MuJoCo tests need (the `mujoco`
# and `numpy` packages for the simulator's MuJoCo physics, iceoryx2 and mcap for the Python
# client) made first in a venv outside the clone, reused by later runs.
#   tools/test.sh [cargo test arguments]
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${FFHAND_VENV:-$HOME/.cache/ffhand/venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check -r clients/python/requirements.txt \
  -r tools/requirements.txt
export FFHAND_PYTHON="$venv/bin/python"
cargo test --workspace "$@"
