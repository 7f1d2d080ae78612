//! The forward pass (joint state-action moments), the Laplace cost estimate,
//! the KL between controllers, the KL-penalised LQR backward pass and the
//! bracketed geometric η search (GPS-SPEC §c, §d).
//!
//! Owns the numerics of one trajectory update; it does not fit dynamics or
//! costs and keeps no state between calls.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::controller::LinearGaussianController;
use super::cost::QuadraticCostModel;
use super::dynamics::{InitialState, LinearDynamics, add_scaled, symmetrised};
use super::error::LgcError;

/// Joint moments of y_t = [x_t; u_t] under a controller and dynamics.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMoments {
    /// μ_t, T × ny
    pub mean: Vec<DVector<f64>>,
    /// Σ_t, T × ny × ny
    pub covar: Vec<DMatrix<f64>>,
}

/// Propagates N(x0mu, x0sigma) through the controller and the dynamics:
/// `μ_t = [μx; K μx + k]`, `Σ_t = [[Σx, Σx Kᵀ], [K Σx, K Σx Kᵀ + Σπ]]`,
/// `μx' = F μ_t + f`, `Σx' = F Σ_t Fᵀ + W`.
/// Σx' is symmetrised each step (GPS does not) so that round-off cannot grow.
pub fn forward_pass(
    controller: &LinearGaussianController,
    dynamics: &LinearDynamics,
    initial: &InitialState,
) -> JointMoments {
    let (horizon, nx, nu) = (controller.horizon(), controller.nx(), controller.nu());
    let ny = nx + nu;
    let mut mean = Vec::with_capacity(horizon);
    let mut covar = Vec::with_capacity(horizon);
    let mut mx = initial.mean.clone();
    let mut sx = initial.covar.clone();
    let mut ks = DMatrix::zeros(nu, nx);
    let mut fs = DMatrix::zeros(nx, ny);
    for t in 0..horizon {
        let k = &controller.gain[t];
        let mut mu = DVector::zeros(ny);
        mu.rows_mut(0, nx).copy_from(&mx);
        let mu_u = &controller.bias[t] + k * &mx;
        mu.rows_mut(nx, nu).copy_from(&mu_u);
        ks.gemm(1.0, k, &sx, 0.0);
        let mut sigma = DMatrix::zeros(ny, ny);
        sigma.view_mut((0, 0), (nx, nx)).copy_from(&sx);
        sigma.view_mut((nx, 0), (nu, nx)).copy_from(&ks);
        sigma.view_mut((0, nx), (nx, nu)).copy_from(&ks.transpose());
        let uu = &ks * k.transpose() + &controller.covar[t];
        sigma.view_mut((nx, nx), (nu, nu)).copy_from(&uu);
        if t + 1 < horizon {
            let f = &dynamics.fm[t];
            mx = f * &mu + &dynamics.fv[t];
            fs.gemm(1.0, f, &sigma, 0.0);
            sx = symmetrised(&fs * f.transpose() + &dynamics.covar[t]);
        }
        mean.push(mu);
        covar.push(sigma);
    }
    JointMoments { mean, covar }
}

/// The Laplace cost estimate `Σ_t cc_t + ½ tr(C_t Σ_t) + ½ μ_tᵀ C_t μ_t + c_tᵀ μ_t`.
pub fn expected_cost(moments: &JointMoments, cost: &QuadraticCostModel) -> f64 {
    (0..cost.horizon())
        .map(|t| {
            let (mu, sigma, cm) = (&moments.mean[t], &moments.covar[t], &cost.cm[t]);
            cost.cc[t] + 0.5 * cm.dot(sigma) + 0.5 * mu.dot(&(cm * mu)) + cost.c[t].dot(mu)
        })
        .sum()
}

/// J(π | dynamics, x0, cost): forward pass then [`expected_cost`] (GPS's `estimate_cost`).
pub fn estimate_cost(
    controller: &LinearGaussianController,
    dynamics: &LinearDynamics,
    initial: &InitialState,
    cost: &QuadraticCostModel,
) -> f64 {
    expected_cost(&forward_pass(controller, dynamics, initial), cost)
}

