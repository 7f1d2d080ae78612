//! End to end on the golden problem regenerated from its definition in
//! `tests/data/gps-lqr/PROVENANCE.md`: the same system and noise as GPS's run,
//! 10 LGC iterations, exact expected cost of each controller on the true system.

#[path = "common/lgc.rs"]
mod common;

use common::*;
use crto::lgc::{Lgc, LgcConfig};

const GPS_FINAL: f64 = 561.76;

#[test]
fn regenerated_problem_matches_the_dumped_arrays() {
    assert_eq!(splitmix_first(), 0xE220_A839_7B1D_CDAF);
    let p = problem();
    let a = matrices("prob_A");
    let b = matrices("prob_B");
    for t in 0..HORIZON {
        assert!(rel_err(&p.a[t], &a[t]) < 1e-14, "A_{t}");
        assert!(rel_err(&p.b[t], &b[t]) < 1e-14, "B_{t}");
    }
    assert!(rel_err_v(&p.c, &vector("prob_c")) < 1e-14);
    assert!(rel_err_v(&p.x0_mean, &vector("prob_x0_mean")) < 1e-14);
    assert!(rel_err_v(&p.target, &vector("prob_x_tgt")) < 1e-14);
    for itr in [0u64, 7, 10] {
        let nz = noise(itr);
        let eps = tensor(&format!("noise_eps_{itr:02}"));
        let w = tensor(&format!("noise_w_{itr:02}"));
        let x0 = vectors(&format!("noise_x0_{itr:02}"));
        for n in 0..N {
            assert!(rel_err_v(&nz.x0[n], &x0[n]) < 1e-14);
            for (a, b) in nz.eps[n].iter().zip(&eps[n]) {
                assert!(rel_err_v(a, b) < 1e-14);
            }
            for (a, b) in nz.w[n].iter().zip(&w[n]) {
                assert!(rel_err_v(a, b) < 1e-14);
            }
            assert_eq!((nz.eps[n].len(), nz.w[n].len()), (HORIZON, HORIZON - 1));
        }
    }
    // The regenerated iteration-0 rollouts are GPS's dumped samples.
    let samples = p.sample(&initial_controller(), &noise(0));
    let golden = golden_samples();
    for (a, b) in samples.trajectories().iter().zip(golden.trajectories()) {
        for t in 0..HORIZON {
            assert!(rel_err_v(&a.states[t], &b.states[t]) < 1e-10);
            assert!(rel_err_v(&a.actions[t], &b.actions[t]) < 1e-10);
        }
    }
}

#[test]
fn ten_iterations_reach_gps_cost() {
    let p = problem();
    let initial = initial_controller();
    let initial_cost = p.exact_cost(&initial);
    println!("iteration  0: exact expected cost {initial_cost:10.3} (GPS 5180.8)");
    assert!(
        (initial_cost - 5180.8).abs() < 0.1,
        "initial cost {initial_cost}"
    );
    let mut lgc = Lgc::new(LgcConfig::default(), initial, golden_cost(&p.target)).unwrap();
    let mut costs = Vec::new();
    for itr in 0..10u64 {
        let samples = p.sample(lgc.controller(), &noise(itr));
        let report = lgc.iterate(&samples).unwrap();
        let cost = p.exact_cost(lgc.controller());
        costs.push(cost);
        println!(
            "iteration {:2}: exact expected cost {cost:10.3}  (estimate {:9.3}, KL {:7.3}/{:7.3}, eta {:.3e}, step_mult {:.3}, {} passes, {} EM steps, {:.1} ms)",
            itr + 1,
            report.expected_cost,
            report.kl,
            report.kl_target,
            report.eta,
            report.step_mult,
            report.backward_passes,
            report.em_iterations,
            report.timings.total().as_secs_f64() * 1e3,
        );
        assert!(report.kl_converged || report.kl < report.kl_target);
    }
    let last = *costs.last().unwrap();
    println!(
        "final {last:.3} vs GPS {GPS_FINAL} ({:+.2} %)",
        100.0 * (last / GPS_FINAL - 1.0)
    );
    assert!(costs[0] < 0.3 * initial_cost, "first update {}", costs[0]);
    assert!(
        last <= 1.02 * GPS_FINAL,
        "final cost {last} is more than 2 % above GPS's {GPS_FINAL}"
    );
}
