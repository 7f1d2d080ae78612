//! The five prompt sections (role, state space, action space, feedback,
//! task) as minijinja templates, and the conversation sent to the LLM.
//!
//! Message layout (DESIGN.md section 5, the paper's eqs. 5-7):
//! system = the five sections rendered, then D_dem as user/assistant
//! turns, then per step a user turn `state = [...], reward = r, goalDist =
//! g, reachDist = d, successRate = s` and the assistant's reply. The
//! conversation only grows by appending, so with `memory = "all"` every
//! request extends the previous one and a server's prompt cache reuses the
//! whole prefix.

use std::path::{Path, PathBuf};

use minijinja::{Environment, UndefinedBehavior};
use serde::{Deserialize, Serialize};

use super::LlmError;
use super::config::{Memory, Numbers, PromptsConfig};
use super::demos::DemoStep;
use super::numbers::{action_message, restyle};
use crate::types::GoalAxis;

/// Who speaks a message (OpenAI chat roles).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    System,
    User,
    Assistant,
}

/// One chat message, serialised as OpenAI's `{"role", "content"}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Message {
    pub role: Role,
    pub content: String,
}

impl Message {
    pub fn system(content: impl Into<String>) -> Message {
        Message {
            role: Role::System,
            content: content.into(),
        }
    }
    pub fn user(content: impl Into<String>) -> Message {
        Message {
            role: Role::User,
            content: content.into(),
        }
    }
    pub fn assistant(content: impl Into<String>) -> Message {
        Message {
            role: Role::Assistant,
            content: content.into(),
        }
    }
}

/// The facts a prompt template may use, as template variables:
/// `task`, `threshold`, `axis`, `horizon`, `steps` (H), `state_dim`,
/// `action_dim`, `action_scale`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskFacts {
    /// The task's name, e.g. `button-press`.
    pub task: String,
    /// Success when goalDist <= this (m).
    pub threshold: f64,
    /// The axis goalDist is measured along: `x`, `y`, `z` or `xyz`.
    pub axis: String,
    /// T, steps per episode.
    pub horizon: usize,
    /// H, steps of the LLM phase.
    pub steps: usize,
    /// 14: 7 joint angles then 7 joint velocities.
    pub state_dim: usize,
    /// 4: dx, dy, dz, grip.
    pub action_dim: usize,
    /// Metres the hand's target moves per unit of action.
    pub action_scale: f64,
}

impl TaskFacts {
    /// The facts with the two dimensions and the action scale of crto's
    /// arm, for a task with these properties.
    pub fn new(
        task: &str,
        threshold: f64,
        axis: GoalAxis,
        horizon: usize,
        steps: usize,
        action_scale: f64,
    ) -> TaskFacts {
        TaskFacts {
            task: task.to_owned(),
            threshold,
            axis: match axis {
                GoalAxis::X => "x",
                GoalAxis::Y => "y",
                GoalAxis::Z => "z",
                GoalAxis::All => "xyz",
            }
            .into(),
            horizon,
            steps,
            state_dim: 14,
            action_dim: 4,
            action_scale,
        }
    }
}

/// The five section names, in the order they are joined into the system
/// message.
pub const SECTIONS: [&str; 5] = ["role", "state_space", "action_space", "feedback", "task"];

/// One section's template: where it came from (shown in errors) and its
/// text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Section {
    pub name: String,
    pub source: String,
}

/// The five sections' templates, in [`SECTIONS`] order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PromptSections {
    pub sections: [Section; 5],
}

fn read_section(path: &Path) -> Result<Section, LlmError> {
    let source = std::fs::read_to_string(path).map_err(|source| LlmError::PromptRead {
        path: path.to_owned(),
        source,
    })?;
    Ok(Section {
        name: path.display().to_string(),
        source,
    })
}

impl PromptSections {
    /// Loads the five files a workflow's `[prompts]` names.
    pub fn load(config: &PromptsConfig) -> Result<PromptSections, LlmError> {
        let paths = [
            (SECTIONS[0], &config.role),
            (SECTIONS[1], &config.state_space),
            (SECTIONS[2], &config.action_space),
            (SECTIONS[3], &config.feedback),
            (SECTIONS[4], &config.task),
        ];
        let mut out = Vec::with_capacity(5);
        for (key, path) in paths {
            let path = path.as_ref().ok_or(LlmError::PromptMissing { key })?;
            out.push(read_section(path)?);
        }
        Ok(PromptSections {
            sections: out.try_into().expect("five sections were pushed"),
        })
    }

