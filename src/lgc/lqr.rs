//! The forward pass (joint state-action moments), the Laplace cost estimate,
//! the KL between controllers, the KL-penalised LQR backward pass and the
//! bracketed geometric η search (docs/lgc.md §c, §d).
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

/// The backward recursion of docs/lgc.md §d.2 on per-step costs supplied by `step_cost`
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
#[serde(default, deny_unknown_fields)]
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

/// The KL-penalised backward pass at η (docs/lgc.md §d.1–d.2): per step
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

/// Dual descent on η (docs/lgc.md §d.3): from `eta`, with a bracket
/// [min_eta, max_eta] reset on every call, run the backward pass, measure the
/// KL under the new controller's own state distribution, and move η by a
/// geometric bisection capped at one decade per step until |KL − ε| < 0.1 ε.
/// Returns the last controller with the η that produced it (GPS returns the
/// already-updated η when the loop ends unconverged; the difference only shows then).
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lgc::testing::stream;
    use nalgebra::{Matrix2, Matrix2x3, Matrix3, Matrix3x2};

    const NX: usize = 3;
    const NU: usize = 2;
    const T: usize = 8;

    type LinearProblem = (
        Vec<Matrix3<f64>>,
        Vec<Matrix3x2<f64>>,
        Matrix3<f64>,
        Matrix2<f64>,
    );

    /// Random time-varying A_t, B_t, with cost ½xᵀQx + ½uᵀRu.
    fn linear_problem(seed: u64) -> LinearProblem {
        let mut r = stream(seed);
        let a = (0..T)
            .map(|_| Matrix3::from_fn(|i, j| f64::from(u8::from(i == j)) + 0.3 * r()))
            .collect();
        let b = (0..T).map(|_| Matrix3x2::from_fn(|_, _| r())).collect();
        let l = Matrix3::from_fn(|_, _| r());
        (
            a,
            b,
            l * l.transpose() + Matrix3::identity(),
            Matrix2::new(0.5, 0.1, 0.1, 0.8),
        )
    }

    fn as_lgc(
        a: &[Matrix3<f64>],
        b: &[Matrix3x2<f64>],
        q: &Matrix3<f64>,
        rr: &Matrix2<f64>,
    ) -> (LinearDynamics, QuadraticCostModel) {
        let mut fm = Vec::new();
        for t in 0..T {
            let mut f = DMatrix::zeros(NX, NX + NU);
            if t + 1 < T {
                f.view_mut((0, 0), (NX, NX)).copy_from(&a[t]);
                f.view_mut((0, NX), (NX, NU)).copy_from(&b[t]);
            }
            fm.push(f);
        }
        let dynamics = LinearDynamics {
            fm,
            fv: vec![DVector::zeros(NX); T],
            covar: vec![DMatrix::zeros(NX, NX); T],
        };
        let mut cm = DMatrix::zeros(NX + NU, NX + NU);
        cm.view_mut((0, 0), (NX, NX)).copy_from(q);
        cm.view_mut((NX, NX), (NU, NU)).copy_from(rr);
        let cost = QuadraticCostModel {
            cc: vec![0.0; T],
            c: vec![DVector::zeros(NX + NU); T],
            cm: vec![cm; T],
        };
        (dynamics, cost)
    }

    #[test]
    fn backward_pass_equals_the_discrete_riccati_recursion() {
        let (a, b, q, rr) = linear_problem(1);
        let (dynamics, cost) = as_lgc(&a, &b, &q, &rr);
        let c = lqr_backward(&dynamics, &cost).unwrap();
        // Riccati: P_{T-1} = Q, K_{T-1} = 0; S = R + BᵀPB, K = −S⁻¹BᵀPA, P ← Q + AᵀPA + AᵀPB K.
        let mut p = q;
        assert!(c.gain[T - 1].abs().max() < 1e-14);
        for t in (0..T - 1).rev() {
            let s = rr + b[t].transpose() * p * b[t];
            let s_inv = s.try_inverse().unwrap();
            let k: Matrix2x3<f64> = -s_inv * b[t].transpose() * p * a[t];
            let k_lgc = Matrix2x3::from_fn(|i, j| c.gain[t][(i, j)]);
            let cov = Matrix2::from_fn(|i, j| c.covar[t][(i, j)]);
            assert!((k_lgc - k).abs().max() < 1e-10, "K at {t}");
            assert!((cov - s_inv).abs().max() < 1e-10, "Σ at {t}");
            assert!(c.bias[t].abs().max() < 1e-12);
            p = q + a[t].transpose() * p * a[t] + a[t].transpose() * p * b[t] * k;
            p = (p + p.transpose()) * 0.5;
        }
    }

    fn some_controller(seed: u64) -> LinearGaussianController {
        let mut r = stream(seed);
        LinearGaussianController::new(
            (0..T)
                .map(|_| DMatrix::from_fn(NU, NX, |_, _| r()))
                .collect(),
            (0..T).map(|_| DVector::from_fn(NU, |_, _| r())).collect(),
            (0..T)
                .map(|_| {
                    let l = DMatrix::from_fn(NU, NU, |_, _| r());
                    &l * l.transpose() + DMatrix::identity(NU, NU) * 0.5
                })
                .collect(),
        )
        .unwrap()
    }

    fn initial() -> InitialState {
        InitialState {
            mean: DVector::from_element(NX, 0.4),
            covar: DMatrix::identity(NX, NX) * 0.1,
        }
    }

    #[test]
    fn kl_between_identical_controllers_is_zero_and_positive_otherwise() {
        let (a, b, q, rr) = linear_problem(2);
        let (dynamics, _) = as_lgc(&a, &b, &q, &rr);
        let c = some_controller(3);
        let moments = forward_pass(&c, &dynamics, &initial());
        assert!(kl_divergence(&c, &c, &moments).abs() < 1e-12);
        let other = some_controller(4);
        assert!(kl_divergence(&other, &c, &moments) > 0.1);
    }

    #[test]
    fn kl_matches_the_gaussian_closed_form_in_one_dimension() {
        // x ~ N(m, v); π_new = N(a x + b, s), π_old = N(c x + d, r):
        // E_x KL = ½[ln(r/s) − 1 + s/r + ((d−b) + (c−a)m)²/r + (c−a)² v/r]
        let (a, b, s, c, d, r, m, v) = (0.7, -0.2, 0.3, -0.4, 0.5, 1.7, 0.9, 0.25);
        let ctrl = |k: f64, kv: f64, var: f64| {
            LinearGaussianController::new(
                vec![DMatrix::from_element(1, 1, k)],
                vec![DVector::from_element(1, kv)],
                vec![DMatrix::from_element(1, 1, var)],
            )
            .unwrap()
        };
        let dynamics = LinearDynamics {
            fm: vec![DMatrix::zeros(1, 2)],
            fv: vec![DVector::zeros(1)],
            covar: vec![DMatrix::zeros(1, 1)],
        };
        let init = InitialState {
            mean: DVector::from_element(1, m),
            covar: DMatrix::from_element(1, 1, v),
        };
        let new = ctrl(a, b, s);
        let moments = forward_pass(&new, &dynamics, &init);
        let kl = kl_divergence(&new, &ctrl(c, d, r), &moments);
        let dm: f64 = (d - b) + (c - a) * m;
        let expect = 0.5 * ((r / s).ln() - 1.0 + s / r + dm * dm / r + (c - a) * (c - a) * v / r);
        assert!((kl - expect).abs() < 1e-12, "{kl} vs {expect}");
    }

    #[test]
    fn non_pd_quu_raises_eta_and_recovers() {
        // No dynamics coupling and C_uu = −I: Q_uu = −I/η + P̄ with P̄ = I is PD only for η > 1.
        let dynamics = LinearDynamics {
            fm: vec![DMatrix::zeros(NX, NX + NU); T],
            fv: vec![DVector::zeros(NX); T],
            covar: vec![DMatrix::zeros(NX, NX); T],
        };
        let mut cm = DMatrix::identity(NX + NU, NX + NU);
        cm.view_mut((NX, NX), (NU, NU)).fill_diagonal(-1.0);
        let cost = QuadraticCostModel {
            cc: vec![0.0; T],
            c: vec![DVector::from_element(NX + NU, 0.3); T],
            cm: vec![cm; T],
        };
        let old = LinearGaussianController::new(
            vec![DMatrix::zeros(NU, NX); T],
            vec![DVector::zeros(NU); T],
            vec![DMatrix::identity(NU, NU); T],
        )
        .unwrap();
        let config = EtaSearchConfig::default();
        assert!(lqr_backward(&dynamics, &cost).is_err());
        let (c, eta, passes) = kl_backward(&dynamics, &cost, &old, 0.5, &config).unwrap();
        // Retries at 0.5 + 1e-4·2^j: the first above 1 is j = 13.
        assert!((eta - (0.5 + 1e-4 * 8192.0)).abs() < 1e-12, "eta {eta}");
        assert_eq!(passes, 15);
        assert!(c.covar.iter().all(|s| s.clone().cholesky().is_some()));
        // And the η search carries on from there to its KL target.
        let outcome = eta_search(&dynamics, &initial(), &cost, &old, 0.5, 1.0, &config).unwrap();
        assert!(outcome.eta > 1.0 && outcome.converged, "{outcome:?}");
        assert!((outcome.kl - 1.0).abs() < 0.1);
        // A cost that no η can fix ends with an error, not a panic.
        let tight = EtaSearchConfig {
            max_eta: 0.9,
            ..config
        };
        assert_eq!(
            kl_backward(&dynamics, &cost, &old, 0.5, &tight).unwrap_err(),
            LgcError::EtaLimit {
                eta: 0.5 + 1e-4 * 4096.0,
                limit: 0.9
            }
        );
    }

    #[test]
    fn large_eta_keeps_the_old_controller() {
        let (a, b, q, rr) = linear_problem(5);
        let (dynamics, cost) = as_lgc(&a, &b, &q, &rr);
        let old = some_controller(6);
        let (c, _, _) =
            kl_backward(&dynamics, &cost, &old, 1e12, &EtaSearchConfig::default()).unwrap();
        for t in 0..T {
            assert!((&c.gain[t] - &old.gain[t]).abs().max() < 1e-8);
            assert!((&c.bias[t] - &old.bias[t]).abs().max() < 1e-8);
            assert!((&c.covar[t] - &old.covar[t]).abs().max() < 1e-8);
        }
    }
}
