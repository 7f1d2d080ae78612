//! One LGC iteration as one call: [`Lgc::iterate`] updates the GMM prior, fits
//! the dynamics and the initial state, expands the cost, adapts the step size
//! and runs the η search (GPS's `AlgorithmTrajOpt.iteration`, docs/lgc.md §0, §e).
//!
//! Owns the state carried between iterations (prior buffer and mixture, η,
//! step multiplier, previous model and controller). The loop that calls it,
//! sampling, termination and checkpoint files belong to the caller; `Lgc`
//! serialises with serde so a checkpoint restores it exactly.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::controller::LinearGaussianController;
use super::cost::{CostSum, QuadraticCostModel};
use super::dynamics::{InitialState, LinearDynamics};
use super::error::LgcError;
use super::lqr::{self, EtaSearchConfig};
use super::prior::{GmmPrior, GmmPriorConfig, Transition};
use super::sample::{SampleSet, Trajectory};
use crate::types::choice;

choice! {
    /// Which dynamics prior the regression uses.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum PriorKind {
        /// plain regularised regression (GPS's `DynamicsLR`)
        None,
        /// NIW prior from a GMM over recent transitions (GPS's `DynamicsLRPrior` + `DynamicsPriorGMM`)
        #[default]
        Gmm,
    }
}

/// Settings of the LGC optimiser; defaults are GPS's (`algorithm/config.py`, mjc_example).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LgcConfig {
    /// per-step KL bound; the total bound is ε = kl_step · step_mult · T
    pub kl_step: f64,
    pub min_step_mult: f64,
    pub max_step_mult: f64,
    /// floor on the per-dimension variance of x_0
    pub initial_state_var: f64,
    /// λ added to S_aa in the dynamics regression
    pub regularization: f64,
    pub initial_eta: f64,
    pub prior: PriorKind,
    pub gmm: GmmPriorConfig,
    pub eta_search: EtaSearchConfig,
}

impl Default for LgcConfig {
    fn default() -> Self {
        Self {
            kl_step: 0.2,
            min_step_mult: 0.01,
            max_step_mult: 10.0,
            initial_state_var: 1e-6,
            regularization: 1e-6,
            initial_eta: 1.0,
            prior: PriorKind::Gmm,
            gmm: GmmPriorConfig::default(),
            eta_search: EtaSearchConfig::default(),
        }
    }
}

/// What was fitted at one iteration: dynamics, initial state and quadratic cost model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FittedModel {
    pub dynamics: LinearDynamics,
    pub initial_state: InitialState,
    pub cost: QuadraticCostModel,
}

impl FittedModel {
    /// J(π | this model), the Laplace estimate of docs/lgc.md §c.
    pub fn estimate_cost(&self, controller: &LinearGaussianController) -> f64 {
        lqr::estimate_cost(controller, &self.dynamics, &self.initial_state, &self.cost)
    }
}

/// Wall-clock time of each part of an iteration.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct IterationTimings {
    /// buffer update and EM
    pub gmm: Duration,
    /// per-step priors, regression and initial-state fit
    pub dynamics: Duration,
    /// cost expansion and step-size adaptation
    pub cost: Duration,
    /// η search with its backward and forward passes
    pub eta_search: Duration,
}

impl IterationTimings {
    pub fn total(&self) -> Duration {
        self.gmm + self.dynamics + self.cost + self.eta_search
    }
}

/// The outcome of one [`Lgc::iterate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationReport {
    /// 0-based iteration index
    pub iteration: usize,
    /// the new controller, which should draw the next samples
    pub controller: LinearGaussianController,
    pub eta: f64,
    /// achieved KL(π_new ‖ π_old), summed over t
    pub kl: f64,
    /// ε = kl_step · step_mult · T
    pub kl_target: f64,
    /// |KL − ε| < 0.1 ε
    pub kl_converged: bool,
    /// the step multiplier used for ε
    pub step_mult: f64,
    /// J_prev − J_pred (from the second iteration on)
    pub predicted_improvement: Option<f64>,
    /// J_prev − J_act (from the second iteration on)
    pub actual_improvement: Option<f64>,
    /// Laplace estimate of the sampling controller under the new model (J_act)
    pub sampled_expected_cost: f64,
    /// Laplace estimate of the new controller under the new model
    pub expected_cost: f64,
    /// mean over samples of Σ_t ℓ_t (Monte-Carlo cost of the samples)
    pub sample_cost: f64,
    pub backward_passes: usize,
    pub em_iterations: usize,
    pub timings: IterationTimings,
}

