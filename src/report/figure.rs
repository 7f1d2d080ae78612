//! Small multiples drawn with plotters, written as PNG and SVG.
//!
//! A [`Figure`] is a title, a grid of [`Panel`]s (one quantity each) and an
//! optional legend strip with a caption under the grid. The same drawing
//! code runs on the bitmap and on the SVG backend, so the two files show the
//! same figure.
//!
//! Text needs a font. crto does not ask the system for one (no fontconfig,
//! no freetype): DejaVu Sans is compiled into the binary (`fonts/`, with its
//! licence) and registered with plotters' `ab_glyph` text backend as the
//! `sans-serif` family on first use.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::ReportError;

/// DejaVu Sans (Bitstream Vera licence, see `fonts/DejaVuSans-LICENSE.txt`).
const FONT: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// Registers the embedded font once; every later figure uses it.
fn register_font() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        // The font is compiled in: it parses, or the build ships a broken file.
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans does not parse"));
    });
}

/// Colours of the lines, in order (matplotlib's "tab10").
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colour of the `i`-th series.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// One line, with an optional shaded band around it.
#[derive(Debug, Clone)]
pub struct Series {
    pub color: RGBColor,
    /// (x, y) points, in x order.
    pub line: Vec<(f64, f64)>,
    /// (x, low, high) of the band, in x order; empty for no band.
    pub band: Vec<(f64, f64, f64)>,
    /// A dashed line (a reference value, not a measured curve).
    pub dashed: bool,
    /// A dot at each point (curves with few points, e.g. per iteration).
    pub markers: bool,
}

/// One panel: one quantity against one variable.
#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// A fixed y range (a success rate: 0 to 1); else fitted to the data.
    pub y_range: Option<(f64, f64)>,
}

/// A legend entry: a line of a colour, dashed or not, and its label.
#[derive(Debug, Clone)]
pub struct LegendEntry {
    pub label: String,
    pub color: RGBColor,
    pub dashed: bool,
}

/// A titled grid of panels with a legend strip under it.
#[derive(Debug, Clone)]
pub struct Figure {
    /// One or two lines (the second in a smaller font).
    pub title: String,
    /// Panels per row; the panels fill the rows in order.
    pub columns: usize,
    pub panels: Vec<Panel>,
    pub legend: Vec<LegendEntry>,
    /// A line under the legend (what the lines and bands mean).
    pub caption: Option<String>,
}

const PANEL_W: u32 = 520;
const PANEL_H: u32 = 380;
const TITLE_H: u32 = 64;
const LEGEND_ROW_H: u32 = 26;
/// At most this many legend entries side by side.
const LEGEND_PER_ROW: usize = 4;
/// The room a legend entry takes besides its label (its line, the gaps),
/// and a label's width per character (DejaVu Sans at 15 px, a little wide).
const LEGEND_ENTRY_PAD: u32 = 66;
const LEGEND_CHAR_W: u32 = 9;

impl Figure {
    fn rows(&self) -> usize {
        self.panels.len().div_ceil(self.columns.max(1))
    }

    /// Legend entries per row: up to four, fewer where the longest label
    /// would run into its neighbour.
    fn legend_per_row(&self) -> usize {
        let longest = self
            .legend
            .iter()
            .map(|e| e.label.chars().count() as u32)
            .max()
            .unwrap_or(0);
        let width = self.columns.max(1) as u32 * PANEL_W;
        let fits = width / (LEGEND_ENTRY_PAD + LEGEND_CHAR_W * longest).max(1);
        (fits as usize).clamp(1, LEGEND_PER_ROW)
    }

    fn legend_h(&self) -> u32 {
        let rows = self.legend.len().div_ceil(self.legend_per_row()) as u32;
        let caption = u32::from(self.caption.is_some());
        if rows + caption == 0 {
            0
        } else {
            (rows + caption) * LEGEND_ROW_H + 12
        }
    }

    /// The pixel size of the PNG (and the SVG's view box).
    pub fn size(&self) -> (u32, u32) {
        (
            self.columns.max(1) as u32 * PANEL_W,
            TITLE_H + self.rows() as u32 * PANEL_H + self.legend_h(),
        )
    }

