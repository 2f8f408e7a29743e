//! Linearised, exactly discretised prediction models (one stage at a time).
//!
//! Each stage is `x_{k+1} = A_k x_k + B_k δ_k + w_k`, where `w_k` is the
//! zero-order-hold image of the known curvature term (treated as an extra
//! input column held at 1, so it goes through the same exact ZOH).

use crate::controller::VehicleState;
use crate::MpcError;
use nalgebra::{SMatrix, SVector};
use vehicle_models::discretize::zoh;
use vehicle_models::models::LateralErrorModel;
use vehicle_models::{FrenetPose, VehicleParams};

/// One discrete stage of the prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stage<const NX: usize> {
    /// State transition `A_k`.
    pub a: SMatrix<f64, NX, NX>,
    /// Steering input column `B_k`, state units per radian.
    pub b: SVector<f64, NX>,
    /// Known affine term (curvature / feedforward), state units.
    pub w: SVector<f64, NX>,
    /// Steering feedforward of the stage, radians.
    pub delta_ref: f64,
    /// Stage duration, seconds.
    pub dt: f64,
}

impl<const NX: usize> Default for Stage<NX> {
    fn default() -> Self {
        Self {
            a: SMatrix::identity(),
            b: SVector::zeros(),
            w: SVector::zeros(),
            delta_ref: 0.0,
            dt: 0.0,
        }
    }
}

/// What the MPC engine needs from a prediction model.
pub(crate) trait ErrorModel<const NX: usize> {
    /// Index of `e_y` in the state.
    const EY: usize;
    /// Index of `e_ψ` in the state.
    const EPSI: usize;
    /// Discrete stage at speed `v` (m/s, already floored), curvature `kappa`
    /// (1/m), duration `dt` (s).
    fn stage(&mut self, v: f64, kappa: f64, dt: f64) -> Result<Stage<NX>, MpcError>;
    /// Diagonal of the stage state weight.
    fn q_diag(w: &super::MpcWeights) -> SVector<f64, NX>;
    /// Reference (equilibrium) state at the given feedforward steering.
    fn x_ref(delta_ref: f64) -> SVector<f64, NX>;
    /// Initial state from the Frenet pose and the measured state; `v` is the
    /// speed used by the model.
    fn initial_state(pose: &FrenetPose, st: &VehicleState, v: f64) -> SVector<f64, NX>;
}

/// Kinematic error model with first-order steering lag.
///
/// ```text
/// ė_y = v e_ψ
/// ė_ψ = v tan(δ)/L − v κ  ≈ v/(L cos²δ_r) δ − v δ_r/(L cos²δ_r),  δ_r = atan(L κ)
/// δ̇   = (δ_cmd − δ)/τ
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicErrorModel {
    /// Wheelbase, metres.
    pub wheelbase: f64,
    /// Steering lag time constant, seconds.
    pub tau: f64,
}

impl KinematicErrorModel {
    /// Continuous `(A, [B w])` at speed `v` and curvature `kappa`, and `δ_ref`.
    pub fn continuous(&self, v: f64, kappa: f64) -> (SMatrix<f64, 3, 3>, SMatrix<f64, 3, 2>, f64) {
        let l = self.wheelbase;
        let delta_r = (l * kappa).atan();
        let c2 = delta_r.cos().powi(2);
        let mut a = SMatrix::<f64, 3, 3>::zeros();
        a[(0, 1)] = v;
        a[(1, 2)] = v / (l * c2);
        a[(2, 2)] = -1.0 / self.tau;
        let mut b = SMatrix::<f64, 3, 2>::zeros();
        b[(2, 0)] = 1.0 / self.tau;
        b[(1, 1)] = -v * delta_r / (l * c2);
        (a, b, delta_r)
    }
}

impl ErrorModel<3> for KinematicErrorModel {
    const EY: usize = 0;
    const EPSI: usize = 1;

    fn stage(&mut self, v: f64, kappa: f64, dt: f64) -> Result<Stage<3>, MpcError> {
        let (a, b, delta_ref) = self.continuous(v, kappa);
        let (ad, bd) = zoh::<3, 2, 5>(&a, &b, dt)?;
        Ok(Stage {
            a: ad,
            b: bd.column(0).into_owned(),
            w: bd.column(1).into_owned(),
            delta_ref,
            dt,
        })
    }

    fn q_diag(w: &super::MpcWeights) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(w.q_ey, w.q_epsi, 0.0)
    }

    fn x_ref(delta_ref: f64) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(0.0, 0.0, delta_ref)
    }

    fn initial_state(pose: &FrenetPose, st: &VehicleState, _v: f64) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(pose.e_y, pose.e_psi, st.steer)
    }
}

/// Dynamic lateral-error model (Rajamani) from `vehicle-models`, with the
/// path yaw rate `ψ̇_des = v κ` folded into the affine term and the
/// feedforward `δ_ref = L κ + K_v v² κ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicErrorModel {
    model: LateralErrorModel,
    wheelbase: f64,
    understeer: f64,
}

impl DynamicErrorModel {
    /// Build for the given parameters (validated).
    pub fn new(params: VehicleParams) -> Result<Self, MpcError> {
        let model = LateralErrorModel::new(params, 1.0)?;
        Ok(Self {
            model,
            wheelbase: params.wheelbase(),
            understeer: params.understeer_gradient(),
        })
    }

    /// Continuous `(A, [B, E v κ])` and `δ_ref` at speed `v`, curvature `kappa`.
    pub fn continuous(
        &mut self,
        v: f64,
        kappa: f64,
    ) -> Result<(SMatrix<f64, 4, 4>, SMatrix<f64, 4, 2>, f64), MpcError> {
        self.model.set_speed(v)?;
        let (a, b, e) = self.model.matrices();
        let mut bw = SMatrix::<f64, 4, 2>::zeros();
        bw.set_column(0, &b);
        bw.set_column(1, &(e * (v * kappa)));
        let delta_ref = self.wheelbase * kappa + self.understeer * v * v * kappa;
        Ok((a, bw, delta_ref))
    }
}

impl ErrorModel<4> for DynamicErrorModel {
    const EY: usize = 0;
    const EPSI: usize = 2;

    fn stage(&mut self, v: f64, kappa: f64, dt: f64) -> Result<Stage<4>, MpcError> {
        let (a, b, delta_ref) = self.continuous(v, kappa)?;
        let (ad, bd) = zoh::<4, 2, 6>(&a, &b, dt)?;
        Ok(Stage {
            a: ad,
            b: bd.column(0).into_owned(),
            w: bd.column(1).into_owned(),
            delta_ref,
            dt,
        })
    }

    fn q_diag(w: &super::MpcWeights) -> SVector<f64, 4> {
        SVector::<f64, 4>::new(w.q_ey, w.q_ey_dot, w.q_epsi, w.q_epsi_dot)
    }

    fn x_ref(_delta_ref: f64) -> SVector<f64, 4> {
        SVector::<f64, 4>::zeros()
    }

    fn initial_state(pose: &FrenetPose, st: &VehicleState, v: f64) -> SVector<f64, 4> {
        // Rajamani: ė_y = v_y + v_x e_ψ, ė_ψ = ψ̇ − v_x κ.
        SVector::<f64, 4>::new(
            pose.e_y,
            st.v_y + v * pose.e_psi,
            pose.e_psi,
            st.yaw_rate - v * pose.curvature,
        )
    }
}
