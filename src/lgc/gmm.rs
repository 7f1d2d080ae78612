//! The Gaussian mixture over transitions z = (x, u, x') and its EM
//! (docs/lgc.md §a.3, GPS's `utility/gmm.py`).
//!
//! Owns the mixture parameters, the random initialisation, EM and the
//! mixture moments at query points. Knows nothing of buffers, steps or the
//! regression (`prior` and `dynamics`).
//!
//! Points are stored one per column (D × n, D = 2nx + nu). EM works on the
//! points centred near their mean and on their outer products vech(z zᵀ)
//! (D(D+1)/2 per point, formed block by block), so that both the E-step (all
//! Mahalanobis distances) and the M-step (all cluster moments) are matrix products.

use nalgebra::{DMatrix, DVector};
use rand_pcg::Pcg64Mcg;
use rand_pcg::rand_core::Rng;
use serde::{Deserialize, Serialize};

use super::dynamics::symmetrised;
use super::error::LgcError;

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

/// Points per block of vech outer products: the block (D(D+1)/2 × 256, 1 MB at
/// D = 44) stays in cache, so EM never streams all outer products from memory.
const BLOCK: usize = 256;

/// Points prepared for batched EM: centred coordinates; the outer products
/// vech((z_i − c)(z_i − c)ᵀ) are formed block by block when needed.
pub(super) struct Points {
    /// the centring shift c, D
    shift: DVector<f64>,
    /// z_i − c as columns, D × n
    centred: DMatrix<f64>,
}

impl Points {
    pub(super) fn new(z: &DMatrix<f64>, shift: DVector<f64>) -> Self {
        let mut centred = z.clone();
        for mut col in centred.column_iter_mut() {
            col -= &shift;
        }
        Self { shift, centred }
    }

    fn vech_len(&self) -> usize {
        self.dim() * (self.dim() + 1) / 2
    }

    /// Writes vech(z_i z_iᵀ) (upper triangle, row by row) of points `start..start+len`
    /// into the first `len` columns of `block`.
    fn outer_block(&self, start: usize, len: usize, block: &mut DMatrix<f64>) {
        let (dim, nq) = (self.dim(), self.vech_len());
        let centred = self.centred.as_slice();
        let out = block.as_mut_slice();
        for j in 0..len {
            let c = &centred[(start + j) * dim..(start + j + 1) * dim];
            let q = &mut out[j * nq..(j + 1) * nq];
            let mut r = 0;
            for a in 0..dim {
                let ca = c[a];
                for (qv, cb) in q[r..r + dim - a].iter_mut().zip(&c[a..]) {
                    *qv = ca * cb;
                }
                r += dim - a;
            }
        }
    }

    /// Runs `f(start, len, block)` over all points in blocks of [`BLOCK`].
    fn for_each_block(&self, mut f: impl FnMut(usize, usize, &DMatrix<f64>)) {
        let mut block = DMatrix::zeros(self.vech_len(), BLOCK.min(self.len()));
        let mut start = 0;
        while start < self.len() {
            let len = BLOCK.min(self.len() - start);
            self.outer_block(start, len, &mut block);
            f(start, len, &block);
            start += len;
        }
    }

    fn len(&self) -> usize {
        self.centred.ncols()
    }

    fn dim(&self) -> usize {
        self.centred.nrows()
    }
}

impl Gmm {
    pub fn clusters(&self) -> usize {
        self.means.len()
    }

