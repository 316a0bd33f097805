#!/usr/bin/env bash
# The main job on the bundled example data (no hardware): synthesise the example recording if
# it is missing, run the record/replay dataflow over it with dora, and summarise the result.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
[ -f .env.sh ] || { echo "run-example.sh: .env.sh missing: run 'bash scripts/setup.sh' first" >&2; exit 1; }
# shellcheck disable=SC1091
. ./.env.sh
cargo build -q --workspace --bins
[ -f examples/data/demo.mcap ] || feelforce example-data --out examples/data/demo.mcap
dora run dataflows/record-replay.yml --stop-after 120s
feelforce inspect dataflows/out/replayed.mcap
