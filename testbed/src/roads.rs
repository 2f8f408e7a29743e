//! Generated roads: reproducible random roads from a seed, at both scales,
//! and the Monte-Carlo bench that runs every controller on them
//! ([`bench`](mod@bench)).
//!
//! [`generate`] draws one road from a seed and a [`RoadGenConfig`]. Every
//! road is a [`CurvatureProfile`]: straights and circular arcs joined by
//! clothoids, so the curvature is continuous everywhere. Radii run from
//! `min_radius_factor` (1.5) × the car's minimum turning radius
//! `L / tan(δ_max)` (0.74 m at 1:10, 1.86 m full size, so 1.11 m / 2.79 m)
//! up to `max_radius_lane_widths` (40) lane widths, log-uniformly, plus
//! straights. Three kinds ([`RoadKind`]):
//!
//! - **open**: a run-in of 2 lane widths behind the car, a 5-lane-width
//!   approach, then 3–5 features drawn from bends (30–120°), S-bends (two
//!   opposite bends meeting at an inflection), chicanes (tight radii,
//!   θ / −2θ / θ with θ 15–35°), hairpins (a switchback: a 180° bend, a
//!   straight leg, a 180° bend the other way, radius 1–1.5 × max(R_min,
//!   1.1 lane widths)) and straights, with straights of 0.5–5 lane widths
//!   between, then a run-out of 15 lane widths. Bends turn towards the
//!   start heading when the road would otherwise turn more than 100° away
//!   from it.
//! - **loop**: a closed track made of a random half that turns by exactly
//!   π (a straight, up to two bends, S-bends or chicanes, a final bend of
//!   the remaining angle, a straight), driven twice: the second half is the
//!   first rotated by π, so the track closes exactly with continuous
//!   curvature at the seam. Randomly clockwise or counter-clockwise.
//! - **figure-eight**: a self-crossing closed track: from the crossing at
//!   the origin, heading α (30–55°), a straight `a`, a right turn of
//!   π + 2α (clothoid, arc, clothoid) back to the crossing along a straight
//!   `a`, then the same mirrored (a left turn). The turn is symmetric about
//!   the bisector of its end headings, so its chord `c` points straight
//!   down and `a = c / (2 sin α)` closes it. The lap starts in the middle
//!   of a straight, away from the crossing, and the branches cross at 2α.
//!
//! Open roads and loops are redrawn (deterministically) until no two
//! points more than 3 × 2 lane widths apart along the road come closer
//! than 2 lane widths in space (lanes never overlap; a figure-eight
//! crosses by design) and no heading strays more than 150° from the start.
//!
//! Speed ([`SpeedKind`]): **constant** (0.7–1.3 × the scale's nominal speed,
//! 1.5 / 15 m/s, capped at the curve speed of the tightest radius and at
//! the speed at which every clothoid keeps the steering rate within the
//! plan's `steer_rate_use` of the car's limit, as the planned profiles do),
//! **ramp** (a wish that runs linearly from one speed to another, 0.4–1.6 ×
//! nominal, over the road, and back on closed tracks, through the
//! [`SpeedPlan`]) or **curvature-limited** (a constant wish of 1–2 ×
//! nominal through the [`SpeedPlan`]). The plan's limits are
//! [`RoadGenConfig::plan`] (40 % of μ g by default).
//!
//! Randomness comes from three independent streams of the seed (geometry,
//! speed, appearance), so changing how one is drawn never changes the
//! others. Roads are reproducible for a given version of this crate (the
//! generator draws from `rand`'s `StdRng`).
//!
//! A generated road is a scenario file ([`GeneratedRoad::file`], `kind =
//! "road"` with a `curvature` table, see [`crate::scenario`]) and the
//! scenario built from it ([`GeneratedRoad::scenario`]); the bench runs the
//! scenario built from the file, so `testbed roads --out DIR` followed by
//! `testbed run --scenario DIR/FILE.toml` runs exactly the bench's road.
//!
//! ```
//! use testbed::roads::{generate, RoadGenConfig, RoadKind};
//! use testbed::scenario::Scale;
//! let cfg = RoadGenConfig { kind: Some(RoadKind::FigureEight), ..RoadGenConfig::new(Scale::Tenth) };
//! let road = generate(7, &cfg).unwrap();
//! assert!(road.scenario.closed);
//! assert_eq!(road, generate(7, &cfg).unwrap()); // reproducible
//! let toml = road.file.to_toml_string().unwrap(); // what `testbed roads --out` writes
//! assert_eq!(testbed::scenario::Scenario::from_toml_str(&toml).unwrap(), road.scenario);
//! ```

