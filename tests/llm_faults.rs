//! The `openai` client against a real HTTP server on 127.0.0.1 that
//! answers canned HTTP/1.1 responses: retries, Retry-After, timeouts, bad
//! bodies, huge bodies and the API key. Every server thread is bounded by a
//! deadline, every client by its timeout and retries.

use std::net::TcpListener;
use std::time::{Duration, Instant};

use crto::llm::{ClientConfig, Conversation, LlmError, LlmSession, Message, OpenAiClient, Secret};
use crto::llm::{Constrain, LlmConfig, Memory, Numbers};
use crto::types::Feedback;

mod common;

#[path = "common/server.rs"]
mod server;
use server::*;

fn config(base_url: &str, retries: u32, timeout: Duration) -> ClientConfig {
    ClientConfig {
        retries,
        timeout,
        backoff: Duration::from_millis(20),
        ..ClientConfig::from_llm(&LlmConfig {
            base_url: base_url.into(),
            ..LlmConfig::default()
        })
    }
}

fn client(base_url: &str, retries: u32) -> OpenAiClient {
    OpenAiClient::new(config(base_url, retries, Duration::from_secs(5)), None).unwrap()
}

fn msgs() -> Vec<Message> {
    vec![
        Message::system("sys"),
        Message::user("state = [0.000], reward = 0.000"),
    ]
}

#[test]
fn connection_refused_is_a_clear_error_after_retries() {
    let addr = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let base = format!("http://{addr}/v1");
    let started = Instant::now();
    let err = client(&base, 2).chat(&msgs()).unwrap_err();
    assert!(started.elapsed() < Duration::from_secs(5));
    let text = err.to_string();
    assert!(
        matches!(err, LlmError::GaveUp { attempts: 3, .. }),
        "{err:?}"
    );
    assert!(
        text.starts_with(&format!(
            "the LLM endpoint {base}/chat/completions failed after 3 attempt(s): cannot connect"
        )),
        "{text}"
    );
    assert!(
        text.contains("check that the server is running and answers at"),
        "{text}"
    );
}

#[test]
fn server_error_then_success_is_retried() {
    let server = Server::start(vec![
        status(500, "{\"error\":\"overloaded\"}"),
        status(503, "busy"),
        ok("action = [0.1, 0.2, 0.3, 0.4]"),
    ]);
    let reply = client(&server.base_url(), 3).chat(&msgs()).unwrap();
    assert_eq!(reply.text, "action = [0.1, 0.2, 0.3, 0.4]");
    assert_eq!(
        (
            reply.usage.prompt_tokens,
            reply.usage.cached_tokens,
            reply.usage.completion_tokens
        ),
        (Some(120), Some(100), Some(14))
    );
    assert_eq!(server.requests().len(), 3);
}

#[test]
fn server_errors_past_the_retries_give_up_with_the_last_status() {
    let server = Server::start(vec![status(502, "bad gateway")]);
    let err = client(&server.base_url(), 1)
        .chat(&msgs())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("failed after 2 attempt(s): HTTP 502: bad gateway"),
        "{err}"
    );
    assert_eq!(server.requests().len(), 2);
}

#[test]
fn too_many_requests_honours_retry_after() {
    let mut limited = status(429, "{\"error\":\"rate limited\"}");
    limited.headers.push(("retry-after", "1".into()));
    let server = Server::start(vec![limited, ok("action = [0, 0, 0, 1]")]);
    let started = Instant::now();
    let reply = client(&server.base_url(), 2).chat(&msgs()).unwrap();
    let waited = started.elapsed();
    assert_eq!(reply.text, "action = [0, 0, 0, 1]");
    assert!(waited >= Duration::from_secs(1), "waited only {waited:?}");
    assert!(waited < Duration::from_secs(4), "waited {waited:?}");
    assert_eq!(server.requests().len(), 2);
}