    /// The shipped sections of a task under `prompts_dir`: each
    /// `<task>/<section>.md`, else `common/<section>.md`.
    pub fn shipped(prompts_dir: &Path, task: &str) -> Result<PromptSections, LlmError> {
        let mut out = Vec::with_capacity(5);
        for key in SECTIONS {
            out.push(read_section(&shipped_path(prompts_dir, task, key))?);
        }
        Ok(PromptSections {
            sections: out.try_into().expect("five sections were pushed"),
        })
    }
}

/// The shipped file for one section (`<task>/` overrides `common/`).
pub fn shipped_path(prompts_dir: &Path, task: &str, section: &str) -> PathBuf {
    let own = prompts_dir.join(task).join(format!("{section}.md"));
    if own.exists() {
        own
    } else {
        prompts_dir.join("common").join(format!("{section}.md"))
    }
}

/// Renders the system message: the five sections with the task's facts,
/// joined by blank lines. A template error names the file and line; an
/// unknown variable is an error (strict undefined), not an empty string.
///
/// The filter `numbers` writes a message example given in the paper's look
/// in the workflow's `llm.numbers` format (`llm::numbers::restyle`), e.g.
/// `{{ "action = [0.22, 0.33, 0.56, 0.01]" | numbers }}`.
pub fn render_system(
    sections: &PromptSections,
    facts: &TaskFacts,
    numbers: Numbers,
) -> Result<String, LlmError> {
    let mut env = Environment::new();
    env.set_undefined_behavior(UndefinedBehavior::Strict);
    env.add_filter("numbers", move |text: String| restyle(&text, numbers));
    let mut parts = Vec::with_capacity(5);
    for section in &sections.sections {
        let template_error = |e: minijinja::Error| LlmError::Template {
            file: section.name.clone(),
            line: e.line(),
            message: match e.detail() {
                Some(detail) => format!("{}: {detail}", e.kind()),
                None => e.kind().to_string(),
            },
        };
        let template = env
            .template_from_named_str(&section.name, &section.source)
            .map_err(template_error)?;
        let text = template
            .render(minijinja::value::Serde(facts))
            .map_err(template_error)?;
        parts.push(text.trim().to_owned());
    }
    Ok(parts.join("\n\n"))
}

/// The line that opens the demonstrations D_dem: they are `steps` user /
/// assistant turns from another episode, and the live episode starts after
/// them.
pub fn demo_header(steps: usize) -> String {
    format!(
        "{DEMO_HEADER_START}{steps} steps are a demonstration from another episode of this task, \
         with the actions taken; a new episode starts after them."
    )
}

/// How [`demo_header`] begins.
pub const DEMO_HEADER_START: &str = "Demonstration: the following ";

/// The whole exchange, append-only: system, demonstrations, then per step
/// its messages (the state turn, each reply, each corrective turn).
///
/// With `Memory::Last(n)` a request holds the system, the demonstrations
/// and at least the last `n` steps' messages. The window's start moves in
/// jumps of `n` steps (it holds `n` to `2n - 1` steps), so for `n - 1`
/// calls out of `n` the request extends the previous one and a server's
/// prompt cache holds: sliding it by one step every call would make the
/// server re-read the whole window each time (with a 135M model on 2 cores,
/// about 25 s a call instead of 5). Within one step (its repairs) requests
/// always extend each other.
#[derive(Debug, Clone, PartialEq)]
pub struct Conversation {
    system: Message,
    demos: Vec<Message>,
    steps: Vec<Vec<Message>>,
    memory: Memory,
    numbers: Numbers,
}

impl Conversation {
    /// The first demonstration turn starts with [`demo_header`], so the
    /// demonstrations can be told from the live episode from the messages
    /// alone (they always follow the system message, and the header says
    /// how many steps they hold).
    /// The demonstrations are written in `numbers`' format, as the live
    /// state turns must be.
    pub fn new(
        system: String,
        demos: &[DemoStep],
        memory: Memory,
        numbers: Numbers,
    ) -> Conversation {
        let demos = demos
            .iter()
            .enumerate()
            .flat_map(|(i, d)| {
                let state = d.user_message(numbers);
                [
                    Message::user(match i {
                        0 => format!("{}\n{state}", demo_header(demos.len())),
                        _ => state,
                    }),
                    Message::assistant(action_message(&d.action, numbers)),
                ]
            })
            .collect();
        Conversation {
            system: Message::system(system),
            demos,
            steps: Vec::new(),
            memory,
            numbers,
        }
    }

