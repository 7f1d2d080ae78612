//! MuJoCo's own renderer on the shipped scenes, offscreen with EGL; the
//! exact re-simulation of a run's recorded episodes; `crto render`'s GIF,
//! contact sheet and MP4.

mod common;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crto::runner::RunFiles;
use crto::runner::replay::{Episode, Recorded, replay};

use crto::sim::render::{Camera, Image, Renderer};
use crto::sim::{Env, Model, TaskKind, expert_action};

fn scene(task: TaskKind) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(task.scene_file())
}

fn save(image: &Image, name: &str) {
    if let Ok(dir) = std::env::var("CRTO_TEST_IMAGES") {
        let file = std::fs::File::create(PathBuf::from(dir).join(name)).unwrap();
        let mut enc = png::Encoder::new(file, image.width, image.height);
        enc.set_color(png::ColorType::Rgb);
        enc.write_header()
            .unwrap()
            .write_image_data(&image.rgb)
            .unwrap();
    }
}

#[test]
fn the_tcp_is_drawn_where_it_projects_and_moves_between_steps() {
    for task in [
        TaskKind::ButtonPress,
        TaskKind::DrawerClose,
        TaskKind::WindowClose,
        TaskKind::PandaShelf,
    ] {
        let model = Arc::new(Model::from_xml(scene(task)).unwrap());
        let mut env = Env::new(model.clone(), task.spec()).unwrap();
        let start = env.reset(0);
        let camera = Camera::default_for(&model, start.tcp, start.goal);
        let mut renderer = Renderer::new(&scene(task), 320, 240, &camera).unwrap();
        let first = renderer.render(&env.data().scene_state(), None, None);
        save(&first, &format!("{}-0.png", task.name()));
        let mut f = start;
        for _ in 0..60 {
            f = env.step(expert_action(task, &f)).unwrap();
        }
        let later = renderer.render(
            &env.data().scene_state(),
            Some(("step", "60")),
            Some("caption"),
        );
        save(&later, &format!("{}-60.png", task.name()));
        assert_ne!(
            first,
            later,
            "{}: two steps give different images",
            task.name()
        );
        // Where the TCP is now, the image differs from the earlier one,
        // which showed what lies behind it (the hand has moved on).
        let (px, py) = renderer
            .project(f.tcp)
            .expect("the TCP is in front of the camera");
        assert!(
            (0.0..320.0).contains(&px) && (0.0..240.0).contains(&py),
            "{}: the TCP projects into the image, at ({px:.0}, {py:.0})",
            task.name()
        );
        let (px, py) = (px as u32, py as u32);
        // The TCP lies between the fingertips: look at the 25x25 pixels
        // around it, which hold the fingers and the hand.
        let changed = (px.saturating_sub(12)..=(px + 12).min(319))
            .flat_map(|x| (py.saturating_sub(12)..=(py + 12).min(239)).map(move |y| (x, y)))
            .filter(|&(x, y)| first.pixel(x, y) != later.pixel(x, y))
            .count();
        assert!(
            changed >= 25,
            "{}: the hand is drawn at its projected position ({changed} of 625 pixels changed)",
            task.name()
        );
    }
}

/// A short CRTO run with the oracle as its LLM (no server needed): a
/// 12-step LLM phase, then two LGC updates, with a 60-step horizon.
fn short_crto_run(out: &Path) -> PathBuf {
    common::assert_ok(
        common::crto()
            .args([
                "run",
                "workflows/button-press-crto.toml",
                "--headless",
                "--out",
            ])
            .arg(out)
            .args(["--set", "llm.provider=\"oracle\"", "--set", "llm.steps=12"])
            .args(["--set", "task.horizon=60", "--set", "lqr.iterations=2"]),
    );
    common::only_run_dir(out)
}