/// The LGC optimiser's state between iterations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lgc {
    config: LgcConfig,
    cost: CostSum,
    /// the controller that draws the next samples
    controller: LinearGaussianController,
    prior: GmmPrior,
    eta: f64,
    step_mult: f64,
    iteration: usize,
    /// the model fitted at the latest iteration and the controller that drew
    /// its samples: the next iteration's step adaptation compares against them
    previous: Option<(FittedModel, LinearGaussianController)>,
}

impl Lgc {
    /// Starts from `controller` (e.g. `init_pd`/`init_lqr`) with η = initial_eta and
    /// step_mult = 1; fails when the cost's sizes do not match the controller's nx, nu.
    pub fn new(
        config: LgcConfig,
        controller: LinearGaussianController,
        cost: CostSum,
    ) -> Result<Self, LgcError> {
        cost.check_dims(controller.nx(), controller.nu())?;
        Ok(Self {
            prior: GmmPrior::new(config.gmm.clone()),
            eta: config.initial_eta,
            step_mult: 1.0,
            iteration: 0,
            previous: None,
            config,
            cost,
            controller,
        })
    }

    /// The cost being minimised.
    pub fn cost(&self) -> &CostSum {
        &self.cost
    }

    /// The controller that should draw the next samples.
    pub fn controller(&self) -> &LinearGaussianController {
        &self.controller
    }

    pub fn config(&self) -> &LgcConfig {
        &self.config
    }

    pub fn eta(&self) -> f64 {
        self.eta
    }

    pub fn step_mult(&self) -> f64 {
        self.step_mult
    }

    /// Iterations completed.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// The dynamics, initial state and cost model fitted at the latest iteration.
    pub fn latest_model(&self) -> Option<&FittedModel> {
        self.previous.as_ref().map(|(model, _)| model)
    }

    pub fn prior(&self) -> &GmmPrior {
        &self.prior
    }

