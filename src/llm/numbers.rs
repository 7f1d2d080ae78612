//! How the numbers of the LLM's messages are written: the state turn
//! (eq. 6), the action (eq. 5), the GBNF grammar a reply is decoded under,
//! and the `numbers` filter that writes a prompt template's examples the
//! same way. `llm.numbers` picks [`Numbers::Paper`] or
//! [`Numbers::Compact`].
//!
//! Why `compact` exists: a small local model spends most of a call in
//! attention over the context, so its cost grows with the tokens of every
//! turn. Its tokenizer splits numbers into single digits, so a state turn
//! is mostly digits and separators (138 tokens in the paper's look, 114
//! compact, with SmolLM2's tokenizer) and an action is 30 tokens against
//! 23. What it drops: the third decimal of the joint velocities (those of
//! the shipped demonstrations run to several rad/s) and of the actions (one
//! unit moves the hand's target by 1 cm, so 0.001 of it is 10 µm). Joint
//! angles, distances and the reward keep their millimetre / milliradian
//! resolution.

use super::config::Numbers;
use crate::types::{Action, Clearance, Feedback};

/// A float at `decimals` decimals, never as `-0.000`.
fn fixed(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_owned(),
        _ => s,
    }
}

/// Formats a float at 3 decimals, never as `-0.000`.
fn fmt3(v: f64) -> String {
    fixed(v, 3)
}

impl Numbers {
    /// What goes between the items of a list.
    fn separator(self) -> &'static str {
        match self {
            Numbers::Paper => ", ",
            Numbers::Compact => ",",
        }
    }

    /// Decimals of item `i` of the 14-D state (7 angles, 7 velocities).
    fn state_decimals(self, i: usize) -> usize {
        match self {
            Numbers::Compact if i >= 7 => 2,
            _ => 3,
        }
    }

    fn action_decimals(self) -> usize {
        match self {
            Numbers::Paper => 3,
            Numbers::Compact => 2,
        }
    }

    fn success(self, success: bool) -> String {
        match self {
            Numbers::Paper => fmt3(if success { 1.0 } else { 0.0 }),
            Numbers::Compact => if success { "1" } else { "0" }.into(),
        }
    }

    fn list(self, values: &[f64], decimals: impl Fn(usize) -> usize) -> String {
        values
            .iter()
            .enumerate()
            .map(|(i, &v)| fixed(v, decimals(i)))
            .collect::<Vec<_>>()
            .join(self.separator())
    }

    /// The GBNF grammar of a reply (`llm.constrain = "grammar"`): the
    /// action format of [`action_message`], each number in [-1, 1] with at
    /// most as many decimals as this format writes.
    pub fn grammar(self) -> String {
        let digits = match self.action_decimals() {
            3 => "[0-9] [0-9]? [0-9]?",
            _ => "[0-9] [0-9]?",
        };
        let zeros = match self.action_decimals() {
            3 => "\"0\" \"0\"? \"0\"?",
            _ => "\"0\" \"0\"?",
        };
        let sep = format!("\"{}\"", self.separator());
        format!(
            "root ::= \"action = [\" num {sep} num {sep} num {sep} num \"]\"\n\
             num ::= \"-\"? ( \"0\" ( \".\" {digits} )? | \"1\" ( \".\" {zeros} )? )\n"
        )
    }
}

/// The step's user message (eq. 6): the 14-D joint state, reward, goalDist,
/// reachDist and successRate (1 when the task's success test holds at this
/// step, else 0). A task with obstacles appends `contacts` (arm-obstacle
/// pairs touching now) and `clearance` (the arm's smallest distance to an
/// obstacle, m). Angles, distances and the reward are at 3 decimals in
/// either format.
pub fn state_message(
    state: &[f64; 14],
    reward: f64,
    goal_dist: f64,
    reach_dist: f64,
    success: bool,
    clearance: Option<&Clearance>,
    numbers: Numbers,
) -> String {
    let mut m = format!(
        "state = [{}], reward = {}, goalDist = {}, reachDist = {}, successRate = {}",
        numbers.list(state, |i| numbers.state_decimals(i)),
        fmt3(reward),
        fmt3(goal_dist),
        fmt3(reach_dist),
        numbers.success(success),
    );
    if let Some(c) = clearance {
        m.push_str(&format!(
            ", contacts = {}, clearance = {}",
            c.contacts,
            fmt3(c.distance)
        ));
    }
    m
}

/// [`state_message`] of a step's feedback.
pub fn feedback_message(feedback: &Feedback, numbers: Numbers) -> String {
    state_message(
        &feedback.joint_state(),
        feedback.reward,
        feedback.goal_dist,
        feedback.reach_dist,
        feedback.success,
        feedback.clearance.as_ref(),
        numbers,
    )
}

/// An action in the reply format (eq. 5): `action = [a, b, c, d]`.
pub fn action_message(action: &Action, numbers: Numbers) -> String {
    let decimals = numbers.action_decimals();
    format!("action = [{}]", numbers.list(action, |_| decimals))
}

/// The `numbers` filter of the prompt templates: `text`, written in the
/// paper's look, in the workflow's format. It rewrites the lists after
/// `state = ` and `action = ` and the value after `successRate = `, and
/// leaves everything else as it is; with [`Numbers::Paper`] it returns
/// `text` unchanged. A list that does not parse as numbers stays as it is.
pub fn restyle(text: &str, numbers: Numbers) -> String {
    if numbers == Numbers::Paper {
        return text.to_owned();
    }
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some((at, key)) = next_key(rest) {
        let value_at = at + key.len();
        out.push_str(&rest[..value_at]);
        rest = &rest[value_at..];
        let (written, used) = match key {
            "successRate = " => restyle_success(rest, numbers),
            _ => restyle_list(rest, key == "state = ", numbers),
        };
        out.push_str(&written);
        rest = &rest[used..];
    }
    out.push_str(rest);
    out
}

