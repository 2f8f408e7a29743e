//! PNG figures of one or more runs of a scenario (the seed's Figures 20–23):
//! the trajectory against the reference, the lateral error, the yaw rate
//! and the steering angle against time, every controller a coloured line
//! with a legend.
//!
//! Text uses DejaVu Sans, embedded in the binary (`assets/DejaVuSans.ttf`,
//! Bitstream Vera licence in `assets/DejaVuSans-LICENSE.txt`), so plotting
//! needs no system font.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;

use crate::record::{Run, TimeSeries};
use crate::TestbedError;

/// Width × height of every figure, px.
pub const FIGURE_SIZE: (u32, u32) = (1000, 600);

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static FONT_REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();

/// Registers the embedded DejaVu Sans as plotters' `sans-serif` (once per process).
fn register_font() -> Result<(), String> {
    FONT_REGISTERED
        .get_or_init(|| {
            plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
                .map_err(|_| "the embedded DejaVu Sans font is invalid".to_string())
        })
        .clone()
}

/// A time-series quantity that can be plotted against time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// True lateral error `e_y`, m.
    LateralError,
    /// Yaw rate, rad/s.
    YawRate,
    /// Actual front steering angle of the plant, rad.
    Steering,
}

impl Quantity {
    /// Every quantity, in figure order.
    pub const ALL: [Quantity; 3] = [Self::LateralError, Self::YawRate, Self::Steering];

    /// File-name stem (`lateral_error`, `yaw_rate`, `steering`).
    pub fn stem(self) -> &'static str {
        match self {
            Self::LateralError => "lateral_error",
            Self::YawRate => "yaw_rate",
            Self::Steering => "steering",
        }
    }

    /// Y-axis label with units.
    pub fn label(self) -> &'static str {
        match self {
            Self::LateralError => "lateral error e_y (m, left +)",
            Self::YawRate => "yaw rate (rad/s, left +)",
            Self::Steering => "front steering angle (rad, left +)",
        }
    }

    /// Figure title.
    pub fn title(self) -> &'static str {
        match self {
            Self::LateralError => "Lateral error against the true centre line",
            Self::YawRate => "Yaw rate",
            Self::Steering => "Steering angle",
        }
    }

    /// The column of `ts` this quantity plots.
    pub fn column(self, ts: &TimeSeries) -> &[f64] {
        match self {
            Self::LateralError => &ts.e_y,
            Self::YawRate => &ts.yaw_rate,
            Self::Steering => &ts.steer,
        }
    }
}

/// Line colour of a controller (fixed per name so that figures agree).
pub fn controller_color(name: &str, index: usize) -> RGBColor {
    match name {
        "mpc" => RGBColor(31, 119, 180),
        "pid" => RGBColor(214, 39, 40),
        "stanley" => RGBColor(44, 160, 44),
        "pure-pursuit" => RGBColor(255, 127, 14),
        "lqr" => RGBColor(148, 103, 189),
        _ => {
            let (r, g, b) = Palette99::pick(index).to_rgba().rgb();
            RGBColor(r, g, b)
        }
    }
}

/// Closed range `(lo, hi)` of the finite values, padded by `pad_frac` of
/// the span (at least `min_pad`); `(−1, 1)` when there are none.
fn range<'a>(values: impl Iterator<Item = &'a f64>, pad_frac: f64, min_pad: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    if lo > hi {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * pad_frac).max(min_pad);
    (lo - pad, hi + pad)
}

fn plot_err(path: &Path) -> impl Fn(String) -> TestbedError + '_ {
    move |message| TestbedError::Plot {
        path: path.display().to_string(),
        message,
    }
}

fn create_parent(path: &Path) -> Result<(), TestbedError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| TestbedError::Io {
            path: dir.display().to_string(),
            source,
        })?;
    }
    Ok(())
}