    /// Feeds the GMM prior extra trajectories (any horizon, e.g. an LLM phase);
    /// they enter the buffer before the next iteration's batch.
    pub fn add_prior_trajectories<'a>(
        &mut self,
        trajectories: impl IntoIterator<Item = &'a Trajectory>,
    ) -> Result<(), LgcError> {
        let trajectories: Vec<&Trajectory> = trajectories.into_iter().collect();
        for tr in &trajectories {
            self.check_dims(tr.nx(), tr.nu())?;
        }
        self.prior.add_trajectories(trajectories)
    }

    /// Feeds the GMM prior loose transitions (x, u, x') as one buffer entry.
    pub fn add_prior_transitions(&mut self, transitions: &[Transition]) -> Result<(), LgcError> {
        for (x, u, _) in transitions {
            self.check_dims(x.len(), u.len())?;
        }
        self.prior.add_transitions(transitions)
    }

    /// Keeps `weight` copies of loose transitions in the GMM prior's data
    /// for the whole run ([`GmmPrior::pin_transitions`]).
    pub fn pin_prior_transitions(
        &mut self,
        transitions: &[Transition],
        weight: usize,
    ) -> Result<(), LgcError> {
        for (x, u, _) in transitions {
            self.check_dims(x.len(), u.len())?;
        }
        self.prior.pin_transitions(transitions, weight)
    }

    /// Replaces the controller the first samples are drawn from; only
    /// before the first iteration, and with the same shape.
    pub fn start_from(&mut self, controller: LinearGaussianController) -> Result<(), LgcError> {
        let shape = |c: &LinearGaussianController| (c.horizon(), c.nx(), c.nu());
        if self.iteration != 0 {
            return Err(LgcError::State(
                "the initial controller can only be replaced before the first iteration".into(),
            ));
        }
        if shape(&controller) != shape(&self.controller) {
            return Err(LgcError::Shape {
                what: "initial controller",
                expected: format!("{:?}", shape(&self.controller)),
                got: format!("{:?}", shape(&controller)),
            });
        }
        self.controller = controller;
        Ok(())
    }

    fn check_dims(&self, nx: usize, nu: usize) -> Result<(), LgcError> {
        let c = &self.controller;
        if (nx, nu) != (c.nx(), c.nu()) {
            return Err(LgcError::Shape {
                what: "prior data against the controller",
                expected: format!("nx {}, nu {}", c.nx(), c.nu()),
                got: format!("nx {nx}, nu {nu}"),
            });
        }
        Ok(())
    }

    fn check_shapes(&self, samples: &SampleSet) -> Result<(), LgcError> {
        let c = &self.controller;
        if (samples.horizon(), samples.nx(), samples.nu()) != (c.horizon(), c.nx(), c.nu()) {
            return Err(LgcError::Shape {
                what: "samples against the controller",
                expected: format!("T {}, nx {}, nu {}", c.horizon(), c.nx(), c.nu()),
                got: format!(
                    "T {}, nx {}, nu {}",
                    samples.horizon(),
                    samples.nx(),
                    samples.nu()
                ),
            });
        }
        if samples.len() < 2 {
            return Err(LgcError::TooFewSamples {
                needed: 2,
                got: samples.len(),
            });
        }
        Ok(())
    }

    /// One GPS iteration on samples drawn with [`Lgc::controller`]. On error the
    /// state is left as it was.
    ///
    /// Step adaptation (from the second iteration): `J_prev = J(π_prev | prev)`,
    /// `J_pred = J(π_cur | prev)`, `J_act = J(π_cur | cur)`; `mult = pred/(2 max(1e-4, pred − act))`
    /// clipped to [0.1, 5] (hard-coded in GPS), then `step_mult ← clip(mult·step_mult, min, max)`.
    pub fn iterate(&mut self, samples: &SampleSet) -> Result<IterationReport, LgcError> {
        self.check_shapes(samples)?;
        let mut timings = IterationTimings::default();
        let clock = Instant::now();
        let mut prior = self.prior.clone();
        let mut em_iterations = 0;
        if self.config.prior == PriorKind::Gmm {
            prior.add_trajectories(samples.trajectories())?;
            em_iterations = prior.update()?;
        }
        timings.gmm = clock.elapsed();

        let clock = Instant::now();
        let (step_priors, x0_prior) = match self.config.prior {
            PriorKind::Gmm => (Some(prior.eval(samples)?), prior.initial_state()),
            PriorKind::None => (None, None),
        };
        let dynamics =
            LinearDynamics::fit(samples, step_priors.as_deref(), self.config.regularization)?;
        let initial_state =
            InitialState::fit(samples, self.config.initial_state_var, x0_prior.as_ref());
        timings.dynamics = clock.elapsed();

        let clock = Instant::now();
        let (cost, raw) = QuadraticCostModel::expand(&self.cost, samples);
        let model = FittedModel {
            dynamics,
            initial_state,
            cost,
        };
        let sampled_expected_cost = model.estimate_cost(&self.controller);
        let mut step_mult = self.step_mult;
        let (mut predicted, mut actual) = (None, None);
        if let Some((prev_model, prev_controller)) = &self.previous {
            let j_prev = prev_model.estimate_cost(prev_controller);
            let j_pred = prev_model.estimate_cost(&self.controller);
            let (pred, act) = (j_prev - j_pred, j_prev - sampled_expected_cost);
            let mult = (pred / (2.0 * (pred - act).max(1e-4))).clamp(0.1, 5.0);
            step_mult =
                (mult * step_mult).clamp(self.config.min_step_mult, self.config.max_step_mult);
            predicted = Some(pred);
            actual = Some(act);
        }
        timings.cost = clock.elapsed();

        let clock = Instant::now();
        let target = self.config.kl_step * step_mult * samples.horizon() as f64;
        let outcome = lqr::eta_search(
            &model.dynamics,
            &model.initial_state,
            &model.cost,
            &self.controller,
            self.eta,
            target,
            &self.config.eta_search,
        )?;
        let expected_cost = model.estimate_cost(&outcome.controller);
        timings.eta_search = clock.elapsed();

        let report = IterationReport {
            iteration: self.iteration,
            controller: outcome.controller.clone(),
            eta: outcome.eta,
            kl: outcome.kl,
            kl_target: target,
            kl_converged: outcome.converged,
            step_mult,
            predicted_improvement: predicted,
            actual_improvement: actual,
            sampled_expected_cost,
            expected_cost,
            sample_cost: raw.iter().map(|c| c.iter().sum::<f64>()).sum::<f64>() / raw.len() as f64,
            backward_passes: outcome.backward_passes,
            em_iterations,
            timings,
        };
        let sampler = std::mem::replace(&mut self.controller, outcome.controller);
        self.previous = Some((model, sampler));
        self.prior = prior;
        self.eta = outcome.eta;
        self.step_mult = step_mult;
        self.iteration += 1;
        Ok(report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lgc::cost::{ActionCost, CostTerm, Ramp, StateTargetCost};
    use crate::lgc::prior::Transition;
    use crate::lgc::sample::Trajectory;
    use nalgebra::{DMatrix, DVector};

    const NX: usize = 4;
    const NU: usize = 2;
    const T: usize = 12;

    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }

    fn rollouts(c: &LinearGaussianController, seed: u64) -> SampleSet {
        let mut r = Rng(seed);
        let a = DMatrix::from_fn(NX, NX, |i, j| {
            if i == j {
                0.95
            } else {
                0.05 * ((i + 2 * j) % 3) as f64
            }
        });
        let b = DMatrix::from_fn(NX, NU, |i, j| 0.1 + 0.05 * ((i + j) % 2) as f64);
        let trajs = (0..5)
            .map(|_| {
                let mut x = DVector::from_fn(NX, |_, _| 1.0 + 0.01 * r.uniform());
                let (mut xs, mut us) = (vec![], vec![]);
                for t in 0..T {
                    let u = c.act(t, &x, &DVector::from_fn(NU, |_, _| 1.7 * r.uniform()));
                    let next = &a * &x + &b * &u + DVector::from_fn(NX, |_, _| 0.01 * r.uniform());
                    xs.push(std::mem::replace(&mut x, next));
                    us.push(u);
                }
                Trajectory::new(xs, us).unwrap()
            })
            .collect();
        SampleSet::new(trajs).unwrap()
    }

    fn fresh(prior: PriorKind) -> Lgc {
        let cost = CostSum::new(vec![
            CostTerm::StateTarget(StateTargetCost {
                weights: DVector::from_element(NX, 0.5),
                target: DVector::zeros(NX),
                ramp: Ramp::default(),
            }),
            CostTerm::Action(ActionCost::uniform(NU, 0.01)),
        ]);
        let controller = LinearGaussianController::new(
            vec![DMatrix::zeros(NU, NX); T],
            vec![DVector::zeros(NU); T],
            vec![DMatrix::identity(NU, NU); T],
        )
        .unwrap();
        let config = LgcConfig {
            prior,
            gmm: GmmPriorConfig {
                min_samples_per_cluster: 10,
                ..GmmPriorConfig::default()
            },
            ..LgcConfig::default()
        };
        Lgc::new(config, controller, cost).unwrap()
    }

    fn strip(mut r: IterationReport) -> IterationReport {
        r.timings = IterationTimings::default();
        r
    }

    #[test]
    fn config_keys_default_to_gps_values() {
        let c: LgcConfig = serde_json::from_str(r#"{"kl_step": 0.5, "gmm": {"seed": 7}}"#).unwrap();
        assert_eq!(c.kl_step, 0.5);
        assert_eq!(c.gmm.seed, 7);
        assert_eq!(c.gmm.max_clusters, 20);
        assert_eq!(
            (c.min_step_mult, c.max_step_mult, c.prior),
            (0.01, 10.0, PriorKind::Gmm)
        );
        let err = serde_json::from_str::<LgcConfig>(r#"{"kl_stepp": 0.5}"#).unwrap_err();
        assert!(
            err.to_string().starts_with("unknown field `kl_stepp`"),
            "{err}"
        );
    }

    #[test]
    fn state_and_reports_cross_threads() {
        fn send_sync<T: Send + Sync + 'static>() {}
        send_sync::<Lgc>();
        send_sync::<IterationReport>();
        send_sync::<LgcError>();
    }

    #[test]
    fn checkpoint_round_trip_resumes_identically() {
        let mut a = fresh(PriorKind::Gmm);
        let first = a.iterate(&rollouts(a.controller(), 1)).unwrap();
        assert!(first.predicted_improvement.is_none());
        let json = serde_json::to_string(&a).unwrap();
        let mut b: Lgc = serde_json::from_str(&json).unwrap();
        assert_eq!(a, b);
        let samples = rollouts(a.controller(), 2);
        let ra = strip(a.iterate(&samples).unwrap());
        let rb = strip(b.iterate(&samples).unwrap());
        assert_eq!(ra, rb);
        assert!(ra.predicted_improvement.is_some() && ra.actual_improvement.is_some());
        assert_eq!(a.iteration(), 2);
    }

    #[test]
    fn iterations_lower_the_cost_with_and_without_prior() {
        for prior in [PriorKind::Gmm, PriorKind::None] {
            let mut lgc = fresh(prior);
            let mut reports = vec![];
            for seed in 0..4 {
                reports.push(lgc.iterate(&rollouts(lgc.controller(), 10 + seed)).unwrap());
            }
            let first = reports[0].sample_cost;
            let last = reports[3].sample_cost;
            assert!(last < 0.5 * first, "{prior:?}: {first} → {last}");
            assert!(reports.iter().all(|r| r.kl_converged), "{prior:?}");
        }
    }

    #[test]
    fn prior_accepts_short_trajectories_and_loose_transitions() {
        let mut lgc = fresh(PriorKind::Gmm);
        let extra = rollouts(lgc.controller(), 7);
        let short = Trajectory::new(
            extra.trajectories()[0].states[..5].to_vec(),
            extra.trajectories()[0].actions[..5].to_vec(),
        )
        .unwrap();
        lgc.add_prior_trajectories([&short]).unwrap();
        let tr = &extra.trajectories()[1];
        let loose: Vec<Transition> = (0..3)
            .map(|t| {
                (
                    tr.states[t].clone(),
                    tr.actions[t].clone(),
                    tr.states[t + 1].clone(),
                )
            })
            .collect();
        lgc.add_prior_transitions(&loose).unwrap();
        assert_eq!(lgc.prior().points(), 4 + 3);
        let wrong = (
            DVector::zeros(NX + 1),
            DVector::zeros(NU),
            DVector::zeros(NX + 1),
        );
        assert!(lgc.add_prior_transitions(&[wrong]).is_err());
        let report = lgc.iterate(&rollouts(lgc.controller(), 8)).unwrap();
        assert_eq!(lgc.prior().points(), 7 + 5 * (T - 1));
        assert!(report.em_iterations > 0);
    }

    #[test]
    fn a_failed_iteration_leaves_the_state_unchanged() {
        let mut lgc = fresh(PriorKind::Gmm);
        lgc.iterate(&rollouts(lgc.controller(), 1)).unwrap();
        let before = lgc.clone();
        let short =
            SampleSet::new(rollouts(lgc.controller(), 2).trajectories()[..1].to_vec()).unwrap();
        assert_eq!(
            lgc.iterate(&short).unwrap_err(),
            LgcError::TooFewSamples { needed: 2, got: 1 }
        );
        assert_eq!(lgc, before);
    }
}
