//! Scenarios: a road, a speed profile, a duration and an initial state.
//!
//! World frame: x east, y north (any right-handed ground frame), m; yaw
//! counter-clockwise from +x, rad. Arc length `s` along the centre line, m.
//! Lateral offsets, heading errors and curvatures are positive to the LEFT.
//!
//! # Built-in scenarios
//!
//! [`Scenario::builtin`] knows [`Scenario::BUILTIN`]; each has its own
//! builder ([`Scenario::straight`], [`Scenario::curve`],
//! [`Scenario::lane_change`], [`Scenario::double_lane_change`],
//! [`Scenario::s_curve`], [`Scenario::monosim_track`]) and comes at two
//! scales ([`Scale`]):
//!
//! | scale | car | lane width | nominal speed |
//! |---|---|---|---|
//! | [`Scale::Tenth`] | `VehicleParams::f1tenth` (0.31 m wide, min turning radius ≈ 0.74 m) | 0.8 m (`RoadStyle::f1tenth`) | 1.5 m/s |
//! | [`Scale::Full`] | `VehicleParams::ford_escort` (1.674 m wide) | 3.6 m ([`full_size_style`]) | 15 m/s |
//!
//! except `monosim-track` (the original authors' track and speed, see its
//! builder); `double-lane-change` also carries the ISO 3888-1 gate widths
//! in [`Scenario::lane_width_profile`].
//!
//! Every open built-in road has the same layout along the centre line:
//! a run-in of 2 lane widths behind the car's start (`initial.s` = 2 lane
//! widths), a straight approach (4 m at 1:10, 40 m full size; the straight
//! road is all approach), the manoeuvre starting at the world origin heading
//! +x, and a straight run-out of 15 lane widths (8 lane widths to settle plus
//! the camera's 6-lane-width view, beyond the simulator's stop 6 lane widths
//! before the end). Arcs are exact circular arcs (continuous heading, a step
//! in curvature where they meet straights), lateral shifts are cosine blends
//! `y(u) = A (1 − cos(π u / L)) / 2`. The vertex spacing of the centre
//! polyline is at most `min(lane_width / 4, R_min / 20)` (R_min the smallest
//! designed radius of curvature). The duration is the time to reach the end
//! of the road at the speed profile plus 10 % (one lap on a closed track).
//!
//! # Scenario files
//!
//! [`Scenario::load`] reads TOML (`.toml`) or JSON (`.json`) with the same
//! schema ([`ScenarioFile`]); [`Scenario::resolve`] takes a built-in name or
//! a file path. A file is one of two kinds:
//!
//! **`kind = "builtin"`** — a built-in scenario with optional overrides:
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `name` | string, required | one of [`Scenario::BUILTIN`] |
//! | `scale` | `"tenth"` \| `"full"` | default: the caller's scale (`"tenth"` for [`Scenario::from_toml_str`]) |
//! | `label` | string | the scenario's name in reports (default: `name`) |
//! | `speed` | number (m/s) or `[[s, v], ...]` table | replaces the speed profile |
//! | `duration_s` | number (s) | replaces the duration (default: recomputed when `speed` or `initial.s` change) |
//! | `initial` | table `{ s, e_y, e_psi, v }`, each optional | replaces those fields of the initial state (m, m, rad, m/s) |
//! | `appearance` | table, see below | replaces the road's appearance (default: none) |
//!
//! **`kind = "road"`** — an explicit road:
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `name` | string | default `"custom"` |
//! | `description` | string | default: generated from the geometry |
//! | `scale` | `"tenth"` \| `"full"` | which car and camera (default as above) |
//! | `waypoints` | `[[x, y], ...]`, required | coarse centre line, m; densified by a cubic spline sampled every ≤ lane_width/4 |
//! | `closed` | bool | closed track (do not repeat the first point); default false |
//! | `lane_width` | number (m) | default 0.8 (tenth) / 3.6 (full) |
//! | `marking_width` | number (m) | default 0.05 (tenth) / 0.15 (full) |
//! | `dashes` | `[on, off]` (m) | dashed edge lines; default solid |
//! | `color` | `"white"` \| `"yellow"` | edge line paint; default white |
//! | `center_line` | bool | also paint the centre line (same colour/dashes); default false |
//! | `left`, `right` | table `{ color, dashed = [on, off], width }` (m) | that line's own style; default: `color` and `dashes` at `marking_width` |
//! | `center` | the same table | a centre line of its own style (instead of `center_line`) |
//! | `appearance` | table, see below | worn paint, shadows, stop lines and crossings; default: none |
//! | `asphalt_gray`, `noise_amplitude` | integers 0–255 | ground grey and noise; default as `RoadStyle::f1tenth` |
//! | `speed` | number (m/s) or `[[s, v], ...]` | default: the scale's nominal speed |
//! | `duration_s` | number (s) | default: time to the end + 10 % (closed: one lap) |
//! | `initial` | table `{ s, e_y, e_psi, v }`, each optional | default s = 2 lane widths (0 on closed tracks), on the centre line, at the profile speed |
//!
//! **`appearance`** (`lanekit::synth::RoadAppearance`; every position in road
//! coordinates: `s` arc length along the centre line from its first point,
//! m, `d` lateral offset, m, left positive) holds four arrays of tables, each
//! optional: `[[appearance.wear]]` `{ line = "left" | "right" | "center" |
//! "all", s = [from, to], amount }` (0 intact .. 1 no paint);
//! `[[appearance.shadows]]` `{ s = [from, to], offset = [from, to], factor }`
//! (brightness multiplier in [0, 4]; `offset` default ±2 lane widths);
//! `[[appearance.stop_lines]]` `{ s, width, span = [from, to], color }`;
//! `[[appearance.crossings]]` `{ s, kind = "road" | "zebra", width, angle,
//! extent, line, stripes = [stripe, gap], gap }`. Only the camera sees them.
//!
//! Limits: [`Scenario::load`] reads only a regular file (a FIFO or a device
//! such as `/dev/zero` is an error at once) of at most
//! [`MAX_SCENARIO_FILE_BYTES`] (16 MiB); a road has at most [`MAX_VERTICES`]
//! waypoints and densifies to at most as many vertices.
//!
//! Unknown keys are rejected. Syntax and type errors give
//! [`TestbedError::Parse`], values out of range (NaN, negative speed, one
//! waypoint, a curve tighter than half the lane width) give
//! [`TestbedError::InvalidConfig`], an unknown built-in name
//! [`TestbedError::Unknown`], an unreadable file [`TestbedError::Io`].
//!
//! A complete example (a chicane for the 1:10 car):
//!
//! ```
//! use testbed::scenario::{Scale, Scenario};
//! let toml = r#"
//! kind = "road"
//! name = "chicane"
//! description = "two opposite 1 m jogs over 6 m each"
//! scale = "tenth"
//! waypoints = [[-2, 0], [2, 0], [5, 0.5], [8, 1], [11, 1], [14, 0.5], [17, 0], [30, 0]]
//! closed = false
//! lane_width = 0.8
//! marking_width = 0.05
//! dashes = [0.3, 0.3]
//! color = "yellow"
//! speed = [[0, 1.0], [10, 1.5]]
//! duration_s = 30.0
//! initial = { s = 1.6, e_y = 0.1, e_psi = 0.0, v = 1.0 }
//! "#;
//! let sc = Scenario::from_toml_str(toml).unwrap();
//! assert_eq!(sc.scale, Scale::Tenth);
//! assert!(sc.path().is_ok() && sc.road().is_ok());
//! // The same built-in as a file, faster and with a larger initial offset.
//! let lc = Scenario::from_toml_str(
//!     "kind = \"builtin\"\nname = \"lane-change\"\nspeed = 2.0\ninitial = { e_y = 0.3 }",
//! )
//! .unwrap();
//! assert_eq!((lc.speed.nominal(), lc.initial.e_y), (2.0, 0.3));
//! ```

use std::f64::consts::PI;

use lanekit::synth::{LineStyle, MarkingColor, Road, RoadAppearance, RoadStyle};
use serde::{Deserialize, Serialize};
use vehicle_models::{Path, VehicleParams};

use crate::roads::CurvatureProfile;
use crate::speed_plan::SpeedPlan;
use crate::vehicle_spec::VehicleSpec;
use crate::TestbedError;

/// Which car a scenario is built for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Scale {
    /// The 1:10 Ackermann car (`VehicleParams::f1tenth`), 0.8 m lane, the
    /// synthetic 1:10 camera.
    #[default]
    Tenth,
    /// A full-size car (`VehicleParams::ford_escort`), full-size lanes, the
    /// original authors' (monosim) camera.
    Full,
}

/// Target speed along the road.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpeedProfile {
    /// The same speed everywhere, m/s.
    Constant(f64),
    /// Piecewise-linear in arc length: `(s m, v m/s)` pairs, `s` increasing;
    /// constant beyond the ends.
    Table(Vec<(f64, f64)>),
}

impl SpeedProfile {
    /// Target speed at arc length `s` (m), m/s.
    pub fn at(&self, s: f64) -> f64 {
        match self {
            Self::Constant(v) => *v,
            Self::Table(t) => interp_table(t, s).unwrap_or(0.0),
        }
    }

