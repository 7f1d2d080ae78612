//! Reply -> action. Accepts the first well-formed `action = [a, b, c, d]`
//! anywhere in the reply (code fences, prose, spaces and case around it are
//! tolerated) and the JSON form `{"action": [a, b, c, d]}` of json_schema
//! decoding. Anything else is a [`ParseIssue`]: data for the repair turn
//! and the records, never an error.

use serde::{Deserialize, Serialize};

use crate::types::Action;

/// What a reply yields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ParseOutcome {
    /// Four finite numbers, all in [-1, 1].
    Ok(Action),
    /// Four finite numbers; `count` of them were outside [-1, 1] and were
    /// clipped.
    Clipped(Action, usize),
    /// No usable action.
    Issue(ParseIssue),
}

/// Why a reply has no usable action. `Display` is the sentence shown to the
/// LLM in the corrective turn.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum ParseIssue {
    #[error("the reply contains no `action = [dx, dy, dz, grip]`")]
    NoAction,
    #[error("the action has {0} numbers, it needs exactly 4")]
    WrongArity(usize),
    #[error("number {} of the action is not a finite number", .0 + 1)]
    NotFinite(usize),
    #[error("the action uses decimal commas; write decimals with a point, e.g. 0.25")]
    DecimalComma,
    #[error("`{0}` in the action is not a number")]
    Unparseable(String),
}

/// The first well-formed action of `reply`; when there is none, the issue of
/// the first candidate (`NoAction` when there is no candidate).
pub fn parse_reply(reply: &str) -> ParseOutcome {
    let mut first_issue = None;
    for list in candidates(reply) {
        match parse_list(list) {
            Ok(action) => return clip(action),
            Err(issue) => {
                first_issue.get_or_insert(issue);
            }
        }
    }
    ParseOutcome::Issue(first_issue.unwrap_or(ParseIssue::NoAction))
}

fn clip(action: Action) -> ParseOutcome {
    let count = action.iter().filter(|a| a.abs() > 1.0).count();
    let clipped = action.map(|a| a.clamp(-1.0, 1.0));
    if count == 0 {
        ParseOutcome::Ok(clipped)
    } else {
        ParseOutcome::Clipped(clipped, count)
    }
}

/// The bracket contents after each `action` keyword followed by `=` or `:`
/// (optionally quoted, as in JSON), in order of appearance.
fn candidates(reply: &str) -> Vec<&str> {
    let lower = reply.to_ascii_lowercase();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(pos) = lower[from..].find("action") {
        let start = from + pos + "action".len();
        from = start;
        let rest = &reply[start..];
        let rest = rest.strip_prefix('"').unwrap_or(rest).trim_start();
        let Some(rest) = rest.strip_prefix('=').or_else(|| rest.strip_prefix(':')) else {
            continue;
        };
        let rest = rest.trim_start();
        // The paper's examples quote the whole line: `"action = [..]"`.
        let rest = rest.strip_prefix('"').unwrap_or(rest).trim_start();
        let Some(rest) = rest.strip_prefix('[') else {
            continue;
        };
        if let Some(end) = rest.find(']') {
            out.push(&rest[..end]);
        }
    }
    out
}

