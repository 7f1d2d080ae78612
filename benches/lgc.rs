//! Time of one full LGC iteration on the golden problem (T 200, nx 20, nu 4,
//! N 5) with the GMM buffer full, split by part. Run: `cargo bench --bench lgc`;
//! `cargo bench --bench lgc -- --scaling` prints the scaling tables instead
//! (`lgc_scaling`, `docs/performance.md`).

#[path = "../tests/common/lgc.rs"]
mod common;
#[path = "lgc_scaling/mod.rs"]
mod scaling;

use std::time::{Duration, Instant};

use common::*;
use crto::lgc::{EtaSearchConfig, IterationTimings, Lgc, LgcConfig, lqr};
use crto::runner::checkpoint;

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() {
    if std::env::args().any(|a| a == "--scaling") {
        scaling::run();
        return;
    }
    let p = problem();
    let config = LgcConfig::default();
    let fill = config.gmm.max_samples.div_ceil(N) as u64;
    let mut lgc = Lgc::new(config, initial_controller(), golden_cost(&p.target)).unwrap();
    for itr in 0..fill {
        let samples = p.sample(lgc.controller(), &noise(itr));
        lgc.iterate(&samples).expect("warm-up iteration");
    }
    assert_eq!(lgc.prior().points(), 20 * (HORIZON - 1), "buffer full");
    let samples = p.sample(lgc.controller(), &noise(fill));
    let repeats = 7;
    let mut runs: Vec<(IterationTimings, usize, usize)> = (0..repeats)
        .map(|_| {
            let mut state = lgc.clone();
            let report = state.iterate(&samples).expect("timed iteration");
            (report.timings, report.em_iterations, report.backward_passes)
        })
        .collect();
    runs.sort_by_key(|r| r.0.total());
    let (t, em, passes) = runs[repeats / 2];
    println!(
        "lgc iteration (T {HORIZON}, nx {NX}, nu {NU}, N {N}, GMM buffer {} points), median of {repeats}:",
        lgc.prior().points()
    );
    println!("  total          {:8.2} ms", ms(t.total()));
    println!(
        "  gmm update     {:8.2} ms  ({em} EM steps, {:.2} ms each)",
        ms(t.gmm),
        ms(t.gmm) / em.max(1) as f64
    );
    println!(
        "  dynamics fit   {:8.2} ms  (per-step priors, regression, x0)",
        ms(t.dynamics)
    );
    println!(
        "  cost expansion {:8.2} ms  (with step adjustment)",
        ms(t.cost)
    );
    println!(
        "  eta search     {:8.2} ms  ({passes} backward passes, {:.2} ms per pass + forward)",
        ms(t.eta_search),
        ms(t.eta_search) / passes.max(1) as f64
    );

    // The pieces of one η-search round, on the model of the timed iteration.
    let mut state = lgc.clone();
    state.iterate(&samples).expect("iteration");
    let model = state.latest_model().expect("a fitted model");
    let old = lgc.controller();
    let reps = 50;
    let clock = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(
            lqr::kl_backward(
                &model.dynamics,
                &model.cost,
                old,
                1.0,
                &EtaSearchConfig::default(),
            )
            .expect("PD"),
        );
    }
    let backward = clock.elapsed() / reps;
    let clock = Instant::now();
    for _ in 0..reps {
        let moments = lqr::forward_pass(state.controller(), &model.dynamics, &model.initial_state);
        std::hint::black_box(lqr::kl_divergence(state.controller(), old, &moments));
    }
    let forward = clock.elapsed() / reps;
    println!(
        "  per η round: backward pass {:.3} ms, forward pass + KL {:.3} ms",
        ms(backward),
        ms(forward)
    );

    // The checkpoint of this state (`runner::checkpoint`): its size against
    // the JSON of earlier builds, and the time to write and to read it.
    let json = serde_json::to_vec(&state).expect("serialises");
    let clock = Instant::now();
    let bytes = checkpoint::encode(&state);
    let encode = clock.elapsed();
    let path = std::path::Path::new("iter-0000.ckpt");
    let mut reads: Vec<Duration> = (0..repeats)
        .map(|_| {
            let clock = Instant::now();
            let back: Lgc = checkpoint::decode(path, &bytes).expect("reads back");
            std::hint::black_box(back);
            clock.elapsed()
        })
        .collect();
    reads.sort();
    println!(
        "  checkpoint: {:.2} MB (JSON {:.2} MB, {:.1}x), written in {:.1} ms, read in {:.1} ms (median of {repeats})",
        bytes.len() as f64 / 1e6,
        json.len() as f64 / 1e6,
        json.len() as f64 / bytes.len() as f64,
        ms(encode),
        ms(reads[repeats / 2])
    );
}