fn log_det_from_upper(u: &DMatrix<f64>) -> f64 {
    2.0 * u.diagonal().iter().map(|d| d.ln()).sum::<f64>()
}

/// `Σ_t max(0, E_{x~N(μx_t, Σx_t)} KL(π_new(·|x) ‖ π_old(·|x)))`, with the state
/// moments taken from `moments` (the new controller's forward pass, GPS's
/// `traj_distr_kl`). Per step, with ΔK = K̄−K, Δk = k̄−k:
/// `½[log|Σ̄| − log|Σ| − nu + tr(P̄Σ) + (Δk+ΔKμx)ᵀP̄(Δk+ΔKμx) + tr(ΔKᵀP̄ΔK Σx)]`.
pub fn kl_divergence(
    new: &LinearGaussianController,
    old: &LinearGaussianController,
    moments: &JointMoments,
) -> f64 {
    let (nx, nu) = (new.nx(), new.nu());
    (0..new.horizon())
        .map(|t| {
            let mx = moments.mean[t].rows(0, nx);
            let sx = moments.covar[t].view((0, 0), (nx, nx));
            let p_old = &old.inv_covar[t];
            let dk_mat = &old.gain[t] - &new.gain[t];
            let dmean = &old.bias[t] - &new.bias[t] + &dk_mat * mx;
            let pdk = p_old * &dk_mat;
            let kl = 0.5
                * (log_det_from_upper(&old.chol_covar[t])
                    - log_det_from_upper(&new.chol_covar[t])
                    - nu as f64
                    + p_old.dot(&new.covar[t])
                    + dmean.dot(&(p_old * &dmean))
                    + (dk_mat.tr_mul(&pdk)).dot(&sx));
            kl.max(0.0)
        })
        .sum()
}

/// The KL penalty of the old controller in joint form:
/// `M̄_t = [[K̄ᵀP̄K̄, −K̄ᵀP̄], [−P̄K̄, P̄]]`, `m̄_t = [K̄ᵀP̄k̄; −P̄k̄]`.
struct KlPenalty {
    mm: Vec<DMatrix<f64>>,
    mv: Vec<DVector<f64>>,
}

impl KlPenalty {
    fn new(old: &LinearGaussianController) -> Self {
        let (nx, nu) = (old.nx(), old.nu());
        let ny = nx + nu;
        let mut mm = Vec::with_capacity(old.horizon());
        let mut mv = Vec::with_capacity(old.horizon());
        for t in 0..old.horizon() {
            let (k, kv, p) = (&old.gain[t], &old.bias[t], &old.inv_covar[t]);
            let pk = p * k;
            let mut m = DMatrix::zeros(ny, ny);
            m.view_mut((0, 0), (nx, nx)).copy_from(&k.tr_mul(&pk));
            m.view_mut((nx, 0), (nu, nx)).copy_from(&(-&pk));
            m.view_mut((0, nx), (nx, nu)).copy_from(&(-pk.transpose()));
            m.view_mut((nx, nx), (nu, nu)).copy_from(p);
            let pkv = p * kv;
            let mut v = DVector::zeros(ny);
            v.rows_mut(0, nx).copy_from(&k.tr_mul(&pkv));
            v.rows_mut(nx, nu).copy_from(&(-pkv));
            mm.push(m);
            mv.push(v);
        }
        Self { mm, mv }
    }
}

