//! Fault injection in the closed loop, and the controlled safe stop.
//!
//! # Faults ([`FaultConfig`])
//!
//! Each fault is scheduled in simulated time (seconds from the start of the run):
//!
//! - **frozen frames** ([`FaultConfig::frozen`]): the camera keeps delivering the
//!   image it took at the start of the window, with that image's exposure time
//!   (a stuck driver: V4L2 repeats the old buffer and its timestamp);
//! - **dropped-frame bursts** ([`DropBursts`]): every `period_s` from `start_s`,
//!   `frames` consecutive frames are lost before detection;
//! - **latency spikes** ([`LatencySpike`]): frames exposed inside the window
//!   reach the controller `extra_s` later than the camera's latency;
//! - **camera blackout** ([`FaultConfig::blackout`]): black frames (a covered or
//!   failed sensor) for the window, e.g. 1 s;
//! - **steering servo** ([`ServoFault`]): from `start_s` the servo is stuck at
//!   the angle it had, or saturated at full lock left or right.
//!
//! Camera faults need camera perception; the servo fault works with both.
//!
//! # Safe stop ([`SafeStopConfig`], [`Supervisor`])
//!
//! The supervisor watches what a real car can see: whether a fresh, usable lane
//! detection reached the controller (an exposure time later than the last one
//! used — a frozen camera repeats its timestamp; measured, status `ok` or
//! `one-side`, or predicted by the tracker from odometry), and
//! whether the measured steering angle follows the commands (a nominal model of
//! the servo — delay, first-order lag, rate and angle limits — predicts the angle
//! from the commands; a deviation above `servo_mismatch_rad` for
//! `servo_mismatch_s` is a servo fault). When no usable detection arrived for
//! `lost_timeout_s`, or no measured one for `predicted_timeout_s` (dead
//! reckoning is trusted for a while: the tracker bridges a tight bend where
//! the lines leave the view, not a camera that stays dark), it brings the car
//! to a controlled stop: the controller keeps
//! steering along the last reference path it got (the tracker's prediction
//! once the measurements stop) and the speed target ramps
//! down at `decel_mps2` to standstill. On a servo fault it brakes at the run's
//! acceleration limit (the car cannot steer any more). The run then ends, not
//! completed, with a [`SafeStopReport`]: the reason, the time from the onset
//! (the last measured lane, or the start of the servo mismatch) to
//! standstill, and the distance travelled blind (from the onset to standstill).

use serde::{Deserialize, Serialize};

use crate::TestbedError;

/// A window of simulated time `[start_s, start_s + duration_s)`, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultWindow {
    /// Start, s (≥ 0).
    pub start_s: f64,
    /// Length, s (> 0).
    pub duration_s: f64,
}

impl FaultWindow {
    /// Whether `t` (s) is inside the window.
    pub fn contains(&self, t: f64) -> bool {
        t >= self.start_s && t < self.start_s + self.duration_s
    }

    fn validate(&self, what: &str) -> Result<(), TestbedError> {
        nonneg(&format!("{what}.start_s"), self.start_s)?;
        pos(&format!("{what}.duration_s"), self.duration_s)
    }
}

/// Periodic bursts of dropped camera frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DropBursts {
    /// Time of the first burst, s (≥ 0).
    pub start_s: f64,
    /// Time between the starts of two bursts, s (> 0).
    pub period_s: f64,
    /// Consecutive frames lost per burst (≥ 1).
    pub frames: usize,
}

/// Extra latency for the frames exposed inside a window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencySpike {
    /// When the frames are exposed.
    pub window: FaultWindow,
    /// Added latency, s (> 0).
    pub extra_s: f64,
}

/// What goes wrong with the steering servo.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoFaultKind {
    /// Stuck at the angle it had when the fault began.
    Stuck,
    /// Driven to full lock left (positive), whatever it is commanded.
    SaturatedLeft,
    /// Driven to full lock right (negative).
    SaturatedRight,
}

/// A steering-servo failure from `start_s` on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoFault {
    /// When it fails, s (≥ 0).
    pub start_s: f64,
    /// How.
    pub kind: ServoFaultKind,
}