    /// The nominal (largest) speed of the profile, m/s.
    pub fn nominal(&self) -> f64 {
        match self {
            Self::Constant(v) => *v,
            Self::Table(t) => t.iter().fold(0.0, |m, p| m.max(p.1)),
        }
    }
}

/// Piecewise-linear interpolation in a `(x, y)` table with increasing `x`,
/// constant beyond the ends; `None` for an empty table. Used for speed
/// tables, lane-width profiles and the departure-threshold profile.
pub fn interp_table(t: &[(f64, f64)], s: f64) -> Option<f64> {
    let first = t.first()?;
    if s <= first.0 {
        return Some(first.1);
    }
    for w in t.windows(2) {
        let ((s0, v0), (s1, v1)) = (w[0], w[1]);
        if s <= s1 {
            let f = if s1 > s0 { (s - s0) / (s1 - s0) } else { 1.0 };
            return Some(v0 + f * (v1 - v0));
        }
    }
    t.last().map(|p| p.1)
}

/// Initial state of the car relative to the centre line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InitialState {
    /// Arc length of the start point on the centre line, m.
    pub s: f64,
    /// Lateral offset of the CoG from the centre line, m (left positive).
    pub e_y: f64,
    /// Heading error, rad (car yaw minus path heading, left positive).
    pub e_psi: f64,
    /// Initial speed, m/s; `None` = the speed profile at `s`.
    pub v: Option<f64>,
}

impl Default for InitialState {
    fn default() -> Self {
        Self {
            s: 0.0,
            e_y: 0.0,
            e_psi: 0.0,
            v: None,
        }
    }
}

/// A closed-loop scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    /// Short name (`straight`, `curve`, ...).
    pub name: String,
    /// One-line description with the geometry in metres.
    pub description: String,
    /// Which car and camera the scenario is sized for.
    pub scale: Scale,
    /// Centre line of the lane, world frame, m: a dense polyline (vertex
    /// spacing at most a quarter of the lane width).
    pub centerline: Vec<[f64; 2]>,
    /// `true` for a closed track (do not repeat the first point).
    pub closed: bool,
    /// Lane width and painting (lanekit's synthetic road style).
    pub road: RoadStyle,
    /// Target speed along the road.
    pub speed: SpeedProfile,
    /// Simulated time, s (open roads also stop at the end of the road).
    pub duration_s: f64,
    /// Initial state relative to the centre line.
    pub initial: InitialState,
    /// Optional lane width along the road for departure checks: `(s m,
    /// width m)` pairs, `s` strictly increasing, piecewise-linear and constant
    /// beyond the ends (see [`Scenario::lane_width_at`]). `None`: the
    /// rendered `road.lane_width` everywhere. Only `double-lane-change` sets
    /// it (the ISO 3888-1 gate widths; its painted lane is wider).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane_width_profile: Option<Vec<(f64, f64)>>,
    /// The car: a preset name or a preset with overridden parameters
    /// ([`crate::vehicle_spec`]); `None` = the scale's preset
    /// ([`Scenario::vehicle`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<VehicleSpec>,
    /// What the road looks like along its length besides its lines (worn
    /// paint, shadows, stop lines, crossings; road coordinates, see
    /// `lanekit::synth::RoadAppearance`). Empty by default; only the camera
    /// sees it.
    #[serde(default, skip_serializing_if = "RoadAppearance::is_empty")]
    pub appearance: RoadAppearance,
}

/// Per-scale constants of the built-in roads.
struct ScaleSpec {
    /// Lane width, m.
    lane: f64,
    /// Nominal speed, m/s.
    speed: f64,
    /// Straight approach between the car's start and the manoeuvre, m.
    approach: f64,
    /// Road painting.
    style: RoadStyle,
}

fn spec(scale: Scale) -> ScaleSpec {
    match scale {
        Scale::Tenth => ScaleSpec {
            lane: 0.8,
            speed: 1.5,
            approach: 4.0,
            style: RoadStyle::f1tenth(),
        },
        Scale::Full => ScaleSpec {
            lane: 3.6,
            speed: 15.0,
            approach: 40.0,
            style: full_size_style(),
        },
    }
}

/// Run-in behind the car's start, lane widths.
const RUN_IN_LANE_WIDTHS: f64 = 2.0;
/// Straight run-out after the manoeuvre, lane widths (8 to settle + 6 of
/// camera view + 1 spare).
const RUN_OUT_LANE_WIDTHS: f64 = 15.0;
/// Margin on the time to reach the end of an open road.
const DURATION_MARGIN: f64 = 1.1;

/// Draws a centre polyline from exact primitives with a bounded vertex spacing.
struct Pen {
    pts: Vec<[f64; 2]>,
    x: f64,
    y: f64,
    heading: f64,
    /// Arc length drawn so far (polyline length), m.
    s: f64,
    ds: f64,
}

fn steps(len: f64, ds: f64) -> usize {
    ((len / ds).ceil() as usize).max(1)
}

impl Pen {
    fn new(start: [f64; 2], heading: f64, ds: f64) -> Self {
        Self {
            pts: vec![start],
            x: start[0],
            y: start[1],
            heading,
            s: 0.0,
            ds,
        }
    }

    fn push(&mut self, p: [f64; 2]) {
        if let Some(l) = self.pts.last() {
            self.s += (p[0] - l[0]).hypot(p[1] - l[1]);
        }
        self.pts.push(p);
    }

    /// A straight of `len` m along the current heading.
    fn line(&mut self, len: f64) {
        let n = steps(len, self.ds);
        let (sn, cs) = self.heading.sin_cos();
        let (x0, y0) = (self.x, self.y);
        for i in 1..=n {
            let d = len * i as f64 / n as f64;
            self.push([x0 + d * cs, y0 + d * sn]);
        }
        self.x = x0 + len * cs;
        self.y = y0 + len * sn;
    }

    /// An exact circular arc of `radius` m turning by `angle` rad (positive
    /// left).
    fn arc(&mut self, radius: f64, angle: f64) {
        let len = radius * angle.abs();
        let k = angle.signum() / radius;
        let n = steps(len, self.ds);
        let (x0, y0, h0) = (self.x, self.y, self.heading);
        let at = |sig: f64| {
            let h = h0 + k * sig;
            [x0 + (h.sin() - h0.sin()) / k, y0 - (h.cos() - h0.cos()) / k]
        };
        for i in 1..=n {
            self.push(at(len * i as f64 / n as f64));
        }
        let end = at(len);
        self.x = end[0];
        self.y = end[1];
        self.heading = h0 + angle;
    }

    /// A cosine lateral shift by `offset` m (positive left) over `len` m
    /// along the current heading: `v(u) = offset (1 − cos(π u / len)) / 2`.
    fn shift(&mut self, len: f64, offset: f64) {
        let slope = offset.abs() * PI / (2.0 * len);
        let n = steps(len * (1.0 + slope * slope).sqrt(), self.ds);
        let (sn, cs) = self.heading.sin_cos();
        let (x0, y0) = (self.x, self.y);
        let at = |u: f64| {
            let v = offset * (1.0 - (PI * u / len).cos()) / 2.0;
            [x0 + u * cs - v * sn, y0 + u * sn + v * cs]
        };
        for i in 1..=n {
            self.push(at(len * i as f64 / n as f64));
        }
        let end = at(len);
        self.x = end[0];
        self.y = end[1];
    }
}

/// Pen starting so that, after `run_in + approach` m of straight along +x,
/// it is at the origin.
fn pen_for(lw: f64, approach: f64, ds: f64) -> Pen {
    let back = RUN_IN_LANE_WIDTHS * lw + approach;
    let mut p = Pen::new([-back, 0.0], 0.0, ds);
    p.line(back);
    p
}

