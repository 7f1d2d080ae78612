//! The `openai` provider: any OpenAI-compatible `POST
//! {base_url}/chat/completions` (OpenAI, vLLM, Ollama, llama.cpp's
//! `llama-server`), with retries, the API key, constrained decoding and
//! token accounting. Async inside (reqwest + tokio), blocking outside: the
//! client owns a current-thread runtime and `block_on`s each call.

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde_json::{Value, json};

use super::LlmError;
use super::backend::{ChatBackend, ChatContext, ChatReply};
use super::completion::{context_exceeded, excerpt, parse_completion};
use super::config::{Constrain, LlmConfig, Numbers};
use super::prompt::Message;

/// An API key. `Debug` and `Display` print `***`; only
/// [`Secret::expose`] gives the key, for the `Authorization` header.
#[derive(Clone, PartialEq, Eq)]
pub struct Secret(String);

impl Secret {
    pub fn new(key: impl Into<String>) -> Secret {
        Secret(key.into())
    }
    /// The key in the environment variable `name`, if set and not empty.
    pub fn from_env(name: &str) -> Option<Secret> {
        if name.is_empty() {
            return None;
        }
        std::env::var(name)
            .ok()
            .filter(|k| !k.trim().is_empty())
            .map(|k| Secret(k.trim().to_owned()))
    }
    pub fn expose(&self) -> &str {
        &self.0
    }
}

impl fmt::Debug for Secret {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("***")
    }
}

impl fmt::Display for Secret {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("***")
    }
}

/// JSON schema of `{"action": [4 numbers in [-1, 1]]}`.
pub fn action_json_schema() -> Value {
    json!({
        "type": "object",
        "properties": {
            "action": {
                "type": "array",
                "items": {"type": "number", "minimum": -1.0, "maximum": 1.0},
                "minItems": 4,
                "maxItems": 4
            }
        },
        "required": ["action"],
        "additionalProperties": false
    })
}

/// Bodies larger than this are rejected (a runaway reply, not an action).
pub const MAX_BODY_BYTES: usize = 4 << 20;

/// Everything the client needs; [`ClientConfig::from_llm`] takes it from
/// `[llm]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClientConfig {
    /// e.g. `http://127.0.0.1:8080/v1` (no trailing `/chat/completions`).
    pub base_url: String,
    pub model: String,
    pub temperature: f64,
    pub seed: u64,
    pub max_tokens: u32,
    pub stop: Vec<String>,
    /// Whole-request timeout.
    pub timeout: Duration,
    /// Retries after the first try (so `retries + 1` tries at most).
    pub retries: u32,
    pub constrain: Constrain,
    /// The format of the action the grammar asks for.
    pub numbers: Numbers,
    /// Send llama.cpp's `cache_prompt: true` (OpenAI's own API rejects
    /// unknown fields, so it is off for api.openai.com).
    pub cache_prompt: bool,
    /// The first backoff; it doubles per retry (capped at 30 s), with
    /// ±25 % jitter. A `Retry-After` header overrides it.
    pub backoff: Duration,
}

impl ClientConfig {
    pub fn from_llm(llm: &LlmConfig) -> ClientConfig {
        ClientConfig {
            base_url: llm.base_url.clone(),
            model: llm.model.clone(),
            temperature: llm.temperature,
            seed: llm.seed,
            max_tokens: llm.max_tokens,
            stop: llm.stop.clone(),
            timeout: Duration::from_secs(llm.timeout_s.max(1)),
            retries: llm.retries,
            constrain: llm.constrain,
            numbers: llm.numbers,
            cache_prompt: !llm.base_url.contains("api.openai.com"),
            backoff: Duration::from_millis(500),
        }
    }

    /// `{base_url}/chat/completions`.
    pub fn endpoint(&self) -> String {
        format!("{}/chat/completions", self.base_url.trim_end_matches('/'))
    }

    /// The JSON body of a request.
    pub fn body(&self, messages: &[Message]) -> Value {
        let mut body = json!({
            "model": self.model,
            "messages": messages,
            "temperature": self.temperature,
            "seed": self.seed,
            "max_tokens": self.max_tokens,
            "stream": false,
        });
        if !self.stop.is_empty() {
            body["stop"] = json!(self.stop);
        }
        if self.cache_prompt {
            body["cache_prompt"] = json!(true);
        }
        match self.constrain {
            Constrain::Grammar => body["grammar"] = json!(self.numbers.grammar()),
            Constrain::JsonSchema => {
                body["response_format"] = json!({
                    "type": "json_schema",
                    "json_schema": {"name": "action", "strict": true, "schema": action_json_schema()}
                })
            }
            Constrain::None => {}
        }
        body
    }
}