/// The faults of a run (module docs); `Default` = none.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultConfig {
    /// Frozen camera frames.
    pub frozen: Option<FaultWindow>,
    /// Bursts of dropped frames.
    pub drop_bursts: Option<DropBursts>,
    /// A latency spike.
    pub latency_spike: Option<LatencySpike>,
    /// Black frames.
    pub blackout: Option<FaultWindow>,
    /// A servo failure.
    pub servo: Option<ServoFault>,
}

/// What happens to the camera frame of a control period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameFault {
    /// A normal frame.
    None,
    /// Lost before detection.
    Dropped,
    /// The image (and exposure time) of the frame at the start of the freeze.
    Frozen,
    /// A black image.
    Black,
}

fn pos(name: &str, v: f64) -> Result<(), TestbedError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(TestbedError::config(format!(
            "faults: {name} must be finite and > 0, got {v}"
        )))
    }
}

fn nonneg(name: &str, v: f64) -> Result<(), TestbedError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(TestbedError::config(format!(
            "faults: {name} must be finite and >= 0, got {v}"
        )))
    }
}

/// Most frames of one dropped-frame burst.
pub const MAX_BURST_FRAMES: usize = 1_000_000;

impl FaultConfig {
    /// `true` when no fault is scheduled.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// `true` when a camera fault is scheduled (they need camera perception).
    pub fn has_camera_faults(&self) -> bool {
        self.frozen.is_some()
            || self.drop_bursts.is_some()
            || self.latency_spike.is_some()
            || self.blackout.is_some()
    }

    /// Checks every field's documented range.
    pub fn validate(&self) -> Result<(), TestbedError> {
        if let Some(w) = &self.frozen {
            w.validate("frozen")?;
        }
        if let Some(w) = &self.blackout {
            w.validate("blackout")?;
        }
        if let Some(b) = &self.drop_bursts {
            nonneg("drop_bursts.start_s", b.start_s)?;
            pos("drop_bursts.period_s", b.period_s)?;
            if b.frames == 0 || b.frames > MAX_BURST_FRAMES {
                return Err(TestbedError::config(format!(
                    "faults: drop_bursts.frames must be in 1..={MAX_BURST_FRAMES}, got {}",
                    b.frames
                )));
            }
        }
        if let Some(l) = &self.latency_spike {
            l.window.validate("latency_spike")?;
            pos("latency_spike.extra_s", l.extra_s)?;
        }
        if let Some(s) = &self.servo {
            nonneg("servo.start_s", s.start_s)?;
        }
        Ok(())
    }

    /// The fault of the frame exposed at `t` (s), with `frame_period` (s) the
    /// camera's frame period (for the burst frame count).
    pub fn frame(&self, t: f64, frame_period: f64) -> FrameFault {
        if self.blackout.is_some_and(|w| w.contains(t)) {
            return FrameFault::Black;
        }
        if let Some(b) = &self.drop_bursts {
            if t >= b.start_s {
                let into = (t - b.start_s) % b.period_s;
                if into < b.frames as f64 * frame_period - 1e-9 {
                    return FrameFault::Dropped;
                }
            }
        }
        if self.frozen.is_some_and(|w| w.contains(t)) {
            return FrameFault::Frozen;
        }
        FrameFault::None
    }

    /// Extra latency (s) of the frame exposed at `t` (s).
    pub fn extra_latency(&self, t: f64) -> f64 {
        match &self.latency_spike {
            Some(l) if l.window.contains(t) => l.extra_s,
            _ => 0.0,
        }
    }

    /// The servo's angle (rad) at time `t` (s): `nominal` is the healthy
    /// servo's next angle, `current` its present angle, `max_step` the largest
    /// change in one plant step (rate limit × step), `steer_max` full lock.
    /// `stuck_at` holds the angle the servo froze at (set on the first faulty
    /// step).
    pub fn servo_angle(
        &self,
        t: f64,
        nominal: f64,
        current: f64,
        max_step: f64,
        steer_max: f64,
        stuck_at: &mut Option<f64>,
    ) -> f64 {
        let Some(f) = self.servo.filter(|f| t >= f.start_s) else {
            return nominal;
        };
        let toward = |target: f64| current + (target - current).clamp(-max_step, max_step);
        match f.kind {
            ServoFaultKind::Stuck => *stuck_at.get_or_insert(current),
            ServoFaultKind::SaturatedLeft => toward(steer_max),
            ServoFaultKind::SaturatedRight => toward(-steer_max),
        }
    }

