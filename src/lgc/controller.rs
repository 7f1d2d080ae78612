//! The linear-Gaussian controller π_t(u | x) = N(K_t x + k_t, Σ_t).
//!
//! Owns the controller's data and sampling; the LQR that improves it lives
//! in `lqr`, the initial controllers in `init`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::error::LgcError;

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
}
