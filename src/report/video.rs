//! `crto render`: a recorded episode of a run, re-simulated exactly
//! ([`crate::runner::replay`]) and drawn by MuJoCo's own renderer
//! ([`crate::sim::render`]) into a GIF, an MP4 (with Debian's ffmpeg, found
//! at run time) or a PNG contact sheet of evenly spaced frames. Each frame
//! carries the step, reachDist, goalDist and success in its corner.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use rayon::prelude::*;

use crate::runner::RunFiles;
use crate::runner::replay::{self, Episode, Frame, Replay, ReplayError};
use crate::sim::render::{Camera, Image, RenderError, Renderer};
use crate::sim::{Model, ObjKind};

/// `crto render`'s arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderArgs {
    /// The run directory (runs/<name>/<timestamp>-s<seed>).
    pub run_dir: PathBuf,
    /// Draw a rollout of LQR row K (0 is the initial controller's batch)
    /// instead of the final controller's.
    #[arg(long, value_name = "K", conflicts_with = "llm")]
    pub iteration: Option<usize>,
    /// Which rollout of the iteration.
    #[arg(long, value_name = "R", default_value_t = 0, conflicts_with = "llm")]
    pub rollout: usize,
    /// Draw the LLM phase's episode instead.
    #[arg(long)]
    pub llm: bool,
    /// A camera the scene defines. Default: the scene's `front` camera, or
    /// a free camera that frames the hand and the goal.
    #[arg(long, value_name = "NAME")]
    pub camera: Option<String>,
    /// Image size in pixels.
    #[arg(long, value_name = "WxH", default_value = "480x360", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Frames per second of a GIF or MP4 (one frame per env step).
    #[arg(long, default_value_t = 25, value_parser = clap::value_parser!(u32).range(1..=120))]
    pub fps: u32,
    /// The file to write: .gif, .mp4, or .png for a contact sheet.
    /// Default: RUN_DIR/render/<episode>.gif.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Draw every Nth step of a GIF or MP4 (the reset and the last step are
    /// always drawn): a shorter, smaller film.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub every: u32,
    /// How many frames a PNG contact sheet shows.
    #[arg(long, value_name = "N", default_value_t = 12, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub frames: u32,
}

impl RenderArgs {
    /// The final controller's first rollout of `run_dir` as `dir/final.gif`,
    /// with the defaults.
    pub fn final_of(run_dir: &Path, dir: &Path) -> RenderArgs {
        RenderArgs {
            run_dir: run_dir.to_path_buf(),
            iteration: None,
            rollout: 0,
            llm: false,
            camera: None,
            size: (480, 360),
            fps: 25,
            out: Some(dir.join("final.gif")),
            every: 2,
            frames: 12,
        }
    }
}

fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let bad = || format!("`{text}` is not a size such as 480x360");
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    Ok((
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    ))
}

/// What stops a render.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    #[error("{}", .0)]
    Replay(#[from] ReplayError),
    #[error("{}", .0)]
    Render(#[from] RenderError),
    #[error("{} must end in .gif, .mp4 or .png", path.display())]
    Format { path: PathBuf },
    #[error(
        "writing {} needs ffmpeg, which is not on PATH; install it with `sudo apt-get install -y \
         ffmpeg`, or write a .gif or .png instead",
        path.display()
    )]
    NoFfmpeg { path: PathBuf },
    #[error("cannot write {}: {message}", path.display())]
    Write { path: PathBuf, message: String },
}

impl VideoError {
    /// 2 for what the user fixes (a flag, a missing package, an episode
    /// the run lacks), 1 for a failure of the render itself.
    pub fn exit_code(&self) -> i32 {
        match self {
            VideoError::Replay(ReplayError::Io { .. } | ReplayError::Diverged { .. })
            | VideoError::Write { .. } => 1,
            VideoError::Render(RenderError::NoContext { .. }) => 1,
            _ => 2,
        }
    }
}

/// The output format, from the file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Gif,
    Mp4,
    ContactSheet,
}

