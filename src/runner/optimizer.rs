//! The seam between the LQR loop and the trajectory optimiser: what
//! [`run_loop`](super::lgc_phase::run_loop) and its [`Checkpoint`] need
//! from an optimiser, so that another member of GPS's family (iLQR, MDGPS)
//! can be added beside KL-LQR without copying the executor. KL-LQR
//! ([`Lgc`]) is the one implementation.

use nalgebra::DVector;
use serde::Serialize;
use serde::de::DeserializeOwned;

use super::rollout::{ACTION_DIM, Policy, State};
use crate::lgc::{Lgc, LgcError, LinearGaussianController, SampleSet, Transition};
use crate::types::Action;

/// What one update reports, in the units of `iterations.csv`. An optimiser
/// without a quantity (a KL bound, a dual variable) reports NaN for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Update {
    /// Mean over the samples of their summed cost.
    pub sample_cost: f64,
    /// The new controller's cost under the fitted model.
    pub expected_cost: f64,
    pub eta: f64,
    pub kl: f64,
    pub kl_target: f64,
    pub step_mult: f64,
    /// Seconds spent fitting the model (dynamics and prior).
    pub fit_s: f64,
    /// Seconds spent improving the controller.
    pub optimize_s: f64,
}

/// A trajectory optimiser under unknown dynamics, one update per LQR-loop
/// iteration. Its whole state serialises: a checkpoint is the optimiser
/// itself, so a resumed run continues exactly.
pub trait TrajectoryOptimizer: Clone + Serialize + DeserializeOwned + Send {
    /// The time-varying linear-Gaussian controller the next samples are
    /// drawn from (`controller.json`).
    fn controller(&self) -> &LinearGaussianController;

    /// Adds transitions from outside the loop (the LLM phase's) to the
    /// optimiser's dynamics prior.
    fn add_prior_transitions(&mut self, transitions: &[Transition]) -> Result<(), LgcError>;

    /// Keeps `weight` copies of transitions from outside the loop in the
    /// dynamics prior for the whole run (`lqr.llm_prior_weight`).
    fn pin_prior_transitions(
        &mut self,
        transitions: &[Transition],
        weight: usize,
    ) -> Result<(), LgcError>;

    /// Replaces the controller the first samples are drawn from; only
    /// before the first update (`lqr.init_around = "llm"`).
    fn start_from(&mut self, controller: LinearGaussianController) -> Result<(), LgcError>;

    /// Fits the model to `samples` and improves the controller. On error
    /// the optimiser is left as it was.
    fn update(&mut self, samples: &SampleSet) -> Result<Update, LgcError>;

    /// The current step-size multiplier (reported for a skipped update).
    fn step_mult(&self) -> f64;
}

impl TrajectoryOptimizer for Lgc {
    fn controller(&self) -> &LinearGaussianController {
        Lgc::controller(self)
    }

    fn add_prior_transitions(&mut self, transitions: &[Transition]) -> Result<(), LgcError> {
        Lgc::add_prior_transitions(self, transitions)
    }

    fn pin_prior_transitions(
        &mut self,
        transitions: &[Transition],
        weight: usize,
    ) -> Result<(), LgcError> {
        Lgc::pin_prior_transitions(self, transitions, weight)
    }

    fn start_from(&mut self, controller: LinearGaussianController) -> Result<(), LgcError> {
        Lgc::start_from(self, controller)
    }

    fn update(&mut self, samples: &SampleSet) -> Result<Update, LgcError> {
        let report = self.iterate(samples)?;
        let timings = report.timings;
        Ok(Update {
            sample_cost: report.sample_cost,
            expected_cost: report.expected_cost,
            eta: report.eta,
            kl: report.kl,
            kl_target: report.kl_target,
            step_mult: report.step_mult,
            fit_s: (timings.gmm + timings.dynamics).as_secs_f64(),
            optimize_s: (timings.cost + timings.eta_search).as_secs_f64(),
        })
    }

    fn step_mult(&self) -> f64 {
        Lgc::step_mult(self)
    }
}

/// A linear-Gaussian controller as a rollout policy.
pub struct LgcPolicy<'a>(pub &'a LinearGaussianController);

impl Policy for LgcPolicy<'_> {
    fn act(&self, t: usize, x: &State, noise: &[f64; ACTION_DIM]) -> Action {
        let u = self.0.act(
            t,
            &DVector::from_column_slice(x),
            &DVector::from_column_slice(noise),
        );
        [u[0], u[1], u[2], u[3]]
    }
}
