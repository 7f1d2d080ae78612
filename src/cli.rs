//! Command-line interface: parses arguments and dispatches to the library.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use serde::Serialize;

use crate::error::Error;
use crate::sim::{self, Env, Model, TaskKind};

#[derive(Debug, Parser)]
#[command(
    name = "crto",
    about = "Cognitive Reasoning Trajectory Optimization: an LLM guides trajectory optimisation \
             under unknown dynamics for a Sawyer arm in MuJoCo"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the scripted expert of a task and print one JSON line per episode.
    Expert(ExpertArgs),
}

#[derive(Debug, clap::Args)]
pub struct ExpertArgs {
    /// button-press, drawer-close, window-close, or all.
    #[arg(long, default_value = "all")]
    pub task: String,
    /// Episodes per task; episode i uses seed `seed + i`.
    #[arg(long, default_value_t = 10)]
    pub episodes: u64,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder holding the scenes (button_press.xml, ...).
    #[arg(long, default_value = "scenes")]
    pub scenes: PathBuf,
}

/// `crto --version`: crto's and MuJoCo's versions.
pub fn version() -> String {
    format!(
        "{} (MuJoCo {})",
        env!("CARGO_PKG_VERSION"),
        sim::mujoco_version()
    )
}

/// Parses `args` and runs the command; output goes to `out`.
pub fn run(args: impl IntoIterator<Item = String>, out: &mut dyn Write) -> Result<(), Error> {
    let command = Cli::command().version(version());
    let matches = command.try_get_matches_from(args)?;
    let cli = Cli::from_arg_matches(&matches)?;
    match cli.command {
        Command::Expert(args) => expert(&args, out),
    }
}

fn parse_tasks(task: &str) -> Result<Vec<TaskKind>, Error> {
    if task == "all" {
        return Ok(TaskKind::ALL.to_vec());
    }
    TaskKind::from_name(task).map(|k| vec![k]).ok_or_else(|| {
        Error::Usage(format!(
            "unknown task `{task}` for --task; allowed: button-press, drawer-close, window-close, all"
        ))
    })
}

/// Loads a shipped task's scene from a scenes folder.
pub fn load_scene(scenes: &Path, kind: TaskKind) -> Result<Arc<Model>, Error> {
    Ok(Arc::new(Model::from_xml(scenes.join(kind.scene_file()))?))
}

#[derive(Debug, Serialize)]
struct ExpertEpisode {
    task: &'static str,
    seed: u64,
    success: bool,
    first_success_step: Option<usize>,
    final_goal_dist: f64,
    final_reach_dist: f64,
}

#[derive(Debug, Serialize)]
struct ExpertSummary {
    summary: bool,
    task: &'static str,
    episodes: u64,
    successes: u64,
    success_rate: f64,
    mean_first_success_step: Option<f64>,
}

fn expert(args: &ExpertArgs, out: &mut dyn Write) -> Result<(), Error> {
    for kind in parse_tasks(&args.task)? {
        let model = load_scene(&args.scenes, kind)?;
        let mut env = Env::new(model, kind.spec())?;
        let mut steps = Vec::new();
        for seed in args.seed..args.seed + args.episodes {
            let episode = expert_episode(&mut env, kind, seed)?;
            if let Some(step) = episode.first_success_step {
                steps.push(step as f64);
            }
            writeln_json(out, &episode)?;
        }
        let successes = steps.len() as u64;
        writeln_json(
            out,
            &ExpertSummary {
                summary: true,
                task: kind.name(),
                episodes: args.episodes,
                successes,
                success_rate: successes as f64 / args.episodes.max(1) as f64,
                mean_first_success_step: (!steps.is_empty())
                    .then(|| steps.iter().sum::<f64>() / steps.len() as f64),
            },
        )?;
    }
    Ok(())
}

/// One episode of the scripted expert; reports the first step with success.
fn expert_episode(env: &mut Env, kind: TaskKind, seed: u64) -> Result<ExpertEpisode, Error> {
    let mut feedback = env.reset(seed);
    let mut first_success_step = None;
    for _ in 0..env.spec().horizon {
        let action = sim::expert_action(kind, &feedback);
        feedback = env.step(action)?;
        if feedback.success && first_success_step.is_none() {
            first_success_step = Some(feedback.step);
        }
    }
    Ok(ExpertEpisode {
        task: kind.name(),
        seed,
        success: first_success_step.is_some(),
        first_success_step,
        final_goal_dist: feedback.goal_dist,
        final_reach_dist: feedback.reach_dist,
    })
}

fn writeln_json(out: &mut dyn Write, value: &impl Serialize) -> Result<(), Error> {
    let line = serde_json::to_string(value).expect("plain data serialises");
    writeln!(out, "{line}").map_err(|source| Error::Io {
        action: "write to",
        path: PathBuf::from("<stdout>"),
        source,
    })
}
