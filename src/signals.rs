//! How crto stops on a signal: Ctrl-C (SIGINT), SIGTERM (Slurm at a job's
//! time limit) and SIGHUP (a closed terminal) ask the run to stop after the
//! rollouts in flight, through its [`Control`]; and a run started by
//! `crto sweep` stops when its sweep dies.

use std::sync::Arc;

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGUSR1};
use signal_hook::iterator::Signals;

use crate::runner::Control;

/// The control that Ctrl-C, SIGTERM (Slurm at a job's time limit) and
/// SIGHUP (a closed terminal) stop: the run ends after the rollouts in
/// flight, an LLM request in flight is cancelled, and the exit code is
/// 128 + the signal's number (130, 143, 129). A second signal, a second or
/// more after the first, exits at once.
pub fn stop_control() -> Arc<Control> {
    static CONTROL: std::sync::OnceLock<Arc<Control>> = std::sync::OnceLock::new();
    CONTROL
        .get_or_init(|| {
            let control = Arc::new(Control::new());
            let handler = control.clone();
            // Without a handler thread the signals keep their default
            // meaning (the run ends at once, as before crto handled them).
            if let Ok(mut signals) = Signals::new(STOP_SIGNALS) {
                let _ = std::thread::Builder::new()
                    .name("crto-signals".into())
                    .spawn(move || {
                        let mut first: Option<std::time::Instant> = None;
                        for signal in signals.forever() {
                            let name = signal_name(signal);
                            // One stop can arrive twice at once (Slurm signals
                            // every process of a job, and a sweep passes its
                            // signal on): only a later one aborts.
                            if first.is_some_and(|t| t.elapsed().as_secs_f64() < 1.0) {
                                continue;
                            }
                            first.get_or_insert_with(std::time::Instant::now);
                            if handler.request_stop_by_signal(signal) {
                                crate::say!("crto: {name} again: aborted");
                                std::process::exit(128 + signal);
                            }
                            tracing::warn!(
                                "{name}: stopping after the rollouts in flight \
                                 ({name} again to abort)"
                            );
                        }
                    });
            }
            control
        })
        .clone()
}

/// A run started by `crto sweep`: when the sweep dies, even by SIGKILL,
/// the kernel sends the run SIGUSR1, which stops it as SIGTERM would (exit
/// 143), so no run outlives its sweep; a sweep already gone stops the run
/// at once. (Not SIGTERM itself: the kernel sends the signal once per
/// thread of the dying sweep, and a second SIGTERM means "abort".)
pub fn die_with_parent(parent: u32, control: &Arc<Control>) {
    if let Ok(mut signals) = Signals::new([SIGUSR1]) {
        let control = control.clone();
        let _ = std::thread::Builder::new()
            .name("crto-sweep-parent".into())
            .spawn(move || {
                for _ in signals.forever() {
                    if !control.request_stop_by_signal(SIGTERM) {
                        tracing::warn!(
                            "the crto sweep that started this run is gone: stopping after the \
                             rollouts in flight"
                        );
                    }
                }
            });
    }
    let _ = nix::sys::prctl::set_pdeathsig(nix::sys::signal::SIGUSR1);
    if nix::unistd::getppid().as_raw() != parent as i32 {
        control.request_stop_by_signal(SIGTERM);
    }
}

/// The signals that stop a run or a sweep.
pub const STOP_SIGNALS: [i32; 3] = [SIGINT, SIGTERM, SIGHUP];

/// `SIGTERM` for 15, and so on.
pub fn signal_name(signal: i32) -> String {
    nix::sys::signal::Signal::try_from(signal)
        .map_or_else(|_| format!("signal {signal}"), |s| s.as_str().to_owned())
}