/// Length of a polyline, m (with the closing segment when `closed`).
fn polyline_length(pts: &[[f64; 2]], closed: bool) -> f64 {
    let d = |a: &[f64; 2], b: &[f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
    let mut l: f64 = pts.windows(2).map(|w| d(&w[0], &w[1])).sum();
    if closed && pts.len() > 2 {
        if let (Some(a), Some(b)) = (pts.first(), pts.last()) {
            l += d(a, b);
        }
    }
    l
}

/// Time to drive from `s0` to `s1` (m) at `speed` (trapezoid on 1000
/// intervals of `1/v`), s; `None` where a speed is not finite and positive.
/// With `lap` (closed tracks) the profile is read at `s` wrapped into
/// `[0, lap)`, as the simulator reads it.
fn travel_time(speed: &SpeedProfile, s0: f64, s1: f64, lap: Option<f64>) -> Option<f64> {
    let n = 1000;
    let h = (s1 - s0) / n as f64;
    let mut t = 0.0;
    for i in 0..=n {
        let s = s0 + h * i as f64;
        let v = speed.at(lap.map_or(s, |l| s.rem_euclid(l)));
        if !(v.is_finite() && v > 0.0) {
            return None;
        }
        let w = if i == 0 || i == n { 0.5 } else { 1.0 };
        t += w * h / v;
    }
    Some(t.abs())
}

/// The default duration of a road: one lap (closed) or the time from
/// `initial_s` to the end plus 10 % (open), s; 1 s if the speeds are bad
/// (validation then reports them).
fn default_duration(length: f64, closed: bool, initial_s: f64, speed: &SpeedProfile) -> f64 {
    let t = if closed {
        travel_time(speed, initial_s, initial_s + length, Some(length))
    } else {
        travel_time(speed, initial_s, length, None).map(|t| t * DURATION_MARGIN)
    };
    match t {
        Some(t) if t.is_finite() && t > 0.0 => t,
        _ => 1.0,
    }
}

/// `x` rounded to 1 µm, for descriptions (no `0.35000000000000003`).
fn num(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// Signed radius of curvature of the circle through three points (m;
/// infinite for collinear points).
fn three_point_radius(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let d = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
    let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if cross == 0.0 {
        return f64::INFINITY;
    }
    d(a, b) * d(b, c) * d(a, c) / (2.0 * cross)
}

/// The monosim track's centre radius `r(t)` (m, before scaling) and `dr/dt`.
fn monosim_r(t: f64) -> (f64, f64) {
    let r = 50.0 + 10.0 * (2.0 * t).sin() + 4.0 * (3.0 * t).sin() + 6.0 * (5.0 * t).cos();
    let dr = 20.0 * (2.0 * t).cos() + 12.0 * (3.0 * t).cos() - 30.0 * (5.0 * t).sin();
    (r, dr)
}

/// The monosim centre line point at parameter `t`, scaled by `f`, m.
fn monosim_point(t: f64, f: f64) -> [f64; 2] {
    let (r, _) = monosim_r(t);
    [f * r * t.cos(), -f * r * t.sin()]
}

/// Smallest radius of curvature of the unscaled monosim centre line, m
/// (4.92 m, see /work/shared/data/monosim/README.md).
const MONOSIM_MIN_RADIUS: f64 = 4.92;
/// The authors' speed on the full-size track, m/s.
const MONOSIM_SPEED: f64 = 2.5;

impl Scenario {
    /// Names of the built-in scenarios, for [`Scenario::builtin`].
    pub const BUILTIN: [&str; 6] = [
        "straight",
        "curve",
        "lane-change",
        "double-lane-change",
        "s-curve",
        "monosim-track",
    ];

    /// The reference path along the centre line.
    pub fn path(&self) -> Result<Path, TestbedError> {
        Ok(Path::from_waypoints(&self.centerline, self.closed)?)
    }

    /// The synthetic road the camera renders.
    pub fn road(&self) -> Result<Road, TestbedError> {
        let mut pts = self.centerline.clone();
        if self.closed {
            if let Some(&p0) = pts.first() {
                pts.push(p0);
            }
        }
        Ok(Road::from_path(&pts, &self.road)?.with_appearance(self.appearance.clone())?)
    }

    /// The plant parameters of the scenario's car: [`Scenario::vehicle`]'s
    /// spec when given and valid, else the scale's preset
    /// (`VehicleParams::f1tenth` at 1:10, `VehicleParams::ford_escort` full
    /// size). [`Scenario::validate`] rejects an invalid spec.
    pub fn vehicle(&self) -> VehicleParams {
        if let Some(p) = self.vehicle.as_ref().and_then(|v| v.params().ok()) {
            return p;
        }
        match self.scale {
            Scale::Tenth => VehicleParams::f1tenth(),
            Scale::Full => VehicleParams::ford_escort(),
        }
    }

    /// Length of the centre polyline, m (one lap, closing segment included,
    /// on a closed track).
    pub fn centerline_length(&self) -> f64 {
        polyline_length(&self.centerline, self.closed)
    }

    /// Lane width at arc length `s` (m) for departure checks, m: the
    /// [`Scenario::lane_width_profile`] interpolated piecewise-linearly
    /// (constant beyond its ends), else `road.lane_width`.
    pub fn lane_width_at(&self, s: f64) -> f64 {
        self.lane_width_profile
            .as_deref()
            .and_then(|t| interp_table(t, s))
            .unwrap_or(self.road.lane_width)
    }

    /// This scenario with its speed profile replaced by `plan` on its own
    /// reference path and car ([`SpeedPlan::plan`]), and the duration
    /// recomputed for the new profile (to the end + 10 %, one lap closed).
    /// Errors: [`TestbedError::InvalidConfig`] for an invalid plan.
    pub fn with_speed_plan(&self, plan: &SpeedPlan) -> Result<Scenario, TestbedError> {
        let mut sc = self.clone();
        sc.speed = plan.plan(&self.path()?, &self.vehicle())?;
        sc.duration_s =
            default_duration(sc.centerline_length(), sc.closed, sc.initial.s, &sc.speed);
        sc.validate()?;
        Ok(sc)
    }

    /// Checks the geometry, speeds, duration and initial state: at least
    /// two finite centre points (three on a closed track), no radius of
    /// curvature (circle through three consecutive vertices) below half the
    /// lane width (the inner line would fold), finite positive speeds and
    /// duration, a finite initial state on the road (`0 ≤ s ≤ length` on open
    /// roads), a valid lane width profile and road style.
    pub fn validate(&self) -> Result<(), TestbedError> {
        let name = &self.name;
        if let Some(v) = &self.vehicle {
            v.params()
                .map_err(|e| TestbedError::config(format!("scenario {name}: {e}")))?;
        }
        self.appearance
            .validate(&self.road)
            .map_err(|e| TestbedError::config(format!("scenario {name}: {e}")))?;
        let need = if self.closed { 3 } else { 2 };
        if self.centerline.len() < need {
            return Err(TestbedError::config(format!(
                "scenario {name}: centre line needs at least {need} points, got {}",
                self.centerline.len()
            )));
        }
        if let Some(i) = self
            .centerline
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(TestbedError::config(format!(
                "scenario {name}: centre line point {i} is not finite: {:?}",
                self.centerline[i]
            )));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(TestbedError::config(format!(
                "scenario {name}: duration_s must be finite and > 0, got {}",
                self.duration_s
            )));
        }
        match &self.speed {
            SpeedProfile::Constant(v) => {
                if !(v.is_finite() && *v > 0.0) {
                    return Err(TestbedError::config(format!(
                        "scenario {name}: speed must be finite and > 0 m/s, got {v}"
                    )));
                }
            }
            SpeedProfile::Table(t) => {
                if t.is_empty() {
                    return Err(TestbedError::config(format!(
                        "scenario {name}: speed table is empty"
                    )));
                }
                if let Some((s, v)) = t
                    .iter()
                    .find(|(s, v)| !(s.is_finite() && v.is_finite() && *v > 0.0))
                {
                    return Err(TestbedError::config(format!(
                        "scenario {name}: speed table entry (s = {s}, v = {v}) must be finite with v > 0 m/s"
                    )));
                }
                if !t.windows(2).all(|w| w[1].0 > w[0].0) {
                    return Err(TestbedError::config(format!(
                        "scenario {name}: speed table s values must be strictly increasing"
                    )));
                }
            }
        }
        let i = &self.initial;
        if !(i.s.is_finite() && i.e_y.is_finite() && i.e_psi.is_finite())
            || i.v.is_some_and(|v| !v.is_finite() || v < 0.0)
        {
            return Err(TestbedError::config(format!(
                "scenario {name}: initial state must be finite (speed ≥ 0), got {i:?}"
            )));
        }
        let len = self.centerline_length();
        if !self.closed && !(0.0..=len).contains(&i.s) {
            return Err(TestbedError::config(format!(
                "scenario {name}: initial.s = {} m is outside the road [0, {len:.3}] m",
                i.s
            )));
        }
        self.road.validate()?;
        if let Some(t) = &self.lane_width_profile {
            let bad = t.is_empty()
                || t.iter()
                    .any(|(s, w)| !(s.is_finite() && w.is_finite() && *w > 0.0))
                || !t.windows(2).all(|w| w[1].0 > w[0].0);
            if bad {
                return Err(TestbedError::config(format!(
                    "scenario {name}: lane_width_profile must be non-empty (s, width > 0) pairs with s strictly increasing"
                )));
            }
        }
        let half = 0.5 * self.road.lane_width;
        let n = self.centerline.len();
        let triples = if self.closed { n } else { n.saturating_sub(2) };
        for k in 0..triples {
            let (a, b, c) = if self.closed {
                (
                    self.centerline[(k + n - 1) % n],
                    self.centerline[k],
                    self.centerline[(k + 1) % n],
                )
            } else {
                (
                    self.centerline[k],
                    self.centerline[k + 1],
                    self.centerline[k + 2],
                )
            };
            let r = three_point_radius(a, b, c).abs();
            if r <= half {
                return Err(TestbedError::config(format!(
                    "scenario {name}: radius of curvature {r:.3} m near {b:?} is not above half the lane width ({half} m): the inner line would fold"
                )));
            }
        }
        Ok(())
    }

    /// The built-in scenario `name` (one of [`Scenario::BUILTIN`]; case and
    /// `_`/`-` are not significant) at `scale`.
    /// Errors: [`TestbedError::Unknown`] for other names.
    pub fn builtin(name: &str, scale: Scale) -> Result<Scenario, TestbedError> {
        let key = name.trim().to_ascii_lowercase().replace('_', "-");
        Ok(match key.as_str() {
            "straight" => Self::straight(scale),
            "curve" => Self::curve(scale),
            "lane-change" => Self::lane_change(scale),
            "double-lane-change" => Self::double_lane_change(scale),
            "s-curve" => Self::s_curve(scale),
            "monosim-track" => Self::monosim_track(scale),
            _ => {
                return Err(TestbedError::Unknown {
                    what: "scenario",
                    name: name.to_string(),
                    known: Self::BUILTIN.join(", "),
                })
            }
        })
    }

    /// Assembles an open built-in road from a drawn polyline.
    fn open_road(
        name: &str,
        description: String,
        scale: Scale,
        pen: Pen,
        style: RoadStyle,
        speed: f64,
        initial: InitialState,
    ) -> Self {
        let speed = SpeedProfile::Constant(speed);
        let duration_s = default_duration(pen.s, false, initial.s, &speed);
        Self {
            name: name.into(),
            description,
            scale,
            centerline: pen.pts,
            closed: false,
            road: style,
            speed,
            duration_s,
            initial,
            lane_width_profile: None,
            vehicle: None,
            appearance: RoadAppearance::default(),
        }
    }

    /// The single-lane straight road of the seed at the given scale: 30 m
    /// (1:10) / 300 m (full) from the car's start at the origin heading +x,
    /// plus a run-in of 2 lane widths behind it; the car starts 0.2 lane
    /// widths left of the centre line, heading along it. At 1.5 m/s the 1:10
    /// run lasts ≈ 16.8 s (the simulator stops 6 lane widths before the end);
    /// the duration is the time to the end + 10 % (22 s at both scales).
    pub fn straight(scale: Scale) -> Self {
        let sp = spec(scale);
        let lw = sp.lane;
        let len = match scale {
            Scale::Tenth => 30.0,
            Scale::Full => 300.0,
        };
        let pen = pen_for(lw, len, lw / 4.0);
        // The approach of `pen_for` ends at the origin; shift so the car
        // (2 lane widths in) starts at the origin.
        let pts: Vec<[f64; 2]> = pen.pts.iter().map(|p| [p[0] + len, p[1]]).collect();
        let pen = Pen { pts, ..pen };
        Self::open_road(
            "straight",
            format!(
                "single-lane straight road, {len} m ahead of the start (+{:.1} m run-in), lane {lw} m, start 0.2 lane widths ({:.2} m) left of the centre, {} m/s",
                RUN_IN_LANE_WIDTHS * lw,
                0.2 * lw,
                sp.speed
            ),
            scale,
            pen,
            sp.style,
            sp.speed,
            InitialState {
                s: RUN_IN_LANE_WIDTHS * lw,
                e_y: 0.2 * lw,
                ..InitialState::default()
            },
        )
    }

    /// Designed radius (m) and turn angle (rad) of [`Scenario::curve`].
    pub fn curve_geometry(scale: Scale) -> (f64, f64) {
        match scale {
            // 1.5²/5 = 0.45 m/s².
            Scale::Tenth => (5.0, 120f64.to_radians()),
            // 15²/60 = 3.75 m/s² = 0.38 g.
            Scale::Full => (60.0, 120f64.to_radians()),
        }
    }

    /// A constant-radius left curve: straight approach (4 m / 40 m), a
    /// 120° left arc starting at the origin heading +x with radius 5 m
    /// (1:10, arc 10.47 m, lateral acceleration 0.45 m/s² at 1.5 m/s) or
    /// 60 m (full, arc 125.7 m, 3.75 m/s² = 0.38 g at 15 m/s), then a
    /// straight run-out of 15 lane widths. Arc centre at (0, R). The car
    /// starts on the centre line.
    pub fn curve(scale: Scale) -> Self {
        let sp = spec(scale);
        let lw = sp.lane;
        let (r, ang) = Self::curve_geometry(scale);
        let mut pen = pen_for(lw, sp.approach, (lw / 4.0).min(r / 20.0));
        pen.arc(r, ang);
        pen.line(RUN_OUT_LANE_WIDTHS * lw);
        Self::open_road(
            "curve",
            format!(
                "{} m approach, {:.0}° left arc of radius {r} m ({:.2} m, centre (0, {r}) m), {:.1} m run-out; lane {lw} m, {} m/s (a_y {:.2} m/s²)",
                sp.approach,
                ang.to_degrees(),
                r * ang,
                RUN_OUT_LANE_WIDTHS * lw,
                sp.speed,
                sp.speed * sp.speed / r
            ),
            scale,
            pen,
            sp.style,
            sp.speed,
            InitialState {
                s: RUN_IN_LANE_WIDTHS * lw,
                ..InitialState::default()
            },
        )
    }

    /// Transition length (m) of [`Scenario::lane_change`].
    pub fn lane_change_length(scale: Scale) -> f64 {
        match scale {
            Scale::Tenth => 8.0,
            Scale::Full => 50.0,
        }
    }

    /// A single lane change, modelled as a single-lane road that jogs: the
    /// centre line shifts left by one lane width (0.8 m / 3.6 m) over a
    /// cosine blend of length 8 m (1:10) / 50 m (full) starting at the
    /// origin, `y(x) = w (1 − cos(π x / L)) / 2`, after a straight approach
    /// (4 m / 40 m) and before a run-out of 15 lane widths. Peak curvature
    /// `w π² / (2 L²)` (0.062 / 0.0071 1/m, lateral acceleration 0.14 /
    /// 1.6 m/s² at 1.5 / 15 m/s). The car starts on the centre line.
    pub fn lane_change(scale: Scale) -> Self {
        let sp = spec(scale);
        let lw = sp.lane;
        let l = Self::lane_change_length(scale);
        let kmax = lw * PI * PI / (2.0 * l * l);
        let mut pen = pen_for(lw, sp.approach, (lw / 4.0).min(1.0 / (20.0 * kmax)));
        pen.shift(l, lw);
        pen.line(RUN_OUT_LANE_WIDTHS * lw);
        Self::open_road(
            "lane-change",
            format!(
                "single-lane road that jogs {lw} m (one lane width) left over a {l} m cosine blend from x = 0, after a {} m approach, {:.1} m run-out; {} m/s (peak a_y {:.2} m/s²)",
                sp.approach,
                RUN_OUT_LANE_WIDTHS * lw,
                sp.speed,
                sp.speed * sp.speed * kmax
            ),
            scale,
            pen,
            sp.style,
            sp.speed,
            InitialState {
                s: RUN_IN_LANE_WIDTHS * lw,
                ..InitialState::default()
            },
        )
    }

    /// The ISO 3888-1 double lane change sized for the scale's car (see
    /// [`DlcGeometry`]).
    pub fn dlc_geometry(scale: Scale) -> DlcGeometry {
        let k = match scale {
            Scale::Tenth => 0.1,
            Scale::Full => 1.0,
        };
        let w = match scale {
            Scale::Tenth => VehicleParams::f1tenth().width,
            Scale::Full => VehicleParams::ford_escort().width,
        };
        DlcGeometry {
            scale_factor: k,
            vehicle_width: w,
            section_lengths: [15.0 * k, 30.0 * k, 25.0 * k, 25.0 * k, 15.0 * k, 15.0 * k],
            offset: 3.5 * k,
            width_1: 1.1 * w + 0.25 * k,
            width_3: w + 1.0 * k,
            width_5: 1.3 * w + 0.25 * k,
        }
    }

    /// ISO 3888-1 double lane change (closed-loop severe lane change) for
    /// the scale's car, width `w` (0.31 m at 1:10, 1.674 m full size).
    ///
    /// Sections along +x from the origin: 1 (15 m, gate width 1.1 w + 0.25),
    /// 2 (30 m, transition), 3 (25 m, width w + 1.0, offset 3.5 m to the
    /// left), 4 (25 m, transition back), 5 and 6 (15 m each, width
    /// 1.3 w + 0.25). At 1:10 every length, the offset and the constants
    /// 0.25 / 1.0 are multiplied by 0.1 (1.5/3/2.5/2.5/1.5/1.5 m, offset
    /// 0.35 m, widths 0.366/0.41/0.428 m); full size: widths 2.091/2.674/
    /// 2.426 m. The 3.5 m offset is applied between the gates' centre lines.
    /// The reference is the centre line through the gates, straight in
    /// sections 1, 3, 5, 6 and a cosine blend in 2 and 4 (peak curvature
    /// 0.276 / 0.0276 1/m in section 4: 0.62 m/s² at 1.5 m/s, 6.2 m/s² =
    /// 0.63 g at 15 m/s — severe, as the test intends). A straight approach
    /// (4 m / 40 m) precedes section 1 and a run-out of 15 lane widths
    /// (12 m / 54 m) follows section 6.
    ///
    /// The painted lane (`road`) is the scale's nominal lane, 0.8 m / 3.6 m,
    /// whose centre line follows the gates; the gate widths are in
    /// [`Scenario::lane_width_profile`] (use [`Scenario::lane_width_at`] for
    /// departure checks): section 1's width up to its end, linear blends
    /// across the transitions, section 3's width in section 3 and section
    /// 5's width from section 5 on. The narrowest gate (0.366 m at 1:10) is
    /// not painted because the camera pipelines only accept lanes of
    /// 0.5–1.2 m (1:10 preset): painted at 0.366 m the 1:10 camera loses the
    /// lane and the car settles 0.22 m off the centre line.
    pub fn double_lane_change(scale: Scale) -> Self {
        let sp = spec(scale);
        let g = Self::dlc_geometry(scale);
        // Rendered lane: the scale's nominal lane (see the doc comment).
        let lw = sp.lane;
        let [l1, l2, l3, l4, l5, l6] = g.section_lengths.map(num);
        let kmax = g.offset * PI * PI / (2.0 * l4.min(l2).powi(2));
        let mut pen = pen_for(lw, sp.approach, (lw / 4.0).min(1.0 / (20.0 * kmax)));
        let s1 = pen.s;
        pen.line(l1);
        let e1 = pen.s;
        pen.shift(l2, g.offset);
        let e2 = pen.s;
        pen.line(l3);
        let e3 = pen.s;
        pen.shift(l4, -g.offset);
        let e4 = pen.s;
        pen.line(l5 + l6);
        let run_out = RUN_OUT_LANE_WIDTHS * lw;
        pen.line(run_out);
        // Section ends in the arc length of the spline path the simulator
        // uses (the polyline's lengths differ by ~1e-4 m).
        let [x1, x2, x3, x4] = [l1, l1 + l2, l1 + l2 + l3, l1 + l2 + l3 + l4];
        let ends = [
            (x1, 0.0, e1),
            (x2, g.offset, e2),
            (x3, g.offset, e3),
            (x4, 0.0, e4),
        ];
        let spline = Path::from_waypoints(&pen.pts, false).ok();
        let [e1, e2, e3, e4] = ends.map(|(x, y, s_poly)| {
            spline
                .as_ref()
                .and_then(|p| p.project(x, y, 0.0, Some(s_poly)).ok())
                .map_or(s_poly, |f| f.s)
        });
        let profile = vec![
            (0.0, g.width_1),
            (e1, g.width_1),
            (e2, g.width_3),
            (e3, g.width_3),
            (e4, g.width_5),
            (pen.s, g.width_5),
        ];
        let style = RoadStyle {
            lane_width: lw,
            ..sp.style
        };
        let mut sc = Self::open_road(
            "double-lane-change",
            format!(
                "ISO 3888-1 double lane change for a {w} m wide car: sections {l1}/{l2}/{l3}/{l4}/{l5}/{l6} m from x = 0 (section 1 starts at s = {s1:.2} m), offset {o} m left in section 3, gate widths {a:.3}/{b:.3}/{c:.3} m (lane_width_profile; rendered lane {lw} m), {ap} m approach, {ro:.1} m run-out, {v} m/s (peak a_y {ay:.2} m/s² in section 4)",
                w = g.vehicle_width,
                o = num(g.offset),
                ay = sp.speed * sp.speed * kmax,
                a = g.width_1,
                b = g.width_3,
                c = g.width_5,
                ap = sp.approach,
                ro = run_out,
                v = sp.speed
            ),
            scale,
            pen,
            style,
            sp.speed,
            InitialState {
                s: RUN_IN_LANE_WIDTHS * lw,
                ..InitialState::default()
            },
        );
        sc.lane_width_profile = Some(profile);
        sc
    }

    /// Radius (m) of each arc of [`Scenario::s_curve`].
    pub fn s_curve_radius(scale: Scale) -> f64 {
        match scale {
            Scale::Tenth => 4.0,
            Scale::Full => 80.0,
        }
    }

    /// An S-curve: straight approach (4 m / 40 m), a 90° left arc from the
    /// origin heading +x, then, tangentially, a 90° right arc of the same
    /// radius (4 m at 1:10: arcs 6.28 m, 0.56 m/s² at 1.5 m/s; 80 m full
    /// size: arcs 125.7 m, 2.8 m/s² at 15 m/s), then a run-out of 15 lane
    /// widths heading +x again, 2R to the left of the approach. The car
    /// starts on the centre line.
    pub fn s_curve(scale: Scale) -> Self {
        let sp = spec(scale);
        let lw = sp.lane;
        let r = Self::s_curve_radius(scale);
        let mut pen = pen_for(lw, sp.approach, (lw / 4.0).min(r / 20.0));
        pen.arc(r, PI / 2.0);
        pen.arc(r, -PI / 2.0);
        pen.line(RUN_OUT_LANE_WIDTHS * lw);
        Self::open_road(
            "s-curve",
            format!(
                "{} m approach, 90° left arc then 90° right arc, both radius {r} m ({:.2} m each, from the origin to ({}, {}) m), {:.1} m run-out; lane {lw} m, {} m/s (a_y {:.2} m/s²)",
                sp.approach,
                r * PI / 2.0,
                2.0 * r,
                2.0 * r,
                RUN_OUT_LANE_WIDTHS * lw,
                sp.speed,
                sp.speed * sp.speed / r
            ),
            scale,
            pen,
            sp.style,
            sp.speed,
            InitialState {
                s: RUN_IN_LANE_WIDTHS * lw,
                ..InitialState::default()
            },
        )
    }

    /// The original authors' closed track (monosim): centre line
    /// `x = r cos t, y = −r sin t`, `r(t) = 50 + 10 sin 2t + 4 sin 3t +
    /// 6 cos 5t` m, `t ∈ [0, 2π)`, driven clockwise with increasing `t`
    /// (lap 356.6 m, r ∈ [30.7, 62.0] m, minimum radius of curvature
    /// 4.92 m). The polyline starts at `t = 0` and is sampled uniformly in
    /// arc length (spacing ≤ min(lane/4, R_min/20)). The car starts at the
    /// authors' pose (0, −46) m (t = π/2), yaw 135°, i.e. on the centre line
    /// with `e_psi` = 135° − path heading (132.6°) ≈ +0.042 rad; the
    /// duration is one lap.
    ///
    /// - [`Scale::Full`]: the authors' geometry, their painting
    ///   (`RoadStyle::monosim`: lines at ±0.5 m, 0.113 m wide, black
    ///   ground) and speed 2.5 m/s (lap ≈ 142.6 s). The car is the
    ///   full-size preset `VehicleParams::ford_escort` (1.674 m wide, in a
    ///   1 m lane — the authors' own car was 2.0 m track in it too), not
    ///   their 1.3 m-wheelbase car.
    /// - [`Scale::Tenth`]: **the geometry ×0.1** (lap 35.66 m, minimum
    ///   radius of curvature **0.49 m, below the 1:10 car's minimum turning
    ///   radius ≈ 0.74 m** — the tightest bends cannot be followed exactly
    ///   and a lateral error there is expected), the 1:10 lane of 0.8 m
    ///   (`RoadStyle::f1tenth`; scaling the 1 m lane would give 0.1 m,
    ///   narrower than the car), speed 0.8 m/s (2.5 m/s Froude-scaled,
    ///   2.5 √0.1 ≈ 0.79), lap ≈ 44.6 s. Use
    ///   [`Scenario::monosim_track_scaled`] (e.g. 0.2 = 1:5, minimum radius
    ///   0.98 m) for a scale the 1:10 car can drive.
    pub fn monosim_track(scale: Scale) -> Self {
        match scale {
            Scale::Full => {
                let mut sc =
                    Self::monosim_build(1.0, Scale::Full, RoadStyle::monosim(), MONOSIM_SPEED);
                sc.description = format!(
                    "monosim track (original authors): r(t) = 50 + 10 sin 2t + 4 sin 3t + 6 cos 5t m, lap {:.1} m, min radius 4.92 m, lines ±0.5 m on black; ford_escort car, {MONOSIM_SPEED} m/s, start (0, -46) m yaw 135°, one lap",
                    sc.centerline_length()
                );
                sc
            }
            Scale::Tenth => Self::monosim_tenth(0.1),
        }
    }

    /// The monosim track scaled by `factor` (∈ [0.1, 1]) for the 1:10 car
    /// (`Scale::Tenth`, 0.8 m lane): lap 356.6·factor m, minimum radius of
    /// curvature 4.92·factor m (drivable by the 1:10 car, min turning radius
    /// ≈ 0.74 m, for factor ≥ 0.16), speed 2.5 √factor m/s rounded to
    /// 0.05 m/s (Froude scaling of the authors' 2.5 m/s), start at the
    /// scaled authors' pose, one lap. `monosim_track_scaled(0.1)` equals
    /// `monosim_track(Scale::Tenth)` apart from the name.
    /// Errors: [`TestbedError::InvalidConfig`] for a factor outside [0.1, 1].
    pub fn monosim_track_scaled(factor: f64) -> Result<Self, TestbedError> {
        if !(factor.is_finite() && (0.1..=1.0).contains(&factor)) {
            return Err(TestbedError::config(format!(
                "monosim_track_scaled: factor must be in [0.1, 1] (the 0.8 m lane needs a radius above 0.4 m), got {factor}"
            )));
        }
        let mut sc = Self::monosim_tenth(factor);
        sc.name = format!("monosim-track-x{factor}");
        Ok(sc)
    }

    fn monosim_tenth(f: f64) -> Self {
        let v = (MONOSIM_SPEED * f.sqrt() * 20.0).round() / 20.0;
        let mut sc = Self::monosim_build(f, Scale::Tenth, RoadStyle::f1tenth(), v);
        let rmin = MONOSIM_MIN_RADIUS * f;
        let warn = if rmin < 0.74 {
            " — BELOW the 1:10 car's min turning radius 0.74 m"
        } else {
            ""
        };
        sc.description = format!(
            "monosim track ×{f} for the 1:10 car: lap {:.2} m, min radius {rmin:.2} m{warn}, lane 0.8 m, {v} m/s, start ({}, {}) m yaw 135°, one lap",
            sc.centerline_length(),
            0.0,
            num(-46.0 * f)
        );
        sc
    }

    fn monosim_build(f: f64, scale: Scale, style: RoadStyle, v: f64) -> Self {
        // Arc-length table on a fine uniform t grid (N divisible by 4 so that
        // t = π/2, the start, is a grid point).
        const N: usize = 40_000;
        let dt = 2.0 * PI / N as f64;
        let mut cum = Vec::with_capacity(N + 1);
        cum.push(0.0);
        let mut prev = monosim_point(0.0, f);
        let mut acc = 0.0;
        for i in 1..=N {
            let p = monosim_point(dt * i as f64, f);
            acc += (p[0] - prev[0]).hypot(p[1] - prev[1]);
            cum.push(acc);
            prev = p;
        }
        let lap = acc;
        let ds = (style.lane_width / 4.0).min(MONOSIM_MIN_RADIUS * f / 20.0);
        let n = (lap / ds).ceil() as usize;
        let mut pts = Vec::with_capacity(n);
        let mut j = 0usize;
        for k in 0..n {
            let s = lap * k as f64 / n as f64;
            while j + 1 < N && cum[j + 1] < s {
                j += 1;
            }
            let seg = cum[j + 1] - cum[j];
            let a = if seg > 0.0 { (s - cum[j]) / seg } else { 0.0 };
            pts.push(monosim_point(dt * (j as f64 + a), f));
        }
        // Start: t = π/2, (0, −46 f), yaw 135°.
        let t0 = PI / 2.0;
        let (r0, dr0) = monosim_r(t0);
        let heading = (-dr0 * t0.sin() - r0 * t0.cos()).atan2(dr0 * t0.cos() - r0 * t0.sin());
        let e_psi = vehicle_models::path::wrap_angle(135f64.to_radians() - heading);
        let speed = SpeedProfile::Constant(v);
        let s0 = cum[N / 4];
        Self {
            name: "monosim-track".into(),
            description: String::new(),
            scale,
            centerline: pts,
            closed: true,
            road: style,
            duration_s: lap / v,
            speed,
            initial: InitialState {
                s: s0,
                e_y: 0.0,
                e_psi,
                v: None,
            },
            lane_width_profile: None,
            vehicle: None,
            appearance: RoadAppearance::default(),
        }
    }

    /// Parses a scenario file's TOML text (schema in the module docs);
    /// a missing `scale` means [`Scale::Tenth`].
    pub fn from_toml_str(s: &str) -> Result<Scenario, TestbedError> {
        ScenarioFile::from_toml_str(s)?.build(Scale::default())
    }

    /// Parses a scenario file's JSON text (same schema as TOML).
    pub fn from_json_str(s: &str) -> Result<Scenario, TestbedError> {
        ScenarioFile::from_json_str(s)?.build(Scale::default())
    }

    /// Loads a scenario file, TOML for `.toml` and JSON for `.json`
    /// (case-insensitive); a missing `scale` means [`Scale::Tenth`].
    /// Errors: [`TestbedError::Io`] (unreadable), [`TestbedError::Parse`],
    /// [`TestbedError::InvalidConfig`] (other extensions, bad values),
    /// [`TestbedError::Unknown`] (unknown built-in name in the file).
    pub fn load(path: &std::path::Path) -> Result<Scenario, TestbedError> {
        ScenarioFile::load(path)?.build(Scale::default())
    }

    /// A built-in name (see [`Scenario::builtin`]) at `scale`, or else a
    /// `.toml`/`.json` scenario file (an existing file or one with such an
    /// extension), whose missing `scale` defaults to `scale`.
    /// Errors: [`TestbedError::Unknown`] when it is neither, else as
    /// [`Scenario::load`].
    pub fn resolve(name_or_path: &str, scale: Scale) -> Result<Scenario, TestbedError> {
        match Self::builtin(name_or_path, scale) {
            Ok(sc) => return Ok(sc),
            Err(TestbedError::Unknown { .. }) => {}
            Err(e) => return Err(e),
        }
        let p = std::path::Path::new(name_or_path);
        let ext = p
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if p.is_file() || matches!(ext.as_deref(), Some("toml" | "json")) {
            return ScenarioFile::load(p)?.build(scale);
        }
        Err(TestbedError::Unknown {
            what: "scenario",
            name: name_or_path.to_string(),
            known: format!(
                "{}, or a .toml/.json scenario file",
                Self::BUILTIN.join(", ")
            ),
        })
    }
}

/// The ISO 3888-1 double-lane-change dimensions for one car
/// ([`Scenario::dlc_geometry`]), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DlcGeometry {
    /// Length scale applied to the standard (1 full size, 0.1 at 1:10).
    pub scale_factor: f64,
    /// Car body width `w`, m.
    pub vehicle_width: f64,
    /// Lengths of sections 1–6, m (15/30/25/25/15/15 × scale_factor).
    pub section_lengths: [f64; 6],
    /// Lateral offset of section 3's centre line to the left, m (3.5 × scale_factor).
    pub offset: f64,
    /// Gate width of section 1, m (1.1 w + 0.25 × scale_factor).
    pub width_1: f64,
    /// Gate width of section 3, m (w + 1.0 × scale_factor).
    pub width_3: f64,
    /// Gate width of sections 5 and 6, m (1.3 w + 0.25 × scale_factor).
    pub width_5: f64,
}

