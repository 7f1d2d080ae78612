//! The statistics behind `crto compare`'s table: a mean over seeds with its
//! 95 % percentile-bootstrap confidence interval, the paired per-seed
//! difference between two methods, the area under the success curve and
//! the iterations a run needs to reach a success threshold.
//!
//! Pure functions of numbers: no IO, and deterministic (every bootstrap
//! draws from a `Pcg64Mcg` seeded with [`Bootstrap::seed`], so the same
//! values always give the same interval).
//!
//! Conventions, shared by every caller:
//! - a *success curve* is the success rate at iterations 1..=N, one value
//!   per iteration in [0, 1], in order; iteration 0 (the batch drawn before
//!   any update) is not part of it;
//! - a *seed* is the run's `seed`; the same seed gives the same object
//!   position, so two methods are compared seed by seed.

use std::collections::BTreeMap;
use std::fmt;

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;
use rand_pcg::rand_core::Rng;

/// How a bootstrap interval is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bootstrap {
    /// B, the number of resamples (each of n values drawn with replacement).
    pub resamples: usize,
    /// Seed of the resampling RNG.
    pub seed: u64,
    /// Coverage of the interval, e.g. 0.95.
    pub level: f64,
}

impl Default for Bootstrap {
    /// B = 10 000, seed 0, 95 %.
    fn default() -> Bootstrap {
        Bootstrap {
            resamples: 10_000,
            seed: 0,
            level: 0.95,
        }
    }
}

/// A mean over seeds and its bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Values the estimate is made of.
    pub n: usize,
    /// Their exact mean.
    pub mean: f64,
    /// Lower and upper bound of the percentile-bootstrap interval.
    pub lo: f64,
    pub hi: f64,
}

impl fmt::Display for Estimate {
    /// `0.733 [0.600, 0.867]`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.3} [{:.3}, {:.3}]", self.mean, self.lo, self.hi)
    }
}

/// Input the statistics refuse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    #[error("no values: a mean over seeds needs at least one run")]
    Empty,
    #[error("value {value} at position {index} is not finite")]
    NotFinite { index: usize, value: f64 },
    #[error("success rate {value} at iteration {iteration} is outside [0, 1]")]
    NotARate { iteration: usize, value: f64 },
    #[error("seed {seed} appears twice in one method's runs; pass one run per seed")]
    DuplicateSeed { seed: u64 },
    #[error("the two methods share no seed, so there is no paired difference")]
    NoCommonSeed,
    #[error("bootstrap settings: {0}")]
    Settings(&'static str),
}