#[test]
fn a_huge_retry_after_is_capped_by_the_timeout() {
    let mut limited = status(429, "{\"error\":\"rate limited\"}");
    limited.headers.push(("retry-after", "100000".into()));
    let server = Server::start(vec![limited, ok("action = [0, 0, 0, 1]")]);
    let timeout = Duration::from_secs(2);
    let client = OpenAiClient::new(config(&server.base_url(), 1, timeout), None).unwrap();
    let started = Instant::now();
    let reply = client.chat(&msgs()).unwrap();
    let waited = started.elapsed();
    assert_eq!(reply.text, "action = [0, 0, 0, 1]");
    assert!(waited >= timeout, "waited only {waited:?}");
    assert!(
        waited < Duration::from_secs(6),
        "waited {waited:?}, past llm.timeout_s"
    );
}

#[test]
fn a_cancel_ends_a_request_in_flight_at_once() {
    let mut slow = ok("action = [0, 0, 0, 1]");
    slow.delay = Duration::from_secs(20);
    let server = Server::start(vec![slow]);
    let cancel = crto::llm::Cancel::default();
    let client = OpenAiClient::new(config(&server.base_url(), 3, Duration::from_secs(60)), None)
        .unwrap()
        .with_cancel(cancel.clone());
    let flag = cancel.clone();
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        flag.store(true, std::sync::atomic::Ordering::SeqCst);
    });
    let started = Instant::now();
    let err = client.chat(&msgs()).unwrap_err();
    assert!(matches!(err, LlmError::Cancelled { .. }), "{err}");
    assert!(
        started.elapsed() < Duration::from_secs(2),
        "{:?}",
        started.elapsed()
    );
    assert_eq!(server.requests().len(), 1, "no retry after a cancel");
}

#[test]
fn a_slow_reply_times_out_and_is_retried() {
    let mut slow = ok("action = [1, 1, 1, 1]");
    slow.delay = Duration::from_secs(2);
    let server = Server::start(vec![slow, ok("action = [0.5, 0, 0, 0]")]);
    let c = OpenAiClient::new(
        config(&server.base_url(), 1, Duration::from_millis(400)),
        None,
    )
    .unwrap();
    let started = Instant::now();
    assert_eq!(c.chat(&msgs()).unwrap().text, "action = [0.5, 0, 0, 0]");
    assert!(
        started.elapsed() < Duration::from_millis(1800),
        "{:?}",
        started.elapsed()
    );

    let mut slow = ok("late");
    slow.delay = Duration::from_secs(2);
    let server = Server::start(vec![slow]);
    let c = OpenAiClient::new(
        config(&server.base_url(), 1, Duration::from_millis(300)),
        None,
    )
    .unwrap();
    let err = c.chat(&msgs()).unwrap_err().to_string();
    assert!(
        err.contains("failed after 2 attempt(s): no reply within 0.3 s (timeout)"),
        "{err}"
    );
}

#[test]
fn invalid_json_is_reported_not_retried() {
    let server = Server::start(vec![status(200, "<html>not json</html>")]);
    let err = client(&server.base_url(), 3).chat(&msgs()).unwrap_err();
    assert!(matches!(err, LlmError::BadResponse { .. }), "{err:?}");
    let text = err.to_string();
    assert!(
        text.starts_with(&format!(
            "the LLM endpoint {}/chat/completions sent an unusable reply: the body is not JSON",
            server.base_url()
        )),
        "{text}"
    );
    assert!(text.contains("<html>not json</html>"), "{text}");
    assert_eq!(server.requests().len(), 1);
}

#[test]
fn empty_choices_is_reported() {
    let server = Server::start(vec![status(200, "{\"choices\": [], \"usage\": {}}")]);
    let err = client(&server.base_url(), 3)
        .chat(&msgs())
        .unwrap_err()
        .to_string();
    assert!(
        err.ends_with("sent an unusable reply: `choices` is empty"),
        "{err}"
    );
    assert_eq!(server.requests().len(), 1);
}

