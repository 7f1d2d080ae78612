//! `crto plot` end to end: real short runs of the binary (finished, killed
//! with SIGKILL, cut short by hand), then the figures made from their run
//! directories (`crto compare`: tests/compare.rs).

use std::path::{Path, PathBuf};
use std::process::Output;

use crto::report::plot::{ITERATIONS_STEM, STEPS_STEM, figures, overlay_figures, run_labels};
use crto::report::runs::RunData;
use serde_json::Value;

mod common;
use common::crto;

#[path = "common/runs.rs"]
mod runs_common;
use runs_common::*;

/// Plots `dir` into `out` and checks each figure the run has: both files
/// written and listed on stdout, the PNG of the figure's size, the SVG an
/// SVG. Returns the figures' titles by stem.
fn plot_and_check(dir: &Path, out: &Path) -> Vec<(&'static str, String)> {
    let result = assert_ok(crto().arg("plot").arg(dir).arg("--out").arg(out));
    let stdout = String::from_utf8(result.stdout).unwrap();
    let expected = figures(&RunData::load(dir).unwrap());
    assert!(!expected.is_empty());
    let mut titles = Vec::new();
    for (stem, figure) in &expected {
        let png = out.join(format!("{stem}.png"));
        let svg = out.join(format!("{stem}.svg"));
        assert_eq!(png_size(&png), figure.size(), "{}", png.display());
        let text = read(&svg);
        assert!(text.contains("<svg"), "{}", svg.display());
        // The title lines (run, what is drawn, partial or not) are text in
        // the SVG.
        for line in figure.title.lines() {
            assert!(text.contains(line), "{} lacks {line}", svg.display());
        }
        for file in [&png, &svg] {
            assert!(
                stdout.lines().any(|l| Path::new(l) == file),
                "{} not listed in:\n{stdout}",
                file.display()
            );
        }
        titles.push((*stem, figure.title.clone()));
    }
    assert_eq!(stdout.lines().count(), 2 * expected.len(), "{stdout}");
    titles
}

#[test]
fn plot_draws_steps_and_iterations_of_a_finished_lgc_run_into_plots() {
    let dir = &runs().lgc[0];
    let out = tempfile::tempdir().unwrap();
    let titles = plot_and_check(dir, out.path());
    let stems: Vec<&str> = titles.iter().map(|t| t.0).collect();
    assert_eq!(stems, [STEPS_STEM, ITERATIONS_STEM]);
    assert!(
        titles[0]
            .1
            .contains("iteration 2 (last completed iteration)"),
        "{}",
        titles[0].1
    );
    assert!(
        titles[0]
            .1
            .contains("button-press-lgc (lgc on button-press, seed 1)")
    );
    assert!(!titles[1].1.contains("partial"), "{}", titles[1].1);

    // Without --out the figures go to RUN_DIR/plots/.
    let copy = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            std::fs::copy(&path, copy.path().join(path.file_name().unwrap())).unwrap();
        }
    }
    assert_ok(crto().arg("plot").arg(copy.path()));
    for stem in [STEPS_STEM, ITERATIONS_STEM] {
        let png = copy.path().join("plots").join(format!("{stem}.png"));
        assert!(png_size(&png).0 > 0);
    }
}

#[test]
fn plot_draws_the_llm_phase_of_crto_and_lcct() {
    let out = tempfile::tempdir().unwrap();
    let titles = plot_and_check(&runs().crto, out.path());
    assert_eq!(titles.len(), 2);
    assert!(titles[0].1.contains("LLM phase"), "{}", titles[0].1);

    let out = tempfile::tempdir().unwrap();
    let titles = plot_and_check(&runs().lcct, out.path());
    // LCCT has no iterations: no per-iteration figure.
    assert_eq!(titles.len(), 1, "{titles:?}");
    assert_eq!(titles[0].0, STEPS_STEM);
    assert!(titles[0].1.contains("LLM phase"), "{}", titles[0].1);
    assert!(!out.path().join("iterations.png").exists());
}

#[test]
fn plot_draws_what_a_killed_run_has_and_says_it_is_partial() {
    let dir = &runs().killed;
    let summary: Value = serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    assert_eq!(
        summary["outcome"], "running",
        "the run was not killed in time"
    );
    let out = tempfile::tempdir().unwrap();
    let titles = plot_and_check(dir, out.path());
    let done = crto::runner::RunFiles::new(dir).iterations().len();
    assert!((1..11).contains(&done));
    for (_, title) in &titles {
        assert!(
            title.contains(&format!(
                "(partial: {done} of 11 rows, killed or still running)"
            )),
            "{title}"
        );
    }
}

