//! Linear lateral-error (path-tracking) model of Rajamani, *Vehicle Dynamics
//! and Control*, §2.5, with the per-axle cornering stiffnesses `C_f`, `C_r`
//! (N/rad) in place of Rajamani's `2 C_αf`, `2 C_αr`.
//!
//! State `x = [e_y, ė_y, e_ψ, ė_ψ]` (m, m/s, rad, rad/s): lateral offset of
//! the CoG from the path (left positive), its rate, heading error
//! `ψ − ψ_des` and its rate. Inputs `u = [δ, ψ̇_des]`: front steering angle
//! (rad) and the desired yaw rate `ψ̇_des = v_x κ` (rad/s) of the path, a
//! known disturbance. At constant speed `v_x`:
//!
//! ```text
//! ẋ = A x + B δ + E ψ̇_des
//! A = [0  1                    0            0
//!      0  −(C_f+C_r)/(m v_x)   (C_f+C_r)/m  (−C_f l_f + C_r l_r)/(m v_x)
//!      0  0                    0            1
//!      0  −(C_f l_f − C_r l_r)/(I_z v_x)  (C_f l_f − C_r l_r)/I_z  −(C_f l_f² + C_r l_r²)/(I_z v_x)]
//! B = [0, C_f/m, 0, C_f l_f/I_z]ᵀ
//! E = [0, −(C_f l_f − C_r l_r)/(m v_x) − v_x, 0, −(C_f l_f² + C_r l_r²)/(I_z v_x)]ᵀ
//! ```

use nalgebra::{Matrix4, SMatrix, SVector, Vector4};

use super::linear::check_speed;
use super::try_derivatives;
use crate::{Model, VehicleError, VehicleParams};

/// Index of the lateral offset `e_y` (m, left of the path positive).
pub const E_Y: usize = 0;
/// Index of the lateral offset rate `ė_y` (m/s).
pub const E_Y_DOT: usize = 1;
/// Index of the heading error `e_ψ = ψ − ψ_des` (rad).
pub const E_PSI: usize = 2;
/// Index of the heading error rate `ė_ψ` (rad/s).
pub const E_PSI_DOT: usize = 3;
/// Input index of the steering angle `δ` (rad).
pub const U_DELTA: usize = 0;
/// Input index of the desired yaw rate `ψ̇_des = v_x κ` (rad/s).
pub const U_YAW_RATE_DES: usize = 1;

/// Rajamani lateral-error model at fixed speed, `Model<4, 2>` with
/// `u = [δ, ψ̇_des]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralErrorModel {
    params: VehicleParams,
    v_x: f64,
    a: Matrix4<f64>,
    b: Vector4<f64>,
    e: Vector4<f64>,
}

impl LateralErrorModel {
    /// Builds the model for longitudinal speed `v_x` (m/s).
    ///
    /// # Errors
    /// The error of [`VehicleParams::validate`];
    /// [`VehicleError::InvalidParameter`] named `"v_x"` when `v_x` is not
    /// finite or `|v_x| <` [`super::MIN_SPEED`] (the model divides by `v_x`).
    pub fn new(params: VehicleParams, v_x: f64) -> Result<Self, VehicleError> {
        params.validate()?;
        let mut m = Self {
            params,
            v_x,
            a: Matrix4::zeros(),
            b: Vector4::zeros(),
            e: Vector4::zeros(),
        };
        m.set_speed(v_x)?;
        Ok(m)
    }

    /// Changes the speed in place (no allocation); on error the model is unchanged.
    ///
    /// # Errors
    /// As [`Self::new`] for `v_x`.
    pub fn set_speed(&mut self, v_x: f64) -> Result<(), VehicleError> {
        check_speed(v_x)?;
        let p = &self.params;
        let (m, iz, lf, lr) = (p.mass, p.yaw_inertia, p.l_f, p.l_r);
        let (cf, cr) = (p.cornering_stiffness_front, p.cornering_stiffness_rear);
        let a = &mut self.a;
        a.fill(0.0);
        a[(0, 1)] = 1.0;
        a[(1, 1)] = -(cf + cr) / (m * v_x);
        a[(1, 2)] = (cf + cr) / m;
        a[(1, 3)] = (-cf * lf + cr * lr) / (m * v_x);
        a[(2, 3)] = 1.0;
        a[(3, 1)] = -(cf * lf - cr * lr) / (iz * v_x);
        a[(3, 2)] = (cf * lf - cr * lr) / iz;
        a[(3, 3)] = -(cf * lf * lf + cr * lr * lr) / (iz * v_x);
        self.b = Vector4::new(0.0, cf / m, 0.0, cf * lf / iz);
        self.e = Vector4::new(
            0.0,
            -(cf * lf - cr * lr) / (m * v_x) - v_x,
            0.0,
            -(cf * lf * lf + cr * lr * lr) / (iz * v_x),
        );
        self.v_x = v_x;
        Ok(())
    }

    /// The longitudinal speed `v_x` (m/s).
    pub fn v_x(&self) -> f64 {
        self.v_x
    }

    /// The vehicle parameters.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// Continuous-time `(A, B, E)` of `ẋ = A x + B δ + E ψ̇_des`.
    pub fn matrices(&self) -> (Matrix4<f64>, Vector4<f64>, Vector4<f64>) {
        (self.a, self.b, self.e)
    }

    /// [`Model::derivatives`] with a finiteness check.
    ///
    /// # Errors
    /// [`VehicleError::NonFinite`] for a non-finite state, input or result.
    pub fn try_derivatives(
        &self,
        x: &SVector<f64, 4>,
        u: &SVector<f64, 2>,
    ) -> Result<SVector<f64, 4>, VehicleError> {
        try_derivatives(self, x, u)
    }
}

impl Model<4, 2> for LateralErrorModel {
    /// `A x + B δ + E ψ̇_des`.
    fn derivatives(&self, x: &SVector<f64, 4>, u: &SVector<f64, 2>) -> SVector<f64, 4> {
        self.a * x + self.b * u[U_DELTA] + self.e * u[U_YAW_RATE_DES]
    }

    /// `(A, [B E])` (constant).
    fn jacobians(
        &self,
        _x: &SVector<f64, 4>,
        _u: &SVector<f64, 2>,
    ) -> (SMatrix<f64, 4, 4>, SMatrix<f64, 4, 2>) {
        let mut bu = SMatrix::<f64, 4, 2>::zeros();
        bu.set_column(U_DELTA, &self.b);
        bu.set_column(U_YAW_RATE_DES, &self.e);
        (self.a, bu)
    }
}
