//! Speed planning: a curvature- and friction-limited speed profile along a
//! road, the same for every controller.
//!
//! Given a wish `v_target(s)` (a constant or a `(s, v)` table, m/s), the
//! road's curvature `κ(s)` (1/m, from the scenario's own reference path) and
//! the car's friction coefficient `μ`, [`SpeedPlan::plan`] returns the
//! fastest profile `v(s) ≤ v_target(s)` that keeps the car inside a friction
//! ellipse:
//!
//! ```text
//! a_total = friction_use · μ · g                      (g = 9.81 m/s²)
//! a_y = v² |κ| ≤ a_y,max = min(lat_accel_max, a_total)
//! a_x ≤ min(accel_max, a_total √(1 − (a_y / a_total)²))     accelerating
//! −a_x ≤ min(decel_max, a_total √(1 − (a_y / a_total)²))    braking
//! ```
//!
//! and that keeps the steering rate a curvature change asks for within a
//! share of the car's steering-rate limit (`δ = atan(L κ)`, so
//! `δ̇ = L v κ' / (1 + L² κ²)` with `κ' = dκ/ds`):
//!
//! ```text
//! v ≤ steer_rate_use · δ̇_max · (1 + L² κ²) / (L |κ'|)
//! ```
//!
//! by the classical forward–backward pass on a grid of spacing `h`
//! (`v_{k+1}² ≤ v_k² + 2 a_x h` forward, `v_k² ≤ v_{k+1}² + 2 a_brake h`
//! backward, each with the ellipse's longitudinal share at point `k`), after
//! the pointwise limits `v ≤ min(v_target, √(a_y,max / |κ|), v_rate)`, where
//! `|κ|` at a grid point is the largest curvature magnitude within ±h (the
//! two intervals the table interpolates over) and `|κ'|` the largest of the
//! four half-step differences there (five samples; the rate limit's
//! `1 + L² κ²` takes κ at the point itself).
//! On a closed track the passes start at the lap's slowest point and wrap,
//! which gives the exact periodic profile (a constant speed at the lap's
//! minimum is always feasible, so the slowest point keeps its limit).
//!
//! The closed loop follows the profile with a P loop (`testbed::sim`), which
//! lags a ramp by `1/speed_kp` (0.5 s by default). So that braking happens
//! *before* a bend and not in it, the profile handed to the loop is the
//! planned one looking ahead by `lead_s`: `v_cmd(s) = min v(σ)` over
//! `σ ∈ [s, s + lead_s · v(s)]`. The result is a `(s, v)` table
//! ([`SpeedProfile::Table`]), dropping points that linear interpolation
//! reproduces to 1 mm/s.
//!
//! In a scenario file: `speed = { target = 7.5 }` (any field below may be
//! given; defaults as in [`SpeedPlan::default`]); `target` may also be a
//! table `[[s, v], ...]` (a ramp: the plan then caps the ramp by the limits).
//!
//! ```
//! use testbed::scenario::{Scale, Scenario};
//! use testbed::speed_plan::SpeedPlan;
//! let sc = Scenario::builtin("monosim-track", Scale::Full).unwrap();
//! let plan = SpeedPlan { target: 7.5.into(), ..SpeedPlan::default() };
//! let profile = plan.plan(&sc.path().unwrap(), &sc.vehicle()).unwrap();
//! // Slower than 7.5 m/s in the tightest bend (R = 4.92 m), 7.5 on the straights.
//! let v_min = (0..356).map(|s| profile.at(s as f64)).fold(f64::INFINITY, f64::min);
//! assert!(v_min < 5.0 && profile.nominal() > 7.4);
//! ```

use serde::{Deserialize, Serialize};
use vehicle_models::params::GRAVITY;
use vehicle_models::{Path, VehicleParams};

use crate::scenario::{interp_table, SpeedProfile};
use crate::TestbedError;

/// The wished speed of a [`SpeedPlan`]: a constant (m/s) or a table
/// `[[s, v], ...]` (m, m/s; `s` strictly increasing, constant beyond the
/// ends).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    untagged,
    expecting = "a target speed in m/s (number) or a table [[s, v], ...]"
)]
pub enum PlanTarget {
    /// The same wish everywhere, m/s.
    Constant(f64),
    /// Piecewise-linear wish in arc length.
    Table(Vec<[f64; 2]>),
}

