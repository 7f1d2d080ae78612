//! Trajectory optimisation under unknown dynamics (GPS's LGC).
//!
//! Pure nalgebra, `f64`, synchronous. Owns the cost model, the time-varying
//! linear-Gaussian dynamics fit with its GMM prior, the linear-Gaussian
//! controller, its initialisers (`init`) and the KL-constrained LQR update.
//! It knows nothing of MuJoCo, LLMs, the runner or the UI (only the plain
//! data of `crate::types`): it takes a [`SampleSet`] and returns a
//! controller. The algorithm follows `docs/lgc.md`; each quirk \[Q\] of
//! GPS is either kept or fixed, and the doc comment at the point of use says
//! which; the decisions are also listed here:
//!
//! | quirk | decision |
//! |---|---|
//! | log-term Hessian misses a factor 2 (§b.3) | fixed: exact Hessian by default; [`Curvature::NonNegative`] clamps its concave radial part instead (converges far better on the point-mass test) |
//! | NIW conditioning uses the empirical mean (§a.2) | kept ([`dynamics::fit_step`]) |
//! | regulariser λ·11ᵀ on S_aa (not in the spec; GPS's `sig_reg[it, it] = λ`) | kept under a prior, λI without ([`dynamics::fit_step`]) |
//! | buffer keeps `max_samples − 1` trajectories (§a.3) | fixed: keeps `max_samples` ([`GmmPrior`]) |
//! | initial cluster scatter scaled by 1/K (§a.3) | kept ([`gmm`]) |
//! | n0 from the point count at the last (re)initialisation (§a.3) | fixed: current count ([`GmmPrior::eval`]) |
//! | EM tolerance test never passes for ll < 0 (§a.3) | fixed: uses \|ll_prev\| ([`gmm`]) |
//! | x0 prior Φ' not divided by N + n0' (§a.4) | kept ([`InitialState::fit`]) |
//! | forward pass lets Σx drift asymmetric (§c) | fixed: Σx symmetrised each step ([`lqr::forward_pass`]) |
//! | time-smoothed exploration noise (§0) | not here: the caller draws ε; use white noise |
//!
//! Use, one iteration per call (the caller owns the loop, sampling and checkpoints):
//!
//! ```text
//! let controller = init::initial_controller(InitKind::Lqr, horizon, init_var, &x0, &guess)?;
//! let mut lgc = Lgc::new(LgcConfig::default(), controller, cost_sum)?;
//! lgc.add_prior_trajectories(&llm_phase_rollouts)?;          // optional extra prior data
//! loop {
//!     // u_t = lgc.controller().act(t, &x_t, &eps_t) for N rollouts -> SampleSet
//!     let report = lgc.iterate(&samples)?;                    // new controller, η, KL, timings
//!     std::fs::write(path, serde_json::to_string(&lgc)?)?;   // exact checkpoint
//! }
//! ```

pub mod controller;
pub mod cost;
mod cost_model;
pub mod dynamics;
pub mod error;
pub mod gmm;
pub mod init;
pub mod lqr;
mod obstacle_cost;
pub mod optimizer;
pub mod prior;
pub mod sample;

#[cfg(test)]
mod testing;

pub use controller::LinearGaussianController;
pub use cost::{
    ActionCost, Cost, CostSum, CostTerm, Curvature, DistanceCost, ObstacleCost, QuadraticCostModel,
    Ramp, RampKind, StateTargetCost, StepCost,
};
pub use dynamics::{InitialState, LinearDynamics, NiwPrior};
pub use error::LgcError;
pub use gmm::Gmm;
pub use init::{
    AfterReplay, HoldGuess, InitAround, InitKind, along_trajectory, initial_controller,
};
pub use lqr::{EtaSearchConfig, EtaSearchOutcome, JointMoments};
pub use obstacle_cost::signed_distance;
pub use optimizer::{FittedModel, IterationReport, IterationTimings, Lgc, LgcConfig, PriorKind};
pub use prior::{GmmPrior, GmmPriorConfig, Transition};
pub use sample::{SampleSet, Trajectory};