    /// Writes `<dir>/<stem>.png` and `<dir>/<stem>.svg`; returns their paths.
    pub fn write(&self, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, ReportError> {
        register_font();
        std::fs::create_dir_all(dir).map_err(|source| ReportError::Io {
            action: "create",
            path: dir.to_path_buf(),
            source,
        })?;
        let size = self.size();
        let png = dir.join(format!("{stem}.png"));
        let svg = dir.join(format!("{stem}.svg"));
        let draw_err = |path: &Path| {
            let path = path.to_path_buf();
            move |message: String| ReportError::Draw { path, message }
        };
        {
            // Drawn into memory, then encoded with the best compression
            // (flat-coloured plots shrink about tenfold against the fast
            // default).
            let mut pixels = vec![0u8; 3 * size.0 as usize * size.1 as usize];
            {
                let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
                self.draw(&root).map_err(draw_err(&png))?;
                root.present().map_err(|e| draw_err(&png)(e.to_string()))?;
            }
            let file = std::fs::File::create(&png).map_err(|e| draw_err(&png)(e.to_string()))?;
            super::video::encode_png(std::io::BufWriter::new(file), size.0, size.1, &pixels)
                .map_err(|e| draw_err(&png)(e.to_string()))?;
        }
        {
            let root = SVGBackend::new(&svg, size).into_drawing_area();
            self.draw(&root).map_err(draw_err(&svg))?;
            root.present().map_err(|e| draw_err(&svg)(e.to_string()))?;
        }
        Ok(vec![png, svg])
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let (width, height) = self.size();
        let (title, rest) = root.split_vertically(TITLE_H);
        // The title's first line in a larger font, any further ones under it.
        for (i, line) in self.title.lines().take(2).enumerate() {
            let (size, y) = if i == 0 { (20, 10) } else { (16, 38) };
            title
                .draw(&Text::new(
                    line.to_owned(),
                    (12, y),
                    (FAMILY, size).into_font().color(&BLACK),
                ))
                .map_err(e)?;
        }
        let (grid, legend) = rest.split_vertically(height - TITLE_H - self.legend_h());
        let cells = grid.split_evenly((self.rows(), self.columns.max(1)));
        for (panel, cell) in self.panels.iter().zip(cells.iter()) {
            draw_panel(panel, cell)?;
        }
        let mut y = 8;
        let per_row = self.legend_per_row();
        for row in self.legend.chunks(per_row) {
            let slot = width as i32 / per_row as i32;
            for (i, entry) in row.iter().enumerate() {
                let x = 20 + i as i32 * slot;
                let mid = y + LEGEND_ROW_H as i32 / 2 - 2;
                let style = entry.color.stroke_width(3);
                if entry.dashed {
                    for k in 0..3 {
                        let x0 = x + k * 14;
                        legend
                            .draw(&PathElement::new(vec![(x0, mid), (x0 + 8, mid)], style))
                            .map_err(e)?;
                    }
                } else {
                    legend
                        .draw(&PathElement::new(vec![(x, mid), (x + 36, mid)], style))
                        .map_err(e)?;
                }
                legend
                    .draw(&Text::new(
                        entry.label.clone(),
                        (x + 46, y + 4),
                        (FAMILY, 15).into_font().color(&BLACK),
                    ))
                    .map_err(e)?;
            }
            y += LEGEND_ROW_H as i32;
        }
        if let Some(caption) = &self.caption {
            legend
                .draw(&Text::new(
                    caption.clone(),
                    (20, y + 4),
                    (FAMILY, 14).into_font().color(&RGBColor(80, 80, 80)),
                ))
                .map_err(e)?;
        }
        Ok(())
    }
}

/// A tick label: integers as integers, other values with three significant
/// digits and no trailing zeros.
fn tick(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return "0".to_owned();
    }
    if v.fract() == 0.0 && v.abs() < 1e9 {
        return format!("{v:.0}");
    }
    let magnitude = v.abs().log10().floor() as i32;
    let digits = (2 - magnitude).clamp(0, 8) as usize;
    let text = format!("{v:.digits$}");
    let text = if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        text
    };
    // A tick a rounding error away from zero ("-0").
    if text == "-0" { "0".to_owned() } else { text }
}