    /// Adds the fault described by `spec` (the CLI's `--fault`):
    ///
    /// | spec | fault |
    /// |---|---|
    /// | `freeze:START:DURATION` | frozen frames |
    /// | `blackout:START:DURATION` | black frames |
    /// | `drop-burst:START:PERIOD:FRAMES` | dropped-frame bursts |
    /// | `latency:START:DURATION:EXTRA` | a latency spike (EXTRA s) |
    /// | `servo-stuck:START` | stuck servo |
    /// | `servo-left:START`, `servo-right:START` | saturated servo |
    ///
    /// Times in seconds. A second fault of the same kind replaces the first.
    pub fn add_spec(&mut self, spec: &str) -> Result<(), TestbedError> {
        let mut parts = spec.trim().split(':');
        let kind = parts.next().unwrap_or("").to_ascii_lowercase();
        let nums: Vec<&str> = parts.collect();
        let bad = |why: &str| {
            TestbedError::config(format!(
                "--fault {spec:?}: {why} (forms: freeze:START:DURATION, blackout:START:DURATION, \
                 drop-burst:START:PERIOD:FRAMES, latency:START:DURATION:EXTRA, servo-stuck:START, \
                 servo-left:START, servo-right:START; seconds)"
            ))
        };
        let want = |n: usize| -> Result<Vec<f64>, TestbedError> {
            if nums.len() != n {
                return Err(bad(&format!("expected {n} numbers after the kind")));
            }
            nums.iter()
                .map(|s| {
                    s.trim()
                        .parse::<f64>()
                        .map_err(|_| bad(&format!("{s:?} is not a number")))
                })
                .collect()
        };
        match kind.as_str() {
            "freeze" | "frozen" => {
                let v = want(2)?;
                self.frozen = Some(FaultWindow {
                    start_s: v[0],
                    duration_s: v[1],
                });
            }
            "blackout" => {
                let v = want(2)?;
                self.blackout = Some(FaultWindow {
                    start_s: v[0],
                    duration_s: v[1],
                });
            }
            "drop-burst" | "drop" => {
                let v = want(3)?;
                if !(v[2].fract() == 0.0 && v[2] >= 1.0 && v[2] <= MAX_BURST_FRAMES as f64) {
                    return Err(bad("FRAMES must be a whole number >= 1"));
                }
                self.drop_bursts = Some(DropBursts {
                    start_s: v[0],
                    period_s: v[1],
                    frames: v[2] as usize,
                });
            }
            "latency" => {
                let v = want(3)?;
                self.latency_spike = Some(LatencySpike {
                    window: FaultWindow {
                        start_s: v[0],
                        duration_s: v[1],
                    },
                    extra_s: v[2],
                });
            }
            "servo-stuck" | "servo-left" | "servo-right" => {
                let v = want(1)?;
                let kind = match kind.as_str() {
                    "servo-stuck" => ServoFaultKind::Stuck,
                    "servo-left" => ServoFaultKind::SaturatedLeft,
                    _ => ServoFaultKind::SaturatedRight,
                };
                self.servo = Some(ServoFault {
                    start_s: v[0],
                    kind,
                });
            }
            _ => return Err(bad("unknown fault kind")),
        }
        self.validate()
    }

    /// [`FaultConfig::add_spec`] for each spec.
    pub fn from_specs<S: AsRef<str>>(specs: &[S]) -> Result<Self, TestbedError> {
        let mut f = Self::default();
        for s in specs {
            f.add_spec(s.as_ref())?;
        }
        Ok(f)
    }
}