    /// `L_ki = log N(z_i | μ_k, Σ_k) + log π_k` for all clusters and points, K × n:
    /// `−½ vech-dot(P_k, z zᵀ) + (P_k μ_k)ᵀ z + const_k` in centred coordinates.
    pub(super) fn log_joint(&self, pts: &Points) -> Result<DMatrix<f64>, LgcError> {
        let (k_count, dim) = (self.clusters(), pts.dim());
        // Clusters with identical parameters (rebooted ones) share one density row.
        let source: Vec<usize> = (0..k_count)
            .map(|k| {
                (0..k)
                    .find(|&j| self.means[j] == self.means[k] && self.covars[j] == self.covars[k])
                    .unwrap_or(k)
            })
            .collect();
        let unique: Vec<usize> = (0..k_count).filter(|&k| source[k] == k).collect();
        let mut quad = DMatrix::zeros(unique.len(), pts.vech_len());
        let mut lin = DMatrix::zeros(unique.len(), dim);
        let mut constant = DVector::zeros(unique.len());
        for (u, &k) in unique.iter().enumerate() {
            let chol = self.covars[k]
                .clone()
                .cholesky()
                .ok_or(LgcError::NotPositiveDefinite {
                    what: "GMM cluster covariance",
                    step: k,
                })?;
            let log_det = 2.0
                * chol
                    .l_dirty()
                    .diagonal()
                    .iter()
                    .map(|d| d.ln())
                    .sum::<f64>();
            let prec = chol.inverse();
            let mu = &self.means[k] - &pts.shift;
            let pm = &prec * &mu;
            let mut r = 0;
            for a in 0..dim {
                for b in a..dim {
                    quad[(u, r)] = if a == b {
                        -0.5 * prec[(a, a)]
                    } else {
                        -prec[(a, b)]
                    };
                    r += 1;
                }
            }
            lin.row_mut(u).copy_from(&pm.transpose());
            constant[u] = -0.5 * log_det - 0.5 * dim as f64 * LN_2PI - 0.5 * mu.dot(&pm);
        }
        let mut dens = &lin * &pts.centred;
        pts.for_each_block(|start, len, block| {
            dens.columns_mut(start, len)
                .gemm(1.0, &quad, &block.columns(0, len), 1.0);
        });
        let mut out = DMatrix::zeros(k_count, pts.len());
        for (k, src) in source.iter().enumerate() {
            let u = unique.binary_search(src).expect("every source is unique");
            let c = constant[u] + self.masses[k].ln();
            for (o, d) in out.row_mut(k).iter_mut().zip(dens.row(u).iter()) {
                *o = d + c;
            }
        }
        Ok(out)
    }

    /// Softmax of each column (point) of `logp` in place; returns Σ_i logsumexp_k L_ki.
    pub(super) fn normalise(logp: &mut DMatrix<f64>) -> f64 {
        let mut total = 0.0;
        for mut col in logp.column_iter_mut() {
            let max = col.max();
            let lse = max + col.iter().map(|v| (v - max).exp()).sum::<f64>().ln();
            col.apply(|v| *v = (*v - lse).exp());
            total += lse;
        }
        total
    }

    /// Weighted moments of one cluster, `μ = Σ_i w_i z_i` and
    /// `Σ = Σ_i w_i (z_i − μ)(z_i − μ)ᵀ + reg·I` (weights summing to 1), taken over
    /// the points with `w_i > cutoff` only. Responsibilities in a 44-dimensional
    /// mixture are sharply peaked, so this skips most points; with cutoff 1e-15 the
    /// dropped weight is below n·1e-15 of the cluster's mass. Centred form, one
    /// product `Y Yᵀ` with `Y = (z_S − μ)·diag(√w_S)`.
    fn weighted_moments(
        pts: &Points,
        w: &[f64],
        cutoff: f64,
        reg: f64,
    ) -> (DVector<f64>, DMatrix<f64>) {
        let dim = pts.dim();
        let kept: Vec<usize> = (0..pts.len()).filter(|&i| w[i] > cutoff).collect();
        let mut mu = DVector::zeros(dim);
        for &i in &kept {
            mu.axpy(w[i], &pts.centred.column(i), 1.0);
        }
        let mut y = DMatrix::zeros(dim, kept.len());
        for (j, &i) in kept.iter().enumerate() {
            let root = w[i].sqrt();
            for (o, (z, m)) in y
                .column_mut(j)
                .iter_mut()
                .zip(pts.centred.column(i).iter().zip(mu.iter()))
            {
                *o = (z - m) * root;
            }
        }
        let mut cov = &y * y.transpose();
        for a in 0..dim {
            cov[(a, a)] += reg;
        }
        (mu + &pts.shift, symmetrised(cov))
    }

