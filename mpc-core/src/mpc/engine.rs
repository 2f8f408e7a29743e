//! The per-step MPC engine for one prediction model (generic over the
//! state size): measurement, disturbance observer, delay compensation,
//! stages, terminal cost, QP, plan bookkeeping. See the `mpc` module docs.

// Index loops mirror the maths (stage k).
#![allow(clippy::needless_range_loop)]

use super::config::{Discretization, MpcConfig, SpeedPrediction, MAX_DELAY_STEPS};
use super::model::{ErrorModel, Stage, StageModel, ND};
use super::problem::{LaneData, ProblemData};
use super::qp::{QpSettings, QpStatus};
use super::terminal::Terminal;
use super::HorizonQp;
use crate::controller::{Command, Diagnostics, SolveStatus, VehicleState};
use crate::speed::{curvature_speed_limit, SpeedCommand, SpeedTracker};
use crate::MpcError;
use nalgebra::{SMatrix, SVector};
use std::time::Instant;
use vehicle_models::path::wrap_angle;
use vehicle_models::{FrenetPose, Path};

/// Size of the ring of issued commands (delay periods + the two the
/// observer's prediction needs).
const RING: usize = MAX_DELAY_STEPS + 2;
/// Slots of the stage cache: `STAGE_SETS` sets of `STAGE_WAYS` (set
/// associative, first in first out within a set). A step looks up about
/// `N + 5` keys; direct-mapped, 64 slots lost a third of them to collisions
/// every step on a curving road (a matrix exponential each); with 4 ways a
/// key is evicted only when 4 others of the step share its set (about 1 %
/// for ~35 random keys in 32 sets, a Poisson estimate; measured on the 1:10
/// authors' track, 11.5 exponentials a step became 4.2, the new curvature
/// cells).
const STAGE_WAYS: usize = 4;
const STAGE_SETS: usize = 32;
const STAGE_CACHE: usize = STAGE_WAYS * STAGE_SETS;
/// Recently computed terminal costs kept for exact reuse.
const TERMINAL_CACHE: usize = 4;

/// Offset-free disturbance observer state (see [`super::ObserverConfig`]).
#[derive(Debug, Clone, Copy)]
struct Observer<const NX: usize> {
    /// Disturbance estimate (model units, see the models).
    d: SVector<f64, ND>,
    /// Prediction of the next measured state without the disturbance.
    x_pred: SVector<f64, NX>,
    /// Effect of the disturbance on that prediction.
    b_d: SMatrix<f64, NX, ND>,
    have_pred: bool,
}

impl<const NX: usize> Default for Observer<NX> {
    fn default() -> Self {
        Self {
            d: SVector::zeros(),
            x_pred: SVector::zeros(),
            b_d: SMatrix::zeros(),
            have_pred: false,
        }
    }
}

/// The model-specific engine.
pub(crate) struct Engine<const NX: usize, M: ErrorModel<NX>> {
    pub(crate) cfg: MpcConfig,
    model: M,
    pub(crate) qp: HorizonQp<NX>,
    stages: Vec<Stage<NX>>,
    q_diag: SVector<f64, NX>,
    terminal: Terminal<NX>,
    terminal_cache: [([u64; 3], Terminal<NX>); TERMINAL_CACHE],
    terminal_next: usize,
    /// Direct-mapped by a hash of the key (speed, curvature of the linear
    /// part, duration); allocated once.
    stage_cache: Vec<([u64; 3], StageModel<NX>)>,
    /// Next way to replace in each set of the stage cache.
    stage_victim: [u8; STAGE_SETS],
    pub(crate) plan: Vec<f64>,
    plan_prev: Vec<f64>,
    have_plan: bool,
    /// Issued commands, newest at `ring_head`.
    ring: [f64; RING],
    ring_head: usize,
    u_prev: f64,
    have_prev: bool,
    s_hint: Option<f64>,
    /// The last projection: the hint it started from and the pose (the
    /// shadowing engine of `Auto` reuses it instead of projecting again).
    pub(crate) projected: Option<(Option<f64>, FrenetPose)>,
    pub(crate) speed: SpeedTracker,
    pub(crate) diag: Diagnostics,
    obs: Observer<NX>,
    /// Stage speeds (m/s) and mean curvatures (1/m) of the last step.
    pub(crate) v_stage: Vec<f64>,
    pub(crate) kappa_stage: Vec<f64>,
    /// Look-ahead of the speed command: per stage `(s at its end, mean
    /// curvature, heading at its end)`, reused by the stages that cover the
    /// same stretch of path.
    ahead: Vec<(f64, f64, f64)>,
    pub(crate) x0_last: SVector<f64, NX>,
    /// `ln(1 + speed_resolution)`: the speed grid's step in `ln v`.
    speed_grid_step: f64,
}

