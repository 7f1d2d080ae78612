//! Sample containers: a trajectory of states and actions, and a set of them.
//!
//! Owns no algorithm; it only checks shapes. A trajectory of `horizon` steps
//! holds `x_0..x_{T-1}` and `u_0..u_{T-1}` (the final action is kept, as GPS
//! does, because the cost charges it).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::error::LgcError;

/// One rollout: `states[t]` is x_t (nx), `actions[t]` is u_t (nu), t = 0..T-1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    pub states: Vec<DVector<f64>>,
    pub actions: Vec<DVector<f64>>,
}

impl Trajectory {
    /// Builds a trajectory, checking that states and actions align and have consistent sizes.
    pub fn new(states: Vec<DVector<f64>>, actions: Vec<DVector<f64>>) -> Result<Self, LgcError> {
        if states.len() != actions.len() || states.is_empty() {
            return Err(LgcError::Shape {
                what: "trajectory length",
                expected: format!("{} actions (one per state, at least one)", states.len()),
                got: format!("{} actions", actions.len()),
            });
        }
        let nx = states[0].len();
        let nu = actions[0].len();
        if states.iter().any(|x| x.len() != nx) || actions.iter().any(|u| u.len() != nu) {
            return Err(LgcError::Shape {
                what: "trajectory entries",
                expected: format!("states of {nx}, actions of {nu}"),
                got: "entries of varying size".into(),
            });
        }
        Ok(Self { states, actions })
    }

    /// Builds a trajectory from X (T × nx) and U (T × nu), one step per row.
    pub fn from_rows(states: &DMatrix<f64>, actions: &DMatrix<f64>) -> Result<Self, LgcError> {
        let rows = |m: &DMatrix<f64>| m.row_iter().map(|r| r.transpose()).collect();
        Self::new(rows(states), rows(actions))
    }

    /// Number of steps T.
    pub fn horizon(&self) -> usize {
        self.states.len()
    }

    /// State dimension nx.
    pub fn nx(&self) -> usize {
        self.states[0].len()
    }

    /// Action dimension nu.
    pub fn nu(&self) -> usize {
        self.actions[0].len()
    }
}

/// N trajectories of the same horizon, nx and nu, drawn with one controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleSet {
    trajectories: Vec<Trajectory>,
}

impl SampleSet {
    /// Checks that all trajectories share horizon, nx and nu.
    pub fn new(trajectories: Vec<Trajectory>) -> Result<Self, LgcError> {
        let Some(first) = trajectories.first() else {
            return Err(LgcError::TooFewSamples { needed: 1, got: 0 });
        };
        let (t, nx, nu) = (first.horizon(), first.nx(), first.nu());
        for tr in &trajectories {
            if (tr.horizon(), tr.nx(), tr.nu()) != (t, nx, nu) {
                return Err(LgcError::Shape {
                    what: "sample set",
                    expected: format!("T {t}, nx {nx}, nu {nu} for every trajectory"),
                    got: format!("T {}, nx {}, nu {}", tr.horizon(), tr.nx(), tr.nu()),
                });
            }
        }
        Ok(Self { trajectories })
    }

    pub fn trajectories(&self) -> &[Trajectory] {
        &self.trajectories
    }

    /// Number of samples N.
    pub fn len(&self) -> usize {
        self.trajectories.len()
    }

    pub fn is_empty(&self) -> bool {
        self.trajectories.is_empty()
    }

    pub fn horizon(&self) -> usize {
        self.trajectories[0].horizon()
    }

    pub fn nx(&self) -> usize {
        self.trajectories[0].nx()
    }

    pub fn nu(&self) -> usize {
        self.trajectories[0].nu()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectories_check_their_shapes() {
        let x = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let u = DMatrix::from_row_slice(2, 1, &[7.0, 8.0]);
        let tr = Trajectory::from_rows(&x, &u).unwrap();
        assert_eq!((tr.horizon(), tr.nx(), tr.nu()), (2, 3, 1));
        assert_eq!(tr.states[1], DVector::from_vec(vec![4.0, 5.0, 6.0]));
        assert!(Trajectory::from_rows(&x, &DMatrix::zeros(3, 1)).is_err());
        let short =
            Trajectory::from_rows(&x.rows(0, 1).into_owned(), &u.rows(0, 1).into_owned()).unwrap();
        assert!(SampleSet::new(vec![tr, short]).is_err());
        assert!(SampleSet::new(vec![]).is_err());
    }
}
