//! Golden tests against GPS's own numbers on the synthetic linear system
//! (`tests/data/gps-lqr`): dynamics fit under the dumped prior, initial
//! state, cost expansion, backward pass at the dumped η, and the η search.

#[path = "common/lgc.rs"]
mod common;

use common::*;
use crto::lgc::{
    EtaSearchConfig, GmmPrior, GmmPriorConfig, InitialState, LinearDynamics, NiwPrior,
    QuadraticCostModel, lqr,
};

const TOL: f64 = 1e-8;

fn dumped_priors() -> Vec<NiwPrior> {
    let mu0 = vectors("it0_prior_mu0");
    let phi = matrices("it0_prior_Phi");
    let m = vector("it0_prior_m");
    let n0 = vector("it0_prior_n0");
    assert_eq!((mu0.len(), phi.len()), (HORIZON - 1, HORIZON - 1));
    assert_eq!(phi[0].shape(), (2 * NX + NU, 2 * NX + NU));
    (0..HORIZON - 1)
        .map(|t| NiwPrior {
            mu0: mu0[t].clone(),
            phi: phi[t].clone(),
            m: m[t],
            n0: n0[t],
        })
        .collect()
}

fn golden_dynamics() -> LinearDynamics {
    LinearDynamics {
        fm: matrices("it0_Fm"),
        fv: vectors("it0_fv"),
        covar: matrices("it0_dyn_covar"),
    }
}

fn golden_cost_model() -> QuadraticCostModel {
    QuadraticCostModel {
        cc: vector("it0_cc").iter().copied().collect(),
        c: vectors("it0_cv"),
        cm: matrices("it0_Cm"),
    }
}

#[test]
fn dynamics_fit_under_the_dumped_prior_matches_gps() {
    let samples = golden_samples();
    let fitted = LinearDynamics::fit(&samples, Some(&dumped_priors()), 1e-6).unwrap();
    let golden = golden_dynamics();
    let (mut ef, mut efv, mut ew) = (0.0f64, 0.0f64, 0.0f64);
    for t in 0..HORIZON - 1 {
        ef = ef.max(rel_err(&fitted.fm[t], &golden.fm[t]));
        efv = efv.max(rel_err_v(&fitted.fv[t], &golden.fv[t]));
        ew = ew.max(rel_err(&fitted.covar[t], &golden.covar[t]));
    }
    println!("max relative error: F {ef:.2e}, f {efv:.2e}, W {ew:.2e}");
    assert!(
        ef < TOL && efv < TOL && ew < TOL,
        "F {ef:e}, f {efv:e}, W {ew:e}"
    );
    // Without the prior the fit is different: the test can tell them apart.
    let plain = LinearDynamics::fit(&samples, None, 1e-6).unwrap();
    assert!(rel_err(&plain.fm[10], &golden.fm[10]) > 1e-3);
}

#[test]
fn initial_state_matches_gps() {
    let samples = golden_samples();
    let mut prior = GmmPrior::new(GmmPriorConfig::default());
    prior.add_trajectories(samples.trajectories()).unwrap();
    let fitted = InitialState::fit(&samples, 1e-6, prior.initial_state().as_ref());
    let (em, es) = (
        rel_err_v(&fitted.mean, &vector("it0_x0mu")),
        rel_err(&fitted.covar, &matrix("it0_x0sigma")),
    );
    println!("max relative error: x0mu {em:.2e}, x0sigma {es:.2e}");
    assert!(em < TOL && es < TOL, "x0mu {em:e}, x0sigma {es:e}");
}

#[test]
fn cost_expansion_matches_gps() {
    let samples = golden_samples();
    let (model, _) = QuadraticCostModel::expand(&golden_cost(&vector("prob_x_tgt")), &samples);
    let golden = golden_cost_model();
    let (mut ecc, mut ec, mut ecm) = (0.0f64, 0.0f64, 0.0f64);
    for t in 0..HORIZON {
        ecc = ecc.max((model.cc[t] - golden.cc[t]).abs() / golden.cc[t].abs());
        ec = ec.max(rel_err_v(&model.c[t], &golden.c[t]));
        ecm = ecm.max(rel_err(&model.cm[t], &golden.cm[t]));
    }
    println!("max relative error: cc {ecc:.2e}, c {ec:.2e}, C {ecm:.2e}");
    assert!(ecc < TOL && ec < TOL && ecm < TOL);
}