/// One try's failure: whether to retry, how long the server asked to wait.
enum TryError {
    Retry {
        why: String,
        retry_after: Option<Duration>,
    },
    Fatal(LlmError),
}

/// Whether `base_url` is a URL the client can send to: http or https,
/// with a host (`crto check` asks, so a typo fails before the run).
pub fn check_base_url(base_url: &str) -> Result<(), String> {
    let url = reqwest::Url::parse(base_url).map_err(|e| e.to_string())?;
    if !matches!(url.scheme(), "http" | "https") {
        return Err(format!("the scheme is {:?}", url.scheme()));
    }
    if url.host_str().is_none_or(str::is_empty) {
        return Err("it has no host".into());
    }
    Ok(())
}

/// The longest wait between two tries, whatever a server's `Retry-After`
/// asks for (it is capped by `llm.timeout_s` too).
pub const MAX_RETRY_WAIT: Duration = Duration::from_secs(60);

/// A flag that, once set, cancels the request in flight and any wait
/// between tries (the runner sets it on Ctrl-C, SIGTERM and SIGHUP).
pub type Cancel = Arc<AtomicBool>;

/// The `openai` provider.
pub struct OpenAiClient {
    config: ClientConfig,
    key: Option<Secret>,
    http: reqwest::Client,
    runtime: tokio::runtime::Runtime,
    cancel: Cancel,
}

impl fmt::Debug for OpenAiClient {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("OpenAiClient")
            .field("config", &self.config)
            .field("key", &self.key)
            .finish()
    }
}

