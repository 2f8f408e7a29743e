//! CommonRoad kinematic single-track model with the centre of gravity as
//! reference point (`vehicle_dynamics_ks_cog`, used by the ST model below
//! 0.1 m/s).
//!
//! State `x = [s_x, s_y, δ, v, ψ]` (m, m, rad, m/s, rad): CoG position in the
//! world frame, steering angle, CoG speed, yaw angle. Input
//! `u = [v_δ, a_long]` (rad/s, m/s²). With the kinematic slip angle
//! `β = atan(tan δ · l_r / L)`:
//!
//! ```text
//! ṡ_x = v cos(β + ψ),  ṡ_y = v sin(β + ψ),  δ̇ = v_δ,  v̇ = a_long,
//! ψ̇ = v cos β tan δ / L
//! ```
//! with CommonRoad's input constraints applied in [`Model::derivatives`].
//! The index constants of [`super::ks`] apply.

use nalgebra::{SMatrix, SVector};

use super::ks::{DELTA, PSI, SX, SY, U_ACCEL, U_STEER_RATE, V};
use super::{acceleration_constraint, steering_constraint, try_derivatives};
use crate::{Model, VehicleError, VehicleParams};

/// CommonRoad KS model at the centre of gravity, `Model<5, 2>`.
///
/// `new` does not validate (see [`super::KinematicBicycle`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicBicycleCog {
    /// Vehicle parameters.
    pub params: VehicleParams,
}

impl KinematicBicycleCog {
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

    /// Kinematic slip angle at the CoG, `β = atan(tan δ l_r / L)` (rad).
    pub fn slip_angle(&self, delta: f64) -> f64 {
        (delta.tan() * self.params.l_r / self.params.wheelbase()).atan()
    }

    /// CommonRoad's input constraints (see [`steering_constraint`],
    /// [`acceleration_constraint`]).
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
        let beta = self.slip_angle(x[DELTA]);
        SVector::<f64, 5>::new(
            x[V] * (beta + x[PSI]).cos(),
            x[V] * (beta + x[PSI]).sin(),
            u[U_STEER_RATE],
            u[U_ACCEL],
            x[V] * beta.cos() * x[DELTA].tan() / l,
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

impl Model<5, 2> for KinematicBicycleCog {
    /// CommonRoad `vehicle_dynamics_ks_cog`: constrained input, then the dynamics.
    fn derivatives(&self, x: &SVector<f64, 5>, u: &SVector<f64, 2>) -> SVector<f64, 5> {
        let uc = self.constrain_input(x, u);
        self.derivatives_unconstrained(x, &uc)
    }

    /// Analytic Jacobians of [`KinematicBicycleCog::derivatives_unconstrained`].
    fn jacobians(
        &self,
        x: &SVector<f64, 5>,
        _u: &SVector<f64, 2>,
    ) -> (SMatrix<f64, 5, 5>, SMatrix<f64, 5, 2>) {
        let l = self.params.wheelbase();
        let r = self.params.l_r / l;
        let v = x[V];
        let t = x[DELTA].tan();
        let sec2 = 1.0 + t * t;
        let q = 1.0 + r * r * t * t;
        let beta = (r * t).atan();
        let dbeta = r * sec2 / q;
        let (s, c) = (beta + x[PSI]).sin_cos();
        let mut a = SMatrix::<f64, 5, 5>::zeros();
        a[(SX, DELTA)] = -v * s * dbeta;
        a[(SX, V)] = c;
        a[(SX, PSI)] = -v * s;
        a[(SY, DELTA)] = v * c * dbeta;
        a[(SY, V)] = s;
        a[(SY, PSI)] = v * c;
        // ψ̇ = v t / (L sqrt(1 + r² t²)); d/dt [t (1+r²t²)^(-1/2)] = (1+r²t²)^(-3/2).
        a[(PSI, DELTA)] = v * sec2 / (l * q * q.sqrt());
        a[(PSI, V)] = beta.cos() * t / l;
        let mut b = SMatrix::<f64, 5, 2>::zeros();
        b[(DELTA, U_STEER_RATE)] = 1.0;
        b[(V, U_ACCEL)] = 1.0;
        (a, b)
    }
}
