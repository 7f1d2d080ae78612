#!/usr/bin/env bash
# The main job: builds crto, checks the shipped LGC workflow of button-press
# and runs it headless (10 iterations of 5 rollouts in MuJoCo), writing its
# run directory under runs/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
cargo build --release --quiet
./target/release/crto --version
./target/release/crto check workflows/button-press-lgc.toml
./target/release/crto run workflows/button-press-lgc.toml --headless "$@"