mod appearance;
pub mod bench;
mod geometry;

use std::f64::consts::PI;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use vehicle_models::VehicleParams;

pub use geometry::CurvatureProfile;

use crate::scenario::{RoadSpec, Scale, Scenario, ScenarioFile, SpeedSpec};
use crate::speed_plan::{PlanTarget, SpeedPlan};
use crate::TestbedError;

/// The kind of a generated road (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RoadKind {
    /// An open road of several features.
    Open,
    /// A closed track that does not cross itself.
    Loop,
    /// A closed track that crosses itself once.
    FigureEight,
}

/// The speed profile of a generated road (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpeedKind {
    /// One speed for the whole road.
    Constant,
    /// A linear ramp between two speeds, curvature-limited.
    Ramp,
    /// A constant wish, curvature- and friction-limited.
    CurvatureLimited,
}

/// A feature of a generated road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Feature {
    /// A straight of 3–10 lane widths.
    Straight,
    /// One bend (clothoid, arc, clothoid).
    Bend,
    /// Two opposite bends with an inflection between.
    SBend,
    /// Left–right–left (or mirrored) tight bends with no net heading change.
    Chicane,
    /// A switchback: two opposite 180° bends.
    Hairpin,
}

named_enum!(RoadKind, "road kind", Open => "open", Loop => "loop", FigureEight => "figure-eight");
named_enum!(SpeedKind, "speed kind", Constant => "constant", Ramp => "ramp", CurvatureLimited => "curvature-limited");
named_enum!(Feature, "road feature", Straight => "straight", Bend => "bend", SBend => "s-bend", Chicane => "chicane", Hairpin => "hairpin");

/// How a generated road is painted and lit.
///
/// The appearance is drawn from its own random stream after the geometry
/// and the speed, so adding appearance options never changes a seed's
/// road. `Plain` leaves every painting key of the scenario file at the
/// scale's default (`RoadStyle::f1tenth` / `scenario::full_size_style`);
/// `Random` draws per-side line styles, a centre line, worn paint, shadows,
/// stop lines and crossings (module `roads::appearance`, table of
/// probabilities there), drawn in [`apply_appearance`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Appearance {
    /// The scale's default painting.
    #[default]
    Plain,
    /// Random line styles, wear, shadows, stop lines and crossings.
    Random,
}

named_enum!(Appearance, "road appearance", Plain => "plain", Random => "random");

/// Settings of [`generate`] (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct RoadGenConfig {
    /// Which car and lane the roads are sized for.
    pub scale: Scale,
    /// The kind of every road; `None`: drawn per road (open 60 %, loop
    /// 20 %, figure-eight 20 %).
    pub kind: Option<RoadKind>,
    /// The speed profile of every road; `None`: drawn per road (each kind
    /// a third).
    pub speed: Option<SpeedKind>,
    /// Tightest radius as a multiple of the car's minimum turning radius
    /// (≥ 1).
    pub min_radius_factor: f64,
    /// Gentlest arc radius, lane widths (≥ the tightest radius).
    pub max_radius_lane_widths: f64,
    /// Number of features of an open road, `(min, max)`, 1 ≤ min ≤ max ≤ 12.
    pub features: (usize, usize),
    /// The limits of the planned speed profiles (its `target` is replaced
    /// by each road's wish); also the lateral limit of the constant speeds.
    pub plan: SpeedPlan,
    /// Painting ([`Appearance`]).
    pub appearance: Appearance,
}

impl RoadGenConfig {
    /// The defaults at `scale`: kinds and speeds drawn, radii from 1.5 ×
    /// the car's minimum turning radius to 40 lane widths, 3–5 features,
    /// `SpeedPlan::default()` limits, plain painting.
    pub fn new(scale: Scale) -> Self {
        Self {
            scale,
            kind: None,
            speed: None,
            min_radius_factor: 1.5,
            max_radius_lane_widths: 40.0,
            features: (3, 5),
            plan: SpeedPlan::default(),
            appearance: Appearance::Plain,
        }
    }

