//! The closed loop: a CommonRoad single-track plant behind a steering
//! actuator, a perception, and a controller.
//!
//! Plant: `vehicle_models::models::SingleTrack` (state
//! `[s_x, s_y, δ, v, ψ, ψ̇, β]` at the CoG, inputs steering rate and
//! acceleration) with the scenario's car parameters, integrated by RK4 at
//! `ceil(plant_rate_hz / control_rate_hz)` steps per control period. The
//! controller's steering angle is held over the period and goes through a
//! `SteeringActuator` each plant step: pure delay `steer_delay_s`, a
//! first-order servo lag `steer_time_constant_s`, and the car's rate and
//! angle limits; the actuator's new angle gives the
//! plant's steering-rate input. Longitudinal: a P loop `a = speed_kp (v* − v)`
//! clamped to ±`accel_limit`, with `v*` the scenario's speed profile at the
//! car's arc length (or the `speed` override); with
//! [`SpeedSource::Controller`] the controller's own speed command is used
//! where it gives one. The default keeps the speed the same for every
//! controller so that lateral metrics compare like with like.
//!
//! Each control period: record the row (true errors by projecting the CoG on
//! the scenario's centre line), update the perception, run the controller
//! (its wall-clock time is recorded), then integrate the plant. The run ends at
//! the scenario's duration, at the end of an open road (arc length within
//! `end_margin_lane_widths` lane widths of the end), or early when the car
//! leaves the road (|e_y| > one lane width), the controller errors or the
//! state becomes non-finite; the last three leave `completed = false`.
//!
//! Determinism: the noise, frame drops and the renderer's sensor noise are
//! drawn from generators seeded by [`SimConfig::seed`]; everything but the
//! wall-clock columns is identical for equal seeds.

use std::collections::VecDeque;
use std::time::Instant;

use lanekit::search::LaneStatus;
use mpc_core::{Command, Controller, VehicleState};
use nalgebra::SVector;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use vehicle_models::actuators::{SteeringActuator, SteeringConfig};
use vehicle_models::integrate::rk4_step;
use vehicle_models::models::st::{DELTA, PSI, SX, SY, V, YAW_RATE};
use vehicle_models::models::SingleTrack;
use vehicle_models::Path;

use crate::controllers::{self, ControllerKind};
use crate::faults::{FaultConfig, FrameFault, SafeStopConfig, Supervisor};
use crate::perception::{CameraState, Detection, PerceptionConfig, TruthConfig};
use crate::record::{LaneState, Run, TimeSeries};
use crate::scenario::Scenario;
use crate::TestbedError;

/// Where the longitudinal speed target comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SpeedSource {
    /// The scenario's speed profile (or the `speed` override) for every controller.
    #[default]
    Scenario,
    /// The controller's `Command::speed`/`accel` where it gives one, else the scenario's.
    Controller,
}

/// Closed-loop settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// What the controller sees.
    pub perception: PerceptionConfig,
    /// Controller rate, Hz (> 0).
    pub control_rate_hz: f64,
    /// Plant integration rate, Hz (≥ 100 and ≥ the control rate).
    pub plant_rate_hz: f64,
    /// Seed of every random draw.
    pub seed: u64,
    /// Constant speed overriding the scenario's profile, m/s (> 0).
    pub speed: Option<f64>,
    /// Duration overriding the scenario's, s (> 0).
    pub duration_s: Option<f64>,
    /// Longitudinal P gain, 1/s (> 0).
    pub speed_kp: f64,
    /// Acceleration clamp, m/s² (> 0).
    pub accel_limit: f64,
    /// Source of the speed target.
    pub speed_source: SpeedSource,
    /// Open roads end this many lane widths before the centre line's end (≥ 0).
    pub end_margin_lane_widths: f64,
    /// Time constant of the steering servo's first-order lag, s (≥ 0).
    pub steer_time_constant_s: f64,
    /// Pure delay of the steering command, s (≥ 0; rounded to plant steps).
    pub steer_delay_s: f64,
    /// The car (plant and controller model); `None` = the scenario's
    /// ([`Scenario::vehicle`]).
    pub vehicle: Option<vehicle_models::VehicleParams>,
    /// Injected faults (camera faults need camera perception); default none.
    pub faults: FaultConfig,
    /// The safe-stop supervisor ([`crate::faults`]); enabled by default.
    pub safe_stop: SafeStopConfig,
}

