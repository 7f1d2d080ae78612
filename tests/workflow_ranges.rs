//! Numbers out of range in a workflow: each gives its exact message (exit
//! code 2 through the binary, see cli_errors.rs), including the upper
//! bounds that keep a few zeros too many from exhausting memory or threads.

#[path = "common/workflow.rs"]
mod common;
use common::*;

#[test]
fn other_ranges() {
    jail(|j| {
        let cases = [
            (
                "lqr.samples=1",
                "w.toml: lqr.samples (from --set lqr.samples=1): invalid value: expected an integer >= 2, found 1; set lqr.samples to 2 or more",
            ),
            (
                "lqr.prior_ratio=1.5",
                "w.toml: lqr.prior_ratio (from --set lqr.prior_ratio=1.5): invalid value: expected a number in 0..=1, found 1.5; set lqr.prior_ratio to the share of row 0's rollouts that replay the LLM's actions exactly, from 0 to 1",
            ),
            (
                "cost.alpha=0",
                "w.toml: cost.alpha (from --set cost.alpha=0): invalid value: expected a number > 0, found 0; set cost.alpha to a positive number",
            ),
            (
                "task.horizon=0",
                "w.toml: task.horizon (from --set task.horizon=0): invalid value: expected an integer >= 1, found 0; set task.horizon to 1 or more",
            ),
            (
                "lqr.init_var=-0.1",
                "w.toml: lqr.init_var (from --set lqr.init_var=-0.1): invalid value: expected a number > 0, found -0.1; set lqr.init_var to a positive number",
            ),
            // A few zeros too many would exhaust memory or threads.
            (
                "task.horizon=1000000000000",
                "w.toml: task.horizon (from --set task.horizon=1000000000000): invalid value: expected an integer from 1 to 10000, found 1000000000000; set task.horizon to 10000 or less",
            ),
            (
                "lqr.samples=1000000000",
                "w.toml: lqr.samples (from --set lqr.samples=1000000000): invalid value: expected an integer from 2 to 10000, found 1000000000; set lqr.samples to 10000 or less",
            ),
            (
                "run.threads=100000",
                "w.toml: run.threads (from --set run.threads=100000): invalid value: expected an integer from 0 (every core) to 1024, found 100000; set run.threads to 0 to use every core, or to a number of threads",
            ),
        ];
        for (set, message) in cases {
            assert_eq!(error_with(j, LGC, &sets(&[set]), &button_scene()), message);
        }
    });
}