fn parse_list(list: &str) -> Result<Action, ParseIssue> {
    let tokens: Vec<&str> = list.split(',').map(str::trim).collect();
    if tokens.len() != 4 {
        let b = list.as_bytes();
        let digit_comma_digit = (1..b.len().saturating_sub(1))
            .any(|i| b[i] == b',' && b[i - 1].is_ascii_digit() && b[i + 1].is_ascii_digit());
        if digit_comma_digit && tokens.len() > 4 {
            return Err(ParseIssue::DecimalComma);
        }
        if tokens.iter().all(|t| t.is_empty()) {
            return Err(ParseIssue::WrongArity(0));
        }
        return Err(ParseIssue::WrongArity(tokens.len()));
    }
    let mut action = [0.0; 4];
    for (i, token) in tokens.iter().enumerate() {
        let token = token.strip_prefix('+').unwrap_or(token);
        // Rust's float parser also takes `inf`, `NaN` and `infinity`; they,
        // and overflowing literals such as 1e309, are not finite.
        let value: f64 = token
            .parse()
            .map_err(|_| ParseIssue::Unparseable(tokens[i].to_owned()))?;
        if !value.is_finite() {
            return Err(ParseIssue::NotFinite(i));
        }
        action[i] = value;
    }
    Ok(action)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ParseOutcome::{Clipped, Issue, Ok};

    #[test]
    fn reply_table() {
        let table: Vec<(&str, ParseOutcome)> = vec![
            (
                "action = [0.22, 0.33, 0.56, 0.01]",
                Ok([0.22, 0.33, 0.56, 0.01]),
            ),
            ("action=[0.1,0.2,0.3,0.4]", Ok([0.1, 0.2, 0.3, 0.4])),
            (
                "  action   =   [ 0.1 ,  -0.2 , 0.3 ,0.4 ]  ",
                Ok([0.1, -0.2, 0.3, 0.4]),
            ),
            (
                "```\naction = [-0.5, 0.0, -1.0, 1]\n```",
                Ok([-0.5, 0.0, -1.0, 1.0]),
            ),
            (
                "```text\naction = [0.1, 0.2, 0.3, 0.4]\n```\n",
                Ok([0.1, 0.2, 0.3, 0.4]),
            ),
            (
                "The hand is 0.2 m from the button, so I move forward.\naction = [0.000, 1.000, -0.050, -1.000]\nThis should reduce reachDist.",
                Ok([0.0, 1.0, -0.05, -1.0]),
            ),
            (
                "\"action = [0.22, 0.33, 0.56, 0.01]\"",
                Ok([0.22, 0.33, 0.56, 0.01]),
            ),
            (
                "Action = [+0.5, .25, -0., 1e-2]",
                Ok([0.5, 0.25, 0.0, 0.01]),
            ),
            (
                "{\"action\": [0.1, -0.2, 0.3, -0.4]}",
                Ok([0.1, -0.2, 0.3, -0.4]),
            ),
            ("{\"action\":[1,0,0,-1]}", Ok([1.0, 0.0, 0.0, -1.0])),
            (
                "```json\n{ \"action\" : [ 0.5, 0.5, 0.5, 0.5 ] }\n```",
                Ok([0.5, 0.5, 0.5, 0.5]),
            ),
            (
                "action = [1.5, -2, 0.3, 0.4]",
                Clipped([1.0, -1.0, 0.3, 0.4], 2),
            ),
            ("action = [10, 10, 10, 10]", Clipped([1.0; 4], 4)),
            ("action = [0.1, 0.2, 0.3]", Issue(ParseIssue::WrongArity(3))),
            (
                "action = [0.1, 0.2, 0.3, 0.4, 0.5]",
                Issue(ParseIssue::WrongArity(5)),
            ),
            ("action = []", Issue(ParseIssue::WrongArity(0))),
            (
                "action = [NaN, 0.2, 0.3, 0.4]",
                Issue(ParseIssue::NotFinite(0)),
            ),
            (
                "action = [0.1, 0.2, 1e309, 0.4]",
                Issue(ParseIssue::NotFinite(2)),
            ),
            (
                "action = [0.1, -inf, 0.3, 0.4]",
                Issue(ParseIssue::NotFinite(1)),
            ),
            (
                "action = [0,22, 0,33, 0,56, 0,01]",
                Issue(ParseIssue::DecimalComma),
            ),
            (
                "action = [0,5, -0,3, 0,1, 0]",
                Issue(ParseIssue::DecimalComma),
            ),
            (
                "action = [a, b, c, d]",
                Issue(ParseIssue::Unparseable("a".into())),
            ),
            (
                "action = [0.1; 0.2; 0.3; 0.4]",
                Issue(ParseIssue::WrongArity(1)),
            ),
            ("action = [0.1, 0.2, 0.3, 0.4", Issue(ParseIssue::NoAction)),
            ("I will move the arm forward.", Issue(ParseIssue::NoAction)),
            ("[0.1, 0.2, 0.3, 0.4]", Issue(ParseIssue::NoAction)),
            ("", Issue(ParseIssue::NoAction)),
            (
                "The action should be small. action = [0.1, 0.2, 0.3, 0.4]",
                Ok([0.1, 0.2, 0.3, 0.4]),
            ),
            (
                "action = [0.1, 0.2]\naction = [0.3, 0.3, 0.3, 0.3]",
                Ok([0.3, 0.3, 0.3, 0.3]),
            ),
        ];
        let mut failures = Vec::new();
        for (reply, expected) in &table {
            let got = parse_reply(reply);
            if &got != expected {
                failures.push(format!("{reply:?}: got {got:?}, expected {expected:?}"));
            }
        }
        assert!(failures.is_empty(), "{}", failures.join("\n"));
    }

    #[test]
    fn issues_read_as_sentences() {
        assert_eq!(
            ParseIssue::WrongArity(3).to_string(),
            "the action has 3 numbers, it needs exactly 4"
        );
        assert_eq!(
            ParseIssue::NotFinite(2).to_string(),
            "number 3 of the action is not a finite number"
        );
    }
}
