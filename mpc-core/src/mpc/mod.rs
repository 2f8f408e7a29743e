//! Lateral linear time-varying MPC for lane-centre tracking.
//!
//! Structure (OpEn style): the *problem* ([`MpcConfig`] and the prediction
//! models in [`model`]), a preallocated *cache* (stage matrices, condensing
//! buffers, plans, the ring buffer of issued commands, the observer) and the
//! *solver* ([`qp`]: a persistent `clarabel` interior-point solver with
//! fixed sparsity, plus an exact unconstrained Cholesky fast path for the
//! condensed problem) are kept apart. After [`LateralMpc::new`] every step
//! only overwrites numbers.
//!
//! Per step ([`LateralMpc`]'s [`Controller::step`]):
//! 1. project the measured CoG pose onto the path (Frenet `s`, `e_y`, `e_ψ`)
//!    and form the model's measured state;
//! 2. update the disturbance observer ([`ObserverConfig`]) with the
//!    innovation of the one-period prediction made in the previous step;
//! 3. propagate the measured state through the commands still in flight
//!    (exact input-delay compensation, fractions of a period included);
//! 4. predict speed along the horizon ([`SpeedPrediction`]: the speed
//!    tracker's plan with its curvature speed limit, or the measured speed
//!    held) and build the
//!    linear time-varying stages: stage `k` is the model linearised at its
//!    equilibrium on the mean path curvature of the stage at the speed
//!    predicted there, discretised exactly (ZOH); its reference is that
//!    equilibrium (`e_y = 0`, the heading, yaw rate and steering that hold
//!    the bend; moved by the disturbance estimate);
//! 5. terminal cost: the exact cost-to-go of the rate-penalised stage cost
//!    at the last stage ([`terminal`]); without active constraints the
//!    first input is then the infinite-horizon LQR law of the model plus
//!    the exact preview of the curvature ahead;
//! 6. build the QP (condensed or sparse), solve (fast path, else `clarabel`),
//!    fall back to the shifted previous plan on failure;
//! 7. longitudinal command from the speed tracker; predict the next
//!    measurement for the observer.
//!
//! Which model: [`PredictionModel::Auto`] uses the dynamic model where
//! tyre slip matters and the kinematic one where it does not (see there);
//! both model the steering servo's lag, and the servo's delay is
//! [`MpcConfig::delay_s`].
//!
//! Why distance stages by default: with a fixed stage *time* the horizon's
//! length in metres is `N v dt`. At low speed it shrinks until the
//! controller no longer sees the road ahead; at high speed it reaches past
//! the part of the lane a camera actually measures (so the far stages track
//! extrapolated curvature), and a camera-lane controller whose weights were
//! tuned at one speed sees its per-stage lateral gain grow roughly like `v²`.
//! Fixed stage *length* keeps the horizon geometry, and the meaning of the
//! weights, constant across speed. (In the closed-loop simulations of
//! `tests/mpc_robustness.rs` on the f1tenth single-track plant, a straight
//! road with a 0.1 m offset, both discretisations converge at 1, 3 and
//! 6 m/s.)
//!
//! Why condensed by default: it is the formulation with the exact fast path
//! (most lane-keeping steps have no active constraint and never reach the
//! interior-point solver) and its dense QP has only `N` (+ slacks)
//! variables. Measured with `cargo bench -p benches --bench mpc` (x86 dev
//! box, 2 cores shared with other jobs, so figures vary by up to 2×; mean
//! step time over a recorded closed loop on a sine road): N = 10/20/30/50
//! condensed 18/33/50/96 µs vs sparse 122/227/325/606 µs with inactive
//! constraints; with active constraints (tight rate limit, lane bounds,
//! pushes; 19–27 % of the steps constrained) condensed 59/184/408 µs vs
//! sparse 200/418/631 µs for N = 10/20/30, and at N = 50 (a later, more
//! loaded run) condensed 0.88 ms vs sparse 1.11 ms. (These figures predate
//! the observer and the 5-state dynamic model.)

mod condensed;
pub mod config;
mod engine;
pub mod model;
pub mod problem;
pub mod qp;
mod sparse;
pub mod terminal;