impl Format {
    pub fn of(path: &Path) -> Result<Format, VideoError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("gif") => Ok(Format::Gif),
            Some("mp4") => Ok(Format::Mp4),
            Some("png") => Ok(Format::ContactSheet),
            _ => Err(VideoError::Format {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// What a render wrote, and how long its parts took.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub path: PathBuf,
    pub label: String,
    pub frames: usize,
    pub replay_s: f64,
    pub draw_s: f64,
    pub encode_s: f64,
}

impl Rendered {
    /// "re-simulated in 0.12s, drawn in 3.63s, encoded in 2.76s".
    pub fn timings(&self) -> String {
        format!(
            "re-simulated in {:.2}s, drawn in {:.2}s, encoded in {:.2}s",
            self.replay_s, self.draw_s, self.encode_s
        )
    }
}

/// The episode `args` names.
pub fn episode(args: &RenderArgs) -> Episode {
    match (args.llm, args.iteration) {
        (true, _) => Episode::Llm,
        (false, Some(iteration)) => Episode::Iteration {
            iteration,
            rollout: args.rollout,
        },
        (false, None) => Episode::Final {
            rollout: args.rollout,
        },
    }
}

fn default_out(run_dir: &Path, episode: Episode) -> PathBuf {
    let stem = match episode {
        Episode::Llm => "llm".to_owned(),
        Episode::Final { rollout } => format!("final-r{rollout}"),
        Episode::Iteration { iteration, rollout } => format!("iter-{iteration:04}-r{rollout}"),
    };
    run_dir.join("render").join(format!("{stem}.gif"))
}

/// `crto render`.
pub fn render(args: &RenderArgs) -> Result<Rendered, VideoError> {
    let episode = episode(args);
    let path = args
        .out
        .clone()
        .unwrap_or_else(|| default_out(&args.run_dir, episode));
    let format = Format::of(&path)?;
    if format == Format::Mp4 && which("ffmpeg").is_none() {
        return Err(VideoError::NoFfmpeg { path });
    }
    let started = Instant::now();
    let replay = replay::replay(&RunFiles::new(&args.run_dir), episode)?;
    let replay_s = started.elapsed().as_secs_f64();

    let started = Instant::now();
    let camera = camera(&replay, args.camera.as_deref())?;
    let size = args.size;
    let mut renderer = Renderer::new(&replay.scene, size.0, size.1, &camera)?;
    let chosen: Vec<&Frame> = match format {
        Format::ContactSheet => evenly_spaced(&replay.frames, args.frames as usize),
        _ => every_nth(&replay.frames, args.every as usize),
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(write_err(&path))?;
    }
    // Frames are drawn as the encoder takes them: a film's memory is one
    // frame, whatever its length.
    let draw_s = std::cell::Cell::new(0.0);
    let images = chosen.iter().map(|frame| {
        let at = Instant::now();
        let (left, right) = overlay(frame);
        let image = renderer.render(&frame.state, Some((&left, &right)), Some(&replay.label));
        draw_s.set(draw_s.get() + at.elapsed().as_secs_f64());
        image
    });
    match format {
        Format::Gif => write_gif(&path, size, images, args.fps)?,
        Format::Mp4 => write_mp4(&path, size, images, args.fps)?,
        Format::ContactSheet => write_png(&path, &contact_sheet(&images.collect::<Vec<_>>()))?,
    }
    let total_s = started.elapsed().as_secs_f64();
    Ok(Rendered {
        path,
        label: replay.label,
        frames: chosen.len(),
        replay_s,
        draw_s: draw_s.get(),
        encode_s: total_s - draw_s.get(),
    })
}

/// The camera `name`, or the default for the replay's scene and start.
pub fn camera(replay: &Replay, name: Option<&str>) -> Result<Camera, VideoError> {
    let model = Model::from_xml(&replay.scene).map_err(ReplayError::from)?;
    match name {
        Some(name) => {
            model
                .require(ObjKind::Camera, name)
                .map_err(ReplayError::from)?;
            Ok(Camera::Named(name.to_owned()))
        }
        None => {
            let start = &replay.frames[0].feedback;
            Ok(Camera::default_for(&model, start.tcp, start.goal))
        }
    }
}

/// The two columns of a frame's corner text.
pub fn overlay(frame: &Frame) -> (String, String) {
    let f = &frame.feedback;
    let left = "step\nreachDist\ngoalDist\nsuccess".to_owned();
    let right = format!(
        "{}\n{:.4}\n{:.4}\n{}",
        f.step,
        f.reach_dist,
        f.goal_dist,
        if f.success { "yes" } else { "no" }
    );
    (left, right)
}

/// Every `n`th item, and the last.
fn every_nth<T>(items: &[T], n: usize) -> Vec<&T> {
    let mut chosen: Vec<&T> = items.iter().step_by(n.max(1)).collect();
    if (items.len() - 1) % n.max(1) != 0
        && let Some(last) = items.last()
    {
        chosen.push(last);
    }
    chosen
}

/// `n` frames evenly spaced from the first to the last.
fn evenly_spaced<T>(items: &[T], n: usize) -> Vec<&T> {
    if items.len() <= n {
        return items.iter().collect();
    }
    (0..n)
        .map(|i| &items[(i * (items.len() - 1) + (n - 1) / 2) / (n - 1).max(1)])
        .collect()
}

/// The images in a grid of (at most) 4 columns.
fn contact_sheet(images: &[Image]) -> Image {
    let columns = images.len().clamp(1, 4);
    let rows = images.len().div_ceil(columns);
    let (w, h) = (images[0].width as usize, images[0].height as usize);
    let gap = 4;
    let width = columns * w + (columns - 1) * gap;
    let height = rows * h + (rows - 1) * gap;
    let mut rgb = vec![255u8; 3 * width * height];
    for (i, image) in images.iter().enumerate() {
        let (x0, y0) = ((i % columns) * (w + gap), (i / columns) * (h + gap));
        for y in 0..h {
            let src = &image.rgb[3 * y * w..3 * (y + 1) * w];
            let at = 3 * ((y0 + y) * width + x0);
            rgb[at..at + 3 * w].copy_from_slice(src);
        }
    }
    Image {
        width: width as u32,
        height: height as u32,
        rgb,
    }
}

fn write_err(path: &Path) -> impl Fn(std::io::Error) -> VideoError + '_ {
    move |e| VideoError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn write_gif(
    path: &Path,
    (w, h): (u32, u32),
    images: impl Iterator<Item = Image>,
    fps: u32,
) -> Result<(), VideoError> {
    let fail = |message: String| VideoError::Write {
        path: path.to_path_buf(),
        message,
    };
    let file = std::fs::File::create(path).map_err(write_err(path))?;
    let (w, h) = (w as u16, h as u16);
    let mut encoder = gif::Encoder::new(std::io::BufWriter::new(file), w, h, &[])
        .map_err(|e| fail(e.to_string()))?;
    encoder
        .set_repeat(gif::Repeat::Infinite)
        .map_err(|e| fail(e.to_string()))?;
    // GIF delays are in hundredths of a second.
    let delay = (100.0 / f64::from(fps)).round().max(1.0) as u16;
    // Colour quantisation dominates; frames are quantised in parallel, a
    // few at a time (so memory stays a few frames).
    let chunk = 4 * rayon::current_num_threads();
    let mut images = images.peekable();
    while images.peek().is_some() {
        let batch: Vec<Image> = images.by_ref().take(chunk).collect();
        let frames: Vec<gif::Frame> = batch
            .par_iter()
            .map(|image| {
                // Speed 10: NeuQuant's quality/speed trade-off that gif recommends.
                let mut frame = gif::Frame::from_rgb_speed(w, h, &image.rgb, 10);
                frame.delay = delay;
                frame
            })
            .collect();
        for frame in &frames {
            encoder
                .write_frame(frame)
                .map_err(|e| fail(e.to_string()))?;
        }
    }
    Ok(())
}

fn write_mp4(
    path: &Path,
    (w, h): (u32, u32),
    mut images: impl Iterator<Item = Image>,
    fps: u32,
) -> Result<(), VideoError> {
    let ffmpeg = which("ffmpeg").ok_or_else(|| VideoError::NoFfmpeg {
        path: path.to_path_buf(),
    })?;
    let mut child = Command::new(ffmpeg)
        .args([
            "-y",
            "-loglevel",
            "error",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
        ])
        .args(["-s", &format!("{w}x{h}"), "-r", &fps.to_string(), "-i", "-"])
        // H.264 in yuv420p needs even sides.
        .args([
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            "-pix_fmt",
            "yuv420p",
        ])
        .arg(path)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(write_err(path))?;
    let mut stdin = child.stdin.take().expect("stdin was piped");
    let fed = images.try_for_each(|image| stdin.write_all(&image.rgb));
    drop(stdin);
    let output = child.wait_with_output().map_err(write_err(path))?;
    if !output.status.success() || fed.is_err() {
        return Err(VideoError::Write {
            path: path.to_path_buf(),
            message: format!(
                "ffmpeg failed ({}): {}",
                output.status,
                String::from_utf8_lossy(&output.stderr).trim()
            ),
        });
    }
    Ok(())
}

/// Writes an RGB image as a PNG with the encoder's best compression.
pub fn write_png(path: &Path, image: &Image) -> Result<(), VideoError> {
    let file = std::fs::File::create(path).map_err(write_err(path))?;
    encode_png(
        std::io::BufWriter::new(file),
        image.width,
        image.height,
        &image.rgb,
    )
    .map_err(|e| VideoError::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// PNG encoding of 8-bit RGB rows, with adaptive filtering and the best
/// compression (plots with flat colours shrink 5-10x against the fast
/// default).
pub fn encode_png(
    out: impl Write,
    width: u32,
    height: u32,
    rgb: &[u8],
) -> Result<(), png::EncodingError> {
    let mut encoder = png::Encoder::new(out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Best);
    encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    encoder.write_header()?.write_image_data(rgb)
}

/// The first `name` on PATH.
fn which(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join(name))
            .find(|p| p.is_file())
    })
}
