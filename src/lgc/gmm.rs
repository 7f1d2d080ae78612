//! The Gaussian mixture over transitions z = (x, u, x') and the dynamics prior
//! built from it (GPS-SPEC §a.3, GPS's `DynamicsPriorGMM` and `GMM`).
//!
//! Owns the buffer of recent transitions, EM with warm start, and the
//! per-step normal-inverse-Wishart priors. Knows nothing of the regression that
//! uses them (`dynamics`) or of where samples come from.
//!
//! Points are stored one per row (n × D, D = 2nx + nu), so that the per-point
//! work of EM is a few matrix products per cluster.

use std::collections::VecDeque;

use nalgebra::{DMatrix, DVector};
use rand_pcg::Pcg64Mcg;
use rand_pcg::rand_core::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use super::dynamics::{NiwPrior, add_scaled, symmetrised};
use super::error::LgcError;
use super::sample::{SampleSet, Trajectory};

const LN_2PI: f64 = 1.837_877_066_409_345_3;

/// A mixture Σ_k π_k N(μ_k, Σ_k) over D-dimensional points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gmm {
    /// μ_k, K × D
    pub means: Vec<DVector<f64>>,
    /// Σ_k, K × D × D
    pub covars: Vec<DMatrix<f64>>,
    /// π_k, K
    pub masses: Vec<f64>,
}

/// Per-cluster whitening: Σ_k = L Lᵀ; `whiten = L⁻ᵀ` (so that z Lᵀ⁻¹ rows are whitened).
struct ClusterFactor {
    whiten: DMatrix<f64>,
    shift: DVector<f64>,
    log_norm: f64,
}

impl Gmm {
    pub fn clusters(&self) -> usize {
        self.means.len()
    }

    fn factors(&self) -> Result<Vec<ClusterFactor>, LgcError> {
        let dim = self.means[0].len() as f64;
        (0..self.clusters())
            .map(|k| {
                let chol =
                    self.covars[k]
                        .clone()
                        .cholesky()
                        .ok_or(LgcError::NotPositiveDefinite {
                            what: "GMM cluster covariance",
                            step: k,
                        })?;
                let l = chol.l();
                let log_det = 2.0 * l.diagonal().iter().map(|d| d.ln()).sum::<f64>();
                let inv_l = l
                    .solve_lower_triangular(&DMatrix::identity(l.nrows(), l.nrows()))
                    .expect("a Cholesky factor has a non-zero diagonal");
                let shift = &inv_l * &self.means[k];
                Ok(ClusterFactor {
                    whiten: inv_l.transpose(),
                    shift,
                    log_norm: self.masses[k].ln() - 0.5 * log_det - 0.5 * dim * LN_2PI,
                })
            })
            .collect()
    }

    /// `L_ik = log N(z_i | μ_k, Σ_k) + log π_k` for points as rows (n × D), into `out` (n × K).
    fn log_joint(
        &self,
        z: &DMatrix<f64>,
        out: &mut DMatrix<f64>,
        work: &mut DMatrix<f64>,
    ) -> Result<(), LgcError> {
        for (k, f) in self.factors()?.iter().enumerate() {
            work.gemm(1.0, z, &f.whiten, 0.0);
            let mut col = out.column_mut(k);
            col.fill(f.log_norm);
            for j in 0..work.ncols() {
                let s = f.shift[j];
                for (o, w) in col.iter_mut().zip(work.column(j).iter()) {
                    let d = w - s;
                    *o -= 0.5 * d * d;
                }
            }
        }
        Ok(())
    }

    /// Softmax of each row of `logp` in place; returns Σ_i logsumexp_k L_ik.
    fn normalise_rows(logp: &mut DMatrix<f64>) -> f64 {
        let mut total = 0.0;
        for i in 0..logp.nrows() {
            let mut row = logp.row_mut(i);
            let max = row.max();
            let lse = max + row.iter().map(|v| (v - max).exp()).sum::<f64>().ln();
            row.apply(|v| *v = (*v - lse).exp());
            total += lse;
        }
        total
    }

