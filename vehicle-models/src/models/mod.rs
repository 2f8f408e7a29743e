//! Continuous-time vehicle models, each implementing [`Model`] with analytic
//! Jacobians.
//!
//! ```
//! use nalgebra::SVector;
//! use vehicle_models::models::{st, LateralErrorModel, SingleTrack};
//! use vehicle_models::{Model, VehicleParams};
//!
//! // CommonRoad ST (BMW 320i) driving straight at 15 m/s, steering left.
//! let m = SingleTrack::new(VehicleParams::bmw_320i());
//! let mut x = SVector::<f64, 7>::zeros();
//! x[st::V] = 15.0;
//! let f = m.derivatives(&x, &SVector::<f64, 2>::new(0.15, 0.0));
//! assert_eq!(f[st::SX], 15.0);
//! assert_eq!(f[st::DELTA], 0.15);
//!
//! // Lateral-error model at 5 m/s: a left steering angle pushes e_y left.
//! let le = LateralErrorModel::new(VehicleParams::f1tenth(), 5.0)?;
//! let (_a, b, _e) = le.matrices();
//! assert!(b[1] > 0.0 && b[3] > 0.0);
//! # Ok::<(), vehicle_models::VehicleError>(())
//! ```
//!
//! | model | state | input | reference |
//! |---|---|---|---|
//! | [`KinematicBicycle`] | `[s_x, s_y, δ, v, ψ]` | `[v_δ, a_long]` | CommonRoad KS, rear axle |
//! | [`KinematicBicycleCog`] | `[s_x, s_y, δ, v, ψ]` | `[v_δ, a_long]` | CommonRoad KS, centre of gravity |
//! | [`SingleTrack`] | `[s_x, s_y, δ, v, ψ, ψ̇, β]` | `[v_δ, a_long]` | CommonRoad ST |
//! | [`LinearBicycle`] | `[v_y, ψ̇]` | `[δ]` | linear dynamic bicycle |
//! | [`LateralErrorModel`] | `[e_y, ė_y, e_ψ, ė_ψ]` | `[δ, ψ̇_des]` | Rajamani lateral-error model |
//! | [`FrenetKinematic`] | `[s, e_y, e_ψ]` | `[δ, v]` | kinematic bicycle in path coordinates |
//!
//! Units: m, rad, m/s, rad/s, m/s²; ISO frame, angles positive to the left.
//!
//! # CommonRoad input constraints
//!
//! The three CommonRoad models reproduce commonroad-vehicle-models 3.0.2
//! exactly, including its input constraints ([`steering_constraint`],
//! [`acceleration_constraint`]) which are applied inside `derivatives`.
//! Their `jacobians` are the analytic Jacobians of the *unconstrained*
//! dynamics (`derivatives_unconstrained`, the raw input used as is): where a
//! constraint is inactive they equal the Jacobian of `derivatives`; where it
//! saturates (angle/speed limit reached, rate or acceleration clipped) the
//! true Jacobian of `derivatives` would have zero input columns, which is
//! useless for MPC, so the unconstrained one is returned and the MPC is
//! expected to impose the bounds itself.
//!
//! # Non-finite values
//!
//! `derivatives` never panics; a NaN or infinite state or input propagates
//! into a NaN/infinite derivative. Callers that need a check use
//! [`try_derivatives`] (or each model's `try_derivatives` method), which
//! returns [`VehicleError::NonFinite`] instead.

use nalgebra::SVector;

use crate::{Model, VehicleError, VehicleParams};

pub mod frenet;
pub mod ks;
pub mod ks_cog;
pub mod lateral_error;
pub mod linear;
pub mod st;

pub use frenet::FrenetKinematic;
pub use ks::KinematicBicycle;
pub use ks_cog::KinematicBicycleCog;
pub use lateral_error::LateralErrorModel;
pub use linear::LinearBicycle;
pub use st::SingleTrack;

/// Smallest |v_x| (m/s) accepted by the constructors of models that divide by
/// the longitudinal speed ([`LinearBicycle`], [`LateralErrorModel`]).
pub const MIN_SPEED: f64 = 1e-3;

/// Checked derivative: `model.derivatives(x, u)` after verifying that `x` and
/// `u` are finite, and that the result is finite.
///
/// # Errors
/// [`VehicleError::NonFinite`] with `what` = `"state"`, `"input"` or
/// `"derivative"`.
pub fn try_derivatives<M, const NX: usize, const NU: usize>(
    model: &M,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
) -> Result<SVector<f64, NX>, VehicleError>
where
    M: Model<NX, NU>,
{
    if !x.iter().all(|v| v.is_finite()) {
        return Err(VehicleError::NonFinite { what: "state" });
    }
    if !u.iter().all(|v| v.is_finite()) {
        return Err(VehicleError::NonFinite { what: "input" });
    }
    let f = model.derivatives(x, u);
    if !f.iter().all(|v| v.is_finite()) {
        return Err(VehicleError::NonFinite { what: "derivative" });
    }
    Ok(f)
}

/// CommonRoad `steering_constraints`: the steering rate (rad/s) actually
/// applied for steering angle `delta` (rad) and requested rate `v_delta`.
///
/// Zero when the angle limit `[steer_min, steer_max]` is reached and the
/// request points further outward, otherwise clipped to
/// `[steer_rate_min, steer_rate_max]`. NaN inputs give NaN.
pub fn steering_constraint(delta: f64, v_delta: f64, p: &VehicleParams) -> f64 {
    if (delta <= p.steer_min && v_delta <= 0.0) || (delta >= p.steer_max && v_delta >= 0.0) {
        0.0
    } else if v_delta <= p.steer_rate_min {
        p.steer_rate_min
    } else if v_delta >= p.steer_rate_max {
        p.steer_rate_max
    } else {
        v_delta
    }
}

/// CommonRoad `acceleration_constraints`: the longitudinal acceleration
/// (m/s²) actually applied at speed `v` (m/s) for requested acceleration `a`.
///
/// Zero when the speed limit `[v_min, v_max]` is reached and the request
/// points further outward; otherwise clipped below at `-accel_max` and above
/// at `accel_max` (`accel_max v_switch / v` when `v > v_switch`). NaN inputs
/// give NaN.
pub fn acceleration_constraint(v: f64, a: f64, p: &VehicleParams) -> f64 {
    let pos_limit = if v > p.v_switch {
        p.accel_max * p.v_switch / v
    } else {
        p.accel_max
    };
    if (v <= p.v_min && a <= 0.0) || (v >= p.v_max && a >= 0.0) {
        0.0
    } else if a <= -p.accel_max {
        -p.accel_max
    } else if a >= pos_limit {
        pos_limit
    } else {
        a
    }
}