/// What `observe` measured in a step.
struct Measured<const NX: usize> {
    pose: FrenetPose,
    x: SVector<f64, NX>,
    v_meas: f64,
    v_model: f64,
}

impl<const NX: usize, M: ErrorModel<NX>> Engine<NX, M> {
    pub(crate) fn new(cfg: MpcConfig, model: M) -> Result<Self, MpcError> {
        let n = cfg.horizon;
        let settings = QpSettings {
            max_iter: cfg.max_iter,
            time_limit_s: cfg.time_budget_s,
            fast_path: cfg.fast_path,
            ..QpSettings::default()
        };
        let lanes = cfg.lane_bounds.is_some();
        let qp = HorizonQp::new(&cfg.formulation, n, lanes, &settings)?;
        let q_diag = M::q_diag(&cfg.weights);
        let speed = SpeedTracker::new(cfg.speed)?;
        let diag = Diagnostics {
            predicted_e_y: Vec::with_capacity(n),
            predicted_e_psi: Vec::with_capacity(n),
            predicted_steer: Vec::with_capacity(n),
            ..Diagnostics::default()
        };
        let terminal = Terminal::diagonal(&q_diag);
        Ok(Self {
            model,
            qp,
            stages: vec![Stage::default(); n],
            q_diag,
            terminal,
            terminal_cache: [([u64::MAX; 3], terminal); TERMINAL_CACHE],
            terminal_next: 0,
            stage_cache: vec![([u64::MAX; 3], StageModel::default()); STAGE_CACHE],
            stage_victim: [0; STAGE_SETS],
            plan: vec![0.0; n],
            plan_prev: vec![0.0; n],
            have_plan: false,
            ring: [0.0; RING],
            ring_head: 0,
            u_prev: 0.0,
            have_prev: false,
            s_hint: None,
            projected: None,
            speed,
            diag,
            obs: Observer::default(),
            v_stage: vec![0.0; n],
            kappa_stage: vec![0.0; n],
            ahead: vec![(0.0, 0.0, 0.0); n],
            x0_last: SVector::zeros(),
            speed_grid_step: cfg.speed_resolution.ln_1p(),
            cfg,
        })
    }

    pub(crate) fn reset(&mut self) {
        self.plan.fill(0.0);
        self.plan_prev.fill(0.0);
        self.have_plan = false;
        self.ring = [0.0; RING];
        self.ring_head = 0;
        self.u_prev = 0.0;
        self.have_prev = false;
        self.s_hint = None;
        self.projected = None;
        self.obs = Observer::default();
        self.speed.reset();
        self.diag.status = SolveStatus::NotApplicable;
        self.diag.iterations = 0;
        self.diag.predicted_e_y.clear();
        self.diag.predicted_e_psi.clear();
        self.diag.predicted_steer.clear();
    }

    /// The disturbance estimate (model units).
    pub(crate) fn disturbance(&self) -> [f64; ND] {
        [self.obs.d[0], self.obs.d[1]]
    }

    /// Path heading at `s`, continued with the end curvature beyond the
    /// ends of an open path (so a short camera path is extrapolated along
    /// its own arc rather than by a straight line).
    fn heading_at(path: &Path, s: f64) -> f64 {
        if path.is_closed() {
            return path.sample(s).heading;
        }
        let len = path.length();
        let sc = s.clamp(0.0, len);
        let p = path.sample(sc);
        let k = if p.curvature.is_finite() {
            p.curvature
        } else {
            0.0
        };
        p.heading + k * (s - sc)
    }

    /// Mean curvature over `[s0, s0 + ds]` (1/m): the heading change over
    /// the stage divided by its length (exact for the path's yaw-rate
    /// term over the stage).
    fn mean_kappa(path: &Path, s0: f64, ds: f64, h0: f64) -> (f64, f64) {
        let h1 = Self::heading_at(path, s0 + ds);
        let k = if ds > 1e-9 {
            wrap_angle(h1 - h0) / ds
        } else {
            path.sample(s0).curvature
        };
        (if k.is_finite() { k } else { 0.0 }, h1)
    }

