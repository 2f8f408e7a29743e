//! Linear dynamic bicycle model at constant longitudinal speed.
//!
//! State `x = [v_y, ψ̇]` (m/s lateral velocity of the CoG in the vehicle
//! frame, left positive; rad/s yaw rate), input `u = [δ]` (rad, front
//! steering angle). With per-axle cornering stiffnesses `C_f`, `C_r` (N/rad,
//! `cornering_stiffness_front/rear`) and linear tyres:
//!
//! ```text
//! m (v̇_y + v_x ψ̇) = F_yf + F_yr,   I_z ψ̈ = l_f F_yf − l_r F_yr,
//! F_yf = C_f α_f,  α_f = δ − (v_y + l_f ψ̇)/v_x,
//! F_yr = C_r α_r,  α_r = −(v_y − l_r ψ̇)/v_x.
//! ```

use nalgebra::{Matrix2, Matrix2x1, SMatrix, SVector};

use super::{try_derivatives, MIN_SPEED};
use crate::{Model, VehicleError, VehicleParams};

/// Index of the lateral velocity `v_y` (m/s, vehicle frame, left positive).
pub const V_Y: usize = 0;
/// Index of the yaw rate `ψ̇` (rad/s).
pub const YAW_RATE: usize = 1;

/// Linear dynamic bicycle `ẋ = A x + B δ` at fixed speed `v_x`, `Model<2, 1>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearBicycle {
    params: VehicleParams,
    v_x: f64,
    a: Matrix2<f64>,
    b: Matrix2x1<f64>,
}

impl LinearBicycle {
    /// Builds the model for longitudinal speed `v_x` (m/s; negative = reversing).
    ///
    /// # Errors
    /// The error of [`VehicleParams::validate`];
    /// [`VehicleError::InvalidParameter`] named `"v_x"` when `v_x` is not
    /// finite or `|v_x| <` [`MIN_SPEED`] (the model divides by `v_x`).
    pub fn new(params: VehicleParams, v_x: f64) -> Result<Self, VehicleError> {
        params.validate()?;
        let mut m = Self {
            params,
            v_x,
            a: Matrix2::zeros(),
            b: Matrix2x1::zeros(),
        };
        m.set_speed(v_x)?;
        Ok(m)
    }

    /// Changes the speed in place (no allocation); on error the model is unchanged.
    ///
    /// # Errors
    /// [`VehicleError::InvalidParameter`] named `"v_x"` when `v_x` is not
    /// finite or `|v_x| <` [`MIN_SPEED`].
    pub fn set_speed(&mut self, v_x: f64) -> Result<(), VehicleError> {
        check_speed(v_x)?;
        let p = &self.params;
        let (m, iz, lf, lr) = (p.mass, p.yaw_inertia, p.l_f, p.l_r);
        let (cf, cr) = (p.cornering_stiffness_front, p.cornering_stiffness_rear);
        self.v_x = v_x;
        self.a = Matrix2::new(
            -(cf + cr) / (m * v_x),
            (-lf * cf + lr * cr) / (m * v_x) - v_x,
            (-lf * cf + lr * cr) / (iz * v_x),
            -(lf * lf * cf + lr * lr * cr) / (iz * v_x),
        );
        self.b = Matrix2x1::new(cf / m, lf * cf / iz);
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

    /// Continuous-time `(A, B)` of `ẋ = A x + B δ`.
    pub fn matrices(&self) -> (Matrix2<f64>, Matrix2x1<f64>) {
        (self.a, self.b)
    }

    /// [`Model::derivatives`] with a finiteness check.
    ///
    /// # Errors
    /// [`VehicleError::NonFinite`] for a non-finite state, input or result.
    pub fn try_derivatives(
        &self,
        x: &SVector<f64, 2>,
        u: &SVector<f64, 1>,
    ) -> Result<SVector<f64, 2>, VehicleError> {
        try_derivatives(self, x, u)
    }
}

pub(crate) fn check_speed(v_x: f64) -> Result<(), VehicleError> {
    if !v_x.is_finite() || v_x.abs() < MIN_SPEED {
        return Err(VehicleError::InvalidParameter {
            name: "v_x",
            value: v_x,
            reason: "longitudinal speed must be finite with |v_x| >= 1e-3 m/s",
        });
    }
    Ok(())
}

impl Model<2, 1> for LinearBicycle {
    /// `A x + B δ`.
    fn derivatives(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>) -> SVector<f64, 2> {
        self.a * x + self.b * u
    }

    /// `(A, B)` (constant).
    fn jacobians(
        &self,
        _x: &SVector<f64, 2>,
        _u: &SVector<f64, 1>,
    ) -> (SMatrix<f64, 2, 2>, SMatrix<f64, 2, 1>) {
        (self.a, self.b)
    }
}
