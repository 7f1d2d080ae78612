//! The commands that read run directories back: `crto plot`, `crto render`
//! and `crto compare`.

use std::io::Write;
use std::path::PathBuf;

use super::write_stdout;
use crate::error::Error;

#[derive(Debug, clap::Args)]
#[command(
    after_help = "One run directory: its figures, steps.png/svg (per step of the LLM phase, \
else the last iteration's rollouts) and iterations.png/svg (LGC, CRTO), in RUN_DIR/plots unless \
--out is given.\n\nSeveral run directories, or folders holding runs (searched like crto \
compare): the same two figures with one line per run (e.g. LCCT with different LLMs, the \
paper's Fig. 3), in plots/ in the current directory unless --out is given; paths that are \
missing or hold no run are warned about and skipped."
)]
pub struct PlotArgs {
    /// Run directories (runs/<name>/<timestamp>-s<seed>), finished or not,
    /// or folders searched for them.
    #[arg(required = true, value_name = "RUN_DIR")]
    pub run_dirs: Vec<PathBuf>,
    /// Folder for the figures (default: RUN_DIR/plots for one run directory,
    /// plots/ in the current directory for several runs).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Several runs: make the legend labels from this resolved workflow key,
    /// e.g. --label llm.model (repeatable). Default: the LLM's model (or
    /// provider, when not openai; the method for LGC), the method where
    /// methods differ and the seed where seeds differ.
    #[arg(long = "label", value_name = "KEY")]
    pub labels: Vec<String>,
    /// Also film the final controller's first rollout (one run directory):
    /// `final.gif` next to the figures, as `crto render` makes it.
    #[arg(long)]
    pub video: bool,
}

#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Run directories, or folders searched for them (e.g. runs/).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Folder for compare.png, compare.svg and table.md.
    #[arg(long, value_name = "DIR", default_value = crate::report::compare::DEFAULT_OUT)]
    pub out: PathBuf,
    /// Also group by a resolved workflow key, e.g. --by lqr.prior_ratio
    /// (repeatable).
    /// Runs that differ in any other result-affecting key are refused.
    #[arg(long = "by", value_name = "KEY")]
    pub by: Vec<String>,
    /// The group the paired differences are taken against, by its label in
    /// the table (e.g. "lgc", "crto feedback"); default: each task's lgc
    /// group.
    #[arg(long, value_name = "GROUP")]
    pub baseline: Option<String>,
}

/// A report error as crto's: exit code 2 for what the user fixes on the
/// command line, 1 for a failure to write.
fn report_error(e: crate::report::ReportError) -> Error {
    if e.exit_code() == 2 {
        Error::Usage(e.to_string())
    } else {
        Error::Failed(e.to_string())
    }
}

pub(super) fn plot_command(args: &PlotArgs, out: &mut dyn Write) -> Result<(), Error> {
    let video = match (args.video, &args.run_dirs[..]) {
        (false, _) => None,
        (true, [one]) => Some(crate::report::video::RenderArgs::final_of(
            one,
            args.out
                .as_deref()
                .unwrap_or(&one.join(crate::report::plot::PLOTS_DIR)),
        )),
        (true, _) => return Err(Error::Usage("--video takes one run directory".into())),
    };
    let mut files = crate::report::plot::plot(
        &args.run_dirs,
        args.out.as_deref(),
        &args.labels,
        &mut |w| tracing::warn!("{w}"),
    )
    .map_err(report_error)?;
    if let Some(video) = video {
        render_command(&video, &mut std::io::sink())?;
        files.extend(video.out);
    }
    let text: String = files.iter().map(|f| format!("{}\n", f.display())).collect();
    write_stdout(out, &text)
}

pub(super) fn render_command(
    args: &crate::report::video::RenderArgs,
    out: &mut dyn Write,
) -> Result<(), Error> {
    let r = crate::report::video::render(args).map_err(|e| match e.exit_code() {
        2 => Error::Usage(e.to_string()),
        _ => Error::Failed(e.to_string()),
    })?;
    crate::say!(
        "rendered {} ({} frames): {}",
        r.label,
        r.frames,
        r.timings()
    );
    write_stdout(out, &format!("{}\n", r.path.display()))
}

pub(super) fn compare_command(args: &CompareArgs, out: &mut dyn Write) -> Result<(), Error> {
    let report = crate::report::compare::compare(
        &args.dirs,
        &args.out,
        &args.by,
        args.baseline.as_deref(),
        &mut |w| tracing::warn!("{w}"),
    )
    .map_err(report_error)?;
    for file in &report.files {
        crate::say!("wrote {}", file.display());
    }
    write_stdout(out, &report.table)
}
