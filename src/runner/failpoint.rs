//! Kill points for the crash-consistency tests, compiled in only with the
//! `failpoints` feature (`scripts/test.sh` builds the tests with it).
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

/// The variable that arms a point (not `CRTO_*`: those are config keys).
#[cfg(feature = "failpoints")]
pub const KILL_VAR: &str = "FAILPOINT_KILL_AT";

#[cfg(feature = "failpoints")]
pub fn failpoint(name: &str, iteration: usize) {
    debug_assert!(POINTS.contains(&name), "unknown failpoint {name}");
    let Ok(armed) = std::env::var(KILL_VAR) else {
        return;
    };
    if armed == format!("{name}:{iteration}") {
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
    let Some(limit) = std::env::var("FAILPOINT_DISK_BYTES")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
    else {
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
