//! Pure-pursuit lateral controller (Coulter, "Implementation of the pure
//! pursuit path tracking algorithm", CMU-RI-TR-92-01, 1992; Snider 2009 §2.2).
//!
//! # Control law
//!
//! The reference point is the **rear axle** centre
//! `p_r = p − l_r (cos ψ, sin ψ)` (the controller receives the state at the
//! CoG). With the speed-adaptive look-ahead distance
//!
//! ```text
//! L_d = clamp(K v + L_min, L_min, L_max)          (v = max(v_x, 0))
//! ```
//!
//! the goal point `g` is the first path point ahead of the rear axle's
//! projection `s_r` whose Euclidean distance from `p_r` equals `L_d` (found
//! by marching forward in steps of `L_d/8` and bisecting to 1e-12 m of arc
//! length). With `α` the angle between the car's heading and `g − p_r` and
//! `ℓ = |g − p_r|`,
//!
//! ```text
//! δ = atan(2 L sin α / ℓ)
//! ```
//!
//! which is the steering that puts the rear axle on the circle through `p_r`
//! and `g` tangent to the heading; on a circle of radius `R` with the rear
//! axle on it, `δ = atan(L/R)` exactly. Safe branches: when the rear axle is
//! farther than `L_d` from the path, or no path point at distance `L_d` is
//! found within `4 L_d + |e_y|` of arc length (or one lap of a closed path),
//! the goal is `sample(s_r + L_d)`. The output is clamped to the steering
//! limits. Reverse driving is not supported (negative speeds count as 0).
//!
//! [`Diagnostics::e_y`] and [`Diagnostics::e_psi`] are measured at the rear
//! axle (the controller's reference point).

use std::time::Instant;

use crate::pid::{check_step_inputs, fill_diag, non_negative, positive, project};
use crate::{Command, Controller, Diagnostics, MpcError, VehicleState};
use vehicle_models::{Path, VehicleParams};

/// Configuration of [`PurePursuit`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PurePursuitConfig {
    /// Vehicle parameters (`l_r`, wheelbase, steering limits).
    pub vehicle: VehicleParams,
    /// Look-ahead gain `K`, s (look-ahead grows by `K v`).
    pub lookahead_gain: f64,
    /// Minimum look-ahead `L_min`, m (> 0).
    pub lookahead_min: f64,
    /// Maximum look-ahead `L_max`, m (≥ `L_min`).
    pub lookahead_max: f64,
}

impl Default for PurePursuitConfig {
    /// Values for the f1tenth 1:10 car.
    fn default() -> Self {
        PurePursuitConfig {
            vehicle: VehicleParams::f1tenth(),
            lookahead_gain: 0.3,
            lookahead_min: 0.6,
            lookahead_max: 3.0,
        }
    }
}

impl PurePursuitConfig {
    /// Checks the look-ahead parameters and the vehicle.
    ///
    /// # Errors
    /// [`MpcError::InvalidConfig`] naming the field, or [`MpcError::Vehicle`].
    pub fn validate(&self) -> Result<(), MpcError> {
        self.vehicle.validate()?;
        non_negative("lookahead_gain", self.lookahead_gain)?;
        positive("lookahead_min", self.lookahead_min)?;
        positive("lookahead_max", self.lookahead_max)?;
        if self.lookahead_max < self.lookahead_min {
            return Err(MpcError::InvalidConfig(format!(
                "lookahead_max = {} m must be >= lookahead_min = {} m",
                self.lookahead_max, self.lookahead_min
            )));
        }
        Ok(())
    }

    /// Look-ahead distance `clamp(K v + L_min, L_min, L_max)` at speed `v`
    /// (m/s; negative speeds count as 0), m.
    pub fn lookahead(&self, v: f64) -> f64 {
        (self.lookahead_gain * v.max(0.0) + self.lookahead_min)
            .clamp(self.lookahead_min, self.lookahead_max)
    }
}