#[test]
fn re_simulation_gives_memory_jsonls_distances_to_the_bit() {
    let out = tempfile::tempdir().unwrap();
    let dir = short_crto_run(out.path());
    let files = RunFiles::new(&dir);
    let recorded = Recorded::of(&files).unwrap();
    assert_eq!(recorded.llm_steps, 12);
    assert_eq!(
        recorded.rows.iter().map(|r| r.0).collect::<Vec<_>>(),
        [0, 1, 2]
    );
    let episodes = [
        (Episode::Llm, 12),
        (Episode::Final { rollout: 4 }, 60),
        (
            Episode::Iteration {
                iteration: 0,
                rollout: 0,
            },
            60,
        ),
        (
            Episode::Iteration {
                iteration: 1,
                rollout: 3,
            },
            60,
        ),
    ];
    for (episode, steps) in episodes {
        let replayed = replay(&files, episode).unwrap();
        assert_eq!(
            replayed.frames.len(),
            steps + 1,
            "{episode:?}: the reset and each step"
        );
        for frame in &replayed.frames[1..] {
            let (f, r) = (&frame.feedback, frame.recorded.as_ref().unwrap());
            assert_eq!(f.step, r.t + 1);
            assert_eq!(
                f.reach_dist.to_bits(),
                r.reach_dist.to_bits(),
                "{episode:?} step {}",
                f.step
            );
            assert_eq!(
                f.goal_dist.to_bits(),
                r.goal_dist.to_bits(),
                "{episode:?} step {}",
                f.step
            );
            assert_eq!(f.success, r.success);
        }
    }
    // What the run lacks is named, with what it has.
    let err = replay(
        &files,
        Episode::Iteration {
            iteration: 7,
            rollout: 0,
        },
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("iterations 0 to 2 with 5 rollouts each"),
        "{err}"
    );
}

#[test]
fn a_scene_changed_since_the_run_is_refused_not_filmed() {
    let out = tempfile::tempdir().unwrap();
    let dir = short_crto_run(out.path());
    // Point the run's workflow at a copy of its scene with a shorter
    // timestep: the same names, different dynamics.
    let workflow = std::fs::read_to_string(dir.join("workflow.toml")).unwrap();
    let scene_line = workflow
        .lines()
        .find(|l| l.starts_with("scene = "))
        .unwrap();
    let scene = PathBuf::from(scene_line.trim_start_matches("scene = ").trim_matches('"'));
    let edited = scene.with_file_name("crto-test-edited-button-press.xml");
    let text = std::fs::read_to_string(&scene).unwrap();
    let include = "<include file=\"sawyer.xml\"/>";
    assert!(text.contains(include), "the scene includes the arm");
    let guard = Removed(edited.clone());
    std::fs::write(
        &edited,
        text.replace(
            include,
            &format!("{include}\n  <option timestep=\"0.002\"/>"),
        ),
    )
    .unwrap();
    std::fs::write(
        dir.join("workflow.toml"),
        workflow.replace(scene_line, &format!("scene = \"{}\"", edited.display())),
    )
    .unwrap();
    let err = replay(&RunFiles::new(&dir), Episode::Final { rollout: 0 }).unwrap_err();
    assert!(err.to_string().contains("diverged at step 1"), "{err}");
    drop(guard);
}

