//! The quadratic model of a cost about the samples (docs/lgc.md §b.4), what
//! the LQR update optimises.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::cost::{Cost, StepCost};
use super::dynamics::add_scaled;
use super::sample::SampleSet;

/// The quadratic cost model about the origin, averaged over samples (docs/lgc.md §b.4):
/// ℓ_t(y) ≈ cc_t + c_tᵀ y + ½ yᵀ C_t y, with y = [x; u] (ny = nx + nu).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuadraticCostModel {
    /// cc_t, T
    pub cc: Vec<f64>,
    /// c_t, T × ny
    pub c: Vec<DVector<f64>>,
    /// C_t, T × ny × ny
    pub cm: Vec<DMatrix<f64>>,
}

impl QuadraticCostModel {
    pub fn horizon(&self) -> usize {
        self.cc.len()
    }

    /// Expands `cost` about each sample and averages (GPS's `_eval_cost`):
    /// `C_t = [[lxx, luxᵀ], [lux, luu]]`, `c_t = [lx; lu] − C_t ŷ_t`,
    /// `cc_t = l_t − [lx; lu]ᵀ ŷ_t + ½ ŷ_tᵀ C_t ŷ_t`.
    /// Also returns the raw per-sample costs `l[n][t]` (the Monte-Carlo cost).
    pub fn expand(cost: &impl Cost, samples: &SampleSet) -> (Self, Vec<Vec<f64>>) {
        let (horizon, nx, nu) = (samples.horizon(), samples.nx(), samples.nu());
        let ny = nx + nu;
        let inv_n = 1.0 / samples.len() as f64;
        let mut model = Self {
            cc: vec![0.0; horizon],
            c: vec![DVector::zeros(ny); horizon],
            cm: vec![DMatrix::zeros(ny, ny); horizon],
        };
        let mut raw = Vec::with_capacity(samples.len());
        let mut step = StepCost::zeros(nx, nu);
        let mut y = DVector::zeros(ny);
        let mut grad = DVector::zeros(ny);
        let mut cm = DMatrix::zeros(ny, ny);
        let mut cy = DVector::zeros(ny);
        for traj in samples.trajectories() {
            let mut costs = Vec::with_capacity(horizon);
            for t in 0..horizon {
                step.clear();
                cost.add_step(t, horizon, &traj.states[t], &traj.actions[t], &mut step);
                costs.push(step.l);
                y.rows_mut(0, nx).copy_from(&traj.states[t]);
                y.rows_mut(nx, nu).copy_from(&traj.actions[t]);
                grad.rows_mut(0, nx).copy_from(&step.lx);
                grad.rows_mut(nx, nu).copy_from(&step.lu);
                cm.view_mut((0, 0), (nx, nx)).copy_from(&step.lxx);
                cm.view_mut((nx, nx), (nu, nu)).copy_from(&step.luu);
                cm.view_mut((nx, 0), (nu, nx)).copy_from(&step.lux);
                cm.view_mut((0, nx), (nx, nu))
                    .copy_from(&step.lux.transpose());
                cy.gemv(1.0, &cm, &y, 0.0);
                let cc = step.l - grad.dot(&y) + 0.5 * y.dot(&cy);
                model.cc[t] += inv_n * cc;
                model.c[t].axpy(inv_n, &grad, 1.0);
                model.c[t].axpy(-inv_n, &cy, 1.0);
                add_scaled(&mut model.cm[t], inv_n, &cm);
            }
            raw.push(costs);
        }
        (model, raw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lgc::cost::{ActionCost, CostSum, CostTerm, Ramp, StateTargetCost};
    use crate::lgc::sample::Trajectory;

    #[test]
    fn expansion_reproduces_a_quadratic_cost_exactly() {
        // For a quadratic cost the model about the origin is exact at any point.
        let (nx, nu, h) = (3, 2, 5);
        let cost = CostSum::new(vec![
            CostTerm::Action(ActionCost::uniform(nu, 0.4)),
            CostTerm::StateTarget(StateTargetCost {
                weights: DVector::from_element(nx, 1.3),
                target: DVector::from_vec(vec![1.0, -2.0, 0.5]),
                ramp: Ramp::default(),
            }),
        ]);
        let traj = |s: f64| {
            Trajectory::new(
                (0..h)
                    .map(|t| DVector::from_fn(nx, |i, _| s * (t + i) as f64))
                    .collect(),
                (0..h)
                    .map(|t| DVector::from_fn(nu, |j, _| s - (t * j) as f64))
                    .collect(),
            )
            .unwrap()
        };
        let set = SampleSet::new(vec![traj(0.1), traj(-0.3)]).unwrap();
        let (model, _) = QuadraticCostModel::expand(&cost, &set);
        let y = DVector::from_vec(vec![0.2, 0.9, -1.1, 0.4, 3.0]);
        let x = y.rows(0, nx).into_owned();
        let u = y.rows(nx, nu).into_owned();
        for t in 0..h {
            let mut s = StepCost::zeros(nx, nu);
            cost.add_step(t, h, &x, &u, &mut s);
            let q = model.cc[t] + model.c[t].dot(&y) + 0.5 * y.dot(&(&model.cm[t] * &y));
            assert!(
                (q - s.l).abs() < 1e-12 * (1.0 + s.l.abs()),
                "{q} vs {}",
                s.l
            );
        }
    }
}
