//! The initial linear-Gaussian controllers (`lqr.init`), the one set the
//! runner uses:
//!
//! - `pd`: GPS's `init_pd` with zero gains: `u ~ N(0, init_var I)` at every
//!   step, pure exploration around the start.
//! - `lqr`: GPS's `init_lqr` carried over to a caller's state: LQR on
//!   guessed dynamics `x' = x + B u` (the caller's actuation `B`, nothing
//!   else moves) with a "hold the start" cost (stiffness 1 on the held
//!   coordinates, 1 on the action, both divided by `init_var`). The gains
//!   pull the held coordinates back to `x0`; the covariance is
//!   `init_var I` at the last step and smaller before, as in GPS.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::controller::LinearGaussianController;
use super::cost::QuadraticCostModel;
use super::dynamics::LinearDynamics;
use super::error::LgcError;
use super::lqr;
use crate::types::choice;

choice! {
    /// The initial linear-Gaussian controller.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    #[serde(rename_all = "lowercase")]
    pub enum InitKind {
        Pd,
        #[default]
        Lqr,
    }
}

choice! {
    /// What CRTO's replayed rollouts do after the LLM's H steps: the initial
    /// controller with its exploration noise, which holds a state.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum AfterReplay {
        /// Hold where the LLM left the arm (the controller sees the state
        /// shifted back by the LLM's displacement).
        #[default]
        HoldEnd,
        /// Hold the start state, as the initial controller is built (GPS's
        /// `init_lqr`): the arm is pulled back from where the LLM left it.
        HoldStart,
    }
}

choice! {
    /// What CRTO's initial controller is built around (`lqr.init_around`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum InitAround {
        /// The start state: `lqr.init` as it is (GPS's initialisers); the
        /// LLM's actions reach the first samples only through the
        /// `lqr.prior_ratio` share of exact replays.
        Start,
        /// The LLM phase's trajectory: [`along_trajectory`]. Every first
        /// sample follows the LLM with exploration noise, and the first KL
        /// step is taken relative to that controller.
        #[default]
        Llm,
    }
}

/// `initial` carried along a reference trajectory of H steps (states
/// `x_0..x_H`, actions `u_0..u_{H-1}`): for t < H the mean action is
/// `u_t + K_t (x - x_t)`, the reference action plus `initial`'s gains on the
/// deviation from the reference state; from H on it holds the end,
/// `K_t (x - x_H)`. Gains and covariances stay `initial`'s, so the
/// exploration is what `lqr.init_var` sets.
pub fn along_trajectory(
    initial: &LinearGaussianController,
    states: &[DVector<f64>],
    actions: &[DVector<f64>],
) -> Result<LinearGaussianController, LgcError> {
    let (nx, nu) = (initial.nx(), initial.nu());
    let wrong = |what: &str| LgcError::Shape {
        what: "reference trajectory for the initial controller",
        expected: format!("H + 1 states of {nx} and H actions of {nu}, H >= 1"),
        got: what.to_owned(),
    };
    if actions.is_empty() || states.len() != actions.len() + 1 {
        return Err(wrong(&format!(
            "{} states, {} actions",
            states.len(),
            actions.len()
        )));
    }
    if states.iter().any(|x| x.len() != nx) || actions.iter().any(|u| u.len() != nu) {
        return Err(wrong("entries of another size"));
    }
    let end = &states[actions.len()];
    let zero = DVector::zeros(nu);
    let mut controller = initial.clone();
    for (t, (bias, gain)) in controller.bias.iter_mut().zip(&controller.gain).enumerate() {
        let (x_ref, u_ref) = match actions.get(t) {
            Some(u) => (&states[t], u),
            None => (end, &zero),
        };
        *bias = u_ref - gain * x_ref;
    }
    Ok(controller)
}

/// What the `lqr` initialiser guesses about the system.
#[derive(Debug, Clone, PartialEq)]
pub struct HoldGuess {
    /// `B` (nx × nu): how one unit of action moves the state in one step.
    pub actuation: DMatrix<f64>,
    /// The state coordinates the cost holds at `x0`.
    pub held: Vec<usize>,
}

