//! The workflow file: its schema, its layered loading and its validation.
//!
//! A workflow is a TOML file (DESIGN.md section 3). [`load`] merges, lowest
//! first, the built-in defaults, the files named by `extends`, the file
//! itself, `CRTO_*` environment variables and `--set key.path=value`
//! overrides into one [`Workflow`] whose paths are absolute. [`validate`]
//! then checks what the schema cannot: ranges, keys required by the method
//! or task kind, referenced files and the scene's sites (through a
//! [`SceneInspector`], so this module never touches MuJoCo).
//!
//! This module knows nothing of `sim`, `llm`, `lgc` or `runner`; they receive
//! the parts of a `Workflow` they need.

mod error;
mod load;
mod origin;
mod schema;
mod validate;

pub use error::{Location, WorkflowError};
pub use load::{Overrides, load};
pub use origin::{Origin, Origins};
pub use schema::{
    AfterReplay, Constrain, CostConfig, Curvature, CustomTask, GoalAxis, InitKind, LlmConfig,
    LqrConfig, Memory, Method, PriorKind, PromptsConfig, Provider, Ramp, RunConfig, TaskConfig,
    TaskKind, Workflow,
};
pub use validate::{SceneInspector, check, validate};
