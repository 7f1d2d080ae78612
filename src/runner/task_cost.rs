//! The paper's task cost, eq. (11), on the optimiser's state:
//! `l = w_u |u|^2 + w_reach l(d_reach) + w_goal l(d_goal)` with
//! `l(d) = l1 d^2 + l2 log(d^2 + alpha)`, where `d_reach = |tcp - object|`
//! and `d_goal` is the object's distance to the goal along the task's axis
//! (or in full); for a task with obstacles, plus `w_collision` times the
//! TCP's obstacle penalty (`lgc::ObstacleCost`, a smooth surrogate for the
//! arm's contacts).

use nalgebra::{DMatrix, DVector};

use super::rollout::{ACTION_DIM, OBJECT, STATE_DIM, TCP};
use crate::lgc::{ActionCost, CostSum, CostTerm, DistanceCost, ObstacleCost, Ramp};
use crate::types::{Aabb, GoalAxis};
use crate::workflow::CostConfig;

/// Builds eq. (11) with the weights of `[cost]` for a goal fixed for the run,
/// and the obstacle term when `w_collision > 0` and there are obstacles.
pub fn task_cost(
    weights: &CostConfig,
    goal: [f64; 3],
    axis: GoalAxis,
    obstacles: &[Aabb],
) -> CostSum {
    let ramp = Ramp {
        kind: weights.ramp,
        final_multiplier: weights.final_weight,
    };
    let mut reach = DMatrix::zeros(3, STATE_DIM);
    for i in 0..3 {
        reach[(i, TCP + i)] = 1.0;
        reach[(i, OBJECT + i)] = -1.0;
    }
    let (goal_selection, goal_target) = match axis.index() {
        Some(i) => {
            let mut s = DMatrix::zeros(1, STATE_DIM);
            s[(0, OBJECT + i)] = 1.0;
            (s, DVector::from_element(1, goal[i]))
        }
        None => {
            let mut s = DMatrix::zeros(3, STATE_DIM);
            for i in 0..3 {
                s[(i, OBJECT + i)] = 1.0;
            }
            (s, DVector::from_column_slice(&goal))
        }
    };
    let distance = |selection, target, weight| {
        CostTerm::Distance(DistanceCost {
            selection,
            target,
            weight,
            l1: weights.l1,
            l2: weights.l2,
            alpha: weights.alpha,
            ramp,
            curvature: weights.curvature,
        })
    };
    let mut terms = vec![
        CostTerm::Action(ActionCost::uniform(ACTION_DIM, weights.w_u)),
        distance(reach, DVector::zeros(3), weights.w_reach),
        distance(goal_selection, goal_target, weights.w_goal),
    ];
    if weights.w_collision > 0.0 && !obstacles.is_empty() {
        terms.push(CostTerm::Obstacle(ObstacleCost {
            position: TCP,
            boxes: obstacles.to_vec(),
            margin: weights.collision_margin,
            weight: weights.w_collision,
        }));
    }
    CostSum::new(terms)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lgc::{Cost, Curvature, RampKind, StepCost};

    #[test]
    fn the_cost_is_eq_11_on_the_state() {
        let weights = CostConfig {
            w_u: 0.5,
            w_reach: 2.0,
            w_goal: 3.0,
            l1: 1.5,
            l2: 0.25,
            alpha: 1e-4,
            ramp: RampKind::Constant,
            final_weight: 1.0,
            curvature: Curvature::Exact,
            ..CostConfig::default()
        };
        let goal = [0.1, 0.7, 0.05];
        let cost = task_cost(&weights, goal, GoalAxis::Y, &[]);
        let mut x = DVector::zeros(STATE_DIM);
        let tcp = [0.0, 0.6, 0.2];
        let object = [0.02, 0.75, 0.1];
        for i in 0..3 {
            x[TCP + i] = tcp[i];
            x[OBJECT + i] = object[i];
        }
        let u = DVector::from_column_slice(&[0.1, -0.2, 0.3, 1.0]);
        let mut out = StepCost::zeros(STATE_DIM, ACTION_DIM);
        cost.add_step(3, 200, &x, &u, &mut out);
        let l = |d2: f64| weights.l1 * d2 + weights.l2 * (d2 + weights.alpha).ln();
        let reach2: f64 = (0..3).map(|i| (tcp[i] - object[i]).powi(2)).sum();
        let goal2 = (object[1] - goal[1]).powi(2);
        let expected = weights.w_u * u.norm_squared()
            + weights.w_reach * l(reach2)
            + weights.w_goal * l(goal2);
        assert!((out.l - expected).abs() < 1e-12, "{} vs {expected}", out.l);
        // The goal term only sees the object's y.
        let dreach =
            weights.w_reach * (2.0 * weights.l1 + 2.0 * weights.l2 / (reach2 + weights.alpha));
        assert!((out.lx[OBJECT] - dreach * (object[0] - tcp[0])).abs() < 1e-12);
        assert!((out.lx[TCP] - dreach * (tcp[0] - object[0])).abs() < 1e-12);
    }
}
