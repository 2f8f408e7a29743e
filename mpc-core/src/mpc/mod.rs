//! Lateral linear time-varying MPC for lane-centre tracking.
//!
//! Structure (OpEn style): the *problem* ([`MpcConfig`] and the prediction
//! model in [`model`]), a preallocated *cache* (stage matrices, condensing
//! buffers, plans, the ring buffer of in-flight commands) and the *solver*
//! ([`qp`]: a persistent `clarabel` interior-point solver with fixed
//! sparsity, plus an exact unconstrained Cholesky fast path for the condensed
//! problem) are kept apart. After [`LateralMpc::new`] every step only
//! overwrites numbers.
//!
//! Per step ([`LateralMpc`]'s [`Controller::step`]):
//! 1. project the measured pose onto the path (Frenet `s`, `e_y`, `e_ψ`);
//! 2. propagate the error state through the commands still in flight
//!    (input delay compensation);
//! 3. predict speed along the horizon (curvature speed limit) and build the
//!    linear time-varying stages: at stage `k` the model is linearised about
//!    the curvature and speed predicted there and discretised exactly (ZOH,
//!    curvature term as an extra input column);
//! 4. terminal cost from the discrete Riccati equation of the last stage;
//! 5. build the QP (condensed or sparse), solve (fast path, else `clarabel`),
//!    fall back to the shifted previous plan on failure;
//! 6. longitudinal command from the speed tracker.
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
//! 6 m/s; the MPC's own model is speed dependent, so with a perfectly known
//! path the difference shows in the horizon geometry rather than as
//! instability.)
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
//! loaded run) condensed 0.88 ms vs sparse 1.11 ms.

mod condensed;
pub mod config;
pub mod model;
pub mod problem;
pub mod qp;
mod sparse;

pub use config::{
    Discretization, Formulation, LaneBounds, MpcConfig, MpcWeights, PredictionModel,
    MAX_DELAY_STEPS, MAX_HORIZON,
};
pub use model::{DynamicErrorModel, KinematicErrorModel, Stage};
pub use problem::{LaneData, ProblemData};
pub use qp::{DenseQp, QpResult, QpSettings, QpStatus, SparseQp};

use crate::controller::{Command, Controller, Diagnostics, SolveStatus, VehicleState};
use crate::riccati::dare;
use crate::speed::{curvature_speed_limit, SpeedTracker};
use crate::MpcError;
use condensed::Condensed;
use model::ErrorModel;
use nalgebra::{SMatrix, SVector};
use sparse::Sparse;
use std::time::Instant;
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

/// The model-specific engine (generic over the state size).
struct Engine<const NX: usize, M: ErrorModel<NX>> {
    cfg: MpcConfig,
    model: M,
    qp: HorizonQp<NX>,
    stages: Vec<Stage<NX>>,
    delay_stage: Stage<NX>,
    q_diag: SVector<f64, NX>,
    p_f: SMatrix<f64, NX, NX>,
    dare_key: Option<(SMatrix<f64, NX, NX>, SVector<f64, NX>)>,
    plan: Vec<f64>,
    plan_prev: Vec<f64>,
    have_plan: bool,
    ring: [f64; MAX_DELAY_STEPS],
    ring_len: usize,
    ring_head: usize,
    u_prev: f64,
    have_prev: bool,
    s_hint: Option<f64>,
    speed: SpeedTracker,
    diag: Diagnostics,
    /// Stage speeds (m/s) and curvatures (1/m) of the last step.
    v_stage: Vec<f64>,
    kappa_stage: Vec<f64>,
    x0_last: SVector<f64, NX>,
    stage_cache: [([u64; 3], Stage<NX>); STAGE_CACHE],
    stage_cache_next: usize,
}

/// Number of recently computed stages kept for exact reuse.
const STAGE_CACHE: usize = 4;

