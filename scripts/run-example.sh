#!/usr/bin/env bash
# The main job on the bundled example data (no hardware): synthesise the example recording and
# videos if missing, run the record/replay dataflow and the file-sourced human collection
# dataflow (video files + an emulated AnySkin glove on a pty) with dora, and summarise both;
# then write a synthetic training dataset and train a small policy on it; last, the simulator's
# whole loop, small (rendered demos -> preprocess.yml's detector and tracker -> policies ->
# closed-loop trials through deploy-sim.yml's rendered cameras and tracker -> table).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
[ -f .env.sh ] || { echo "run-example.sh: .env.sh missing: run 'bash scripts/setup.sh' first" >&2; exit 1; }
# shellcheck disable=SC1091
. ./.env.sh
cargo build -q --workspace --bins
if [ ! -f examples/data/demo.mcap ] || [ ! -f examples/data/cam_1.avi ] || [ ! -f examples/data/cam_2.avi ]; then
    feelforce example-data --out examples/data/demo.mcap
fi
mkdir -p dataflows/out
dora run dataflows/record-replay.yml --stop-after 120s
feelforce inspect dataflows/out/replayed.mcap
rm -rf dataflows/out/human-files    # a session folder: episodes would be numbered on
dora run dataflows/collect-human-files.yml --stop-after 120s
feelforce inspect dataflows/out/human-files/demo_0000.mcap
# Policy: a synthetic LeRobot v3 dataset, a small FTF policy trained on it (ONNX export and
# training curves in examples/data/policy), then a real `ff-policy` node can load policy.onnx.
if [ ! -f examples/data/dataset/meta/info.json ]; then
    feelforce example-dataset --out examples/data/dataset
fi
rm -rf examples/data/policy
feelforce train examples/data/dataset --config examples/policy-small.yml --out examples/data/policy
# The simulator: feelforce demo, small (the full table: see README, Simulator)
rm -rf examples/data/sim-demo
feelforce demo --out examples/data/sim-demo --tasks bread,egg --demos 4 --steps 300 --trials 2
