//! Command-line interface: parses arguments and dispatches to the library.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use serde::Serialize;

use std::io::IsTerminal;

use crate::error::Error;
use crate::report::Headless;
use crate::report::headless::summary_line;
use crate::runner::plan::MujocoInspector;
use crate::runner::{RunFailure, RunOptions, RunOutcome, run_workflow};
use crate::sim::{self, Env, Model, TaskKind};
use crate::ui;

mod init;
mod report;
use crate::workflow::{self, Overrides, Workflow};
pub use init::InitArgs;
pub use report::{CompareArgs, PlotArgs};
use report::{compare_command, plot_command, render_command};

#[derive(Debug, Parser)]
#[command(
    name = "crto",
    about = "Cognitive Reasoning Trajectory Optimization: an LLM guides trajectory optimisation \
             under unknown dynamics for a Sawyer arm in MuJoCo"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// More log lines on stderr: -v info, -vv debug (RUST_LOG overrides;
    /// each run's crto.log has them all).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Only errors on stderr, no warnings.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a workflow (its method: lgc, crto or lcct) in MuJoCo, in the
    /// terminal UI on a terminal, else with progress lines on stderr.
    Run(RunArgs),
    /// Validate a workflow without running it: schema, ranges, files, the
    /// scene bound as the run binds it, the prompts rendered, the demos read.
    Check(CheckArgs),
    /// Run the scripted expert of a task and print one JSON line per episode.
    Expert(ExpertArgs),
    /// Open the terminal UI on a run directory (finished or still running).
    View(ViewArgs),
    /// Draw a run's figures (per step, per iteration) as PNG and SVG; several
    /// runs are drawn one line each (the paper's Fig. 3: one LLM per line).
    Plot(PlotArgs),
    /// Film a recorded episode of a run (the final controller's by default):
    /// re-simulated exactly from the run directory and drawn by MuJoCo's
    /// renderer offscreen, as a GIF, an MP4 or a PNG contact sheet.
    Render(crate::report::video::RenderArgs),
    /// Compare runs: per task, each group's mean and 95 % bootstrap CI over
    /// seeds against the updates (PNG, SVG), and a markdown table with the
    /// paired per-seed differences against a baseline group.
    Compare(CompareArgs),
    /// Run a grid of workflows and overrides (--set seed=1,2,3), or an
    /// experiment file; restarting it runs only what is not completed.
    Sweep(crate::sweep::SweepArgs),
    /// List the tasks, methods or providers a workflow can name.
    List {
        #[arg(value_enum)]
        what: crate::catalog::Listing,
    },
    /// Start a new workflow: a folder with a commented workflow for a task
    /// and method, the shared settings it extends, and the shipped scenes
    /// and prompts (so it runs from anywhere).
    Init(InitArgs),
    /// Print a completion script for a shell, e.g.
    /// `crto completions bash > ~/.local/share/bash-completion/completions/crto`.
    Completions {
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
}

#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// The run directory (runs/<name>/<timestamp>-s<seed>).
    pub run_dir: PathBuf,
    /// No scene panel (it plays the run's recorded episodes, re-simulated;
    /// `[` `]` choose the iteration).
    #[arg(long)]
    pub no_scene: bool,
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The workflow file (optional with --resume: the run's own workflow.toml).
    pub file: Option<PathBuf>,
    /// Progress lines instead of the terminal UI (always so without a terminal).
    #[arg(long)]
    pub headless: bool,
    /// No scene panel in the terminal UI (it draws the rollout in progress
    /// with MuJoCo's renderer; `v` hides and shows it).
    #[arg(long)]
    pub no_scene: bool,
    /// One JSON object per event on stdout; the last is the summary.
    #[arg(long)]
    pub json: bool,
    /// Override a workflow key: --set lqr.iterations=5 (a TOML value).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Root folder of the run directories (default: the workflow's run.out).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Exit with code 1 when the final controller's success_any is below this.
    #[arg(long, value_name = "RATE")]
    pub require_success: Option<f64>,
    /// Continue a stopped run from its last completed iteration.
    #[arg(long, value_name = "RUN_DIR")]
    pub resume: Option<PathBuf>,
    /// Set by `crto sweep` on the runs it starts: the run stops (as on
    /// SIGTERM) when the sweep with this pid dies, even by SIGKILL.
    #[arg(long, value_name = "PID", hide = true)]
    pub sweep_parent: Option<u32>,
}

