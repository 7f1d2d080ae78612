//! The `feedback` provider: a non-privileged stand-in for a reasoning LLM.
//!
//! It sees exactly what an LLM sees, the request's messages, and nothing
//! else: [`feedback_action`] is a pure function of the message list, and
//! [`FeedbackBackend`] ignores the [`ChatContext`] it is handed (that
//! carries the simulator's feedback, with the true positions, for the
//! oracle). Everything it knows it reads from the text:
//! - the system message: how far one unit of action moves the hand
//!   (`one unit moves the hand's target by 0.01 m`) and the axis goalDist
//!   is measured along (`along the y axis`);
//! - the demonstrations, which it skips: the first one opens with
//!   [`super::prompt::demo_header`], which says how many steps they hold;
//! - the live episode's state turns (`reward`, `goalDist`, `reachDist`),
//!   its own earlier replies (the actions applied; a step whose replies
//!   all failed to parse applied the zero action) and nothing of the
//!   corrective turns but their place.
//!
//! What it does is what the paper credits GPT-4 with, adjusting each
//! action component from the change in the distances it is told:
//! 1. *Probe.* The first three live steps move the hand one full unit along
//!    +x, +y, +z.
//! 2. *Locate the object.* The hand follows its commanded target with a
//!    lag, and after a reset it is still settling: it drifts by an unknown
//!    vector g on its own, most of it in the first 5-10 steps. The model:
//!    the hand's displacement from the first visible live step is
//!    `h_k + (1 - SETTLE^k) g`, where h_k is the commanded displacement
//!    passed through the first-order lag [`FOLLOW`]
//!    (`h_k = h_{k-1} + FOLLOW (target_k - h_{k-1})`, [`SETTLE`] =
//!    1 - FOLLOW). With z the target position that puts the settled hand on
//!    the object, reachDist is `d_k = |h_k - SETTLE^k g - z|`. Every step
//!    re-fits (z, g) by Gauss-Newton on all live steps in which the object
//!    has not moved (goalDist within [`STILL`] of its first value), from
//!    the linear least-squares z of `d^2 = |h|^2 - 2 h . z + |z|^2` and
//!    g = 0, with a weak prior g ~ 0. (k counts from the first visible
//!    step; under a memory window that is past the settling, and g fits
//!    near zero.) When the points span too little of
//!    some direction (a memory window can drop the probes), it probes along
//!    that direction instead.
//! 3. *Reach.* It commands the target onto z, at most one unit per
//!    component per step (so it slows down in the last centimetre, and
//!    holds while the hand catches up).
//! 4. *Push.* Once reachDist is below [`NEAR`] it pushes along the goal
//!    axis, first the way it came along that axis, while the other
//!    components keep aiming at the object. If two pushes in a row do not
//!    bring goalDist down by [`PROGRESS`], or the hand loses the object
//!    (reachDist back above [`NEAR`]), it pushes the other way next time.
//!    (The first guess is wrong when the drift did the travelling along
//!    the axis; the turn costs two steps.)
//!
//! The gripper stays open (-1), as in the demonstrations. Deterministic:
//! the same messages give the same reply.

use nalgebra::{DMatrix, DVector, Matrix3, SymmetricEigen, Vector3};

use super::LlmError;
use super::backend::{ChatBackend, ChatContext, ChatReply, Usage};
use super::config::Numbers;
use super::numbers::action_message;
use super::parse::{ParseOutcome, parse_reply};
use super::prompt::{DEMO_HEADER_START, Message, Role};

/// An action `[dx, dy, dz, grip]`, each in [-1, 1] (the simulator's
/// action type, named here so the provider needs nothing of `sim`).
pub type Action = [f64; 4];