fn check_finite(values: &[f64]) -> Result<(), StatsError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(StatsError::NotFinite {
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// The arithmetic mean; `None` for no values.
pub fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// A uniform index in 0..n (rejection sampling, so exactly uniform).
fn index(rng: &mut Pcg64Mcg, n: usize) -> usize {
    let n = n as u64;
    // The largest multiple of n that fits; draws at or above it are redrawn.
    let zone = u64::MAX - (u64::MAX % n);
    loop {
        let r = rng.next_u64();
        if r < zone {
            return (r % n) as usize;
        }
    }
}

/// The 1-based rank of the `q` quantile among `b` sorted values by the
/// inverse of the empirical distribution function: the smallest r with
/// r / b >= q.
fn quantile_rank(q: f64, b: usize) -> usize {
    // The tolerance keeps 0.025 * 10_000 at rank 250, not 251.
    ((q * b as f64 - 1e-9).ceil() as usize).clamp(1, b)
}

/// The mean of `values` and its percentile-bootstrap interval: B resample
/// means (n values drawn with replacement each), sorted; the bounds are
/// their `(1 - level) / 2` and `(1 + level) / 2` quantiles, each the
/// smallest resample mean whose empirical distribution function reaches
/// the level (so with B = 10 000 and 95 %: the 250th and the 9 750th
/// smallest). One value gives the interval [x, x].
pub fn mean_ci(values: &[f64], boot: &Bootstrap) -> Result<Estimate, StatsError> {
    if values.is_empty() {
        return Err(StatsError::Empty);
    }
    check_finite(values)?;
    if boot.resamples == 0 {
        return Err(StatsError::Settings("resamples must be at least 1"));
    }
    if !(boot.level > 0.0 && boot.level < 1.0) {
        return Err(StatsError::Settings(
            "level must lie strictly between 0 and 1",
        ));
    }
    let n = values.len();
    let mut rng = Pcg64Mcg::seed_from_u64(boot.seed);
    let mut means: Vec<f64> = (0..boot.resamples)
        .map(|_| (0..n).map(|_| values[index(&mut rng, n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let tail = (1.0 - boot.level) / 2.0;
    let b = boot.resamples;
    Ok(Estimate {
        n,
        mean: mean(values).expect("values is not empty"),
        lo: means[quantile_rank(tail, b) - 1],
        hi: means[quantile_rank(1.0 - tail, b) - 1],
    })
}

/// The paired difference `a - b` of two methods, seed by seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Paired {
    /// The seeds both methods ran, ascending.
    pub seeds: Vec<u64>,
    /// `a - b` per seed, in `seeds` order.
    pub differences: Vec<f64>,
    /// Mean difference and its bootstrap interval over `seeds`.
    pub estimate: Estimate,
    /// Seeds only one side ran (left out of the difference).
    pub only_a: Vec<u64>,
    pub only_b: Vec<u64>,
}

fn by_seed(runs: &[(u64, f64)]) -> Result<BTreeMap<u64, f64>, StatsError> {
    let mut out = BTreeMap::new();
    for (i, &(seed, value)) in runs.iter().enumerate() {
        if !value.is_finite() {
            return Err(StatsError::NotFinite { index: i, value });
        }
        if out.insert(seed, value).is_some() {
            return Err(StatsError::DuplicateSeed { seed });
        }
    }
    Ok(out)
}

/// Matches two methods' `(seed, value)` runs by seed and bootstraps the
/// mean of the per-seed differences `a - b` (the pairs are resampled, so
/// the interval keeps what the seeds share). Seeds only one side has are
/// listed, not used.
pub fn paired_difference(
    a: &[(u64, f64)],
    b: &[(u64, f64)],
    boot: &Bootstrap,
) -> Result<Paired, StatsError> {
    let a = by_seed(a)?;
    let b = by_seed(b)?;
    let seeds: Vec<u64> = a.keys().filter(|s| b.contains_key(s)).copied().collect();
    if seeds.is_empty() {
        return Err(StatsError::NoCommonSeed);
    }
    let differences: Vec<f64> = seeds.iter().map(|s| a[s] - b[s]).collect();
    Ok(Paired {
        estimate: mean_ci(&differences, boot)?,
        only_a: a.keys().filter(|s| !b.contains_key(s)).copied().collect(),
        only_b: b.keys().filter(|s| !a.contains_key(s)).copied().collect(),
        seeds,
        differences,
    })
}

fn check_curve(curve: &[f64]) -> Result<(), StatsError> {
    if curve.is_empty() {
        return Err(StatsError::Empty);
    }
    match curve.iter().position(|v| !(0.0..=1.0).contains(v)) {
        Some(i) => Err(StatsError::NotARate {
            iteration: i + 1,
            value: curve[i],
        }),
        None => Ok(()),
    }
}

/// Area under a success curve (iterations 1..=N), normalised by N: the
/// mean success rate over those iterations,
/// `AUC = (1/N) * sum_{k=1..N} s_k`, which is the area under the step
/// function that holds `s_k` on (k-1, k], divided by the N iterations. It
/// lies in [0, 1]: 1 means success 1 from the first update on, and a run
/// that gets there sooner scores higher.
pub fn success_auc(curve: &[f64]) -> Result<f64, StatsError> {
    check_curve(curve)?;
    Ok(mean(curve).expect("the curve is not empty"))
}

/// The first iteration k >= 1 whose success rate is at least `threshold`,
/// `None` when no iteration of the curve (iterations 1..=N) reaches it.
pub fn iterations_to(curve: &[f64], threshold: f64) -> Result<Option<usize>, StatsError> {
    check_curve(curve)?;
    Ok(curve.iter().position(|&s| s >= threshold).map(|i| i + 1))
}

/// Iterations to a success threshold over seeds.
///
/// A seed that never reaches it is *censored*: all we know is that it needs
/// more than its N iterations. Two summaries are given and the report names
/// which it shows:
/// - `reached`: the mean and interval over the seeds that reached it only
///   (optimistic: it forgets the censored seeds), with `k/n reached`;
/// - `censored`: every seed, a never-reached one counted as N + 1 (its own
///   curve's N). That makes the mean a lower bound whenever a seed is
///   censored, and it is what a paired difference between methods uses.
#[derive(Debug, Clone, PartialEq)]
pub struct ItersTo {
    pub threshold: f64,
    /// Per seed, in input order: the first iteration reaching it, if any.
    pub per_seed: Vec<Option<usize>>,
    /// Seeds that reached it (k of `k/n reached`).
    pub reached_count: usize,
    /// Over the seeds that reached it; `None` when none did.
    pub reached: Option<Estimate>,
    /// Over all seeds, never-reached counted as N + 1.
    pub censored: Estimate,
}

impl ItersTo {
    /// Seeds in all (n of `k/n reached`).
    pub fn seeds(&self) -> usize {
        self.per_seed.len()
    }
}

impl fmt::Display for ItersTo {
    /// `2.500 [2.000, 3.000] (4/5 reached; mean over those; never-reached
    /// as N+1: 3.000 [2.200, 3.800])`, or with every seed reaching it
    /// `2.500 [2.000, 3.000] (5/5 reached)`, or `never (0/5 reached)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (k, n) = (self.reached_count, self.seeds());
        match self.reached {
            None => write!(f, "never ({k}/{n} reached)"),
            Some(r) if k == n => write!(f, "{r} ({k}/{n} reached)"),
            Some(r) => write!(
                f,
                "{r} ({k}/{n} reached; mean over those; never-reached as N+1: {})",
                self.censored
            ),
        }
    }
}

/// The value a curve contributes to a censored mean or a paired
/// difference of iterations to `threshold`: the first iteration reaching
/// it, else N + 1.
pub fn iterations_to_censored(curve: &[f64], threshold: f64) -> Result<f64, StatsError> {
    Ok(iterations_to(curve, threshold)?.unwrap_or(curve.len() + 1) as f64)
}

/// [`ItersTo`] of one method's success curves, one per seed.
pub fn iterations_to_over_seeds(
    curves: &[&[f64]],
    threshold: f64,
    boot: &Bootstrap,
) -> Result<ItersTo, StatsError> {
    if curves.is_empty() {
        return Err(StatsError::Empty);
    }
    let per_seed = curves
        .iter()
        .map(|c| iterations_to(c, threshold))
        .collect::<Result<Vec<_>, _>>()?;
    let reached_values: Vec<f64> = per_seed.iter().flatten().map(|&k| k as f64).collect();
    let censored_values: Vec<f64> = per_seed
        .iter()
        .zip(curves)
        .map(|(k, c)| k.unwrap_or(c.len() + 1) as f64)
        .collect();
    Ok(ItersTo {
        threshold,
        reached_count: reached_values.len(),
        reached: if reached_values.is_empty() {
            None
        } else {
            Some(mean_ci(&reached_values, boot)?)
        },
        censored: mean_ci(&censored_values, boot)?,
        per_seed,
    })
}

#[cfg(test)]
mod tests;