/// The controlled safe stop (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeStopConfig {
    /// Whether the supervisor may stop the car.
    pub enabled: bool,
    /// Stop when no usable lane detection arrived for this long, s (> 0).
    pub lost_timeout_s: f64,
    /// Stop when the lane was only predicted (the tracker's odometry
    /// prediction, status `predicted`, no line measured) for this long, s
    /// (> 0): dead reckoning is trusted for a while, not for ever.
    pub predicted_timeout_s: f64,
    /// Deceleration of the lane-loss stop, m/s² (> 0; at most the run's
    /// acceleration limit is applied).
    pub decel_mps2: f64,
    /// Servo fault when the measured steering deviates from the nominal
    /// servo's prediction by more than this, rad (> 0).
    pub servo_mismatch_rad: f64,
    /// … for this long, s (> 0).
    pub servo_mismatch_s: f64,
    /// Standstill: speed below this, m/s (> 0).
    pub stopped_speed_mps: f64,
}

impl Default for SafeStopConfig {
    /// Enabled; lane lost for 0.25 s or only predicted for 0.75 s; 2 m/s²;
    /// servo deviation 0.05 rad for 0.05 s; standstill below 0.05 m/s.
    fn default() -> Self {
        Self {
            enabled: true,
            lost_timeout_s: 0.25,
            predicted_timeout_s: 0.75,
            decel_mps2: 2.0,
            servo_mismatch_rad: 0.05,
            servo_mismatch_s: 0.05,
            stopped_speed_mps: 0.05,
        }
    }
}

impl SafeStopConfig {
    /// Checks every field's documented range.
    pub fn validate(&self) -> Result<(), TestbedError> {
        for (n, v) in [
            ("lost_timeout_s", self.lost_timeout_s),
            ("predicted_timeout_s", self.predicted_timeout_s),
            ("decel_mps2", self.decel_mps2),
            ("servo_mismatch_rad", self.servo_mismatch_rad),
            ("servo_mismatch_s", self.servo_mismatch_s),
            ("stopped_speed_mps", self.stopped_speed_mps),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(TestbedError::config(format!(
                    "safe_stop.{n} must be finite and > 0, got {v}"
                )));
            }
        }
        Ok(())
    }
}

/// Why the supervisor stopped the car.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// No usable lane detection for `lost_timeout_s`, or no measured one
    /// for `predicted_timeout_s`.
    LaneLost,
    /// The steering does not follow the commands.
    ServoFault,
}

/// How a safe stop went (the run's JSON summary carries it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafeStopReport {
    /// Why.
    pub reason: StopReason,
    /// When the supervisor decided to stop, s.
    pub t_trigger_s: f64,
    /// The onset: the last trusted detection (lane loss) or the start of the
    /// steering deviation (servo), s.
    pub t_onset_s: f64,
    /// When the car stood still, s; `None` when the run ended before.
    pub t_stopped_s: Option<f64>,
    /// Time from the onset to standstill, s (`None`: not stopped).
    pub time_to_safe_stop_s: Option<f64>,
    /// Distance travelled from the onset to standstill (or to the end of the
    /// run), m.
    pub blind_distance_m: f64,
}

/// The safe-stop supervisor of one run (module docs).
#[derive(Debug, Clone)]
pub struct Supervisor {
    cfg: SafeStopConfig,
    /// Exposure time of the last detection used, s.
    last_exposure: f64,
    /// When the last measured lane (ok / one side) reached the controller, s.
    last_trusted: f64,
    /// When the last usable lane (measured or predicted) reached it, s.
    last_usable: f64,
    /// Distance driven (m) at the last usable detection.
    travelled_trusted: f64,
    /// Start of the current steering deviation: (time s, distance driven m).
    mismatch_since: Option<(f64, f64)>,
    report: Option<SafeStopReport>,
    /// Distance driven (m) at the onset.
    travelled_onset: f64,
}

impl Supervisor {
    /// A supervisor whose clock starts at `t0` (s) as if a detection had just arrived.
    pub fn new(cfg: SafeStopConfig, t0: f64) -> Self {
        Self {
            cfg,
            last_exposure: f64::NEG_INFINITY,
            last_trusted: t0,
            last_usable: t0,
            travelled_trusted: 0.0,
            mismatch_since: None,
            report: None,
            travelled_onset: 0.0,
        }
    }