    /// Randomly assigns each point to a cluster and takes per-cluster moments.
    ///
    /// [Q] fixed: Σ_k is the cluster's own covariance (1/|k|), not GPS's 1/K scaling.
    /// An empty cluster starts from the moments of all points.
    fn random_init(z: &DMatrix<f64>, clusters: usize, rng: &mut Pcg64Mcg) -> Self {
        let (n, dim) = z.shape();
        let labels: Vec<usize> = (0..n)
            .map(|_| (rng.next_u64() % clusters as u64) as usize)
            .collect();
        let moments = |members: &[usize]| {
            let sub = DMatrix::from_fn(members.len(), dim, |i, j| z[(members[i], j)]);
            let mean = sub.row_mean().transpose();
            let mut c = sub;
            for (j, mut col) in c.column_iter_mut().enumerate() {
                col.add_scalar_mut(-mean[j]);
            }
            let cov = c.tr_mul(&c) / members.len() as f64 + DMatrix::identity(dim, dim) * 2e-6;
            (mean, symmetrised(cov))
        };
        let all: Vec<usize> = (0..n).collect();
        let mut gmm = Self {
            means: vec![],
            covars: vec![],
            masses: vec![1.0 / clusters as f64; clusters],
        };
        for k in 0..clusters {
            let members: Vec<usize> = (0..n).filter(|&i| labels[i] == k).collect();
            let (mean, cov) = moments(if members.len() < 2 { &all } else { &members });
            gmm.means.push(mean);
            gmm.covars.push(cov);
        }
        gmm
    }

    /// EM on points as rows (GPS's `GMM.update`), from the current parameters.
    /// Returns the number of E-steps run.
    ///
    /// [Q] fixed: the relative stopping test uses |ll_prev|, so it also stops when
    /// the log-likelihood is negative.
    fn em(&mut self, z: &DMatrix<f64>, max_iterations: usize) -> Result<usize, LgcError> {
        let (n, dim) = z.shape();
        let clusters = self.clusters();
        let mut logp = DMatrix::zeros(n, clusters);
        let mut work = DMatrix::zeros(n, dim);
        let mut work_t = DMatrix::zeros(dim, n);
        let mut prev_ll = f64::NEG_INFINITY;
        let mut steps = 0;
        for _ in 0..max_iterations {
            steps += 1;
            self.log_joint(z, &mut logp, &mut work)?;
            let ll = Self::normalise_rows(&mut logp);
            if ll < prev_ll || (ll - prev_ll).abs() < 1e-5 * prev_ll.abs() {
                break;
            }
            prev_ll = ll;
            for k in 0..clusters {
                let total: f64 = logp.column(k).sum();
                self.masses[k] = total / n as f64;
                let reboot = self.masses[k] < 1e-4 / clusters as f64;
                let w = if reboot {
                    DVector::from_element(n, 1.0 / n as f64)
                } else {
                    logp.column(k) / total
                };
                let mean = z.tr_mul(&w);
                let sqrt_w = w.map(f64::sqrt);
                for j in 0..dim {
                    let mut col = work.column_mut(j);
                    col.copy_from(&z.column(j));
                    col.add_scalar_mut(-mean[j]);
                    col.component_mul_assign(&sqrt_w);
                }
                work.transpose_to(&mut work_t);
                let mut cov = DMatrix::identity(dim, dim) * 1e-6;
                cov.gemm(1.0, &work_t, &work, 1.0);
                self.means[k] = mean;
                self.covars[k] = symmetrised(cov);
            }
        }
        Ok(steps)
    }