/// Plots `quantity` against time (s) for every run into the PNG `path`.
///
/// Errors: [`TestbedError::Plot`] when drawing or encoding fails,
/// [`TestbedError::Io`] when the folder cannot be created,
/// [`TestbedError::InvalidConfig`] when `runs` is empty.
pub fn plot_time_series(
    path: &Path,
    runs: &[Run],
    quantity: Quantity,
    title: &str,
) -> Result<(), TestbedError> {
    if runs.is_empty() {
        return Err(TestbedError::config("nothing to plot: no runs"));
    }
    create_parent(path)?;
    let err = plot_err(path);
    register_font().map_err(&err)?;
    let (t0, t1) = range(runs.iter().flat_map(|r| r.series.t.iter()), 0.0, 1e-3);
    let (y0, y1) = range(
        runs.iter().flat_map(|r| quantity.column(&r.series).iter()),
        0.08,
        1e-3,
    );
    let root = BitMapBackend::new(path, FIGURE_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{} — {title}", quantity.title()),
            ("sans-serif", 24),
        )
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(t0..t1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("time t (s)")
        .y_desc(quantity.label())
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (i, run) in runs.iter().enumerate() {
        let color = controller_color(&run.controller, i);
        let ts = &run.series;
        let pts =
            ts.t.iter()
                .zip(quantity.column(ts))
                .filter(|(t, v)| t.is_finite() && v.is_finite())
                .map(|(t, v)| (*t, *v));
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(run.controller.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 18))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// Polyline offset by `d` (m, left positive) along the vertex normals.
fn offset_polyline(p: &[[f64; 2]], d: f64) -> Vec<(f64, f64)> {
    let n = p.len();
    (0..n)
        .map(|i| {
            let a = p[i.saturating_sub(1)];
            let b = p[(i + 1).min(n - 1)];
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = dx.hypot(dy);
            if len > 0.0 {
                (p[i][0] - d * dy / len, p[i][1] + d * dx / len)
            } else {
                (p[i][0], p[i][1])
            }
        })
        .collect()
}

/// Pieces of `line` whose points lie inside the box (consecutive runs).
fn clip(line: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur = Vec::new();
    for &(px, py) in line {
        if px >= x.0 && px <= x.1 && py >= y.0 && py <= y.1 {
            cur.push((px, py));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Plots every run's CoG path (world x, y in m) against the reference
/// centre line (dashed grey) and the lane lines (`reference ± lane_width/2`,
/// light grey) into the PNG `path`. The view is the runs' bounding box
/// padded by one lane width; axes are not to scale.
///
/// Errors as [`plot_time_series`].
pub fn plot_trajectory(path: &Path, runs: &[Run], title: &str) -> Result<(), TestbedError> {
    let Some(first) = runs.first() else {
        return Err(TestbedError::config("nothing to plot: no runs"));
    };
    create_parent(path)?;
    let err = plot_err(path);
    register_font().map_err(&err)?;
    let lw = if first.lane_width_m.is_finite() && first.lane_width_m > 0.0 {
        first.lane_width_m
    } else {
        1.0
    };
    let (x0, x1) = range(runs.iter().flat_map(|r| r.series.x.iter()), 0.02, lw);
    let (y0, y1) = range(runs.iter().flat_map(|r| r.series.y.iter()), 0.02, lw);
    let root = BitMapBackend::new(path, FIGURE_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Trajectory against the reference — {title}"),
            ("sans-serif", 24),
        )
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("world x (m)")
        .y_desc("world y (m)")
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    let reference = &first.reference;
    if reference.len() >= 2 {
        let grey = RGBColor(150, 150, 150);
        for (k, d) in [-lw / 2.0, lw / 2.0].into_iter().enumerate() {
            for (j, piece) in clip(&offset_polyline(reference, d), (x0, x1), (y0, y1))
                .into_iter()
                .enumerate()
            {
                let s = chart
                    .draw_series(LineSeries::new(
                        piece,
                        RGBColor(200, 200, 200).stroke_width(2),
                    ))
                    .map_err(|e| err(e.to_string()))?;
                if k == 0 && j == 0 {
                    s.label("lane lines").legend(|(x, y)| {
                        PathElement::new(
                            vec![(x, y), (x + 24, y)],
                            RGBColor(200, 200, 200).stroke_width(3),
                        )
                    });
                }
            }
        }
        let centre: Vec<(f64, f64)> = reference.iter().map(|p| (p[0], p[1])).collect();
        for (j, piece) in clip(&centre, (x0, x1), (y0, y1)).into_iter().enumerate() {
            let s = chart
                .draw_series(DashedLineSeries::new(piece, 10, 6, grey.stroke_width(2)))
                .map_err(|e| err(e.to_string()))?;
            if j == 0 {
                s.label("reference (centre line)").legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], grey.stroke_width(3))
                });
            }
        }
    }
    for (i, run) in runs.iter().enumerate() {
        let color = controller_color(&run.controller, i);
        let ts = &run.series;
        let pts =
            ts.x.iter()
                .zip(&ts.y)
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(|(x, y)| (*x, *y));
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(run.controller.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 18))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// Writes the four figures of `runs` (runs of one scenario and perception)
/// into `dir` as `<prefix>_trajectory.png`, `<prefix>_lateral_error.png`,
/// `<prefix>_yaw_rate.png` and `<prefix>_steering.png`, and returns their
/// paths in that order.
///
/// Errors as [`plot_time_series`].
pub fn write_figures(dir: &Path, prefix: &str, runs: &[Run]) -> Result<Vec<PathBuf>, TestbedError> {
    let title = runs
        .first()
        .map(|r| format!("{} ({}, {:.2} m/s)", r.scenario, r.perception, r.speed_mps))
        .unwrap_or_default();
    let mut out = Vec::with_capacity(4);
    let p = dir.join(format!("{prefix}_trajectory.png"));
    plot_trajectory(&p, runs, &title)?;
    out.push(p);
    for q in Quantity::ALL {
        let p = dir.join(format!("{prefix}_{}.png", q.stem()));
        plot_time_series(&p, runs, q, &title)?;
        out.push(p);
    }
    Ok(out)
}
