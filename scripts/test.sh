#!/usr/bin/env bash
# Set up (with test extras), lint, then run the whole test suite. Extra arguments go to pytest.
# Lint first: `ruff check .` and `ruff format --check .` (config in pyproject.toml); a finding fails the script
# before any test runs. pytest's own exit codes pass through: 5 (no tests collected) fails like any other non-zero code.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh test
if ! .venv/bin/ruff check .; then
  echo "test.sh: ruff check found lint violations (fix them, or run .venv/bin/ruff check --fix .): failing" >&2
  exit 1
fi
if ! .venv/bin/ruff format --check .; then
  echo "test.sh: files are not ruff-formatted (run .venv/bin/ruff format .): failing" >&2
  exit 1
fi
export MPLBACKEND=Agg
set +e
# Two processes, one test file each (pytest-xdist): the suite waits on real services more than it computes.
.venv/bin/python -m pytest -n "${PLACE_TEST_PROCESSES:-2}" --dist loadfile "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "test.sh: pytest collected no tests (exit 5): failing" >&2
fi
exit "$rc"