    /// Checks the ranges of the fields (see their docs), and that the
    /// tightest radius leaves the inner lane edge a radius.
    pub fn validate(&self) -> Result<(), TestbedError> {
        let lw = lane_width(self.scale);
        if !(self.min_radius_factor.is_finite() && self.min_radius_factor >= 1.0) {
            return Err(TestbedError::config(format!(
                "road generator: min_radius_factor must be finite and ≥ 1, got {}",
                self.min_radius_factor
            )));
        }
        let r_lo = self.min_radius(&vehicle(self.scale));
        if r_lo <= 0.6 * lw {
            return Err(TestbedError::config(format!(
                "road generator: tightest radius {r_lo:.3} m must exceed 0.6 lane widths ({:.3} m)",
                0.6 * lw
            )));
        }
        let r_hi = self.max_radius_lane_widths * lw;
        if !(r_hi.is_finite() && r_hi >= r_lo) {
            return Err(TestbedError::config(format!(
                "road generator: max_radius_lane_widths × lane width = {r_hi} m must be finite and ≥ the tightest radius {r_lo:.3} m"
            )));
        }
        let (a, b) = self.features;
        if !(1 <= a && a <= b && b <= 12) {
            return Err(TestbedError::config(format!(
                "road generator: features must be (min, max) with 1 ≤ min ≤ max ≤ 12, got ({a}, {b})"
            )));
        }
        self.plan.validate()
    }

    /// The tightest radius of the generated roads for the car `v`, m.
    pub fn min_radius(&self, v: &VehicleParams) -> f64 {
        self.min_radius_factor * min_turning_radius(v)
    }
}

impl Default for RoadGenConfig {
    /// [`RoadGenConfig::new`] at 1:10.
    fn default() -> Self {
        Self::new(Scale::Tenth)
    }
}

/// The car's minimum turning radius `L / tan(δ_max)` (rear axle, m).
pub fn min_turning_radius(v: &VehicleParams) -> f64 {
    v.wheelbase() / v.steer_max.tan()
}

/// One generated road.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratedRoad {
    /// The seed it was drawn from.
    pub seed: u64,
    /// Its kind.
    pub kind: RoadKind,
    /// Its speed profile kind.
    pub speed_kind: SpeedKind,
    /// Its features in order (open roads and loops; one half of a loop).
    pub features: Vec<Feature>,
    /// Designed tightest radius, m (1 / max |κ| of the curvature table).
    pub min_radius_m: f64,
    /// The scenario file (`kind = "road"` with a `curvature` table).
    pub file: ScenarioFile,
    /// The scenario built from [`GeneratedRoad::file`].
    pub scenario: Scenario,
}

/// The scenario name of the road of `seed` at `scale`: `gen-tenth-42`.
pub fn road_name(scale: Scale, seed: u64) -> String {
    let s = match scale {
        Scale::Tenth => "tenth",
        Scale::Full => "full",
    };
    format!("gen-{s}-{seed}")
}

fn lane_width(scale: Scale) -> f64 {
    match scale {
        Scale::Tenth => 0.8,
        Scale::Full => 3.6,
    }
}

fn nominal_speed(scale: Scale) -> f64 {
    match scale {
        Scale::Tenth => 1.5,
        Scale::Full => 15.0,
    }
}

fn vehicle(scale: Scale) -> VehicleParams {
    match scale {
        Scale::Tenth => VehicleParams::f1tenth(),
        Scale::Full => VehicleParams::ford_escort(),
    }
}