impl<const NX: usize, M: ErrorModel<NX>> Engine<NX, M> {
    fn new(cfg: MpcConfig, model: M) -> Result<Self, MpcError> {
        let n = cfg.horizon;
        let settings = QpSettings {
            max_iter: cfg.max_iter,
            time_limit_s: cfg.time_budget_s,
            fast_path: cfg.fast_path,
            ..QpSettings::default()
        };
        let lanes = cfg.lane_bounds.is_some();
        let horizon_qp = HorizonQp::new(&cfg.formulation, n, lanes, &settings)?;
        let q_diag = M::q_diag(&cfg.weights);
        let speed = SpeedTracker::new(cfg.speed)?;
        let diag = Diagnostics {
            predicted_e_y: Vec::with_capacity(n),
            predicted_e_psi: Vec::with_capacity(n),
            predicted_steer: Vec::with_capacity(n),
            ..Diagnostics::default()
        };
        Ok(Self {
            model,
            qp: horizon_qp,
            stages: vec![Stage::default(); n],
            delay_stage: Stage::default(),
            q_diag,
            p_f: SMatrix::from_diagonal(&q_diag),
            dare_key: None,
            plan: vec![0.0; n],
            plan_prev: vec![0.0; n],
            have_plan: false,
            ring: [0.0; MAX_DELAY_STEPS],
            ring_len: 0,
            ring_head: 0,
            u_prev: 0.0,
            have_prev: false,
            s_hint: None,
            speed,
            diag,
            v_stage: vec![0.0; n],
            kappa_stage: vec![0.0; n],
            x0_last: SVector::zeros(),
            stage_cache: [([u64::MAX; 3], Stage::default()); STAGE_CACHE],
            stage_cache_next: 0,
            cfg,
        })
    }

    fn reset(&mut self) {
        self.plan.fill(0.0);
        self.plan_prev.fill(0.0);
        self.have_plan = false;
        self.ring_len = 0;
        self.ring_head = 0;
        self.u_prev = 0.0;
        self.have_prev = false;
        self.s_hint = None;
        self.dare_key = None;
        self.p_f = SMatrix::from_diagonal(&self.q_diag);
        self.speed.reset();
        self.diag.status = SolveStatus::NotApplicable;
        self.diag.iterations = 0;
        self.diag.predicted_e_y.clear();
        self.diag.predicted_e_psi.clear();
        self.diag.predicted_steer.clear();
    }

    /// Curvature at `s`; open paths are extended with their end curvature.
    fn kappa_at(path: &Path, s: f64) -> f64 {
        let s = if path.is_closed() {
            s
        } else {
            s.clamp(0.0, path.length())
        };
        let k = path.sample(s).curvature;
        if k.is_finite() {
            k
        } else {
            0.0
        }
    }

    /// Delay in control periods for period `dt`.
    fn delay_steps(&self, dt: f64) -> usize {
        let extra = (self.cfg.delay_s / dt).round();
        let extra = if extra.is_finite() && extra > 0.0 {
            extra.min(MAX_DELAY_STEPS as f64) as usize
        } else {
            0
        };
        (self.cfg.delay_steps + extra).min(MAX_DELAY_STEPS)
    }

    fn ring_push(&mut self, u: f64, cap: usize) {
        if cap == 0 {
            self.ring_len = 0;
            return;
        }
        // Store the newest at ring_head; keep at most `cap` entries.
        self.ring_head = (self.ring_head + 1) % MAX_DELAY_STEPS;
        self.ring[self.ring_head] = u;
        self.ring_len = (self.ring_len + 1).min(cap);
    }

    /// i-th oldest of the in-flight commands (0 = oldest).
    fn ring_get(&self, i: usize) -> f64 {
        let back = self.ring_len - 1 - i;
        self.ring[(self.ring_head + MAX_DELAY_STEPS - back) % MAX_DELAY_STEPS]
    }

