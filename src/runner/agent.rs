//! The LLM phase's agent: the workflow's provider behind `llm`'s text
//! protocol. This is where `llm.provider` is switched on, where the
//! `oracle` provider lives (the task's expert answering through the same
//! protocol, no network) and where the task's facts for the prompts come
//! from `sim`'s task spec; `llm` itself knows neither.

use std::sync::{Arc, Mutex};

use super::RunError;
use super::emitter::Emitter;
use super::events::{ParseResult, RunEventKind};
use crate::llm::{
    self, Cancel, ChatBackend, ChatContext, ChatReply, LlmConfig, LlmError, LlmSession, Message,
    Numbers, OpenAiClient, PromptsConfig, Provider, ReplayBackend, TaskFacts, Usage,
    numbers::action_message,
};
use crate::sim::{ACTION_SCALE, TaskKind, TaskSpec, expert_action};
use crate::types::{Action, Feedback};

/// Whatever chooses the LLM phase's actions: an LLM behind a provider, or a
/// scripted expert through the same protocol.
pub trait StepAgent {
    /// The action to take after `feedback` (the reset feedback at t = 0).
    fn act(
        &mut self,
        t: usize,
        feedback: &Feedback,
        emitter: &mut Emitter,
    ) -> Result<Action, RunError>;
}

/// The feedback of the step being asked about, which the runner sets
/// before each step and the `oracle` backend reads.
pub type StepFeedback = Arc<Mutex<Option<Feedback>>>;

/// The `oracle` provider: the expert's action for the step's feedback,
/// formatted as `action = [..]`.
#[derive(Debug, Clone)]
pub struct ScriptedBackend {
    pub task: TaskKind,
    pub feedback: StepFeedback,
    /// The format of its replies.
    pub numbers: Numbers,
}

impl ChatBackend for ScriptedBackend {
    fn name(&self) -> &'static str {
        "oracle"
    }
    fn complete(
        &mut self,
        _messages: &[Message],
        _ctx: &ChatContext<'_>,
    ) -> Result<ChatReply, LlmError> {
        let step = *self.feedback.lock().unwrap_or_else(|e| e.into_inner());
        let feedback =
            step.expect("the runner sets the step's feedback before asking the oracle backend");
        Ok(ChatReply {
            text: action_message(&expert_action(self.task, &feedback), self.numbers),
            usage: Usage::default(),
            timings: None,
        })
    }
}

/// The backend `llm.provider` names, and the slot its step feedback goes
/// in when it needs one. `oracle` needs a shipped task (its expert);
/// `replay` needs `llm.replay`.
/// `cancel` ends an HTTP request in flight when a stop is asked for.
pub fn backend(
    llm: &LlmConfig,
    task: &TaskSpec,
    cancel: Cancel,
) -> Result<(Box<dyn ChatBackend>, Option<StepFeedback>), LlmError> {
    let numbers = llm.numbers;
    Ok(match llm.provider {
        Provider::Openai => (
            Box::new(OpenAiClient::from_llm(llm)?.with_cancel(cancel)),
            None,
        ),
        Provider::Oracle | Provider::Scripted => {
            let kind = task.kind.ok_or_else(|| LlmError::NoExpert {
                task: task.name.clone(),
            })?;
            let feedback = StepFeedback::default();
            let backend = ScriptedBackend {
                task: kind,
                feedback: feedback.clone(),
                numbers,
            };
            (Box::new(backend), Some(feedback))
        }
        Provider::Replay => {
            let path = llm.replay.as_deref().ok_or(LlmError::ReplayMissing)?;
            (Box::new(ReplayBackend::open(path)?), None)
        }
        Provider::Feedback => (Box::new(crate::llm::FeedbackBackend { numbers }), None),
        Provider::Still => (Box::new(crate::llm::StillBackend { numbers }), None),
    })
}

/// The facts the prompt templates may use, from the task spec (H = `steps`).
pub fn task_facts(spec: &TaskSpec, steps: usize) -> TaskFacts {
    TaskFacts::new(
        &spec.name,
        spec.success_threshold,
        spec.goal_axis,
        spec.horizon,
        steps,
        ACTION_SCALE,
    )
}

/// The agent for a workflow's `[llm]` and `[prompts]` on this task.
pub fn llm_agent(
    llm: &LlmConfig,
    prompts: &PromptsConfig,
    task: &TaskSpec,
    cancel: Cancel,
) -> Result<LlmAgent, LlmError> {
    let (backend, feedback) = backend(llm, task, cancel)?;
    let session = llm::session(llm, prompts, &task_facts(task, llm.steps), backend)?;
    Ok(LlmAgent { session, feedback })
}

/// An LLM (or the scripted expert, or a replayed transcript) through the
/// text protocol: each attempt goes to `llm.jsonl` and out as an event.
pub struct LlmAgent {
    pub session: LlmSession,
    /// Where the step's feedback goes for a backend that reads it.
    feedback: Option<StepFeedback>,
}