#[test]
fn a_client_error_is_not_retried_and_says_what_to_check() {
    let server = Server::start(vec![status(404, "{\"error\":\"model not found\"}")]);
    let err = client(&server.base_url(), 3)
        .chat(&msgs())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("answered HTTP 404: {\"error\":\"model not found\"}; check llm.base_url"),
        "{err}"
    );
    assert_eq!(server.requests().len(), 1);
}

#[test]
fn a_one_megabyte_reply_is_parsed_and_a_huge_one_rejected() {
    let content = format!("{}\naction = [0.1, 0.1, 0.1, 0.1]", "x".repeat(1 << 20));
    let server = Server::start(vec![ok(&content)]);
    let started = Instant::now();
    let reply = client(&server.base_url(), 0).chat(&msgs()).unwrap();
    assert_eq!(reply.text.len(), content.len());
    assert_eq!(
        crto::llm::parse_reply(&reply.text),
        crto::llm::ParseOutcome::Ok([0.1; 4])
    );
    assert!(started.elapsed() < Duration::from_secs(5));

    let server = Server::start(vec![ok(&"y".repeat(5 << 20))]);
    let err = client(&server.base_url(), 2)
        .chat(&msgs())
        .unwrap_err()
        .to_string();
    assert!(
        err.ends_with("sent an unusable reply: the body exceeds 4 MiB (HTTP 200)"),
        "{err}"
    );
    assert_eq!(server.requests().len(), 1);
}

#[test]
fn the_request_is_an_openai_chat_completion() {
    let server = Server::start(vec![ok("action = [0, 0, 0, 0]")]);
    let mut cfg = config(&server.base_url(), 0, Duration::from_secs(5));
    cfg.constrain = Constrain::JsonSchema;
    OpenAiClient::new(cfg, None).unwrap().chat(&msgs()).unwrap();
    let seen = &server.requests()[0];
    assert_eq!(seen.head[0], "POST /v1/chat/completions HTTP/1.1");
    let body: serde_json::Value = serde_json::from_str(&seen.body).unwrap();
    assert_eq!(body["model"], "smollm2-135m-instruct");
    assert_eq!(body["messages"][1]["role"], "user");
    assert_eq!(body["cache_prompt"], true);
    assert_eq!(body["response_format"]["type"], "json_schema");
}

fn authorization(seen: &Seen) -> Option<String> {
    seen.head
        .iter()
        .find(|l| l.to_ascii_lowercase().starts_with("authorization:"))
        .cloned()
}

fn feedback() -> Feedback {
    Feedback {
        step: 0,
        qpos: [0.0; 7],
        qvel: [0.0; 7],
        reward: 0.0,
        reach_dist: 0.2,
        goal_dist: 0.1,
        success: false,
        tcp: [0.0; 3],
        object: [0.0; 3],
        goal: [0.0; 3],
        hand_target: [0.0; 3],
        clearance: None,
    }
}