#[test]
fn plot_reads_a_run_whose_last_lines_are_cut_short() {
    let run = tempfile::tempdir().unwrap();
    truncated_copy(&runs().lgc[1], run.path());
    let out = tempfile::tempdir().unwrap();
    let titles = plot_and_check(run.path(), out.path());
    // The summary line and row 2 are gone: 2 of rows 0..=2.
    assert_eq!(titles.len(), 2);
    assert!(
        titles[1].1.contains("(partial: 2 of 3 rows"),
        "{}",
        titles[1].1
    );
}

#[test]
fn plot_of_a_run_with_nothing_in_it_or_of_no_run_is_a_usage_error() {
    let run = tempfile::tempdir().unwrap();
    std::fs::copy(
        runs().lgc[0].join("workflow.toml"),
        run.path().join("workflow.toml"),
    )
    .unwrap();
    std::fs::write(run.path().join("events.jsonl"), "").unwrap();
    let result = output(crto().arg("plot").arg(run.path()));
    assert_eq!(result.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(stderr.contains("nothing to plot"), "{stderr}");
    assert!(stderr.contains("events.jsonl"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");

    let empty = tempfile::tempdir().unwrap();
    let result = output(crto().arg("plot").arg(empty.path()));
    assert_eq!(result.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(
        stderr.contains("is not a crto run directory (no workflow.toml)"),
        "{stderr}"
    );
}

/// The files `crto plot` listed on stdout, one a line.
fn listed(result: &Output) -> Vec<PathBuf> {
    String::from_utf8_lossy(&result.stdout)
        .lines()
        .map(PathBuf::from)
        .collect()
}

/// Checks the figures of several runs in `out` against those the library
/// draws of `dirs` with `keys`: the stems expected, each PNG of its
/// figure's size, each SVG with its title and legend. Returns the SVGs'
/// text by stem.
fn check_overlay(
    dirs: &[&Path],
    keys: &[String],
    out: &Path,
    stems: &[&str],
) -> Vec<(String, String)> {
    let runs: Vec<RunData> = dirs.iter().map(|d| RunData::load(d).unwrap()).collect();
    let labels = run_labels(&runs, keys);
    let expected = overlay_figures(&runs, &labels);
    let got: Vec<&str> = expected.iter().map(|(stem, _)| *stem).collect();
    assert_eq!(got, stems);
    let mut svgs = Vec::new();
    for (stem, figure) in &expected {
        let png = out.join(format!("{stem}.png"));
        assert_eq!(png_size(&png), figure.size(), "{}", png.display());
        let svg = read(&out.join(format!("{stem}.svg")));
        for line in figure.title.lines() {
            assert!(svg.contains(line), "{stem}.svg lacks its title {line}");
        }
        for entry in &figure.legend {
            assert!(
                svg.contains(&entry.label),
                "{stem}.svg lacks {}",
                entry.label
            );
        }
        svgs.push((stem.to_string(), svg));
    }
    svgs
}

#[test]
fn plot_of_two_runs_draws_one_line_each_labelled_by_method_and_llm() {
    let r = runs();
    let out = tempfile::tempdir().unwrap();
    let result = assert_ok(
        crto()
            .arg("plot")
            .arg(&r.lcct)
            .arg(&r.crto)
            .arg("--out")
            .arg(out.path()),
    );
    let files = listed(&result);
    let want: Vec<PathBuf> = ["steps.png", "steps.svg", "iterations.png", "iterations.svg"]
        .iter()
        .map(|f| out.path().join(f))
        .collect();
    assert_eq!(files, want);
    let svgs = check_overlay(
        &[&r.lcct, &r.crto],
        &[],
        out.path(),
        &[STEPS_STEM, ITERATIONS_STEM],
    );
    // Both the oracle, seed 1: the methods tell them apart.
    let (steps, iterations) = (&svgs[0].1, &svgs[1].1);
    assert!(
        steps.contains("lcct oracle (privileged positions)"),
        "{steps}"
    );
    assert!(steps.contains("crto oracle (privileged positions)"));
    assert!(steps.contains("crto plot: 2 runs on button-press"));
    assert!(steps.contains("per step of the LLM phase of each run"));
    assert!(steps.contains("reachDist on button-press"));
    // Two panels a row, a legend row under them.
    assert_eq!(png_size(&want[0]), (2 * 520, 64 + 2 * 380 + 26 + 12));
    // LCCT has no iterations: only CRTO is drawn per iteration.
    assert!(iterations.contains("crto oracle (privileged positions)"));
    assert!(!iterations.contains("lcct oracle (privileged positions)"));
    assert!(iterations.contains("crto plot: 1 run on button-press"));
    assert!(iterations.contains("1 run without iterations not drawn"));
}

#[test]
fn plot_of_a_folder_of_runs_warns_about_bad_paths_and_draws_the_rest_into_plots() {
    let r = runs();
    let folder = r.lgc[0].parent().unwrap(); // seeds 1 and 2
    let missing = r.root.join("no-such-run");
    let not_a_run = tempfile::tempdir().unwrap();
    let cwd = tempfile::tempdir().unwrap();
    let result = assert_ok(
        crto()
            .current_dir(cwd.path())
            .arg("plot")
            .arg(folder)
            .arg(&missing)
            .arg(not_a_run.path())
            .arg(&r.lgc[0]) // already in the folder
            .arg(&r.killed),
    );
    let stderr = String::from_utf8_lossy(&result.stderr);
    let warnings = bad_path_warnings(&stderr, &missing, not_a_run.path());
    assert_eq!(warnings.len(), 3, "{stderr}");
    assert!(warnings[2].contains("more than once"), "{stderr}");
    // Several runs without --out: plots/ in the current directory.
    let plots = cwd.path().join("plots");
    assert_eq!(listed(&result).len(), 4, "{stderr}");
    let svgs = check_overlay(
        &[&r.lgc[0], &r.lgc[1], &r.killed],
        &[],
        &plots,
        &[STEPS_STEM, ITERATIONS_STEM],
    );
    for (_, svg) in &svgs {
        assert!(svg.contains("crto plot: 3 runs (1 of them partial) on button-press"));
        assert!(svg.contains("lgc seed=1"));
        assert!(svg.contains("lgc seed=2"));
        assert!(svg.contains("lgc seed=3 (partial)"));
    }
    // LGC has no LLM phase: its rollouts' mean, as the caption says.
    assert!(svgs[0].1.contains("for a run without one, the mean over"));
}

#[test]
fn plot_labels_runs_by_the_keys_given() {
    let r = runs();
    let out = tempfile::tempdir().unwrap();
    let keys = ["llm.model".to_owned(), "seed".to_owned()];
    assert_ok(
        crto()
            .arg("plot")
            .arg(&r.lgc[1])
            .arg(&r.lcct)
            .args(["--label", &keys[0], "--label", &keys[1], "--out"])
            .arg(out.path()),
    );
    let svgs = check_overlay(
        &[&r.lgc[1], &r.lcct],
        &keys,
        out.path(),
        &[STEPS_STEM, ITERATIONS_STEM],
    );
    // LGC has no LLM: its method stands for llm.model.
    assert!(svgs[0].1.contains("lgc seed=2"));
    assert!(svgs[0].1.contains("model=smollm2-135m-instruct seed=1"));

    let result = output(
        crto()
            .arg("plot")
            .arg(&r.lgc[1])
            .arg(&r.lcct)
            .args(["--label", "llm.no_such_key", "--out"])
            .arg(out.path()),
    );
    assert_eq!(result.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&result.stderr).contains("--label llm.no_such_key"));
}

#[test]
fn plot_and_compare_with_nothing_usable_exit_2_naming_the_paths() {
    for (command, message) in [
        ("plot", "nothing to plot"),
        ("compare", "nothing to compare"),
    ] {
        let empty = tempfile::tempdir().unwrap();
        let missing = empty.path().join("gone");
        let out = empty.path().join("out");
        let result = output(
            crto()
                .arg(command)
                .arg(empty.path())
                .arg(&missing)
                .arg("--out")
                .arg(&out),
        );
        assert_eq!(result.status.code(), Some(2), "{command}");
        let stderr = String::from_utf8_lossy(&result.stderr);
        let error = stderr
            .lines()
            .find(|l| l.starts_with("error:"))
            .unwrap_or("");
        assert!(error.contains(message), "{stderr}");
        assert!(error.contains(&missing.display().to_string()), "{stderr}");
        assert!(!out.exists(), "{command} wrote {}", out.display());
    }
}