impl OpenAiClient {
    /// `key` is sent as `Authorization: Bearer` when present (local servers
    /// need none); take it with [`Secret::from_env`] of `llm.api_key_env`.
    pub fn new(config: ClientConfig, key: Option<Secret>) -> Result<OpenAiClient, LlmError> {
        // TLS is rustls with ring: a small C build with gcc, no system
        // OpenSSL (not on a fresh machine) and not aws-lc's long build.
        // rustls 0.23.48 deprecates ring's provider only for lacking
        // post-quantum key exchange, which a chat API does not need.
        // Installing the process-wide provider fails harmlessly when one is
        // already set.
        #[allow(deprecated)]
        let _ = rustls::crypto::ring::default_provider().install_default();
        let http = reqwest::Client::builder()
            .timeout(config.timeout)
            .connect_timeout(config.timeout.min(Duration::from_secs(10)))
            .build()
            .map_err(|e| LlmError::ClientSetup(e.to_string()))?;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| LlmError::ClientSetup(e.to_string()))?;
        Ok(OpenAiClient {
            config,
            key,
            http,
            runtime,
            cancel: Cancel::default(),
        })
    }

    /// Cancels requests and waits when `cancel` is set.
    pub fn with_cancel(mut self, cancel: Cancel) -> OpenAiClient {
        self.cancel = cancel;
        self
    }

    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::SeqCst)
    }

    /// Runs `work` until it ends or the cancel flag is set (checked every
    /// 50 ms); `None` when cancelled.
    fn until_cancelled<T>(&self, work: impl std::future::Future<Output = T>) -> Option<T> {
        let cancel = self.cancel.clone();
        self.runtime.block_on(async move {
            tokio::select! {
                out = work => Some(out),
                () = async {
                    while !cancel.load(Ordering::SeqCst) {
                        tokio::time::sleep(Duration::from_millis(50)).await;
                    }
                } => None,
            }
        })
    }

    /// From `[llm]`, with the key from the variable `api_key_env` names.
    pub fn from_llm(llm: &LlmConfig) -> Result<OpenAiClient, LlmError> {
        OpenAiClient::new(
            ClientConfig::from_llm(llm),
            Secret::from_env(&llm.api_key_env),
        )
    }

    pub fn config(&self) -> &ClientConfig {
        &self.config
    }

    /// The model ids the server lists at `{base_url}/models` (what it
    /// actually serves, for a run's provenance): one try, at most 10 s.
    pub fn models(&self) -> Result<Vec<String>, String> {
        let url = format!("{}/models", self.config.base_url.trim_end_matches('/'));
        let mut request = self
            .http
            .get(&url)
            .timeout(self.config.timeout.min(Duration::from_secs(10)));
        if let Some(key) = &self.key {
            request = request.header("authorization", format!("Bearer {}", key.expose()));
        }
        let fetched = self.until_cancelled(async move {
            let response = request.send().await.map_err(|e| e.to_string())?;
            let status = response.status();
            let text = response.text().await.map_err(|e| e.to_string())?;
            if !status.is_success() {
                return Err(format!("HTTP {}", status.as_u16()));
            }
            let value: Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
            let ids = value["data"]
                .as_array()
                .ok_or("no `data` list in the reply")?
                .iter()
                .filter_map(|m| m["id"].as_str().map(str::to_owned))
                .collect();
            Ok(ids)
        });
        match fetched {
            Some(result) => result.map_err(|e| self.redact(&format!("GET {url}: {e}"))),
            None => Err("cancelled".into()),
        }
    }

    /// One chat completion, retried on connect errors, timeouts, 408, 429
    /// and 5xx with exponential backoff and jitter (or the server's
    /// `Retry-After`).
    pub fn chat(&self, messages: &[Message]) -> Result<ChatReply, LlmError> {
        let endpoint = self.config.endpoint();
        let body =
            serde_json::to_vec(&self.config.body(messages)).expect("a JSON value serialises");
        let tries = self.config.retries + 1;
        let mut last = String::new();
        let cancelled = || LlmError::Cancelled {
            endpoint: endpoint.clone(),
        };
        for attempt in 0..tries {
            if self.cancelled() {
                return Err(cancelled());
            }
            let Some(tried) = self.until_cancelled(self.try_once(&endpoint, &body)) else {
                return Err(cancelled());
            };
            match tried {
                Ok(reply) => return Ok(reply),
                Err(TryError::Fatal(e)) => return Err(e),
                Err(TryError::Retry { why, retry_after }) => {
                    if attempt + 1 < tries {
                        let wait = self.wait_before_retry(attempt, retry_after);
                        tracing::warn!(
                            "LLM request to {endpoint} failed ({}); try {} of {tries} in {:.1} s",
                            excerpt(&why),
                            attempt + 2,
                            wait.as_secs_f64()
                        );
                        if self
                            .until_cancelled(async move { tokio::time::sleep(wait).await })
                            .is_none()
                        {
                            return Err(cancelled());
                        }
                    }
                    last = why;
                }
            }
        }
        Err(LlmError::GaveUp {
            endpoint: endpoint.clone(),
            attempts: tries,
            last: self.redact(&last),
            hint: format!(
                "check that the server is running and answers at {endpoint} (llm.base_url), \
                 that llm.model names a model it serves, and raise llm.timeout_s or llm.retries for a slow one"
            ),
        })
    }

    /// The server's `Retry-After`, else the backoff; never more than
    /// `llm.timeout_s` or [`MAX_RETRY_WAIT`].
    fn wait_before_retry(&self, attempt: u32, retry_after: Option<Duration>) -> Duration {
        retry_after
            .unwrap_or_else(|| self.backoff(attempt))
            .min(self.config.timeout)
            .min(MAX_RETRY_WAIT)
    }

    fn backoff(&self, attempt: u32) -> Duration {
        let base = self.config.backoff.as_secs_f64() * 2f64.powi(attempt as i32);
        let jitter = 0.75 + 0.5 * rand::random::<f64>();
        Duration::from_secs_f64(base.min(30.0) * jitter)
    }

    /// Removes the key from text a server sent (it may echo headers).
    fn redact(&self, text: &str) -> String {
        match &self.key {
            Some(k) if !k.expose().is_empty() => text.replace(k.expose(), "***"),
            _ => text.to_owned(),
        }
    }

    async fn try_once(&self, endpoint: &str, body: &[u8]) -> Result<ChatReply, TryError> {
        let mut request = self
            .http
            .post(endpoint)
            .header("content-type", "application/json")
            .body(body.to_vec());
        if let Some(key) = &self.key {
            request = request.header("authorization", format!("Bearer {}", key.expose()));
        }
        let mut response = request.send().await.map_err(|e| self.transport(e))?;
        let status = response.status();
        let retry_after = response
            .headers()
            .get("retry-after")
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.trim().parse::<u64>().ok())
            .map(|s| Duration::from_secs(s.min(MAX_RETRY_WAIT.as_secs())));
        let mut bytes = Vec::new();
        loop {
            match response.chunk().await {
                Ok(Some(chunk)) => {
                    bytes.extend_from_slice(&chunk);
                    if bytes.len() > MAX_BODY_BYTES {
                        return Err(TryError::Fatal(self.bad(format!(
                            "the body exceeds {} MiB (HTTP {})",
                            MAX_BODY_BYTES >> 20,
                            status.as_u16()
                        ))));
                    }
                }
                Ok(None) => break,
                Err(e) => return Err(self.transport(e)),
            }
        }
        let text = String::from_utf8_lossy(&bytes);
        let code = status.as_u16();
        if code == 408 || code == 429 || status.is_server_error() {
            return Err(TryError::Retry {
                why: format!("HTTP {code}: {}", excerpt(&self.redact(&text))),
                retry_after,
            });
        }
        if !status.is_success() {
            let hint = match code {
                401 | 403 => "check the API key in the environment variable llm.api_key_env names".to_owned(),
                404 => "check llm.base_url (it ends before /chat/completions, e.g. http://127.0.0.1:8080/v1) and llm.model".to_owned(),
                400 if context_exceeded(&text) => "the conversation no longer fits the model's context window: \
                    set llm.memory = \"last:N\" (e.g. \"last:10\") so each prompt carries only the last N exchanges, \
                    lower llm.steps, or serve the model with a longer context".to_owned(),
                _ => "check the request options in [llm] against what the server accepts".to_owned(),
            };
            return Err(TryError::Fatal(LlmError::Status {
                endpoint: endpoint.to_owned(),
                status: code,
                body: excerpt(&self.redact(&text)),
                hint,
            }));
        }
        let mut reply = parse_completion(&text)
            .map_err(|reason| TryError::Fatal(self.bad(self.redact(&reason))))?;
        reply.text = self.redact(&reply.text);
        Ok(reply)
    }

    fn transport(&self, e: reqwest::Error) -> TryError {
        let kind = if e.is_timeout() {
            format!(
                "no reply within {:.1} s (timeout)",
                self.config.timeout.as_secs_f64()
            )
        } else if e.is_connect() {
            "cannot connect".to_owned()
        } else {
            "transport error".to_owned()
        };
        // reqwest's Display holds the URL and the cause, never headers.
        let detail = std::iter::successors(Some(&e as &dyn std::error::Error), |e| e.source())
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join(": ");
        TryError::Retry {
            why: self.redact(&format!("{kind}: {detail}")),
            retry_after: None,
        }
    }

    fn bad(&self, reason: String) -> LlmError {
        LlmError::BadResponse {
            endpoint: self.config.endpoint(),
            reason,
        }
    }
}