#[test]
fn the_api_key_is_sent_as_bearer_and_never_shown() {
    const KEY: &str = "sk-test-4f1d2c3b9a";
    const VAR: &str = "CRTO_LLM_FAULTS_TEST_KEY";
    // SAFETY: only this test reads or writes this variable.
    unsafe { std::env::set_var(VAR, KEY) };
    assert_eq!(
        Secret::from_env(VAR).map(|s| s.expose().to_owned()),
        Some(KEY.to_owned())
    );

    // Sent when the variable is set...
    let server = Server::start(vec![ok(&format!(
        "action = [0, 0, 0, 0] (your key was {KEY})"
    ))]);
    let llm = LlmConfig {
        base_url: server.base_url(),
        api_key_env: VAR.into(),
        retries: 0,
        ..LlmConfig::default()
    };
    let c = OpenAiClient::from_llm(&llm).unwrap();
    assert!(!format!("{c:?}").contains(KEY));
    let mut session = LlmSession::new(
        Conversation::new("sys".into(), &[], Memory::All, Numbers::Paper),
        Box::new(c),
        0,
    );
    let outcome = session.step(0, &feedback()).unwrap();
    assert_eq!(
        authorization(&server.requests()[0]).as_deref(),
        Some(format!("authorization: Bearer {KEY}").as_str())
    );
    let record = serde_json::to_string(&outcome.records).unwrap();
    assert!(!record.contains(KEY), "{record}");
    assert!(record.contains("(your key was ***)"), "{record}");

    // ...and kept out of errors, even when the server echoes it.
    for canned in [
        status(401, &format!("{{\"error\":\"invalid key {KEY}\"}}")),
        status(500, &format!("key {KEY} rejected")),
    ] {
        let server = Server::start(vec![canned]);
        let llm = LlmConfig {
            base_url: server.base_url(),
            api_key_env: VAR.into(),
            retries: 0,
            ..LlmConfig::default()
        };
        let err = OpenAiClient::from_llm(&llm)
            .unwrap()
            .chat(&msgs())
            .unwrap_err();
        for text in [err.to_string(), format!("{err:?}")] {
            assert!(!text.contains(KEY), "{text}");
            assert!(text.contains("***"), "{text}");
        }
    }

    // Absent when the variable is not set.
    let server = Server::start(vec![ok("action = [0, 0, 0, 0]")]);
    let llm = LlmConfig {
        base_url: server.base_url(),
        api_key_env: "CRTO_LLM_FAULTS_UNSET_KEY".into(),
        retries: 0,
        ..LlmConfig::default()
    };
    OpenAiClient::from_llm(&llm).unwrap().chat(&msgs()).unwrap();
    assert_eq!(authorization(&server.requests()[0]), None);
}

#[test]
fn a_prompt_past_the_context_window_says_to_shorten_the_memory() {
    // llama.cpp's answer when the conversation outgrows `-c`.
    let server = Server::start(vec![status(
        400,
        "{\"error\":{\"code\":400,\"message\":\"request (8252 tokens) exceeds the available \
         context size (8192 tokens), try increasing it\",\"type\":\"exceed_context_size_error\",\
         \"n_prompt_tokens\":8252,\"n_ctx\":8192}}",
    )]);
    let err = client(&server.base_url(), 3)
        .chat(&msgs())
        .unwrap_err()
        .to_string();
    assert!(err.contains("HTTP 400"), "{err}");
    assert!(err.contains("set llm.memory = \"last:N\""), "{err}");
    assert_eq!(server.requests().len(), 1);
}

// ---------------------------------------------------------------------------
// Whole runs: `crto run` of a CRTO workflow whose LLM is the canned server.
// Whatever the server does, the run directory stays valid: every line of
// its JSONL files parses and summary.json says how the run ended.

/// Runs button-press CRTO (3 LLM steps, 1 iteration) against `base_url`;
/// returns the exit code, stderr and the run directory.
fn run_against(base_url: &str, extra: &[&str]) -> (i32, String, tempfile::TempDir) {
    let out = tempfile::tempdir().unwrap();
    let mut cmd = common::crto();
    cmd.args(["run", "workflows/button-press-crto.toml", "--headless"])
        .args(["--set", &format!("llm.base_url=\"{base_url}\"")])
        .args(["--set", "llm.steps=3", "--set", "lqr.iterations=1"])
        .args(["--set", "llm.timeout_s=2", "--set", "llm.retries=1"]);
    for set in extra {
        cmd.args(["--set", set]);
    }
    let output = cmd.arg("--out").arg(out.path()).output().unwrap();
    (
        output.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&output.stderr).into_owned(),
        out,
    )
}

/// The one run directory under `out`, after checking that its JSONL files
/// parse line by line; returns it with its summary.
fn valid_run_dir(out: &std::path::Path) -> (std::path::PathBuf, serde_json::Value) {
    let runs: Vec<_> = std::fs::read_dir(out.join("button-press-crto"))
        .unwrap()
        .map(|d| d.unwrap().path())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    let dir = runs[0].clone();
    for file in ["events.jsonl", "memory.jsonl", "llm.jsonl"] {
        let text = std::fs::read_to_string(dir.join(file)).unwrap();
        for line in text.lines() {
            serde_json::from_str::<serde_json::Value>(line)
                .unwrap_or_else(|e| panic!("{file}: {e}: {line:.80}"));
        }
    }
    let summary =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    (dir, summary)
}