// ---------------------------------------------------------------------------
// File format.

/// A speed in a scenario file: a number (m/s), a table `[[s, v], ...]`
/// (m, m/s), or a speed plan `{ target = v, ... }` (curvature- and
/// friction-limited, see [`crate::speed_plan`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    untagged,
    expecting = "a speed in m/s (number), a table [[s, v], ...] of arc length (m) and speed (m/s), or a speed plan { target = v, ... } (keys: target, friction_use, lat_accel_max, accel_max, decel_max, lead_s, v_min)"
)]
pub enum SpeedSpec {
    /// Constant speed, m/s.
    Constant(f64),
    /// `[s m, v m/s]` pairs, `s` increasing.
    Table(Vec<[f64; 2]>),
    /// A speed plan on the scenario's own reference path.
    Plan(SpeedPlan),
}

impl SpeedSpec {
    /// The scenario speed profile on the road `path` for the car `vehicle`
    /// (only a plan needs them).
    /// Errors: [`TestbedError::InvalidConfig`] for an invalid plan.
    pub fn profile_on(
        &self,
        path: &Path,
        vehicle: &VehicleParams,
    ) -> Result<SpeedProfile, TestbedError> {
        Ok(match self {
            Self::Constant(v) => SpeedProfile::Constant(*v),
            Self::Table(t) => SpeedProfile::Table(t.iter().map(|p| (p[0], p[1])).collect()),
            Self::Plan(p) => p.plan(path, vehicle)?,
        })
    }
}

