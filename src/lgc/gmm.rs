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
//!
//! Parallel on the current rayon pool (the run's `run.threads`): the E-step
//! over blocks of points, the M-step and the Cholesky factorisations over
//! clusters. Each block and cluster is computed the same way on any thread and
//! the log-likelihood is summed in point order, so results do not depend on
//! the number of threads.

use std::cell::RefCell;

use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut, DVector};
use rand_pcg::Pcg64Mcg;
use rand_pcg::rand_core::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::dynamics::symmetrised;
use super::error::LgcError;

const LN_2PI: f64 = 1.837_877_066_409_345_3;

/// Softmax of one point's log-joints in place; returns their logsumexp.
fn softmax(col: &mut [f64]) -> f64 {
    let max = col.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let lse = max + col.iter().map(|v| (v - max).exp()).sum::<f64>().ln();
    for v in col.iter_mut() {
        *v = (*v - lse).exp();
    }
    lse
}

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

/// Points per block of vech outer products: the block (D(D+1)/2 × 128, 1 MB at
/// D = 44) stays in a core's L2 cache beside the gemm's packed copy of it, so EM
/// never streams all outer products from memory. Blocks are the unit of the
/// E-step's parallelism (128 was the fastest of 32-512 on the golden problem).
const BLOCK: usize = 128;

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
    /// as the `len` columns of `out` (column-major, D(D+1)/2 × len).
    fn outer_block(&self, start: usize, len: usize, out: &mut [f64]) {
        let (dim, nq) = (self.dim(), self.vech_len());
        let centred = self.centred.as_slice();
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

    fn len(&self) -> usize {
        self.centred.ncols()
    }

    fn dim(&self) -> usize {
        self.centred.nrows()
    }
}

/// The E-step's per-cluster terms in centred coordinates:
/// `L_ki = quad_u · vech(z zᵀ) + lin_u · z + constant_k`, where clusters with
/// identical parameters (rebooted ones) share one density row u.
struct Densities {
    /// `−½ vech(P_u)` with the off-diagonal terms doubled, U × D(D+1)/2
    quad: DMatrix<f64>,
    /// `(P_u μ_u)ᵀ`, U × D
    lin: DMatrix<f64>,
    /// for each cluster k: its density row u and `−½ log|Σ| − ½ D log 2π − ½ μᵀPμ + log π_k`
    rows: Vec<(usize, f64)>,
}

impl Densities {
    /// `L_ki` of points `start..start + len` into `out` (K × len, column-major).
    fn block(&self, pts: &Points, start: usize, len: usize, out: &mut [f64]) {
        SCRATCH.with_borrow_mut(|(outer, dens)| {
            let (nq, rows) = (pts.vech_len(), self.quad.nrows());
            outer.resize(nq * len, 0.0);
            dens.resize(rows * len, 0.0);
            pts.outer_block(start, len, outer);
            let outer = DMatrixView::from_slice(&outer[..nq * len], nq, len);
            let mut dens = DMatrixViewMut::from_slice(&mut dens[..rows * len], rows, len);
            dens.gemm(1.0, &self.lin, &pts.centred.columns(start, len), 0.0);
            dens.gemm(1.0, &self.quad, &outer, 1.0);
            let clusters = self.rows.len();
            for (j, col) in out.chunks_exact_mut(clusters).enumerate() {
                for (o, &(u, c)) in col.iter_mut().zip(&self.rows) {
                    *o = dens[(u, j)] + c;
                }
            }
        });
    }
}

