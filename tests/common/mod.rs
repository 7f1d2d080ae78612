//! What the integration tests that drive the `crto` binary share.

use std::process::Command;

/// The `crto` binary, run from the repository root (where the shipped
/// workflows' relative paths start), without the caller's `CRTO_*`
/// variables: workflows read them, and a test must not depend on the shell
/// it runs in.
pub fn crto() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_crto"));
    cmd.current_dir(env!("CARGO_MANIFEST_DIR"));
    for (key, _) in std::env::vars() {
        if key.starts_with("CRTO_") {
            cmd.env_remove(key);
        }
    }
    cmd
}
