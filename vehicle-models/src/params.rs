//! Vehicle parameters and presets.
//!
//! Every quantity is SI (kg, m, s, N) and every angle is in radians. Signs
//! follow the ISO vehicle frame (x forward, y left, z up; steering positive
//! to the left).
//!
//! # Cornering stiffness
//!
//! The CommonRoad single-track model uses *normalised* cornering stiffnesses
//! `C_Sf`, `C_Sr` (1/rad, lateral force per unit normal load and per unit
//! friction coefficient). Linear bicycle models use a per-axle stiffness in
//! N/rad. The presets derive the latter from the former with the static axle
//! loads of the CommonRoad ST model (its `a_long = 0` case):
//!
//! ```text
//! F_zf = m g l_r / L,   F_zr = m g l_f / L,   L = l_f + l_r,   g = 9.81 m/s²
//! C_f  = mu * C_Sf * F_zf,   C_r = mu * C_Sr * F_zr          (N/rad, whole axle)
//! ```
//!
//! see [`VehicleParams::derived_cornering_stiffness`]. With this choice the
//! linear dynamic bicycle at `a_long = 0` and small angles has exactly the
//! lateral/yaw dynamics of the CommonRoad ST model.

use serde::{Deserialize, Serialize};

use crate::VehicleError;

/// Gravitational acceleration in m/s², the value CommonRoad uses (`g = 9.81`).
pub const GRAVITY: f64 = 9.81;

/// Physical and actuator parameters of a vehicle (single-track abstraction).
///
/// All fields are SI units; angles in radians, positive to the left. Use the
/// presets ([`VehicleParams::f1tenth`], [`VehicleParams::ford_escort`],
/// [`VehicleParams::bmw_320i`], [`VehicleParams::vw_vanagon`]) and check
/// hand-made values with [`VehicleParams::validate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleParams {
    /// Total vehicle mass in kg (CommonRoad ST uses the total mass `m`).
    pub mass: f64,
    /// Yaw moment of inertia about the vertical axis through the CoG, kg m².
    pub yaw_inertia: f64,
    /// Distance from the centre of gravity to the front axle, m (CommonRoad `a`).
    pub l_f: f64,
    /// Distance from the centre of gravity to the rear axle, m (CommonRoad `b`).
    pub l_r: f64,
    /// Front track width (distance between the front wheel centres), m; used by
    /// Ackermann geometry.
    pub track_width: f64,
    /// Body width, m (lane bounds).
    pub width: f64,
    /// Body length, m.
    pub length: f64,
    /// Tyre–road friction coefficient (dimensionless).
    pub mu: f64,
    /// CommonRoad normalised front cornering stiffness `C_Sf`, 1/rad
    /// (lateral force per unit normal load and unit friction coefficient).
    pub c_sf: f64,
    /// CommonRoad normalised rear cornering stiffness `C_Sr`, 1/rad.
    pub c_sr: f64,
    /// Front-axle linear cornering stiffness `C_f` in N/rad (whole axle, both
    /// tyres), used by the linear models. Presets: `C_f = mu c_sf m g l_r / L`.
    pub cornering_stiffness_front: f64,
    /// Rear-axle linear cornering stiffness `C_r` in N/rad (whole axle).
    /// Presets: `C_r = mu c_sr m g l_f / L`.
    pub cornering_stiffness_rear: f64,
    /// Centre-of-gravity height above ground, m (CommonRoad ST uses the
    /// sprung-mass CoG height `h_s`; it enters the load transfer under
    /// longitudinal acceleration).
    pub cog_height: f64,
    /// Minimum (rightmost, negative) front-wheel steering angle, rad.
    pub steer_min: f64,
    /// Maximum (leftmost, positive) front-wheel steering angle, rad.
    pub steer_max: f64,
    /// Minimum (negative) steering rate, rad/s.
    pub steer_rate_min: f64,
    /// Maximum (positive) steering rate, rad/s.
    pub steer_rate_max: f64,
    /// Minimum longitudinal speed, m/s (negative allows reversing).
    pub v_min: f64,
    /// Maximum longitudinal speed, m/s.
    pub v_max: f64,
    /// CommonRoad switching speed, m/s: above it the positive acceleration is
    /// limited to `accel_max v_switch / v` (engine power limit).
    pub v_switch: f64,
    /// Maximum absolute longitudinal acceleration, m/s².
    pub accel_max: f64,
}