impl From<f64> for PlanTarget {
    fn from(v: f64) -> Self {
        Self::Constant(v)
    }
}

impl PlanTarget {
    /// The wish at arc length `s` (m), m/s.
    pub fn at(&self, s: f64) -> f64 {
        match self {
            Self::Constant(v) => *v,
            Self::Table(t) => {
                let pairs: Vec<(f64, f64)> = t.iter().map(|p| (p[0], p[1])).collect();
                interp_table(&pairs, s).unwrap_or(f64::NAN)
            }
        }
    }

    /// The largest wished speed, m/s.
    pub fn max(&self) -> f64 {
        match self {
            Self::Constant(v) => *v,
            Self::Table(t) => t.iter().fold(f64::NEG_INFINITY, |m, p| m.max(p[1])),
        }
    }
}

/// A curvature- and friction-limited speed plan (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedPlan {
    /// The wished speed, m/s (> 0): a constant or a `[[s, v], ...]` table.
    pub target: PlanTarget,
    /// Fraction of the friction limit `μ g` the plan may use for the total
    /// (lateral and longitudinal) acceleration, in (0, 1].
    #[serde(default = "default_friction_use")]
    pub friction_use: f64,
    /// Cap on the lateral acceleration, m/s² (> 0); `None`: only
    /// `friction_use · μ · g`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lat_accel_max: Option<f64>,
    /// Largest planned acceleration, m/s² (> 0).
    #[serde(default = "default_accel")]
    pub accel_max: f64,
    /// Largest planned deceleration magnitude, m/s² (> 0).
    #[serde(default = "default_decel")]
    pub decel_max: f64,
    /// Fraction of the car's steering-rate limit that the curvature
    /// changes of the road may ask for at the planned speed, in (0, 1].
    #[serde(default = "default_steer_rate_use")]
    pub steer_rate_use: f64,
    /// Look-ahead for the speed loop's lag, s (≥ 0; module docs).
    #[serde(default = "default_lead")]
    pub lead_s: f64,
    /// Slowest planned speed, m/s (> 0): where the limits ask for less, the
    /// plan still asks for this (a road tighter than `v_min² / a_y,max`).
    #[serde(default = "default_v_min")]
    pub v_min: f64,
}

fn default_friction_use() -> f64 {
    0.4
}
fn default_accel() -> f64 {
    1.5
}
fn default_decel() -> f64 {
    2.0
}
fn default_steer_rate_use() -> f64 {
    0.5
}
fn default_lead() -> f64 {
    0.5
}
fn default_v_min() -> f64 {
    0.3
}

impl Default for SpeedPlan {
    /// Target 1.5 m/s (the 1:10 nominal speed), 40 % of the friction limit
    /// (4.1 m/s² at μ = 1.0489), accelerate at ≤ 1.5 m/s², brake at
    /// ≤ 2 m/s² (both below the closed loop's 3 m/s² clamp), curvature
    /// changes at up to half the steering-rate limit, a 0.5 s lead
    /// (`1 / speed_kp` of `SimConfig::default`), never below 0.3 m/s.
    fn default() -> Self {
        Self {
            target: PlanTarget::Constant(1.5),
            friction_use: default_friction_use(),
            lat_accel_max: None,
            accel_max: default_accel(),
            decel_max: default_decel(),
            steer_rate_use: default_steer_rate_use(),
            lead_s: default_lead(),
            v_min: default_v_min(),
        }
    }
}

/// Most grid points of one plan.
const MAX_POINTS: usize = 1_000_000;