impl Default for SimConfig {
    /// Camera in the loop, 30 Hz control, 180 Hz plant, seed 0, the
    /// scenario's speed and duration, `speed_kp` 2 1/s, ±3 m/s², end margin 6
    /// lane widths, a steering servo with 0.08 s lag behind a 0.02 s delay
    /// (a hobby servo and the command path of a 1:10 car).
    fn default() -> Self {
        Self {
            perception: PerceptionConfig::default(),
            control_rate_hz: 30.0,
            plant_rate_hz: 180.0,
            seed: 0,
            speed: None,
            duration_s: None,
            speed_kp: 2.0,
            accel_limit: 3.0,
            speed_source: SpeedSource::Scenario,
            end_margin_lane_widths: 6.0,
            steer_time_constant_s: 0.08,
            steer_delay_s: 0.02,
            vehicle: None,
            faults: FaultConfig::default(),
            safe_stop: SafeStopConfig::default(),
        }
    }
}

impl SimConfig {
    /// Checks every field's documented range and the perception.
    pub fn validate(&self) -> Result<(), TestbedError> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(TestbedError::config(format!(
                    "{name} must be finite and > 0, got {v}"
                )))
            }
        };
        pos("control_rate_hz", self.control_rate_hz)?;
        pos("plant_rate_hz", self.plant_rate_hz)?;
        if self.plant_rate_hz < 100.0 || self.plant_rate_hz < self.control_rate_hz {
            return Err(TestbedError::config(format!(
                "plant_rate_hz must be ≥ 100 and ≥ control_rate_hz, got {}",
                self.plant_rate_hz
            )));
        }
        if let Some(v) = self.speed {
            pos("speed", v)?;
        }
        if let Some(d) = self.duration_s {
            pos("duration_s", d)?;
        }
        pos("speed_kp", self.speed_kp)?;
        pos("accel_limit", self.accel_limit)?;
        if !(self.end_margin_lane_widths.is_finite() && self.end_margin_lane_widths >= 0.0) {
            return Err(TestbedError::config(format!(
                "end_margin_lane_widths must be finite and ≥ 0, got {}",
                self.end_margin_lane_widths
            )));
        }
        for (name, v) in [
            ("steer_time_constant_s", self.steer_time_constant_s),
            ("steer_delay_s", self.steer_delay_s),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(TestbedError::config(format!(
                    "{name} must be finite and in [0, 1] s, got {v}"
                )));
            }
        }
        if let Some(v) = &self.vehicle {
            v.validate()?;
        }
        self.faults.validate()?;
        if self.faults.has_camera_faults()
            && !matches!(self.perception, PerceptionConfig::Camera(_))
        {
            return Err(TestbedError::config(
                "faults: frozen frames, dropped-frame bursts, latency spikes and blackouts need camera perception",
            ));
        }
        self.safe_stop.validate()?;
        self.perception.validate()
    }

    /// [`Self::validate`] plus the sizes a run of `scenario` preallocates:
    /// at most [`MAX_CONTROL_PERIODS`] control periods (duration × control
    /// rate) and as many periods of perception latency, a plant rate of at
    /// most [`MAX_PLANT_RATE_HZ`] and at most [`MAX_PLANT_SUBSTEPS`] plant
    /// steps per control period. Values inside the ranges `validate` checks
    /// can still ask for more memory than exists (a 1e12 s latency); this is
    /// an error here instead of an allocation failure. It also refuses runs
    /// that could not record [`MIN_RUN_SAMPLES`] periods (see
    /// `check_run_length`: a speed above the car's `v_max`, a duration under
    /// two periods, an open road that ends before the start plus the end
    /// margin). The CLI and the Python bindings call this same check.
    pub fn validate_for(&self, scenario: &Scenario) -> Result<(), TestbedError> {
        self.validate()?;
        let duration = self.duration_s.unwrap_or(scenario.duration_s);
        let periods = duration * self.control_rate_hz;
        if !(periods.is_finite() && periods <= MAX_CONTROL_PERIODS) {
            return Err(TestbedError::config(format!(
                "duration {duration} s at {} Hz is {periods} control periods, more than {MAX_CONTROL_PERIODS}",
                self.control_rate_hz
            )));
        }
        let latency = match &self.perception {
            PerceptionConfig::Truth(t) => t.latency_s,
            PerceptionConfig::Camera(c) => c.latency_s,
        };
        let lag = latency * self.control_rate_hz;
        if !(lag.is_finite() && lag <= MAX_CONTROL_PERIODS) {
            return Err(TestbedError::config(format!(
                "latency_s {latency} s at {} Hz is {lag} control periods, more than {MAX_CONTROL_PERIODS}",
                self.control_rate_hz
            )));
        }
        if self.plant_rate_hz > MAX_PLANT_RATE_HZ {
            return Err(TestbedError::config(format!(
                "plant_rate_hz must be at most {MAX_PLANT_RATE_HZ} Hz, got {}",
                self.plant_rate_hz
            )));
        }
        let sub = self.plant_rate_hz / self.control_rate_hz;
        if !(sub.is_finite() && sub <= MAX_PLANT_SUBSTEPS) {
            return Err(TestbedError::config(format!(
                "plant_rate_hz / control_rate_hz = {sub} plant steps per period, more than {MAX_PLANT_SUBSTEPS}"
            )));
        }
        self.check_run_length(scenario, duration)
    }

    /// The part of [`Self::validate_for`] that makes sure a run can record
    /// [`MIN_RUN_SAMPLES`] control periods: speeds within the car's top
    /// speed (`VehicleParams::v_max`), on an open road a start before the
    /// point where the run stops (`end_margin_lane_widths` lane widths
    /// before the end), and a duration of at least that many periods.
    fn check_run_length(&self, scenario: &Scenario, duration: f64) -> Result<(), TestbedError> {
        let v_max = scenario.vehicle().v_max;
        let v = self
            .nominal_speed(scenario)
            .max(scenario.initial.v.unwrap_or(0.0));
        if v > v_max {
            return Err(TestbedError::config(format!(
                "speed {v:?} m/s is above the top speed of the scenario's car ({v_max} m/s, VehicleParams::v_max)"
            )));
        }
        if !scenario.closed {
            let (len, lw) = (scenario.centerline_length(), scenario.road.lane_width);
            let end = len - self.end_margin_lane_widths * lw;
            if scenario.initial.s >= end {
                return Err(TestbedError::config(format!(
                    "scenario {}: the run would stop before it starts: open roads stop end_margin_lane_widths ({}) × lane width ({lw} m) before the end of the {len:.3} m road, at s = {end:.3} m, and the car starts at s = {} m",
                    scenario.name, self.end_margin_lane_widths, scenario.initial.s
                )));
            }
        }
        let periods = (duration * self.control_rate_hz).round();
        if periods < MIN_RUN_SAMPLES as f64 {
            return Err(TestbedError::config(format!(
                "duration {duration:?} s at {} Hz is {periods} control periods; a run needs at least {MIN_RUN_SAMPLES} (MIN_RUN_SAMPLES)",
                self.control_rate_hz
            )));
        }
        Ok(())
    }

    /// The car of a run of `scenario`: [`Self::vehicle`] or the scenario's.
    pub fn vehicle_for(&self, scenario: &Scenario) -> vehicle_models::VehicleParams {
        self.vehicle.unwrap_or_else(|| scenario.vehicle())
    }

    /// The nominal speed of a run of `scenario` with this config, m/s.
    pub fn nominal_speed(&self, scenario: &Scenario) -> f64 {
        self.speed.unwrap_or_else(|| scenario.speed.nominal())
    }
}