impl Default for VehicleParams {
    /// The F1TENTH 1:10 car ([`VehicleParams::f1tenth`]).
    fn default() -> Self {
        Self::f1tenth()
    }
}

/// CommonRoad 3.0.2 tyre parameter `p_dy1` (`parameters_tire.yaml`), used by
/// its ST model as the friction coefficient `mu` for every vehicle.
const COMMONROAD_P_DY1: f64 = 1.0489;
/// CommonRoad 3.0.2 tyre parameter `p_ky1` (`parameters_tire.yaml`); its ST
/// model uses `C_Sf = C_Sr = -p_ky1 / p_dy1`.
const COMMONROAD_P_KY1: f64 = -21.92;

/// The parts of a CommonRoad parameter YAML file that the ST model uses.
struct CommonRoadYaml {
    l: f64,
    w: f64,
    m: f64,
    a: f64,
    b: f64,
    i_z: f64,
    t_f: f64,
    h_s: f64,
    steer_max: f64,
    steer_v_max: f64,
    v_min: f64,
    v_max: f64,
    v_switch: f64,
    a_max: f64,
}

impl CommonRoadYaml {
    fn into_params(self) -> VehicleParams {
        let mu = COMMONROAD_P_DY1;
        let c_s = -COMMONROAD_P_KY1 / COMMONROAD_P_DY1;
        let mut p = VehicleParams {
            mass: self.m,
            yaw_inertia: self.i_z,
            l_f: self.a,
            l_r: self.b,
            track_width: self.t_f,
            width: self.w,
            length: self.l,
            mu,
            c_sf: c_s,
            c_sr: c_s,
            cornering_stiffness_front: 0.0,
            cornering_stiffness_rear: 0.0,
            cog_height: self.h_s,
            steer_min: -self.steer_max,
            steer_max: self.steer_max,
            steer_rate_min: -self.steer_v_max,
            steer_rate_max: self.steer_v_max,
            v_min: self.v_min,
            v_max: self.v_max,
            v_switch: self.v_switch,
            accel_max: self.a_max,
        };
        let (cf, cr) = p.derived_cornering_stiffness();
        p.cornering_stiffness_front = cf;
        p.cornering_stiffness_rear = cr;
        p
    }
}

impl VehicleParams {
    /// The F1TENTH 1:10 scale car, with the parameters of `f1tenth_gym`
    /// (`m = 3.74 kg`, `I_z = 0.04712 kg m²`, `l_f = 0.15875 m`,
    /// `l_r = 0.17145 m`, `mu = 1.0489`, `C_Sf = 4.718 /rad`,
    /// `C_Sr = 5.4562 /rad`, `h = 0.074 m`, steering ±0.4189 rad, steering
    /// rate ±3.2 rad/s, speed −5…20 m/s, `v_switch = 7.319 m/s`,
    /// `a_max = 9.51 m/s²`, width 0.31 m, length 0.58 m).
    ///
    /// `f1tenth_gym` has no track width; 0.2 m is a nominal assumption for a
    /// 1:10 chassis (only Ackermann wheel angles depend on it). The per-axle
    /// cornering stiffnesses are derived as in the module docs
    /// (≈ 94.3 N/rad front, ≈ 100.9 N/rad rear).
    pub fn f1tenth() -> Self {
        let mut p = Self {
            mass: 3.74,
            yaw_inertia: 0.04712,
            l_f: 0.15875,
            l_r: 0.17145,
            track_width: 0.2,
            width: 0.31,
            length: 0.58,
            mu: 1.0489,
            c_sf: 4.718,
            c_sr: 5.4562,
            cornering_stiffness_front: 0.0,
            cornering_stiffness_rear: 0.0,
            cog_height: 0.074,
            steer_min: -0.4189,
            steer_max: 0.4189,
            steer_rate_min: -3.2,
            steer_rate_max: 3.2,
            v_min: -5.0,
            v_max: 20.0,
            v_switch: 7.319,
            accel_max: 9.51,
        };
        let (cf, cr) = p.derived_cornering_stiffness();
        p.cornering_stiffness_front = cf;
        p.cornering_stiffness_rear = cr;
        p
    }