#[test]
fn backward_pass_at_the_dumped_eta_matches_gps() {
    let eta = scalar("it0_new_eta");
    let (controller, used_eta, passes) = lqr::kl_backward(
        &golden_dynamics(),
        &golden_cost_model(),
        &initial_controller(),
        eta,
        &EtaSearchConfig::default(),
    )
    .unwrap();
    assert_eq!(
        (used_eta, passes),
        (eta, 1),
        "Q_uu must be PD at GPS's final eta"
    );
    let (gk, gkv, gs) = (
        matrices("it0_new_K"),
        vectors("it0_new_k"),
        matrices("it0_new_pol_covar"),
    );
    let (mut ek, mut ekv, mut es) = (0.0f64, 0.0f64, 0.0f64);
    for t in 0..HORIZON {
        ek = ek.max(rel_err(&controller.gain[t], &gk[t]));
        ekv = ekv.max(rel_err_v(&controller.bias[t], &gkv[t]));
        es = es.max(rel_err(&controller.covar[t], &gs[t]));
    }
    println!("eta {eta:.6e}; max relative error: K {ek:.2e}, k {ekv:.2e}, Σ {es:.2e}");
    assert!(
        ek < TOL && ekv < TOL && es < TOL,
        "K {ek:e}, k {ekv:e}, Σ {es:e}"
    );
}

#[test]
fn eta_search_reaches_the_kl_target() {
    let initial = InitialState {
        mean: vector("it0_x0mu"),
        covar: matrix("it0_x0sigma"),
    };
    let target = 0.2 * HORIZON as f64;
    let outcome = lqr::eta_search(
        &golden_dynamics(),
        &initial,
        &golden_cost_model(),
        &initial_controller(),
        1.0,
        target,
        &EtaSearchConfig::default(),
    )
    .unwrap();
    let golden_eta = scalar("it0_new_eta");
    println!(
        "eta search: KL {:.4} (target {target}), eta {:.6e} (GPS {golden_eta:.6e}), {} backward passes",
        outcome.kl, outcome.eta, outcome.backward_passes
    );
    assert!(outcome.converged);
    assert!(
        (outcome.kl - target).abs() < 0.1 * target,
        "KL {}",
        outcome.kl
    );
    assert!(
        (outcome.eta / golden_eta - 1.0).abs() < 1e-6,
        "eta {} vs {golden_eta}",
        outcome.eta
    );
}

#[test]
fn our_gmm_prior_gives_gps_dynamics_within_tolerance() {
    // GPS's GMM starts from numpy-random assignments, so only a tolerance can be
    // asked of our own GMM. Median over steps of the relative error, against
    // what plain regression (no prior) gives.
    let samples = golden_samples();
    let mut prior = GmmPrior::new(GmmPriorConfig::default());
    prior.add_trajectories(samples.trajectories()).unwrap();
    prior.update().unwrap();
    let priors = prior.eval(&samples).unwrap();
    // n0 = (N_pts − D − 2)/N_pts with N_pts = 5·199 = 995, as dumped.
    assert!((priors[0].n0 - vector("it0_prior_n0")[0]).abs() < 1e-12);
    let golden = golden_dynamics();
    let median_errors = |fitted: &LinearDynamics| {
        let mut ef: Vec<f64> = (0..HORIZON - 1)
            .map(|t| rel_err(&fitted.fm[t], &golden.fm[t]))
            .collect();
        let mut ew: Vec<f64> = (0..HORIZON - 1)
            .map(|t| rel_err(&fitted.covar[t], &golden.covar[t]))
            .collect();
        ef.sort_by(f64::total_cmp);
        ew.sort_by(f64::total_cmp);
        (ef[ef.len() / 2], ew[ew.len() / 2])
    };
    let (ef, ew) = median_errors(&LinearDynamics::fit(&samples, Some(&priors), 1e-6).unwrap());
    let (pf, pw) = median_errors(&LinearDynamics::fit(&samples, None, 1e-6).unwrap());
    println!(
        "median relative error vs GPS: own GMM prior F {ef:.2e}, W {ew:.2e}; no prior F {pf:.2e}, W {pw:.2e}"
    );
    assert!(ef < 0.05 && ew < 0.5, "F {ef:e}, W {ew:e}");
    assert!(pf > 10.0 * ef);
}