    /// How the turns of this conversation write their numbers.
    pub fn numbers(&self) -> Numbers {
        self.numbers
    }

    /// Opens a new step with its state turn.
    pub fn begin_step(&mut self, user: String) {
        self.steps.push(vec![Message::user(user)]);
    }

    /// Appends to the current step (a reply or a corrective turn).
    ///
    /// # Panics
    /// Before the first [`Conversation::begin_step`] (a bug in the caller).
    pub fn push(&mut self, message: Message) {
        self.steps
            .last_mut()
            .expect("push is called only after begin_step")
            .push(message);
    }

    /// The messages of the next request, as `memory` allows.
    pub fn request(&self) -> Vec<Message> {
        let len = self.steps.len();
        let keep = match self.memory {
            Memory::All => len,
            Memory::Last(n) if len < n.get() => len,
            // The window starts at the last multiple of n at least n back.
            Memory::Last(n) => len - n.get() * ((len - n.get()) / n.get()),
        };
        let mut out = Vec::with_capacity(1 + self.demos.len() + 4 * keep);
        out.push(self.system.clone());
        out.extend(self.demos.iter().cloned());
        for step in &self.steps[self.steps.len() - keep..] {
            out.extend(step.iter().cloned());
        }
        out
    }

    /// Every message so far, whatever the memory window.
    pub fn transcript(&self) -> Vec<Message> {
        let mut out = vec![self.system.clone()];
        out.extend(self.demos.iter().cloned());
        out.extend(self.steps.iter().flatten().cloned());
        out
    }

    pub fn steps(&self) -> usize {
        self.steps.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::num::NonZeroUsize;

    /// The shipped tasks' names, thresholds and axes (the runner builds the
    /// same facts from `sim`'s task specs; its tests compare them).
    const TASKS: [(&str, f64, GoalAxis); 3] = [
        ("button-press", 0.02, GoalAxis::Y),
        ("drawer-close", 0.06, GoalAxis::Y),
        ("window-close", 0.05, GoalAxis::X),
    ];

    fn facts(task: &str) -> TaskFacts {
        let (name, threshold, axis) = TASKS.into_iter().find(|t| t.0 == task).unwrap();
        TaskFacts::new(name, threshold, axis, 200, 20, 0.01)
    }

    #[test]
    fn shipped_prompts_render_for_every_task() {
        for (task, threshold, _) in TASKS {
            let sections = PromptSections::shipped(Path::new("prompts"), task).unwrap();
            assert!(
                sections.sections[4]
                    .name
                    .ends_with(&format!("{task}/task.md"))
            );
            let system = render_system(&sections, &facts(task), Numbers::Paper).unwrap();
            assert!(system.starts_with(
                "As an agent, you are currently controlling a 7-degree-of-freedom Sawyer robot"
            ));
            assert!(system.contains(&format!("{task} task")), "{system}");
            assert!(system.contains(&format!("below {threshold} m")), "{system}");
            assert!(system.contains("20 steps of an episode of 200"), "{system}");
            assert!(system.contains("14-dimensional observation"));
            assert!(!system.contains("{{") && !system.contains("}}"));
            assert_eq!(
                system.matches("\n\n").count(),
                4,
                "five sections joined by blank lines"
            );
        }
        let window = render_system(
            &PromptSections::shipped(Path::new("prompts"), "window-close").unwrap(),
            &facts("window-close"),
            Numbers::Paper,
        )
        .unwrap();
        assert!(window.contains("along the x axis"));
    }

    #[test]
    fn template_errors_name_file_and_line() {
        let mut sections = PromptSections::shipped(Path::new("prompts"), "button-press").unwrap();
        sections.sections[3] = Section {
            name: "prompts/x/feedback.md".into(),
            source: "line one\nthreshold {{ treshold }}\n".into(),
        };
        let err = render_system(&sections, &facts("button-press"), Numbers::Paper)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("template prompts/x/feedback.md line 2: undefined value"),
            "{err}"
        );
        sections.sections[3].source = "ok\n\n{% if %}".into();
        let err = render_system(&sections, &facts("button-press"), Numbers::Paper)
            .unwrap_err()
            .to_string();
        assert!(
            err.starts_with("template prompts/x/feedback.md line 3: syntax error"),
            "{err}"
        );
    }