/// The backward recursion of GPS-SPEC §d.2 on per-step costs supplied by `step_cost`
/// (which writes C̃_t and c̃_t). Returns the first step whose Q_uu is not PD on failure.
fn backward_core(
    dynamics: &LinearDynamics,
    horizon: usize,
    mut step_cost: impl FnMut(usize, &mut DMatrix<f64>, &mut DVector<f64>),
) -> Result<LinearGaussianController, usize> {
    let (nx, nu) = (dynamics.nx(), dynamics.nu());
    let ny = nx + nu;
    let mut gain = vec![DMatrix::zeros(nu, nx); horizon];
    let mut bias = vec![DVector::zeros(nu); horizon];
    let mut covar = vec![DMatrix::zeros(nu, nu); horizon];
    let mut chol_covar = vec![DMatrix::zeros(nu, nu); horizon];
    let mut inv_covar = vec![DMatrix::zeros(nu, nu); horizon];
    let mut vm = DMatrix::<f64>::zeros(nx, nx);
    let mut vv = DVector::<f64>::zeros(nx);
    let mut qm = DMatrix::zeros(ny, ny);
    let mut qv = DVector::zeros(ny);
    let mut vf = DMatrix::zeros(nx, ny);
    let mut tmp = DVector::zeros(nx);
    for t in (0..horizon).rev() {
        step_cost(t, &mut qm, &mut qv);
        if t + 1 < horizon {
            let f = &dynamics.fm[t];
            vf.gemm(1.0, &vm, f, 0.0);
            qm.gemm_tr(1.0, f, &vf, 1.0);
            tmp.copy_from(&vv);
            tmp.gemv(1.0, &vm, &dynamics.fv[t], 1.0);
            qv.gemv_tr(1.0, f, &tmp, 1.0);
        }
        qm = symmetrised(std::mem::take(&mut qm));
        let quu = qm.view((nx, nx), (nu, nu)).into_owned();
        let qux = qm.view((nx, 0), (nu, nx)).into_owned();
        let chol = quu.clone().cholesky().ok_or(t)?;
        let sigma = chol.inverse();
        let upper = sigma.clone().cholesky().ok_or(t)?.l().transpose();
        let k = -chol.solve(&qux);
        let kv = -chol.solve(&qv.rows(nx, nu).into_owned());
        // V = Q_xx + Q_xu K, v = q_x + Q_xu k (the short form, valid at the optimum)
        let qxu = qm.view((0, nx), (nx, nu));
        vm.copy_from(&qm.view((0, 0), (nx, nx)));
        vm.gemm(1.0, &qxu, &k, 1.0);
        vm = symmetrised(std::mem::take(&mut vm));
        vv.copy_from(&qv.rows(0, nx));
        vv.gemv(1.0, &qxu, &kv, 1.0);
        gain[t] = k;
        bias[t] = kv;
        covar[t] = sigma;
        chol_covar[t] = upper;
        inv_covar[t] = quu;
    }
    Ok(LinearGaussianController {
        gain,
        bias,
        covar,
        chol_covar,
        inv_covar,
    })
}

/// Plain LQR on the quadratic cost model (no KL term): `Σ_t = Q_uu⁻¹`,
/// `K_t = −Q_uu⁻¹ Q_ux`, `k_t = −Q_uu⁻¹ q_u`. Used by `init_lqr` and as the
/// Riccati reference.
pub fn lqr_backward(
    dynamics: &LinearDynamics,
    cost: &QuadraticCostModel,
) -> Result<LinearGaussianController, LgcError> {
    backward_core(dynamics, cost.horizon(), |t, qm, qv| {
        qm.copy_from(&cost.cm[t]);
        qv.copy_from(&cost.c[t]);
    })
    .map_err(|step| LgcError::NotPositiveDefinite { what: "Q_uu", step })
}

/// Settings of the η search, GPS defaults (`traj_opt/config.py`, `traj_opt_utils.py`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EtaSearchConfig {
    /// lower end of the bracket (`min_eta`)
    pub min_eta: f64,
    /// upper end of the bracket, and the η at which a non-PD Q_uu is an error (`max_eta`)
    pub max_eta: f64,
    /// first η increment on a non-PD Q_uu, doubled on each retry (`del0`)
    pub del0: f64,
    /// at most this many backward-forward rounds (`DGD_MAX_ITER`)
    pub max_iterations: usize,
    /// converged when |KL − ε| < tolerance·ε
    pub tolerance: f64,
}

impl Default for EtaSearchConfig {
    fn default() -> Self {
        Self {
            min_eta: 1e-8,
            max_eta: 1e16,
            del0: 1e-4,
            max_iterations: 50,
            tolerance: 0.1,
        }
    }
}

