//! Costs ℓ_t(x, u) with value, gradient and Hessian, and their quadratic
//! expansion about the samples (docs/lgc.md §b).
//!
//! Owns the cost terms (action, state target, the paper's distance cost),
//! GPS's ramps, their sum, and the averaged model (cc, c, C) that the LQR
//! consumes. Knows nothing of where the states come from.
//!
//! Convention: no term carries GPS's ½. GPS's `CostAction(wu)` equals
//! [`ActionCost`] with `weights = wu/2`, and `CostState(wp, l1 = 0, l2 = 1)`
//! equals [`StateTargetCost`] with `weights = wp/2`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::error::LgcError;
pub use super::obstacle_cost::ObstacleCost;
use super::sample::Trajectory;

pub use super::cost_model::QuadraticCostModel;
use crate::types::choice;

/// ℓ_t and its derivatives at one (x_t, u_t); terms add into it.
#[derive(Debug, Clone, PartialEq)]
pub struct StepCost {
    /// ℓ_t
    pub l: f64,
    /// ∂ℓ/∂x, nx
    pub lx: DVector<f64>,
    /// ∂ℓ/∂u, nu
    pub lu: DVector<f64>,
    /// ∂²ℓ/∂x², nx × nx
    pub lxx: DMatrix<f64>,
    /// ∂²ℓ/∂u², nu × nu
    pub luu: DMatrix<f64>,
    /// ∂²ℓ/∂u∂x, nu × nx
    pub lux: DMatrix<f64>,
}

impl StepCost {
    pub fn zeros(nx: usize, nu: usize) -> Self {
        Self {
            l: 0.0,
            lx: DVector::zeros(nx),
            lu: DVector::zeros(nu),
            lxx: DMatrix::zeros(nx, nx),
            luu: DMatrix::zeros(nu, nu),
            lux: DMatrix::zeros(nu, nx),
        }
    }

    pub(super) fn clear(&mut self) {
        self.l = 0.0;
        self.lx.fill(0.0);
        self.lu.fill(0.0);
        self.lxx.fill(0.0);
        self.luu.fill(0.0);
        self.lux.fill(0.0);
    }
}

/// A per-step cost ℓ_t(x, u) with exact first and second derivatives.
pub trait Cost {
    /// Adds ℓ_t(x, u) and its derivatives at step `t` of a `horizon`-step trajectory into `out`.
    fn add_step(
        &self,
        t: usize,
        horizon: usize,
        x: &DVector<f64>,
        u: &DVector<f64>,
        out: &mut StepCost,
    );

    /// Evaluates every step of a trajectory (GPS's `cost.eval(sample)`).
    fn evaluate(&self, traj: &Trajectory) -> Vec<StepCost> {
        let horizon = traj.horizon();
        (0..horizon)
            .map(|t| {
                let mut out = StepCost::zeros(traj.nx(), traj.nu());
                self.add_step(t, horizon, &traj.states[t], &traj.actions[t], &mut out);
                out
            })
            .collect()
    }
}

choice! {
    /// Shape of GPS's ramp `r_t` (`cost_utils.get_ramp_multiplier`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum RampKind {
        /// r_t = 1
        #[default]
        Constant,
        /// r_t = (t+1)/T
        Linear,
        /// r_t = ((t+1)/T)²
        Quadratic,
        /// r_t = 1 at t = T-1, 0 elsewhere
        FinalOnly,
    }
}

/// The ramp r_t, with `r_{T-1} *= final_multiplier` (GPS's `wp_final_multiplier`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ramp {
    pub kind: RampKind,
    pub final_multiplier: f64,
}

impl Default for Ramp {
    fn default() -> Self {
        Self {
            kind: RampKind::Constant,
            final_multiplier: 1.0,
        }
    }
}

impl Ramp {
    /// r_t for step `t` of `horizon`.
    pub fn at(&self, t: usize, horizon: usize) -> f64 {
        let frac = (t + 1) as f64 / horizon as f64;
        let base = match self.kind {
            RampKind::Constant => 1.0,
            RampKind::Linear => frac,
            RampKind::Quadratic => frac * frac,
            RampKind::FinalOnly => f64::from(u8::from(t + 1 == horizon)),
        };
        if t + 1 == horizon {
            base * self.final_multiplier
        } else {
            base
        }
    }
}

/// ℓ = Σ_j w_j u_j² (no ramp, as GPS's `CostAction`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionCost {
    /// w, nu
    pub weights: DVector<f64>,
}

impl ActionCost {
    /// The same weight w_u on every action dimension: ℓ = w_u |u|².
    pub fn uniform(nu: usize, weight: f64) -> Self {
        Self {
            weights: DVector::from_element(nu, weight),
        }
    }
}

