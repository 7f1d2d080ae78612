//! crto's log: `tracing` events to stderr and to the run directory's
//! `crto.log`.
//!
//! On stderr, warnings and errors by default (`warning: ...`), fewer with
//! `-q`, more with `-v` (info) and `-vv` (debug); `RUST_LOG` (e.g.
//! `RUST_LOG=crto=debug`) overrides both. Progress lines and the UI are the
//! reporters' (not the log's), so they do not change with `-v`.
//!
//! `crto.log` in each run directory gets everything at debug level with
//! times, like a job log: the start, each row, each LLM exchange's parse
//! result and latency, retries, warnings, the end. It is attached while the
//! run writes its directory ([`attach`]).

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::EnvFilter;
use tracing_subscriber::Layer;
use tracing_subscriber::filter::LevelFilter;
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields, MakeWriter};
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::registry::LookupSpan;
use tracing_subscriber::util::SubscriberInitExt;

/// The open `crto.log`, if a run is writing one.
static RUN_LOG: Mutex<Option<File>> = Mutex::new(None);

/// Set while the terminal UI owns the screen: stderr lines would tear it.
static STDERR_MUTED: AtomicBool = AtomicBool::new(false);

/// The name of the log in a run directory.
pub const LOG_FILE: &str = "crto.log";

/// Installs the log for this process: `verbosity` is -1 (`-q`), 0, 1
/// (`-v`) or 2 (`-vv`). A second call (tests) keeps the first.
pub fn init(verbosity: i8) {
    let level = match verbosity {
        i8::MIN..=-1 => LevelFilter::ERROR,
        0 => LevelFilter::WARN,
        1 => LevelFilter::INFO,
        _ => LevelFilter::DEBUG,
    };
    let stderr_filter = match std::env::var("RUST_LOG") {
        Ok(spec) if !spec.trim().is_empty() => EnvFilter::new(spec),
        _ => EnvFilter::new(format!("crto={level}")),
    };
    let stderr = tracing_subscriber::fmt::layer()
        .event_format(Plain)
        .with_writer(StderrUnlessMuted)
        .with_filter(stderr_filter);
    let file = tracing_subscriber::fmt::layer()
        .with_ansi(false)
        .with_target(false)
        .with_writer(RunLogWriter)
        .with_filter(EnvFilter::new("crto=debug"));
    let _ = tracing_subscriber::registry()
        .with(stderr)
        .with(file)
        .try_init();
}

/// Starts writing `dir/crto.log` (appending: a resumed run continues it)
/// until the guard is dropped. One run per process writes a log: while one
/// is attached, a second run in the same process (tests, an embedding
/// program) writes none rather than mixing its lines in.
pub fn attach(dir: &Path) -> std::io::Result<RunLogGuard> {
    let mut slot = RUN_LOG.lock().unwrap_or_else(|e| e.into_inner());
    if slot.is_some() {
        return Ok(RunLogGuard { attached: false });
    }
    let file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join(LOG_FILE))?;
    *slot = Some(file);
    Ok(RunLogGuard { attached: true })
}

/// Detaches the run's log when dropped (if [`attach`] attached it).
#[must_use = "the log is detached when the guard is dropped"]
pub struct RunLogGuard {
    attached: bool,
}

impl Drop for RunLogGuard {
    fn drop(&mut self) {
        if self.attached {
            *RUN_LOG.lock().unwrap_or_else(|e| e.into_inner()) = None;
        }
    }
}

/// Keeps log lines off stderr while `muted` (the terminal UI is up); they
/// still reach `crto.log`.
pub fn mute_stderr(muted: bool) {
    STDERR_MUTED.store(muted, Ordering::SeqCst);
}

/// `warning: message` (the form crto's messages have always had).
struct Plain;

impl<S, N> FormatEvent<S, N> for Plain
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut writer: Writer<'_>,
        event: &Event<'_>,
    ) -> std::fmt::Result {
        let label = match *event.metadata().level() {
            Level::ERROR => "error",
            Level::WARN => "warning",
            Level::INFO => "info",
            Level::DEBUG => "debug",
            Level::TRACE => "trace",
        };
        write!(writer, "{label}: ")?;
        ctx.format_fields(writer.by_ref(), event)?;
        writeln!(writer)
    }
}

struct StderrUnlessMuted;

impl<'a> MakeWriter<'a> for StderrUnlessMuted {
    type Writer = Box<dyn Write + 'a>;
    fn make_writer(&'a self) -> Self::Writer {
        if STDERR_MUTED.load(Ordering::SeqCst) {
            Box::new(std::io::sink())
        } else {
            Box::new(std::io::stderr())
        }
    }
}

struct RunLogWriter;

/// One log line into `crto.log` (a no-op when no run is attached).
struct RunLogLine;

impl Write for RunLogLine {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if let Some(file) = RUN_LOG.lock().unwrap_or_else(|e| e.into_inner()).as_mut() {
            // A log that cannot be written must not stop the run.
            let _ = file.write_all(buf);
        }
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<'a> MakeWriter<'a> for RunLogWriter {
    type Writer = RunLogLine;
    fn make_writer(&'a self) -> Self::Writer {
        RunLogLine
    }
}
