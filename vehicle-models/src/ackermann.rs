//! Ackermann steering geometry: left/right front wheel angles from the
//! bicycle (single-track) steering angle and back, and turning radius.
//!
//! # Convention
//!
//! Angles in rad, positive **left** (counter-clockwise seen from above, ISO
//! frame). The bicycle angle `δ` is the angle of a virtual wheel at the
//! centre of the front axle (ROS `ackermann_msgs` convention), wheelbase `L`
//! and front track width `W` in metres. With ideal Ackermann geometry all
//! wheel axes meet at one point on the rear-axle line, which gives
//!
//! ```text
//! cot δ_left  = cot δ − W / (2L)
//! cot δ_right = cot δ + W / (2L)
//! ```
//!
//! so `cot δ_right − cot δ_left = W/L`, i.e. `cot δ_out − cot δ_in = W/L`
//! for the outer and inner wheel magnitudes in either turn direction. In a
//! left turn (`δ > 0`) the left wheel is the inner one and turns more. The
//! formulas are evaluated in the equivalent sine/cosine form
//! `δ_left = atan2(sin δ, cos δ − (W/2L) sin δ)` which is exact at `δ = 0`
//! (both wheels 0) and has no division by zero.

use crate::{VehicleError, VehicleParams};

/// Front wheel steering angles, rad, positive left.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelAngles {
    /// Left front wheel angle, rad.
    pub left: f64,
    /// Right front wheel angle, rad.
    pub right: f64,
}

/// Ideal Ackermann geometry of a front-steered car.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ackermann {
    /// Wheelbase `L`, m (> 0).
    pub wheelbase: f64,
    /// Front track width `W`, m (≥ 0; 0 reduces to the bicycle).
    pub track_width: f64,
}

impl Default for Ackermann {
    /// f1tenth geometry (L = 0.3302 m, W = 0.2 m).
    fn default() -> Self {
        let p = VehicleParams::f1tenth();
        Ackermann {
            wheelbase: p.wheelbase(),
            track_width: p.track_width,
        }
    }
}

/// Relative tolerance of the consistency check in [`Ackermann::bicycle_angle`].
const CONSISTENCY_TOL: f64 = 1e-9;

impl Ackermann {
    /// Geometry with wheelbase `wheelbase` (m, finite, > 0) and front track
    /// `track_width` (m, finite, ≥ 0). Errors: [`VehicleError::InvalidParameter`].
    pub fn new(wheelbase: f64, track_width: f64) -> Result<Self, VehicleError> {
        let a = Ackermann {
            wheelbase,
            track_width,
        };
        a.validate()?;
        Ok(a)
    }

    /// Geometry from vehicle parameters (`l_f + l_r`, `track_width`).
    pub fn from_params(p: &VehicleParams) -> Result<Self, VehicleError> {
        Ackermann::new(p.wheelbase(), p.track_width)
    }

    /// Checks the ranges documented on the fields.
    pub fn validate(&self) -> Result<(), VehicleError> {
        if !self.wheelbase.is_finite() || self.wheelbase <= 0.0 {
            return Err(VehicleError::InvalidParameter {
                name: "wheelbase",
                value: self.wheelbase,
                reason: "must be finite and > 0 m",
            });
        }
        if !self.track_width.is_finite() || self.track_width < 0.0 {
            return Err(VehicleError::InvalidParameter {
                name: "track_width",
                value: self.track_width,
                reason: "must be finite and >= 0 m",
            });
        }
        Ok(())
    }

    /// `W / (2L)`.
    fn half_ratio(&self) -> f64 {
        0.5 * self.track_width / self.wheelbase
    }

    /// Left/right wheel angles for bicycle angle `delta` (rad, positive left,
    /// meaningful in (−π/2, π/2)). `delta = 0` gives exactly 0 for both. A
    /// non-finite `delta` gives NaN angles (never panics).
    pub fn wheel_angles(&self, delta: f64) -> WheelAngles {
        let k = self.half_ratio();
        let (s, c) = delta.sin_cos();
        WheelAngles {
            left: s.atan2(c - k * s),
            right: s.atan2(c + k * s),
        }
    }

    /// Bicycle angle (rad) from the two wheel angles (inverse of
    /// [`Ackermann::wheel_angles`]): `cot δ = (cot δ_left + cot δ_right)/2`.
    ///
    /// Errors: [`VehicleError::NonFinite`] for non-finite angles,
    /// [`VehicleError::InvalidParameter`] when the pair violates
    /// `cot δ_right − cot δ_left = W/L` (checked as
    /// `sin(δ_l − δ_r) = (W/L) sin δ_l sin δ_r` to a relative 1e-9).
    pub fn bicycle_angle(&self, left: f64, right: f64) -> Result<f64, VehicleError> {
        if !left.is_finite() || !right.is_finite() {
            return Err(VehicleError::NonFinite {
                what: "wheel angles",
            });
        }
        let (sl, cl) = left.sin_cos();
        let (sr, cr) = right.sin_cos();
        let ratio = 2.0 * self.half_ratio();
        let lhs = sl * cr - cl * sr; // sin(l - r)
        let rhs = ratio * sl * sr;
        if (lhs - rhs).abs() > CONSISTENCY_TOL * (lhs.abs() + rhs.abs() + 1e-12) {
            return Err(VehicleError::InvalidParameter {
                name: "right",
                value: right,
                reason: "wheel angles inconsistent with Ackermann geometry (cot r - cot l != W/L)",
            });
        }
        // tan δ = 2 sin l sin r / sin(l + r), folded into (−π/2, π/2].
        let mut d = (2.0 * sl * sr).atan2(sl * cr + cl * sr);
        let half_pi = std::f64::consts::FRAC_PI_2;
        if d > half_pi {
            d -= std::f64::consts::PI;
        } else if d < -half_pi {
            d += std::f64::consts::PI;
        }
        Ok(d)
    }

    /// Signed turning radius of the rear-axle centre, m, for bicycle angle
    /// `delta` (rad): `R = L / tan δ`, positive for left turns; `+∞` for
    /// `δ = 0` (also for `−0.0`).
    pub fn turning_radius(&self, delta: f64) -> f64 {
        if delta == 0.0 {
            return f64::INFINITY;
        }
        let (s, c) = delta.sin_cos();
        self.wheelbase * c / s
    }

    /// Path curvature of the rear-axle centre, 1/m: `tan δ / L` (0 for δ = 0).
    pub fn curvature(&self, delta: f64) -> f64 {
        delta.tan() / self.wheelbase
    }
}
