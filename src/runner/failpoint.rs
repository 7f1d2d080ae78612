//! Kill points and a disk budget for the crash-consistency tests, compiled
//! in only with the `failpoints` feature (`scripts/test.sh` builds the tests
//! with it); without it, [`failpoint`] and [`disk_budget`] are no-ops the
//! compiler removes. The variables are read once per process.
//!
//! `FAILPOINT_KILL_AT=NAME:K` makes the process kill itself with SIGKILL
//! when it reaches the point `NAME` of LQR row `K`, exactly as a user's
//! `kill -9` or a node failure would stop it there. The points, in commit
//! order: `after-batch` (the rollouts' lines are written), `after-row`
//! (the CSV rows are written), `before-checkpoint` (the row's event is
//! written), `after-checkpoint` (the checkpoint is in place).
//!
//! `FAILPOINT_DISK_BYTES=N` gives the process's run-directory writes a
//! budget of N bytes, as a nearly full disk would: the write that crosses
//! it writes what fits and fails with ENOSPC, and so does every later one.
//! (The disk-full test uses a real small tmpfs where it may mount one.)

/// The names of the points, in the order one iteration reaches them.
#[cfg(feature = "failpoints")]
pub const POINTS: [&str; 4] = [
    "after-batch",
    "after-row",
    "before-checkpoint",
    "after-checkpoint",
];

/// The armed point, `FAILPOINT_KILL_AT=NAME:K` (not `CRTO_*`: those are
/// config keys), read once.
#[cfg(feature = "failpoints")]
fn armed() -> Option<&'static (String, usize)> {
    static ARMED: std::sync::OnceLock<Option<(String, usize)>> = std::sync::OnceLock::new();
    ARMED
        .get_or_init(|| {
            let value = std::env::var("FAILPOINT_KILL_AT").ok()?;
            let (name, k) = value.rsplit_once(':')?;
            Some((name.to_owned(), k.parse().ok()?))
        })
        .as_ref()
}

#[cfg(feature = "failpoints")]
pub fn failpoint(name: &str, iteration: usize) {
    debug_assert!(POINTS.contains(&name), "unknown failpoint {name}");
    if armed().is_some_and(|(n, k)| n == name && *k == iteration) {
        // Nothing after this runs, as with a `kill -9` from outside.
        let _ = nix::sys::signal::kill(nix::unistd::Pid::this(), nix::sys::signal::SIGKILL);
    }
}

#[cfg(not(feature = "failpoints"))]
#[inline(always)]
pub fn failpoint(_name: &str, _iteration: usize) {}

/// How many of `len` bytes the disk-full budget lets the next write put
/// on disk (`len` when no budget is set).
#[cfg(feature = "failpoints")]
pub fn disk_budget(len: usize) -> usize {
    use std::sync::atomic::{AtomicU64, Ordering};
    static USED: AtomicU64 = AtomicU64::new(0);
    static LIMIT: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();
    let limit = LIMIT.get_or_init(|| std::env::var("FAILPOINT_DISK_BYTES").ok()?.parse().ok());
    let Some(limit) = *limit else {
        return len;
    };
    let used = USED.fetch_add(len as u64, Ordering::SeqCst);
    limit.saturating_sub(used).min(len as u64) as usize
}

#[cfg(not(feature = "failpoints"))]
#[inline(always)]
pub fn disk_budget(len: usize) -> usize {
    len
}

/// Writes `bytes` as a disk with [`disk_budget`] left would.
pub fn write_all(out: &mut impl std::io::Write, bytes: &[u8]) -> std::io::Result<()> {
    let fits = disk_budget(bytes.len());
    out.write_all(&bytes[..fits])?;
    if fits < bytes.len() {
        return Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
    }
    Ok(())
}