#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// The workflow file.
    pub file: PathBuf,
    /// Override a workflow key: --set lqr.iterations=5 (a TOML value).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Print the fully resolved workflow.
    #[arg(long)]
    pub print: bool,
    /// With --print: every key on its own line, with the layer that set it
    /// (a file, a CRTO_* variable, a --set, or the built-in default).
    #[arg(long, requires = "print")]
    pub origin: bool,
}

#[derive(Debug, clap::Args)]
pub struct ExpertArgs {
    /// button-press, drawer-close, window-close, panda-shelf, or all.
    #[arg(long, default_value = "all")]
    pub task: String,
    /// Episodes per task; episode i uses seed `seed + i` (and panda-shelf's configuration i mod 10).
    #[arg(long, default_value_t = 10)]
    pub episodes: u64,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder holding the scenes (button_press.xml, ...). Default:
    /// scenes/ in the current directory, else the scenes built into crto.
    #[arg(long)]
    pub scenes: Option<PathBuf>,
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
/// Arguments are `OsString`s: one that is not UTF-8 is a usage error, never
/// a panic.
pub fn run<T: Into<std::ffi::OsString> + Clone>(
    args: impl IntoIterator<Item = T>,
    out: &mut dyn Write,
) -> Result<(), Error> {
    let command = Cli::command().version(version());
    let matches = command.try_get_matches_from(args)?;
    let cli = Cli::from_arg_matches(&matches)?;
    crate::log::init(if cli.quiet {
        -1
    } else {
        cli.verbose.min(2) as i8
    });
    match cli.command {
        Command::Run(args) => run_command(&args, out),
        Command::Check(args) => check_command(&args, out),
        Command::Expert(args) => expert(&args, out),
        Command::View(args) => view_command(&args),
        Command::Plot(args) => plot_command(&args, out),
        Command::Render(args) => render_command(&args, out),
        Command::Compare(args) => compare_command(&args, out),
        Command::Sweep(args) => sweep_command(&args, out),
        Command::Init(args) => init::init_command(&args, out),
        Command::List { what } => write_stdout(out, &crate::catalog::list(what)),
        Command::Completions { shell } => {
            let mut text = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "crto", &mut text);
            write_stdout(out, &String::from_utf8_lossy(&text))
        }
    }
}

fn check_command(args: &CheckArgs, out: &mut dyn Write) -> Result<(), Error> {
    let overrides = Overrides {
        sets: args.sets.clone(),
    };
    let wf = workflow::check(&args.file, &overrides, &MujocoInspector)?;
    for warning in wf.warnings() {
        tracing::warn!("{warning}");
    }
    crate::runner::plan::preflight(&wf).map_err(RunFailure::Setup)?;
    let text = if args.print && args.origin {
        with_origins(&wf)
    } else if args.print {
        wf.to_toml()
    } else {
        format!(
            "ok: {} ({} on {}, scene {})\n",
            args.file.display(),
            wf.method,
            wf.task.kind,
            wf.task.scene.display()
        )
    };
    write!(out, "{text}").map_err(|source| Error::Io {
        action: "write to",
        path: PathBuf::from("<stdout>"),
        source,
    })
}