    /// Randomly assigns each point to a cluster (GPS's `np.random.randint`) and
    /// starts each cluster at its points' mean and scatter.
    ///
    /// \[Q\] kept: `Σ_k = (1/K) Σ_{i∈k} (z_i − μ_k)(z_i − μ_k)ᵀ + 2e-6·I`, i.e. the
    /// cluster covariance inflated by |k|/K. It is a broad start that EM sharpens;
    /// replacing 1/K by 1/|k| gave no better priors on the golden problem (final
    /// costs over GMM seeds 0–3: 572.6, 573.7, 556.9, 558.9 against 561.0, 564.4,
    /// 551.9, 575.5 with GPS's form), so GPS's behaviour stays.
    /// A cluster with fewer than two points starts from the moments of all points.
    pub(super) fn random_init(pts: &Points, clusters: usize, rng: &mut Pcg64Mcg) -> Self {
        let n = pts.len();
        let labels: Vec<usize> = (0..n)
            .map(|_| (rng.next_u64() % clusters as u64) as usize)
            .collect();
        let mut means = Vec::with_capacity(clusters);
        let mut covars = Vec::with_capacity(clusters);
        for k in 0..clusters {
            let count = labels.iter().filter(|&&l| l == k).count();
            let (w, scale) = if count < 2 {
                (vec![1.0 / n as f64; n], 1.0)
            } else {
                let w = labels
                    .iter()
                    .map(|&l| if l == k { 1.0 / count as f64 } else { 0.0 })
                    .collect();
                (w, count as f64 / clusters as f64)
            };
            let (mu, mut cov) = Self::weighted_moments(pts, &w, 0.0, 0.0);
            cov *= scale;
            for i in 0..cov.nrows() {
                cov[(i, i)] += 2e-6;
            }
            means.push(mu);
            covars.push(cov);
        }
        Self {
            means,
            covars,
            masses: vec![1.0 / clusters as f64; clusters],
        }
    }

    /// EM from the current parameters (GPS's `GMM.update`). Returns the E-steps run.
    ///
    /// \[Q\] fixed: the relative stopping test uses |ll_prev|, so it also stops when
    /// the log-likelihood is negative.
    pub(super) fn em(&mut self, pts: &Points, max_iterations: usize) -> Result<usize, LgcError> {
        let (n, clusters) = (pts.len(), self.clusters());
        let mut prev_ll = f64::NEG_INFINITY;
        let mut steps = 0;
        for _ in 0..max_iterations {
            steps += 1;
            let mut resp = self.log_joint(pts)?;
            let ll = Self::normalise(&mut resp);
            if ll < prev_ll || (ll - prev_ll).abs() < 1e-5 * prev_ll.abs() {
                break;
            }
            prev_ll = ll;
            // Rebooted clusters all take the moments of all points: computed once.
            let mut uniform = None;
            for k in 0..clusters {
                let row: Vec<f64> = resp.row(k).iter().copied().collect();
                let total: f64 = row.iter().sum();
                self.masses[k] = total / n as f64;
                (self.means[k], self.covars[k]) = if self.masses[k] < 1e-4 / clusters as f64 {
                    uniform
                        .get_or_insert_with(|| {
                            Self::weighted_moments(pts, &vec![1.0 / n as f64; n], 0.0, 1e-6)
                        })
                        .clone()
                } else {
                    let w: Vec<f64> = row.iter().map(|r| r / total).collect();
                    Self::weighted_moments(pts, &w, 1e-15, 1e-6)
                };
            }
        }
        Ok(steps)
    }