/// Fewest control periods a run must record ([`run_with`] errors with
/// [`TestbedError::TooFewSamples`] otherwise): every metric of the summary
/// is defined from two samples on (rates need a pair).
pub const MIN_RUN_SAMPLES: usize = 2;
/// Most control periods of one run, and most periods of perception latency
/// (the time series and the latency queue are preallocated).
pub const MAX_CONTROL_PERIODS: f64 = 1_000_000.0;
/// Most plant steps per control period.
pub const MAX_PLANT_SUBSTEPS: f64 = 10_000.0;
/// Highest plant rate, Hz (the steering delay line is preallocated).
pub const MAX_PLANT_RATE_HZ: f64 = 100_000.0;

/// Runs `scenario` with the tuned controller `kind` (see [`controllers::build`]).
pub fn run(
    scenario: &Scenario,
    kind: ControllerKind,
    cfg: &SimConfig,
) -> Result<Run, TestbedError> {
    let v_nom = cfg.nominal_speed(scenario);
    let mut ctrl = controllers::build_for(
        kind,
        &cfg.vehicle_for(scenario),
        v_nom,
        1.0 / cfg.control_rate_hz,
        kind.tuned_knobs(scenario.scale),
        controllers::Servo::of(cfg),
    )?;
    let mut r = run_with(scenario, ctrl.as_mut(), cfg)?;
    r.controller = kind.name().to_string();
    Ok(r)
}

