//! From `[llm]`, `[prompts]`, the task's facts and a chat backend to a ready
//! [`LlmSession`]: the system message rendered, D_dem loaded. Which backend
//! a workflow's `llm.provider` names is the runner's choice
//! (`runner::agent`), so this module needs no task and no simulator.

use std::path::Path;

use super::backend::ChatBackend;
use super::client::OpenAiClient;
use super::config::{LlmConfig, PromptsConfig};
use super::exchange::LlmSession;
use super::prompt::{Conversation, PromptSections, TaskFacts, render_system};
use super::{LlmError, demos};

/// The session for a workflow: system = the five sections rendered with
/// the task's facts, then the demos, memory as `llm.memory`, repairs as
/// `llm.repairs`, replies from `backend`.
pub fn session(
    llm: &LlmConfig,
    prompts: &PromptsConfig,
    facts: &TaskFacts,
    backend: Box<dyn ChatBackend>,
) -> Result<LlmSession, LlmError> {
    let sections = PromptSections::load(prompts)?;
    let system = render_system(&sections, facts, llm.numbers)?;
    let demos_path = prompts
        .demos
        .as_deref()
        .ok_or(LlmError::PromptMissing { key: "demos" })?;
    let demos = demos::load(demos_path)?;
    let conversation = Conversation::new(system, &demos, llm.memory, llm.numbers);
    Ok(LlmSession::new(conversation, backend, llm.repairs))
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