    /// Total input delay `(m, f)`: `m` whole control periods plus `f` s (`0 ≤ f < dt`).
    fn delay_split(&self, dt: f64) -> (usize, f64) {
        let total = self.cfg.delay_steps as f64 * dt + self.cfg.delay_s;
        let total = total.min(MAX_DELAY_STEPS as f64 * dt);
        let m = ((total / dt) + 1e-9).floor();
        let f = total - m * dt;
        (m as usize, if f > 1e-9 * dt { f } else { 0.0 })
    }

    fn ring_push(&mut self, u: f64) {
        self.ring_head = (self.ring_head + 1) % RING;
        self.ring[self.ring_head] = u;
    }

    /// The `i`-th newest issued command (`i ≥ 1`).
    fn hist(&self, i: usize) -> f64 {
        let i = i.clamp(1, RING);
        self.ring[(self.ring_head + RING - (i - 1)) % RING]
    }

    /// Curvature (1/m) at which the linear part of a stage at `kappa` is
    /// evaluated: 1 for a model affine in the curvature (the entry is scaled),
    /// else `kappa` on the grid of [`MpcConfig::curvature_resolution`].
    fn linear_kappa(&self, kappa: f64) -> f64 {
        let r = self.cfg.curvature_resolution;
        if M::AFFINE_IN_KAPPA {
            1.0
        } else if r == 0.0 || !kappa.is_finite() {
            kappa
        } else {
            // `+ 0.0` turns −0 into +0: one key for the straight.
            (kappa / r).round() * r + 0.0
        }
    }

    /// Key of the stage and terminal caches: the bits of the speed, the
    /// curvature of the linear part ([`Self::linear_kappa`]) and the duration.
    fn linear_key(&self, v: f64, kappa: f64, dt: f64) -> [u64; 3] {
        [
            v.to_bits(),
            self.linear_kappa(kappa).to_bits(),
            dt.to_bits(),
        ]
    }

    /// Cache slot of the linearised, discretised stage at speed `v`,
    /// curvature `kappa` and duration `dt`. Its linear part is cached by
    /// [`Self::linear_key`], which skips the matrix exponential whenever the
    /// key repeats exactly.
    fn stage_slot(&mut self, v: f64, kappa: f64, dt: f64) -> Result<usize, MpcError> {
        let key = self.linear_key(v, kappa, dt);
        let h = (key[0] ^ key[1].rotate_left(21) ^ key[2].rotate_left(42))
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let set = (h >> 32) as usize % STAGE_SETS * STAGE_WAYS;
        if let Some(way) = (0..STAGE_WAYS).find(|&w| self.stage_cache[set + w].0 == key) {
            return Ok(set + way);
        }
        let victim = &mut self.stage_victim[set / STAGE_WAYS];
        let slot = set + *victim as usize;
        *victim = ((*victim as usize + 1) % STAGE_WAYS) as u8;
        let k_lin = f64::from_bits(key[1]);
        self.stage_cache[slot] = (key, self.model.stage_model(v, k_lin, dt)?);
        Ok(slot)
    }

    /// The stage in cache slot `slot` at curvature `kappa` (1/m) and
    /// disturbance `d`: the equilibrium and the affine term are always those
    /// of the exact curvature ([`ErrorModel::with_affine`]). Built straight
    /// into its destination by the callers (a stage of the dynamic model is
    /// 42 numbers; copies of it through results were 5 % of a step).
    #[inline]
    fn stage_at(&self, slot: usize, kappa: f64, d: &SVector<f64, ND>) -> Stage<NX> {
        let entry = &self.stage_cache[slot].1;
        let st = if self.linear_kappa(kappa).to_bits() == kappa.to_bits() {
            entry.stage
        } else {
            self.model.with_affine(entry, kappa)
        };
        entry.disturb(st, d)
    }