    /// Mixture moments for consecutive groups of `size` query points (columns of `resp`),
    /// weighted by each group's average responsibility: `ω_k = mean_i r_ik`,
    /// `μ = Σ ω_k μ_k`, `Σ = Σ ω_k [Σ_k + (μ_k−μ)(μ_k−μ)ᵀ] = Σ ω_k (Σ_k + μ_k μ_kᵀ) − μ μᵀ`.
    /// All groups at once as two matrix products, in coordinates shifted by `shift`
    /// (a point near the data) to keep the second form well conditioned.
    pub(super) fn mixtures(
        &self,
        resp: &DMatrix<f64>,
        size: usize,
        shift: &DVector<f64>,
    ) -> Vec<(DVector<f64>, DMatrix<f64>)> {
        let (clusters, dim) = (self.clusters(), self.means[0].len());
        let groups = resp.ncols() / size;
        let omega = DMatrix::from_fn(clusters, groups, |k, g| {
            resp.row(k).columns(g * size, size).sum() / size as f64
        });
        let means = DMatrix::from_fn(dim, clusters, |a, k| self.means[k][a] - shift[a]);
        let mut second = DMatrix::zeros(dim * dim, clusters);
        for k in 0..clusters {
            let mut m2 = self.covars[k].clone();
            m2.ger(1.0, &means.column(k), &means.column(k), 1.0);
            second.column_mut(k).copy_from_slice(m2.as_slice());
        }
        let mu = &means * &omega;
        let sigma = &second * &omega;
        (0..groups)
            .map(|g| {
                let m = mu.column(g);
                let mut cov = DMatrix::from_column_slice(dim, dim, sigma.column(g).as_slice());
                cov.ger(-1.0, &m, &m, 1.0);
                (m + shift, symmetrised(cov))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_pcg::rand_core::SeedableRng;

    fn two_blobs() -> DMatrix<f64> {
        let mut s = 11u64;
        let mut rnd = move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        DMatrix::from_fn(3, 400, |_, i| (if i < 200 { -5.0 } else { 5.0 }) + rnd())
    }

    #[test]
    fn em_separates_two_blobs_and_is_deterministic() {
        let z = two_blobs();
        let pts = Points::new(&z, z.column_mean());
        let start = |seed| {
            let mut g = Gmm::random_init(&pts, 2, &mut Pcg64Mcg::seed_from_u64(seed));
            // Break the symmetry of a random assignment, as a warm start would.
            g.means[0] = z.column(0).into_owned();
            g.means[1] = z.column(399).into_owned();
            g.covars = vec![DMatrix::identity(3, 3); 2];
            g
        };
        let mut a = start(1);
        let steps = a.em(&pts, 100).unwrap();
        assert!(steps < 100, "EM did not stop: {steps}");
        assert!(steps > 2, "EM stopped at once: {steps}");
        let mut means: Vec<f64> = a.means.iter().map(|m| m[0]).collect();
        means.sort_by(f64::total_cmp);
        assert!(
            (means[0] + 5.0).abs() < 0.1 && (means[1] - 5.0).abs() < 0.1,
            "{means:?}"
        );
        assert!(a.masses.iter().all(|p| (p - 0.5).abs() < 1e-6));
        // Within-blob variance of a uniform on [-0.5, 0.5) is 1/12.
        assert!((a.covars[0][(1, 1)] - 1.0 / 12.0).abs() < 0.02);
        let mut b = start(1);
        b.em(&pts, 100).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn log_joint_matches_the_gaussian_density() {
        let gmm = Gmm {
            means: vec![DVector::from_vec(vec![1.0, -1.0])],
            covars: vec![DMatrix::from_row_slice(2, 2, &[2.0, 0.5, 0.5, 1.0])],
            masses: vec![0.25],
        };
        let z = DMatrix::from_column_slice(2, 1, &[0.3, 0.4]);
        let out = gmm
            .log_joint(&Points::new(&z, DVector::from_vec(vec![0.1, 7.0])))
            .unwrap();
        let d = DVector::from_vec(vec![-0.7, 1.4]);
        let cov = &gmm.covars[0];
        let expect = 0.25f64.ln()
            - 0.5 * (d.dot(&(cov.clone().try_inverse().unwrap() * &d)))
            - 0.5 * cov.determinant().ln()
            - LN_2PI;
        assert!(
            (out[(0, 0)] - expect).abs() < 1e-12,
            "{} vs {expect}",
            out[(0, 0)]
        );
        // A duplicated (rebooted) cluster shares the density, with its own mass.
        let twin = Gmm {
            means: vec![
                gmm.means[0].clone(),
                DVector::zeros(2),
                gmm.means[0].clone(),
            ],
            covars: vec![
                gmm.covars[0].clone(),
                DMatrix::identity(2, 2),
                gmm.covars[0].clone(),
            ],
            masses: vec![0.25, 0.5, 0.25 * 3.0],
        };
        let out3 = twin.log_joint(&Points::new(&z, DVector::zeros(2))).unwrap();
        assert!((out3[(0, 0)] - expect).abs() < 1e-12);
        assert!((out3[(2, 0)] - expect - 3f64.ln()).abs() < 1e-12);
        let unit = 0.5f64.ln() - 0.5 * z.column(0).norm_squared() - LN_2PI;
        assert!((out3[(1, 0)] - unit).abs() < 1e-12);
    }

    #[test]
    fn random_init_scales_the_scatter_by_one_over_k() {
        let z = two_blobs();
        let pts = Points::new(&z, DVector::zeros(3));
        let g = Gmm::random_init(&pts, 3, &mut Pcg64Mcg::seed_from_u64(5));
        assert_eq!(
            g,
            Gmm::random_init(&pts, 3, &mut Pcg64Mcg::seed_from_u64(5))
        );
        assert_ne!(
            g,
            Gmm::random_init(&pts, 3, &mut Pcg64Mcg::seed_from_u64(6))
        );
        // Random thirds of both blobs: mean near 0, covariance near 25·|k|/K.
        for k in 0..3 {
            assert!(g.means[k][0].abs() < 1.5);
            let expect = 25.0 * (400.0 / 3.0) / 3.0;
            assert!(
                (g.covars[k][(0, 0)] / expect - 1.0).abs() < 0.15,
                "{}",
                g.covars[k][(0, 0)]
            );
        }
    }

    #[test]
    fn mixture_moments_match_the_centred_formula() {
        let z = two_blobs();
        let pts = Points::new(&z, z.column_mean());
        let gmm = Gmm::random_init(&pts, 3, &mut Pcg64Mcg::seed_from_u64(2));
        let mut resp = gmm.log_joint(&pts).unwrap();
        Gmm::normalise(&mut resp);
        let resp = resp.columns(0, 8).into_owned();
        let shift = DVector::from_vec(vec![3.0, -1.0, 0.5]);
        let got = gmm.mixtures(&resp, 4, &shift);
        assert_eq!(got.len(), 2);
        for (g, (mu, sigma)) in got.iter().enumerate() {
            let omega: Vec<f64> = (0..3)
                .map(|k| resp.row(k).columns(4 * g, 4).sum() / 4.0)
                .collect();
            let mut m = DVector::zeros(3);
            for (mk, w) in gmm.means.iter().zip(&omega) {
                m += mk * *w;
            }
            let mut c = DMatrix::zeros(3, 3);
            for ((mk, ck), w) in gmm.means.iter().zip(&gmm.covars).zip(&omega) {
                let d = mk - &m;
                c += (ck + &d * d.transpose()) * *w;
            }
            assert!((mu - &m).abs().max() < 1e-12);
            assert!((sigma - &c).abs().max() < 1e-9 * c.abs().max());
        }
    }
}
