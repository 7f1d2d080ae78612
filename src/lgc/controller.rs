//! The linear-Gaussian controller π_t(u | x) = N(K_t x + k_t, Σ_t) and GPS's
//! initialisers `init_pd` and `init_lqr` (docs/lgc.md §f).
//!
//! Owns the controller's data and sampling; the LQR that improves it lives in `lqr`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::cost::QuadraticCostModel;
use super::dynamics::LinearDynamics;
use super::error::LgcError;
use super::lqr;

/// π_t(u | x) = N(K_t x + k_t, Σ_t) for t = 0..T-1, stored as GPS stores it:
/// Σ_t, its upper Cholesky factor U_t (Σ_t = U_tᵀ U_t) and P_t = Σ_t⁻¹.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearGaussianController {
    /// K_t, nu × nx
    pub gain: Vec<DMatrix<f64>>,
    /// k_t, nu
    pub bias: Vec<DVector<f64>>,
    /// Σ_t, nu × nu
    pub covar: Vec<DMatrix<f64>>,
    /// U_t (upper triangular, Σ_t = U_tᵀ U_t), nu × nu
    pub chol_covar: Vec<DMatrix<f64>>,
    /// P_t = Σ_t⁻¹, nu × nu
    pub inv_covar: Vec<DMatrix<f64>>,
}

/// Upper Cholesky factor U (Σ = Uᵀ U) and inverse of a covariance.
pub(crate) fn factor(
    covar: &DMatrix<f64>,
    step: usize,
) -> Result<(DMatrix<f64>, DMatrix<f64>), LgcError> {
    let chol = covar
        .clone()
        .cholesky()
        .ok_or(LgcError::NotPositiveDefinite {
            what: "controller covariance",
            step,
        })?;
    Ok((chol.l().transpose(), chol.inverse()))
}

impl LinearGaussianController {
    /// Builds a controller from K_t, k_t and Σ_t, computing U_t and P_t.
    pub fn new(
        gain: Vec<DMatrix<f64>>,
        bias: Vec<DVector<f64>>,
        covar: Vec<DMatrix<f64>>,
    ) -> Result<Self, LgcError> {
        if gain.len() != bias.len() || gain.len() != covar.len() || gain.is_empty() {
            return Err(LgcError::Shape {
                what: "controller",
                expected: format!("{} steps of K, k and Σ", gain.len()),
                got: format!("{} k and {} Σ", bias.len(), covar.len()),
            });
        }
        let mut chol_covar = Vec::with_capacity(covar.len());
        let mut inv_covar = Vec::with_capacity(covar.len());
        for (t, s) in covar.iter().enumerate() {
            let (u, p) = factor(s, t)?;
            chol_covar.push(u);
            inv_covar.push(p);
        }
        Ok(Self {
            gain,
            bias,
            covar,
            chol_covar,
            inv_covar,
        })
    }

    pub fn horizon(&self) -> usize {
        self.gain.len()
    }

    pub fn nx(&self) -> usize {
        self.gain[0].ncols()
    }

    pub fn nu(&self) -> usize {
        self.gain[0].nrows()
    }

    /// u = K_t x + k_t + U_tᵀ ε, with ε ~ N(0, I) given by the caller (nu).
    pub fn act(&self, t: usize, x: &DVector<f64>, noise: &DVector<f64>) -> DVector<f64> {
        let mut u = &self.gain[t] * x + &self.bias[t];
        u.gemv_tr(1.0, &self.chol_covar[t], noise, 1.0);
        u
    }

    /// GPS's `init_pd`: `K_t = −pos_gains·[I, vel_gains_mult·I, 0]` on the first
    /// `dq` position and `dq` velocity entries of x (the first nu of each block
    /// when nu < dq), `k_t = −K_t x0`, `Σ_t = init_var·I`.
    pub fn init_pd(
        horizon: usize,
        x0: &DVector<f64>,
        nu: usize,
        dq: usize,
        config: &PdInitConfig,
    ) -> Result<Self, LgcError> {
        let nx = x0.len();
        if 2 * dq > nx || nu > dq {
            return Err(LgcError::Shape {
                what: "init_pd layout",
                expected: format!("nu ≤ dq and 2·dq ≤ nx (nx {nx})"),
                got: format!("nu {nu}, dq {dq}"),
            });
        }
        let mut k = DMatrix::zeros(nu, nx);
        for i in 0..nu {
            k[(i, i)] = -config.pos_gains;
            k[(i, dq + i)] = -config.pos_gains * config.vel_gains_mult;
        }
        let bias = -&k * x0;
        let covar = DMatrix::identity(nu, nu) * config.init_var;
        Self::new(vec![k; horizon], vec![bias; horizon], vec![covar; horizon])
    }