    /// One propagation segment of `dur` s from arc length `s` (heading `h`)
    /// at model speed `v` and travel speed `v_travel`; returns the cache
    /// slot of its stage, its mean curvature and the new `(s, h)`.
    #[allow(clippy::too_many_arguments)]
    fn segment(
        &mut self,
        path: &Path,
        s: f64,
        h: f64,
        v: f64,
        v_travel: f64,
        dur: f64,
    ) -> Result<(usize, f64, f64, f64), MpcError> {
        let ds = v_travel * dur;
        let (kappa, h1) = Self::mean_kappa(path, s, ds, h);
        let slot = self.stage_slot(v, kappa, dur)?;
        Ok((slot, kappa, s + ds, h1))
    }

    /// `v` (m/s, > 0) rounded to the speed grid `anchor (1 + r)^k` of
    /// [`MpcConfig::speed_resolution`]; `v` itself when `r = 0`.
    fn on_speed_grid(&self, v: f64) -> f64 {
        let r = self.cfg.speed_resolution;
        if r == 0.0 || v.is_nan() || v <= 0.0 {
            return v;
        }
        let anchor = if self.cfg.v_ref > 0.0 {
            self.cfg.v_ref
        } else {
            1.0
        };
        let step = self.speed_grid_step;
        let k = ((v / anchor).ln() / step).round();
        if k == 0.0 {
            anchor
        } else {
            anchor * (k * step).exp()
        }
    }

