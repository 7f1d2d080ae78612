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
//! The workflow composes the leaves' own config types (`llm`'s `[llm]` and
//! `[prompts]`, `lgc`'s enums and defaults, `sim`'s shipped tasks) and
//! owns only the whole, `[task]` with its custom parts, `[cost]`, `[lqr]`
//! and `[run]`. It never touches MuJoCo (scenes are inspected through
//! [`SceneInspector`]) and knows nothing of `runner`.

mod custom_keys;
mod error;
mod explain;
mod load;
mod origin;
mod schema;
mod task;
mod validate;

pub use crate::lgc::{AfterReplay, Curvature, InitAround, InitKind, PriorKind, RampKind};
pub use crate::llm::{Constrain, LlmConfig, Memory, PromptsConfig, Provider};
pub use crate::types::GoalAxis;
pub use error::{Location, WorkflowError};
pub use load::{Overrides, load};
pub use origin::{Origin, Origins};
pub use schema::{
    CostConfig, CustomTask, LqrConfig, Method, RunConfig, TaskConfig, TaskKind, Workflow,
};
pub use validate::{SceneInspector, check, validate};

/// The leaves of a TOML table as (dotted key, value), depth first in the
/// table's order: `[lqr] prior_ratio = 1` and `"lqr.prior_ratio" = 1` are
/// both `lqr.prior_ratio`. Experiment files, `crto compare`'s pooling check
/// and [`Workflow::differences`] compare workflows leaf by leaf.
pub fn leaves(table: &toml::Table) -> Vec<(String, &toml::Value)> {
    fn walk<'a>(prefix: &str, table: &'a toml::Table, out: &mut Vec<(String, &'a toml::Value)>) {
        for (k, v) in table {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => walk(&key, t, out),
                _ => out.push((key, v)),
            }
        }
    }
    let mut out = Vec::new();
    walk("", table, &mut out);
    out
}
