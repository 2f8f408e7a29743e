//! Linearised, exactly discretised prediction models (one stage at a time).
//!
//! Every model is written about its **equilibrium** on a path of constant
//! curvature `κ` at speed `v`: the state `x_ss` (with `e_y = 0`) and the
//! steering `u_ss` that keep the car on that circle. In continuous time
//!
//! ```text
//! ẋ = A (x − x_ss) + B (u − u_ss) + E_d d   =   A x + B u + c + E_d d,   c = −A x_ss − B u_ss
//! ```
//!
//! where `d` are two constant unknown disturbances (offset-free MPC, see
//! [`super::ObserverConfig`]). A stage is the exact zero-order-hold image of
//! that (the affine column `c` and the disturbance columns `E_d` go through
//! the same matrix exponential as `B`), so `x_ss` is an exact fixed point of
//! the discrete stage at `u = u_ss`, `d = 0`. The stage cost penalises
//! `x − x_ss` and `u − u_ss`: the equilibrium is the reference, which is what
//! makes the steady-state lateral error zero on a bend (the curvature
//! feedforward). With a disturbance estimate `d̂` the reference moves to the
//! equilibrium of the disturbed model, still with `e_y = 0`
//! (`StageModel::disturb`).
//!
//! Both models refer the state to the **centre of gravity**, the point
//! `VehicleState` carries (`VehicleState::from_single_track`), so the
//! measured pose and the model agree.

use crate::controller::VehicleState;
use crate::MpcError;
use nalgebra::{Const, DimMin, SMatrix, SVector};
use vehicle_models::discretize::zoh;
use vehicle_models::models::LateralErrorModel;
use vehicle_models::{FrenetPose, VehicleParams};

/// Number of disturbance states of the offset-free formulation.
pub const ND: usize = 2;

/// One discrete stage of the prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stage<const NX: usize> {
    /// State transition `A_k`.
    pub a: SMatrix<f64, NX, NX>,
    /// Steering input column `B_k`, state units per radian.
    pub b: SVector<f64, NX>,
    /// Known affine term (curvature, equilibrium, disturbance estimate), state units.
    pub w: SVector<f64, NX>,
    /// Equilibrium steering of the stage (the input reference), radians.
    pub delta_ref: f64,
    /// Equilibrium state of the stage (`e_y = 0`): the reference of the
    /// state at the end of the stage, state units.
    pub x_ref: SVector<f64, NX>,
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
            x_ref: SVector::zeros(),
            dt: 0.0,
        }
    }
}

/// Continuous-time affine model at one speed and curvature:
/// `ẋ = A x + B u + c + E_d d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Continuous<const NX: usize> {
    /// State matrix `A`, 1/s.
    pub a: SMatrix<f64, NX, NX>,
    /// Steering input column `B`, state units per radian and second.
    pub b: SVector<f64, NX>,
    /// Affine (curvature) term `c`, state units per second.
    pub c: SVector<f64, NX>,
    /// Disturbance input `E_d`, state units per second per disturbance unit.
    pub e_d: SMatrix<f64, NX, ND>,
}

/// A discrete stage with its disturbance terms (the engine's cache entry).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StageModel<const NX: usize> {
    /// The stage at `d = 0`.
    pub stage: Stage<NX>,
    /// Discrete disturbance input (ZOH image of `E_d`).
    pub b_d: SMatrix<f64, NX, ND>,
    /// Equilibrium state per unit disturbance (`e_y` row zero).
    pub x_ref_d: SMatrix<f64, NX, ND>,
    /// Equilibrium steering per unit disturbance.
    pub u_ref_d: SMatrix<f64, 1, ND>,
    /// Continuous `A` and `B` the stage was discretised from, and
    /// `Γ = ∫₀^dt e^{Aτ} dτ` (every input column `g` enters as `Γ g`): what
    /// a new affine term needs ([`ErrorModel::with_affine`]).
    pub a_c: SMatrix<f64, NX, NX>,
    pub b_c: SVector<f64, NX>,
    pub gamma: SMatrix<f64, NX, NX>,
}

impl<const NX: usize> Default for StageModel<NX> {
    fn default() -> Self {
        Self {
            stage: Stage::default(),
            b_d: SMatrix::zeros(),
            x_ref_d: SMatrix::zeros(),
            u_ref_d: SMatrix::zeros(),
            a_c: SMatrix::zeros(),
            b_c: SVector::zeros(),
            gamma: SMatrix::zeros(),
        }
    }
}

