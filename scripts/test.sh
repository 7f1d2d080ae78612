#!/usr/bin/env bash
# The test suite: installs what the tests need, then runs every test
# (unit, integration against real MuJoCo, golden vectors in ../shared).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
cargo fmt --all -- --check
cargo test