fn llm_records(dir: &std::path::Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("llm.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn a_run_whose_llm_server_is_down_fails_clearly_and_keeps_a_valid_run_directory() {
    // A port nothing listens on.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let (code, stderr, out) = run_against(&format!("http://127.0.0.1:{port}/v1"), &[]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("the LLM phase failed"), "{stderr}");
    assert!(stderr.contains(&format!("127.0.0.1:{port}")), "{stderr}");
    let (_, summary) = valid_run_dir(out.path());
    assert_eq!(summary["outcome"], "failed");
    assert!(
        summary["message"]
            .as_str()
            .unwrap()
            .contains("failed after 2 attempt(s)"),
        "{summary}"
    );
    assert_eq!(summary["iterations_completed"], 0);
}

#[test]
fn a_run_rides_out_a_500_and_a_429_and_completes() {
    let server = Server::start(vec![
        status(500, "{\"error\":\"overloaded\"}"),
        ok("action = [0.1, 0.0, 0.0, -1.0]"),
        Canned {
            headers: vec![("retry-after", "1".into())],
            ..status(429, "{\"error\":\"slow down\"}")
        },
        ok("action = [0.1, 0.0, 0.0, -1.0]"),
    ]);
    let started = Instant::now();
    let (code, stderr, out) = run_against(&server.base_url(), &[]);
    assert_eq!(code, 0, "{stderr}");
    assert!(started.elapsed() >= Duration::from_secs(1), "Retry-After");
    // Two failed attempts and three steps: five requests.
    assert_eq!(server.requests().len(), 5);
    let (dir, summary) = valid_run_dir(out.path());
    assert_eq!(summary["outcome"], "completed");
    assert_eq!(summary["iterations_completed"], 1);
    let records = llm_records(&dir);
    assert_eq!(records.len(), 3, "one record per step: {records:?}");
    assert!(records.iter().all(|r| r["parse"]["result"] == "ok"));
}

#[test]
fn a_run_whose_llm_answers_garbage_falls_back_and_completes() {
    // Valid HTTP and JSON, no action: every step is repaired up to
    // llm.repairs times, then takes the fallback action.
    let server = Server::start(vec![ok("I am not sure what to do here.")]);
    let (code, stderr, out) = run_against(&server.base_url(), &["llm.repairs=1"]);
    assert_eq!(code, 0, "{stderr}");
    let (dir, summary) = valid_run_dir(out.path());
    assert_eq!(summary["outcome"], "completed");
    let records = llm_records(&dir);
    let results: Vec<&str> = records
        .iter()
        .map(|r| r["parse"]["result"].as_str().unwrap())
        .collect();
    assert_eq!(
        results,
        [
            "rejected", "fallback", "rejected", "fallback", "rejected", "fallback"
        ],
        "{records:?}"
    );
    assert_eq!(server.requests().len(), 6);
}

#[test]
fn a_run_whose_llm_sends_invalid_json_fails_and_keeps_what_it_did() {
    // Step 1 is answered, then the body is not JSON: not retried, the run
    // fails in the LLM phase and step 1 stays on record.
    let server = Server::start(vec![
        ok("action = [0.1, 0.0, 0.0, -1.0]"),
        status(200, "{\"choices\": [tru"),
    ]);
    let (code, stderr, out) = run_against(&server.base_url(), &[]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("unusable reply"), "{stderr}");
    let (dir, summary) = valid_run_dir(out.path());
    assert_eq!(summary["outcome"], "failed");
    assert_eq!(llm_records(&dir).len(), 1);
    assert_eq!(server.requests().len(), 2);
}