impl<const NX: usize> StageModel<NX> {
    /// The stage `s` (this entry's, or one with this entry's linear part
    /// and another affine term) with the disturbance `d` folded into its
    /// affine term and its reference moved to the disturbed equilibrium.
    pub fn disturb(&self, mut s: Stage<NX>, d: &SVector<f64, ND>) -> Stage<NX> {
        s.w += self.b_d * d;
        s.x_ref += self.x_ref_d * d;
        s.delta_ref += (self.u_ref_d * d)[0];
        s
    }

    /// This stage model, computed at curvature 1/m, scaled to curvature
    /// `kappa` (1/m): for a model whose matrices do not depend on the
    /// curvature ([`ErrorModel::AFFINE_IN_KAPPA`]) the affine term, the
    /// equilibrium state and the equilibrium steering are linear in it, and
    /// nothing else depends on it.
    pub fn at_curvature(&self, kappa: f64) -> Stage<NX> {
        let mut s = self.stage;
        s.w *= kappa;
        s.x_ref *= kappa;
        s.delta_ref *= kappa;
        s
    }
}

/// Exact ZOH stage of `c` over `dt`, with the equilibrium (`e_y` = 0) of the
/// discrete model and its sensitivity to the disturbances. `ey` is the
/// index of `e_y`; `NM` must be `2 NX` (the exponential of `[A I; 0 0] dt`
/// gives `A_d` and `Γ`, and every column `g` of `B`, `c`, `E_d` is `Γ g`).
pub(crate) fn discretize<const NX: usize, const NM: usize>(
    c: &Continuous<NX>,
    dt: f64,
    ey: usize,
) -> Result<StageModel<NX>, MpcError>
where
    Const<NX>: DimMin<Const<NX>, Output = Const<NX>>,
{
    let mut cols = SMatrix::<f64, NX, { 2 + ND }>::zeros();
    cols.set_column(0, &c.b);
    cols.set_column(1, &c.c);
    for j in 0..ND {
        cols.set_column(2 + j, &c.e_d.column(j));
    }
    let (ad, gamma) = zoh::<NX, NX, NM>(&c.a, &SMatrix::identity(), dt)?;
    let bd = gamma * cols;
    // Equilibrium with e_y = 0 of the continuous model (the same point is a
    // fixed point of the exact discretisation): unknowns are the other
    // states and the input, which takes e_y's column.
    let mut m = c.a;
    m.set_column(ey, &c.b);
    let mut rhs = SMatrix::<f64, NX, { 1 + ND }>::zeros();
    rhs.set_column(0, &(-c.c));
    for j in 0..ND {
        rhs.set_column(1 + j, &(-c.e_d.column(j)));
    }
    let sol = m
        .lu()
        .solve(&rhs)
        .filter(|s| s.iter().all(|v| v.is_finite()))
        .ok_or_else(|| MpcError::Numerical("model: singular equilibrium system".into()))?;
    let mut x_ref = sol.column(0).into_owned();
    let delta_ref = x_ref[ey];
    x_ref[ey] = 0.0;
    let mut x_ref_d = SMatrix::<f64, NX, ND>::zeros();
    let mut u_ref_d = SMatrix::<f64, 1, ND>::zeros();
    for j in 0..ND {
        let mut col = sol.column(1 + j).into_owned();
        u_ref_d[j] = col[ey];
        col[ey] = 0.0;
        x_ref_d.set_column(j, &col);
    }
    Ok(StageModel {
        stage: Stage {
            a: ad,
            b: bd.column(0).into_owned(),
            w: bd.column(1).into_owned(),
            delta_ref,
            x_ref,
            dt,
        },
        b_d: bd.fixed_columns::<ND>(2).into_owned(),
        x_ref_d,
        u_ref_d,
        a_c: c.a,
        b_c: c.b,
        gamma,
    })
}