    #[test]
    fn missing_prompt_file_is_named() {
        let config = PromptsConfig {
            role: Some("nope/role.md".into()),
            ..PromptsConfig::default()
        };
        let err = PromptSections::load(&config).unwrap_err().to_string();
        assert!(
            err.starts_with("cannot read prompt file nope/role.md: "),
            "{err}"
        );
        let err = PromptSections::load(&PromptsConfig::default())
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "prompts.role is not set; the LLM phase needs all five sections and the demos"
        );
    }

    fn demo() -> DemoStep {
        DemoStep {
            step: 0,
            state: [0.1; 14],
            reward: 0.0,
            goal_dist: 0.2,
            reach_dist: 0.3,
            success: false,
            clearance: None,
            action: [0.5, 0.0, 0.0, -1.0],
        }
    }

    /// The shipped sections write their examples through the `numbers`
    /// filter: the paper's look by default, the compact one on request.
    #[test]
    fn shipped_examples_follow_llm_numbers() {
        let sections = PromptSections::shipped(Path::new("prompts"), "button-press").unwrap();
        let paper = render_system(&sections, &facts("button-press"), Numbers::Paper).unwrap();
        assert!(
            paper.contains("\"action = [0.22, 0.33, 0.56, 0.01]\""),
            "{paper}"
        );
        assert!(paper.contains("successRate = 0.000\""), "{paper}");
        let compact = render_system(&sections, &facts("button-press"), Numbers::Compact).unwrap();
        assert!(
            compact.contains("\"action = [0.22,0.33,0.56,0.01]\""),
            "{compact}"
        );
        assert!(compact.contains("\"state = [2.027,-0.567,"), "{compact}");
        assert!(compact.contains("successRate = 0\""), "{compact}");
        assert!(!compact.contains("0.000]") && compact.len() < paper.len());
    }

    #[test]
    fn memory_all_grows_by_appending_and_last_n_windows() {
        let mut all = Conversation::new("sys".into(), &[demo()], Memory::All, Numbers::Paper);
        let mut last = Conversation::new(
            "sys".into(),
            &[demo()],
            Memory::Last(NonZeroUsize::new(2).unwrap()),
            Numbers::Paper,
        );
        let mut previous = all.request();
        assert_eq!(previous.len(), 3);
        assert_eq!(
            previous[2].content,
            "action = [0.500, 0.000, 0.000, -1.000]"
        );
        for step in 0..5 {
            for c in [&mut all, &mut last] {
                c.begin_step(format!("state {step}"));
                c.push(Message::assistant(format!("reply {step}")));
            }
            let now = all.request();
            assert_eq!(
                &now[..previous.len()],
                &previous[..],
                "step {step} is not an extension"
            );
            previous = now;
        }
        assert_eq!(all.request().len(), 3 + 10);
        // last:2 after 5 steps: the window starts at step 2 (it jumped from
        // 0 to 2 at the 4th step and jumps to 4 at the 6th).
        let windowed = last.request();
        assert_eq!(windowed.len(), 3 + 6);
        assert_eq!(windowed[3].content, "state 2");
        assert_eq!(last.transcript(), all.transcript());
    }

    #[test]
    fn the_last_n_window_jumps_every_n_steps_so_requests_mostly_extend() {
        let n = 3;
        let mut last = Conversation::new(
            "sys".into(),
            &[demo()],
            Memory::Last(NonZeroUsize::new(n).unwrap()),
            Numbers::Paper,
        );
        let mut previous: Option<Vec<Message>> = None;
        let mut extensions = 0;
        for step in 0..12 {
            last.begin_step(format!("state {step}"));
            let now = last.request();
            let steps_kept = (now.len() - 3).div_ceil(2);
            // At least the last n steps (all of them early on), at most 2n - 1.
            assert!(steps_kept >= n.min(step + 1), "step {step}: {steps_kept}");
            assert!(steps_kept < 2 * n, "step {step}: {steps_kept}");
            assert_eq!(now.last().unwrap().content, format!("state {step}"));
            if let Some(p) = &previous {
                if now.len() > p.len() && now[..p.len()] == p[..] {
                    extensions += 1;
                }
            }
            last.push(Message::assistant(format!("reply {step}")));
            previous = Some(last.request());
        }
        // 11 requests after the first; the window jumps at steps 6 and 9
        // (len 6, 9, 12 -> starts 3, 6, 9; len 3 starts at 0).
        assert_eq!(
            extensions,
            11 - 3,
            "the window moved more often than every n steps"
        );
    }
}
