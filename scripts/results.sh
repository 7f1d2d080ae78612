#!/usr/bin/env bash
# Regenerates the README's Results (docs/results/). Settings were chosen on
# the tuning seeds 1-5 (the ablation rows, run here again); everything
# else is reported on the evaluation seeds 101-110:
# - Fig. 4: LGC alone, CRTO with the local LLM (SmolLM2-135M), CRTO with
#   the feedback stand-in and with the oracle, LCCT with both, and CRTO with
#   the still control (zero actions);
# - Fig. 5: the prior-ratio sweep, and the LLM's transitions pinned in the
#   prior (lqr.llm_prior_weight);
# - Fig. 3: LCCT on button-press for 20 steps, the three providers;
# - Table I: panda-shelf, LGC and CRTO with the two stand-ins;
# - LGC on Meta-World's own scene files next to crto's scenes;
# - the README's films of CRTO's final controller (docs/media/).
# The runs go to runs/results/ (RESULTS_RUNS to change it); a second start
# skips the runs already completed. On 2 cores: about 25 minutes without
# the LLM, plus about 40 for CRTO's 600 local LLM calls.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
cargo build --release
crto="${CARGO_TARGET_DIR:-target}/release/crto"
runs=${RESULTS_RUNS:-runs/results}
out=docs/results

# No network: the oracle and the feedback provider.
"$crto" sweep workflows/experiments/fig4-providers.toml --jobs 2 --out "$runs/fig4-providers"
"$crto" sweep workflows/experiments/fig4-control.toml --jobs 2 --out "$runs/fig4-control"
"$crto" sweep workflows/experiments/fig5.toml --jobs 2 --out "$runs/fig5"
"$crto" sweep workflows/experiments/fig5-weight.toml --jobs 2 --out "$runs/fig5-weight"
for e in ablation ablation-lgc ablation-weight ablation-h60; do
  "$crto" sweep "workflows/experiments/$e.toml" --jobs 2 --out "$runs/$e"
done
# Table I (panda-shelf): the w_collision and init_around choices on the
# tuning seeds 1-3, then LGC, CRTO + feedback and CRTO + oracle on the
# evaluation seed 101.
"$crto" sweep workflows/experiments/table1-tuning.toml --jobs 2 --out "$runs/table1-tuning"
"$crto" sweep workflows/experiments/table1-crto-tuning.toml --jobs 2 --out "$runs/table1-crto-tuning"
"$crto" sweep workflows/experiments/table1.toml --jobs 2 --out "$runs/table1"
"$crto" compare "$runs/table1-tuning" --by cost.w_collision --out "$out/table1-tuning"
"$crto" compare "$runs/table1-crto-tuning" --by lqr.init_around --out "$out/table1-crto-tuning"
"$crto" compare "$runs/table1" --out "$out/table1"
# LGC on crto's scenes and on Meta-World 3.1.1's own files (custom tasks,
# evaluation seeds 101-110).
bash scripts/metaworld.sh >/dev/null
"$crto" sweep workflows/experiments/metaworld-scenes.toml --jobs 2 --out "$runs/metaworld-scenes"
"$crto" compare "$runs/metaworld-scenes" --out "$out/metaworld-scenes"
# LGC alone and CRTO with the local LLM server.
bash scripts/llm-server.sh with "$crto" sweep workflows/experiments/fig4.toml --out "$runs/fig4"

"$crto" compare "$runs/fig4" "$runs/fig4-providers" "$runs/fig4-control" --out "$out/fig4"
# The README's films: CRTO's final controller on each task (evaluation
# seed 101, the local LLM), re-simulated from its fig4 run and drawn by
# MuJoCo's renderer.
mkdir -p docs/media
for task in button-press drawer-close window-close; do
  dir=$(find "$runs/fig4/$task-crto" -mindepth 3 -maxdepth 3 -type d -name '*-s101' | sort | tail -1)
  "$crto" render "$dir" --size 320x240 --every 4 --fps 12 --out "docs/media/$task-crto.gif"
done
# Fig. 5 beside LGC alone on the same seeds (fig4's button-press runs).
"$crto" compare "$runs/fig5" "$runs/fig5-weight" "$runs/fig4/button-press-lgc" \
    --by lqr.prior_ratio --by lqr.llm_prior_weight --out "$out/fig5"
"$crto" compare "$runs/ablation" "$runs/ablation-lgc" "$runs/ablation-weight" "$runs/ablation-h60" \
    --by lqr.init_around --by lqr.prior_ratio --by lqr.llm_prior_weight --by llm.steps \
    --by llm.memory --out "$out/ablation"

# Fig. 3: the LLM alone for 20 steps (with the whole history, which fits
# the local model's 8k context): the local model, the feedback stand-in
# and the oracle.
for provider in oracle feedback; do
  "$crto" sweep workflows/button-press-lcct.toml --set task.horizon=20 \
      --set llm.memory=all --set llm.provider=$provider --out "$runs/fig3-$provider"
done
bash scripts/llm-server.sh with "$crto" sweep workflows/button-press-lcct.toml \
    --set task.horizon=20 --set llm.memory=all --out "$runs/fig3-local"
"$crto" plot "$runs/fig3-oracle" "$runs/fig3-feedback" "$runs/fig3-local" --out "$out/fig3"