    /// Mixture moments weighted by the average responsibility of the query points:
    /// `ω_k = mean_i r_ik`, `μ = Σ ω_k μ_k`, `Σ = Σ ω_k [Σ_k + (μ_k−μ)(μ_k−μ)ᵀ]`.
    fn moments(
        &self,
        resp: &DMatrix<f64>,
        rows: std::ops::Range<usize>,
    ) -> (DVector<f64>, DMatrix<f64>) {
        let dim = self.means[0].len();
        let count = rows.len() as f64;
        let omega: Vec<f64> = (0..self.clusters())
            .map(|k| resp.column(k).rows_range(rows.clone()).sum() / count)
            .collect();
        let mut mu = DVector::zeros(dim);
        for (k, w) in omega.iter().enumerate() {
            mu.axpy(*w, &self.means[k], 1.0);
        }
        let mut sigma = DMatrix::zeros(dim, dim);
        for (k, w) in omega.iter().enumerate() {
            let d = &self.means[k] - &mu;
            add_scaled(&mut sigma, *w, &self.covars[k]);
            sigma.ger(*w, &d, &d, 1.0);
        }
        (mu, sigma)
    }
}

/// Settings of the GMM prior; defaults are those of every GPS MuJoCo example.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GmmPriorConfig {
    pub max_clusters: usize,
    pub min_samples_per_cluster: usize,
    /// the buffer keeps the newest `max_samples` entries (trajectories or transition batches)
    pub max_samples: usize,
    /// s: the prior weighs as about s pseudo-observations
    pub strength: f64,
    pub max_em_iterations: usize,
    /// seeds the random cluster assignment on (re)initialisation
    pub seed: u64,
}

impl Default for GmmPriorConfig {
    fn default() -> Self {
        Self {
            max_clusters: 20,
            min_samples_per_cluster: 40,
            max_samples: 20,
            strength: 1.0,
            max_em_iterations: 100,
            seed: 0,
        }
    }
}

/// One buffer entry: transition points as rows (n × D) and, for a trajectory, its x_0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct PriorBatch {
    points: DMatrix<f64>,
    initial_state: Option<DVector<f64>>,
}

/// The GMM dynamics prior: a buffer of recent transitions and the mixture fitted to them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmPrior {
    config: GmmPriorConfig,
    buffer: VecDeque<PriorBatch>,
    gmm: Option<Gmm>,
    /// random (re)initialisations so far; seeds the next one with `config.seed`
    initialisations: u64,
}

impl GmmPrior {
    pub fn new(config: GmmPriorConfig) -> Self {
        Self {
            config,
            buffer: VecDeque::new(),
            gmm: None,
            initialisations: 0,
        }
    }

    pub fn gmm(&self) -> Option<&Gmm> {
        self.gmm.as_ref()
    }

    /// Total transition points in the buffer.
    pub fn points(&self) -> usize {
        self.buffer.iter().map(|b| b.points.nrows()).sum()
    }

    fn push(&mut self, batch: PriorBatch) {
        self.buffer.push_back(batch);
        // [Q] fixed: GPS keeps max_samples − 1 trajectories; this keeps max_samples.
        while self.buffer.len() > self.config.max_samples.max(1) {
            self.buffer.pop_front();
        }
    }

