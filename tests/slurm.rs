//! The README's Slurm job array (`scripts/slurm/sweep.sbatch`) on a real
//! single-node Slurm: `scripts/slurm/check.sh` installs Debian's slurm-wlm
//! and munge if needed, starts munged, slurmctld and slurmd in the
//! foreground, runs a 4-run sweep as a 2-task array, then preempts a task
//! with SIGTERM and checks that it requeued itself and resumed its run.

use std::net::TcpListener;
use std::process::{Command, Output};

fn check(ports: Option<String>) -> Output {
    let repo = env!("CARGO_MANIFEST_DIR");
    let mut cmd = Command::new("bash");
    cmd.arg(format!("{repo}/scripts/slurm/check.sh"))
        .arg(env!("CARGO_BIN_EXE_crto"));
    for (key, _) in std::env::vars() {
        if key.starts_with("CRTO_") || key.starts_with("SLURM_") {
            cmd.env_remove(key);
        }
    }
    if let Some(ports) = ports {
        cmd.env("SLURM_CHECK_PORTS", ports);
    }
    cmd.output().unwrap()
}

#[test]
fn the_array_script_runs_is_preempted_requeues_and_resumes() {
    let out = check(None);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    for needle in [
        "ok: 4 runs completed",
        "task 1 stopped on SIGTERM and requeued itself",
        "slurm-check: seed 1: run -> interrupted, resume -> completed",
        "ok: after the requeue, 4 runs completed",
        "all checks passed",
    ] {
        assert!(stderr.contains(needle), "no {needle:?} in:\n{stderr}");
    }
}

#[test]
fn a_slurm_that_cannot_start_is_reported_with_its_log() {
    // slurmctld's port is taken: it exits, and the script says so.
    let taken = TcpListener::bind("0.0.0.0:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let free = TcpListener::bind("0.0.0.0:0").unwrap();
    let other = free.local_addr().unwrap().port();
    drop(free);
    let out = check(Some(format!("{port} {other}")));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("could not start: slurmctld exited"),
        "{stderr}"
    );
    assert!(stderr.contains("Address already in use"), "{stderr}");
    drop(taken);
}