/// What the MPC engine needs from a prediction model.
pub(crate) trait ErrorModel<const NX: usize> {
    /// Index of `e_y` in the state.
    const EY: usize;
    /// Index of `e_ψ` in the state.
    const EPSI: usize;
    /// Whether the curvature enters only as an affine disturbance (`A`, `B`
    /// and `E_d` independent of it, `c` linear in it), so that one stage
    /// model per speed and duration serves every curvature
    /// ([`StageModel::at_curvature`]).
    const AFFINE_IN_KAPPA: bool = false;
    /// Discrete stage at speed `v` (m/s, already floored), mean curvature
    /// `kappa` (1/m), duration `dt` (s).
    fn stage_model(&mut self, v: f64, kappa: f64, dt: f64) -> Result<StageModel<NX>, MpcError>;
    /// The stage at curvature `kappa` (1/m) with the linear part (`A_d`,
    /// `B_d`, disturbance terms) of `entry`, a stage computed at another
    /// curvature: the exact equilibrium at `kappa` and the affine term that
    /// keeps it a fixed point of that linear part. Used for a model whose
    /// linearisation depends on the curvature, when the linear part is
    /// taken from a curvature grid ([`super::MpcConfig::curvature_resolution`]).
    fn with_affine(&self, entry: &StageModel<NX>, kappa: f64) -> Stage<NX>;
    /// Terminal cost-to-go of the stage cost (augmented DARE, see
    /// [`super::terminal`]).
    fn terminal(
        st: &Stage<NX>,
        q: &SVector<f64, NX>,
        r_ff: f64,
        r_dd: f64,
    ) -> Result<super::terminal::Terminal<NX>, MpcError>;
    /// Diagonal of the stage state weight.
    fn q_diag(w: &super::MpcWeights) -> SVector<f64, NX>;
    /// Measured state from the Frenet pose of the CoG and the vehicle state;
    /// `v` is the speed used by the model.
    fn measure(pose: &FrenetPose, st: &VehicleState, v: f64) -> SVector<f64, NX>;
}

/// Kinematic bicycle error model at the CoG with first-order steering lag.
///
/// State `[e_y (m), e_ψ (rad), δ (rad)]`, input the steering command (rad):
///
/// ```text
/// ė_y = v sin(e_ψ + β(δ)),               β(δ) = atan(l_r tan δ / L)  (kinematic slip at the CoG)
/// ė_ψ = v cos β tan δ / L − κ v cos(e_ψ + β) / (1 − κ e_y)
/// δ̇   = (δ_cmd − δ) / τ
/// ```
///
/// linearised at its exact equilibrium on a circle of curvature `κ`:
/// `sin β_ss = l_r κ`, `e_ψ,ss = −β_ss`, `tan δ_ss = L κ / cos β_ss`. The
/// disturbances are a lateral-velocity bias on `ė_y` (m/s) and a yaw-rate
/// bias on `ė_ψ` (rad/s): what tyre slip changes in this model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicErrorModel {
    /// Wheelbase `L`, metres.
    pub wheelbase: f64,
    /// CoG to rear axle `l_r`, metres.
    pub l_r: f64,
    /// Steering lag time constant τ, seconds (> 0).
    pub tau: f64,
}

impl KinematicErrorModel {
    /// Kinematic slip angle at the CoG and steering angle of the
    /// equilibrium on a circle of curvature `kappa` (1/m), radians.
    fn equilibrium(&self, kappa: f64) -> (f64, f64) {
        let beta = (self.l_r * kappa).clamp(-0.99, 0.99).asin();
        (beta, (self.wheelbase * kappa / beta.cos()).atan())
    }

    /// Continuous model at speed `v` (m/s) and curvature `kappa` (1/m).
    pub fn continuous(&self, v: f64, kappa: f64) -> Continuous<3> {
        let (l, lr) = (self.wheelbase, self.l_r);
        let (beta, delta) = self.equilibrium(kappa);
        let (t, sec2) = (delta.tan(), 1.0 / delta.cos().powi(2));
        let dbeta = (lr / l) * sec2 / (1.0 + (lr * t / l).powi(2));
        let mut a = SMatrix::<f64, 3, 3>::zeros();
        a[(0, 1)] = v;
        a[(0, 2)] = v * dbeta;
        a[(1, 0)] = -kappa * kappa * v;
        a[(1, 2)] = v / l * (beta.cos() * sec2 - beta.sin() * t * dbeta);
        a[(2, 2)] = -1.0 / self.tau;
        let b = SVector::<f64, 3>::new(0.0, 0.0, 1.0 / self.tau);
        let x_ss = SVector::<f64, 3>::new(0.0, -beta, delta);
        let mut e_d = SMatrix::<f64, 3, ND>::zeros();
        e_d[(0, 0)] = 1.0;
        e_d[(1, 1)] = 1.0;
        Continuous {
            a,
            b,
            c: -(a * x_ss + b * delta),
            e_d,
        }
    }

