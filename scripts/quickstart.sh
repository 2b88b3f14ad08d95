#!/usr/bin/env bash
# Quickstart: set up, then run the main job on the bundled example demonstration.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
mkdir -p out
.venv/bin/placectl encode placectl/examples/demo_clean.csv --plot out/encode.png --out out/encoding.json
echo "wrote out/encode.png (demonstration vs DMPs) and out/encoding.json" >&2