impl Cost for ActionCost {
    fn add_step(
        &self,
        _t: usize,
        _h: usize,
        _x: &DVector<f64>,
        u: &DVector<f64>,
        out: &mut StepCost,
    ) {
        for j in 0..u.len() {
            let w = self.weights[j];
            out.l += w * u[j] * u[j];
            out.lu[j] += 2.0 * w * u[j];
            out.luu[(j, j)] += 2.0 * w;
        }
    }
}

/// ℓ_t = r_t Σ_i w_i (x_i − x*_i)²: the quadratic state-target cost of the golden problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateTargetCost {
    /// w, nx
    pub weights: DVector<f64>,
    /// x*, nx
    pub target: DVector<f64>,
    pub ramp: Ramp,
}

impl Cost for StateTargetCost {
    fn add_step(
        &self,
        t: usize,
        h: usize,
        x: &DVector<f64>,
        _u: &DVector<f64>,
        out: &mut StepCost,
    ) {
        let r = self.ramp.at(t, h);
        for i in 0..x.len() {
            let w = r * self.weights[i];
            let d = x[i] - self.target[i];
            out.l += w * d * d;
            out.lx[i] += 2.0 * w * d;
            out.lxx[(i, i)] += 2.0 * w;
        }
    }
}

/// The paper's distance cost, eq. (11): ℓ_t = w r_t (l1 d² + l2 log(d² + α)),
/// with residual ρ = S x − target (D) and d² = |ρ|².
///
/// `S` (D × nx) selects parts of the state, e.g. `[0 … I₃ … −I₃]` for
/// hand minus object, or one row for a single axis. The Hessian is exact:
/// GPS's `evallogl2term` drops a factor 2 on the rank-one term \[Q\]; that is
/// fixed here (checked against finite differences in the tests).
///
/// Mapping to GPS's `evallogl2term` (½·l2_gps·d² + ½·l1_gps·log): l1 = l2_gps/2, l2 = l1_gps/2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistanceCost {
    /// S, D × nx
    pub selection: DMatrix<f64>,
    /// the constant target, D
    pub target: DVector<f64>,
    /// w
    pub weight: f64,
    /// l1: weight of d²
    pub l1: f64,
    /// l2: weight of log(d² + α)
    pub l2: f64,
    /// α > 0
    pub alpha: f64,
    pub ramp: Ramp,
    /// which Hessian to report (exact by default)
    #[serde(default)]
    pub curvature: Curvature,
}

choice! {
    /// The Hessian a [`DistanceCost`] reports.
    ///
    /// The log term is concave along the residual for d² > α, so the exact Hessian
    /// is indefinite in a band around the target (with GPS's mjc weights, for
    /// d between ~3 mm and 10 cm). The LQR copes (η rises until Q_uu is positive
    /// definite), but on a point mass that band made the iterates oscillate
    /// around the goal (tests/lgc_distance.rs). `NonNegative` clamps the radial
    /// curvature c1 − β d² at 0, a Gauss-Newton-like model that keeps ℓ's value and
    /// gradient exact. (GPS's dropped factor 2 happens to have the same effect:
    /// its radial curvature is 2·l2·α/(d²+α)² ≥ 0.)
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum Curvature {
        /// the exact second derivative
        #[default]
        Exact,
        /// the exact one with negative radial curvature clamped to 0 (positive semi-definite)
        NonNegative,
    }
}

impl Cost for DistanceCost {
    fn add_step(
        &self,
        t: usize,
        h: usize,
        x: &DVector<f64>,
        _u: &DVector<f64>,
        out: &mut StepCost,
    ) {
        let s = self.weight * self.ramp.at(t, h);
        if s == 0.0 {
            return;
        }
        let rho = &self.selection * x - &self.target;
        let d2 = rho.norm_squared();
        let inv = 1.0 / (d2 + self.alpha);
        out.l += s * (self.l1 * d2 + self.l2 * (d2 + self.alpha).ln());
        // g = Sᵀρ; ∂ℓ/∂x = s·c1·g, ∂²ℓ/∂x² = s·(c1·SᵀS − β·g gᵀ) with β = 4·l2/(d²+α)²
        let g = self.selection.tr_mul(&rho);
        let c1 = 2.0 * self.l1 + 2.0 * self.l2 * inv;
        let mut beta = 4.0 * self.l2 * inv * inv;
        if self.curvature == Curvature::NonNegative && d2 > 0.0 {
            // radial curvature c1 − β d² clamped at 0
            beta = beta.min(c1 / d2);
        }
        out.lx.axpy(s * c1, &g, 1.0);
        out.lxx
            .gemm_tr(s * c1, &self.selection, &self.selection, 1.0);
        out.lxx.ger(-s * beta, &g, &g, 1.0);
    }
}

