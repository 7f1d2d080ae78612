//! Plain data every layer shares: the action, the step's feedback (with
//! the arm's clearance from obstacles), an axis-aligned box and the goal
//! axis, plus [`Choice`], the one source of an enum's spellings. No
//! behaviour beyond accessors; `sim` produces these values, `llm` renders
//! them, `runner` records them, and none of them has to know the others.

use serde::{Deserialize, Serialize};

/// Declares a fieldless enum and implements [`Choice`] for it from the
/// same variant list, so the list of values is written once.
macro_rules! choice {
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis enum $name {
            $( $(#[$vmeta])* $variant ),+
        }

        impl $crate::types::Choice for $name {
            const ALL: &'static [Self] = &[$($name::$variant),+];
        }
    };
}
pub(crate) use choice;

/// A control: `[dx, dy, dz, grip]`, each in [-1, 1] (clipped if outside).
pub type Action = [f64; 4];

/// What one step reports: the paper's feedback message (eq. 6) plus the
/// positions the optimiser's state and cost need.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Feedback {
    /// Control steps taken since reset (0 for the reset feedback).
    pub step: usize,
    /// Arm joint angles right_j0..right_j6 (rad).
    pub qpos: [f64; 7],
    /// Arm joint velocities (rad/s).
    pub qvel: [f64; 7],
    /// Meta-World v1 reward.
    pub reward: f64,
    /// TCP to object distance (m).
    pub reach_dist: f64,
    /// Object to goal distance along the task axis (m).
    pub goal_dist: f64,
    /// goalDist <= the task's threshold.
    pub success: bool,
    /// TCP position (mean of the task's TCP sites).
    pub tcp: [f64; 3],
    /// Object position.
    pub object: [f64; 3],
    /// Goal position.
    pub goal: [f64; 3],
    /// The hand's mocap target after the step. It integrates the actions and
    /// can run ahead of a blocked hand, so it is part of the system's state.
    pub hand_target: [f64; 3],
    /// The arm's contact with the task's obstacles; `None` for a task that
    /// declares none (all three Meta-World tasks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clearance: Option<Clearance>,
}

/// How close the arm is to the task's obstacles after a step, from
/// MuJoCo's contacts (obstacle geoms carry a margin, so pairs nearer than it
/// are reported before they touch).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Clearance {
    /// Arm-obstacle geom pairs that touch (signed distance < 0).
    pub contacts: u32,
    /// The deepest penetration among them (m), 0 without contact.
    pub depth: f64,
    /// The smallest arm-obstacle distance (m), capped at the obstacles'
    /// margin: the margin means "nothing nearer than that".
    pub distance: f64,
    /// Whether the arm has touched an obstacle at any step since reset.
    pub collided: bool,
}

/// An axis-aligned box in the world frame: its centre and half-sizes (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    pub center: [f64; 3],
    pub half: [f64; 3],
}

impl Feedback {
    /// The 14-D joint state the LLM sees: 7 angles then 7 velocities.
    pub fn joint_state(&self) -> [f64; 14] {
        let mut x = [0.0; 14];
        x[..7].copy_from_slice(&self.qpos);
        x[7..].copy_from_slice(&self.qvel);
        x
    }
}

choice! {
    /// Along which axis goalDist is measured, or the full 3-D distance.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum GoalAxis {
        X,
        Y,
        Z,
        /// The full 3-D distance.
        All,
    }
}

impl GoalAxis {
    /// The coordinate index, or `None` for the full distance.
    pub fn index(self) -> Option<usize> {
        match self {
            GoalAxis::X => Some(0),
            GoalAxis::Y => Some(1),
            GoalAxis::Z => Some(2),
            GoalAxis::All => None,
        }
    }
}

/// An enum whose values a workflow spells as strings. The spellings are the
/// enum's own serde names, so error messages and documentation cannot drift
/// from what the file loader accepts. Implemented by [`choice!`].
pub trait Choice: Sized + Copy + Serialize + 'static {
    /// Every value, in declaration order.
    const ALL: &'static [Self];

    /// The value as a workflow file spells it.
    fn spelling(self) -> String {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::String(s)) => s,
            other => unreachable!("a choice enum serialises to a string, not {other:?}"),
        }
    }

    /// Every spelling, in declaration order.
    fn spellings() -> Vec<String> {
        Self::ALL.iter().map(|v| v.spelling()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spellings_are_serde_names() {
        assert_eq!(GoalAxis::spellings(), ["x", "y", "z", "all"]);
        assert_eq!(GoalAxis::All.spelling(), "all");
    }
}
