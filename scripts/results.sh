#!/usr/bin/env bash
# Regenerates the README's Results (docs/results/): the paper's Fig. 4 and
# Fig. 5 as sweeps with the scripted provider (no network), and Fig. 3 (LCCT
# on button-press, 20 steps) with the local LLM beside the scripted expert.
# The runs go to runs/results/ (RESULTS_RUNS to change it); a second start
# skips the runs already completed. About 2 minutes on 2 cores, plus about
# 2 for the 20 LLM calls of Fig. 3.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
cargo build --release
crto=target/release/crto
runs=${RESULTS_RUNS:-runs/results}
out=docs/results

"$crto" sweep workflows/experiments/fig4.toml --set llm.provider=scripted --jobs 2 --out "$runs/fig4"
"$crto" sweep workflows/experiments/fig5.toml --set llm.provider=scripted --jobs 2 --out "$runs/fig5"
"$crto" compare "$runs/fig4" --out "$out/fig4"
"$crto" compare "$runs/fig5" --by lqr.prior_ratio --out "$out/fig5"

# Fig. 3: the LLM alone for 20 steps (with the whole history, which fits
# the local model's 8k context), the local model and the scripted expert.
"$crto" sweep workflows/button-press-lcct.toml --set task.horizon=20 \
    --set llm.memory=all --set llm.provider=scripted --out "$runs/fig3-scripted"
bash scripts/llm-server.sh with "$crto" sweep workflows/button-press-lcct.toml \
    --set task.horizon=20 --set llm.memory=all --out "$runs/fig3-local"
"$crto" plot "$runs/fig3-scripted" "$runs/fig3-local" --out "$out/fig3"