impl ChatBackend for OpenAiClient {
    fn name(&self) -> &'static str {
        "openai"
    }
    fn complete(
        &mut self,
        messages: &[Message],
        _ctx: &ChatContext<'_>,
    ) -> Result<ChatReply, LlmError> {
        self.chat(messages)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The grammar of the paper's format, as every run before `llm.numbers`
    /// sent it: the request bodies of those runs must not change.
    const PAPER_GRAMMAR: &str = r#"root ::= "action = [" num ", " num ", " num ", " num "]"
num ::= "-"? ( "0" ( "." [0-9] [0-9]? [0-9]? )? | "1" ( "." "0" "0"? "0"? )? )
"#;

    #[test]
    fn an_https_client_builds_without_system_tls() {
        let llm = LlmConfig {
            base_url: "https://api.openai.com/v1".into(),
            ..LlmConfig::default()
        };
        assert!(OpenAiClient::from_llm(&llm).is_ok());
    }

    #[test]
    fn secret_never_prints() {
        let s = Secret::new("sk-very-secret");
        assert_eq!(format!("{s:?} {s}"), "*** ***");
        let c = OpenAiClient::new(ClientConfig::from_llm(&LlmConfig::default()), Some(s)).unwrap();
        assert!(!format!("{c:?}").contains("sk-very"));
    }

    #[test]
    fn body_carries_the_options_and_the_constraint() {
        let mut llm = LlmConfig {
            stop: vec!["\n".into()],
            seed: 3,
            ..LlmConfig::default()
        };
        let msgs = [Message::user("hi")];
        let b = ClientConfig::from_llm(&llm).body(&msgs);
        assert_eq!(b["grammar"], json!(PAPER_GRAMMAR));
        assert_eq!(b["cache_prompt"], json!(true));
        assert_eq!(b["stop"], json!(["\n"]));
        assert_eq!(b["seed"], json!(3));
        assert_eq!(b["messages"], json!([{"role": "user", "content": "hi"}]));
        assert!(b.get("response_format").is_none());
        llm.constrain = Constrain::JsonSchema;
        llm.base_url = "https://api.openai.com/v1".into();
        let b = ClientConfig::from_llm(&llm).body(&msgs);
        assert_eq!(b["response_format"]["type"], json!("json_schema"));
        assert_eq!(
            b["response_format"]["json_schema"]["schema"],
            action_json_schema()
        );
        assert!(b.get("grammar").is_none() && b.get("cache_prompt").is_none());
        llm.constrain = Constrain::None;
        let b = ClientConfig::from_llm(&llm).body(&msgs);
        assert!(b.get("grammar").is_none() && b.get("response_format").is_none());
    }
}