/// reachDist (m) below which the hand counts as at the object.
pub const NEAR: f64 = 0.025;
/// goalDist (m) must fall this much over two pushes to count as progress.
pub const PROGRESS: f64 = 0.001;
/// goalDist (m) within this of its first live value: the object has not
/// moved, so the step's reachDist locates it.
pub const STILL: f64 = 0.002;
/// Share of the gap to its commanded target the hand closes in one step.
/// The shipped arm's TCP closes about 35-40 % a step in the first steps
/// (measured once under a constant command); 0.25, chosen with
/// MIN_SPREAD and DRIFT_PRIOR on the tuning seeds 1-5 of the three
/// tasks, also covers the slower, second-order part of its response.
pub const FOLLOW: f64 = 0.25;
/// Share of the drift left after reset that is still to come after one
/// step (`1 - FOLLOW`: the same lag).
pub const SETTLE: f64 = 1.0 - FOLLOW;
/// Weight of the prior that the drift is zero, against reachDist residuals
/// in metres: a drift of 0.1 m costs as much as a 1 mm residual.
const DRIFT_PRIOR: f64 = 0.01;
const GAUSS_NEWTON_ITERATIONS: usize = 30;
/// The fit needs the visited points to spread at least this far (m, the
/// root of the smallest eigenvalue of their scatter) in every direction.
pub const MIN_SPREAD: f64 = 0.002;
/// The gripper command: open.
pub const GRIP: f64 = -1.0;
/// Metres per unit of action when the system message does not say.
const DEFAULT_SCALE: f64 = 0.01;

/// What the live part of a request says.
#[derive(Debug, Clone, PartialEq)]
pub struct Live {
    /// Metres per unit of action.
    pub scale: f64,
    /// 0, 1 or 2 for goalDist along x, y or z; `None` for a 3-D goalDist.
    pub axis: Option<usize>,
    /// Per visible live step, oldest first: (goalDist, reachDist).
    pub observations: Vec<(f64, f64)>,
    /// The action applied after each observation but the last.
    pub actions: Vec<Action>,
}

/// The `feedback` provider. It replies in the conversation's number
/// format, as its demonstrations show it.
#[derive(Debug, Clone, Copy, Default)]
pub struct FeedbackBackend {
    pub numbers: Numbers,
}

impl ChatBackend for FeedbackBackend {
    fn name(&self) -> &'static str {
        "feedback"
    }
    /// The context is not read: the reply depends on the messages alone.
    fn complete(
        &mut self,
        messages: &[Message],
        _ctx: &ChatContext<'_>,
    ) -> Result<ChatReply, LlmError> {
        Ok(ChatReply {
            text: action_message(&feedback_action(messages), self.numbers),
            usage: Usage::default(),
            timings: None,
        })
    }
}

/// The next action, from the request's messages only.
pub fn feedback_action(messages: &[Message]) -> Action {
    decide(&read(messages))
}

/// The number after `key = ` in a state turn.
fn field(text: &str, key: &str) -> Option<f64> {
    let at = text.find(&format!("{key} = "))? + key.len() + 3;
    let rest = &text[at..];
    let end = rest.find([',', '\n']).unwrap_or(rest.len());
    rest[..end].trim().parse().ok()
}

/// (goalDist, reachDist) of a state turn; `None` for any other user turn.
fn observation(text: &str) -> Option<(f64, f64)> {
    if !text.contains("state = [") {
        return None;
    }
    Some((field(text, "goalDist")?, field(text, "reachDist")?))
}

fn scale_of(system: &str) -> f64 {
    const KEY: &str = "moves the hand's target by ";
    system
        .find(KEY)
        .and_then(|at| system[at + KEY.len()..].split_whitespace().next())
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .unwrap_or(DEFAULT_SCALE)
}

fn axis_of(system: &str) -> Option<usize> {
    let sentence = system
        .find("goalDist is")
        .map_or(system, |at| &system[at..]);
    ["along the x axis", "along the y axis", "along the z axis"]
        .iter()
        .filter_map(|p| sentence.find(p).map(|at| (at, p)))
        .min()
        .map(|(_, p)| match p.as_bytes()[10] {
            b'x' => 0,
            b'y' => 1,
            _ => 2,
        })
}