/// The first of the keys [`restyle`] rewrites, with where it starts.
fn next_key(text: &str) -> Option<(usize, &'static str)> {
    ["state = ", "action = ", "successRate = "]
        .into_iter()
        .filter_map(|key| text.find(key).map(|at| (at, key)))
        .min_by_key(|&(at, _)| at)
}

/// A `[..]` list at the start of `text` rewritten, and the bytes it took.
fn restyle_list(text: &str, state: bool, numbers: Numbers) -> (String, usize) {
    let Some(end) = text.starts_with('[').then(|| text.find(']')).flatten() else {
        return (String::new(), 0);
    };
    let values: Result<Vec<f64>, _> = text[1..end].split(',').map(|v| v.trim().parse()).collect();
    match values {
        Ok(values) if state && values.len() == 14 => (
            format!("[{}]", numbers.list(&values, |i| numbers.state_decimals(i))),
            end + 1,
        ),
        Ok(values) if !state => {
            let decimals = numbers.action_decimals();
            (
                format!("[{}]", numbers.list(&values, |_| decimals)),
                end + 1,
            )
        }
        _ => (String::new(), 0),
    }
}

/// A `0.000` or `1.000` at the start of `text` rewritten, and the bytes it
/// took.
fn restyle_success(text: &str, numbers: Numbers) -> (String, usize) {
    let len = text
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(text.len());
    match text[..len].parse::<f64>() {
        Ok(v) if v == 0.0 || v == 1.0 => (numbers.success(v == 1.0), len),
        _ => (String::new(), 0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::parse::{ParseOutcome, parse_reply};

    fn state() -> [f64; 14] {
        let mut state = [0.0; 14];
        state[0] = 2.0274;
        state[1] = -0.5666;
        state[7] = -4.0364;
        state[13] = -0.0001;
        state
    }

    /// The paper's format writes eq. 6 at 3 decimals; the compact one drops
    /// the spaces and the digits that do not matter.
    #[test]
    fn each_format_writes_the_state_turn_and_the_action() {
        let cases = [
            (
                Numbers::Paper,
                false,
                "state = [2.027, -0.567, 0.000, 0.000, 0.000, 0.000, 0.000, -4.036, 0.000, 0.000, \
                 0.000, 0.000, 0.000, 0.000], reward = -0.056, goalDist = 0.200, reachDist = 0.056, \
                 successRate = 0.000",
                [0.22, -0.33, 1.0, -0.0001],
                "action = [0.220, -0.330, 1.000, 0.000]",
            ),
            (
                Numbers::Compact,
                true,
                "state = [2.027,-0.567,0.000,0.000,0.000,0.000,0.000,-4.04,0.00,0.00,0.00,0.00,\
                 0.00,0.00], reward = -0.056, goalDist = 0.200, reachDist = 0.056, successRate = 1",
                [0.224, -0.335, 1.0, -0.001],
                "action = [0.22,-0.34,1.00,0.00]",
            ),
        ];
        for (numbers, success, state_turn, action, reply) in cases {
            let m = state_message(&state(), -0.0564, 0.2, 0.05649, success, None, numbers);
            assert_eq!(m, state_turn);
            assert_eq!(action_message(&action, numbers), reply);
        }
    }

    #[test]
    fn both_action_formats_parse_back_and_match_their_grammar() {
        let a = [0.25, -0.5, 1.0, -1.0];
        for numbers in [Numbers::Paper, Numbers::Compact] {
            let text = action_message(&a, numbers);
            assert_eq!(parse_reply(&text), ParseOutcome::Ok(a), "{text}");
            let g = numbers.grammar();
            assert!(g.contains(&format!("\"{}\"", numbers.separator())), "{g}");
        }
        assert!(Numbers::Compact.grammar().contains("[0-9] [0-9]? )"));
        assert!(Numbers::Paper.grammar().contains("[0-9] [0-9]? [0-9]? )"));
    }

    /// (-2.985 is -2.98499.. in binary, so it rounds to -2.98.)
    #[test]
    fn restyle_rewrites_the_examples_and_nothing_else() {
        let paper = "For example: \"state = [2.027, -0.567, -1.130, 1.731, 0.982, 1.120, 2.382, \
                     -4.036, 0.414, 4.067, -2.985, 0.866, -2.182, -1.677], reward = -0.177, \
                     goalDist = 0.050, reachDist = 0.177, successRate = 0.000\". Return \
                     \"action = [0.22, 0.33, 0.56, 0.01]\"; action = [not, numbers] stays.";
        assert_eq!(restyle(paper, Numbers::Paper), paper);
        assert_eq!(
            restyle(paper, Numbers::Compact),
            "For example: \"state = [2.027,-0.567,-1.130,1.731,0.982,1.120,2.382,\
             -4.04,0.41,4.07,-2.98,0.87,-2.18,-1.68], reward = -0.177, \
             goalDist = 0.050, reachDist = 0.177, successRate = 0\". Return \
             \"action = [0.22,0.33,0.56,0.01]\"; action = [not, numbers] stays."
        );
    }
}