/// The x and y extent of a panel's data, padded; `None` without data.
fn extent(panel: &Panel) -> Option<((f64, f64), (f64, f64))> {
    let xs = panel
        .series
        .iter()
        .flat_map(|s| s.line.iter().map(|p| p.0).chain(s.band.iter().map(|b| b.0)));
    let ys = panel.series.iter().flat_map(|s| {
        s.line
            .iter()
            .map(|p| p.1)
            .chain(s.band.iter().flat_map(|b| [b.1, b.2]))
    });
    let range = |it: &mut dyn Iterator<Item = f64>| {
        it.filter(|v| v.is_finite())
            .fold(None, |acc: Option<(f64, f64)>, v| {
                Some(acc.map_or((v, v), |(lo, hi)| (lo.min(v), hi.max(v))))
            })
    };
    let (x0, x1) = range(&mut xs.into_iter())?;
    let (y0, y1) = match panel.y_range {
        Some(r) => r,
        None => range(&mut ys.into_iter())?,
    };
    let pad = |lo: f64, hi: f64, fixed: bool| {
        if hi - lo <= f64::EPSILON * hi.abs().max(1.0) {
            let d = (hi.abs() * 0.1).max(0.5);
            (lo - d, hi + d)
        } else if fixed {
            (lo, hi)
        } else {
            let d = (hi - lo) * 0.05;
            (lo - d, hi + d)
        }
    };
    Some((pad(x0, x1, true), pad(y0, y1, panel.y_range.is_some())))
}

fn draw_panel<DB: DrawingBackend>(
    panel: &Panel,
    area: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let Some(((x0, x1), (y0, y1))) = extent(panel) else {
        area.draw(&Text::new(
            format!("{}: no data", panel.title),
            (20, 20),
            (FAMILY, 16).into_font().color(&BLACK),
        ))
        .map_err(e)?;
        return Ok(());
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FAMILY, 17))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style((FAMILY, 13))
        // Steps and iterations are whole numbers: no ticks between them.
        .x_labels(((x1 - x0).round() as usize + 1).clamp(2, 11))
        .x_label_formatter(&|x| {
            if x.fract() == 0.0 {
                tick(*x)
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|y| tick(*y))
        .axis_desc_style((FAMILY, 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e)?;
    for s in &panel.series {
        if !s.band.is_empty() {
            let mut outline: Vec<(f64, f64)> = s.band.iter().map(|b| (b.0, b.2)).collect();
            outline.extend(s.band.iter().rev().map(|b| (b.0, b.1)));
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline,
                    s.color.mix(0.18).filled(),
                )))
                .map_err(e)?;
        }
    }
    for s in &panel.series {
        let style = s.color.stroke_width(2);
        if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(s.line.iter().copied(), 8, 6, style))
                .map_err(e)?;
        } else {
            chart
                .draw_series(LineSeries::new(s.line.iter().copied(), style))
                .map_err(e)?;
        }
        if s.markers {
            chart
                .draw_series(s.line.iter().map(|&p| Circle::new(p, 3, s.color.filled())))
                .map_err(e)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(2.0), "2");
        assert_eq!(tick(1800.0), "1800");
        assert_eq!(tick(0.045), "0.045");
        assert_eq!(tick(0.1 + 0.2), "0.3");
        assert_eq!(tick(-0.0), "0");
        assert_eq!(tick(2.5), "2.5");
        assert_eq!(tick(-2.7e-17), "0");
        assert_eq!(tick(-0.2), "-0.2");
    }

    #[test]
    fn the_size_follows_the_grid_and_the_legend() {
        let panel = Panel {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            series: Vec::new(),
            y_range: None,
        };
        let mut f = Figure {
            title: "t".into(),
            columns: 3,
            panels: vec![panel; 4],
            legend: Vec::new(),
            caption: None,
        };
        assert_eq!(f.size(), (3 * PANEL_W, TITLE_H + 2 * PANEL_H));
        f.caption = Some("c".into());
        assert_eq!(f.size().1, TITLE_H + 2 * PANEL_H + LEGEND_ROW_H + 12);
        // Four short labels share a row; long ones take a row each when
        // two would not fit side by side.
        let entry = |label: &str| LegendEntry {
            label: label.to_owned(),
            color: color(0),
            dashed: false,
        };
        f.legend = vec![entry("a"); 4];
        assert_eq!(f.size().1, TITLE_H + 2 * PANEL_H + 2 * LEGEND_ROW_H + 12);
        f.columns = 2;
        f.legend = vec![entry(&"x".repeat(60)); 2];
        assert_eq!(f.size().1, TITLE_H + 2 * PANEL_H + 3 * LEGEND_ROW_H + 12);
    }
}