    /// The exact discrete stage of duration `dt` (s) at speed `v` (m/s) and
    /// curvature `kappa` (1/m), with its equilibrium as reference (no
    /// disturbance): the stage the MPC predicts with.
    pub fn stage(&self, v: f64, kappa: f64, dt: f64) -> Result<Stage<3>, MpcError> {
        Ok(discretize::<3, 6>(&self.continuous(v, kappa), dt, 0)?.stage)
    }
}

impl ErrorModel<3> for KinematicErrorModel {
    const EY: usize = 0;
    const EPSI: usize = 1;

    fn stage_model(&mut self, v: f64, kappa: f64, dt: f64) -> Result<StageModel<3>, MpcError> {
        discretize::<3, 6>(&self.continuous(v, kappa), dt, Self::EY)
    }

    fn with_affine(&self, entry: &StageModel<3>, kappa: f64) -> Stage<3> {
        let (beta, delta) = self.equilibrium(kappa);
        let x_ss = SVector::<f64, 3>::new(0.0, -beta, delta);
        let c = -(entry.a_c * x_ss + entry.b_c * delta);
        Stage {
            w: entry.gamma * c,
            x_ref: x_ss,
            delta_ref: delta,
            ..entry.stage
        }
    }

    fn terminal(
        st: &Stage<3>,
        q: &SVector<f64, 3>,
        r_ff: f64,
        r_dd: f64,
    ) -> Result<super::terminal::Terminal<3>, MpcError> {
        super::terminal::terminal::<3, 4>(&st.a, &st.b, q, r_ff, r_dd)
    }

    fn q_diag(w: &super::MpcWeights) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(w.q_ey, w.q_epsi, 0.0)
    }

    fn measure(pose: &FrenetPose, st: &VehicleState, _v: f64) -> SVector<f64, 3> {
        SVector::<f64, 3>::new(pose.e_y, pose.e_psi, st.steer)
    }
}

/// Dynamic lateral-error model (Rajamani, `vehicle_models::models::LateralErrorModel`,
/// at the CoG) with first-order steering lag.
///
/// State `[e_y (m), ė_y (m/s), e_ψ (rad), ė_ψ (rad/s), δ (rad)]`, input the
/// steering command (rad): `ẋ₁…₄ = A x₁…₄ + B δ + E v κ`, `δ̇ = (δ_cmd − δ)/τ`.
/// Its equilibrium on a bend is `δ_ss = L κ + K_v v² κ` and
/// `e_ψ,ss = −l_r κ + l_f m v² κ / (C_r L)` (Rajamani §3.2). The
/// disturbances are a lateral-acceleration bias on `ë_y` (m/s²) and a
/// yaw-acceleration bias on `ë_ψ` (rad/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicErrorModel {
    model: LateralErrorModel,
    tau: f64,
}

impl DynamicErrorModel {
    /// Build for the given parameters (validated) and steering lag `tau` (s, > 0).
    pub fn new(params: VehicleParams, tau: f64) -> Result<Self, MpcError> {
        if !(tau.is_finite() && tau > 0.0) {
            return Err(MpcError::InvalidConfig(format!(
                "steering time constant must be positive, got {tau}"
            )));
        }
        let model = LateralErrorModel::new(params, 1.0)?;
        Ok(Self { model, tau })
    }

    /// Continuous model at speed `v` (m/s) and curvature `kappa` (1/m).
    pub fn continuous(&mut self, v: f64, kappa: f64) -> Result<Continuous<5>, MpcError> {
        self.model.set_speed(v)?;
        let (a4, b4, e4) = self.model.matrices();
        let mut a = SMatrix::<f64, 5, 5>::zeros();
        a.fixed_view_mut::<4, 4>(0, 0).copy_from(&a4);
        a.fixed_view_mut::<4, 1>(0, 4).copy_from(&b4);
        a[(4, 4)] = -1.0 / self.tau;
        let mut b = SVector::<f64, 5>::zeros();
        b[4] = 1.0 / self.tau;
        let mut c = SVector::<f64, 5>::zeros();
        c.fixed_rows_mut::<4>(0).copy_from(&(e4 * (v * kappa)));
        let mut e_d = SMatrix::<f64, 5, ND>::zeros();
        e_d[(1, 0)] = 1.0;
        e_d[(3, 1)] = 1.0;
        Ok(Continuous { a, b, c, e_d })
    }