    /// Linearised, discretised stage; the last few results are reused when
    /// (speed, curvature, duration) repeat exactly (straights, arcs of
    /// constant radius at constant speed), which skips the matrix exponential.
    fn cached_stage(&mut self, v: f64, kappa: f64, dt: f64) -> Result<Stage<NX>, MpcError> {
        let key = [v.to_bits(), kappa.to_bits(), dt.to_bits()];
        for (k, st) in self.stage_cache.iter() {
            if *k == key {
                return Ok(*st);
            }
        }
        let st = self.model.stage(v, kappa, dt)?;
        self.stage_cache[self.stage_cache_next] = (key, st);
        self.stage_cache_next = (self.stage_cache_next + 1) % STAGE_CACHE;
        Ok(st)
    }

    /// Stage speed model: returns (v used by the model, stage time, stage length).
    fn stage_geometry(&self, v: f64) -> (f64, f64, f64) {
        let n = self.cfg.horizon as f64;
        match self.cfg.discretization {
            Discretization::Time { dt, min_lookahead } => {
                let v_eff = v.max(self.cfg.v_min_model).max(min_lookahead / (n * dt));
                (v_eff, dt, v_eff * dt)
            }
            Discretization::Distance { ds, v_min } => {
                let v_eff = v.max(v_min).max(self.cfg.v_min_model);
                (v_eff, ds / v_eff, ds)
            }
        }
    }

