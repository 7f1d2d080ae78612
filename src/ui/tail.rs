//! Reads a run directory's `events.jsonl` for `crto view`: everything there
//! at once, then (while the run has not finished) new lines every 200 ms. A
//! line without its newline is still being written and waits; a line that
//! does not parse (an event kind this build does not know) is skipped.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::app::{Next, RunSource};
use crate::runner::run_files::parse_event;
use crate::runner::{RunEvent, RunEventKind};

pub const POLL: Duration = Duration::from_millis(200);

pub struct Tail {
    path: PathBuf,
    offset: u64,
    partial: Vec<u8>,
    queue: VecDeque<RunEvent>,
    last_poll: Option<Instant>,
    finished: bool,
    pub skipped: usize,
}

impl Tail {
    pub fn open(path: &Path) -> std::io::Result<Tail> {
        // Fail early on a missing file.
        File::open(path)?;
        Ok(Tail {
            path: path.to_path_buf(),
            offset: 0,
            partial: Vec::new(),
            queue: VecDeque::new(),
            last_poll: None,
            finished: false,
            skipped: 0,
        })
    }

    /// Reads what was appended since the last read.
    fn read_more(&mut self) {
        let Ok(mut file) = File::open(&self.path) else {
            return;
        };
        if file.seek(SeekFrom::Start(self.offset)).is_err() {
            return;
        }
        let mut bytes = Vec::new();
        let Ok(n) = file.read_to_end(&mut bytes) else {
            return;
        };
        self.offset += n as u64;
        self.partial.extend_from_slice(&bytes);
        let Some(last_newline) = self.partial.iter().rposition(|&b| b == b'\n') else {
            return;
        };
        let rest = self.partial.split_off(last_newline + 1);
        let complete = std::mem::replace(&mut self.partial, rest);
        for line in complete.split(|&b| b == b'\n') {
            if line.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            match parse_event(line) {
                Some(event) => {
                    if matches!(event.event, RunEventKind::RunFinished(_)) {
                        self.finished = true;
                    }
                    self.queue.push_back(event);
                }
                None => self.skipped += 1,
            }
        }
    }
}

impl RunSource for Tail {
    fn next(&mut self) -> Next {
        if let Some(event) = self.queue.pop_front() {
            return Next::Event(event);
        }
        if self.finished {
            return Next::Closed;
        }
        let due = self.last_poll.is_none_or(|t| t.elapsed() >= POLL);
        if due {
            self.last_poll = Some(Instant::now());
            self.read_more();
            if let Some(event) = self.queue.pop_front() {
                return Next::Event(event);
            }
        }
        if self.finished {
            Next::Closed
        } else {
            Next::Empty
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn line(kind: RunEventKind, t: f64) -> String {
        serde_json::to_string(&RunEvent {
            elapsed_s: t,
            event: kind,
        })
        .unwrap()
    }

    fn rollout(i: usize) -> RunEventKind {
        RunEventKind::RolloutFinished {
            phase: crate::runner::Phase::Lqr,
            iteration: Some(1),
            rollout: i,
            success_any: false,
            success_last: false,
            first_success_step: None,
            goal_dist_last: 0.2,
            goal_dist_min: 0.15,
            reach_dist_last: 0.1,
            reach_dist_min: 0.05,
            cost: 1.0,
        }
    }

    #[test]
    fn a_cut_off_line_waits_and_an_unknown_kind_is_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("events.jsonl");
        let mut file = File::create(&path).unwrap();
        let second = line(rollout(1), 0.2);
        let (head, tail) = second.split_at(10);
        write!(
            file,
            "{}\n{{\"elapsed_s\":0.1,\"event\":{{\"type\":\"from_the_future\"}}}}\n{head}",
            line(rollout(0), 0.1)
        )
        .unwrap();
        let mut source = Tail::open(&path).unwrap();
        assert!(matches!(source.next(), Next::Event(_)));
        assert!(matches!(source.next(), Next::Empty));
        assert_eq!(source.skipped, 1);
        writeln!(file, "{tail}").unwrap();
        std::thread::sleep(POLL);
        match source.next() {
            Next::Event(e) => assert_eq!(e.elapsed_s, 0.2),
            other => panic!("expected the completed line, got {other:?}"),
        }
    }
}
