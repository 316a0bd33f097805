#!/usr/bin/env bash
# The test command of the README: builds the node binaries the dataflow tests run, then runs
# every test of the workspace. Needs scripts/setup.sh to have run once.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
[ -f .env.sh ] || { echo "test.sh: .env.sh missing: run 'bash scripts/setup.sh' first" >&2; exit 1; }
# shellcheck disable=SC1091
. ./.env.sh
cargo build --workspace --bins
cargo test --workspace