/// Removes a file when dropped (a test that fails leaves no stray scene).
struct Removed(PathBuf);
impl Drop for Removed {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

#[test]
fn crto_render_writes_a_gif_of_the_requested_frames_and_size_and_a_contact_sheet() {
    let out = tempfile::tempdir().unwrap();
    let dir = short_crto_run(out.path());
    let gif_path = out.path().join("final.gif");
    common::assert_ok(
        common::crto()
            .arg("render")
            .arg(&dir)
            .args(["--size", "96x64", "--fps", "20", "--out"])
            .arg(&gif_path),
    );
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(&gif_path).unwrap())
        .unwrap();
    assert_eq!((decoder.width(), decoder.height()), (96, 64));
    let mut frames = 0;
    let mut first = None;
    let mut differs = false;
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!(frame.delay, 5, "20 fps is 5 hundredths a frame");
        match &first {
            None => first = Some(frame.buffer.to_vec()),
            Some(f) => differs |= *f != frame.buffer.to_vec(),
        }
        frames += 1;
    }
    assert_eq!(frames, 61, "the reset and 60 steps");
    assert!(differs, "the arm moves");

    let sheet = out.path().join("llm.png");
    common::assert_ok(
        common::crto()
            .arg("render")
            .arg(&dir)
            .args(["--llm", "--size", "80x60", "--frames", "6", "--out"])
            .arg(&sheet),
    );
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&sheet).unwrap(),
    ));
    let info = decoder.read_info().unwrap().info().clone();
    // 6 frames in 4 columns: 2 rows, with 4-pixel gaps.
    assert_eq!((info.width, info.height), (4 * 80 + 3 * 4, 2 * 60 + 4));
}

#[test]
fn crto_render_writes_an_mp4_when_ffmpeg_is_present() {
    let has = |tool: &str| {
        std::process::Command::new(tool)
            .arg("-version")
            .output()
            .is_ok()
    };
    if !has("ffmpeg") || !has("ffprobe") {
        eprintln!("SKIPPED: ffmpeg or ffprobe is not installed (apt-get install -y ffmpeg)");
        return;
    }
    let out = tempfile::tempdir().unwrap();
    let dir = short_crto_run(out.path());
    let mp4 = out.path().join("final.mp4");
    common::assert_ok(
        common::crto()
            .arg("render")
            .arg(&dir)
            .args(["--size", "96x64", "--out"])
            .arg(&mp4),
    );
    let probe = common::assert_ok(
        std::process::Command::new("ffprobe")
            .args([
                "-v",
                "error",
                "-count_frames",
                "-select_streams",
                "v:0",
                "-show_entries",
                "stream=width,height,nb_read_frames",
                "-of",
                "csv=p=0",
            ])
            .arg(&mp4),
    );
    assert_eq!(String::from_utf8_lossy(&probe.stdout).trim(), "96,64,61");
}

#[test]
fn bad_render_requests_are_clear_usage_errors() {
    let out = tempfile::tempdir().unwrap();
    let dir = short_crto_run(out.path());
    for (args, says) in [
        (vec!["--out", "x.webm"], "must end in .gif, .mp4 or .png"),
        (
            vec!["--iteration", "9"],
            "records no rollout 0 in iteration 9",
        ),
        (vec!["--camera", "nope"], "has no camera named `nope`"),
        (vec!["--size", "8x8"], "out of range"),
        (vec!["--size", "big"], "is not a size"),
    ] {
        let output = common::crto()
            .arg("render")
            .arg(&dir)
            .args(&args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
}

#[test]
fn crto_plot_video_films_the_final_rollout_beside_compressed_figures() {
    let out = tempfile::tempdir().unwrap();
    let dir = short_crto_run(out.path());
    let printed = common::assert_ok(common::crto().arg("plot").arg(&dir).arg("--video"));
    let printed = String::from_utf8_lossy(&printed.stdout);
    let gif = dir.join("plots/final.gif");
    assert!(printed.contains(&gif.display().to_string()), "{printed}");
    let decoder = gif::DecodeOptions::new()
        .read_info(std::fs::File::open(&gif).unwrap())
        .unwrap();
    assert_eq!((decoder.width(), decoder.height()), (480, 360));
    // The figures are compressed for real: flat colours, a few tens of KB.
    for figure in ["steps.png", "iterations.png"] {
        let size = std::fs::metadata(dir.join("plots").join(figure))
            .unwrap()
            .len();
        assert!(size < 200_000, "{figure} is {size} bytes");
    }
    // Several runs have no one final rollout.
    let several = common::crto()
        .arg("plot")
        .arg(&dir)
        .arg(&dir)
        .arg("--video")
        .output()
        .unwrap();
    assert_eq!(several.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&several.stderr).contains("--video takes one run directory"));
}