/// Initial-state fields in a scenario file; each replaces the default.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Arc length of the start, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub s: Option<f64>,
    /// Lateral offset from the centre line, m, left positive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub e_y: Option<f64>,
    /// Heading error, rad, left positive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub e_psi: Option<f64>,
    /// Initial speed, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v: Option<f64>,
}

impl InitialSpec {
    fn apply(&self, i: &mut InitialState) {
        if let Some(s) = self.s {
            i.s = s;
        }
        if let Some(e) = self.e_y {
            i.e_y = e;
        }
        if let Some(e) = self.e_psi {
            i.e_psi = e;
        }
        if let Some(v) = self.v {
            i.v = Some(v);
        }
    }
}

/// A built-in scenario with overrides (`kind = "builtin"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuiltinSpec {
    /// One of [`Scenario::BUILTIN`].
    pub name: String,
    /// Scale; `None` = the caller's default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<Scale>,
    /// Name of the scenario in reports; `None` = `name`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// Replaces the speed profile.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<SpeedSpec>,
    /// Replaces the duration, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Replaces fields of the initial state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<InitialSpec>,
    /// The car ([`crate::vehicle_spec`]): a preset name or a preset with
    /// overridden parameters; `None` = the scale's preset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<VehicleSpec>,
    /// Replaces the road's appearance (worn paint, shadows, stop lines,
    /// crossings; see [`Scenario::appearance`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub appearance: Option<RoadAppearance>,
}