    fn step(&mut self, state: &VehicleState, path: &Path, dt: f64) -> Result<Command, MpcError> {
        let t0 = Instant::now();
        if !(dt.is_finite() && dt > 0.0) {
            return Err(MpcError::InvalidTimeStep(dt));
        }
        if !state.is_finite() {
            return Err(MpcError::NonFinite("vehicle state"));
        }
        let len = path.length();
        if !(len.is_finite() && len > 0.0) {
            return Err(MpcError::BadPath(format!("path length {len} m")));
        }
        let pose = path.project(state.x, state.y, state.yaw, self.s_hint)?;
        if !(pose.s.is_finite() && pose.e_y.is_finite() && pose.e_psi.is_finite()) {
            return Err(MpcError::BadPath("projection is not finite".into()));
        }
        self.s_hint = Some(pose.s);
        if !self.have_prev {
            self.u_prev = state.steer.clamp(-self.cfg.steer_max, self.cfg.steer_max);
            self.have_prev = true;
        }
        let n = self.cfg.horizon;
        let v_meas = state.v.max(0.0);

        // Delay compensation: propagate through the commands in flight.
        let d = self.delay_steps(dt);
        let mut x0 = M::initial_state(&pose, state, state.v);
        let mut s = pose.s;
        let (v_d, _, _) = self.stage_geometry(v_meas);
        let in_flight = self.ring_len.min(d);
        let skip = self.ring_len - in_flight;
        for i in 0..in_flight {
            let u = self.ring_get(skip + i);
            let kappa = Self::kappa_at(path, s);
            self.delay_stage = self.cached_stage(v_d, kappa, dt)?;
            x0 = self.delay_stage.a * x0 + self.delay_stage.b * u + self.delay_stage.w;
            s += v_meas * dt;
        }
        if !x0.iter().all(|v| v.is_finite()) {
            return Err(MpcError::Numerical("delay propagation diverged".into()));
        }

        // Speed command (curvature ahead), then speed prediction and stages.
        let (_, _, ds0) = self.stage_geometry(v_meas);
        let mut kmax: f64 = 0.0;
        for k in 0..n {
            kmax = kmax.max(Self::kappa_at(path, s + ds0 * k as f64).abs());
        }
        let sc = self.speed.step(v_meas, self.cfg.v_ref, kmax, dt);
        let (a_acc, a_dec, ay_max) = {
            let c = self.speed.config();
            (c.accel_max, c.decel_max, c.lat_accel_max)
        };
        let mut v = v_meas;
        for k in 0..n {
            let kappa = Self::kappa_at(path, s);
            let (v_eff, dt_k, ds_k) = self.stage_geometry(v);
            self.stages[k] = self.cached_stage(v_eff, kappa, dt_k)?;
            self.v_stage[k] = v_eff;
            self.kappa_stage[k] = kappa;
            // Predicted speed at the next stage: towards the target, curvature-limited.
            let mut v_t = sc.speed.max(0.0);
            v_t = v_t.min(curvature_speed_limit(kappa, ay_max));
            v = (v + (v_t - v).clamp(-a_dec * dt_k, a_acc * dt_k)).max(0.0);
            s += ds_k;
        }

        // Terminal cost (DARE of the last stage), recomputed when it changed.
        let last = self.stages[n - 1];
        let key = (last.a, last.b);
        if self.dare_key.as_ref() != Some(&key) {
            let r =
                SMatrix::<f64, 1, 1>::new(self.cfg.weights.r_delta_ff + self.cfg.weights.r_ddelta);
            let b = SMatrix::<f64, NX, 1>::from_column_slice(last.b.as_slice());
            match dare(&last.a, &b, &SMatrix::from_diagonal(&self.q_diag), &r) {
                Ok(ric) if ric.p.iter().all(|v| v.is_finite()) => {
                    self.p_f = 0.5 * (ric.p + ric.p.transpose());
                }
                _ => {} // keep the previous terminal weight
            }
            self.dare_key = Some(key);
        }

        let lane = self.cfg.lane_bounds.map(|l| LaneData {
            margin: l.margin(),
            l1: l.slack_weight_l1,
            l2: l.slack_weight_l2,
        });
        let data = ProblemData {
            stages: &self.stages,
            x0,
            q_diag: self.q_diag,
            p_f: self.p_f,
            x_ref_n: M::x_ref(last.delta_ref),
            r_ff: self.cfg.weights.r_delta_ff,
            r_dd: self.cfg.weights.r_ddelta,
            u_prev: self.u_prev,
            steer_max: self.cfg.steer_max,
            rate_first: self.cfg.steer_rate_max * dt,
            rate: self.cfg.steer_rate_max,
            ey: M::EY,
            lane,
        };

        let (status, iterations) = self.qp.solve(&data)?;
        if status.is_usable() {
            self.plan.copy_from_slice(self.qp.inputs());
        }
        let mut solve_status = match status {
            QpStatus::Unconstrained => SolveStatus::Unconstrained,
            QpStatus::Solved => SolveStatus::Solved,
            QpStatus::SolvedInaccurate => SolveStatus::SolvedInaccurate,
            QpStatus::MaxIterations | QpStatus::MaxTime => SolveStatus::FallbackBudget,
            QpStatus::Failed => SolveStatus::FallbackFailed,
        };
        if !status.is_usable() || !self.plan.iter().all(|v| v.is_finite()) {
            if status.is_usable() {
                solve_status = SolveStatus::FallbackFailed;
            }
            // Shifted previous plan (or hold the last command).
            for k in 0..n {
                self.plan[k] = if self.have_plan {
                    self.plan_prev[(k + 1).min(n - 1)]
                } else {
                    self.u_prev
                };
            }
        }
        // Clamp to the limits (removes solver-tolerance overshoot; makes the
        // fallback feasible w.r.t. box and rate).
        let mut prev = self.u_prev;
        for k in 0..n {
            let rb = data.rate_bound(k);
            let u = self.plan[k]
                .clamp(prev - rb, prev + rb)
                .clamp(-self.cfg.steer_max, self.cfg.steer_max);
            self.plan[k] = if u.is_finite() { u } else { 0.0 };
            prev = self.plan[k];
        }
        self.plan_prev.copy_from_slice(&self.plan);
        self.have_plan = true;
        let steer = self.plan[0];

        // Diagnostics: predicted trajectory under the plan.
        self.diag.predicted_e_y.clear();
        self.diag.predicted_e_psi.clear();
        self.diag.predicted_steer.clear();
        let mut x = x0;
        for k in 0..n {
            let st = &self.stages[k];
            x = st.a * x + st.b * self.plan[k] + st.w;
            self.diag.predicted_e_y.push(x[M::EY]);
            self.diag.predicted_e_psi.push(x[M::EPSI]);
            self.diag.predicted_steer.push(self.plan[k]);
        }
        self.x0_last = x0;
        self.diag.status = solve_status;
        self.diag.iterations = iterations;
        self.diag.e_y = pose.e_y;
        self.diag.e_psi = pose.e_psi;

        self.ring_push(steer, d);
        self.u_prev = steer;
        self.diag.solve_time_s = t0.elapsed().as_secs_f64();
        Ok(Command {
            steer,
            speed: Some(sc.speed),
            accel: Some(sc.accel),
        })
    }
}

