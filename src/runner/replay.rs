//! Re-simulates one recorded episode of a run directory, exactly.
//!
//! `memory.jsonl` holds every transition with the action the env applied,
//! so an episode is re-simulated by resetting the env with the run's seed
//! (the run's one object position) and applying the recorded actions: the
//! LLM's replies, a controller's draws with their noise, alike. MuJoCo is
//! deterministic on one machine and build, so each re-simulated step must
//! give the recorded distances to the bit; a step that does not (the scene
//! file was edited since the run, say) stops the replay with an error
//! rather than showing a film of something that never ran.

use std::path::PathBuf;
use std::sync::Arc;

use serde::Deserialize;

use super::events::Phase;
use super::line_file::read_all;
use super::plan::task_spec;
use super::run_files::RunFiles;
use crate::sim::{Env, Feedback, Model, SceneState, SimError, TaskSpec};

/// Which episode of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Episode {
    /// Rollout `rollout` of the last LQR row recorded: the final
    /// controller's evaluation when the run completed.
    Final { rollout: usize },
    /// Rollout `rollout` of LQR row `iteration` (0 is the initial
    /// controller's batch).
    Iteration { iteration: usize, rollout: usize },
    /// The LLM phase's episode (LCCT, or CRTO's first phase).
    Llm,
}

/// What can stop a replay.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{}", .0)]
    Artifact(#[from] super::ArtifactError),
    #[error("{}", .0)]
    Sim(#[from] SimError),
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{} records no {wanted}; it has {available}", path.display())]
    NoSuchEpisode {
        path: PathBuf,
        wanted: String,
        available: String,
    },
    #[error(
        "re-simulating {episode} of {} diverged at step {step}: the run recorded reachDist \
         {recorded:?}, the scene now gives {resimulated:?}. The scene file ({}) or crto's \
         build changed since the run, so this would not show what ran",
        root.display(), scene.display()
    )]
    Diverged {
        root: PathBuf,
        scene: PathBuf,
        episode: String,
        step: usize,
        recorded: f64,
        resimulated: f64,
    },
}

/// One transition as `memory.jsonl` holds it (the states are not needed:
/// they are re-simulated).
#[derive(Debug, Clone, Deserialize)]
pub struct RecordedStep {
    pub phase: Phase,
    pub iteration: Option<usize>,
    pub rollout: usize,
    pub t: usize,
    pub u: [f64; 4],
    pub reach_dist: f64,
    pub goal_dist: f64,
    pub success: bool,
}

/// A re-simulated episode: the reset and one frame per recorded step.
#[derive(Debug, Clone)]
pub struct Replay {
    pub spec: TaskSpec,
    pub scene: PathBuf,
    /// e.g. "iteration 10, rollout 0 (final controller)".
    pub label: String,
    /// The LQR row (none for the LLM phase) and the rollout.
    pub iteration: Option<usize>,
    pub rollout: usize,
    /// The reset, then one per step.
    pub frames: Vec<Frame>,
}

/// One state of a re-simulated episode.
#[derive(Debug, Clone)]
pub struct Frame {
    pub feedback: Feedback,
    pub state: SceneState,
    /// What the run recorded for this step (none for the reset).
    pub recorded: Option<RecordedStep>,
}

impl RunFiles {
    /// Every transition of `memory.jsonl` (or `memory.jsonl.zst`) that
    /// `keep` keeps, in file order (a line cut short by a kill is skipped).
    pub fn transitions(
        &self,
        mut keep: impl FnMut(&RecordedStep) -> bool,
    ) -> Result<Vec<RecordedStep>, ReplayError> {
        let (path, form) = self.memory_file();
        let bytes = read_all(&path, form).map_err(|source| ReplayError::Io {
            path: path.clone(),
            source,
        })?;
        Ok(bytes
            .split(|&b| b == b'\n')
            .filter_map(|line| serde_json::from_slice::<RecordedStep>(line).ok())
            .filter(|step| keep(step))
            .collect())
    }
}

/// The iterations (LQR rows) and the rollouts of each that a run recorded,
/// and whether it has an LLM episode.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Recorded {
    /// `(row, rollouts)` in row order.
    pub rows: Vec<(usize, usize)>,
    pub llm_steps: usize,
}