pub use config::{
    Discretization, Formulation, LaneBounds, MpcConfig, MpcWeights, ObserverConfig,
    PredictionModel, SpeedPrediction, MAX_CURVATURE_RESOLUTION, MAX_DELAY_STEPS, MAX_HORIZON,
    MAX_SPEED_RESOLUTION,
};
pub use model::{Continuous, DynamicErrorModel, KinematicErrorModel, Stage, ND};
pub use problem::{LaneData, ProblemData};
pub use qp::{DenseQp, QpResult, QpSettings, QpSolver, QpStatus, SparseQp};
pub use terminal::Terminal;

use crate::controller::{Command, Controller, Diagnostics, VehicleState};
use crate::MpcError;
use condensed::Condensed;
use engine::Engine;
use sparse::Sparse;
use vehicle_models::Path;

enum Form<const NX: usize> {
    Condensed(Box<Condensed<NX>>),
    Sparse(Box<Sparse<NX>>),
}

/// The horizon QP of one formulation, usable on its own: give it the stage
/// data of a step ([`ProblemData`]) and get the optimal steering sequence.
/// `NX` is the state size (3 kinematic, 4 dynamic). The `LateralMpc`
/// controller uses exactly this type.
pub struct HorizonQp<const NX: usize> {
    form: Form<NX>,
    n: usize,
    lanes: bool,
    u: Vec<f64>,
}

impl<const NX: usize> std::fmt::Debug for HorizonQp<NX> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HorizonQp")
            .field("nx", &NX)
            .field("horizon", &self.n)
            .field("lanes", &self.lanes)
            .finish()
    }
}

impl<const NX: usize> HorizonQp<NX> {
    /// Preallocate the QP for `horizon` stages, with or without lane slacks.
    pub fn new(
        formulation: &Formulation,
        horizon: usize,
        lanes: bool,
        settings: &QpSettings,
    ) -> Result<Self, MpcError> {
        if horizon == 0 {
            return Err(MpcError::InvalidConfig("horizon must be >= 1".into()));
        }
        let form = match formulation {
            Formulation::Condensed { move_blocking } => Form::Condensed(Box::new(Condensed::new(
                horizon,
                move_blocking,
                lanes,
                settings,
            )?)),
            Formulation::Sparse => Form::Sparse(Box::new(Sparse::new(horizon, lanes, settings)?)),
        };
        Ok(Self {
            form,
            n: horizon,
            lanes,
            u: vec![0.0; horizon],
        })
    }

    /// Build and solve. On a usable status the per-stage inputs are in
    /// [`HorizonQp::inputs`] (radians). Errors when `data` does not match the
    /// structure (stage count, lane bounds present or not).
    pub fn solve(&mut self, data: &ProblemData<'_, NX>) -> Result<(QpStatus, u32), MpcError> {
        if data.stages.len() != self.n {
            return Err(MpcError::InvalidConfig(format!(
                "horizon QP built for {} stages, got {}",
                self.n,
                data.stages.len()
            )));
        }
        if data.lane.is_some() != self.lanes || data.ey >= NX {
            return Err(MpcError::InvalidConfig(
                "horizon QP: lane bounds / e_y index do not match the structure".into(),
            ));
        }
        let n = self.n;
        Ok(match &mut self.form {
            Form::Condensed(c) => {
                c.build(data);
                let r = c.qp.solve();
                let (st, it) = (r.status, r.iterations);
                if st.is_usable() {
                    let x = c.qp.solution();
                    for (k, u) in self.u.iter_mut().enumerate() {
                        *u = x[c.block_index(k)];
                    }
                }
                (st, it)
            }
            Form::Sparse(sp) => {
                sp.build(data);
                let r = sp.qp.solve();
                let (st, it) = (r.status, r.iterations);
                if st.is_usable() {
                    self.u.copy_from_slice(&r.x[..n]);
                }
                (st, it)
            }
        })
    }

