#!/usr/bin/env bash
# The main job: builds crto and runs the scripted experts of the three tasks
# (10 seeded episodes each), printing one JSON line per episode.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
cargo build --release --quiet
./target/release/crto --version
./target/release/crto expert --task all --episodes 10 --seed 0