    /// GPS's `init_lqr`: LQR on guessed double-integrator dynamics with a
    /// "hold x0" cost. The state layout must start `[q (nu), q̇ (nu), …]`:
    /// `q' = q + dt q̇ + dt² diag(g) u`, `q̇' = q̇ + dt diag(g) u`, the rest → 0,
    /// drift `[dt² a; dt a; 0]`; cost `H = diag(stiffness, stiffness·stiffness_vel,
    /// 0, 1)/init_var` with `h = −H [x0; 0]`, both times `final_weight` at T−1.
    pub fn init_lqr(
        horizon: usize,
        x0: &DVector<f64>,
        nu: usize,
        dt: f64,
        config: &LqrInitConfig,
    ) -> Result<Self, LgcError> {
        let nx = x0.len();
        if 2 * nu > nx {
            return Err(LgcError::Shape {
                what: "init_lqr layout",
                expected: format!("2·nu ≤ nx ({nx})"),
                got: format!("nu {nu}"),
            });
        }
        let ny = nx + nu;
        let gains = config
            .init_gains
            .clone()
            .unwrap_or_else(|| DVector::from_element(nu, 1.0));
        let acc = config
            .init_acc
            .clone()
            .unwrap_or_else(|| DVector::zeros(nu));
        let mut fm = DMatrix::zeros(nx, ny);
        let mut fv = DVector::zeros(nx);
        for i in 0..nu {
            fm[(i, i)] = 1.0;
            fm[(i, nu + i)] = dt;
            fm[(i, nx + i)] = dt * dt * gains[i];
            fm[(nu + i, nu + i)] = 1.0;
            fm[(nu + i, nx + i)] = dt * gains[i];
            fv[i] = dt * dt * acc[i];
            fv[nu + i] = dt * acc[i];
        }
        let mut diag = DVector::zeros(ny);
        for i in 0..nu {
            diag[i] = config.stiffness;
            diag[nu + i] = config.stiffness * config.stiffness_vel;
            diag[nx + i] = 1.0;
        }
        let hm = DMatrix::from_diagonal(&(diag / config.init_var));
        let mut y0 = DVector::zeros(ny);
        y0.rows_mut(0, nx).copy_from(x0);
        let hv = -(&hm * &y0);
        let mut cost = QuadraticCostModel {
            cc: vec![0.0; horizon],
            c: vec![hv; horizon],
            cm: vec![hm; horizon],
        };
        cost.c[horizon - 1] *= config.final_weight;
        cost.cm[horizon - 1] *= config.final_weight;
        let mut dynamics = LinearDynamics {
            fm: vec![fm; horizon],
            fv: vec![fv; horizon],
            covar: vec![DMatrix::zeros(nx, nx); horizon],
        };
        dynamics.fm[horizon - 1].fill(0.0);
        dynamics.fv[horizon - 1].fill(0.0);
        lqr::lqr_backward(&dynamics, &cost)
    }
}

/// Settings of [`LinearGaussianController::init_pd`], GPS defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PdInitConfig {
    pub init_var: f64,
    pub pos_gains: f64,
    pub vel_gains_mult: f64,
}

impl Default for PdInitConfig {
    fn default() -> Self {
        Self {
            init_var: 10.0,
            pos_gains: 10.0,
            vel_gains_mult: 0.01,
        }
    }
}

/// Settings of [`LinearGaussianController::init_lqr`], GPS defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LqrInitConfig {
    pub init_var: f64,
    pub stiffness: f64,
    pub stiffness_vel: f64,
    pub final_weight: f64,
    /// g, nu (ones when absent)
    pub init_gains: Option<DVector<f64>>,
    /// a, nu (zeros when absent)
    pub init_acc: Option<DVector<f64>>,
}

impl Default for LqrInitConfig {
    fn default() -> Self {
        Self {
            init_var: 1.0,
            stiffness: 1.0,
            stiffness_vel: 0.5,
            final_weight: 1.0,
            init_gains: None,
            init_acc: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn act_adds_the_cholesky_noise() {
        let c = LinearGaussianController::new(
            vec![DMatrix::from_row_slice(2, 1, &[1.0, 2.0])],
            vec![DVector::from_vec(vec![0.5, -0.5])],
            vec![DMatrix::from_row_slice(2, 2, &[4.0, 2.0, 2.0, 5.0])],
        )
        .unwrap();
        // Σ = UᵀU with U = [[2, 1], [0, 2]]
        let u = c.act(
            0,
            &DVector::from_vec(vec![1.0]),
            &DVector::from_vec(vec![1.0, 1.0]),
        );
        assert!((u - DVector::from_vec(vec![3.5, 4.5])).abs().max() < 1e-12);
        let back: LinearGaussianController =
            serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn init_pd_holds_x0() {
        let x0 = DVector::from_fn(6, |i, _| i as f64);
        let c = LinearGaussianController::init_pd(3, &x0, 2, 3, &PdInitConfig::default()).unwrap();
        let u = c.act(1, &x0, &DVector::zeros(2));
        assert!(u.abs().max() < 1e-12);
        assert_eq!(c.gain[0][(1, 1)], -10.0);
        assert!((c.gain[0][(1, 4)] + 0.1).abs() < 1e-15);
        assert_eq!(c.covar[2], DMatrix::identity(2, 2) * 10.0);
    }

    #[test]
    fn init_lqr_variance_scales_with_init_var_and_final_weight() {
        let x0 = DVector::from_vec(vec![0.1, 0.2, 0.0, 0.0, 0.5]);
        let base = LqrInitConfig {
            final_weight: 4.0,
            ..LqrInitConfig::default()
        };
        let a = LinearGaussianController::init_lqr(10, &x0, 2, 0.05, &base).unwrap();
        let b = LinearGaussianController::init_lqr(
            10,
            &x0,
            2,
            0.05,
            &LqrInitConfig {
                init_var: 3.0,
                ..base
            },
        )
        .unwrap();
        // Σ_{T−1} = init_var·I/final_weight; gains do not depend on init_var.
        assert!((&a.covar[9] - DMatrix::identity(2, 2) * 0.25).abs().max() < 1e-12);
        assert!((&b.covar[3] - &a.covar[3] * 3.0).abs().max() < 1e-10);
        assert!((&b.gain[3] - &a.gain[3]).abs().max() < 1e-10);
        // Holding x0: at x0 the action is ~0.
        assert!(a.act(4, &x0, &DVector::zeros(2)).abs().max() < 1e-10);
    }
}
