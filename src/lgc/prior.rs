//! The GMM dynamics prior (docs/lgc.md §a.3, GPS's `DynamicsPriorGMM`): a buffer
//! of recent transitions, the mixture refitted to it after each batch, and the
//! per-step normal-inverse-Wishart priors and initial-state prior read from it.
//!
//! Owns the buffer and the prior parameters; the mixture and EM live in `gmm`,
//! the regression that consumes the priors in `dynamics`.

use std::collections::VecDeque;

use nalgebra::{DMatrix, DVector};
use rand_pcg::Pcg64Mcg;
use rand_pcg::rand_core::SeedableRng;
use serde::{Deserialize, Serialize};

use super::dynamics::NiwPrior;
use super::error::LgcError;
use super::gmm::{Gmm, Points};
use super::sample::{SampleSet, Trajectory};

/// One transition (x_t, u_t, x_{t+1}) for the prior: nx, nu, nx.
pub type Transition = (DVector<f64>, DVector<f64>, DVector<f64>);

/// Settings of the GMM prior; defaults are those of every GPS MuJoCo example.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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

/// One buffer entry: transition points as columns (D × n) and, for a trajectory, its x_0.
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
    /// Transitions kept for the whole run (never evicted), already repeated
    /// by their weight.
    #[serde(default)]
    pinned: Option<PriorBatch>,
    /// random (re)initialisations so far; seeds the next one with `config.seed`
    initialisations: u64,
}

impl GmmPrior {
    pub fn new(config: GmmPriorConfig) -> Self {
        Self {
            config,
            buffer: VecDeque::new(),
            gmm: None,
            pinned: None,
            initialisations: 0,
        }
    }

    pub fn gmm(&self) -> Option<&Gmm> {
        self.gmm.as_ref()
    }

    /// Total transition points in the buffer.
    pub fn points(&self) -> usize {
        self.batches().map(|b| b.points.ncols()).sum()
    }

    /// The buffer's batches and the pinned one.
    fn batches(&self) -> impl Iterator<Item = &PriorBatch> {
        self.buffer.iter().chain(&self.pinned)
    }

    /// Keeps `weight` copies of loose transitions in the mixture's data for
    /// the whole run, beside the buffer (which evicts its oldest batches):
    /// each copy counts as much as a sampled transition, so `weight` sets
    /// how much the fit leans on them. Replaces any earlier pinned set.
    pub fn pin_transitions(
        &mut self,
        transitions: &[Transition],
        weight: usize,
    ) -> Result<(), LgcError> {
        let Some(batch) = transition_batch(transitions)? else {
            return Ok(());
        };
        if let Some(first) = self.buffer.front()
            && first.points.nrows() != batch.points.nrows()
        {
            return Err(LgcError::Shape {
                what: "GMM prior points (2·nx + nu)",
                expected: first.points.nrows().to_string(),
                got: batch.points.nrows().to_string(),
            });
        }
        let n = batch.points.ncols();
        let mut points = DMatrix::zeros(batch.points.nrows(), n * weight);
        for copy in 0..weight {
            points.columns_mut(copy * n, n).copy_from(&batch.points);
        }
        self.pinned = (weight > 0).then_some(PriorBatch {
            points,
            initial_state: None,
        });
        Ok(())
    }

    fn push(&mut self, batch: PriorBatch) -> Result<(), LgcError> {
        if let Some(first) = self.buffer.front()
            && first.points.nrows() != batch.points.nrows()
        {
            return Err(LgcError::Shape {
                what: "GMM prior points (2·nx + nu)",
                expected: first.points.nrows().to_string(),
                got: batch.points.nrows().to_string(),
            });
        }
        self.buffer.push_back(batch);
        // \[Q\] fixed: GPS keeps max_samples − 1 trajectories; this keeps max_samples.
        while self.buffer.len() > self.config.max_samples.max(1) {
            self.buffer.pop_front();
        }
        Ok(())
    }

