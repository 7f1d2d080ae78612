use super::{Action, Feedback, TaskKind};
pub fn expert_action(_task: TaskKind, _f: &Feedback) -> Action {
    [0.0; 4]
}