thread_local! {
    /// Each thread's scratch for [`Densities::block`]: a block's outer
    /// products and densities, kept between calls.
    static SCRATCH: RefCell<(Vec<f64>, Vec<f64>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

impl Gmm {
    pub fn clusters(&self) -> usize {
        self.means.len()
    }

    /// The E-step's terms of every cluster: one Cholesky factorisation each.
    fn densities(&self, pts: &Points) -> Result<Densities, LgcError> {
        let (k_count, dim) = (self.clusters(), pts.dim());
        let source: Vec<usize> = (0..k_count)
            .map(|k| {
                (0..k)
                    .find(|&j| self.means[j] == self.means[k] && self.covars[j] == self.covars[k])
                    .unwrap_or(k)
            })
            .collect();
        let unique: Vec<usize> = (0..k_count).filter(|&k| source[k] == k).collect();
        // Each distinct cluster's terms, in parallel: (vech row, P μ, constant).
        let terms = unique
            .par_iter()
            .map(|&k| {
                let chol =
                    self.covars[k]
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
                let mut quad = Vec::with_capacity(pts.vech_len());
                for a in 0..dim {
                    quad.push(-0.5 * prec[(a, a)]);
                    quad.extend(prec.row(a).iter().skip(a + 1).map(|p| -p));
                }
                let constant = -0.5 * log_det - 0.5 * dim as f64 * LN_2PI - 0.5 * mu.dot(&pm);
                Ok((quad, pm, constant))
            })
            .collect::<Vec<_>>()
            .into_iter()
            .collect::<Result<Vec<_>, LgcError>>()?;
        let mut quad = DMatrix::zeros(unique.len(), pts.vech_len());
        let mut lin = DMatrix::zeros(unique.len(), dim);
        let mut constant = DVector::zeros(unique.len());
        for (u, (q, pm, c)) in terms.into_iter().enumerate() {
            quad.row_mut(u).iter_mut().zip(q).for_each(|(o, q)| *o = q);
            lin.row_mut(u).copy_from(&pm.transpose());
            constant[u] = c;
        }
        let rows = source
            .iter()
            .enumerate()
            .map(|(k, src)| {
                let u = unique.binary_search(src).expect("every source is unique");
                (u, constant[u] + self.masses[k].ln())
            })
            .collect();
        Ok(Densities { quad, lin, rows })
    }

    /// `L_ki = log N(z_i | μ_k, Σ_k) + log π_k` for all clusters and points, K × n,
    /// blocks of [`BLOCK`] points in parallel on the current rayon pool.
    #[cfg(test)]
    pub(super) fn log_joint(&self, pts: &Points) -> Result<DMatrix<f64>, LgcError> {
        Ok(self.blocks(pts, false)?.0)
    }

    /// The E-step: responsibilities `r_ki` (K × n, each column summing to 1) and
    /// the log-likelihood `Σ_i logsumexp_k L_ki`.
    pub(super) fn responsibilities(&self, pts: &Points) -> Result<(DMatrix<f64>, f64), LgcError> {
        self.blocks(pts, true)
    }

    /// Per block of points: `L` and, with `normalise`, its softmax per point.
    /// Every block is computed the same way whatever the threads, and the
    /// log-likelihood is summed in point order, so the result does not depend
    /// on the number of threads.
    fn blocks(&self, pts: &Points, normalise: bool) -> Result<(DMatrix<f64>, f64), LgcError> {
        let d = self.densities(pts)?;
        let clusters = self.clusters();
        let mut out = DMatrix::zeros(clusters, pts.len());
        let mut lse = vec![0.0; pts.len()];
        out.as_mut_slice()
            .par_chunks_mut(clusters * BLOCK)
            .zip(lse.par_chunks_mut(BLOCK))
            .enumerate()
            .for_each(|(b, (out, lse))| {
                d.block(pts, b * BLOCK, lse.len(), out);
                if normalise {
                    for (col, l) in out.chunks_exact_mut(clusters).zip(lse) {
                        *l = softmax(col);
                    }
                }
            });
        Ok((out, lse.iter().sum()))
    }

    /// Softmax of each column (point) of `logp` in place; returns Σ_i logsumexp_k L_ki.
    #[cfg(test)]
    pub(super) fn normalise(logp: &mut DMatrix<f64>) -> f64 {
        let rows = logp.nrows();
        logp.as_mut_slice()
            .chunks_exact_mut(rows)
            .map(softmax)
            .sum()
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
        let centred = pts.centred.as_slice();
        let point = |i: usize| &centred[i * dim..(i + 1) * dim];
        let kept: Vec<usize> = (0..pts.len()).filter(|&i| w[i] > cutoff).collect();
        let mut mu = vec![0.0; dim];
        for &i in &kept {
            for (m, z) in mu.iter_mut().zip(point(i)) {
                *m += w[i] * z;
            }
        }
        let mut y = DMatrix::zeros(dim, kept.len());
        for (col, &i) in y.as_mut_slice().chunks_exact_mut(dim).zip(&kept) {
            let root = w[i].sqrt();
            for (o, (z, m)) in col.iter_mut().zip(point(i).iter().zip(&mu)) {
                *o = (z - m) * root;
            }
        }
        let mut cov = &y * y.transpose();
        for a in 0..dim {
            cov[(a, a)] += reg;
        }
        (DVector::from_vec(mu) + &pts.shift, symmetrised(cov))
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
        // Rebooted clusters all take the moments of all points: computed once.
        let uniform = std::sync::OnceLock::new();
        for _ in 0..max_iterations {
            steps += 1;
            let (resp, ll) = self.responsibilities(pts)?;
            if ll < prev_ll || (ll - prev_ll).abs() < 1e-5 * prev_ll.abs() {
                break;
            }
            prev_ll = ll;
            // The M-step: each cluster's moments from its own responsibilities,
            // clusters in parallel.
            let updated: Vec<_> = (0..clusters)
                .into_par_iter()
                .map(|k| {
                    let row: Vec<f64> = resp.row(k).iter().copied().collect();
                    let total: f64 = row.iter().sum();
                    let mass = total / n as f64;
                    let moments = if mass < 1e-4 / clusters as f64 {
                        uniform
                            .get_or_init(|| {
                                Self::weighted_moments(pts, &vec![1.0 / n as f64; n], 0.0, 1e-6)
                            })
                            .clone()
                    } else {
                        let w: Vec<f64> = row.iter().map(|r| r / total).collect();
                        Self::weighted_moments(pts, &w, 1e-15, 1e-6)
                    };
                    (mass, moments)
                })
                .collect();
            for (k, (mass, (mean, covar))) in updated.into_iter().enumerate() {
                self.masses[k] = mass;
                self.means[k] = mean;
                self.covars[k] = covar;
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
    fn em_gives_the_same_mixture_on_any_number_of_threads() {
        // 400 points: four blocks, so the E-step really is split.
        let z = two_blobs();
        let pts = Points::new(&z, z.column_mean());
        let fit = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut g = Gmm::random_init(&pts, 4, &mut Pcg64Mcg::seed_from_u64(3));
                let steps = g.em(&pts, 50).unwrap();
                (g, steps)
            })
        };
        let one = fit(1);
        assert!(one.1 > 1);
        assert_eq!(one, fit(2));
        assert_eq!(one, fit(3));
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