impl Recorded {
    pub fn of(files: &RunFiles) -> Result<Recorded, ReplayError> {
        let mut recorded = Recorded::default();
        files.transitions(|s| {
            match (s.phase, s.iteration) {
                (Phase::Llm, _) => recorded.llm_steps += 1,
                (Phase::Lqr, Some(k)) => match recorded.rows.last_mut() {
                    Some((row, n)) if *row == k => *n = (*n).max(s.rollout + 1),
                    _ => recorded.rows.push((k, s.rollout + 1)),
                },
                (Phase::Lqr, None) => {}
            }
            false
        })?;
        Ok(recorded)
    }

    fn describe(&self) -> String {
        let rows = match (self.rows.first(), self.rows.last()) {
            (Some(first), Some(last)) => format!(
                "iterations {} to {} with {} rollouts each",
                first.0, last.0, last.1
            ),
            _ => "no LQR rollouts".to_owned(),
        };
        match self.llm_steps {
            0 => format!("{rows} and no LLM phase"),
            n => format!("{rows} and an LLM phase of {n} steps"),
        }
    }
}

/// Re-simulates `episode` of the run in `files`.
pub fn replay(files: &RunFiles, episode: Episode) -> Result<Replay, ReplayError> {
    let wf = files.workflow()?;
    let recorded = Recorded::of(files)?;
    let memory = files.memory_file().0;
    let missing = |wanted: String| ReplayError::NoSuchEpisode {
        path: memory.clone(),
        wanted,
        available: recorded.describe(),
    };
    let (phase, iteration, rollout, label) = match episode {
        Episode::Llm if recorded.llm_steps > 0 => (Phase::Llm, None, 0, "the LLM phase".to_owned()),
        Episode::Llm => return Err(missing("LLM phase".into())),
        Episode::Final { rollout } => {
            let &(k, n) = recorded
                .rows
                .last()
                .ok_or_else(|| missing("LQR rollout".into()))?;
            if rollout >= n {
                return Err(missing(format!("rollout {rollout} in iteration {k}")));
            }
            let what = if k == wf.lqr.iterations {
                "final controller"
            } else {
                "last recorded iteration"
            };
            (
                Phase::Lqr,
                Some(k),
                rollout,
                format!("iteration {k}, rollout {rollout} ({what})"),
            )
        }
        Episode::Iteration { iteration, rollout } => {
            match recorded.rows.iter().find(|(k, _)| *k == iteration) {
                Some(&(_, n)) if rollout < n => {}
                _ => {
                    return Err(missing(format!(
                        "rollout {rollout} in iteration {iteration}"
                    )));
                }
            }
            (
                Phase::Lqr,
                Some(iteration),
                rollout,
                format!("iteration {iteration}, rollout {rollout}"),
            )
        }
    };
    let steps = files
        .transitions(|s| s.phase == phase && s.iteration == iteration && s.rollout == rollout)?;

    let spec = task_spec(&wf);
    let model = Arc::new(Model::from_xml(&wf.task.scene)?);
    let mut env = Env::new(model, spec.clone())?;
    let mut frames = Vec::with_capacity(steps.len() + 1);
    let reset = env.reset(wf.seed);
    frames.push(Frame {
        state: env.data().scene_state(),
        feedback: reset,
        recorded: None,
    });
    for step in steps {
        let feedback = env.step(step.u)?;
        if feedback.reach_dist.to_bits() != step.reach_dist.to_bits()
            || feedback.goal_dist.to_bits() != step.goal_dist.to_bits()
        {
            return Err(ReplayError::Diverged {
                root: files.root().to_path_buf(),
                scene: wf.task.scene.clone(),
                episode: label,
                step: step.t + 1,
                recorded: step.reach_dist,
                resimulated: feedback.reach_dist,
            });
        }
        frames.push(Frame {
            state: env.data().scene_state(),
            feedback,
            recorded: Some(step),
        });
    }
    Ok(Replay {
        spec,
        scene: wf.task.scene.clone(),
        label,
        iteration,
        rollout,
        frames,
    })
}
