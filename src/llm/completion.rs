//! The body of a `chat/completions` reply: its text and token counts, and
//! the short excerpts of a body that error messages quote.

use serde_json::Value;

use super::backend::{ChatReply, ServerTimings, Usage};

/// Whether a 400 says the prompt is longer than the model's context, in the
/// words of llama.cpp (`exceed_context_size_error`), OpenAI
/// (`context_length_exceeded`) or vLLM ("maximum context length").
pub(super) fn context_exceeded(body: &str) -> bool {
    [
        "exceed_context_size",
        "context_length_exceeded",
        "maximum context length",
    ]
    .iter()
    .any(|needle| body.contains(needle))
}

pub(super) fn excerpt(text: &str) -> String {
    const MAX: usize = 300;
    let t = text.trim();
    if t.is_empty() {
        return "(empty body)".to_owned();
    }
    if t.len() <= MAX {
        return t.to_owned();
    }
    let mut end = MAX;
    while !t.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}... ({} bytes)", &t[..end], t.len())
}

/// The reply text and token counts of a `chat/completions` body.
pub fn parse_completion(body: &str) -> Result<ChatReply, String> {
    let v: Value = serde_json::from_str(body)
        .map_err(|e| format!("the body is not JSON ({e}): {}", excerpt(body)))?;
    let choices = v
        .get("choices")
        .and_then(Value::as_array)
        .ok_or_else(|| format!("the body has no `choices`: {}", excerpt(body)))?;
    let first = choices
        .first()
        .ok_or_else(|| "`choices` is empty".to_owned())?;
    let text = first
        .pointer("/message/content")
        .and_then(Value::as_str)
        .ok_or_else(|| {
            format!(
                "choices[0] has no message.content: {}",
                excerpt(&first.to_string())
            )
        })?;
    let u = |p: &str| v.pointer(p).and_then(Value::as_u64);
    let usage = Usage {
        prompt_tokens: u("/usage/prompt_tokens"),
        cached_tokens: u("/usage/prompt_tokens_details/cached_tokens")
            .or_else(|| u("/timings/cache_n")),
        completion_tokens: u("/usage/completion_tokens"),
    };
    let f = |p: &str| v.pointer(p).and_then(Value::as_f64);
    let timings = (|| {
        Some(ServerTimings {
            prompt_n: u("/timings/prompt_n")?,
            prompt_ms: f("/timings/prompt_ms")?,
            predicted_n: u("/timings/predicted_n")?,
            predicted_ms: f("/timings/predicted_ms")?,
            predicted_per_token_ms: f("/timings/predicted_per_token_ms")?,
            draft_n: u("/timings/draft_n"),
            draft_n_accepted: u("/timings/draft_n_accepted"),
        })
    })();
    Ok(ChatReply {
        text: text.to_owned(),
        usage,
        timings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usage_from_openai_fields_and_llama_timings() {
        let r = parse_completion(
            r#"{"choices":[{"message":{"content":"action = [0, 0, 0, 0]"}}],
               "usage":{"prompt_tokens":100,"completion_tokens":9,"prompt_tokens_details":{"cached_tokens":64}}}"#,
        )
        .unwrap();
        assert_eq!(r.text, "action = [0, 0, 0, 0]");
        assert_eq!(
            r.usage,
            Usage {
                prompt_tokens: Some(100),
                cached_tokens: Some(64),
                completion_tokens: Some(9)
            }
        );
        assert_eq!(r.timings, None, "an OpenAI body has no timings");
        let r = parse_completion(
            r#"{"choices":[{"message":{"content":"x"}}],"usage":{"prompt_tokens":5,"completion_tokens":1},
               "timings":{"cache_n":4,"prompt_n":1,"prompt_ms":12.5,"prompt_per_token_ms":12.5,
                          "predicted_n":1,"predicted_ms":8.25,"predicted_per_token_ms":8.25,
                          "draft_n":32,"draft_n_accepted":23}}"#,
        )
        .unwrap();
        assert_eq!(r.usage.cached_tokens, Some(4));
        assert_eq!(
            r.timings,
            Some(ServerTimings {
                prompt_n: 1,
                prompt_ms: 12.5,
                predicted_n: 1,
                predicted_ms: 8.25,
                predicted_per_token_ms: 8.25,
                draft_n: Some(32),
                draft_n_accepted: Some(23),
            })
        );
        assert_eq!(
            parse_completion(r#"{"choices":[]}"#).unwrap_err(),
            "`choices` is empty"
        );
    }
}