    /// Stage speed model: returns (v used by the model, stage time, stage
    /// length). The speed is put on the speed grid before the floors.
    fn stage_geometry(&self, v: f64) -> (f64, f64, f64) {
        let n = self.cfg.horizon as f64;
        let v = self.on_speed_grid(v);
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

    /// Project, measure and update the disturbance observer. `known`: a
    /// projection of this state on this path by another engine (the hint it
    /// started from, the pose), used when that hint is this engine's own.
    fn observe(
        &mut self,
        state: &VehicleState,
        path: &Path,
        dt: f64,
        known: Option<(Option<f64>, FrenetPose)>,
    ) -> Result<Measured<NX>, MpcError> {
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
        let pose = match known {
            Some((hint, pose)) if hint == self.s_hint => pose,
            _ => path.project(state.x, state.y, state.yaw, self.s_hint)?,
        };
        if !(pose.s.is_finite() && pose.e_y.is_finite() && pose.e_psi.is_finite()) {
            return Err(MpcError::BadPath("projection is not finite".into()));
        }
        self.projected = Some((self.s_hint, pose));
        self.s_hint = Some(pose.s);
        if !self.have_prev {
            self.u_prev = state.steer.clamp(-self.cfg.steer_max, self.cfg.steer_max);
            self.ring = [self.u_prev; RING];
            self.have_prev = true;
        }
        let v_meas = state.v.max(0.0);
        let (v_model, _, _) = self.stage_geometry(v_meas);
        let x = M::measure(&pose, state, v_model);
        if let (Some(o), true) = (self.cfg.observer, self.obs.have_pred) {
            // d̂ ← d̂ + γ B_d⁺ (x − x̂): least-squares fit of the innovation.
            let innov = x - self.obs.x_pred - self.obs.b_d * self.obs.d;
            let btb = self.obs.b_d.transpose() * self.obs.b_d;
            if let Some(inv) = btb.try_inverse() {
                let gamma = 1.0 - (-dt / o.time_constant).exp();
                let step = inv * (self.obs.b_d.transpose() * innov) * gamma;
                let d = self.obs.d + step;
                if d.iter().all(|v| v.is_finite()) {
                    self.obs.d = d;
                }
            }
        }
        Ok(Measured {
            pose,
            x,
            v_meas,
            v_model,
        })
    }

    /// Record the issued command `u` and predict the next measurement for the observer.
    fn finish(
        &mut self,
        meas: &Measured<NX>,
        path: &Path,
        dt: f64,
        u: f64,
    ) -> Result<(), MpcError> {
        self.ring_push(u);
        self.u_prev = u;
        if self.cfg.observer.is_none() {
            return Ok(());
        }
        // Inputs applied over [t, t + dt): hist(m + 2) for f s, then hist(m + 1).
        let (m, f) = self.delay_split(dt);
        let (s, h) = (meas.pose.s, meas.pose.heading);
        let (v, vt) = (meas.v_model, meas.v_meas);
        let mut x = meas.x;
        let mut bd = SMatrix::<f64, NX, ND>::zeros();
        let (mut s, mut h) = (s, h);
        for (dur, u) in [(f, self.hist(m + 2)), (dt - f, self.hist(m + 1))] {
            if dur <= 0.0 {
                continue;
            }
            let (slot, kappa, s1, h1) = self.segment(path, s, h, v, vt, dur)?;
            let st = self.stage_at(slot, kappa, &SVector::zeros());
            x = st.a * x + st.b * u + st.w;
            bd = st.a * bd + self.stage_cache[slot].1.b_d;
            (s, h) = (s1, h1);
        }
        self.obs.x_pred = x;
        self.obs.b_d = bd;
        self.obs.have_pred = x.iter().all(|v| v.is_finite());
        Ok(())
    }

    /// Keep the observer and the command history of an inactive engine
    /// current with the command `u` another engine issued (model switching);
    /// `known` is that engine's projection of the same state on the same path.
    pub(crate) fn shadow(
        &mut self,
        state: &VehicleState,
        path: &Path,
        dt: f64,
        u: f64,
        known: Option<(Option<f64>, FrenetPose)>,
    ) -> Result<(), MpcError> {
        let meas = self.observe(state, path, dt, known)?;
        self.finish(&meas, path, dt, u)
    }

    /// Become the active engine: take over the speed loop of the engine
    /// that was active; plan afresh (no shifted plan of an old step).
    pub(crate) fn take_over(&mut self, speed: &SpeedTracker) {
        self.have_plan = false;
        self.speed = speed.clone();
    }

    /// Delay compensation: the measured state propagated through the
    /// commands in flight; returns it with the arc length and path heading
    /// where the plan starts.
    fn compensate_delay(
        &mut self,
        meas: &Measured<NX>,
        path: &Path,
        dt: f64,
    ) -> Result<(SVector<f64, NX>, f64, f64), MpcError> {
        let (m, f) = self.delay_split(dt);
        let d_hat = self.obs.d;
        let mut x0 = meas.x;
        let (mut s, mut h) = (meas.pose.s, meas.pose.heading);
        // Over [t, t + m dt + f): hist(m + 1) for f s, then hist(m) … hist(1).
        for i in (0..=m).rev() {
            let dur = if i == m { f } else { dt };
            if dur <= 0.0 {
                continue;
            }
            let u = self.hist(i + 1);
            let (slot, kappa, s1, h1) = self.segment(path, s, h, meas.v_model, meas.v_meas, dur)?;
            let st = self.stage_at(slot, kappa, &d_hat);
            x0 = st.a * x0 + st.b * u + st.w;
            (s, h) = (s1, h1);
        }
        if !x0.iter().all(|v| v.is_finite()) {
            return Err(MpcError::Numerical("delay propagation diverged".into()));
        }
        Ok((x0, s, h))
    }

    /// Speed command (curvature ahead), speed prediction and the stages of
    /// the horizon from arc length `s` (path heading `h`).
    fn build_stages(
        &mut self,
        path: &Path,
        mut s: f64,
        mut h: f64,
        vt: f64,
        dt: f64,
    ) -> Result<SpeedCommand, MpcError> {
        let n = self.cfg.horizon;
        let d_hat = self.obs.d;
        let (_, _, ds0) = self.stage_geometry(vt);
        let mut kmax: f64 = 0.0;
        let (mut sk, mut hk) = (s, h);
        for k in 0..n {
            let (kap, h1) = Self::mean_kappa(path, sk, ds0, hk);
            kmax = kmax.max(kap.abs());
            (sk, hk) = (sk + ds0, h1);
            self.ahead[k] = (sk, kap, h1);
        }
        let sc = self.speed.step(vt, self.cfg.v_ref, kmax, dt);
        let (a_acc, a_dec, ay_max) = {
            let c = self.speed.config();
            (c.accel_max, c.decel_max, c.lat_accel_max)
        };
        let mut v = vt;
        for k in 0..n {
            let (v_eff, dt_k, ds_k) = self.stage_geometry(v);
            // Distance stages (or a constant speed) cover the stretches the
            // look-ahead already measured.
            let (s_end, k_ahead, h_ahead) = self.ahead[k];
            let (kappa, h1) = if ds_k == ds0 && s_end == s + ds_k {
                (k_ahead, h_ahead)
            } else {
                Self::mean_kappa(path, s, ds_k, h)
            };
            let slot = self.stage_slot(v_eff, kappa, dt_k)?;
            self.stages[k] = self.stage_at(slot, kappa, &d_hat);
            self.v_stage[k] = v_eff;
            self.kappa_stage[k] = kappa;
            if self.cfg.speed_prediction == SpeedPrediction::Tracker {
                // Next stage's speed: towards the target, curvature-limited.
                let v_t = sc.speed.max(0.0).min(curvature_speed_limit(kappa, ay_max));
                v = (v + (v_t - v).clamp(-a_dec * dt_k, a_acc * dt_k)).max(0.0);
            }
            s += ds_k;
            h = h1;
        }
        Ok(sc)
    }

    pub(crate) fn step(
        &mut self,
        state: &VehicleState,
        path: &Path,
        dt: f64,
    ) -> Result<Command, MpcError> {
        let t0 = Instant::now();
        let meas = self.observe(state, path, dt, None)?;
        let (x0, s, h) = self.compensate_delay(&meas, path, dt)?;
        let sc = self.build_stages(path, s, h, meas.v_meas, dt)?;
        self.update_terminal();
        let lane = self.cfg.lane_bounds.map(|l| LaneData {
            margin: l.margin(),
            l1: l.slack_weight_l1,
            l2: l.slack_weight_l2,
        });
        let data = ProblemData {
            stages: &self.stages,
            x0,
            q_diag: self.q_diag,
            p_f: self.terminal.p_xx,
            p_xu: self.terminal.p_xu,
            p_uu: self.terminal.p_uu,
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
        let solve_status = self.accept_plan(status, dt);
        let steer = self.plan[0];
        self.fill_diagnostics(x0, &meas.pose, solve_status, iterations);
        self.finish(&meas, path, dt, steer)?;
        self.diag.solve_time_s = t0.elapsed().as_secs_f64();
        Ok(Command {
            steer,
            speed: Some(sc.speed),
            accel: Some(sc.accel),
        })
    }

    /// Diagnostics of the step: the trajectory predicted under the plan.
    fn fill_diagnostics(
        &mut self,
        x0: SVector<f64, NX>,
        pose: &FrenetPose,
        status: SolveStatus,
        iterations: u32,
    ) {
        self.diag.predicted_e_y.clear();
        self.diag.predicted_e_psi.clear();
        self.diag.predicted_steer.clear();
        let mut x = x0;
        for (st, &u) in self.stages.iter().zip(&self.plan) {
            x = st.a * x + st.b * u + st.w;
            self.diag.predicted_e_y.push(x[M::EY]);
            self.diag.predicted_e_psi.push(x[M::EPSI]);
            self.diag.predicted_steer.push(u);
        }
        self.x0_last = x0;
        self.diag.status = status;
        self.diag.iterations = iterations;
        self.diag.e_y = pose.e_y;
        self.diag.e_psi = pose.e_psi;
    }

    /// Terminal cost of the last stage (cached by its speed, the curvature
    /// of its linear part and its duration: it depends on `A` and `B` only).
    fn update_terminal(&mut self) {
        let n = self.cfg.horizon;
        let key = self.linear_key(
            self.v_stage[n - 1],
            self.kappa_stage[n - 1],
            self.stages[n - 1].dt,
        );
        if let Some((_, t)) = self.terminal_cache.iter().find(|(k, _)| *k == key) {
            self.terminal = *t;
            return;
        }
        let w = &self.cfg.weights;
        // On failure keep the previous terminal cost.
        if let Ok(t) = M::terminal(&self.stages[n - 1], &self.q_diag, w.r_delta_ff, w.r_ddelta) {
            self.terminal = t;
        }
        self.terminal_cache[self.terminal_next] = (key, self.terminal);
        self.terminal_next = (self.terminal_next + 1) % TERMINAL_CACHE;
    }

    /// Copy a usable QP solution into the plan (else the shifted previous
    /// plan) and clamp it to the limits; returns the step's status.
    fn accept_plan(&mut self, status: QpStatus, dt: f64) -> SolveStatus {
        let n = self.cfg.horizon;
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
            let rb = self.cfg.steer_rate_max * if k == 0 { dt } else { self.stages[k].dt };
            let u = self.plan[k]
                .clamp(prev - rb, prev + rb)
                .clamp(-self.cfg.steer_max, self.cfg.steer_max);
            self.plan[k] = if u.is_finite() { u } else { 0.0 };
            prev = self.plan[k];
        }
        self.plan_prev.copy_from_slice(&self.plan);
        self.have_plan = true;
        solve_status
    }
}