/// Rear-axle pose `[x, y, yaw]` of a CoG state with rear distance `l_r`.
fn rear_axle_pose(x: &SVector<f64, 7>, l_r: f64) -> [f64; 3] {
    let yaw = x[PSI];
    [x[SX] - l_r * yaw.cos(), x[SY] - l_r * yaw.sin(), yaw]
}

/// Initial ST state of `scenario` on `path` at speed `v0`.
fn initial_state(scenario: &Scenario, path: &Path, v0: f64, wheelbase: f64) -> SVector<f64, 7> {
    let i = &scenario.initial;
    let p = path.sample(i.s);
    let (sn, cn) = p.heading.sin_cos();
    let mut x = SVector::<f64, 7>::zeros();
    x[SX] = p.x - sn * i.e_y;
    x[SY] = p.y + cn * i.e_y;
    x[PSI] = p.heading + i.e_psi;
    x[V] = i.v.unwrap_or(v0);
    x[YAW_RATE] = x[V] * p.curvature;
    x[DELTA] = (wheelbase * p.curvature).atan();
    x
}

/// The camera's side of the loop: detections waiting for their latency,
/// recycled point buffers and the reference path the controller follows.
struct CameraLink {
    /// (time the detection reaches the controller, s; its status; its world
    /// points; the exposure time of its frame, s).
    pending: VecDeque<(f64, LaneStatus, Vec<[f64; 2]>, f64)>,
    spare: Vec<Vec<[f64; 2]>>,
    /// The camera's reference path (world frame), once a detection arrived.
    path: Option<Path>,
}

impl CameraLink {
    fn new(n_points: usize) -> Self {
        Self {
            pending: VecDeque::with_capacity(8),
            spare: (0..8).map(|_| Vec::with_capacity(n_points)).collect(),
            path: None,
        }
    }

    /// The frame due at `t` (s) taken at rear-axle pose `p_ra`, speed `v`
    /// (m/s): dropped (randomly or by a fault) or detected and queued for
    /// its latency. Returns the detection.
    fn capture(
        &mut self,
        cam: &mut CameraState,
        faults: &FaultConfig,
        t: f64,
        p_ra: [f64; 3],
        v: f64,
        rng: &mut StdRng,
    ) -> Result<Option<Detection>, TestbedError> {
        cam.next_frame_t += cam.period;
        let random_drop = cam.drop_p > 0.0 && rng.random::<f64>() < cam.drop_p;
        let fault = faults.frame(t, cam.period);
        if random_drop || fault == FrameFault::Dropped {
            return Ok(None);
        }
        let det = cam.detect(t, p_ra, v, rng, fault)?;
        let mut pts = self.spare.pop().unwrap_or_default();
        cam.world_points(&det, &mut pts);
        let arrival = t + cam.latency + faults.extra_latency(t);
        self.pending
            .push_back((arrival, det.estimate.status, pts, det.exposure));
        Ok(Some(det))
    }