/// The initial controller of `kind` for `horizon` steps from `x0`.
pub fn initial_controller(
    kind: InitKind,
    horizon: usize,
    init_var: f64,
    x0: &DVector<f64>,
    guess: &HoldGuess,
) -> Result<LinearGaussianController, LgcError> {
    let (nx, nu) = guess.actuation.shape();
    match kind {
        InitKind::Pd => {
            let gain = DMatrix::zeros(nu, nx);
            let bias = DVector::zeros(nu);
            let covar = DMatrix::identity(nu, nu) * init_var;
            LinearGaussianController::new(
                vec![gain; horizon],
                vec![bias; horizon],
                vec![covar; horizon],
            )
        }
        InitKind::Lqr => {
            let ny = nx + nu;
            let mut fm = DMatrix::zeros(nx, ny);
            for i in 0..nx {
                fm[(i, i)] = 1.0;
            }
            fm.view_mut((0, nx), (nx, nu)).copy_from(&guess.actuation);
            let mut diag = DVector::zeros(ny);
            for &i in &guess.held {
                diag[i] = 1.0;
            }
            for j in 0..nu {
                diag[nx + j] = 1.0;
            }
            let hm = DMatrix::from_diagonal(&(diag / init_var));
            let mut y0 = DVector::zeros(ny);
            y0.rows_mut(0, nx).copy_from(x0);
            let hv = -(&hm * &y0);
            let cost = QuadraticCostModel {
                cc: vec![0.0; horizon],
                c: vec![hv; horizon],
                cm: vec![hm; horizon],
            };
            let mut dynamics = LinearDynamics {
                fm: vec![fm; horizon],
                fv: vec![DVector::zeros(nx); horizon],
                covar: vec![DMatrix::zeros(nx, nx); horizon],
            };
            dynamics.fm[horizon - 1].fill(0.0);
            lqr::lqr_backward(&dynamics, &cost)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1-D point moved by its one action at 0.5 per unit, plus an
    /// unheld, unactuated coordinate.
    fn guess() -> HoldGuess {
        HoldGuess {
            actuation: DMatrix::from_row_slice(2, 1, &[0.5, 0.0]),
            held: vec![0],
        }
    }

    #[test]
    fn along_a_trajectory_the_mean_action_is_the_reference_then_holds_its_end() {
        let x0 = DVector::from_vec(vec![0.3, -2.0]);
        let hold = initial_controller(InitKind::Lqr, 6, 0.5, &x0, &guess()).unwrap();
        let states: Vec<DVector<f64>> = [0.3, 0.8, 1.0]
            .iter()
            .map(|&p| DVector::from_vec(vec![p, -2.0]))
            .collect();
        let actions = vec![DVector::from_vec(vec![1.0]), DVector::from_vec(vec![0.4])];
        let c = along_trajectory(&hold, &states, &actions).unwrap();
        let zero = DVector::zeros(1);
        // On the reference, the reference action; off it, the initial
        // gains pull back toward it.
        for t in 0..2 {
            let u = c.act(t, &states[t], &zero);
            assert!((u[0] - actions[t][0]).abs() < 1e-12, "t {t}: {u}");
            let off = DVector::from_vec(vec![states[t][0] + 0.1, -2.0]);
            let pulled = c.act(t, &off, &zero)[0] - actions[t][0];
            assert!(pulled < 0.0, "t {t}: {pulled}");
        }
        // From H on it is at rest at the end state, and pulls toward it
        // (but at the last step, where GPS's guessed dynamics end and the
        // gains are zero).
        for t in 2..6 {
            assert!(c.act(t, &states[2], &zero)[0].abs() < 1e-12);
        }
        for t in 2..5 {
            assert!(c.act(t, &x0, &zero)[0] > 0.0, "t {t}");
        }
        assert_eq!(c.gain, hold.gain);
        assert_eq!(c.covar, hold.covar);
        assert!(along_trajectory(&hold, &states[..2], &actions).is_err());
    }

    #[test]
    fn pd_is_zero_mean_noise_of_init_var() {
        let x0 = DVector::from_vec(vec![0.3, -2.0]);
        let c = initial_controller(InitKind::Pd, 4, 0.7, &x0, &guess()).unwrap();
        assert_eq!(c.horizon(), 4);
        assert_eq!((c.nx(), c.nu()), (2, 1));
        for t in 0..4 {
            assert_eq!(c.gain[t], DMatrix::zeros(1, 2));
            assert_eq!(c.bias[t], DVector::zeros(1));
            assert_eq!(c.covar[t], DMatrix::identity(1, 1) * 0.7);
        }
    }

    #[test]
    fn lqr_holds_x0_with_init_var_at_the_last_step() {
        let x0 = DVector::from_vec(vec![0.3, -2.0]);
        let c = initial_controller(InitKind::Lqr, 5, 0.5, &x0, &guess()).unwrap();
        // At x0 nothing is to be corrected: u = 0 at every step.
        for t in 0..5 {
            assert!(c.act(t, &x0, &DVector::zeros(1)).abs().max() < 1e-12);
        }
        // The last step sees no future: Q_uu = 1 / init_var, so Σ = init_var.
        assert!((c.covar[4][(0, 0)] - 0.5).abs() < 1e-12);
        // Before it the future cost adds curvature: Σ shrinks.
        assert!(c.covar[0][(0, 0)] < 0.5);
        // Away from x0 the gain pushes back (u < 0 above x0), and the
        // unheld coordinate is ignored.
        let above = DVector::from_vec(vec![0.4, 5.0]);
        let u = c.act(0, &above, &DVector::zeros(1))[0];
        assert!(u < 0.0, "{u}");
        assert!(c.gain[0][(0, 1)].abs() < 1e-12);
    }
}
