//! `run.json`: where a run's results came from, so a run directory can be
//! trusted months later. One [`Start`] per process that wrote the
//! directory (the first run and each `--resume`): its command line, the
//! settings not at their defaults and which layer set each (file, `CRTO_*`
//! variable, `--set`), crto's version and git commit, MuJoCo's version,
//! the host, the threads, the times, and the models the LLM server lists.
//! No secret is ever written: the API key is neither a setting nor part of
//! a command line crto builds.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::artifacts::{ArtifactError, RUN_FILE, RunDir};
use super::lock::host_name;
use super::run_files::read_json;
use crate::llm::{OpenAiClient, Provider};
use crate::workflow::Workflow;

/// The git commit crto was built from (`-dirty` when the tree had
/// changes; "unknown" when built outside git).
pub const GIT_COMMIT: &str = env!("BUILD_GIT_COMMIT");

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    pub starts: Vec<Start>,
}

/// One process's part of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Start {
    /// The command line, as the process was started.
    pub command_line: Vec<String>,
    pub cwd: String,
    /// The workflow file loaded (the run's own `workflow.toml` on a resume).
    pub workflow_file: Option<String>,
    /// Every setting not at its built-in default, with the layer that set
    /// it: a file, `environment variable CRTO_…`, or `--set …`.
    pub settings: BTreeMap<String, String>,
    /// The row the run continued after (`--resume`), none for the first.
    pub resumed_after: Option<usize>,
    pub crto_version: String,
    pub git_commit: String,
    pub mujoco_version: String,
    pub host: String,
    pub os: String,
    /// The rollout threads actually used.
    pub threads: usize,
    pub started_at: String,
    pub ended_at: Option<String>,
    /// How this process's part ended (`completed`, `interrupted`, ...).
    pub outcome: Option<String>,
    /// The models `{llm.base_url}/models` lists, for `provider = "openai"`
    /// (or why they could not be read).
    pub llm_server_models: Option<Result<Vec<String>, String>>,
}

impl Start {
    /// This process's start, now.
    pub fn now(
        wf: &Workflow,
        command_line: &[String],
        resumed_after: Option<usize>,
        threads: usize,
        llm_used: bool,
    ) -> Start {
        let settings = wf
            .origins
            .set_keys()
            .map(|(key, origin)| (key.to_owned(), origin.to_string()))
            .collect();
        let llm_server_models = (llm_used && wf.llm.provider == Provider::Openai).then(|| {
            OpenAiClient::from_llm(&wf.llm)
                .map_err(|e| e.to_string())
                .and_then(|client| client.models())
        });
        Start {
            command_line: command_line.to_vec(),
            cwd: std::env::current_dir()
                .map(|d| d.display().to_string())
                .unwrap_or_default(),
            workflow_file: wf.origins.file().map(str::to_owned),
            settings,
            resumed_after,
            crto_version: env!("CARGO_PKG_VERSION").to_owned(),
            git_commit: GIT_COMMIT.to_owned(),
            mujoco_version: crate::sim::mujoco_version(),
            host: host_name(),
            os: os_name(),
            threads,
            started_at: chrono::Local::now().to_rfc3339(),
            ended_at: None,
            outcome: None,
            llm_server_models,
        }
    }
}

/// E.g. "Debian GNU/Linux 12 (bookworm), linux x86_64".
fn os_name() -> String {
    let pretty = std::fs::read_to_string("/etc/os-release")
        .ok()
        .and_then(|text| {
            text.lines()
                .find_map(|l| l.strip_prefix("PRETTY_NAME="))
                .map(|v| v.trim_matches('"').to_owned())
        });
    let platform = format!("{} {}", std::env::consts::OS, std::env::consts::ARCH);
    match pretty {
        Some(p) => format!("{p}, {platform}"),
        None => platform,
    }
}

/// Appends `start` to the directory's `run.json` (creating it).
pub fn record_start(dir: &RunDir, start: Start) -> Result<Provenance, ArtifactError> {
    let path = dir.root().join(RUN_FILE);
    let mut provenance: Provenance = if path.is_file() {
        read_json(&path)?
    } else {
        Provenance::default()
    };
    provenance.starts.push(start);
    dir.write_json(RUN_FILE, &provenance)?;
    Ok(provenance)
}

/// Marks the last start's end.
pub fn record_end(
    dir: &RunDir,
    provenance: &mut Provenance,
    outcome: &str,
) -> Result<(), ArtifactError> {
    if let Some(last) = provenance.starts.last_mut() {
        last.ended_at = Some(chrono::Local::now().to_rfc3339());
        last.outcome = Some(outcome.to_owned());
    }
    dir.write_json(RUN_FILE, provenance)
}
