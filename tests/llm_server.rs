//! The LLM phase against the real local LLM server (llama.cpp with
//! SmolLM2-135M on 127.0.0.1:8080, started by `scripts/llm-server.sh start`,
//! which `scripts/test.sh` does before the tests), through the real binary.

use std::path::{Path, PathBuf};

use serde_json::Value;

const SECRET: &str = "sk-crto-test-4f1b9a2e-never-written";

/// The server has one slot: tests in parallel would evict each other's
/// prompt cache, so they take turns.
static SERVER: std::sync::Mutex<()> = std::sync::Mutex::new(());

mod common;

fn crto(out: &Path, args: &[&str]) -> std::process::Output {
    common::crto()
        .args(args)
        .arg("--headless")
        .arg("--out")
        .arg(out.join("runs"))
        // The local server ignores the key; it is here to prove that no
        // artifact ever holds it.
        .env("OPENAI_API_KEY", SECRET)
        .output()
        .unwrap()
}

/// `crto run workflows/button-press-lcct.toml` (LCCT: the LLM phase alone)
/// with these `--set` overrides.
fn lcct(out: &Path, sets: &[&str]) -> std::process::Output {
    let mut args = vec!["run", "workflows/button-press-lcct.toml"];
    for set in sets {
        args.extend(["--set", set]);
    }
    crto(out, &args)
}

fn server_is_up() {
    let up = std::net::TcpStream::connect("127.0.0.1:8080").is_ok();
    assert!(
        up,
        "no LLM server on 127.0.0.1:8080: start it with `bash scripts/llm-server.sh start` \
         (scripts/test.sh does this before the tests)"
    );
}