    /// Hands the controller every detection that arrived by `t` (s): a fresh,
    /// usable one becomes the reference path; a measured one (ok / one side)
    /// tells the supervisor the lane is seen. Returns the lane state of the
    /// last one ([`LaneState::NoFrame`] when none arrived).
    fn deliver(&mut self, t: f64, supervisor: &mut Supervisor, travelled: f64) -> LaneState {
        let mut lane = LaneState::NoFrame;
        while self.pending.front().is_some_and(|p| p.0 <= t + 1e-9) {
            let Some((_, status, pts, exposure)) = self.pending.pop_front() else {
                break;
            };
            lane = match status {
                LaneStatus::Ok => LaneState::Ok,
                LaneStatus::OneSide => LaneState::OneSide,
                LaneStatus::Predicted => LaneState::Predicted,
                LaneStatus::Lost => LaneState::Lost,
            };
            if !supervisor.is_fresh(exposure) {
                // A frozen camera's repeated frame: placing it at the
                // current pose would move the old lane with the car.
                lane = LaneState::Stale;
            } else if pts.len() >= 4 && pts.iter().flatten().all(|v| v.is_finite()) {
                let placed = match self.path.as_mut() {
                    Some(p) => p.set_waypoints(&pts, false).is_ok(),
                    None => {
                        self.path = Path::from_waypoints(&pts, false).ok();
                        self.path.is_some()
                    }
                };
                // A lane the tracker carries on odometry alone is dead
                // reckoning: trusted for `predicted_timeout_s` only.
                let measured = matches!(status, LaneStatus::Ok | LaneStatus::OneSide);
                if !placed {
                    lane = LaneState::Lost;
                } else if measured {
                    supervisor.trusted(t, exposure, travelled);
                } else if status == LaneStatus::Predicted {
                    supervisor.predicted(t, exposure);
                }
            }
            self.spare.push(pts);
        }
        lane
    }
}

/// The simulated car: the CommonRoad single-track plant behind the healthy
/// steering servo, with the servo faults of [`FaultConfig`] applied to it.
struct Car {
    plant: SingleTrack,
    /// The healthy servo (also the supervisor's nominal model).
    act: SteeringActuator,
    substeps: usize,
    /// Plant step, s.
    h: f64,
    steer_max: f64,
    /// Largest steering change per plant step, rad.
    rate_step: f64,
    /// A stuck servo's angle, rad.
    stuck_at: Option<f64>,
}

impl Car {
    /// One control period from state `x` at time `t` (s) under command `cmd`:
    /// the servo turns the wheels (or a servo fault does), the speed follows
    /// `target` (m/s) or the controller's command, or the brake decelerates
    /// at `brake` (m/s², the safe stop). Returns the new state.
    fn advance(
        &mut self,
        mut x: SVector<f64, 7>,
        cmd: &Command,
        cfg: &SimConfig,
        t: f64,
        target: f64,
        brake: Option<f64>,
    ) -> SVector<f64, 7> {
        let h = self.h;
        for j in 0..self.substeps {
            // A servo fault decides what the wheels really do.
            let healthy = self.act.step(cmd.steer, h);
            let delta_next = cfg.faults.servo_angle(
                t + j as f64 * h,
                healthy,
                x[DELTA],
                self.rate_step,
                self.steer_max,
                &mut self.stuck_at,
            );
            let v_delta = (delta_next - x[DELTA]) / h;
            let a = match (brake, cfg.speed_source, cmd.accel, cmd.speed) {
                (Some(decel), ..) => -decel,
                (None, SpeedSource::Controller, Some(a), _) => a,
                (None, SpeedSource::Controller, None, Some(v)) => cfg.speed_kp * (v - x[V]),
                _ => cfg.speed_kp * (target - x[V]),
            }
            .clamp(-cfg.accel_limit, cfg.accel_limit);
            x = rk4_step(&self.plant, &x, &SVector::<f64, 2>::new(v_delta, a), h);
        }
        x
    }
}