    /// The exact discrete stage of duration `dt` (s) at speed `v` (m/s) and
    /// curvature `kappa` (1/m), with its equilibrium as reference (no
    /// disturbance): the stage the MPC predicts with.
    pub fn stage(&mut self, v: f64, kappa: f64, dt: f64) -> Result<Stage<5>, MpcError> {
        let c = self.continuous(v, kappa)?;
        Ok(discretize::<5, 10>(&c, dt, 0)?.stage)
    }
}

impl ErrorModel<5> for DynamicErrorModel {
    const EY: usize = 0;
    const EPSI: usize = 2;
    // `c = E v κ` and the matrices depend on the speed only.
    const AFFINE_IN_KAPPA: bool = true;

    fn stage_model(&mut self, v: f64, kappa: f64, dt: f64) -> Result<StageModel<5>, MpcError> {
        let c = self.continuous(v, kappa)?;
        discretize::<5, 10>(&c, dt, Self::EY)
    }

    fn with_affine(&self, entry: &StageModel<5>, kappa: f64) -> Stage<5> {
        // Affine in the curvature: the entry is the stage at κ = 1/m.
        entry.at_curvature(kappa)
    }

    fn terminal(
        st: &Stage<5>,
        q: &SVector<f64, 5>,
        r_ff: f64,
        r_dd: f64,
    ) -> Result<super::terminal::Terminal<5>, MpcError> {
        super::terminal::terminal::<5, 6>(&st.a, &st.b, q, r_ff, r_dd)
    }

    fn q_diag(w: &super::MpcWeights) -> SVector<f64, 5> {
        SVector::<f64, 5>::new(w.q_ey, w.q_ey_dot, w.q_epsi, w.q_epsi_dot, 0.0)
    }

    fn measure(pose: &FrenetPose, st: &VehicleState, v: f64) -> SVector<f64, 5> {
        // Rajamani: ė_y = v_y cos e_ψ + v_x sin e_ψ, ė_ψ = ψ̇ − v_x κ.
        let (se, ce) = pose.e_psi.sin_cos();
        SVector::<f64, 5>::new(
            pose.e_y,
            st.v_y * ce + v * se,
            pose.e_psi,
            st.yaw_rate - v * pose.curvature,
            st.steer,
        )
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn close<const R: usize>(a: &SVector<f64, R>, b: &SVector<f64, R>) -> bool {
        (a - b).amax() <= 1e-12 * (1.0 + b.amax())
    }

    /// The linear part of a stage at a nearby grid curvature with the affine
    /// term of the exact one: the exact equilibrium is a fixed point of it,
    /// and at the grid curvature itself it is the stage as computed.
    #[test]
    fn with_affine_keeps_the_exact_equilibrium_a_fixed_point() {
        let mut m = KinematicErrorModel {
            wheelbase: 0.33,
            l_r: 0.17,
            tau: 0.1,
        };
        for (v, dt) in [(0.7, 0.05), (2.0, 0.075)] {
            for kappa in [-1.3, -0.2, 0.0, 0.004, 0.5, 2.0] {
                let exact = m.stage_model(v, kappa, dt).unwrap();
                let same = m.with_affine(&exact, kappa);
                assert!(close(&same.w, &exact.stage.w));
                for k_lin in [kappa - 0.004, kappa + 0.005] {
                    let entry = m.stage_model(v, k_lin, dt).unwrap();
                    let s = m.with_affine(&entry, kappa);
                    assert_eq!((s.a, s.b), (entry.stage.a, entry.stage.b));
                    let next = s.a * s.x_ref + s.b * s.delta_ref + s.w;
                    assert!(close(&next, &s.x_ref), "{kappa}: {next:?} vs {:?}", s.x_ref);
                    assert!(close(&s.x_ref, &exact.stage.x_ref));
                    assert!((s.delta_ref - exact.stage.delta_ref).abs() < 1e-12);
                    assert_eq!(s.x_ref[0], 0.0);
                }
            }
        }
        let mut d = DynamicErrorModel::new(VehicleParams::f1tenth(), 0.1).unwrap();
        let unit = d.stage_model(2.5, 1.0, 0.05).unwrap();
        for kappa in [-0.7, 0.0, 0.3] {
            let exact = d.stage_model(2.5, kappa, 0.05).unwrap().stage;
            let s = d.with_affine(&unit, kappa);
            assert!(close(&s.w, &exact.w) && close(&s.x_ref, &exact.x_ref));
            assert!((s.delta_ref - exact.delta_ref).abs() < 1e-12);
        }
    }
}
