#!/usr/bin/env bash
# The test command of the README: builds the node binaries the dataflow tests run, then runs
# every test of the workspace, and ends with one summary line "N passed, N failed".
# Needs scripts/setup.sh to have run once.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
[ -f .env.sh ] || { echo "test.sh: .env.sh missing: run 'bash scripts/setup.sh' first" >&2; exit 1; }
# shellcheck disable=SC1091
. ./.env.sh
cargo build --workspace --bins
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
rc=0
cargo test --workspace --no-fail-fast 2>&1 | tee "$log" || rc=$?
passed=$(grep -Eo '^test result: .* ([0-9]+) passed' "$log" | grep -Eo '[0-9]+ passed' | awk '{s+=$1} END {print s+0}')
failed=$(grep -Eo '^test result: .* ([0-9]+) failed' "$log" | grep -Eo '[0-9]+ failed' | awk '{s+=$1} END {print s+0}')
echo
echo "tests: ${passed} passed, ${failed} failed"
exit "$rc"