    /// Solve the condensed QP with `clarabel` only (fast path skipped), to
    /// compare both paths; the sparse formulation always uses `clarabel`.
    pub fn solve_interior_point(
        &mut self,
        data: &ProblemData<'_, NX>,
    ) -> Result<(QpStatus, u32), MpcError> {
        if let Form::Condensed(c) = &mut self.form {
            if data.stages.len() != self.n || data.lane.is_some() != self.lanes || data.ey >= NX {
                return Err(MpcError::InvalidConfig(
                    "horizon QP: data does not match the structure".into(),
                ));
            }
            c.build(data);
            let r = c.qp.solve_clarabel();
            let (st, it) = (r.status, r.iterations);
            if st.is_usable() {
                let x = c.qp.solution();
                for (k, u) in self.u.iter_mut().enumerate() {
                    *u = x[c.block_index(k)];
                }
            }
            return Ok((st, it));
        }
        self.solve(data)
    }

    /// Optimal steering per stage of the last usable solve, radians.
    pub fn inputs(&self) -> &[f64] {
        &self.u
    }

    /// The dense QP of the condensed formulation (None for sparse).
    pub fn dense_qp(&self) -> Option<&DenseQp> {
        match &self.form {
            Form::Condensed(c) => Some(&c.qp),
            Form::Sparse(_) => None,
        }
    }
}

enum Kind {
    Kinematic(Box<Engine<3, KinematicErrorModel>>),
    Dynamic(Box<Engine<5, DynamicErrorModel>>),
    Auto {
        kin: Box<Engine<3, KinematicErrorModel>>,
        dynamic: Box<Engine<5, DynamicErrorModel>>,
        /// The dynamic model is the active one.
        use_dynamic: bool,
        /// Switch speed, m/s.
        v_switch: f64,
    },
}

/// Hysteresis factor of the model switch (speed × or ÷ this).
const SWITCH_HYSTERESIS: f64 = 1.1;

/// Lateral LTV-MPC lane-keeping controller (steering from the QP, speed
/// from [`SpeedTracker`](crate::speed::SpeedTracker)).
///
/// ```
/// use mpc_core::mpc::{LateralMpc, MpcConfig};
/// use mpc_core::{Controller, VehicleState};
/// use vehicle_models::Path;
///
/// let mut mpc = LateralMpc::new(MpcConfig::default()).unwrap();
/// let path = Path::straight([0.0, 0.0], 0.0, 50.0).unwrap();
/// let state = VehicleState { x: 1.0, y: 0.1, v: 3.0, ..Default::default() };
/// let cmd = mpc.step(&state, &path, 0.02).unwrap();
/// // Left of the path: steer right (or hold, if the solver ran out of its
/// // time budget on a slow machine).
/// assert!(cmd.steer <= 0.0 && cmd.steer >= -mpc.config().steer_max);
/// assert_eq!(cmd.speed, Some(3.0));
/// ```
pub struct LateralMpc {
    kind: Kind,
}

impl std::fmt::Debug for LateralMpc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LateralMpc")
            .field("config", self.config())
            .finish()
    }
}

/// Dispatch `$body` on the active engine `$e` of `$kind`.
macro_rules! active {
    ($kind:expr, $e:ident => $body:expr) => {
        match $kind {
            Kind::Kinematic($e) => $body,
            Kind::Dynamic($e) => $body,
            Kind::Auto {
                kin: $e,
                use_dynamic: false,
                ..
            } => $body,
            Kind::Auto { dynamic: $e, .. } => $body,
        }
    };
}

impl LateralMpc {
    /// Validate the configuration and preallocate everything.
    pub fn new(config: MpcConfig) -> Result<Self, MpcError> {
        config.validate()?;
        let p = config.params;
        let kin = |tau: f64| KinematicErrorModel {
            wheelbase: p.wheelbase(),
            l_r: p.l_r,
            tau,
        };
        let kind = match config.model {
            PredictionModel::Kinematic {
                steer_time_constant,
            } => Kind::Kinematic(Box::new(Engine::new(config, kin(steer_time_constant))?)),
            PredictionModel::Dynamic {
                steer_time_constant,
            } => {
                let m = DynamicErrorModel::new(p, steer_time_constant)?;
                Kind::Dynamic(Box::new(Engine::new(config, m)?))
            }
            PredictionModel::Auto {
                steer_time_constant,
                slip_ratio,
            } => {
                let v_switch = config.switch_speed(slip_ratio);
                let m = DynamicErrorModel::new(p, steer_time_constant)?;
                Kind::Auto {
                    kin: Box::new(Engine::new(config.clone(), kin(steer_time_constant))?),
                    dynamic: Box::new(Engine::new(config, m)?),
                    use_dynamic: false,
                    v_switch,
                }
            }
        };
        Ok(Self { kind })
    }

