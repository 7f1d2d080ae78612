//! The shipped tasks, one module each: its name, scene file, spec and the
//! scripted expert's route. Adding a task is its module here and one line
//! of the registry below.

use super::task::TaskSpec;
use crate::types::Feedback;

/// Declares the shipped tasks from one list of `Variant => module` lines:
/// each task's module (`sim/tasks/<module>.rs`), the [`TaskKind`] enum and
/// its dispatch to each module's `NAME`, `SCENE`, `spec` and `waypoint`
/// (the expert's route).
macro_rules! shipped_tasks {
    ($($variant:ident => $module:ident),+ $(,)?) => {
        $(pub mod $module;)+

        /// The shipped tasks.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum TaskKind {
            $($variant),+
        }

        impl TaskKind {
            pub const ALL: [TaskKind; [$(stringify!($variant)),+].len()] =
                [$(TaskKind::$variant),+];

            /// The task's name as the CLI and workflow files spell it.
            pub fn name(self) -> &'static str {
                match self {
                    $(TaskKind::$variant => $module::NAME),+
                }
            }

            /// The shipped scene's file name inside `scenes/`.
            pub fn scene_file(self) -> &'static str {
                match self {
                    $(TaskKind::$variant => $module::SCENE),+
                }
            }

            /// The Meta-World v1 specification of this task.
            pub fn spec(self) -> TaskSpec {
                let base = TaskSpec::meta_world(self);
                match self {
                    $(TaskKind::$variant => $module::spec(base)),+
                }
            }

            /// Where the task's scripted expert steers the TCP next.
            pub(in crate::sim) fn waypoint(self, feedback: &Feedback) -> [f64; 3] {
                match self {
                    $(TaskKind::$variant => $module::waypoint(feedback)),+
                }
            }
        }
    };
}

// The registry: one line per shipped task, its module beside this file.
shipped_tasks! {
    ButtonPress => button_press,
    DrawerClose => drawer_close,
    WindowClose => window_close,
    PandaShelf => panda_shelf,
}

impl TaskKind {
    /// How many fixed start-to-goal configurations the task has; 1 for a
    /// task whose one configuration the seed randomises (the Meta-World tasks).
    pub fn configurations(self) -> usize {
        match self {
            TaskKind::PandaShelf => panda_shelf::CONFIGURATIONS.len(),
            _ => 1,
        }
    }

    /// The spec of configuration `index` (< [`configurations`](Self::configurations)).
    pub fn spec_at(self, index: usize) -> TaskSpec {
        assert!(
            index < self.configurations(),
            "{self} has no configuration {index}"
        );
        match self {
            TaskKind::PandaShelf => panda_shelf::spec_at(self.spec(), index),
            _ => self.spec(),
        }
    }
}