impl SpeedPlan {
    /// Checks every field's documented range.
    pub fn validate(&self) -> Result<(), TestbedError> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(TestbedError::config(format!(
                    "speed plan: {name} must be finite and > 0, got {v}"
                )))
            }
        };
        match &self.target {
            PlanTarget::Constant(v) => pos("target", *v)?,
            PlanTarget::Table(t) => {
                if t.is_empty() {
                    return Err(TestbedError::config("speed plan: target table is empty"));
                }
                for p in t {
                    if !p[0].is_finite() {
                        return Err(TestbedError::config(format!(
                            "speed plan: target table s = {} must be finite",
                            p[0]
                        )));
                    }
                    pos("target table speed", p[1])?;
                }
                if !t.windows(2).all(|w| w[1][0] > w[0][0]) {
                    return Err(TestbedError::config(
                        "speed plan: target table s values must be strictly increasing",
                    ));
                }
            }
        }
        pos("friction_use", self.friction_use)?;
        if self.friction_use > 1.0 {
            return Err(TestbedError::config(format!(
                "speed plan: friction_use must be ≤ 1, got {}",
                self.friction_use
            )));
        }
        pos("steer_rate_use", self.steer_rate_use)?;
        if self.steer_rate_use > 1.0 {
            return Err(TestbedError::config(format!(
                "speed plan: steer_rate_use must be ≤ 1, got {}",
                self.steer_rate_use
            )));
        }
        if let Some(a) = self.lat_accel_max {
            pos("lat_accel_max", a)?;
        }
        pos("accel_max", self.accel_max)?;
        pos("decel_max", self.decel_max)?;
        pos("v_min", self.v_min)?;
        if !(self.lead_s.is_finite() && self.lead_s >= 0.0) {
            return Err(TestbedError::config(format!(
                "speed plan: lead_s must be finite and ≥ 0, got {}",
                self.lead_s
            )));
        }
        Ok(())
    }

    /// Total acceleration budget `friction_use · μ · g` of the car, m/s².
    pub fn total_accel(&self, vehicle: &VehicleParams) -> f64 {
        self.friction_use * vehicle.mu * GRAVITY
    }

    /// Lateral acceleration limit `min(lat_accel_max, friction_use μ g)`, m/s².
    pub fn lat_accel(&self, vehicle: &VehicleParams) -> f64 {
        let a = self.total_accel(vehicle);
        self.lat_accel_max.map_or(a, |c| c.min(a))
    }

    /// The fastest speed allowed by the lateral limit on a curvature of
    /// magnitude `kappa` (1/m) with this plan's wish `target` (m/s), m/s.
    pub fn curve_speed(&self, vehicle: &VehicleParams, kappa: f64, target: f64) -> f64 {
        let k = kappa.abs();
        let v = if k > 0.0 {
            (self.lat_accel(vehicle) / k).sqrt()
        } else {
            f64::INFINITY
        };
        v.min(target).max(self.v_min.min(target))
    }

    /// The fastest speed at which a curvature of magnitude `kappa` (1/m)
    /// changing at `dkappa` (1/m², magnitude) keeps the steering rate within
    /// `steer_rate_use` of the car's limit, m/s (infinity for `dkappa = 0`).
    pub fn rate_speed(&self, vehicle: &VehicleParams, kappa: f64, dkappa: f64) -> f64 {
        let l = vehicle.wheelbase();
        let d = dkappa.abs();
        if d > 0.0 {
            self.steer_rate_use * vehicle.steer_rate_max * (1.0 + (l * kappa).powi(2)) / (l * d)
        } else {
            f64::INFINITY
        }
    }

    /// The planned profile on `path` for the car `vehicle` (module docs):
    /// grid spacing `h = min(0.25 m × wheelbase / 0.33 m, length / 64)`.
    /// Errors: [`TestbedError::InvalidConfig`] for an invalid plan, a path
    /// of no length or one needing more than 10⁶ grid points.
    pub fn plan(&self, path: &Path, vehicle: &VehicleParams) -> Result<SpeedProfile, TestbedError> {
        self.validate()?;
        let len = path.length();
        if !(len.is_finite() && len > 0.0) {
            return Err(TestbedError::config(format!(
                "speed plan: path length must be finite and > 0 m, got {len}"
            )));
        }
        let h0 = (0.25 * vehicle.wheelbase() / 0.33).min(len / 64.0);
        let n_f = (len / h0).ceil();
        if !(n_f.is_finite() && n_f <= MAX_POINTS as f64) {
            return Err(TestbedError::config(format!(
                "speed plan: {len} m road needs {n_f} grid points, more than {MAX_POINTS}"
            )));
        }
        let n = (n_f as usize).max(2);
        let h = len / n as f64;
        let closed = path.is_closed();
        // Grid points: n on a closed lap (the last one wraps to the first),
        // n + 1 on an open road.
        let m = if closed { n } else { n + 1 };
        let s_of = |k: usize| h * k as f64;
        let clamp = |q: f64| if closed { q } else { q.clamp(0.0, len) };
        // (max |κ|, |κ| at s, max |κ'|) over [s − h, s + h], the two
        // intervals the table interpolates over from this point.
        let kappa_at = |s: f64| {
            let q = [-1.0, -0.5, 0.0, 0.5, 1.0].map(|f| path.sample(clamp(s + f * h)).curvature);
            let k = q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let dk = q.windows(2).fold(0.0f64, |m, w| m.max((w[1] - w[0]).abs())) / (0.5 * h);
            (k, q[2].abs(), dk)
        };
        let kk: Vec<(f64, f64, f64)> = (0..m).map(|k| kappa_at(s_of(k))).collect();
        let kappa: Vec<f64> = kk.iter().map(|p| p.0).collect();
        let mut v: Vec<f64> = (0..m)
            .map(|k| {
                let (kap, here, dk) = kk[k];
                let target = self.target.at(s_of(k));
                let rate = self.rate_speed(vehicle, here, dk);
                self.curve_speed(vehicle, kap, target.min(rate))
            })
            .collect();
        let a_tot = self.total_accel(vehicle);
        // Longitudinal share of the friction ellipse at speed `vk`, curvature `kk`.
        let share = |vk: f64, kk: f64| {
            let r = (vk * vk * kk / a_tot).min(1.0);
            a_tot * (1.0 - r * r).max(0.0).sqrt()
        };
        let start = if closed {
            (0..m).min_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap_or(0)
        } else {
            0
        };
        let steps = if closed { m } else { m - 1 };
        // Forward pass (accelerating), then backward (braking).
        for i in 0..steps {
            let k = (start + i) % m;
            let k1 = (k + 1) % m;
            let a = self.accel_max.min(share(v[k], kappa[k]));
            v[k1] = v[k1].min((v[k] * v[k] + 2.0 * a * h).sqrt());
        }
        let end = if closed { start } else { m - 1 };
        for i in 0..steps {
            let k1 = (end + m - i) % m;
            let k = (k1 + m - 1) % m;
            let a = self.decel_max.min(share(v[k1], kappa[k1]));
            v[k] = v[k].min((v[k1] * v[k1] + 2.0 * a * h).sqrt());
        }
        // Lead for the speed loop's lag.
        let cmd: Vec<f64> = (0..m)
            .map(|k| {
                let ahead = (self.lead_s * v[k] / h).ceil() as usize;
                (0..=ahead)
                    .filter_map(|j| {
                        let i = k + j;
                        if closed {
                            Some(v[i % m])
                        } else {
                            v.get(i).copied()
                        }
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        let mut pts: Vec<(f64, f64)> = (0..m).map(|k| (s_of(k), cmd[k])).collect();
        if closed {
            // Close the table at the lap length so that s in [0, len) is covered.
            pts.push((len, cmd[0]));
        }
        Ok(SpeedProfile::Table(thin(&pts, 1e-3)))
    }
}

/// Longest run of points one kept segment may replace (bounds the cost).
const MAX_THIN_RUN: usize = 512;

/// Drops the points of a piecewise-linear table that the line between the
/// kept neighbours reproduces within `tol` (greedy, first and last kept).
fn thin(pts: &[(f64, f64)], tol: f64) -> Vec<(f64, f64)> {
    let Some(&first) = pts.first() else {
        return Vec::new();
    };
    let mut out = vec![first];
    let mut anchor = 0;
    let mut k = 1;
    while k < pts.len() {
        // Extend the segment anchor..=k+1 while every point between is on it.
        let next = k + 1;
        if next < pts.len() && next - anchor <= MAX_THIN_RUN {
            let (s0, v0) = pts[anchor];
            let (s1, v1) = pts[next];
            let fits = pts[anchor + 1..next].iter().all(|&(s, v)| {
                let f = (s - s0) / (s1 - s0);
                (v0 + f * (v1 - v0) - v).abs() <= tol
            });
            if fits {
                k = next;
                continue;
            }
        }
        out.push(pts[k]);
        anchor = k;
        k += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thin_keeps_corners_and_ends() {
        let pts: Vec<(f64, f64)> = (0..=10)
            .map(|i| (i as f64, if i <= 5 { i as f64 } else { 10.0 - i as f64 }))
            .collect();
        assert_eq!(thin(&pts, 1e-9), vec![(0.0, 0.0), (5.0, 5.0), (10.0, 0.0)]);
        assert_eq!(thin(&pts[..1], 1e-9), vec![(0.0, 0.0)]);
    }
}