/// Runs `scenario` with an already built controller. The returned
/// [`Run::controller`] is the controller's [`Controller::name`].
///
/// Errors: [`SimConfig::validate_for`], the scenario's own validation, and
/// [`TestbedError::TooFewSamples`] when the run recorded fewer than
/// [`MIN_RUN_SAMPLES`] control periods (a run without metrics is not a
/// result); a run that stops early after that is an `Ok` run with
/// `completed = false` and its `abort_reason`.
pub fn run_with(
    scenario: &Scenario,
    ctrl: &mut dyn Controller,
    cfg: &SimConfig,
) -> Result<Run, TestbedError> {
    cfg.validate_for(scenario)?;
    scenario.validate()?;
    let params = cfg.vehicle_for(scenario);
    let plant = SingleTrack::try_new(params)?;
    let path = scenario.path()?;
    let lw = scenario.road.lane_width;
    let v_nom = cfg.nominal_speed(scenario);
    let speed_at = |s: f64| cfg.speed.unwrap_or_else(|| scenario.speed.at(s));
    let dt = 1.0 / cfg.control_rate_hz;
    let substeps = (cfg.plant_rate_hz / cfg.control_rate_hz - 1e-9)
        .ceil()
        .max(1.0) as usize;
    let h = dt / substeps as f64;
    let act = SteeringActuator::new(SteeringConfig {
        time_constant: cfg.steer_time_constant_s,
        delay_steps: (cfg.steer_delay_s / h).round() as usize,
        ..SteeringConfig::from_params(&params)
    })?;
    let duration = cfg.duration_s.unwrap_or(scenario.duration_s);
    let n_steps = (duration / dt).round() as usize;
    let end_s = path.length() - cfg.end_margin_lane_widths * lw;

    let mut rng = StdRng::seed_from_u64(cfg.seed);
    let mut x = initial_state(
        scenario,
        &path,
        speed_at(scenario.initial.s),
        params.wheelbase(),
    );
    let mut car = Car {
        plant,
        act,
        substeps,
        h,
        steer_max: params.steer_max,
        rate_step: params.steer_rate_max * h,
        stuck_at: None,
    };
    car.act.reset(x[DELTA]);
    ctrl.reset();

    // Perception state.
    let truth_cfg: Option<TruthConfig> = match &cfg.perception {
        PerceptionConfig::Truth(t) => Some(*t),
        PerceptionConfig::Camera(_) => None,
    };
    let mut camera = match &cfg.perception {
        PerceptionConfig::Camera(c) => Some(CameraState::new(c, scenario, cfg.seed)?),
        PerceptionConfig::Truth(_) => None,
    };
    let normal = |sd: f64| Normal::new(0.0, sd.max(0.0)).ok();
    let (n_ey, n_psi) = truth_cfg
        .map(|t| (normal(t.noise_e_y_std_m), normal(t.noise_e_psi_std_rad)))
        .unwrap_or((None, None));
    let delay_steps = truth_cfg.map_or(0, |t| (t.latency_s / dt).round() as usize);
    let mut history: VecDeque<SVector<f64, 7>> = VecDeque::with_capacity(delay_steps + 1);
    let mut link = CameraLink::new(camera.as_ref().map_or(0, |c| c.samples.len()));

    let mut ts = TimeSeries::default();
    ts.reserve(n_steps + 1);
    let mut s_hint: Option<f64> = None;
    let mut completed = true;
    let mut abort_reason = None;
    let mut cmd = Command::default();
    let mut supervisor = Supervisor::new(cfg.safe_stop, 0.0);
    let mut travelled = 0.0; // m driven (integrated speed)
    for k in 0..n_steps {
        let t = k as f64 * dt;
        let pose = path.project(x[SX], x[SY], x[PSI], s_hint)?;
        s_hint = Some(pose.s);
        if !scenario.closed && pose.s >= end_s {
            break;
        }
        // Perception.
        let mut lane = LaneState::Truth;
        let mut perception_us = f64::NAN;
        let mut frame: Option<Detection> = None;
        let state_true = VehicleState::from_single_track(&x);
        let mut state = state_true;
        let path_for_ctrl: Option<&Path> = if let Some(cam) = camera.as_mut() {
            if t + 1e-9 >= cam.next_frame_t {
                let p_ra = rear_axle_pose(&x, params.l_r);
                frame = link.capture(cam, &cfg.faults, t, p_ra, state_true.v, &mut rng)?;
                perception_us = frame.as_ref().map_or(f64::NAN, |d| d.time_us);
            }
            lane = link.deliver(t, &mut supervisor, travelled);
            link.path.as_ref()
        } else {
            // Truth: delayed, noisy state on the true path.
            history.push_back(x);
            if history.len() > delay_steps + 1 {
                history.pop_front();
            }
            let xd = history.front().copied().unwrap_or(x);
            state = VehicleState::from_single_track(&xd);
            let ney = n_ey.map_or(0.0, |d| d.sample(&mut rng));
            let npsi = n_psi.map_or(0.0, |d| d.sample(&mut rng));
            let hd = pose.heading;
            state.x -= hd.sin() * ney;
            state.y += hd.cos() * ney;
            state.yaw += npsi;
            Some(&path)
        };

        // Safe stop: lane lost for too long, or the servo does not follow.
        let stopping = supervisor
            .update(t, travelled, camera.is_some(), x[DELTA], car.act.angle())
            .is_some();

        // Controller.
        let t0 = Instant::now();
        let step = path_for_ctrl.map(|p| ctrl.step(&state, p, dt));
        let step_us = t0.elapsed().as_secs_f64() * 1e6;
        let (e_perc, status) = match step {
            Some(Ok(c)) => {
                cmd = c;
                let d = ctrl.diagnostics();
                (d.e_y, format!("{:?}", d.status))
            }
            Some(Err(e)) => {
                completed = false;
                abort_reason = Some(format!("controller error at t = {t:.3} s: {e}"));
                (f64::NAN, "Error".to_string())
            }
            // No reference yet: keep the wheels where they are.
            None => (f64::NAN, "NoReference".to_string()),
        };

        ts.t.push(t);
        ts.x.push(x[SX]);
        ts.y.push(x[SY]);
        ts.yaw.push(x[PSI]);
        ts.v.push(x[V]);
        ts.steer.push(x[DELTA]);
        ts.steer_cmd.push(cmd.steer);
        ts.yaw_rate.push(x[YAW_RATE]);
        ts.s.push(pose.s);
        ts.e_y.push(pose.e_y);
        ts.e_psi.push(pose.e_psi);
        ts.e_y_perceived.push(e_perc);
        ts.lane.push(lane);
        ts.solve_status.push(status);
        ts.step_time_us.push(if path_for_ctrl.is_some() {
            step_us
        } else {
            f64::NAN
        });
        ts.perception_time_us.push(perception_us);
        ts.push_frame(frame.as_ref().map(|d| {
            let truth = path
                .project(d.pose[0], d.pose[1], d.pose[2], Some(pose.s - params.l_r))
                .ok();
            (d, truth)
        }));
        if abort_reason.is_some() {
            break;
        }
        if pose.e_y.abs() > lw {
            completed = false;
            abort_reason = Some(format!(
                "left the road at t = {t:.3} s (|e_y| = {:.3} m > lane width {lw} m)",
                pose.e_y.abs()
            ));
            break;
        }

        // Plant.
        let brake = stopping.then(|| supervisor.decel(cfg.accel_limit));
        x = car.advance(x, &cmd, cfg, t, speed_at(pose.s), brake);
        travelled += x[V].abs() * dt;
        if !x.iter().all(|v| v.is_finite()) {
            completed = false;
            abort_reason = Some(format!("plant state became non-finite at t = {t:.3} s"));
            break;
        }
        if stopping && supervisor.finish(t + dt, travelled, x[V]) {
            completed = false;
            let why = supervisor.report().map_or("", |r| match r.reason {
                crate::faults::StopReason::LaneLost => "lane lost",
                crate::faults::StopReason::ServoFault => "servo fault",
            });
            abort_reason = Some(format!("safe stop ({why}) at t = {:.3} s", t + dt));
            break;
        }
    }
    if supervisor.report().is_some_and(|r| r.t_stopped_s.is_none()) {
        let t_end = ts.t.last().copied().unwrap_or(0.0);
        supervisor.finish(t_end, travelled, x[V]);
    }
    if ts.len() < MIN_RUN_SAMPLES {
        return Err(TestbedError::TooFewSamples {
            samples: ts.len(),
            min: MIN_RUN_SAMPLES,
            reason: abort_reason.unwrap_or_else(|| {
                format!(
                    "the car passed the end of the road (s = {end_s:.3} m) within {} control period(s)",
                    ts.len()
                )
            }),
        });
    }
    let w = params.width;
    let threshold = |lane: f64| {
        if w < lane {
            (lane - w) / 2.0
        } else {
            lane / 2.0
        }
    };
    Ok(Run {
        scenario: scenario.name.clone(),
        controller: ctrl.name().to_string(),
        perception: cfg.perception.name().to_string(),
        renderer: cfg.perception.renderer_name().map(str::to_string),
        speed_mps: v_nom,
        seed: cfg.seed,
        lane_width_m: lw,
        car_width_m: w,
        departure_threshold_m: threshold(lw),
        departure_profile: scenario
            .lane_width_profile
            .as_deref()
            .unwrap_or(&[])
            .iter()
            .map(|&(s, width)| (s, threshold(width)))
            .collect(),
        path_length_m: path.length(),
        completed,
        abort_reason,
        series: ts,
        reference: scenario.centerline.clone(),
        safe_stop: supervisor.report().copied(),
    })
}