    /// CommonRoad vehicle 1 (Ford Escort), from `parameters_vehicle1.yaml` of
    /// commonroad-vehicle-models 3.0.2.
    ///
    /// As in CommonRoad's `vehicle_dynamics_st`, `mu = p_dy1 = 1.0489` and
    /// `C_Sf = C_Sr = -p_ky1 / p_dy1 = 21.92 / 1.0489` from the shared tyre
    /// file; `cog_height` is the sprung-mass height `h_s`; `track_width` is
    /// the front track `T_f`.
    pub fn ford_escort() -> Self {
        CommonRoadYaml {
            l: 4.298,
            w: 1.674,
            m: 1225.8878467253344,
            a: 0.88392,
            b: 1.50876,
            i_z: 1538.8533713561394,
            t_f: 1.389888,
            h_s: 0.59436,
            steer_max: 0.91,
            steer_v_max: 0.4,
            v_min: -13.9,
            v_max: 45.8,
            v_switch: 4.755,
            a_max: 11.5,
        }
        .into_params()
    }

    /// CommonRoad vehicle 2 (BMW 320i), from `parameters_vehicle2.yaml` of
    /// commonroad-vehicle-models 3.0.2 (tyre-derived `mu`, `C_Sf`, `C_Sr` as
    /// in [`VehicleParams::ford_escort`]).
    pub fn bmw_320i() -> Self {
        CommonRoadYaml {
            l: 4.508,
            w: 1.61,
            m: 1093.2952334674046,
            a: 1.1561957064,
            b: 1.4227170936,
            i_z: 1791.5995300122856,
            t_f: 1.38684,
            h_s: 0.61373004,
            steer_max: 1.066,
            steer_v_max: 0.4,
            v_min: -13.9,
            v_max: 50.8,
            v_switch: 7.319,
            a_max: 11.5,
        }
        .into_params()
    }

    /// CommonRoad vehicle 3 (VW Vanagon), from `parameters_vehicle3.yaml` of
    /// commonroad-vehicle-models 3.0.2 (tyre-derived `mu`, `C_Sf`, `C_Sr` as
    /// in [`VehicleParams::ford_escort`]).
    pub fn vw_vanagon() -> Self {
        CommonRoadYaml {
            l: 4.569,
            w: 1.844,
            m: 1478.8979637767998,
            a: 1.1507916024,
            b: 1.3211363976000001,
            i_z: 2473.1176915564442,
            t_f: 1.574292,
            h_s: 0.804490644,
            steer_max: 1.023,
            steer_v_max: 0.4,
            v_min: -11.2,
            v_max: 41.7,
            v_switch: 7.824,
            a_max: 11.5,
        }
        .into_params()
    }

    /// Wheelbase `L = l_f + l_r`, m.
    pub fn wheelbase(&self) -> f64 {
        self.l_f + self.l_r
    }

    /// Per-axle linear cornering stiffnesses `(C_f, C_r)` in N/rad derived from
    /// the normalised CommonRoad stiffnesses and the static axle loads:
    /// `C_f = mu c_sf m g l_r / L`, `C_r = mu c_sr m g l_f / L`, `g = 9.81`.
    ///
    /// This does not modify the stored `cornering_stiffness_*` fields.
    pub fn derived_cornering_stiffness(&self) -> (f64, f64) {
        let l = self.wheelbase();
        let fzf = self.mass * GRAVITY * self.l_r / l;
        let fzr = self.mass * GRAVITY * self.l_f / l;
        (self.mu * self.c_sf * fzf, self.mu * self.c_sr * fzr)
    }

    /// Understeer gradient `K_v = m / L (l_r / C_f − l_f / C_r)` in
    /// rad/(m/s²), with the per-axle stiffnesses `cornering_stiffness_*`.
    /// Positive means understeer: steady-state `δ = L κ + K_v a_y`.
    pub fn understeer_gradient(&self) -> f64 {
        self.mass / self.wheelbase()
            * (self.l_r / self.cornering_stiffness_front - self.l_f / self.cornering_stiffness_rear)
    }