/// The KL-penalised backward pass at η (GPS-SPEC §d.1–d.2): per step
/// `C̃ = C/η + M̄`, `c̃ = c/η + m̄` (max-entropy weight 0). On a non-PD Q_uu the whole
/// pass restarts at `η_in + δ` with δ = del0, 2·del0, 4·del0, … .
/// Returns the controller, the η actually used and the number of passes run.
pub fn kl_backward(
    dynamics: &LinearDynamics,
    cost: &QuadraticCostModel,
    old: &LinearGaussianController,
    eta: f64,
    config: &EtaSearchConfig,
) -> Result<(LinearGaussianController, f64, usize), LgcError> {
    kl_backward_with(dynamics, cost, &KlPenalty::new(old), eta, config)
}

fn kl_backward_with(
    dynamics: &LinearDynamics,
    cost: &QuadraticCostModel,
    penalty: &KlPenalty,
    eta_in: f64,
    config: &EtaSearchConfig,
) -> Result<(LinearGaussianController, f64, usize), LgcError> {
    let (mut eta, mut delta, mut passes) = (eta_in, config.del0, 0);
    loop {
        passes += 1;
        let inv_eta = 1.0 / eta;
        let result = backward_core(dynamics, cost.horizon(), |t, qm, qv| {
            qm.copy_from(&penalty.mm[t]);
            add_scaled(qm, inv_eta, &cost.cm[t]);
            qv.copy_from(&penalty.mv[t]);
            qv.axpy(inv_eta, &cost.c[t], 1.0);
        });
        match result {
            Ok(controller) => return Ok((controller, eta, passes)),
            Err(_) => {
                eta = eta_in + delta;
                delta *= 2.0;
                if eta >= config.max_eta {
                    return Err(LgcError::EtaLimit {
                        eta,
                        limit: config.max_eta,
                    });
                }
            }
        }
    }
}

/// The result of the η search.
#[derive(Debug, Clone, PartialEq)]
pub struct EtaSearchOutcome {
    pub controller: LinearGaussianController,
    /// the η that produced `controller`
    pub eta: f64,
    /// the achieved KL, summed over t
    pub kl: f64,
    /// the target ε
    pub target: f64,
    /// |KL − ε| < tolerance·ε
    pub converged: bool,
    /// backward passes run, retries for non-PD Q_uu included
    pub backward_passes: usize,
}

/// Dual descent on η (GPS-SPEC §d.3): from `eta`, with a bracket
/// [min_eta, max_eta] reset on every call, run the backward pass, measure the
/// KL under the new controller's own state distribution, and move η by a
/// geometric bisection capped at one decade per step until |KL − ε| < 0.1 ε.
pub fn eta_search(
    dynamics: &LinearDynamics,
    initial: &InitialState,
    cost: &QuadraticCostModel,
    old: &LinearGaussianController,
    eta: f64,
    target: f64,
    config: &EtaSearchConfig,
) -> Result<EtaSearchOutcome, LgcError> {
    let penalty = KlPenalty::new(old);
    let (mut lo, mut hi) = (config.min_eta, config.max_eta);
    let mut eta = eta;
    let mut total_passes = 0;
    let mut last = None;
    for _ in 0..config.max_iterations.max(1) {
        let (controller, used_eta, passes) =
            kl_backward_with(dynamics, cost, &penalty, eta, config)?;
        total_passes += passes;
        let moments = forward_pass(&controller, dynamics, initial);
        let kl = kl_divergence(&controller, old, &moments);
        let con = kl - target;
        let converged = con.abs() < config.tolerance * target;
        last = Some(EtaSearchOutcome {
            controller,
            eta: used_eta,
            kl,
            target,
            converged,
            backward_passes: total_passes,
        });
        if converged {
            break;
        }
        if con < 0.0 {
            hi = used_eta;
            eta = (lo * hi).sqrt().max(0.1 * hi);
        } else {
            lo = used_eta;
            eta = (lo * hi).sqrt().min(10.0 * lo);
        }
    }
    Ok(last.expect("max_iterations ≥ 1 runs at least one pass"))
}