fn only_run_dir(out: &Path) -> PathBuf {
    let dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .unwrap()
        .flat_map(|t| std::fs::read_dir(t.unwrap().path()).unwrap())
        .map(|d| d.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs.into_iter().next().unwrap()
}

fn records(dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("llm.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn assert_ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "crto failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

/// No file of the run directory holds the API key.
fn assert_no_secret(dir: &Path) {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(path) = stack.pop() {
        if path.is_dir() {
            stack.extend(std::fs::read_dir(&path).unwrap().map(|e| e.unwrap().path()));
        } else {
            let bytes = std::fs::read(&path).unwrap();
            let text = String::from_utf8_lossy(&bytes);
            assert!(
                !text.contains(SECRET),
                "{} holds the API key",
                path.display()
            );
        }
    }
}

#[test]
fn a_constrained_llm_phase_on_button_press_then_its_exact_replay() {
    let _turn = SERVER.lock().unwrap_or_else(|e| e.into_inner());
    server_is_up();
    // LCCT for 20 steps: the LLM phase alone, with the grammar.
    let out = tempfile::tempdir().unwrap();
    let run = lcct(
        out.path(),
        &[
            "task.horizon=20",
            "llm.constrain=\"grammar\"",
            // The paper's memory: the conversation only grows, so every
            // call after the first is a cache hit but for the newest step.
            "llm.memory=\"all\"",
        ],
    );
    assert_ok(&run);
    let dir = only_run_dir(&out.path().join("runs"));
    let records = records(&dir);
    assert_eq!(
        records.len(),
        20,
        "one compliant reply per step with the grammar"
    );
    let mut cached_after_first = 0;
    for (i, r) in records.iter().enumerate() {
        assert_eq!(r["step"], i as u64);
        assert!(
            r["reply"].as_str().unwrap().starts_with("action = ["),
            "{r}"
        );
        let parse = r["parse"]["result"].as_str().unwrap();
        assert!(
            parse == "ok" || parse == "clipped",
            "step {i}: format exception {parse} with the grammar"
        );
        assert!(
            r["prompt_tokens"].as_u64().unwrap() > 3000,
            "the prompt carries the five sections and D_dem"
        );
        assert!(r["completion_tokens"].as_u64().unwrap() > 0);
        if i > 0 {
            cached_after_first += r["cached_tokens"].as_u64().unwrap();
            // Prefix caching: only about the newest step is read anew.
            let uncached =
                r["prompt_tokens"].as_u64().unwrap() - r["cached_tokens"].as_u64().unwrap();
            assert!(
                uncached < 400,
                "step {i}: {uncached} uncached prompt tokens"
            );
        }
        // llama.cpp's own account of the call, recorded as it sent it.
        let t = &r["timings"];
        assert!(t["predicted_n"].as_u64().unwrap() > 0, "step {i}: {t}");
        assert!(
            t["predicted_per_token_ms"].as_f64().unwrap() > 0.0,
            "step {i}: {t}"
        );
        assert!(t["prompt_ms"].as_f64().unwrap() > 0.0, "step {i}: {t}");
        let evaluated = t["prompt_n"].as_u64().unwrap();
        assert!(evaluated >= 1, "step {i}: {t}");
        if i > 0 {
            assert!(
                evaluated < 400,
                "step {i}: {evaluated} prompt tokens evaluated"
            );
        }
    }
    assert!(
        cached_after_first > 0,
        "the server's prompt cache was never hit"
    );
    // scripts/llm-server.sh turns on speculative decoding from the context:
    // a reply that repeats an earlier one is mostly drafted and accepted.
    let accepted: u64 = records
        .iter()
        .filter_map(|r| r["timings"]["draft_n_accepted"].as_u64())
        .sum();
    assert!(
        accepted > 0,
        "no drafted token was accepted: the server on 127.0.0.1:8080 runs without \
         speculative decoding, so it is not the one scripts/llm-server.sh starts; stop it \
         (scripts/llm-server.sh stop, or kill the process holding the port) and run again"
    );
    let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    assert_eq!(events.matches("\"type\":\"llm_replied\"").count(), 20);
    assert_no_secret(&dir);
    // `crto plot` draws the timings.
    let plot = common::crto().arg("plot").arg(&dir).output().unwrap();
    assert_ok(&plot);
    assert!(dir.join("plots/llm.png").is_file(), "no llm.png");

    // Replay: the same LLM phase again from llm.jsonl, without the network.
    let again = tempfile::tempdir().unwrap();
    let replay_from = dir.join("llm.jsonl");
    let run = lcct(
        again.path(),
        &[
            "task.horizon=20",
            "llm.memory=\"all\"",
            "llm.provider=\"replay\"",
            &format!("llm.replay=\"{}\"", replay_from.display()),
            "llm.base_url=\"http://127.0.0.1:9/v1\"",
        ],
    );
    assert_ok(&run);
    let replayed = only_run_dir(&again.path().join("runs"));
    let memory = |d: &Path| std::fs::read_to_string(d.join("memory.jsonl")).unwrap();
    assert_eq!(
        memory(&dir),
        memory(&replayed),
        "the replay took other actions"
    );
    let actions = |rs: &[Value]| rs.iter().map(|r| r["action"].clone()).collect::<Vec<_>>();
    let replayed_records = self::records(&replayed);
    assert_eq!(actions(&records), actions(&replayed_records));
    // No server worked on a replayed reply: it has no timings.
    assert!(replayed_records.iter().all(|r| r.get("timings").is_none()));
}

/// `llm.numbers = "compact"` against the real server: the grammar asks for
/// the compact action, the model answers in it, and the first prompt (the
/// five sections and the demonstrations) takes at least 10 % fewer tokens
/// than in the paper's format.
#[test]
fn the_compact_format_is_sent_answered_and_shorter() {
    let _turn = SERVER.lock().unwrap_or_else(|e| e.into_inner());
    server_is_up();
    let first_prompt = |numbers: &str| {
        let out = tempfile::tempdir().unwrap();
        let run = lcct(
            out.path(),
            &["task.horizon=2", &format!("llm.numbers=\"{numbers}\"")],
        );
        assert_ok(&run);
        let records = records(&only_run_dir(&out.path().join("runs")));
        assert_eq!(records.len(), 2, "{numbers}");
        (records[0]["prompt_tokens"].as_u64().unwrap(), records)
    };
    let (paper, _) = first_prompt("paper");
    let (compact, records) = first_prompt("compact");
    assert!(
        (compact as f64) < 0.9 * paper as f64,
        "compact {compact} vs paper {paper} prompt tokens"
    );
    for r in &records {
        assert_eq!(r["parse"]["result"], "ok", "{r}");
        let reply = r["reply"].as_str().unwrap();
        let list = reply
            .strip_prefix("action = [")
            .and_then(|l| l.strip_suffix(']'))
            .unwrap_or_else(|| panic!("{reply}"));
        assert!(
            list.split(',')
                .all(|v| !v.contains(' ') && v.split('.').nth(1).is_none_or(|d| d.len() <= 2)),
            "{reply}"
        );
        let sent = r["sent"].as_str().unwrap();
        assert!(!sent[..sent.find(']').unwrap()].contains(", "), "{sent}");
    }
}

#[test]
fn unconstrained_replies_are_repaired_or_fall_back_and_are_counted() {
    let _turn = SERVER.lock().unwrap_or_else(|e| e.into_inner());
    server_is_up();
    // With the 20 demonstration turns in its prompt SmolLM2-135M follows
    // the format even unconstrained; without them it does not, which is
    // what this test needs to see the repair path for real.
    let out = tempfile::tempdir().unwrap();
    let no_demos = out.path().join("no-demos.jsonl");
    std::fs::write(&no_demos, "").unwrap();
    let demos = format!("prompts.demos=\"{}\"", no_demos.display());
    let run = lcct(
        out.path(),
        &[
            "task.horizon=3",
            "llm.constrain=\"none\"",
            "llm.repairs=1",
            &demos,
        ],
    );
    assert_ok(&run);
    let dir = only_run_dir(&out.path().join("runs"));
    let records = records(&dir);
    let count = |what: &str| {
        records
            .iter()
            .filter(|r| r["parse"]["result"] == what)
            .count()
    };
    let (rejected, fallback, repaired, ok) = (
        count("rejected"),
        count("fallback"),
        count("repaired"),
        count("ok"),
    );
    println!(
        "3 steps without a grammar: {ok} ok, {rejected} rejected, {repaired} repaired, {fallback} fallback"
    );
    // Every step ends in exactly one accepted outcome.
    assert_eq!(
        ok + count("clipped") + repaired + fallback,
        3,
        "{records:?}"
    );
    // The toy model does not follow the format on its own.
    assert!(
        rejected > 0,
        "no format exception without the grammar: {records:?}"
    );
    assert_eq!(
        rejected,
        repaired + fallback,
        "each rejected reply got one corrective turn (repairs = 1)"
    );
    for r in records
        .iter()
        .filter(|r| r["parse"]["result"] == "fallback")
    {
        assert_eq!(
            r["action"],
            serde_json::json!([0.0, 0.0, 0.0, 0.0]),
            "the fallback is the zero action"
        );
    }
    assert_no_secret(&dir);
}
