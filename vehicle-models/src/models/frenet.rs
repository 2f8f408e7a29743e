//! Kinematic bicycle (rear-axle reference) in path (Frenet) coordinates.
//!
//! State `x = [s, e_y, e_ψ]` (m arc length, m lateral offset left of the
//! path, rad heading error `ψ − θ_path`), input `u = [δ, v]` (rad steering
//! angle, m/s speed). The path curvature `κ` (1/m, left positive) is a model
//! parameter held constant over a call ([`FrenetKinematic::with_curvature`]):
//!
//! ```text
//! ṡ = v cos e_ψ / (1 − κ e_y),  ė_y = v sin e_ψ,  ė_ψ = v tan δ / L − κ ṡ
//! ```
//!
//! # Safe branch
//! At or beyond the centre of curvature (`1 − κ e_y ≤` [`MIN_DENOMINATOR`])
//! the projection onto the path is singular; the denominator is then replaced
//! by [`MIN_DENOMINATOR`] (its derivative with respect to `e_y` by zero), so
//! the result stays finite. Callers should treat such states as invalid.

use nalgebra::{SMatrix, SVector};

use super::try_derivatives;
use crate::{Model, VehicleError, VehicleParams};

/// Index of the arc length `s` (m).
pub const S: usize = 0;
/// Index of the lateral offset `e_y` (m, left of the path positive).
pub const E_Y: usize = 1;
/// Index of the heading error `e_ψ` (rad).
pub const E_PSI: usize = 2;
/// Input index of the steering angle `δ` (rad).
pub const U_DELTA: usize = 0;
/// Input index of the speed `v` (m/s).
pub const U_V: usize = 1;

/// Smallest value of `1 − κ e_y` used (see the module docs).
pub const MIN_DENOMINATOR: f64 = 1e-3;

/// Kinematic Frenet error model, `Model<3, 2>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrenetKinematic {
    /// Vehicle parameters (only the wheelbase `l_f + l_r` is used).
    pub params: VehicleParams,
    /// Path curvature `κ` (1/m, left positive).
    pub curvature: f64,
}

impl FrenetKinematic {
    /// Builds the model with zero curvature (no validation; see
    /// [`Self::try_new`]).
    pub fn new(params: VehicleParams) -> Self {
        Self {
            params,
            curvature: 0.0,
        }
    }

    /// Builds the model after [`VehicleParams::validate`].
    ///
    /// # Errors
    /// The error of [`VehicleParams::validate`].
    pub fn try_new(params: VehicleParams) -> Result<Self, VehicleError> {
        params.validate()?;
        Ok(Self::new(params))
    }

    /// The same model with path curvature `kappa` (1/m).
    pub fn with_curvature(mut self, kappa: f64) -> Self {
        self.curvature = kappa;
        self
    }

    /// [`Model::derivatives`] with a finiteness check (also of the curvature).
    ///
    /// # Errors
    /// [`VehicleError::NonFinite`] for a non-finite state, input, curvature
    /// (`what = "curvature"`) or result.
    pub fn try_derivatives(
        &self,
        x: &SVector<f64, 3>,
        u: &SVector<f64, 2>,
    ) -> Result<SVector<f64, 3>, VehicleError> {
        if !self.curvature.is_finite() {
            return Err(VehicleError::NonFinite { what: "curvature" });
        }
        try_derivatives(self, x, u)
    }

    /// `(1 − κ e_y` clamped below at [`MIN_DENOMINATOR`], whether it was clamped`)`.
    fn denominator(&self, e_y: f64) -> (f64, bool) {
        let d = 1.0 - self.curvature * e_y;
        if d <= MIN_DENOMINATOR {
            (MIN_DENOMINATOR, true)
        } else {
            (d, false)
        }
    }
}

impl Model<3, 2> for FrenetKinematic {
    fn derivatives(&self, x: &SVector<f64, 3>, u: &SVector<f64, 2>) -> SVector<f64, 3> {
        let k = self.curvature;
        let l = self.params.wheelbase();
        let (d, _) = self.denominator(x[E_Y]);
        let v = u[U_V];
        let (se, ce) = x[E_PSI].sin_cos();
        let s_dot = v * ce / d;
        SVector::<f64, 3>::new(s_dot, v * se, v * u[U_DELTA].tan() / l - k * s_dot)
    }

    /// Analytic Jacobians (with the clamped denominator of the safe branch).
    fn jacobians(
        &self,
        x: &SVector<f64, 3>,
        u: &SVector<f64, 2>,
    ) -> (SMatrix<f64, 3, 3>, SMatrix<f64, 3, 2>) {
        let k = self.curvature;
        let l = self.params.wheelbase();
        let (d, clamped) = self.denominator(x[E_Y]);
        let v = u[U_V];
        let (se, ce) = x[E_PSI].sin_cos();
        let t = u[U_DELTA].tan();
        // ∂ṡ/∂e_y = v cos e_ψ κ / d², ∂ṡ/∂e_ψ = −v sin e_ψ / d, ∂ṡ/∂v = cos e_ψ / d
        let ds_dey = if clamped { 0.0 } else { v * ce * k / (d * d) };
        let ds_depsi = -v * se / d;
        let ds_dv = ce / d;
        let mut a = SMatrix::<f64, 3, 3>::zeros();
        a[(S, E_Y)] = ds_dey;
        a[(S, E_PSI)] = ds_depsi;
        a[(E_Y, E_PSI)] = v * ce;
        a[(E_PSI, E_Y)] = -k * ds_dey;
        a[(E_PSI, E_PSI)] = -k * ds_depsi;
        let mut b = SMatrix::<f64, 3, 2>::zeros();
        b[(S, U_V)] = ds_dv;
        b[(E_Y, U_V)] = se;
        b[(E_PSI, U_DELTA)] = v * (1.0 + t * t) / l;
        b[(E_PSI, U_V)] = t / l - k * ds_dv;
        (a, b)
    }
}
