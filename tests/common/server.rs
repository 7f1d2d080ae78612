//! A real HTTP server on 127.0.0.1 that answers canned HTTP/1.1
//! responses and keeps what it was sent, for the `openai` client's tests.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

#[derive(Clone)]
pub struct Canned {
    pub status: u16,
    pub headers: Vec<(&'static str, String)>,
    pub body: String,
    pub delay: Duration,
}

pub fn ok(content: &str) -> Canned {
    let body = serde_json::json!({
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
        "usage": {"prompt_tokens": 120, "completion_tokens": 14, "prompt_tokens_details": {"cached_tokens": 100}}
    });
    Canned {
        status: 200,
        headers: vec![],
        body: body.to_string(),
        delay: Duration::ZERO,
    }
}

pub fn status(code: u16, body: &str) -> Canned {
    Canned {
        status: code,
        headers: vec![],
        body: body.into(),
        delay: Duration::ZERO,
    }
}

/// A request as the server saw it: head lines (lowercased names) and body.
#[derive(Debug, Clone)]
pub struct Seen {
    pub head: Vec<String>,
    pub body: String,
}

impl Seen {
    fn is_models(&self) -> bool {
        self.head
            .first()
            .is_some_and(|l| l.starts_with("GET ") && l.contains("/models"))
    }
}

pub struct Server {
    pub addr: SocketAddr,
    pub seen: Arc<Mutex<Vec<Seen>>>,
}

impl Server {
    /// Answers the i-th chat request with `script[i]` (the last one
    /// repeats), for at most 30 s. `GET /v1/models` (what crto asks for a
    /// run's provenance) is answered with one model, [`MODEL_ID`], and
    /// takes no turn of the script.
    pub fn start(script: Vec<Canned>) -> Server {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        listener.set_nonblocking(true).unwrap();
        let addr = listener.local_addr().unwrap();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let log = seen.clone();
        let script = Arc::new(script);
        let turn = Arc::new(AtomicUsize::new(0));
        thread::spawn(move || {
            let deadline = Instant::now() + Duration::from_secs(30);
            while Instant::now() < deadline {
                match listener.accept() {
                    Ok((stream, _)) => {
                        let (log, script, turn) = (log.clone(), script.clone(), turn.clone());
                        thread::spawn(move || answer(stream, &script, &turn, log));
                    }
                    Err(_) => thread::sleep(Duration::from_millis(5)),
                }
            }
        });
        Server { addr, seen }
    }

    pub fn base_url(&self) -> String {
        format!("http://{}/v1", self.addr)
    }

    /// The chat requests, in order.
    pub fn requests(&self) -> Vec<Seen> {
        let seen = self.seen.lock().unwrap();
        seen.iter().filter(|s| !s.is_models()).cloned().collect()
    }

    /// The `GET /v1/models` requests.
    pub fn model_requests(&self) -> Vec<Seen> {
        let seen = self.seen.lock().unwrap();
        seen.iter().filter(|s| s.is_models()).cloned().collect()
    }
}

/// The model the canned server lists at `/v1/models`.
pub const MODEL_ID: &str = "canned-model";

fn answer(stream: TcpStream, script: &[Canned], turn: &AtomicUsize, log: Arc<Mutex<Vec<Seen>>>) {
    stream.set_nonblocking(false).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let mut head = Vec::new();
    let mut length = 0;
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line).unwrap_or(0) == 0 {
            return;
        }
        let line = line.trim_end().to_owned();
        if line.is_empty() {
            break;
        }
        if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
            length = v.trim().parse().unwrap();
        }
        head.push(line);
    }
    let mut body = vec![0; length];
    reader.read_exact(&mut body).unwrap();
    let models = Seen {
        head: head.clone(),
        body: String::new(),
    }
    .is_models();
    let canned = if models {
        Canned {
            status: 200,
            headers: vec![],
            body:
                serde_json::json!({"object": "list", "data": [{"id": MODEL_ID, "object": "model"}]})
                    .to_string(),
            delay: Duration::ZERO,
        }
    } else {
        let n = turn.fetch_add(1, Ordering::SeqCst);
        script[n.min(script.len() - 1)].clone()
    };
    log.lock().unwrap().push(Seen {
        head,
        body: String::from_utf8_lossy(&body).into_owned(),
    });
    thread::sleep(canned.delay);
    let mut out = stream;
    let mut response = format!(
        "HTTP/1.1 {} Canned\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n",
        canned.status,
        canned.body.len()
    );
    for (k, v) in &canned.headers {
        response.push_str(&format!("{k}: {v}\r\n"));
    }
    response.push_str("\r\n");
    let _ = out.write_all(response.as_bytes());
    let _ = out.write_all(canned.body.as_bytes());
    let _ = out.flush();
}
