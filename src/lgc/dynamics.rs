//! Time-varying linear-Gaussian dynamics p(x_{t+1} | x_t, u_t) = N(F_t y_t + f_t, W_t)
//! fitted to samples by per-step regularised regression, optionally under a
//! normal-inverse-Wishart prior, and the initial-state Gaussian (docs/lgc.md §a.1, a.2, a.4).
//!
//! Owns the regression only; where the prior comes from (the GMM) lives in `gmm`.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::error::LgcError;
use super::sample::SampleSet;

/// Fitted dynamics for t = 0..T-1. Steps t ≤ T-2 are fitted; step T-1 is zero and unused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearDynamics {
    /// F_t, nx × (nx + nu)
    pub fm: Vec<DMatrix<f64>>,
    /// f_t, nx
    pub fv: Vec<DVector<f64>>,
    /// W_t, nx × nx
    pub covar: Vec<DMatrix<f64>>,
}

/// A normal-inverse-Wishart prior (μ0, Φ, m, n0) on a joint Gaussian.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NiwPrior {
    /// μ0, D
    pub mu0: DVector<f64>,
    /// Φ, D × D
    pub phi: DMatrix<f64>,
    /// m: pseudo-count of the mean
    pub m: f64,
    /// n0: pseudo-count of the covariance
    pub n0: f64,
}

/// The initial-state Gaussian N(x0mu, x0sigma).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitialState {
    /// μx_0, nx
    pub mean: DVector<f64>,
    /// Σx_0, nx × nx
    pub covar: DMatrix<f64>,
}

/// One step's fit: p(x' | y) = N(F y + f, W).
#[derive(Debug, Clone, PartialEq)]
pub struct StepFit {
    /// F, nx × (nx + nu)
    pub fm: DMatrix<f64>,
    /// f, nx
    pub fv: DVector<f64>,
    /// W, nx × nx
    pub covar: DMatrix<f64>,
}

/// The points z_i = [x_t; u_t; x_{t+1}] of every sample at step t, as columns (D × N).
pub fn step_points(samples: &SampleSet, t: usize) -> DMatrix<f64> {
    let (nx, nu) = (samples.nx(), samples.nu());
    let mut z = DMatrix::zeros(2 * nx + nu, samples.len());
    for (i, tr) in samples.trajectories().iter().enumerate() {
        let mut col = z.column_mut(i);
        col.rows_mut(0, nx).copy_from(&tr.states[t]);
        col.rows_mut(nx, nu).copy_from(&tr.actions[t]);
        col.rows_mut(nx + nu, nx).copy_from(&tr.states[t + 1]);
    }
    z
}

fn symmetrise(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    for i in 0..n {
        for j in 0..i {
            let a = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = a;
            m[(j, i)] = a;
        }
    }
}

/// a += s·b for matrices (nalgebra's `axpy` is for vectors only).
pub(crate) fn add_scaled(a: &mut DMatrix<f64>, s: f64, b: &DMatrix<f64>) {
    a.zip_apply(b, |x, y| *x += s * y);
}

pub(crate) fn symmetrised(mut m: DMatrix<f64>) -> DMatrix<f64> {
    symmetrise(&mut m);
    m
}

/// Fits one step from its points `z` (D × N, D = ny + nx).
///
/// Without a prior: biased moments μ̂, Ŝ (1/N), `S_aa += λI`, then
/// `F = S_ba S_aa⁻¹`, `f = μ̂_b − F μ̂_a`, `W = S_bb − F S_aa Fᵀ`.
/// With a prior: `Σ = [N Ŝ + Φ + N m/(N+m) (μ̂−μ0)(μ̂−μ0)ᵀ]/(N + n0)` replaces Ŝ.
///
/// Regulariser \[Q\]: GPS writes `sig_reg[:ny, :ny] = λ`, which adds
/// λ to *every* entry of S_aa (λ·11ᵀ), not λI. Kept under a prior, where Φ already
/// makes S_aa positive definite and the golden test needs GPS's form to agree to
/// 1e-13; fixed to a true ridge λI without a prior, where λ·11ᵀ would leave S_aa
/// singular whenever N < nx + nu.
///
/// \[Q\] kept: the conditioning mean is the empirical μ̂, not the NIW posterior
/// mean. With m ≈ 1 pseudo-observation the difference is a pull of about 1/(N+1)
/// towards the cluster mean; keeping μ̂ leaves f unbiased on the data and
/// reproduces GPS's f exactly (the golden test checks it).
pub fn fit_step(
    z: &DMatrix<f64>,
    ny: usize,
    prior: Option<&NiwPrior>,
    regularization: f64,
    step: usize,
) -> Result<StepFit, LgcError> {
    let (dim, n) = (z.nrows(), z.ncols());
    let nx = dim - ny;
    let nf = n as f64;
    let mean = z.column_mean();
    let mut centered = z.clone();
    for mut col in centered.column_iter_mut() {
        col -= &mean;
    }
    let mut sigma = &centered * centered.transpose() / nf;
    symmetrise(&mut sigma);
    if let Some(p) = prior {
        let diff = &mean - &p.mu0;
        sigma *= nf;
        sigma += &p.phi;
        sigma.ger(nf * p.m / (nf + p.m), &diff, &diff, 1.0);
        sigma /= nf + p.n0;
        symmetrise(&mut sigma);
    }
    if prior.is_some() {
        // GPS's `sig_reg[it, it] = λ` fills the whole (x, u) block: λ·11ᵀ.
        sigma
            .view_mut((0, 0), (ny, ny))
            .add_scalar_mut(regularization);
    } else {
        for i in 0..ny {
            sigma[(i, i)] += regularization;
        }
    }
    let s_aa = sigma.view((0, 0), (ny, ny)).into_owned();
    let s_ab = sigma.view((0, ny), (ny, nx)).into_owned();
    let chol = s_aa
        .clone()
        .cholesky()
        .ok_or(LgcError::NotPositiveDefinite {
            what: "dynamics covariance S_aa",
            step,
        })?;
    let f_t = chol.solve(&s_ab); // Fᵀ, ny × nx
    let fm = f_t.transpose();
    let fv = mean.rows(ny, nx) - &fm * mean.rows(0, ny);
    let mut covar = sigma.view((ny, ny), (nx, nx)) - &fm * &s_aa * &f_t;
    symmetrise(&mut covar);
    Ok(StepFit { fm, fv, covar })
}