impl BuiltinSpec {
    /// The scenario (validated).
    pub fn build(&self, default_scale: Scale) -> Result<Scenario, TestbedError> {
        let mut sc = Scenario::builtin(&self.name, self.scale.unwrap_or(default_scale))?;
        if let Some(l) = &self.label {
            sc.name = l.clone();
        }
        let mut recompute = false;
        if let Some(sp) = &self.speed {
            sc.speed = sp.profile_on(&sc.path()?, &sc.vehicle())?;
            recompute = true;
        }
        if let Some(i) = &self.initial {
            recompute |= i.s.is_some();
            i.apply(&mut sc.initial);
        }
        if recompute {
            sc.duration_s =
                default_duration(sc.centerline_length(), sc.closed, sc.initial.s, &sc.speed);
        }
        if let Some(d) = self.duration_s {
            sc.duration_s = d;
        }
        sc.vehicle = self.vehicle.clone();
        if let Some(a) = &self.appearance {
            sc.appearance = a.clone();
        }
        sc.validate()?;
        Ok(sc)
    }
}

/// Paint colour in a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Paint {
    /// White.
    #[default]
    White,
    /// Yellow.
    Yellow,
}

impl From<Paint> for MarkingColor {
    fn from(p: Paint) -> Self {
        match p {
            Paint::White => MarkingColor::White,
            Paint::Yellow => MarkingColor::Yellow,
        }
    }
}

