//! `crto init`: a new project folder with a commented workflow, the shared
//! settings it extends, and the shipped scenes and prompts, so that it runs
//! from anywhere with an installed `crto`.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::write_stdout;
use crate::error::Error;
use crate::sim::TaskKind;
use crate::workflow::Method;

/// `crto init`'s arguments.
#[derive(Debug, clap::Args)]
pub struct InitArgs {
    /// The workflow's name (its `name` key and file name).
    pub name: String,
    /// The task: button-press, drawer-close, window-close or panda-shelf.
    #[arg(long, default_value = "button-press")]
    pub task: String,
    /// The method: crto, lgc or lcct.
    #[arg(long, default_value = "crto")]
    pub method: String,
    /// The folder to create (default: ./NAME). It must not exist, or be empty.
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
}

pub(super) fn init_command(args: &InitArgs, out: &mut dyn Write) -> Result<(), Error> {
    let usage = |m: String| Error::Usage(m);
    let task = TaskKind::from_name(&args.task).ok_or_else(|| {
        let names: Vec<&str> = TaskKind::ALL.iter().map(|t| t.name()).collect();
        usage(format!(
            "--task {}: no such task; the tasks are {}",
            args.task,
            names.join(", ")
        ))
    })?;
    let method: Method = serde_json::from_value(args.method.clone().into()).map_err(|_| {
        usage(format!(
            "--method {}: expected crto, lgc or lcct",
            args.method
        ))
    })?;
    let name = args.name.trim();
    if name.is_empty() || name.contains(['/', '\\', '"']) {
        return Err(usage(format!(
            "crto init {:?}: the name must be non-empty, without slashes or quotes",
            args.name
        )));
    }
    let dir = args.dir.clone().unwrap_or_else(|| PathBuf::from(name));
    if std::fs::read_dir(&dir).is_ok_and(|mut d| d.next().is_some()) {
        return Err(usage(format!(
            "{} exists and is not empty; crto init writes a new folder: pass --dir with another one",
            dir.display()
        )));
    }
    let shipped = format!("{}-{}.toml", task.name(), method.as_str());
    let template =
        crate::assets::workflow(&shipped).expect("every task and method ships a workflow");
    let base = crate::assets::workflow("base.toml").expect("base.toml ships");
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| Error::Io {
            action: "write",
            path,
            source,
        }
    };
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    crate::assets::write_scenes_and_prompts(&dir).map_err(io(&dir))?;
    let base_path = dir.join("base.toml");
    std::fs::write(&base_path, base).map_err(io(&base_path))?;
    // The files the shipped workflow extends, beside it, as shipped but for
    // their paths (panda-shelf's CRTO extends its LGC file, say).
    let mut parent = extends(template);
    while let Some(file) = parent.filter(|f| f != "base.toml") {
        let text =
            crate::assets::workflow(&file).expect("a shipped workflow extends a shipped file");
        let path = dir.join(&file);
        std::fs::write(&path, local_paths(text)).map_err(io(&path))?;
        parent = extends(text);
    }
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, workflow_text(template, name, &shipped)).map_err(io(&file))?;
    write_stdout(
        out,
        &format!(
            "wrote {} ({} on {}), with base.toml, scenes/ and prompts/ beside it\n\
             next: crto check {0}   then   crto run {0}\n",
            file.display(),
            method.as_str(),
            task.name()
        ),
    )
}

/// The file a workflow's `extends` names, if any.
fn extends(text: &str) -> Option<String> {
    text.lines()
        .find_map(|l| l.strip_prefix("extends = "))
        .map(|v| v.trim().trim_matches('"').to_owned())
}

/// A shipped workflow's text with its scene and prompt paths pointing
/// beside it (`scenes/`, `prompts/`) instead of into the checkout.
fn local_paths(text: &str) -> String {
    text.replace("\"../scenes/", "\"scenes/")
        .replace("\"../prompts/", "\"prompts/")
}

/// The shipped workflow made the project's own: its name, and paths to the
/// scenes and prompts beside it.
fn workflow_text(template: &str, name: &str, shipped: &str) -> String {
    let body: String = local_paths(template)
        .lines()
        .map(|line| {
            if line.starts_with("name = ") {
                format!("name = \"{name}\"")
            } else {
                line.to_owned()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    format!(
        "# {name}: made by `crto init` from crto's {shipped}. Every key is\n\
         # described in base.toml (the shared settings this file extends) and in\n\
         # crto's README; `crto check {name}.toml --print --origin` shows each\n\
         # resolved value and where it came from. Paths are relative to this file.\n\n{body}\n"
    )
}