impl LlmAgent {
    /// One step of the session, the feedback handed to the backend first.
    pub fn step(&mut self, t: usize, feedback: &Feedback) -> Result<llm::StepOutcome, LlmError> {
        if let Some(slot) = &self.feedback {
            *slot.lock().unwrap_or_else(|e| e.into_inner()) = Some(*feedback);
        }
        self.session.step(t, feedback)
    }
}

impl StepAgent for LlmAgent {
    fn act(
        &mut self,
        t: usize,
        feedback: &Feedback,
        emitter: &mut Emitter,
    ) -> Result<Action, RunError> {
        let outcome = self.step(t, feedback)?;
        for record in &outcome.records {
            emitter.llm_record(record)?;
            emitter.emit(RunEventKind::LlmReplied {
                step: record.step + 1,
                attempt: record.attempt as usize + 1,
                sent: record.sent.clone(),
                reply: record.reply.clone(),
                parse: match &record.parse {
                    llm::ParseResult::Ok => ParseResult::Ok,
                    llm::ParseResult::Clipped { count } => ParseResult::Clipped { count: *count },
                    llm::ParseResult::Repaired { .. } => ParseResult::Repaired,
                    llm::ParseResult::Rejected { .. } => ParseResult::Rejected,
                    llm::ParseResult::Fallback { .. } => ParseResult::Fallback,
                },
                latency_s: record.latency_s,
                prompt_tokens: record.prompt_tokens.unwrap_or(0),
                cached_tokens: record.cached_tokens.unwrap_or(0),
                completion_tokens: record.completion_tokens.unwrap_or(0),
            })?;
        }
        Ok(outcome.action)
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::llm::shipped_prompts;
    use crate::sim::{Env, Model};
    use crate::types::GoalAxis;

    #[test]
    fn oracle_session_drives_the_real_env_with_demos_in_the_prompt() {
        for kind in TaskKind::ALL {
            let llm = LlmConfig {
                provider: Provider::Oracle,
                steps: 5,
                ..LlmConfig::default()
            };
            let prompts = shipped_prompts(Path::new("prompts"), kind.name());
            let mut agent = llm_agent(&llm, &prompts, &kind.spec(), Cancel::default()).unwrap();
            assert_eq!(agent.session.backend_name(), "oracle");
            let model = Model::from_xml(Path::new("scenes").join(kind.scene_file())).unwrap();
            let mut env = Env::new(Arc::new(model), kind.spec()).unwrap();
            let mut feedback = env.reset(1);
            for t in 0..5 {
                let outcome = agent.step(t, &feedback).unwrap();
                assert_eq!(outcome.result, llm::ParseResult::Ok);
                // The expert's action, to the reply format's 3 decimals.
                let expert = expert_action(kind, &feedback);
                for (a, e) in outcome.action.iter().zip(expert) {
                    assert!((a - e).abs() <= 5e-4, "{a} vs {e}");
                }
                // system + 20 demo pairs + this step's state turn.
                assert_eq!(
                    outcome.records[0].messages,
                    1 + 2 * super::super::demos::DEMO_STEPS + 2 * t + 1
                );
                feedback = env.step(outcome.action).unwrap();
            }
            let transcript = agent.session.conversation.transcript();
            assert!(
                transcript[0]
                    .content
                    .contains(&format!("{} task", kind.name()))
            );
            assert_eq!(
                transcript.len(),
                1 + 2 * super::super::demos::DEMO_STEPS + 10
            );
        }
    }

    #[test]
    fn the_facts_come_from_the_task_spec() {
        let facts = task_facts(&TaskKind::WindowClose.spec(), 20);
        assert_eq!(
            facts,
            TaskFacts::new("window-close", 0.05, GoalAxis::X, 200, 20, 0.01)
        );
        assert_eq!(facts.axis, "x");
        let spec = TaskSpec {
            goal_axis: GoalAxis::All,
            ..TaskKind::ButtonPress.spec()
        };
        assert_eq!(task_facts(&spec, 3).axis, "xyz");
    }

    #[test]
    fn missing_pieces_are_named() {
        let llm = LlmConfig {
            provider: Provider::Replay,
            ..LlmConfig::default()
        };
        let spec = TaskKind::ButtonPress.spec();
        let err = backend(&llm, &spec, Cancel::default())
            .err()
            .unwrap()
            .to_string();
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
            provider: Provider::Oracle,
            ..LlmConfig::default()
        };
        let err = backend(&llm, &custom, Cancel::default())
            .err()
            .unwrap()
            .to_string();
        assert_eq!(
            err,
            "llm.provider = \"oracle\" needs a shipped task's expert; task my-task has none"
        );
        let mut prompts = shipped_prompts(Path::new("prompts"), "button-press");
        prompts.demos = None;
        let err = llm_agent(
            &llm,
            &prompts,
            &TaskKind::ButtonPress.spec(),
            Cancel::default(),
        )
        .err()
        .unwrap()
        .to_string();
        assert!(err.starts_with("prompts.demos is not set"), "{err}");
    }
}
