//! From a workflow's `[llm]`, `[prompts]` and task to a ready
//! [`LlmSession`]: the system message rendered, D_dem loaded, the provider
//! chosen. The one call the runner needs before the LLM phase's loop.

use std::path::Path;

use super::backend::{ChatBackend, ReplayBackend, ScriptedBackend};
use super::client::OpenAiClient;
use super::exchange::LlmSession;
use super::prompt::{Conversation, PromptSections, TaskFacts, render_system};
use super::{LlmError, demos};
use crate::sim::TaskSpec;
use crate::workflow::{LlmConfig, PromptsConfig, Provider};

/// The backend `llm.provider` names. `scripted` needs a shipped task (its
/// expert); `replay` needs `llm.replay`.
pub fn backend(llm: &LlmConfig, task: &TaskSpec) -> Result<Box<dyn ChatBackend>, LlmError> {
    Ok(match llm.provider {
        Provider::Openai => Box::new(OpenAiClient::from_llm(llm)?),
        Provider::Scripted => {
            let kind = task.kind.ok_or_else(|| LlmError::NoExpert {
                task: task.name.clone(),
            })?;
            Box::new(ScriptedBackend { task: kind })
        }
        Provider::Replay => {
            let path = llm.replay.as_deref().ok_or(LlmError::ReplayMissing)?;
            Box::new(ReplayBackend::open(path)?)
        }
        Provider::Feedback => Box::new(super::feedback::FeedbackBackend),
    })
}

/// The session for a workflow: system = the five sections rendered with
/// the task's facts (H = `llm.steps`), then the demos, memory as
/// `llm.memory`, repairs as `llm.repairs`.
pub fn session(
    llm: &LlmConfig,
    prompts: &PromptsConfig,
    task: &TaskSpec,
) -> Result<LlmSession, LlmError> {
    let sections = PromptSections::load(prompts)?;
    let system = render_system(&sections, &TaskFacts::from_spec(task, llm.steps))?;
    let demos_path = prompts
        .demos
        .as_deref()
        .ok_or(LlmError::PromptMissing { key: "demos" })?;
    let demos = demos::load(demos_path)?;
    let conversation = Conversation::new(system, &demos, llm.memory);
    Ok(LlmSession::new(
        conversation,
        backend(llm, task)?,
        llm.repairs,
    ))
}

/// `[prompts]` pointing at the shipped files of a task under `prompts_dir`
/// (`<task>/<section>.md`, else `common/<section>.md`, and
/// `<task>/demos.jsonl`).
pub fn shipped_prompts(prompts_dir: &Path, task: &str) -> PromptsConfig {
    let section = |s: &str| Some(super::prompt::shipped_path(prompts_dir, task, s));
    PromptsConfig {
        role: section("role"),
        state_space: section("state_space"),
        action_space: section("action_space"),
        feedback: section("feedback"),
        task: section("task"),
        demos: Some(prompts_dir.join(task).join("demos.jsonl")),
    }
}

/// The session and the client move to the runner's worker thread.
const _: () = {
    const fn send<T: Send>() {}
    send::<LlmSession>();
    send::<OpenAiClient>();
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::ParseResult;
    use crate::sim::{Env, Model, TaskKind};
    use std::sync::Arc;

    #[test]
    fn scripted_session_drives_the_real_env_with_demos_in_the_prompt() {
        for kind in TaskKind::ALL {
            let llm = LlmConfig {
                provider: Provider::Scripted,
                steps: 5,
                ..LlmConfig::default()
            };
            let prompts = shipped_prompts(Path::new("prompts"), kind.name());
            let mut s = session(&llm, &prompts, &kind.spec()).unwrap();
            assert_eq!(s.backend_name(), "scripted");
            let model = Model::from_xml(Path::new("scenes").join(kind.scene_file())).unwrap();
            let mut env = Env::new(Arc::new(model), kind.spec()).unwrap();
            let mut feedback = env.reset(1);
            for t in 0..5 {
                let outcome = s.step(t, &feedback).unwrap();
                assert_eq!(outcome.result, ParseResult::Ok);
                // system + 25 demo pairs + this step's state turn.
                assert_eq!(
                    outcome.records[0].messages,
                    1 + 2 * demos::DEMO_STEPS + 2 * t + 1
                );
                feedback = env.step(outcome.action).unwrap();
            }
            let transcript = s.conversation.transcript();
            assert!(
                transcript[0]
                    .content
                    .contains(&format!("{} task", kind.name()))
            );
            assert_eq!(transcript.len(), 1 + 2 * demos::DEMO_STEPS + 10);
        }
    }

    #[test]
    fn missing_pieces_are_named() {
        let llm = LlmConfig {
            provider: Provider::Replay,
            ..LlmConfig::default()
        };
        let spec = TaskKind::ButtonPress.spec();
        let err = backend(&llm, &spec).err().unwrap().to_string();
        assert_eq!(
            err,
            "llm.provider = \"replay\" needs llm.replay, the llm.jsonl of an earlier run"
        );
        let custom = TaskSpec {
            kind: None,
            name: "my-task".into(),
            ..spec
        };
        let llm = LlmConfig {
            provider: Provider::Scripted,
            ..LlmConfig::default()
        };
        let err = backend(&llm, &custom).err().unwrap().to_string();
        assert_eq!(
            err,
            "llm.provider = \"scripted\" needs a shipped task's expert; task my-task has none"
        );
        let mut prompts = shipped_prompts(Path::new("prompts"), "button-press");
        prompts.demos = None;
        let err = session(&llm, &prompts, &TaskKind::ButtonPress.spec())
            .err()
            .unwrap()
            .to_string();
        assert!(err.starts_with("prompts.demos is not set"), "{err}");
    }
}
