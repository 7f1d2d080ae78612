//! Where the runner sends what happens: every event goes to `events.jsonl`
//! first, then to the sink; memory, checkpoints and iteration rows go to
//! their files. A sink that lags or fails cannot lose what is on disk.

use std::time::Instant;

use serde::Serialize;

use super::RunError;
use super::artifacts::{CONTROLLER_FILE, FileLengths, RunDir};
use super::events::{EventSink, IterationMetrics, RunEvent, RunEventKind};

pub struct Emitter<'a> {
    dir: RunDir,
    sink: &'a mut dyn EventSink,
    started: Instant,
    /// Seconds already spent before a resume, so elapsed time continues.
    offset_s: f64,
}

impl<'a> Emitter<'a> {
    pub fn new(dir: RunDir, sink: &'a mut dyn EventSink, offset_s: f64) -> Self {
        Emitter {
            dir,
            sink,
            started: Instant::now(),
            offset_s,
        }
    }

    pub fn dir(&self) -> &RunDir {
        &self.dir
    }

    pub fn elapsed_s(&self) -> f64 {
        self.offset_s + self.started.elapsed().as_secs_f64()
    }

    pub fn emit(&mut self, event: RunEventKind) -> Result<(), RunError> {
        let event = RunEvent {
            elapsed_s: self.elapsed_s(),
            event,
        };
        self.dir.append_event(&event)?;
        log_event(&event.event);
        self.sink.emit(&event);
        Ok(())
    }

    pub fn memory(&mut self, record: &impl Serialize) -> Result<(), RunError> {
        Ok(self.dir.append_memory(record)?)
    }

    /// Writes the memory lines still buffered ([`RunDir::flush_memory`]).
    pub fn flush_memory(&mut self) -> Result<(), RunError> {
        Ok(self.dir.flush_memory()?)
    }

    /// The append-only files' lengths for a checkpoint ([`RunDir::lengths`]).
    pub fn lengths(&mut self) -> Result<FileLengths, RunError> {
        Ok(self.dir.lengths()?)
    }

    pub fn llm_record(&mut self, record: &impl Serialize) -> Result<(), RunError> {
        Ok(self.dir.append_llm(record)?)
    }

    /// Saves the state after `iteration` and the latest controller.
    pub fn checkpoint(
        &mut self,
        iteration: usize,
        checkpoint: &impl Serialize,
        controller: &impl Serialize,
    ) -> Result<(), RunError> {
        self.dir.write_checkpoint(iteration, checkpoint)?;
        self.dir.write_json(CONTROLLER_FILE, controller)?;
        Ok(())
    }

    /// Writes an iteration's row and emits its event.
    pub fn iteration(&mut self, metrics: &IterationMetrics) -> Result<(), RunError> {
        self.dir.append_iteration(metrics)?;
        super::failpoint::failpoint("after-row", metrics.iteration);
        self.emit(RunEventKind::IterationFinished(metrics.clone()))
    }
}

/// The events worth a line in `crto.log` (steps are in the JSONL files).
fn log_event(event: &RunEventKind) {
    match event {
        RunEventKind::RunStarted {
            name,
            method,
            task,
            seed,
            run_dir,
            resumed_after,
            ..
        } => tracing::info!(
            "{name}: {method} on {task}, seed {seed}, in {run_dir}{}",
            resumed_after.map_or_else(String::new, |k| format!(", resumed after row {k}"))
        ),
        RunEventKind::IterationFinished(m) => tracing::info!(
            "row {}: success any {:.2} last {:.2}, goalDist last {:.4}, cost {:.1}, eta {:.3e}, kl {:.3}{}",
            m.iteration,
            m.success_any,
            m.success_last,
            m.goal_dist_last,
            m.sample_cost,
            m.eta,
            m.kl,
            m.skipped
                .as_deref()
                .map_or_else(String::new, |s| format!(" ({s})"))
        ),
        RunEventKind::LlmReplied {
            step,
            attempt,
            parse,
            latency_s,
            prompt_tokens,
            cached_tokens,
            completion_tokens,
            ..
        } => tracing::debug!(
            "LLM step {step} attempt {attempt}: {parse:?} in {latency_s:.2} s, tokens {prompt_tokens} prompt ({cached_tokens} cached), {completion_tokens} completion"
        ),
        RunEventKind::RunFinished(summary) => tracing::info!(
            "{}: {} after {}/{} updates in {:.1} s",
            summary.name,
            summary.outcome.label(),
            summary.iterations_completed,
            summary.iterations_planned,
            summary.wall_s
        ),
        RunEventKind::StepTaken { .. } | RunEventKind::RolloutFinished { .. } => {}
    }
}