/// One term of a cost sum; an enum so that the whole cost serialises.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CostTerm {
    Action(ActionCost),
    StateTarget(StateTargetCost),
    Distance(DistanceCost),
    Obstacle(ObstacleCost),
}

impl Cost for CostTerm {
    fn add_step(&self, t: usize, h: usize, x: &DVector<f64>, u: &DVector<f64>, out: &mut StepCost) {
        match self {
            CostTerm::Action(c) => c.add_step(t, h, x, u, out),
            CostTerm::StateTarget(c) => c.add_step(t, h, x, u, out),
            CostTerm::Distance(c) => c.add_step(t, h, x, u, out),
            CostTerm::Obstacle(c) => c.add_step(t, h, x, u, out),
        }
    }
}

/// ℓ = Σ terms (each term carries its own weight), GPS's `CostSum`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostSum {
    pub terms: Vec<CostTerm>,
}

impl CostSum {
    pub fn new(terms: Vec<CostTerm>) -> Self {
        Self { terms }
    }

    /// Checks every term's sizes against nx and nu.
    pub fn check_dims(&self, nx: usize, nu: usize) -> Result<(), LgcError> {
        let shape = |what, expected: String, got: String| {
            Err(LgcError::Shape {
                what,
                expected,
                got,
            })
        };
        for term in &self.terms {
            match term {
                CostTerm::Action(c) if c.weights.len() != nu => {
                    return shape(
                        "action cost weights",
                        nu.to_string(),
                        c.weights.len().to_string(),
                    );
                }
                CostTerm::StateTarget(c) if c.weights.len() != nx || c.target.len() != nx => {
                    return shape(
                        "state target cost",
                        format!("weights and target of {nx}"),
                        format!("{} and {}", c.weights.len(), c.target.len()),
                    );
                }
                CostTerm::Distance(c)
                    if c.selection.ncols() != nx || c.selection.nrows() != c.target.len() =>
                {
                    return shape(
                        "distance cost selection S (D × nx) and target (D)",
                        format!("D × {nx} and D"),
                        format!(
                            "{} × {} and {}",
                            c.selection.nrows(),
                            c.selection.ncols(),
                            c.target.len()
                        ),
                    );
                }
                CostTerm::Obstacle(c) if c.position + 3 > nx => {
                    return shape(
                        "obstacle cost position (3 coordinates)",
                        format!("an index <= {}", nx.saturating_sub(3)),
                        c.position.to_string(),
                    );
                }
                _ => {}
            }
        }
        Ok(())
    }
}

