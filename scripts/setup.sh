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
# The test extras drive a real browser (tests/test_web_browser.py): Debian's chromium, installed with apt-get
# when it is missing and this user may (root or passwordless sudo). Playwright is pointed at it: its own browser
# download is never used.
if [ "$extras" = "test" ] && ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" -eq 0 ]; then apt=(apt-get); elif sudo -n true 2>/dev/null; then apt=(sudo -n apt-get); else apt=(); fi
  if [ "${#apt[@]}" -gt 0 ] && command -v apt-get >/dev/null 2>&1; then
    if ! { "${apt[@]}" install -y -q chromium >.venv/apt-chromium.log 2>&1 \
        || { "${apt[@]}" update -q >>.venv/apt-chromium.log 2>&1 && "${apt[@]}" install -y -q chromium >>.venv/apt-chromium.log 2>&1; }; }; then
      tail -5 .venv/apt-chromium.log >&2
      echo "setup failed: apt-get could not install chromium for the browser test (log: .venv/apt-chromium.log)" >&2
      exit 1
    fi
  else
    echo "setup: chromium is missing and cannot be installed here (not root, no sudo, or no apt-get): install Debian's chromium; tests/test_web_browser.py fails without it" >&2
  fi
fi
