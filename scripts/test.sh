#!/usr/bin/env bash
# Set up (with test extras) and run the whole test suite. Extra arguments go to pytest.
# pytest's own exit codes pass through: 5 (no tests collected) fails like any other non-zero code.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh test
export MPLBACKEND=Agg
set +e
.venv/bin/python -m pytest "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "test.sh: pytest collected no tests (exit 5): failing" >&2
fi
exit "$rc"
