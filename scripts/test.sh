#!/usr/bin/env bash
# The test suite: installs what the tests need (MuJoCo, the local LLM
# server), starts the LLM server on 127.0.0.1:8080 for the tests that talk
# to a real model, runs every test, and stops the server again.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
cargo fmt --all -- --check
started=0
if ! bash scripts/llm-server.sh status >/dev/null 2>&1; then
  bash scripts/llm-server.sh start
  started=1
fi
stop_server() { [ "$started" = 1 ] && bash scripts/llm-server.sh stop; true; }
trap stop_server EXIT
cargo test