/// `crto check --print --origin`: `key = value  # origin`, a line a key.
fn with_origins(wf: &Workflow) -> String {
    let table: toml::Table = wf.to_toml().parse().expect("a workflow's own TOML parses");
    workflow::leaves(&table)
        .into_iter()
        .map(|(key, value)| {
            let origin = wf
                .origins
                .origin(&key)
                .map_or_else(|| "built-in default".to_owned(), |o| o.to_string());
            format!("{key} = {value}  # {origin}\n")
        })
        .collect()
}

/// A resumed run continues with the workflow it started with: `--set` may
/// change only the keys that say where and how fast it runs
/// ([`RESULT_NEUTRAL_KEYS`](crate::sweep::RESULT_NEUTRAL_KEYS)), or the rows
/// before and after the resume would come from different experiments.
fn refuse_changed_results(dir: &Path, file: &Path, resumed: &Workflow) -> Result<(), Error> {
    let started = workflow::check(file, &Overrides::default(), &MujocoInspector)?;
    let changed = started
        .differences(resumed)
        .into_iter()
        .find(|(key, _, _)| !crate::sweep::RESULT_NEUTRAL_KEYS.contains(&key.as_str()));
    match changed {
        None => Ok(()),
        Some((key, was, now)) => Err(Error::Usage(format!(
            "crto run --resume {}: --set changes {key} from {was} (the run's {}) to {now}, \
             and {key} decides the run's results; a resumed run continues with the workflow it \
             started with, so --resume takes --set only for {}. Start a new run to change \
             {key}: crto run {} --set ...",
            dir.display(),
            file.display(),
            crate::sweep::RESULT_NEUTRAL_KEYS.join(", "),
            file.display(),
        ))),
    }
}

fn run_command(args: &RunArgs, out: &mut dyn Write) -> Result<(), Error> {
    let overrides = Overrides {
        sets: args.sets.clone(),
    };
    let file = match (&args.file, &args.resume) {
        (_, Some(dir)) => crate::runner::RunFiles::new(dir).workflow_path(),
        (Some(file), None) => file.clone(),
        (None, None) => {
            return Err(Error::Usage(
                "crto run needs a workflow file (crto run workflows/button-press-lgc.toml) or --resume RUN_DIR".into(),
            ));
        }
    };
    if let Some(rate) = args.require_success
        && !(0.0..=1.0).contains(&rate)
    {
        return Err(Error::Usage(format!(
            "--require-success {rate}: expected a success rate between 0 and 1"
        )));
    }
    let wf = workflow::check(&file, &overrides, &MujocoInspector)?;
    if let Some(dir) = &args.resume {
        refuse_changed_results(dir, &file, &wf)?;
    }
    for warning in wf.warnings() {
        tracing::warn!("{warning}");
    }
    let options = RunOptions {
        out: args.out.clone(),
        resume: args.resume.clone(),
        target_success: args.require_success.unwrap_or(0.9),
        command_line: std::env::args_os()
            .map(|a| a.to_string_lossy().into_owned())
            .collect(),
        scene_tap: None,
    };
    let control = crate::signals::stop_control();
    if let Some(parent) = args.sweep_parent {
        crate::signals::die_with_parent(parent, &control);
    }
    let use_ui = !args.headless
        && !args.json
        && std::io::stdout().is_terminal()
        && std::io::stdin().is_terminal();
    // Resuming a completed run would append another evaluation.
    let completed = args
        .resume
        .as_ref()
        .and_then(|dir| crate::runner::RunFiles::new(dir).summary().ok())
        .filter(|s| matches!(s.outcome, RunOutcome::Completed));
    let summary = if let Some(done) = completed {
        crate::say!(
            "crto: {} is completed; nothing to resume",
            args.resume.as_deref().unwrap_or(Path::new("")).display()
        );
        crate::say!("{}", summary_line(&done));
        done
    } else if use_ui {
        crate::log::mute_stderr(true);
        let end = ui::run_live(&wf, &options, control.clone(), !args.no_scene);
        crate::log::mute_stderr(false);
        let end = end.map_err(|source| match control.stop_signal() {
            // The terminal hung up (SIGHUP) or a signal stopped the run
            // first: the run has ended and recorded itself (run_live waits
            // for it); the signal is the news, not the dead terminal.
            Some(signal) => Error::Interrupted {
                signal: Some(signal),
            },
            None => Error::Io {
                action: "draw the terminal UI on",
                path: PathBuf::from("<terminal>"),
                source,
            },
        })?;
        match end {
            ui::LiveEnd::Aborted => {
                crate::say!("crto: aborted");
                return Err(Error::Interrupted { signal: None });
            }
            ui::LiveEnd::Run(result) => {
                // The headless reporter's last line, once the screen is back.
                match &result {
                    Ok(summary) => crate::say!("{}", summary_line(summary)),
                    Err(RunFailure::Failed { summary, .. }) => {
                        crate::say!("{}", summary_line(summary))
                    }
                    Err(_) => {}
                }
                result?
            }
        }
    } else {
        let progress_bar = std::io::stderr().is_terminal();
        let json: Option<&mut dyn Write> = if args.json { Some(out) } else { None };
        let mut reporter = Headless::new(std::io::stderr(), json, progress_bar);
        run_workflow(&wf, &options, &mut reporter, &control)?
    };
    match summary.outcome {
        RunOutcome::Interrupted => Err(Error::Interrupted {
            signal: control.stop_signal(),
        }),
        _ => match (args.require_success, summary.final_success_any) {
            (Some(required), rate) if rate.unwrap_or(0.0) < required => {
                Err(Error::Failed(format!(
                    "the final controller's success_any {} is below --require-success {required}",
                    rate.map_or("-".to_owned(), |r| format!("{r:.2}"))
                )))
            }
            _ => Ok(()),
        },
    }
}

