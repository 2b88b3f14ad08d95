#!/usr/bin/env bash
# Quickstart: set up, start the embedded local stack (a Zenoh router, the gateway, the encoder, a
# learner and one sim worker per core, as separate processes), submit the bundled noisy demonstration
# as a learning job, wait for it, fetch the result, stop the stack.
#   PLACE_QUICKSTART_PORT  router port (default 7447)   PLACE_QUICKSTART_WORKERS  sim workers (default: cores)
#   PLACE_QUICKSTART_WEB_PORT  place-web's port (default 8750)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
mkdir -p out
port="${PLACE_QUICKSTART_PORT:-7447}"
workers="${PLACE_QUICKSTART_WORKERS:-$(nproc 2>/dev/null || echo 2)}"
export PLACE_ZENOH_CONNECT="tcp/127.0.0.1:${port}"

web="127.0.0.1:${PLACE_QUICKSTART_WEB_PORT:-8750}"
.venv/bin/placectl up --workers "$workers" --listen "$PLACE_ZENOH_CONNECT" --web-listen "$web" --db out/jobs.sqlite3 >out/up.txt 2>out/up.log &
up_pid=$!
stop_stack() { kill -TERM "$up_pid" 2>/dev/null || true; wait "$up_pid" 2>/dev/null || true; }
trap stop_stack EXIT
for _ in $(seq 1 120); do
  grep -q "placectl up: ready" out/up.log && break
  kill -0 "$up_pid" 2>/dev/null || { cat out/up.log >&2; exit 4; }
  sleep 0.5
done
grep -q "placectl up: ready" out/up.log || { echo "quickstart: the local stack did not come up (out/up.log)" >&2; exit 4; }
cat out/up.txt >&2
echo "quickstart: the dashboard and web API (place-web) at http://$web/ while the stack runs" >&2

set +e
.venv/bin/placectl submit placectl/examples/demo_noisy.csv --wait --json >out/job.json
rc=$?
set -e
job=$(.venv/bin/python -c 'import json,sys; print(json.load(open("out/job.json"))["job_id"])')
.venv/bin/placectl result "$job" --out out/result
if [ "$rc" -eq 0 ]; then  # placed: the program for the robot (docs/export.md)
  .venv/bin/placectl export "$job" --format urscript -o out/result/placement.script
  .venv/bin/placectl export "$job" --format joints-csv -o out/result/joints.csv
fi
cat out/job.json
echo "job $job: outputs in out/result (learned DMPs, history, trajectories.png, cost.png, placement.script for the UR controller, joints.csv); stack logs in .placectl/run" >&2
exit "$rc"