    /// Checks that every field is finite and physically meaningful.
    ///
    /// Requires `mass`, `yaw_inertia`, `l_f`, `l_r`, `track_width`, `width`,
    /// `length`, `mu`, `c_sf`, `c_sr`, `cornering_stiffness_front`,
    /// `cornering_stiffness_rear`, `v_switch`, `accel_max` `> 0`,
    /// `cog_height >= 0`, `steer_min < 0 < steer_max`,
    /// `steer_rate_min < 0 < steer_rate_max` and `v_min < v_max`.
    ///
    /// # Errors
    /// [`VehicleError::InvalidParameter`] naming the first offending field.
    pub fn validate(&self) -> Result<(), VehicleError> {
        let fields: [(&'static str, f64); 21] = [
            ("mass", self.mass),
            ("yaw_inertia", self.yaw_inertia),
            ("l_f", self.l_f),
            ("l_r", self.l_r),
            ("track_width", self.track_width),
            ("width", self.width),
            ("length", self.length),
            ("mu", self.mu),
            ("c_sf", self.c_sf),
            ("c_sr", self.c_sr),
            ("cornering_stiffness_front", self.cornering_stiffness_front),
            ("cornering_stiffness_rear", self.cornering_stiffness_rear),
            ("cog_height", self.cog_height),
            ("steer_min", self.steer_min),
            ("steer_max", self.steer_max),
            ("steer_rate_min", self.steer_rate_min),
            ("steer_rate_max", self.steer_rate_max),
            ("v_min", self.v_min),
            ("v_max", self.v_max),
            ("v_switch", self.v_switch),
            ("accel_max", self.accel_max),
        ];
        for (name, value) in fields {
            if !value.is_finite() {
                return Err(VehicleError::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite",
                });
            }
        }
        let positive: [(&'static str, f64); 14] = [
            ("mass", self.mass),
            ("yaw_inertia", self.yaw_inertia),
            ("l_f", self.l_f),
            ("l_r", self.l_r),
            ("track_width", self.track_width),
            ("width", self.width),
            ("length", self.length),
            ("mu", self.mu),
            ("c_sf", self.c_sf),
            ("c_sr", self.c_sr),
            ("cornering_stiffness_front", self.cornering_stiffness_front),
            ("cornering_stiffness_rear", self.cornering_stiffness_rear),
            ("v_switch", self.v_switch),
            ("accel_max", self.accel_max),
        ];
        for (name, value) in positive {
            if value <= 0.0 {
                return Err(VehicleError::InvalidParameter {
                    name,
                    value,
                    reason: "must be > 0",
                });
            }
        }
        let checks: [(bool, &'static str, f64, &'static str); 6] = [
            (
                self.cog_height >= 0.0,
                "cog_height",
                self.cog_height,
                "must be >= 0",
            ),
            (
                self.steer_min < 0.0,
                "steer_min",
                self.steer_min,
                "must be < 0",
            ),
            (
                self.steer_max > 0.0,
                "steer_max",
                self.steer_max,
                "must be > 0",
            ),
            (
                self.steer_rate_min < 0.0,
                "steer_rate_min",
                self.steer_rate_min,
                "must be < 0",
            ),
            (
                self.steer_rate_max > 0.0,
                "steer_rate_max",
                self.steer_rate_max,
                "must be > 0",
            ),
            (
                self.v_min < self.v_max,
                "v_max",
                self.v_max,
                "must be > v_min",
            ),
        ];
        for (ok, name, value, reason) in checks {
            if !ok {
                return Err(VehicleError::InvalidParameter {
                    name,
                    value,
                    reason,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate() {
        for p in [
            VehicleParams::f1tenth(),
            VehicleParams::ford_escort(),
            VehicleParams::bmw_320i(),
            VehicleParams::vw_vanagon(),
        ] {
            assert_eq!(p.validate(), Ok(()));
        }
    }
}
