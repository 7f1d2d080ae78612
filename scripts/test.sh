#!/usr/bin/env bash
# The test suite: installs what the tests need (MuJoCo, the local LLM
# server, Meta-World's scene files), runs every test with the LLM server on 127.0.0.1:8080 (started
# for the run and stopped after, unless one already answers there).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
bash scripts/metaworld.sh >/dev/null
cargo fmt --all -- --check
bash scripts/llm-server.sh with cargo test --features failpoints
