#!/usr/bin/env bash
# Quickstart: set up, then run the main job on the bundled example demonstration:
# encode it into DMPs and execute them in the MuJoCo simulation of the UR5 and the jig.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
mkdir -p out
.venv/bin/placectl encode placectl/examples/demo_clean.csv --plot out/encode.png --out out/encoding.json
.venv/bin/placectl simulate placectl/examples/demo_clean.csv --render out/placed.png
echo "wrote out/encode.png (demonstration vs DMPs), out/encoding.json and out/placed.png (the final state)" >&2