/// Splits a request into what [`decide`] needs.
pub fn read(messages: &[Message]) -> Live {
    let system = messages
        .iter()
        .find(|m| m.role == Role::System)
        .map_or("", |m| m.content.as_str());
    let mut rest: Vec<&Message> = messages.iter().filter(|m| m.role != Role::System).collect();
    if let Some(first) = rest.first()
        && let Some(tail) = first.content.strip_prefix(DEMO_HEADER_START)
    {
        let steps: usize = tail
            .split_whitespace()
            .next()
            .and_then(|n| n.parse().ok())
            .unwrap_or(0);
        rest.drain(..(2 * steps).min(rest.len()));
    }
    let mut observations = Vec::new();
    let mut actions = Vec::new();
    // The step's accepted reply so far (none until one parses).
    let mut accepted: Option<Action> = None;
    for m in rest {
        match m.role {
            Role::User => {
                if let Some(obs) = observation(&m.content) {
                    if !observations.is_empty() {
                        actions.push(accepted.take().unwrap_or([0.0; 4]));
                    }
                    accepted = None;
                    observations.push(obs);
                }
            }
            Role::Assistant => {
                if accepted.is_none() {
                    accepted = match parse_reply(&m.content) {
                        ParseOutcome::Ok(a) | ParseOutcome::Clipped(a, _) => Some(a),
                        ParseOutcome::Issue(_) => None,
                    };
                }
            }
            Role::System => {}
        }
    }
    Live {
        scale: scale_of(system),
        axis: axis_of(system),
        observations,
        actions,
    }
}

/// The hand's commanded displacement and its lagged position after each
/// step, from the first visible live step (both zero there).
fn positions(live: &Live) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let mut target = Vector3::zeros();
    let mut hand = Vector3::zeros();
    let (mut targets, mut hands) = (vec![target], vec![hand]);
    for a in &live.actions {
        target += Vector3::new(a[0], a[1], a[2]) * live.scale;
        hand += (target - hand) * FOLLOW;
        targets.push(target);
        hands.push(hand);
    }
    (targets, hands)
}

/// Where to command the target to bring the hand onto the object, from
/// the steps `used` (see the module doc); `None` when the hand's points do
/// not span 3-D. Also the direction they span least.
fn locate(
    hands: &[Vector3<f64>],
    reach: &[f64],
    used: &[usize],
) -> (Option<Vector3<f64>>, Vector3<f64>) {
    let n = used.len() as f64;
    let mean = used.iter().map(|&k| hands[k]).sum::<Vector3<f64>>() / n.max(1.0);
    let scatter: Matrix3<f64> = used
        .iter()
        .map(|&k| (hands[k] - mean) * (hands[k] - mean).transpose())
        .sum();
    let eigen = SymmetricEigen::new(scatter);
    let weakest = eigen.eigenvalues.imin();
    let direction = eigen.eigenvectors.column(weakest).into_owned();
    if used.len() < 4 || eigen.eigenvalues[weakest] < MIN_SPREAD * MIN_SPREAD {
        return (None, direction);
    }
    // Start: the object's position without the settling drift, by linear
    // least squares on d^2 = |p|^2 - 2 p . z + |z|^2.
    let a = DMatrix::from_fn(used.len(), 4, |r, c| match c {
        3 => 1.0,
        _ => -2.0 * hands[used[r]][c],
    });
    let b = DVector::from_fn(used.len(), |r, _| {
        reach[used[r]].powi(2) - hands[used[r]].norm_squared()
    });
    let Ok(start) = a.svd(true, true).solve(&b, 1e-12) else {
        return (None, direction);
    };
    let mut z = Vector3::new(start[0], start[1], start[2]);
    let mut drift = Vector3::zeros();
    // Gauss-Newton on r_k = |p_k - SETTLE^k g - z| - d_k, with the drift g
    // held near zero by a weak prior (rows DRIFT_PRIOR * g).
    let m = used.len();
    for _ in 0..GAUSS_NEWTON_ITERATIONS {
        let mut jac = DMatrix::zeros(m + 3, 6);
        let mut res = DVector::zeros(m + 3);
        for (row, &k) in used.iter().enumerate() {
            let decay = SETTLE.powi(k as i32);
            let v = hands[k] - drift * decay - z;
            let norm = v.norm().max(1e-9);
            let e = v / norm;
            res[row] = norm - reach[k];
            for i in 0..3 {
                jac[(row, i)] = -e[i];
                jac[(row, 3 + i)] = -decay * e[i];
            }
        }
        for i in 0..3 {
            res[m + i] = DRIFT_PRIOR * drift[i];
            jac[(m + i, 3 + i)] = DRIFT_PRIOR;
        }
        let Ok(step) = jac.svd(true, true).solve(&(-res), 1e-12) else {
            break;
        };
        z += Vector3::new(step[0], step[1], step[2]);
        drift += Vector3::new(step[3], step[4], step[5]);
        if step.norm() < 1e-7 {
            break;
        }
    }
    let ok = z.iter().chain(drift.iter()).all(|v| v.is_finite());
    (ok.then_some(z), direction)
}

