#!/usr/bin/env bash
# Create .venv (if missing) and install placectl with the pinned versions of constraints.txt.
# Usage: scripts/setup.sh [extras]   e.g. scripts/setup.sh test
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-}"
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
spec="."
[ -n "$extras" ] && spec=".[${extras}]"
log=.venv/install.log
if ! .venv/bin/python -m pip install -q -c constraints.txt -e "$spec" >"$log" 2>&1; then
  tail -20 "$log" >&2
  echo "setup failed: pip could not install placectl (full log: $log)" >&2
  exit 1
fi
.venv/bin/python -c "import placectl, mujoco, pinocchio, zenoh" || { echo "setup failed: placectl or a dependency does not import" >&2; exit 1; }