impl LinearDynamics {
    /// Fits F_t, f_t, W_t for t = 0..T-2 from the samples (N ≥ 2), with one prior per step if given.
    pub fn fit(
        samples: &SampleSet,
        priors: Option<&[NiwPrior]>,
        regularization: f64,
    ) -> Result<Self, LgcError> {
        if samples.len() < 2 {
            return Err(LgcError::TooFewSamples {
                needed: 2,
                got: samples.len(),
            });
        }
        let (horizon, nx, nu) = (samples.horizon(), samples.nx(), samples.nu());
        if let Some(p) = priors
            && p.len() + 1 < horizon
        {
            return Err(LgcError::Shape {
                what: "dynamics priors",
                expected: format!("{} steps", horizon - 1),
                got: format!("{} steps", p.len()),
            });
        }
        let mut dynamics = Self {
            fm: vec![DMatrix::zeros(nx, nx + nu); horizon],
            fv: vec![DVector::zeros(nx); horizon],
            covar: vec![DMatrix::zeros(nx, nx); horizon],
        };
        // Steps are independent: fitted in parallel on the current rayon pool.
        let fits = (0..horizon.saturating_sub(1))
            .into_par_iter()
            .map(|t| {
                let z = step_points(samples, t);
                let fit = fit_step(&z, nx + nu, priors.map(|p| &p[t]), regularization, t)?;
                let finite = fit
                    .fm
                    .iter()
                    .chain(fit.fv.iter())
                    .chain(fit.covar.iter())
                    .all(|v| v.is_finite());
                if finite {
                    Ok(fit)
                } else {
                    Err(LgcError::NonFiniteDynamics { step: t })
                }
            })
            .collect::<Vec<_>>()
            // The first failing step in time order, whatever the threads did.
            .into_iter()
            .collect::<Result<Vec<_>, _>>()?;
        for (t, StepFit { fm, fv, covar }) in fits.into_iter().enumerate() {
            dynamics.fm[t] = fm;
            dynamics.fv[t] = fv;
            dynamics.covar[t] = covar;
        }
        Ok(dynamics)
    }

    pub fn horizon(&self) -> usize {
        self.fm.len()
    }

    pub fn nx(&self) -> usize {
        self.fm[0].nrows()
    }

    pub fn nu(&self) -> usize {
        self.fm[0].ncols() - self.nx()
    }
}