    /// Whether a detection of a frame exposed at `exposure_s` may be used: it
    /// must be newer than the last one used (a frozen camera repeats its
    /// timestamp). Call [`Supervisor::trusted`] when it is used.
    pub fn is_fresh(&self, exposure_s: f64) -> bool {
        exposure_s > self.last_exposure
    }

    /// A measured lane (status ok or one side) of a frame exposed at
    /// `exposure_s` reached the controller at `t` (s), with `travelled` m
    /// driven so far.
    pub fn trusted(&mut self, t: f64, exposure_s: f64, travelled: f64) {
        self.last_exposure = exposure_s;
        self.last_trusted = t;
        self.last_usable = t;
        self.travelled_trusted = travelled;
    }

    /// A lane the tracker only predicted (status predicted) of a frame exposed
    /// at `exposure_s` reached the controller at `t` (s): usable for up to
    /// `predicted_timeout_s` after the last measured one.
    pub fn predicted(&mut self, t: f64, exposure_s: f64) {
        self.last_exposure = exposure_s;
        self.last_usable = t;
    }

    /// One control period at `t` (s) with `travelled` m driven so far: checks the
    /// lane timeout (when `camera`) and the servo (`steer_meas` against the
    /// nominal servo's `steer_pred`, rad). Returns the report once stopping.
    pub fn update(
        &mut self,
        t: f64,
        travelled: f64,
        camera: bool,
        steer_meas: f64,
        steer_pred: f64,
    ) -> Option<&SafeStopReport> {
        if !self.cfg.enabled {
            return None;
        }
        if self.report.is_none() {
            if (steer_meas - steer_pred).abs() > self.cfg.servo_mismatch_rad {
                let (since, d) = *self.mismatch_since.get_or_insert((t, travelled));
                if t - since >= self.cfg.servo_mismatch_s - 1e-9 {
                    self.trigger(StopReason::ServoFault, t, since, d);
                }
            } else {
                self.mismatch_since = None;
            }
        }
        let lost = t - self.last_usable > self.cfg.lost_timeout_s
            || t - self.last_trusted > self.cfg.predicted_timeout_s;
        if self.report.is_none() && camera && lost {
            self.trigger(
                StopReason::LaneLost,
                t,
                self.last_trusted,
                self.travelled_trusted,
            );
        }
        self.report.as_ref()
    }

    fn trigger(&mut self, reason: StopReason, t: f64, onset: f64, travelled_onset: f64) {
        self.travelled_onset = travelled_onset;
        self.report = Some(SafeStopReport {
            reason,
            t_trigger_s: t,
            t_onset_s: onset,
            t_stopped_s: None,
            time_to_safe_stop_s: None,
            blind_distance_m: 0.0,
        });
    }

    /// The report, once stopping.
    pub fn report(&self) -> Option<&SafeStopReport> {
        self.report.as_ref()
    }

    /// The deceleration of the stop, m/s²: `decel_mps2` for a lane loss, the
    /// run's limit `accel_limit` for a servo fault.
    pub fn decel(&self, accel_limit: f64) -> f64 {
        match self.report.map(|r| r.reason) {
            Some(StopReason::ServoFault) => accel_limit,
            _ => self.cfg.decel_mps2.min(accel_limit),
        }
    }

    /// Records the standstill (or the end of the run) at `t` with `travelled` m
    /// driven; returns `true` when the car stands still (`v` m/s).
    pub fn finish(&mut self, t: f64, travelled: f64, v: f64) -> bool {
        let stopped = v.abs() < self.cfg.stopped_speed_mps;
        if let Some(r) = self.report.as_mut() {
            r.blind_distance_m = (travelled - self.travelled_onset).max(0.0);
            if stopped {
                r.t_stopped_s = Some(t);
                r.time_to_safe_stop_s = Some(t - r.t_onset_s);
            }
        }
        stopped
    }
}
