//! CommonRoad kinematic single-track model (KS), reference point: rear axle.
//!
//! State `x = [s_x, s_y, δ, v, ψ]` (m, m, rad, m/s, rad): rear-axle position
//! in the world frame, front-wheel steering angle, speed along the vehicle
//! heading, yaw angle. Input `u = [v_δ, a_long]` (rad/s, m/s²).
//!
//! ```text
//! ṡ_x = v cos ψ,  ṡ_y = v sin ψ,  δ̇ = v_δ,  v̇ = a_long,  ψ̇ = v tan δ / L
//! ```
//! with CommonRoad's input constraints applied to `(v_δ, a_long)` in
//! [`Model::derivatives`] (see [`crate::models`]).

use nalgebra::{SMatrix, SVector};

use super::{acceleration_constraint, steering_constraint, try_derivatives};
use crate::{Model, VehicleError, VehicleParams};

/// Index of the rear-axle x position `s_x` (m, world frame).
pub const SX: usize = 0;
/// Index of the rear-axle y position `s_y` (m, world frame).
pub const SY: usize = 1;
/// Index of the front-wheel steering angle `δ` (rad, left positive).
pub const DELTA: usize = 2;
/// Index of the speed `v` (m/s).
pub const V: usize = 3;
/// Index of the yaw angle `ψ` (rad, counter-clockwise from world x).
pub const PSI: usize = 4;
/// Input index of the steering rate `v_δ` (rad/s).
pub const U_STEER_RATE: usize = 0;
/// Input index of the longitudinal acceleration `a_long` (m/s²).
pub const U_ACCEL: usize = 1;

/// CommonRoad KS model (rear-axle reference), `Model<5, 2>`.
///
/// Uses `l_f + l_r` and the steering/speed/acceleration limits of its
/// [`VehicleParams`]. `new` does not validate: with invalid parameters the
/// derivatives may be non-finite (never a panic); use [`Self::try_new`] to
/// validate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicBicycle {
    /// Vehicle parameters.
    pub params: VehicleParams,
}

impl KinematicBicycle {
    /// Builds the model (no validation).
    pub fn new(params: VehicleParams) -> Self {
        Self { params }
    }

    /// Builds the model after [`VehicleParams::validate`].
    ///
    /// # Errors
    /// The error of [`VehicleParams::validate`].
    pub fn try_new(params: VehicleParams) -> Result<Self, VehicleError> {
        params.validate()?;
        Ok(Self { params })
    }

    /// CommonRoad's input constraints: `[v_δ, a_long]` actually applied at
    /// state `x` (see [`steering_constraint`], [`acceleration_constraint`]).
    pub fn constrain_input(&self, x: &SVector<f64, 5>, u: &SVector<f64, 2>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(
            steering_constraint(x[DELTA], u[U_STEER_RATE], &self.params),
            acceleration_constraint(x[V], u[U_ACCEL], &self.params),
        )
    }

    /// The dynamics with `u` used as is (no input constraints); this is the
    /// function whose Jacobian [`Model::jacobians`] returns.
    pub fn derivatives_unconstrained(
        &self,
        x: &SVector<f64, 5>,
        u: &SVector<f64, 2>,
    ) -> SVector<f64, 5> {
        let l = self.params.wheelbase();
        SVector::<f64, 5>::new(
            x[V] * x[PSI].cos(),
            x[V] * x[PSI].sin(),
            u[U_STEER_RATE],
            u[U_ACCEL],
            x[V] / l * x[DELTA].tan(),
        )
    }

    /// [`Model::derivatives`] with a finiteness check.
    ///
    /// # Errors
    /// [`VehicleError::NonFinite`] for a non-finite state, input or result.
    pub fn try_derivatives(
        &self,
        x: &SVector<f64, 5>,
        u: &SVector<f64, 2>,
    ) -> Result<SVector<f64, 5>, VehicleError> {
        try_derivatives(self, x, u)
    }
}

impl Model<5, 2> for KinematicBicycle {
    /// CommonRoad `vehicle_dynamics_ks`: constrained input, then the KS dynamics.
    fn derivatives(&self, x: &SVector<f64, 5>, u: &SVector<f64, 2>) -> SVector<f64, 5> {
        let uc = self.constrain_input(x, u);
        self.derivatives_unconstrained(x, &uc)
    }

    /// Analytic Jacobians of [`KinematicBicycle::derivatives_unconstrained`].
    fn jacobians(
        &self,
        x: &SVector<f64, 5>,
        _u: &SVector<f64, 2>,
    ) -> (SMatrix<f64, 5, 5>, SMatrix<f64, 5, 2>) {
        let l = self.params.wheelbase();
        let (s, c) = x[PSI].sin_cos();
        let t = x[DELTA].tan();
        let v = x[V];
        let mut a = SMatrix::<f64, 5, 5>::zeros();
        a[(SX, V)] = c;
        a[(SX, PSI)] = -v * s;
        a[(SY, V)] = s;
        a[(SY, PSI)] = v * c;
        a[(PSI, DELTA)] = v * (1.0 + t * t) / l;
        a[(PSI, V)] = t / l;
        let mut b = SMatrix::<f64, 5, 2>::zeros();
        b[(DELTA, U_STEER_RATE)] = 1.0;
        b[(V, U_ACCEL)] = 1.0;
        (a, b)
    }
}