/// The vector scaled so that no component exceeds 1 in magnitude.
fn capped(v: Vector3<f64>) -> Vector3<f64> {
    let m = v.amax();
    if m > 1.0 { v / m } else { v }
}

fn action(v: Vector3<f64>) -> Action {
    [v[0], v[1], v[2], GRIP]
}

/// The push direction along `axis` for the last visible step: replays the
/// rule of the module doc over the live steps so far (a step k >= 3 with
/// reachDist below [`NEAR`] is a push).
fn push_sign(live: &Live, targets: &[Vector3<f64>], axis: usize) -> f64 {
    let obs = &live.observations;
    let mut sign: Option<f64> = None;
    // Pushes already made in a row with the current sign.
    let mut run = 0;
    for k in 3..obs.len() {
        let pushing = obs[k].1 < NEAR;
        let was_pushing = k > 3 && obs[k - 1].1 < NEAR;
        match (pushing, sign) {
            // The way it came along the axis.
            (true, None) => {
                sign = Some(if targets[k][axis] < 0.0 { -1.0 } else { 1.0 });
                run = 0;
            }
            (true, Some(s)) if was_pushing => {
                run += 1;
                // Pushes at k-2 and k-1 and no progress: turn.
                if run >= 2 && obs[k].0 > obs[k - 2].0 - PROGRESS {
                    sign = Some(-s);
                    run = 0;
                }
            }
            (true, Some(_)) => run = 0,
            // Lost the object while pushing: next time, the other way.
            (false, Some(s)) if was_pushing => {
                sign = Some(-s);
                run = 0;
            }
            (false, _) => {}
        }
    }
    sign.unwrap_or(1.0)
}

/// The rule of the module doc.
pub fn decide(live: &Live) -> Action {
    let Some(&(_, reach_now)) = live.observations.last() else {
        return action(Vector3::zeros());
    };
    let t = live.observations.len() - 1;
    if t < 3 {
        return action(Vector3::ith(t, 1.0));
    }
    let (targets, hands) = positions(live);
    let goal0 = live.observations[0].0;
    let reach: Vec<f64> = live.observations.iter().map(|o| o.1).collect();
    let used: Vec<usize> = (0..=t)
        .filter(|&k| (live.observations[k].0 - goal0).abs() <= STILL)
        .collect();
    let (object, weakest) = locate(&hands, &reach, &used);
    let toward = object.map(|q| (q - targets[t]) / live.scale);
    if reach_now < NEAR
        && let Some(axis) = live.axis
    {
        let mut u = toward.map_or(Vector3::zeros(), capped);
        u[axis] = push_sign(live, &targets, axis);
        return action(u);
    }
    match toward {
        Some(u) => action(capped(u)),
        // Probe where the points spread least.
        None => action(capped(weakest * 1e3)),
    }
}

#[cfg(test)]
mod tests;