    /// Adds whole trajectories (any horizon ≥ 1, possibly shorter than the optimiser's T).
    pub fn add_trajectories<'a>(&mut self, trajectories: impl IntoIterator<Item = &'a Trajectory>) {
        for tr in trajectories {
            let (nx, nu, h) = (tr.nx(), tr.nu(), tr.horizon());
            let points = DMatrix::from_fn(h.saturating_sub(1), 2 * nx + nu, |t, j| {
                if j < nx {
                    tr.states[t][j]
                } else if j < nx + nu {
                    tr.actions[t][j - nx]
                } else {
                    tr.states[t + 1][j - nx - nu]
                }
            });
            self.push(PriorBatch {
                points,
                initial_state: Some(tr.states[0].clone()),
            });
        }
    }

    /// Adds loose transitions (x, u, x') that are not a full trajectory, as one buffer entry.
    pub fn add_transitions(&mut self, transitions: &[(DVector<f64>, DVector<f64>, DVector<f64>)]) {
        let Some((x, u, _)) = transitions.first() else {
            return;
        };
        let (nx, nu) = (x.len(), u.len());
        let points = DMatrix::from_fn(transitions.len(), 2 * nx + nu, |i, j| {
            let (x, u, xn) = &transitions[i];
            if j < nx {
                x[j]
            } else if j < nx + nu {
                u[j - nx]
            } else {
                xn[j - nx - nu]
            }
        });
        self.push(PriorBatch {
            points,
            initial_state: None,
        });
    }

    /// Refits the mixture to the buffer: `K = max(2, min(max_clusters, ⌊n / min_samples_per_cluster⌋))`,
    /// warm-started from the previous mixture when K is unchanged. Returns the EM steps run.
    pub fn update(&mut self) -> Result<usize, LgcError> {
        let total = self.points();
        if total == 0 {
            return Ok(0);
        }
        let dim = self.buffer[0].points.ncols();
        let mut z = DMatrix::zeros(total, dim);
        let mut row = 0;
        for b in &self.buffer {
            z.view_mut((row, 0), (b.points.nrows(), dim))
                .copy_from(&b.points);
            row += b.points.nrows();
        }
        let clusters = (total / self.config.min_samples_per_cluster.max(1))
            .min(self.config.max_clusters)
            .max(2);
        let mut gmm = match self.gmm.take() {
            Some(g) if g.clusters() == clusters => g,
            _ => {
                let seed =
                    self.config.seed ^ self.initialisations.wrapping_mul(0x9E37_79B9_7F4A_7C15);
                self.initialisations += 1;
                Gmm::random_init(&z, clusters, &mut Pcg64Mcg::seed_from_u64(seed))
            }
        };
        let steps = gmm.em(&z, self.config.max_em_iterations)?;
        self.gmm = Some(gmm);
        Ok(steps)
    }

    /// The NIW prior for each step t = 0..T-2 of `samples` (GPS's `eval`):
    /// `μ0 = μ_mix`, `Φ = s Σ_mix`, `m = s`, `n0 = s (n − D − 2)/n`.
    ///
    /// [Q] fixed: n is the current number of buffered points, not the count stored
    /// at the last (re)initialisation; n0 is floored at 0 for tiny buffers.
    pub fn eval(&self, samples: &SampleSet) -> Result<Vec<NiwPrior>, LgcError> {
        let gmm = self.gmm.as_ref().ok_or_else(|| {
            LgcError::State("the GMM prior has no data; call update first".into())
        })?;
        let (nx, nu, n, horizon) = (samples.nx(), samples.nu(), samples.len(), samples.horizon());
        let dim = 2 * nx + nu;
        let steps = horizon.saturating_sub(1);
        // All query points of all steps in one matrix: row t·N + i is sample i at step t.
        let z = DMatrix::from_fn(steps * n, dim, |r, j| {
            let (t, tr) = (r / n, &samples.trajectories()[r % n]);
            if j < nx {
                tr.states[t][j]
            } else if j < nx + nu {
                tr.actions[t][j - nx]
            } else {
                tr.states[t + 1][j - nx - nu]
            }
        });
        let mut resp = DMatrix::zeros(steps * n, gmm.clusters());
        let mut work = DMatrix::zeros(steps * n, dim);
        gmm.log_joint(&z, &mut resp, &mut work)?;
        Gmm::normalise_rows(&mut resp);
        let s = self.config.strength;
        let total = self.points() as f64;
        let n0 = (s * (total - dim as f64 - 2.0) / total).max(0.0);
        Ok((0..steps)
            .map(|t| {
                let (mu0, sigma) = gmm.moments(&resp, t * n..(t + 1) * n);
                NiwPrior {
                    mu0,
                    phi: sigma * s,
                    m: s,
                    n0,
                }
            })
            .collect())
    }

    /// The prior on x_0 from the buffered trajectories' initial states
    /// (GPS's `initial_state`): μ0' = mean, `m' = n0' = nx·s`, `Φ' = m'·diag(var)`.
    pub fn initial_state(&self) -> Option<NiwPrior> {
        let x0: Vec<&DVector<f64>> = self
            .buffer
            .iter()
            .filter_map(|b| b.initial_state.as_ref())
            .collect();
        let first = x0.first()?;
        let n = x0.len() as f64;
        let nx = first.len();
        let mean = x0.iter().fold(DVector::zeros(nx), |acc, x| acc + *x) / n;
        let var = x0.iter().fold(DVector::zeros(nx), |acc, x| {
            let d = *x - &mean;
            acc + d.component_mul(&d)
        }) / n;
        let m = nx as f64 * self.config.strength;
        Some(NiwPrior {
            mu0: mean,
            phi: DMatrix::from_diagonal(&(var * m)),
            m,
            n0: m,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_blobs() -> DMatrix<f64> {
        let mut s = 11u64;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        DMatrix::from_fn(400, 3, |i, _| if i < 200 { -5.0 } else { 5.0 } + rnd())
    }

    #[test]
    fn em_separates_two_blobs_and_is_deterministic() {
        let z = two_blobs();
        let start = |seed| {
            let mut g = Gmm::random_init(&z, 2, &mut Pcg64Mcg::seed_from_u64(seed));
            // Break the symmetry of a random assignment, as a warm start would.
            g.means[0] = z.row(0).transpose();
            g.means[1] = z.row(399).transpose();
            g
        };
        let mut a = start(1);
        let steps = a.em(&z, 100).unwrap();
        assert!(steps < 100, "EM did not stop: {steps}");
        let mut means: Vec<f64> = a.means.iter().map(|m| m[0]).collect();
        means.sort_by(f64::total_cmp);
        assert!(
            (means[0] + 5.0).abs() < 0.1 && (means[1] - 5.0).abs() < 0.1,
            "{means:?}"
        );
        assert!(a.masses.iter().all(|p| (p - 0.5).abs() < 1e-6));
        let mut b = start(1);
        b.em(&z, 100).unwrap();
        assert_eq!(a, b);
        assert_ne!(start(1), start(2));
    }

    #[test]
    fn log_joint_matches_the_gaussian_density() {
        let gmm = Gmm {
            means: vec![DVector::from_vec(vec![1.0, -1.0])],
            covars: vec![DMatrix::from_row_slice(2, 2, &[2.0, 0.5, 0.5, 1.0])],
            masses: vec![0.25],
        };
        let z = DMatrix::from_row_slice(1, 2, &[0.3, 0.4]);
        let (mut out, mut work) = (DMatrix::zeros(1, 1), DMatrix::zeros(1, 2));
        gmm.log_joint(&z, &mut out, &mut work).unwrap();
        let d = DVector::from_vec(vec![-0.7, 1.4]);
        let cov = &gmm.covars[0];
        let expect = 0.25f64.ln()
            - 0.5 * (d.dot(&(cov.clone().try_inverse().unwrap() * &d)))
            - 0.5 * cov.determinant().ln()
            - LN_2PI;
        assert!((out[(0, 0)] - expect).abs() < 1e-12);
    }

    #[test]
    fn buffer_keeps_the_newest_max_samples_entries() {
        let mut prior = GmmPrior::new(GmmPriorConfig {
            max_samples: 3,
            ..GmmPriorConfig::default()
        });
        for k in 0..5 {
            let v = DVector::from_element(1, k as f64);
            prior.add_transitions(&[(v.clone(), v.clone(), v)]);
        }
        assert_eq!(prior.points(), 3);
        assert_eq!(prior.buffer[0].points[(0, 0)], 2.0);
    }
}