/// An explicit road (`kind = "road"`); see the module docs for defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadSpec {
    /// Scenario name (default `custom`).
    #[serde(default = "default_road_name")]
    pub name: String,
    /// Description; `None` = generated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Scale; `None` = the caller's default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<Scale>,
    /// Coarse centre line `[x, y]`, m, world frame (give this or
    /// `curvature`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub waypoints: Vec<[f64; 2]>,
    /// The centre line by its curvature: `[s, κ]` knots (m, 1/m, left
    /// positive), κ linear between knots (straights, arcs and clothoids,
    /// see [`crate::roads::CurvatureProfile`]); instead of `waypoints`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub curvature: Option<Vec<[f64; 2]>>,
    /// Start pose `[x, y, heading]` (m, m, rad) of a `curvature` road;
    /// default `[0, 0, 0]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<[f64; 3]>,
    /// Closed track (first point not repeated).
    #[serde(default)]
    pub closed: bool,
    /// Lane width (between line centres), m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane_width: Option<f64>,
    /// Line width, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub marking_width: Option<f64>,
    /// Dashed edge lines `[on, off]`, m; `None` = solid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dashes: Option<[f64; 2]>,
    /// Edge line colour.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color: Option<Paint>,
    /// Also paint the centre line.
    #[serde(default)]
    pub center_line: bool,
    /// The left line's own style (`{ color, dashed = [on, off], width }`,
    /// m); `None`: as `color` and `dashes`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left: Option<LineStyle>,
    /// The right line's own style; `None`: as `color` and `dashes`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right: Option<LineStyle>,
    /// A centre line of its own style (instead of `center_line`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<LineStyle>,
    /// Worn paint, shadows, stop lines and crossings along the road.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub appearance: Option<RoadAppearance>,
    /// Asphalt grey level.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub asphalt_gray: Option<u8>,
    /// Asphalt noise amplitude, grey levels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_amplitude: Option<u8>,
    /// Speed; `None` = the scale's nominal speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<SpeedSpec>,
    /// Duration, s; `None` = to the end + 10 % (one lap closed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Initial state fields.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<InitialSpec>,
    /// The car ([`crate::vehicle_spec`]): a preset name or a preset with
    /// overridden parameters; `None` = the scale's preset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<VehicleSpec>,
}

fn default_road_name() -> String {
    "custom".into()
}

/// Most waypoints of a file road, and most vertices it may densify to.
pub const MAX_VERTICES: usize = 500_000;

impl Default for RoadSpec {
    /// No geometry (set `waypoints` or `curvature`), name `custom`, every
    /// other key at its default.
    fn default() -> Self {
        Self {
            name: default_road_name(),
            description: None,
            scale: None,
            waypoints: Vec::new(),
            curvature: None,
            start: None,
            closed: false,
            lane_width: None,
            marking_width: None,
            dashes: None,
            color: None,
            center_line: false,
            left: None,
            right: None,
            center: None,
            appearance: None,
            asphalt_gray: None,
            noise_amplitude: None,
            speed: None,
            duration_s: None,
            initial: None,
            vehicle: None,
        }
    }
}

/// A densified centre line: vertices, length (m), largest |κ| (1/m) and a
/// phrase for the description.
struct Centerline {
    points: Vec<[f64; 2]>,
    length: f64,
    kmax: f64,
    source: String,
}

impl RoadSpec {
    /// The scenario (validated). From `waypoints`: fitted with a cubic
    /// spline (`vehicle_models::Path`) and sampled uniformly in arc length
    /// every ≤ min(lane_width / 4, R_min / 20) (R_min: the spline's
    /// smallest radius of curvature, sampled every lane_width / 8). From
    /// `curvature`: integrated from `start` ([`crate::roads::CurvatureProfile`])
    /// and sampled uniformly every ≤ min(lane_width / 4, R_min / 20) (R_min
    /// of the table); a closed one must return to its start pose.
    pub fn build(&self, default_scale: Scale) -> Result<Scenario, TestbedError> {
        let scale = self.scale.unwrap_or(default_scale);
        let sp = spec(scale);
        let name = &self.name;
        let lw = self.lane_width.unwrap_or(sp.lane);
        if !(lw.is_finite() && lw > 0.0) {
            return Err(TestbedError::config(format!(
                "scenario {name}: lane_width must be finite and > 0 m, got {lw}"
            )));
        }
        let mut style = sp.style;
        style.lane_width = lw;
        if let Some(m) = self.marking_width {
            style.marking_width = m;
        }
        let line = LineStyle {
            color: self.color.unwrap_or_default().into(),
            dashed: self.dashes.map(|d| (d[0], d[1])),
            width: None,
        };
        if self.center_line && self.center.is_some() {
            return Err(TestbedError::config(format!(
                "scenario {name}: give center_line or center, not both"
            )));
        }
        style.edge = line;
        style.left = self.left;
        style.right = self.right;
        style.center = self.center.or(self.center_line.then_some(line));
        if let Some(g) = self.asphalt_gray {
            style.asphalt_gray = g;
        }
        if let Some(a) = self.noise_amplitude {
            style.noise_amplitude = a;
        }
        style
            .validate()
            .map_err(|e| TestbedError::config(format!("scenario {name}: {e}")))?;

        let Centerline {
            points: centerline,
            length: len,
            kmax,
            source,
        } = match &self.curvature {
            Some(k) => {
                if !self.waypoints.is_empty() {
                    return Err(TestbedError::config(format!(
                        "scenario {name}: give either waypoints or curvature, not both"
                    )));
                }
                self.curvature_centerline(k, lw)?
            }
            None => {
                if self.start.is_some() {
                    return Err(TestbedError::config(format!(
                        "scenario {name}: start is only used with a curvature table"
                    )));
                }
                self.waypoint_centerline(lw)?
            }
        };

        let mut initial = InitialState {
            s: if self.closed {
                0.0
            } else {
                (RUN_IN_LANE_WIDTHS * lw).min(0.5 * len)
            },
            ..InitialState::default()
        };
        if let Some(i) = &self.initial {
            i.apply(&mut initial);
        }
        let description = self.description.clone().unwrap_or_else(|| {
            format!(
                "{} road {source}, {:.1} m{}, lane {lw} m, min radius {}",
                if self.closed { "closed" } else { "open" },
                len,
                if self.closed { " per lap" } else { "" },
                if kmax > 0.0 {
                    format!("{:.2} m", 1.0 / kmax)
                } else {
                    "∞".into()
                }
            )
        });
        let mut sc = Scenario {
            name: name.clone(),
            description,
            scale,
            centerline,
            closed: self.closed,
            road: style,
            speed: SpeedProfile::Constant(sp.speed),
            duration_s: 1.0,
            initial,
            lane_width_profile: None,
            vehicle: self.vehicle.clone(),
            appearance: self.appearance.clone().unwrap_or_default(),
        };
        if let Some(spd) = &self.speed {
            sc.speed = spd.profile_on(&sc.path()?, &sc.vehicle())?;
        }
        sc.duration_s = self
            .duration_s
            .unwrap_or_else(|| default_duration(len, self.closed, sc.initial.s, &sc.speed));
        sc.validate()?;
        sc.road()?;
        Ok(sc)
    }