impl Cost for CostSum {
    fn add_step(&self, t: usize, h: usize, x: &DVector<f64>, u: &DVector<f64>, out: &mut StepCost) {
        for term in &self.terms {
            term.add_step(t, h, x, u, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(cost: &CostTerm, nx: usize, nu: usize) {
        let x = DVector::from_fn(nx, |i, _| 0.3 * (i as f64 + 1.0).sin());
        let u = DVector::from_fn(nu, |j, _| 0.7 * (j as f64 + 2.0).cos());
        let (t, h) = (4, 10);
        let eval = |x: &DVector<f64>, u: &DVector<f64>| {
            let mut s = StepCost::zeros(nx, nu);
            cost.add_step(t, h, x, u, &mut s);
            s
        };
        let base = eval(&x, &u);
        let eps = 1e-6;
        for i in 0..nx {
            let mut xp = x.clone();
            xp[i] += eps;
            let mut xm = x.clone();
            xm[i] -= eps;
            let (p, m) = (eval(&xp, &u), eval(&xm, &u));
            let g = (p.l - m.l) / (2.0 * eps);
            assert!(
                (g - base.lx[i]).abs() < 1e-6 * (1.0 + g.abs()),
                "lx[{i}] {g} vs {}",
                base.lx[i]
            );
            for k in 0..nx {
                let h = (p.lx[k] - m.lx[k]) / (2.0 * eps);
                assert!(
                    (h - base.lxx[(k, i)]).abs() < 1e-5 * (1.0 + h.abs()),
                    "lxx[{k},{i}] {h} vs {}",
                    base.lxx[(k, i)]
                );
            }
            for j in 0..nu {
                let h = (p.lu[j] - m.lu[j]) / (2.0 * eps);
                assert!((h - base.lux[(j, i)]).abs() < 1e-5 * (1.0 + h.abs()));
            }
        }
        for j in 0..nu {
            let mut up = u.clone();
            up[j] += eps;
            let mut um = u.clone();
            um[j] -= eps;
            let (p, m) = (eval(&x, &up), eval(&x, &um));
            let g = (p.l - m.l) / (2.0 * eps);
            assert!((g - base.lu[j]).abs() < 1e-6 * (1.0 + g.abs()));
            for k in 0..nu {
                let h = (p.lu[k] - m.lu[k]) / (2.0 * eps);
                assert!((h - base.luu[(k, j)]).abs() < 1e-5 * (1.0 + h.abs()));
            }
        }
    }

    fn hand_minus_object(nx: usize) -> DMatrix<f64> {
        let mut s = DMatrix::zeros(3, nx);
        for i in 0..3 {
            s[(i, 14 + i)] = 1.0;
            s[(i, 17 + i)] = -1.0;
        }
        s
    }

    #[test]
    fn distance_cost_derivatives_match_finite_differences() {
        // Small alpha makes the log term's curvature matter: GPS's missing factor 2 would fail here.
        let cost = CostTerm::Distance(DistanceCost {
            selection: hand_minus_object(20),
            target: DVector::from_vec(vec![0.05, -0.02, 0.1]),
            weight: 1.5,
            l1: 2.0,
            l2: 0.7,
            alpha: 1e-2,
            ramp: Ramp {
                kind: RampKind::Quadratic,
                final_multiplier: 3.0,
            },
            curvature: Curvature::Exact,
        });
        fd_check(&cost, 20, 4);
    }

    #[test]
    fn non_negative_curvature_is_psd_and_exact_where_convex() {
        let term = |curvature, l2| DistanceCost {
            selection: hand_minus_object(20),
            target: DVector::zeros(3),
            weight: 1.0,
            l1: 5.0,
            l2,
            alpha: 1e-5,
            ramp: Ramp::default(),
            curvature,
        };
        let hessian = |c: &DistanceCost, gap: f64| {
            let mut x = DVector::zeros(20);
            x[14] = gap;
            x[15] = 0.5 * gap;
            let mut out = StepCost::zeros(20, 4);
            c.add_step(0, 1, &x, &DVector::zeros(4), &mut out);
            out
        };
        // d ≈ 3.4 cm lies in the concave band of the log term: exact is indefinite.
        let exact = hessian(&term(Curvature::Exact, 0.05), 0.03);
        let clamped = hessian(&term(Curvature::NonNegative, 0.05), 0.03);
        let min_eig = |m: &DMatrix<f64>| m.clone().symmetric_eigen().eigenvalues.min();
        assert!(min_eig(&exact.lxx) < -1.0);
        assert!(min_eig(&clamped.lxx) > -1e-9);
        assert_eq!((exact.l, &exact.lx), (clamped.l, &clamped.lx));
        // Far away (d = 0.5) the log term is convex enough: both agree.
        let far_exact = hessian(&term(Curvature::Exact, 0.05), 0.5);
        let far_clamped = hessian(&term(Curvature::NonNegative, 0.05), 0.5);
        assert_eq!(far_exact, far_clamped);
    }

    #[test]
    fn action_and_state_costs_match_finite_differences() {
        fd_check(&CostTerm::Action(ActionCost::uniform(4, 0.3)), 20, 4);
        fd_check(
            &CostTerm::StateTarget(StateTargetCost {
                weights: DVector::from_fn(6, |i, _| 0.5 + i as f64),
                target: DVector::from_element(6, 0.2),
                ramp: Ramp {
                    kind: RampKind::Linear,
                    final_multiplier: 10.0,
                },
            }),
            6,
            2,
        );
    }

    #[test]
    fn check_dims_names_the_wrong_term() {
        let cost = CostSum::new(vec![
            CostTerm::Action(ActionCost::uniform(4, 1.0)),
            CostTerm::Distance(DistanceCost {
                selection: hand_minus_object(20),
                target: DVector::zeros(3),
                weight: 1.0,
                l1: 1.0,
                l2: 1.0,
                alpha: 1e-3,
                ramp: Ramp::default(),
                curvature: Curvature::Exact,
            }),
        ]);
        assert!(cost.check_dims(20, 4).is_ok());
        assert_eq!(
            cost.check_dims(21, 4).unwrap_err().to_string(),
            "shape mismatch in distance cost selection S (D × nx) and target (D): expected D × 21 and D, got 3 × 20 and 3"
        );
        assert!(cost.check_dims(20, 3).is_err());
    }

    #[test]
    fn ramps_follow_gps() {
        let h = 4;
        let lin = Ramp {
            kind: RampKind::Linear,
            final_multiplier: 2.0,
        };
        assert_eq!(lin.at(0, h), 0.25);
        assert_eq!(lin.at(3, h), 2.0);
        let fin = Ramp {
            kind: RampKind::FinalOnly,
            final_multiplier: 5.0,
        };
        assert_eq!((fin.at(2, h), fin.at(3, h)), (0.0, 5.0));
        let quad = Ramp {
            kind: RampKind::Quadratic,
            final_multiplier: 1.0,
        };
        assert_eq!(quad.at(1, h), 0.25);
    }
}