    /// Adds whole trajectories (any horizon ≥ 1, possibly shorter than the optimiser's T).
    pub fn add_trajectories<'a>(
        &mut self,
        trajectories: impl IntoIterator<Item = &'a Trajectory>,
    ) -> Result<(), LgcError> {
        for tr in trajectories {
            let (nx, nu, h) = (tr.nx(), tr.nu(), tr.horizon());
            let points = DMatrix::from_fn(2 * nx + nu, h.saturating_sub(1), |j, t| {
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
            })?;
        }
        Ok(())
    }

    /// Adds loose transitions (x, u, x') that are not a full trajectory, as one buffer entry.
    pub fn add_transitions(&mut self, transitions: &[Transition]) -> Result<(), LgcError> {
        match transition_batch(transitions)? {
            Some(batch) => self.push(batch),
            None => Ok(()),
        }
    }

    /// Refits the mixture to the buffer: `K = max(2, min(max_clusters, ⌊n / min_samples_per_cluster⌋))`,
    /// warm-started from the previous mixture when K is unchanged. Returns the EM steps run.
    pub fn update(&mut self) -> Result<usize, LgcError> {
        let total = self.points();
        if total == 0 {
            return Ok(0);
        }
        let dim = self.batches().next().expect("points > 0").points.nrows();
        let mut z = DMatrix::zeros(dim, total);
        let mut col = 0;
        for b in self.batches() {
            z.columns_mut(col, b.points.ncols()).copy_from(&b.points);
            col += b.points.ncols();
        }
        let pts = Points::new(&z, z.column_mean());
        let clusters = (total / self.config.min_samples_per_cluster.max(1))
            .min(self.config.max_clusters)
            .max(2);
        let mut gmm = match self.gmm.take() {
            Some(g) if g.clusters() == clusters => g,
            _ => {
                let seed =
                    self.config.seed ^ self.initialisations.wrapping_mul(0x9E37_79B9_7F4A_7C15);
                self.initialisations += 1;
                Gmm::random_init(&pts, clusters, &mut Pcg64Mcg::seed_from_u64(seed))
            }
        };
        let steps = gmm.em(&pts, self.config.max_em_iterations)?;
        self.gmm = Some(gmm);
        Ok(steps)
    }

    /// The NIW prior for each step t = 0..T-2 of `samples` (GPS's `eval`):
    /// `μ0 = μ_mix`, `Φ = s Σ_mix`, `m = s`, `n0 = s (n − D − 2)/n`.
    ///
    /// \[Q\] fixed: n is the current number of buffered points, not the count stored
    /// at the last (re)initialisation; n0 is floored at 0 for tiny buffers.
    pub fn eval(&self, samples: &SampleSet) -> Result<Vec<NiwPrior>, LgcError> {
        let gmm = self.gmm.as_ref().ok_or_else(|| {
            LgcError::State("the GMM prior has no data; call update first".into())
        })?;
        let (nx, nu, n, horizon) = (samples.nx(), samples.nu(), samples.len(), samples.horizon());
        let dim = 2 * nx + nu;
        let steps = horizon.saturating_sub(1);
        // All query points of all steps in one matrix: column t·N + i is sample i at step t.
        let z = DMatrix::from_fn(dim, steps * n, |j, r| {
            let (t, tr) = (r / n, &samples.trajectories()[r % n]);
            if j < nx {
                tr.states[t][j]
            } else if j < nx + nu {
                tr.actions[t][j - nx]
            } else {
                tr.states[t + 1][j - nx - nu]
            }
        });
        let shift = z.column_mean();
        let (resp, _) = gmm.responsibilities(&Points::new(&z, shift.clone()))?;
        let s = self.config.strength;
        let total = self.points() as f64;
        let n0 = (s * (total - dim as f64 - 2.0) / total).max(0.0);
        Ok(gmm
            .mixtures(&resp, n, &shift)
            .into_iter()
            .map(|(mu0, sigma)| NiwPrior {
                mu0,
                phi: sigma * s,
                m: s,
                n0,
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

/// Loose transitions as one batch of points (`None` for none).
fn transition_batch(transitions: &[Transition]) -> Result<Option<PriorBatch>, LgcError> {
    let Some((x, u, _)) = transitions.first() else {
        return Ok(None);
    };
    if transitions
        .iter()
        .any(|(a, b, c)| a.len() != x.len() || b.len() != u.len() || c.len() != x.len())
    {
        return Err(LgcError::Shape {
            what: "GMM prior transitions",
            expected: format!("x and x' of {}, u of {}", x.len(), u.len()),
            got: "transitions of varying size".into(),
        });
    }
    let (nx, nu) = (x.len(), u.len());
    let points = DMatrix::from_fn(2 * nx + nu, transitions.len(), |j, i| {
        let (x, u, xn) = &transitions[i];
        if j < nx {
            x[j]
        } else if j < nx + nu {
            u[j - nx]
        } else {
            xn[j - nx - nu]
        }
    });
    Ok(Some(PriorBatch {
        points,
        initial_state: None,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffer_keeps_the_newest_max_samples_entries() {
        let mut prior = GmmPrior::new(GmmPriorConfig {
            max_samples: 3,
            ..GmmPriorConfig::default()
        });
        for k in 0..5 {
            let v = DVector::from_element(1, k as f64);
            prior.add_transitions(&[(v.clone(), v.clone(), v)]).unwrap();
        }
        assert_eq!(prior.points(), 3);
        assert_eq!(prior.buffer[0].points[(0, 0)], 2.0);
        let wide = DVector::from_element(2, 0.0);
        assert!(
            prior
                .add_transitions(&[(wide.clone(), wide.clone(), wide)])
                .is_err()
        );
        assert_eq!(prior.points(), 3);
    }

    #[test]
    fn pinned_transitions_count_their_weight_and_outlive_eviction() {
        let mut prior = GmmPrior::new(GmmPriorConfig {
            max_samples: 2,
            ..GmmPriorConfig::default()
        });
        let v = |k: f64| DVector::from_element(1, k);
        let llm = [(v(7.0), v(7.0), v(7.0)), (v(8.0), v(8.0), v(8.0))];
        prior.pin_transitions(&llm, 3).unwrap();
        assert_eq!(prior.points(), 6);
        for k in 0..5 {
            prior
                .add_transitions(&[(v(k as f64), v(0.0), v(0.0))])
                .unwrap();
        }
        // Two buffer entries of one point, plus 3 copies of 2 pinned ones.
        assert_eq!(prior.points(), 2 + 6);
        let pinned = prior.pinned.as_ref().unwrap();
        assert_eq!(
            pinned.points.row(0).iter().copied().collect::<Vec<_>>(),
            [7.0, 8.0, 7.0, 8.0, 7.0, 8.0]
        );
        // Weight 0 unpins; a wrong size is refused.
        prior.pin_transitions(&llm, 0).unwrap();
        assert_eq!(prior.points(), 2);
        let wide = DVector::from_element(2, 0.0);
        assert!(
            prior
                .pin_transitions(&[(wide.clone(), wide.clone(), wide)], 1)
                .is_err()
        );
    }

    #[test]
    fn a_tiny_buffer_still_gives_finite_priors() {
        let x = |v: f64| DVector::from_vec(vec![v, -v]);
        let u = |v: f64| DVector::from_vec(vec![0.5 * v]);
        let tr =
            Trajectory::new(vec![x(0.1), x(0.2), x(0.4)], vec![u(1.0), u(2.0), u(0.0)]).unwrap();
        let other =
            Trajectory::new(vec![x(0.3), x(0.1), x(0.0)], vec![u(-1.0), u(0.5), u(0.0)]).unwrap();
        let mut prior = GmmPrior::new(GmmPriorConfig::default());
        prior.add_trajectories([&tr, &other]).unwrap();
        assert!(prior.update().unwrap() >= 1);
        assert_eq!(prior.gmm().unwrap().clusters(), 2);
        let set = SampleSet::new(vec![tr, other]).unwrap();
        let priors = prior.eval(&set).unwrap();
        assert_eq!(priors.len(), 2);
        // 4 points in D = 5: n0 = (4 − 5 − 2)/4 < 0 is floored at 0.
        assert!(
            priors
                .iter()
                .all(|p| p.n0 == 0.0 && p.phi.iter().all(|v| v.is_finite()))
        );
        let x0 = prior.initial_state().unwrap();
        assert_eq!(x0.m, 2.0);
        assert!((x0.mu0[0] - 0.2).abs() < 1e-15);
    }
}