    fn waypoint_centerline(&self, lw: f64) -> Result<Centerline, TestbedError> {
        let name = &self.name;
        let bad_wp = self
            .waypoints
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()));
        if let Some(i) = bad_wp {
            return Err(TestbedError::config(format!(
                "scenario {name}: waypoint {i} is not finite: {:?}",
                self.waypoints[i]
            )));
        }
        if self.waypoints.len() > MAX_VERTICES {
            return Err(TestbedError::config(format!(
                "scenario {name}: {} waypoints, more than the limit of {MAX_VERTICES}",
                self.waypoints.len()
            )));
        }
        let need = if self.closed { 3 } else { 2 };
        if self.waypoints.len() < need {
            return Err(TestbedError::config(format!(
                "scenario {name}: {} road needs at least {need} waypoints (or a curvature table), got {}",
                if self.closed { "a closed" } else { "an open" },
                self.waypoints.len()
            )));
        }
        let path = Path::from_waypoints(&self.waypoints, self.closed)?;
        let len = path.length();
        if !(len.is_finite() && len > 0.0) {
            return Err(TestbedError::config(format!(
                "scenario {name}: the waypoints span no length"
            )));
        }
        let probe = ((len / (lw / 8.0)).ceil() as usize).min(MAX_VERTICES);
        let kmax = (0..=probe)
            .map(|i| path.sample(len * i as f64 / probe as f64).curvature.abs())
            .fold(0.0, f64::max);
        let ds = if kmax > 0.0 {
            (lw / 4.0).min(1.0 / (20.0 * kmax))
        } else {
            lw / 4.0
        };
        let n = (len / ds).ceil() as usize;
        if n > MAX_VERTICES {
            return Err(TestbedError::config(format!(
                "scenario {name}: road of {len:.1} m with lane {lw} m (radius down to {:.3} m) needs {n} vertices, more than {MAX_VERTICES}",
                1.0 / kmax
            )));
        }
        let count = if self.closed { n } else { n + 1 };
        let points: Vec<[f64; 2]> = (0..count)
            .map(|i| {
                let p = path.sample(len * i as f64 / n as f64);
                [p.x, p.y]
            })
            .collect();
        Ok(Centerline {
            points,
            length: len,
            kmax,
            source: format!("through {} waypoints", self.waypoints.len()),
        })
    }

    fn curvature_centerline(
        &self,
        knots: &[[f64; 2]],
        lw: f64,
    ) -> Result<Centerline, TestbedError> {
        let name = &self.name;
        let with_name = |e: TestbedError| match e {
            TestbedError::InvalidConfig(m) => TestbedError::config(format!("scenario {name}: {m}")),
            other => other,
        };
        let prof = CurvatureProfile::new(knots.to_vec()).map_err(with_name)?;
        let start = self.start.unwrap_or([0.0; 3]);
        if !start.iter().all(|v| v.is_finite()) {
            return Err(TestbedError::config(format!(
                "scenario {name}: start must be finite, got {start:?}"
            )));
        }
        if self.closed {
            prof.check_closed(start).map_err(with_name)?;
        }
        let kmax = prof.max_abs_curvature();
        let ds = if kmax > 0.0 {
            (lw / 4.0).min(1.0 / (20.0 * kmax))
        } else {
            lw / 4.0
        };
        let points = prof.polyline(start, ds, self.closed).map_err(with_name)?;
        Ok(Centerline {
            points,
            length: prof.length(),
            kmax,
            source: format!("from a curvature table of {} knots", knots.len()),
        })
    }
}

/// A scenario file (TOML or JSON, the schema of the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
// Parsed once per file: the size difference of the variants does not matter.
#[allow(clippy::large_enum_variant)]
pub enum ScenarioFile {
    /// `kind = "builtin"`: a built-in with overrides.
    Builtin(BuiltinSpec),
    /// `kind = "road"`: an explicit road from waypoints.
    Road(RoadSpec),
}

const STR_LABEL: &str = "<string>";

/// Deepest nesting of arrays and tables a scenario file may have (the schema
/// needs three: a JSON file, its speed table, a row). Deeper text is refused
/// before it is parsed, because the parsers recurse once per level and each
/// level of the tagged file format is costly: `make fuzz` found that a JSON
/// file of 127 nested `[` (within serde_json's own limit of 128) overflowed
/// a 2 MB thread stack and aborted the process.
pub const MAX_NESTING_DEPTH: usize = 32;

/// Errors with [`TestbedError::Parse`] when brackets and braces outside
/// strings and comments nest deeper than [`MAX_NESTING_DEPTH`]. `json`
/// selects JSON's lexical rules (only `"` strings, no comments), else TOML's
/// (`"` and `'` strings, their triple-quoted forms, `#` comments).
fn check_nesting(s: &str, label: &str, json: bool) -> Result<(), TestbedError> {
    let b = s.as_bytes();
    let (mut depth, mut max, mut i) = (0usize, 0usize, 0usize);
    while i < b.len() {
        match b[i] {
            b'[' | b'{' => {
                depth += 1;
                max = max.max(depth);
            }
            b']' | b'}' => depth = depth.saturating_sub(1),
            b'#' if !json => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            q @ (b'"' | b'\'') if q == b'"' || !json => {
                let triple = !json && b[i..].starts_with(&[q, q, q]);
                let close: &[u8] = if triple { &[q, q, q] } else { &[q] };
                i += close.len();
                while i < b.len() && !b[i..].starts_with(close) {
                    // Escapes only in basic ("...") strings.
                    i += if b[i] == b'\\' && q == b'"' { 2 } else { 1 };
                }
                i += close.len() - 1;
            }
            _ => {}
        }
        if max > MAX_NESTING_DEPTH {
            return Err(TestbedError::Parse {
                path: label.to_string(),
                message: format!(
                    "arrays and tables nest more than {MAX_NESTING_DEPTH} deep (MAX_NESTING_DEPTH)"
                ),
            });
        }
        i += 1;
    }
    Ok(())
}

/// Largest scenario file [`ScenarioFile::load`] reads, bytes (16 MiB, room
/// for several hundred thousand waypoints; a file road has at most
/// [`MAX_VERTICES`] waypoints and densifies to at most as many vertices).
pub const MAX_SCENARIO_FILE_BYTES: u64 = 16 << 20;

impl ScenarioFile {
    /// Parses TOML text. Errors: [`TestbedError::Parse`].
    pub fn from_toml_str(s: &str) -> Result<Self, TestbedError> {
        Self::parse_toml(s, STR_LABEL)
    }

    /// Parses JSON text. Errors: [`TestbedError::Parse`].
    pub fn from_json_str(s: &str) -> Result<Self, TestbedError> {
        Self::parse_json(s, STR_LABEL)
    }

    fn parse_toml(s: &str, label: &str) -> Result<Self, TestbedError> {
        check_nesting(s, label, false)?;
        toml::from_str(s).map_err(|e| TestbedError::Parse {
            path: label.to_string(),
            message: e.to_string().trim_end().to_string(),
        })
    }

    fn parse_json(s: &str, label: &str) -> Result<Self, TestbedError> {
        check_nesting(s, label, true)?;
        serde_json::from_str(s).map_err(|e| TestbedError::Parse {
            path: label.to_string(),
            message: e.to_string(),
        })
    }

    /// Reads a `.toml` or `.json` file (extension case-insensitive): a
    /// regular file (not a FIFO or device: it is opened without blocking and
    /// checked, see `lanekit::io`) of at most [`MAX_SCENARIO_FILE_BYTES`].
    /// Errors: [`TestbedError::Io`] (unreadable, not a regular file, too
    /// large), [`TestbedError::Parse`], [`TestbedError::InvalidConfig`] for
    /// other extensions.
    pub fn load(path: &std::path::Path) -> Result<Self, TestbedError> {
        let label = path.display().to_string();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let toml = match ext.as_deref() {
            Some("toml") => true,
            Some("json") => false,
            _ => {
                return Err(TestbedError::config(format!(
                    "scenario file {label}: extension must be .toml or .json"
                )))
            }
        };
        let text = lanekit::io::read_text(path, MAX_SCENARIO_FILE_BYTES).map_err(|source| {
            TestbedError::Io {
                path: label.clone(),
                source,
            }
        })?;
        if toml {
            Self::parse_toml(&text, &label)
        } else {
            Self::parse_json(&text, &label)
        }
    }

    /// TOML text of this file.
    /// Errors: [`TestbedError::InvalidConfig`] if it cannot be written.
    pub fn to_toml_string(&self) -> Result<String, TestbedError> {
        toml::to_string(self).map_err(|e| TestbedError::config(format!("cannot write TOML: {e}")))
    }

    /// Pretty JSON text of this file.
    /// Errors: [`TestbedError::InvalidConfig`] if it cannot be written (NaN).
    pub fn to_json_string(&self) -> Result<String, TestbedError> {
        serde_json::to_string_pretty(self)
            .map_err(|e| TestbedError::config(format!("cannot write JSON: {e}")))
    }

    /// The scenario; `default_scale` where the file gives no `scale`.
    pub fn build(&self, default_scale: Scale) -> Result<Scenario, TestbedError> {
        match self {
            Self::Builtin(b) => b.build(default_scale),
            Self::Road(r) => r.build(default_scale),
        }
    }
}

/// The road style of the full-size scenarios: 3.6 m lane, 0.15 m lines.
pub fn full_size_style() -> RoadStyle {
    RoadStyle {
        lane_width: 3.6,
        marking_width: 0.15,
        ..RoadStyle::f1tenth()
    }
}
