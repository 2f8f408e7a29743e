//! Scenarios: a road, a speed profile, a duration and an initial state.
//!
//! World frame: x east, y north (any right-handed ground frame), m; yaw
//! counter-clockwise from +x, rad. Arc length `s` along the centre line, m.

use lanekit::synth::{Road, RoadStyle};
use serde::{Deserialize, Serialize};
use vehicle_models::{Path, VehicleParams};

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
            Self::Table(t) => {
                let Some(first) = t.first() else { return 0.0 };
                if s <= first.0 {
                    return first.1;
                }
                for w in t.windows(2) {
                    let ((s0, v0), (s1, v1)) = (w[0], w[1]);
                    if s <= s1 {
                        let f = if s1 > s0 { (s - s0) / (s1 - s0) } else { 1.0 };
                        return v0 + f * (v1 - v0);
                    }
                }
                t.last().map_or(0.0, |p| p.1)
            }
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
}

impl Scenario {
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
        Ok(Road::from_path(&pts, &self.road)?)
    }

    /// The plant parameters of the scenario's car.
    pub fn vehicle(&self) -> VehicleParams {
        match self.scale {
            Scale::Tenth => VehicleParams::f1tenth(),
            Scale::Full => VehicleParams::ford_escort(),
        }
    }

    /// Checks the geometry, speeds, duration and initial state.
    pub fn validate(&self) -> Result<(), TestbedError> {
        if self.centerline.len() < 2 || self.centerline.iter().flatten().any(|v| !v.is_finite()) {
            return Err(TestbedError::config(format!(
                "scenario {}: centre line needs at least two finite points",
                self.name
            )));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(TestbedError::config(format!(
                "scenario {}: duration_s must be finite and > 0, got {}",
                self.name, self.duration_s
            )));
        }
        let speeds_ok = match &self.speed {
            SpeedProfile::Constant(v) => v.is_finite() && *v > 0.0,
            SpeedProfile::Table(t) => {
                !t.is_empty()
                    && t.iter().all(|(s, v)| s.is_finite() && v.is_finite() && *v > 0.0)
                    && t.windows(2).all(|w| w[1].0 > w[0].0)
            }
        };
        if !speeds_ok {
            return Err(TestbedError::config(format!(
                "scenario {}: speeds must be finite and > 0 (table s strictly increasing)",
                self.name
            )));
        }
        let i = &self.initial;
        if !(i.s.is_finite() && i.e_y.is_finite() && i.e_psi.is_finite())
            || i.v.is_some_and(|v| !v.is_finite() || v < 0.0)
        {
            return Err(TestbedError::config(format!(
                "scenario {}: initial state must be finite (speed ≥ 0)",
                self.name
            )));
        }
        self.road.validate()?;
        Ok(())
    }

    /// The single-lane straight road of the seed at the given scale.
    pub fn straight(scale: Scale) -> Self {
        let (lw, len, v, road): (f64, f64, f64, RoadStyle) = match scale {
            Scale::Tenth => (0.8, 40.0, 1.5, RoadStyle::f1tenth()),
            Scale::Full => (3.6, 400.0, 15.0, full_size_style()),
        };
        let n = (len / (lw / 4.0)).ceil() as usize;
        let centerline = (0..=n)
            .map(|i| [-2.0 * lw + (len + 2.0 * lw) * i as f64 / n as f64, 0.0])
            .collect();
        Self {
            name: "straight".into(),
            description: format!(
                "single-lane straight road, {len} m, lane {lw} m, start 0.2 lane widths left of the centre"
            ),
            scale,
            centerline,
            closed: false,
            road,
            speed: SpeedProfile::Constant(v),
            duration_s: 20.0,
            initial: InitialState {
                s: 2.0 * lw,
                e_y: 0.2 * lw,
                ..InitialState::default()
            },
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