/// SplitMix64 finaliser: independent streams from one seed.
fn mix(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const STREAM_GEOMETRY: u64 = 1;
const STREAM_SPEED: u64 = 2;
const STREAM_APPEARANCE: u64 = 3;
/// Redraws of one road's geometry before giving up.
const MAX_ATTEMPTS: u64 = 200;
/// Run-in behind the start, approach and run-out of open roads, lane widths.
const RUN_IN: f64 = 2.0;
const APPROACH: f64 = 5.0;
const RUN_OUT: f64 = 15.0;
/// Closest approach of two parts of a road, lane widths.
const MIN_GAP: f64 = 1.5;
/// Largest heading away from the start heading, rad (open roads).
const STEER_BACK: f64 = 100.0 * PI / 180.0;
const MAX_HEADING: f64 = 200.0 * PI / 180.0;

/// A curvature table being drawn: knots, and the curvature and turn so far.
struct Knots {
    k: Vec<[f64; 2]>,
    kappa: f64,
    turn: f64,
}

impl Knots {
    fn new() -> Self {
        Self {
            k: vec![[0.0, 0.0]],
            kappa: 0.0,
            turn: 0.0,
        }
    }

    fn s(&self) -> f64 {
        self.k.last().map_or(0.0, |k| k[0])
    }

    /// Curvature linearly to `kappa` over `len` m (a clothoid; an arc or a
    /// straight when it stays).
    fn to(&mut self, len: f64, kappa: f64) {
        if len < 1e-9 {
            return;
        }
        self.turn += 0.5 * (self.kappa + kappa) * len;
        self.kappa = kappa;
        let s = self.s() + len;
        self.k.push([s, kappa]);
    }

    fn hold(&mut self, len: f64) {
        self.to(len, self.kappa);
    }

    /// From κ = 0: a bend of curvature `kappa` (signed) turning by `angle`
    /// (> 0) with clothoids of `lc` m (shortened to a pure clothoid pair
    /// when the angle is too small for an arc), back to κ = 0.
    fn bend(&mut self, kappa: f64, angle: f64, lc: f64) {
        let k = kappa.abs();
        let lc = lc.min(angle / k);
        let arc = angle / k - lc;
        self.to(lc, kappa);
        self.hold(arc);
        self.to(lc, 0.0);
    }
}

/// Random draws sized for one scale.
struct Draw {
    rng: StdRng,
    lw: f64,
    r_lo: f64,
    r_hi: f64,
    car: VehicleParams,
    plan: SpeedPlan,
    /// Fastest wished speed of any road, m/s (2 × nominal).
    v_cap: f64,
}

impl Draw {
    fn u(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.rng.random::<f64>()
    }

    fn deg(&mut self, a: f64, b: f64) -> f64 {
        self.u(a, b).to_radians()
    }

    fn sign(&mut self) -> f64 {
        if self.rng.random::<bool>() {
            1.0
        } else {
            -1.0
        }
    }

    /// Log-uniform radius in [lo, hi], m.
    fn radius_in(&mut self, lo: f64, hi: f64) -> f64 {
        let hi = hi.max(lo);
        (lo.ln() + (hi.ln() - lo.ln()) * self.rng.random::<f64>()).exp()
    }

    /// A radius for a bend of `angle` rad: log-uniform from the tightest
    /// radius that keeps an arc ([`Draw::floor`]) to the gentlest.
    fn radius(&mut self, angle: f64) -> f64 {
        let lo = self.floor(self.r_lo, angle);
        self.radius_in(lo, self.r_hi)
    }

    /// Shortest clothoid into radius `r` (m) that the car can steer
    /// through at the plan's curve speed `v` within its steering-rate
    /// limit: `v κ L / l ≤ δ̇_max (1 + L² κ²)`. (The plan itself keeps to
    /// `steer_rate_use` of the limit, slowing down in such clothoids.)
    fn rate_len(&self, r: f64) -> f64 {
        let k = 1.0 / r;
        let v = self.plan.curve_speed(&self.car, k, self.v_cap);
        let l = self.car.wheelbase();
        v * k * l / (self.car.steer_rate_max * (1.0 + (l * k).powi(2)))
    }

    /// The smallest radius ≥ `lo` (m) whose bend of `angle` keeps at least
    /// half of the angle in its arc with clothoids of [`Draw::rate_len`]
    /// (a few per cent above it; at most the gentlest radius).
    fn floor(&self, lo: f64, angle: f64) -> f64 {
        let mut r = lo;
        while self.rate_len(r).max(0.5 * self.lw) > 0.5 * angle * r && r < self.r_hi {
            r *= 1.05;
        }
        r.min(self.r_hi)
    }

    /// Clothoid length for a bend of radius `r`: 0.15–0.6 r, at least half
    /// a lane width and [`Draw::rate_len`].
    fn clothoid(&mut self, r: f64) -> f64 {
        (r * self.u(0.15, 0.6))
            .max(0.5 * self.lw)
            .max(self.rate_len(r))
    }

    /// Straight of `a`–`b` lane widths, m.
    fn straight(&mut self, a: f64, b: f64) -> f64 {
        self.lw * self.u(a, b)
    }

    /// A sign that turns back towards the start heading when `turn + sign
    /// angle` would stray beyond [`STEER_BACK`].
    fn side(&mut self, turn: f64, angle: f64) -> f64 {
        let s = self.sign();
        if (turn + s * angle).abs() > STEER_BACK {
            -s
        } else {
            s
        }
    }

    fn bend(&mut self, k: &mut Knots, sign: Option<f64>) {
        let angle = self.deg(30.0, 120.0);
        let r = self.radius(angle);
        let angle = angle.min((30.0 * self.lw / r).max(30f64.to_radians()));
        let s = sign.unwrap_or_else(|| self.side(k.turn, angle));
        let lc = self.clothoid(r);
        k.bend(s / r, angle, lc);
    }

    fn s_bend(&mut self, k: &mut Knots) {
        let (a1, a2) = (self.deg(45.0, 100.0), self.deg(45.0, 100.0));
        let (r1, r2) = (self.radius(a1), self.radius(a2));
        let cap = |a: f64, r: f64| a.min((30.0 * self.lw / r).max(45f64.to_radians()));
        let (a1, a2) = (cap(a1, r1), cap(a2, r2));
        let s = self.side(k.turn, a1);
        let (l1, l2) = (self.clothoid(r1), self.clothoid(r2));
        k.bend(s / r1, a1, l1);
        k.bend(-s / r2, a2, l2);
    }

    fn chicane(&mut self, k: &mut Knots) {
        let th = self.deg(15.0, 35.0);
        let lo = self.floor(self.r_lo, th);
        let r = self.radius_in(lo, (4.0 * lo).min(self.r_hi));
        let s = self.sign();
        let lc = self.clothoid(r);
        let g = self.straight(0.0, 1.0);
        k.bend(s / r, th, lc);
        k.hold(g);
        k.bend(-s / r, 2.0 * th, lc);
        k.hold(g);
        k.bend(s / r, th, lc);
    }

    fn hairpin(&mut self, k: &mut Knots) {
        let lo = self.floor(self.r_lo.max(0.8 * self.lw), PI);
        let r = self.radius_in(lo, 1.5 * lo);
        // First towards the start heading, so the legs stay within ±200°.
        let s = if k.turn.abs() > 10f64.to_radians() {
            -k.turn.signum()
        } else {
            self.sign()
        };
        let lc = self.clothoid(r);
        let leg = self.straight(2.0, 6.0);
        k.bend(s / r, PI, lc);
        k.hold(leg);
        k.bend(-s / r, PI, lc);
    }

    fn feature(&mut self, k: &mut Knots, f: Feature) {
        match f {
            Feature::Straight => {
                let l = self.straight(3.0, 10.0);
                k.hold(l);
            }
            Feature::Bend => self.bend(k, None),
            Feature::SBend => self.s_bend(k),
            Feature::Chicane => self.chicane(k),
            Feature::Hairpin => self.hairpin(k),
        }
    }

    /// A feature drawn with weights bend 0.3, S-bend 0.25, chicane 0.2,
    /// hairpin 0.15, straight 0.1.
    fn any_feature(&mut self) -> Feature {
        let x = self.rng.random::<f64>();
        match x {
            x if x < 0.30 => Feature::Bend,
            x if x < 0.55 => Feature::SBend,
            x if x < 0.75 => Feature::Chicane,
            x if x < 0.90 => Feature::Hairpin,
            _ => Feature::Straight,
        }
    }
}

/// The geometry of one road: curvature table, start pose, features.
struct Geometry {
    knots: Knots,
    start: [f64; 3],
    features: Vec<Feature>,
}

fn open_geometry(d: &mut Draw, n_features: (usize, usize)) -> Geometry {
    let mut k = Knots::new();
    let back = (RUN_IN + APPROACH) * d.lw;
    k.hold(back);
    let n = d.rng.random_range(n_features.0..=n_features.1);
    let mut features = Vec::with_capacity(n);
    for i in 0..n {
        if i > 0 {
            let g = d.straight(0.5, 5.0);
            k.hold(g);
        }
        let f = d.any_feature();
        d.feature(&mut k, f);
        features.push(f);
    }
    k.hold(RUN_OUT * d.lw);
    Geometry {
        knots: k,
        start: [-back, 0.0, 0.0],
        features,
    }
}

/// A loop: a half turning by exactly π, twice. `None` when the drawn half
/// leaves no sensible final bend.
fn loop_geometry(d: &mut Draw) -> Option<Geometry> {
    let mut k = Knots::new();
    let l0 = d.straight(3.0, 10.0);
    k.hold(l0);
    let n_mid = d.rng.random_range(0..=2usize);
    let mut features = Vec::new();
    for _ in 0..n_mid {
        let f = match d.rng.random_range(0..3u32) {
            0 => Feature::Bend,
            1 => Feature::SBend,
            _ => Feature::Chicane,
        };
        match f {
            Feature::Bend => d.bend(&mut k, Some(1.0)),
            other => d.feature(&mut k, other),
        }
        features.push(f);
        let g = d.straight(1.0, 5.0);
        k.hold(g);
    }
    let rest = PI - k.turn;
    if !(40f64.to_radians()..=200f64.to_radians()).contains(&rest) {
        return None;
    }
    let lo = d.floor(d.r_lo, rest);
    let r = d.radius_in(lo, d.r_hi.min(15.0 * d.lw));
    let lc = d.clothoid(r);
    k.bend(1.0 / r, rest, lc);
    features.push(Feature::Bend);
    let l1 = d.straight(2.0, 8.0);
    k.hold(l1);
    // Second half: the same curvature sequence.
    let half: Vec<[f64; 2]> = k.k[1..].to_vec();
    let len = k.s();
    for p in half {
        k.k.push([p[0] + len, p[1]]);
    }
    k.turn *= 2.0;
    let mirror = d.sign();
    for p in &mut k.k {
        p[1] *= mirror;
    }
    Some(Geometry {
        knots: k,
        start: [0.0, 0.0, 0.0],
        features,
    })
}

fn figure_eight_geometry(d: &mut Draw) -> Result<Geometry, TestbedError> {
    let alpha = d.deg(30.0, 55.0);
    let turn = PI + 2.0 * alpha;
    let lo = d.floor(1.5 * d.r_lo, turn);
    let r = d.radius_in(lo, (3.0 * lo).max(12.0 * d.lw).min(d.r_hi));
    let lc = d.clothoid(r).min(0.5 * turn * r);
    // The turn alone, to measure its chord.
    let mut t = Knots::new();
    t.bend(-1.0 / r, turn, lc);
    let e = CurvatureProfile::new(t.k)?.end_pose([0.0, 0.0, alpha]);
    let chord = e[0].hypot(e[1]);
    let a = chord / (2.0 * alpha.sin());
    let mut k = Knots::new();
    k.hold(0.5 * a);
    k.bend(-1.0 / r, turn, lc);
    k.hold(2.0 * a);
    k.bend(1.0 / r, turn, lc);
    // Back to the crossing (a) and on to the start (a / 2).
    k.hold(1.5 * a);
    let (sn, cs) = alpha.sin_cos();
    Ok(Geometry {
        knots: k,
        start: [0.5 * a * cs, 0.5 * a * sn, alpha],
        features: vec![Feature::Bend, Feature::Bend],
    })
}

/// Smallest distance between two points of `poly` more than `arc_gap` m
/// apart along it (wrapping when `closed`), m; infinity when there is no
/// such pair. `poly` is first thinned to a spacing of about `step` m.
fn min_separation(poly: &[[f64; 2]], closed: bool, arc_gap: f64, step: f64) -> f64 {
    let mut pts: Vec<([f64; 2], f64)> = Vec::new();
    let mut s = 0.0;
    let mut last_kept = f64::NEG_INFINITY;
    for (i, p) in poly.iter().enumerate() {
        if i > 0 {
            let q = poly[i - 1];
            s += (p[0] - q[0]).hypot(p[1] - q[1]);
        }
        if s - last_kept >= step {
            pts.push((*p, s));
            last_kept = s;
        }
    }
    let total = if closed {
        let (a, b) = (poly[0], poly[poly.len() - 1]);
        s + (a[0] - b[0]).hypot(a[1] - b[1])
    } else {
        s
    };
    let mut best = f64::INFINITY;
    for i in 0..pts.len() {
        for j in i + 1..pts.len() {
            let mut ds = pts[j].1 - pts[i].1;
            if closed {
                ds = ds.min(total - ds);
            }
            if ds <= arc_gap {
                continue;
            }
            let (a, b) = (pts[i].0, pts[j].0);
            best = best.min((a[0] - b[0]).hypot(a[1] - b[1]));
        }
    }
    best
}

/// Largest heading away from the start heading along the table, rad.
fn max_heading(k: &Knots) -> f64 {
    let mut turn: f64 = 0.0;
    let mut worst: f64 = 0.0;
    for w in k.k.windows(2) {
        let (k0, k1, l) = (w[0][1], w[1][1], w[1][0] - w[0][0]);
        // Extremes of a quadratic heading lie at the ends or where κ = 0.
        if k0 * k1 < 0.0 {
            let u = l * k0 / (k0 - k1);
            worst = worst.max((turn + 0.5 * k0 * u).abs());
        }
        turn += 0.5 * (k0 + k1) * l;
        worst = worst.max(turn.abs());
    }
    worst
}

/// Draws the road of `seed` (module docs).
/// Errors: [`TestbedError::InvalidConfig`] for an invalid config, or
/// should no acceptable road be found in 200 draws.
pub fn generate(seed: u64, cfg: &RoadGenConfig) -> Result<GeneratedRoad, TestbedError> {
    cfg.validate()?;
    let scale = cfg.scale;
    let car = vehicle(scale);
    let lw = lane_width(scale);
    let r_lo = cfg.min_radius(&car);
    let r_hi = cfg.max_radius_lane_widths * lw;
    let mut kind_rng = StdRng::seed_from_u64(mix(seed, STREAM_GEOMETRY));
    let kind = cfg.kind.unwrap_or_else(|| match kind_rng.random::<f64>() {
        x if x < 0.6 => RoadKind::Open,
        x if x < 0.8 => RoadKind::Loop,
        _ => RoadKind::FigureEight,
    });
    let mut geometry = None;
    for attempt in 0..MAX_ATTEMPTS {
        let mut d = Draw {
            rng: StdRng::seed_from_u64(mix(mix(seed, STREAM_GEOMETRY), attempt + 1)),
            lw,
            r_lo,
            r_hi,
            car,
            plan: cfg.plan.clone(),
            v_cap: 2.0 * nominal_speed(scale),
        };
        let g = match kind {
            RoadKind::Open => Some(open_geometry(&mut d, cfg.features)),
            RoadKind::Loop => loop_geometry(&mut d),
            RoadKind::FigureEight => Some(figure_eight_geometry(&mut d)?),
        };
        let Some(g) = g else { continue };
        if kind != RoadKind::FigureEight {
            if max_heading(&g.knots) > MAX_HEADING && kind == RoadKind::Open {
                continue;
            }
            let prof = CurvatureProfile::new(g.knots.k.clone())?;
            let closed = kind != RoadKind::Open;
            let poly = prof.polyline(g.start, lw / 4.0, closed)?;
            let gap = MIN_GAP * lw;
            if min_separation(&poly, closed, 3.0 * gap, lw / 2.0) < gap {
                continue;
            }
        }
        geometry = Some(g);
        break;
    }
    let g = geometry.ok_or_else(|| {
        TestbedError::config(format!(
            "road generator: no acceptable {kind} road for seed {seed} in {MAX_ATTEMPTS} draws"
        ))
    })?;
    let prof = CurvatureProfile::new(g.knots.k.clone())?;
    let kmax = prof.max_abs_curvature();
    let min_radius_m = if kmax > 0.0 {
        1.0 / kmax
    } else {
        f64::INFINITY
    };
    let closed = kind != RoadKind::Open;
    let length = prof.length();

    let mut srng = StdRng::seed_from_u64(mix(seed, STREAM_SPEED));
    let speed_kind = cfg
        .speed
        .unwrap_or_else(|| match srng.random_range(0..3u32) {
            0 => SpeedKind::Constant,
            1 => SpeedKind::Ramp,
            _ => SpeedKind::CurvatureLimited,
        });
    let v_rate = clothoid_rate_speed(&cfg.plan, &car, &g.knots.k);
    let (speed, speed_text) =
        draw_speed(&mut srng, speed_kind, cfg, (kmax, v_rate), length, closed);

    let name = road_name(scale, seed);
    let feats: Vec<&str> = g.features.iter().map(|f| f.name()).collect();
    let description = format!(
        "generated {kind} road (seed {seed}): {}; {length:.1} m{}, min radius {min_radius_m:.2} m; {speed_text}",
        if feats.is_empty() {
            "straights".to_string()
        } else {
            feats.join(", ")
        },
        if closed { " per lap" } else { "" },
    );
    let mut spec = RoadSpec {
        name,
        description: Some(description),
        scale: Some(scale),
        curvature: Some(g.knots.k),
        start: Some(g.start),
        closed,
        speed: Some(speed),
        ..RoadSpec::default()
    };
    let mut arng = StdRng::seed_from_u64(mix(seed, STREAM_APPEARANCE));
    apply_appearance(cfg.appearance, &mut arng, &mut spec, length);
    let file = ScenarioFile::Road(spec);
    let scenario = file.build(scale)?;
    Ok(GeneratedRoad {
        seed,
        kind,
        speed_kind,
        features: g.features,
        min_radius_m,
        file,
        scenario,
    })
}

/// Rounds `v` (m/s) down to 1 mm/s, for readable files.
fn mm(v: f64) -> f64 {
    (v * 1000.0).floor() / 1000.0
}

/// The fastest constant speed at which every clothoid of the curvature
/// knots `k` (`[s, κ]`, κ linear between knots) keeps the steering rate
/// within the plan's `steer_rate_use` of the car's limit, m/s
/// ([`SpeedPlan::rate_speed`] at the smaller |κ| of each piece, where
/// `1 + L² κ²` and so the allowed speed is least; κ crossing zero counts
/// as 0). Infinity for a road of arcs and straights only.
fn clothoid_rate_speed(plan: &SpeedPlan, car: &VehicleParams, k: &[[f64; 2]]) -> f64 {
    k.windows(2)
        .filter(|w| w[1][0] > w[0][0] && w[1][1] != w[0][1])
        .map(|w| {
            let dk = (w[1][1] - w[0][1]) / (w[1][0] - w[0][0]);
            let kmin = if w[0][1].signum() != w[1][1].signum() {
                0.0
            } else {
                w[0][1].abs().min(w[1][1].abs())
            };
            plan.rate_speed(car, kmin, dk)
        })
        .fold(f64::INFINITY, f64::min)
}

/// The speed profile: `limits = (κ_max, v_rate)`, the largest curvature
/// (1/m) and [`clothoid_rate_speed`] (m/s), which cap a constant speed.
fn draw_speed(
    rng: &mut StdRng,
    kind: SpeedKind,
    cfg: &RoadGenConfig,
    limits: (f64, f64),
    length: f64,
    closed: bool,
) -> (SpeedSpec, String) {
    let (kmax, v_rate) = limits;
    let nom = nominal_speed(cfg.scale);
    let mut u = |a: f64, b: f64| a + (b - a) * rng.random::<f64>();
    let planned = |target: PlanTarget| {
        SpeedSpec::Plan(SpeedPlan {
            target,
            ..cfg.plan.clone()
        })
    };
    match kind {
        SpeedKind::Constant => {
            let wish = nom * u(0.7, 1.3);
            let v = mm(cfg
                .plan
                .curve_speed(&vehicle(cfg.scale), kmax, wish.min(v_rate)));
            (SpeedSpec::Constant(v), format!("constant {v} m/s"))
        }
        SpeedKind::Ramp => {
            let (a, b) = (mm(nom * u(0.4, 1.6)), mm(nom * u(0.4, 1.6)));
            let table = if closed {
                vec![[0.0, a], [0.5 * length, b], [length, a]]
            } else {
                vec![[0.0, a], [length, b]]
            };
            let text = if closed {
                format!("ramp {a} -> {b} -> {a} m/s, curvature-limited")
            } else {
                format!("ramp {a} -> {b} m/s, curvature-limited")
            };
            (planned(PlanTarget::Table(table)), text)
        }
        SpeedKind::CurvatureLimited => {
            let v = mm(nom * u(1.0, 2.0));
            (
                planned(PlanTarget::Constant(v)),
                format!("curvature-limited, up to {v} m/s"),
            )
        }
    }
}

/// Draws the painting of a road of `length` m (centre line) into the
/// file's painting keys (see [`Appearance`]). `Plain` changes nothing.
pub fn apply_appearance(
    appearance: Appearance,
    rng: &mut StdRng,
    spec: &mut RoadSpec,
    length: f64,
) {
    match appearance {
        Appearance::Plain => {}
        Appearance::Random => {
            let scale = spec.scale.unwrap_or_default();
            let lw = spec.lane_width.unwrap_or_else(|| lane_width(scale));
            let mw = spec.marking_width.unwrap_or(match scale {
                Scale::Tenth => lanekit::synth::RoadStyle::f1tenth().marking_width,
                Scale::Full => crate::scenario::full_size_style().marking_width,
            });
            appearance::draw_random(rng, spec, length, lw, mw);
        }
    }
}

/// The roads of seeds `seed, seed + 1, …, seed + count − 1`, in parallel.
pub fn generate_many(
    seed: u64,
    count: usize,
    cfg: &RoadGenConfig,
) -> Result<Vec<GeneratedRoad>, TestbedError> {
    use rayon::prelude::*;
    seeds(seed, count)?
        .into_par_iter()
        .map(|s| generate(s, cfg))
        .collect()
}

/// The seeds `seed .. seed + count`; an error when they overflow `u64`.
pub fn seeds(seed: u64, count: usize) -> Result<Vec<u64>, TestbedError> {
    let n = count as u64;
    if seed.checked_add(n).is_none() {
        return Err(TestbedError::config(format!(
            "seeds {seed} + {count} overflow u64"
        )));
    }
    Ok((0..n).map(|i| seed + i).collect())
}
