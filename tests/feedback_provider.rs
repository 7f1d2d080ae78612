//! The `feedback` provider (a stand-in for a reasoning LLM that reads only
//! the messages) on the real shipped button-press scene: `crto run` with
//! method lcct and H = 20, its reachDist read back from the run's files.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crto::llm::numbers::action_message;
use crto::llm::prompt::{Conversation, PromptSections, render_system};
use crto::llm::{Memory, Message, Numbers, ParseOutcome, feedback_action, parse_reply};
use crto::sim::TaskKind;

mod common;
use common::crto;

fn run_dir(out: &Path) -> PathBuf {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .flat_map(|task| std::fs::read_dir(task.unwrap().path()).unwrap())
        .map(|d| d.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs.pop().unwrap()
}

fn lines(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The number after `key = ` in a state turn.
fn field(text: &str, key: &str) -> f64 {
    let at = text.find(&format!("{key} = ")).unwrap() + key.len() + 3;
    let rest = &text[at..];
    rest[..rest.find(',').unwrap_or(rest.len())]
        .parse()
        .unwrap()
}

/// reachDist before the first step and after the last, and the replies'
/// provider, for `crto run` of `workflow` with extra `--set`s.
fn reach_over_the_phase(workflow: &str, seed: u64, sets: &[&str]) -> (f64, f64, Vec<Value>) {
    let out = tempfile::tempdir().unwrap();
    let result = crto()
        .args(["run", workflow, "--headless"])
        .args(["--set", "llm.provider=feedback", "--set", "task.horizon=20"])
        .args(["--set", &format!("seed={seed}")])
        .args(sets.iter().flat_map(|s| ["--set", s]))
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let dir = run_dir(out.path());
    let llm = lines(&dir.join("llm.jsonl"));
    let start = field(llm[0]["sent"].as_str().unwrap(), "reachDist");
    let memory = lines(&dir.join("memory.jsonl"));
    let last = memory.last().unwrap();
    assert_eq!(last["t"], 19, "{last}");
    (start, last["reach_dist"].as_f64().unwrap(), llm)
}

/// The hand drifts toward the button by itself after reset: with zero
/// actions reachDist ends the 20 steps at 0.076, 0.105 and 0.085 m on seeds
/// 1, 2 and 4 (from 0.147, 0.153, 0.117). The provider (memory "last:8",
/// as the workflow ships) ends them at 0.046, 0.026 and 0.050 m; the bound
/// 0.06 m is well below doing nothing.
#[test]
fn feedback_brings_reach_dist_down_on_button_press() {
    for seed in [1, 2, 4] {
        let (start, end, llm) = reach_over_the_phase("workflows/button-press-lcct.toml", seed, &[]);
        assert_eq!(llm.len(), 20);
        assert!(
            llm.iter()
                .all(|r| r["provider"] == "feedback" && r["parse"]["result"] == "ok")
        );
        // The first three replies are the probes.
        assert_eq!(llm[0]["reply"], "action = [1.000, 0.000, 0.000, -1.000]");
        assert_eq!(llm[2]["reply"], "action = [0.000, 0.000, 1.000, -1.000]");
        assert!(start > 0.11, "seed {seed}: start {start}");
        assert!(end < 0.06, "seed {seed}: {start} -> {end}");
    }
}

/// With `llm.numbers = "compact"` the provider reads the compact state
/// turns (the distances keep their 3 decimals), answers in that format, and
/// steers as well: the same bound as above on seeds 1 and 2.
#[test]
fn feedback_reads_and_answers_the_compact_format() {
    for seed in [1, 2] {
        let (start, end, llm) = reach_over_the_phase(
            "workflows/button-press-lcct.toml",
            seed,
            &["llm.numbers=\"compact\""],
        );
        assert_eq!(llm.len(), 20);
        assert!(llm.iter().all(|r| r["parse"]["result"] == "ok"));
        assert_eq!(llm[0]["reply"], "action = [1.00,0.00,0.00,-1.00]");
        for r in &llm {
            let sent = r["sent"].as_str().unwrap();
            assert!(!sent.contains(", -") && sent.contains("],"), "{sent}");
            assert!(
                sent.ends_with("successRate = 0") || sent.ends_with("successRate = 1"),
                "{sent}"
            );
            let reply = r["reply"].as_str().unwrap();
            let list = &reply["action = [".len()..reply.len() - 1];
            assert!(
                list.split(',')
                    .all(|v| v.split('.').nth(1).map(str::len) == Some(2)),
                "{reply}"
            );
        }
        assert!(start > 0.11, "seed {seed}: start {start}");
        assert!(end < 0.06, "seed {seed}: {start} -> {end}");
    }
}

#[test]
fn check_accepts_the_feedback_provider_for_crto_and_lcct() {
    for workflow in [
        "workflows/button-press-crto.toml",
        "workflows/window-close-lcct.toml",
    ] {
        let out = crto()
            .args(["check", workflow, "--set", "llm.provider=feedback"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{workflow}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let out = crto()
        .args([
            "check",
            "workflows/button-press-crto.toml",
            "--set",
            "llm.provider=fedback",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("feedback"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Method crto runs its LLM phase (H = 20) through the provider, then the
/// optimiser.
#[test]
fn crto_runs_its_llm_phase_with_the_feedback_provider() {
    let out = tempfile::tempdir().unwrap();
    let result = crto()
        .args(["run", "workflows/button-press-crto.toml", "--headless"])
        .args([
            "--set",
            "llm.provider=feedback",
            "--set",
            "lqr.iterations=1",
        ])
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let dir = run_dir(out.path());
    let llm = lines(&dir.join("llm.jsonl"));
    assert_eq!(llm.len(), 20);
    assert!(llm.iter().all(|r| r["provider"] == "feedback"));
    let csv = std::fs::read_to_string(dir.join("iterations.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        3,
        "a header, row 0 and row 1 (the final controller):\n{csv}"
    );
}

fn reply(messages: &[Message]) -> String {
    action_message(&feedback_action(messages), Numbers::Paper)
}

use crto::llm::feedback::GRIP;

/// A recorded transcript: the state turns and replies of `crto run
/// workflows/button-press-lcct.toml --set llm.provider=feedback --set
/// task.horizon=20 --set llm.memory=all` at seed 1. Fed back turn by turn
/// after the shipped system message and demonstrations, every reply comes
/// out again exactly; without the demonstrations too. Nothing here reaches
/// the simulator: the provider gets the messages only.
#[test]
fn a_recorded_transcript_gives_the_recorded_replies() {
    #[derive(serde::Deserialize)]
    struct Turn {
        sent: String,
        reply: String,
    }
    let turns: Vec<Turn> = include_str!("data/feedback/button_press_s1.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(turns.len(), 20);
    let kind = TaskKind::ButtonPress;
    let sections = PromptSections::shipped(Path::new("prompts"), kind.name()).unwrap();
    let mut spec = kind.spec();
    spec.horizon = 20;
    let system = render_system(
        &sections,
        &crto::runner::agent::task_facts(&spec, 20),
        Numbers::Paper,
    )
    .unwrap();
    let demos = crto::llm::demos::load(Path::new("prompts/button-press/demos.jsonl")).unwrap();
    for demo_steps in [&demos[..], &[]] {
        let mut messages =
            Conversation::new(system.clone(), demo_steps, Memory::All, Numbers::Paper).request();
        for (step, turn) in turns.iter().enumerate() {
            messages.push(Message::user(turn.sent.clone()));
            assert_eq!(reply(&messages), turn.reply, "step {step}");
            messages.push(Message::assistant(turn.reply.clone()));
        }
    }
    // The probes, then it heads +y and down, toward the button.
    assert_eq!(turns[1].reply, "action = [0.000, 1.000, 0.000, -1.000]");
    let ParseOutcome::Ok(late) = parse_reply(&turns[19].reply) else {
        panic!()
    };
    assert!(late[3] == GRIP, "{late:?}");
}