/// Pure-pursuit controller (see the module docs).
#[derive(Debug, Clone)]
pub struct PurePursuit {
    config: PurePursuitConfig,
    s_hint: Option<f64>,
    goal: [f64; 2],
    lookahead: f64,
    diag: Diagnostics,
}

impl PurePursuit {
    /// Builds the controller after validating `config`.
    ///
    /// # Errors
    /// See [`PurePursuitConfig::validate`].
    pub fn new(config: PurePursuitConfig) -> Result<Self, MpcError> {
        config.validate()?;
        Ok(PurePursuit {
            config,
            s_hint: None,
            goal: [0.0; 2],
            lookahead: 0.0,
            diag: Diagnostics::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PurePursuitConfig {
        &self.config
    }

    /// Goal point of the last step, world frame, m.
    pub fn goal(&self) -> [f64; 2] {
        self.goal
    }

    /// Look-ahead distance of the last step, m.
    pub fn lookahead(&self) -> f64 {
        self.lookahead
    }
}

/// First `s > s0` with `|P(s) − p| ≥ ld` (bisected), or `None`.
fn find_goal(path: &Path, p: [f64; 2], s0: f64, ld: f64, range: f64) -> Option<f64> {
    let dist = |s: f64| {
        let q = path.sample(s);
        (q.x - p[0]).hypot(q.y - p[1])
    };
    let ds = ld / 8.0;
    let n = (range / ds).ceil().min(100_000.0) as usize;
    let mut lo = s0;
    for i in 1..=n {
        let hi = s0 + ds * i as f64;
        if dist(hi) >= ld {
            let mut a = lo;
            let mut b = hi;
            for _ in 0..80 {
                let m = 0.5 * (a + b);
                if dist(m) >= ld {
                    b = m;
                } else {
                    a = m;
                }
                if b - a <= 1e-12 {
                    break;
                }
            }
            return Some(b);
        }
        lo = hi;
    }
    None
}

impl Controller for PurePursuit {
    fn name(&self) -> &'static str {
        "pure_pursuit"
    }

    fn step(&mut self, state: &VehicleState, path: &Path, dt: f64) -> Result<Command, MpcError> {
        let t0 = Instant::now();
        check_step_inputs(state, path, dt)?;
        let c = &self.config;
        let (sn, cs) = state.yaw.sin_cos();
        let pr = [state.x - c.vehicle.l_r * cs, state.y - c.vehicle.l_r * sn];
        let pose = project(path, pr[0], pr[1], state.yaw, self.s_hint)?;
        let ld = c.lookahead(state.v);
        let range = if path.is_closed() {
            path.length()
        } else {
            4.0 * ld + pose.e_y.abs()
        };
        let s_goal = if pose.e_y.abs() >= ld {
            None
        } else {
            find_goal(path, pr, pose.s, ld, range)
        }
        .unwrap_or(pose.s + ld);
        let g = path.sample(s_goal);
        let (dx, dy) = (g.x - pr[0], g.y - pr[1]);
        let chord = dx.hypot(dy);
        let alpha = dy.atan2(dx) - state.yaw;
        let steer = if chord > 0.0 {
            (2.0 * c.vehicle.wheelbase() * alpha.sin() / chord).atan()
        } else {
            0.0
        }
        .clamp(c.vehicle.steer_min, c.vehicle.steer_max);
        if !steer.is_finite() {
            return Err(MpcError::Numerical(
                "pure pursuit: non-finite steering".into(),
            ));
        }
        self.goal = [g.x, g.y];
        self.lookahead = ld;
        self.s_hint = Some(pose.s);
        fill_diag(&mut self.diag, &pose, t0);
        Ok(Command {
            steer,
            speed: None,
            accel: None,
        })
    }

    fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    fn reset(&mut self) {
        self.s_hint = None;
        self.goal = [0.0; 2];
        self.lookahead = 0.0;
        self.diag = Diagnostics::default();
    }
}