    /// The configuration in use.
    pub fn config(&self) -> &MpcConfig {
        active!(&self.kind, e => &e.cfg)
    }

    /// The planned steering sequence of the last step (radians, one per stage).
    pub fn plan(&self) -> &[f64] {
        active!(&self.kind, e => &e.plan)
    }

    /// Model speed (m/s) and mean curvature (1/m) of each stage of the last step.
    pub fn stage_profile(&self) -> (&[f64], &[f64]) {
        active!(&self.kind, e => (&e.v_stage, &e.kappa_stage))
    }

    /// The dense QP of the last step (condensed formulation; `None` for
    /// sparse): `½ zᵀ P z + qᵀ z` s.t. `l ≤ A z ≤ u`, with the solution of
    /// the last solve (before the controller's clamping and fallback).
    pub fn dense_qp(&self) -> Option<&DenseQp> {
        active!(&self.kind, e => e.qp.dense_qp())
    }

    /// The delay-compensated initial error state of the last step, at the
    /// CoG (kinematic: `[e_y, e_ψ, δ]`, dynamic: `[e_y, ė_y, e_ψ, ė_ψ, δ]`).
    pub fn initial_state(&self) -> &[f64] {
        active!(&self.kind, e => e.x0_last.as_slice())
    }

    /// The disturbance estimate of the active model's observer (zeros
    /// without observer): kinematic `[ė_y bias (m/s), ė_ψ bias (rad/s)]`,
    /// dynamic `[ë_y bias (m/s²), ë_ψ bias (rad/s²)]`.
    pub fn disturbance(&self) -> [f64; ND] {
        active!(&self.kind, e => e.disturbance())
    }

    /// Whether the dynamic model made the last plan (`Auto`: the regime in use).
    pub fn uses_dynamic_model(&self) -> bool {
        match &self.kind {
            Kind::Kinematic(_) => false,
            Kind::Dynamic(_) => true,
            Kind::Auto { use_dynamic, .. } => *use_dynamic,
        }
    }
}

impl Controller for LateralMpc {
    fn name(&self) -> &'static str {
        "mpc"
    }

    fn step(&mut self, state: &VehicleState, path: &Path, dt: f64) -> Result<Command, MpcError> {
        match &mut self.kind {
            Kind::Kinematic(e) => e.step(state, path, dt),
            Kind::Dynamic(e) => e.step(state, path, dt),
            Kind::Auto {
                kin,
                dynamic,
                use_dynamic,
                v_switch,
            } => {
                let v = state.v;
                let want = if *use_dynamic {
                    v >= *v_switch / SWITCH_HYSTERESIS
                } else {
                    v > *v_switch * SWITCH_HYSTERESIS
                };
                if want != *use_dynamic {
                    // The inactive engine's observer and command history
                    // are current (shadowed); it takes over the speed loop.
                    if want {
                        dynamic.take_over(&kin.speed);
                    } else {
                        kin.take_over(&dynamic.speed);
                    }
                    *use_dynamic = want;
                }
                if *use_dynamic {
                    let cmd = dynamic.step(state, path, dt)?;
                    kin.shadow(state, path, dt, cmd.steer, dynamic.projected)?;
                    Ok(cmd)
                } else {
                    let cmd = kin.step(state, path, dt)?;
                    dynamic.shadow(state, path, dt, cmd.steer, kin.projected)?;
                    Ok(cmd)
                }
            }
        }
    }

    fn diagnostics(&self) -> &Diagnostics {
        active!(&self.kind, e => &e.diag)
    }

    fn reset(&mut self) {
        match &mut self.kind {
            Kind::Kinematic(e) => e.reset(),
            Kind::Dynamic(e) => e.reset(),
            Kind::Auto {
                kin,
                dynamic,
                use_dynamic,
                ..
            } => {
                kin.reset();
                dynamic.reset();
                *use_dynamic = false;
            }
        }
    }
}