impl InitialState {
    /// Fits N(x0mu, x0sigma) to the samples' x_0 (GPS's `_update_dynamics`):
    /// `x0sigma = diag(max(var, initial_state_var))` (biased variance), then with a prior
    /// `x0sigma += Φ' + N m'/(N+m') (x0mu−μ0')(x0mu−μ0')ᵀ/(N+n0')`.
    ///
    /// \[Q\] kept: Φ' is not divided by (N + n0'), so the prior inflates x0sigma by
    /// about (1 + nx)·var. This reproduces GPS's x0sigma (golden test) and only
    /// makes the initial-state spread, hence the KL and the cost estimate, more cautious.
    pub fn fit(samples: &SampleSet, initial_state_var: f64, prior: Option<&NiwPrior>) -> Self {
        let nx = samples.nx();
        let n = samples.len() as f64;
        let mut mean = DVector::zeros(nx);
        for tr in samples.trajectories() {
            mean += &tr.states[0];
        }
        mean /= n;
        let mut var = DVector::zeros(nx);
        for tr in samples.trajectories() {
            let d = &tr.states[0] - &mean;
            var += d.component_mul(&d);
        }
        var /= n;
        let mut covar = DMatrix::from_diagonal(&var.map(|v| v.max(initial_state_var)));
        if let Some(p) = prior {
            let diff = &mean - &p.mu0;
            covar += &p.phi;
            covar.ger(n * p.m / (n + p.m) / (n + p.n0), &diff, &diff, 1.0);
        }
        Self { mean, covar }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lgc::sample::Trajectory;
    use crate::lgc::testing::stream;

    #[test]
    fn regression_recovers_a_and_b_from_noiseless_linear_data() {
        let (nx, nu, horizon, n) = (4, 2, 6, 12);
        let mut rnd = stream(7);
        let a = DMatrix::from_fn(nx, nx, |_, _| 0.5 * rnd());
        let b = DMatrix::from_fn(nx, nu, |_, _| rnd());
        let c = DVector::from_fn(nx, |_, _| 0.1 * rnd());
        let trajs = (0..n)
            .map(|_| {
                let mut xs = vec![DVector::from_fn(nx, |_, _| rnd())];
                let us: Vec<_> = (0..horizon)
                    .map(|_| DVector::from_fn(nu, |_, _| rnd()))
                    .collect();
                for t in 0..horizon - 1 {
                    let next = &a * &xs[t] + &b * &us[t] + &c;
                    xs.push(next);
                }
                Trajectory::new(xs, us).unwrap()
            })
            .collect();
        let set = SampleSet::new(trajs).unwrap();
        let dynamics = LinearDynamics::fit(&set, None, 1e-12).unwrap();
        for t in 0..horizon - 1 {
            let fa = dynamics.fm[t].columns(0, nx);
            let fb = dynamics.fm[t].columns(nx, nu);
            assert!((fa - &a).abs().max() < 1e-8, "A at {t}");
            assert!((fb - &b).abs().max() < 1e-8, "B at {t}");
            assert!((&dynamics.fv[t] - &c).abs().max() < 1e-8);
            assert!(dynamics.covar[t].abs().max() < 1e-8);
        }
        assert_eq!(dynamics.fm[horizon - 1], DMatrix::zeros(nx, nx + nu));
    }

    #[test]
    fn regression_on_noisy_rollouts_recovers_a_b_and_the_noise() {
        // x' = A x + B u + σ w with uniform w (variance 1/3): W → σ²/3 · I as N grows.
        let (nx, nu, n, sigma) = (3, 2, 4000, 0.05);
        let mut rnd = stream(9);
        let a = DMatrix::from_fn(nx, nx, |_, _| 0.5 * rnd());
        let b = DMatrix::from_fn(nx, nu, |_, _| rnd());
        let trajs = (0..n)
            .map(|_| {
                let x0 = DVector::from_fn(nx, |_, _| rnd());
                let us: Vec<_> = (0..2).map(|_| DVector::from_fn(nu, |_, _| rnd())).collect();
                let x1 = &a * &x0 + &b * &us[0] + DVector::from_fn(nx, |_, _| sigma * rnd());
                Trajectory::new(vec![x0, x1], us).unwrap()
            })
            .collect();
        let dynamics = LinearDynamics::fit(&SampleSet::new(trajs).unwrap(), None, 1e-6).unwrap();
        assert!((dynamics.fm[0].columns(0, nx) - &a).abs().max() < 0.01);
        assert!((dynamics.fm[0].columns(nx, nu) - &b).abs().max() < 0.01);
        let w_expect = DMatrix::identity(nx, nx) * (sigma * sigma / 3.0);
        assert!((&dynamics.covar[0] - w_expect).abs().max() < 0.1 * sigma * sigma / 3.0);
    }

    #[test]
    fn a_strong_prior_pulls_the_fit_to_its_conditional() {
        // With N tiny against the prior's weight, Σ → Φ/n0, so F → Φ_ba Φ_aa⁻¹.
        let (ny, nx) = (2, 1);
        let mut rnd = stream(3);
        let z = DMatrix::from_fn(ny + nx, 3, |_, _| rnd());
        let l = DMatrix::from_fn(3, 3, |i, j| {
            if i >= j {
                1.0 + (i + j) as f64 * 0.3
            } else {
                0.0
            }
        });
        let phi = &l * l.transpose();
        let big = 1e9;
        let prior = NiwPrior {
            mu0: DVector::zeros(3),
            phi: &phi * big,
            m: 1.0,
            n0: big,
        };
        let StepFit { fm, covar: w, .. } = fit_step(&z, ny, Some(&prior), 0.0, 0).unwrap();
        let expect =
            phi.view((2, 0), (1, 2)) * phi.view((0, 0), (2, 2)).into_owned().try_inverse().unwrap();
        assert!((fm - expect).abs().max() < 1e-6);
        assert!(w[(0, 0)] > 0.0);
    }

    #[test]
    fn initial_state_floors_the_variance() {
        let x = |v: f64| DVector::from_vec(vec![v, 2.0]);
        let u = DVector::from_vec(vec![0.0]);
        let set = SampleSet::new(vec![
            Trajectory::new(vec![x(1.0)], vec![u.clone()]).unwrap(),
            Trajectory::new(vec![x(3.0)], vec![u]).unwrap(),
        ])
        .unwrap();
        let s = InitialState::fit(&set, 1e-6, None);
        assert_eq!(s.mean, DVector::from_vec(vec![2.0, 2.0]));
        assert_eq!(
            s.covar,
            DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 1e-6]))
        );
    }
}
