//! The headless reporter: turns the run's events into human progress lines
//! on stderr (with a progress bar when stderr is a terminal) and, with
//! `--json`, one JSON object per event on stdout, the last being the summary.

use std::io::Write;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::runner::{EventSink, IterationMetrics, RunEvent, RunEventKind, RunSummary};

pub struct Headless<W: Write, J: Write> {
    /// Human lines (stderr in the CLI).
    human: W,
    /// JSON lines (stdout in the CLI with `--json`).
    json: Option<J>,
    bar: Option<ProgressBar>,
    rollouts_done: u64,
    planned_iterations: usize,
    /// Whether the task has obstacles (its steps report a clearance).
    obstacles: bool,
}

impl<W: Write, J: Write> Headless<W, J> {
    /// `progress_bar` draws a bar on stderr; pass it only when stderr is a
    /// terminal.
    pub fn new(human: W, json: Option<J>, progress_bar: bool) -> Self {
        let bar = progress_bar.then(|| {
            let bar = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} rollouts {msg}",
                )
                .expect("the template is valid"),
            );
            bar
        });
        Headless {
            human,
            json,
            bar,
            rollouts_done: 0,
            planned_iterations: 0,
            obstacles: false,
        }
    }

    fn say(&mut self, line: &str) {
        match &self.bar {
            Some(bar) => bar.println(line),
            None => {
                // A closed stderr must not stop the run.
                let _ = writeln!(self.human, "{line}");
            }
        }
    }
}

/// One line per row k (see `runner::metrics`), e.g.
/// `iter  3/15  success any 0.60 last 0.40  goalDist last 0.0340 min 0.0101  reachDist last 0.0120 min 0.0080  cost 812.4  eta 1.2e-3  kl 11.9/12.0  step 1.00  [sim 0.41s fit 0.05s opt 0.02s]`;
/// the last row, the final controller's evaluation, has no update and ends
/// in `final controller` instead. A task with obstacles adds `collided`
/// (the share of rollouts that touched one) after the cost.
pub fn iteration_line(m: &IterationMetrics, planned: usize, obstacles: bool) -> String {
    let mut metrics = format!(
        "iter {:>2}/{planned}  success any {:.2} last {:.2}  goalDist last {:.4} min {:.4}  reachDist last {:.4} min {:.4}  cost {:.1}",
        m.iteration,
        m.success_any,
        m.success_last,
        m.goal_dist_last,
        m.goal_dist_min,
        m.reach_dist_last,
        m.reach_dist_min,
        m.sample_cost,
    );
    if obstacles {
        metrics.push_str(&format!("  collided {:.2}", m.collision_rate));
    }
    if m.iteration == planned {
        return format!("{metrics}  final controller  [sim {:.2}s]", m.simulate_s);
    }
    format!(
        "{metrics}  eta {:.1e}  kl {:.1}/{:.1}  step {:.2}  [sim {:.2}s fit {:.2}s opt {:.2}s]",
        m.eta, m.kl, m.kl_target, m.step_mult, m.simulate_s, m.fit_s, m.optimize_s,
    )
}

pub fn summary_line(s: &RunSummary) -> String {
    let rate = |r: Option<f64>| r.map_or("-".to_owned(), |r| format!("{r:.2}"));
    let dist = |d: Option<f64>| d.map_or("-".to_owned(), |d| format!("{d:.4}"));
    let line = format!(
        "{}: {} after {}/{} iterations in {:.1}s; final success any {} last {} (best any {}, {} to target), goalDist last {} min {}, reachDist last {} min {}; run directory {}",
        s.name,
        s.outcome.label(),
        s.iterations_completed,
        s.iterations_planned,
        s.wall_s,
        rate(s.final_success_any),
        rate(s.final_success_last),
        rate(s.best_success_any),
        match s.updates_to_target {
            None => "- updates".to_owned(),
            Some(1) => "1 update".to_owned(),
            Some(k) => format!("{k} updates"),
        },
        dist(s.final_goal_dist_last),
        dist(s.final_goal_dist_min),
        dist(s.final_reach_dist_last),
        dist(s.final_reach_dist_min),
        s.run_dir,
    );
    // A failed run's error follows as crto's own error line.
    line
}

impl<W: Write, J: Write> EventSink for Headless<W, J> {
    fn emit(&mut self, event: &RunEvent) {
        if let Some(json) = &mut self.json {
            let line = serde_json::to_string(event).expect("events serialise");
            let _ = writeln!(json, "{line}").and_then(|()| json.flush());
        }
        match &event.event {
            RunEventKind::RunStarted {
                name,
                method,
                task,
                seed,
                iterations,
                samples,
                run_dir,
                resumed_after,
                horizon,
                ..
            } => {
                self.planned_iterations = *iterations;
                if let Some(bar) = &self.bar {
                    // Rows 0..=iterations of `samples` rollouts each.
                    bar.set_length(((iterations + 1) * samples) as u64);
                    if let Some(k) = resumed_after {
                        self.rollouts_done = ((k + 1) * samples) as u64;
                        bar.set_position(self.rollouts_done);
                    }
                }
                let resumed = resumed_after
                    .map(|k| format!(", resumed after iteration {k}'s update"))
                    .unwrap_or_default();
                let plan = if *iterations == 0 {
                    format!("{horizon} LLM steps")
                } else {
                    format!("{iterations} iterations x {samples} rollouts")
                };
                self.say(&format!(
                    "crto: {name} ({method} on {task}, seed {seed}, {plan}{resumed}) -> {run_dir}"
                ));
            }
            RunEventKind::RolloutFinished { .. } => {
                self.rollouts_done += 1;
                if let Some(bar) = &self.bar {
                    bar.set_position(self.rollouts_done);
                }
            }
            RunEventKind::IterationFinished(m) => {
                let mut line = iteration_line(m, self.planned_iterations, self.obstacles);
                if let Some(why) = &m.skipped {
                    line.push_str(&format!("\n  warning: iteration {}: {why}", m.iteration));
                }
                if let Some(bar) = &self.bar {
                    bar.set_message(format!(
                        "success any {:.2} goalDist last {:.4}",
                        m.success_any, m.goal_dist_last
                    ));
                }
                self.say(&line);
            }
            RunEventKind::RunFinished(summary) => {
                if let Some(bar) = self.bar.take() {
                    bar.finish_and_clear();
                }
                let line = summary_line(summary);
                self.say(&line);
            }
            RunEventKind::LlmReplied {
                step,
                attempt,
                reply,
                parse,
                latency_s,
                prompt_tokens,
                cached_tokens,
                completion_tokens,
                ..
            } => {
                let parse = parse.label();
                let reply: String = reply
                    .chars()
                    .take(48)
                    .collect::<String>()
                    .replace('\n', " ");
                self.say(&format!(
                    "llm  step {step:>3} try {attempt}  {parse:<9} {latency_s:>5.1}s  tokens {prompt_tokens} ({cached_tokens} cached) + {completion_tokens}  {reply}"
                ));
            }
            RunEventKind::StepTaken { clearance, .. } => {
                self.obstacles |= clearance.is_some();
            }
        }
    }
}