/// `crto sweep`: see [`crate::sweep`].
fn sweep_command(args: &crate::sweep::SweepArgs, out: &mut dyn Write) -> Result<(), Error> {
    crate::sweep::run(args, out)
}

fn view_command(args: &ViewArgs) -> Result<(), Error> {
    if !std::io::stdout().is_terminal() {
        return Err(Error::Usage(
            "crto view needs a terminal (events.jsonl in the run directory holds the events as JSON lines)".into(),
        ));
    }
    ui::view(&args.run_dir, !args.no_scene).map_err(|source| Error::Io {
        action: "view",
        path: args.run_dir.clone(),
        source,
    })
}

fn parse_tasks(task: &str) -> Result<Vec<TaskKind>, Error> {
    if task == "all" {
        return Ok(TaskKind::ALL.to_vec());
    }
    TaskKind::from_name(task).map(|k| vec![k]).ok_or_else(|| {
        let names: Vec<&str> = TaskKind::ALL.iter().map(|k| k.name()).collect();
        Error::Usage(format!(
            "unknown task `{task}` for --task; allowed: {}, all",
            names.join(", ")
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
    let scenes = match &args.scenes {
        Some(dir) => dir.clone(),
        None => crate::assets::scenes_dir(Path::new("scenes")).map_err(|source| Error::Io {
            action: "write the built-in scenes to",
            path: std::env::temp_dir(),
            source,
        })?,
    };
    for kind in parse_tasks(&args.task)? {
        let model = load_scene(&scenes, kind)?;
        let mut steps = Vec::new();
        for (i, seed) in (args.seed..args.seed + args.episodes).enumerate() {
            // A task with fixed configurations (panda-shelf) takes them in turn.
            let spec = kind.spec_at(i % kind.configurations());
            let mut env = Env::new(model.clone(), spec)?;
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

pub(crate) fn write_stdout(out: &mut dyn Write, text: &str) -> Result<(), Error> {
    write!(out, "{text}").map_err(|source| Error::Io {
        action: "write to",
        path: PathBuf::from("<stdout>"),
        source,
    })
}
