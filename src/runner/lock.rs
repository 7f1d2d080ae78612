//! `run.lock`: one writer per run directory. The file names the process
//! that holds it (pid, host, since when); a second `crto run` or
//! `--resume` on the same directory is refused with that name. A lock
//! whose process is gone (killed with SIGKILL, or the machine rebooted) is
//! taken over with a warning, when it was taken on this host; a lock from
//! another host cannot be checked and is never taken over.

use std::fs::{self, OpenOptions};
use std::io::{ErrorKind, Write};
use std::path::{Path, PathBuf};

use super::artifacts::{ArtifactError, LOCK_FILE, io};

/// The lock on one run directory, released (its file removed) on drop.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

/// Who holds a lock, as its file says.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Holder {
    pid: u32,
    host: String,
    since: String,
}

impl RunLock {
    pub fn acquire(dir: &Path) -> Result<RunLock, ArtifactError> {
        let path = dir.join(LOCK_FILE);
        let me = Holder {
            pid: std::process::id(),
            host: host_name(),
            since: chrono::Local::now().to_rfc3339(),
        };
        // Two tries: the second after removing a stale lock.
        for _ in 0..2 {
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut file) => {
                    file.write_all(me.to_text().as_bytes())
                        .and_then(|()| file.flush())
                        .map_err(io("write", &path))?;
                    return Ok(RunLock { path });
                }
                Err(e) if e.kind() == ErrorKind::AlreadyExists => {
                    let text = fs::read_to_string(&path).unwrap_or_default();
                    let holder = Holder::parse(&text);
                    match &holder {
                        Some(h) if h.host == me.host && !alive(h.pid) => {
                            tracing::warn!(
                                "{} was left by crto pid {} on {} (since {}), which is \
                                 no longer running; taking it over",
                                path.display(),
                                h.pid,
                                h.host,
                                h.since
                            );
                            fs::remove_file(&path).map_err(io("remove", &path))?;
                        }
                        _ => {
                            return Err(ArtifactError::Locked {
                                dir: dir.to_path_buf(),
                                lock: path.clone(),
                                holder: holder.map_or_else(
                                    || format!("an unknown process ({} is unreadable)", LOCK_FILE),
                                    |h| {
                                        format!(
                                            "crto pid {} on {} (since {})",
                                            h.pid, h.host, h.since
                                        )
                                    },
                                ),
                            });
                        }
                    }
                }
                Err(e) => return Err(io("create", &path)(e)),
            }
        }
        Err(ArtifactError::Locked {
            dir: dir.to_path_buf(),
            lock: path,
            holder: "another process that took it at the same moment".into(),
        })
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}

impl Holder {
    fn to_text(&self) -> String {
        format!(
            "pid = {}\nhost = \"{}\"\nsince = \"{}\"\n",
            self.pid, self.host, self.since
        )
    }

    fn parse(text: &str) -> Option<Holder> {
        let table: toml::Table = text.parse().ok()?;
        Some(Holder {
            pid: u32::try_from(table.get("pid")?.as_integer()?).ok()?,
            host: table.get("host")?.as_str()?.to_owned(),
            since: table.get("since")?.as_str()?.to_owned(),
        })
    }
}

/// This machine's host name (`unknown` when the system will not say).
pub fn host_name() -> String {
    nix::unistd::gethostname()
        .ok()
        .map(|name| name.to_string_lossy().into_owned())
        .filter(|name| !name.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// Whether a process with this pid runs on this host.
fn alive(pid: u32) -> bool {
    let Ok(pid) = i32::try_from(pid) else {
        return false;
    };
    // Signal 0 only checks that the process exists.
    match nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), None) {
        Ok(()) => true,
        Err(e) => e == nix::errno::Errno::EPERM,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_writer_is_refused_and_a_dead_holder_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let first = RunLock::acquire(dir.path()).unwrap();
        let err = RunLock::acquire(dir.path()).unwrap_err().to_string();
        let me = format!("crto pid {} on {}", std::process::id(), host_name());
        assert!(err.contains(&me), "{err}");
        assert!(err.contains("remove"), "{err}");
        drop(first);
        assert!(!dir.path().join(LOCK_FILE).exists(), "dropping releases it");

        // A holder that no longer runs (pid beyond pid_max) on this host.
        let stale = Holder {
            pid: 999_999_999,
            host: host_name(),
            since: "then".into(),
        };
        fs::write(dir.path().join(LOCK_FILE), stale.to_text()).unwrap();
        let lock = RunLock::acquire(dir.path()).unwrap();
        let text = fs::read_to_string(dir.path().join(LOCK_FILE)).unwrap();
        assert_eq!(Holder::parse(&text).unwrap().pid, std::process::id());
        drop(lock);

        // Another host's lock is never taken over.
        let remote = Holder {
            host: format!("{}-elsewhere", host_name()),
            ..stale
        };
        fs::write(dir.path().join(LOCK_FILE), remote.to_text()).unwrap();
        let err = RunLock::acquire(dir.path()).unwrap_err().to_string();
        assert!(err.contains("-elsewhere"), "{err}");
    }
}