enum Kind {
    Kinematic(Box<Engine<3, KinematicErrorModel>>),
    Dynamic(Box<Engine<4, DynamicErrorModel>>),
}

/// Lateral LTV-MPC lane-keeping controller (steering from the QP, speed
/// from [`SpeedTracker`]).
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

impl LateralMpc {
    /// Validate the configuration and preallocate everything.
    pub fn new(config: MpcConfig) -> Result<Self, MpcError> {
        config.validate()?;
        let kind = match config.model {
            PredictionModel::Kinematic {
                steer_time_constant,
            } => {
                let m = KinematicErrorModel {
                    wheelbase: config.params.wheelbase(),
                    tau: steer_time_constant,
                };
                Kind::Kinematic(Box::new(Engine::new(config, m)?))
            }
            PredictionModel::Dynamic => {
                let m = DynamicErrorModel::new(config.params)?;
                Kind::Dynamic(Box::new(Engine::new(config, m)?))
            }
        };
        Ok(Self { kind })
    }

    /// The configuration in use.
    pub fn config(&self) -> &MpcConfig {
        match &self.kind {
            Kind::Kinematic(e) => &e.cfg,
            Kind::Dynamic(e) => &e.cfg,
        }
    }

    /// The planned steering sequence of the last step (radians, one per stage).
    pub fn plan(&self) -> &[f64] {
        match &self.kind {
            Kind::Kinematic(e) => &e.plan,
            Kind::Dynamic(e) => &e.plan,
        }
    }

    /// Model speed (m/s) and curvature (1/m) used at each stage of the last step.
    pub fn stage_profile(&self) -> (&[f64], &[f64]) {
        match &self.kind {
            Kind::Kinematic(e) => (&e.v_stage, &e.kappa_stage),
            Kind::Dynamic(e) => (&e.v_stage, &e.kappa_stage),
        }
    }

    /// The dense QP of the last step (condensed formulation; `None` for
    /// sparse): `½ zᵀ P z + qᵀ z` s.t. `l ≤ A z ≤ u`, with the solution of
    /// the last solve (before the controller's clamping and fallback).
    pub fn dense_qp(&self) -> Option<&DenseQp> {
        match &self.kind {
            Kind::Kinematic(e) => e.qp.dense_qp(),
            Kind::Dynamic(e) => e.qp.dense_qp(),
        }
    }

    /// The delay-compensated initial error state of the last step
    /// (kinematic: `[e_y, e_ψ, δ]`, dynamic: `[e_y, ė_y, e_ψ, ė_ψ]`).
    pub fn initial_state(&self) -> &[f64] {
        match &self.kind {
            Kind::Kinematic(e) => e.x0_last.as_slice(),
            Kind::Dynamic(e) => e.x0_last.as_slice(),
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
        }
    }

    fn diagnostics(&self) -> &Diagnostics {
        match &self.kind {
            Kind::Kinematic(e) => &e.diag,
            Kind::Dynamic(e) => &e.diag,
        }
    }

    fn reset(&mut self) {
        match &mut self.kind {
            Kind::Kinematic(e) => e.reset(),
            Kind::Dynamic(e) => e.reset(),
        }
    }
}
