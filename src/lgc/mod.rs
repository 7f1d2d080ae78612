//! Trajectory optimisation under unknown dynamics (GPS's LGC).
//!
//! Pure nalgebra, `f64`, synchronous. Owns the cost model, the time-varying
//! linear-Gaussian dynamics fit with its GMM prior, the linear-Gaussian
//! controller and the KL-constrained LQR update. It knows nothing of MuJoCo,
//! LLMs, the runner or the UI: it takes a [`SampleSet`] and returns a
//! controller. The algorithm follows `shared/GPS-SPEC.md`; each quirk [Q] of
//! GPS is either kept or fixed, and the doc comment at the point of use says
//! which.

pub mod controller;
pub mod cost;
pub mod dynamics;
pub mod error;
pub mod gmm;
pub mod lqr;
pub mod optimizer;
pub mod prior;
pub mod sample;

pub use controller::{LinearGaussianController, LqrInitConfig, PdInitConfig};
pub use cost::{
    ActionCost, Cost, CostSum, CostTerm, DistanceCost, QuadraticCostModel, Ramp, RampKind,
    StateTargetCost, StepCost,
};
pub use dynamics::{InitialState, LinearDynamics, NiwPrior};
pub use error::LgcError;
pub use gmm::Gmm;
pub use lqr::{EtaSearchConfig, EtaSearchOutcome, JointMoments};
pub use optimizer::{FittedModel, IterationReport, IterationTimings, Lgc, LgcConfig, PriorKind};
pub use prior::{GmmPrior, GmmPriorConfig, Transition};
pub use sample::{SampleSet, Trajectory};
