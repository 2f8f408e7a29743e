//! Metrics of a closed-loop run: pure functions on slices and the
//! [`ControllerSummary`] / [`Summary`] built from them.
//!
//! Conventions shared by every function here:
//!
//! - **Non-finite samples are skipped.** A NaN or ±∞ entry (for example the
//!   `step_time_us` of a period without a reference, or the
//!   `perception_time_us` of a period without a frame) does not count; for
//!   functions of consecutive samples (`total_variation`, `rms_rate`) a pair
//!   counts only when both samples (and both times) are finite.
//! - **No samples → NaN** (except counts and total variation, which are 0).
//!   In JSON a non-finite number is written as `null` (JSON has no NaN), and
//!   `null` reads back as NaN (see [`crate::report`] for the schema).
//! - Units are those of the inputs: e.g. `rms` of a lateral error in m is in
//!   m, `rms_rate` of a steering angle in rad over times in s is in rad/s.
//!
//! ```
//! use testbed::metrics::{percentile, rms, rms_rate, total_variation};
//! assert_eq!(rms(&[3.0, -4.0, f64::NAN]), 12.5f64.sqrt()); // the NaN is skipped
//! assert_eq!(total_variation(&[0.0, 1.0, -1.0]), 3.0); // rad for a steering angle
//! assert_eq!(rms_rate(&[0.0, 1.0, 3.0], &[0.0, 0.5, 1.5]), 2.0); // per second
//! assert_eq!(percentile(&[4.0, 1.0, 3.0, 2.0], 50.0), 2.5);
//! assert!(percentile(&[], 50.0).is_nan());
//! ```

use serde::{Deserialize, Serialize};

use crate::faults::SafeStopReport;
use crate::record::{LaneState, Run};
use crate::TestbedError;

/// Version of the JSON summary schema ([`Summary`], [`ControllerSummary`]).
///
/// Keys are only ever added; a key is never removed or renamed without
/// bumping this number.
pub const SCHEMA_VERSION: u32 = 1;

/// Root mean square of the finite entries of `x`:
/// `sqrt(Σ xᵢ² / n)` over the `n` finite `xᵢ`; NaN when `n = 0`.
///
/// Units: those of `x`.
pub fn rms(x: &[f64]) -> f64 {
    let (sum, n) = x
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Root-mean-square error of `actual` against `reference`:
/// `sqrt(Σ (aᵢ − rᵢ)² / n)` over the `n` indices where both are finite;
/// NaN when `n = 0` or when the slices differ in length.
///
/// Units: those of the inputs.
pub fn rmse(actual: &[f64], reference: &[f64]) -> f64 {
    if actual.len() != reference.len() {
        return f64::NAN;
    }
    let (sum, n) = actual
        .iter()
        .zip(reference)
        .map(|(a, r)| a - r)
        .filter(|d| d.is_finite())
        .fold((0.0, 0usize), |(s, n), d| (s + d * d, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Largest absolute value among the finite entries of `x`: `max |xᵢ|`;
/// NaN when there is none.
///
/// Units: those of `x`.
pub fn max_abs(x: &[f64]) -> f64 {
    x.iter()
        .filter(|v| v.is_finite())
        .map(|v| v.abs())
        .fold(f64::NAN, f64::max)
}

/// Total variation `Σ |xᵢ₊₁ − xᵢ|` over consecutive pairs that are both
/// finite; 0 for fewer than two samples.
///
/// Units: those of `x` (rad for a steering angle).
pub fn total_variation(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| d.is_finite())
        .map(f64::abs)
        .sum()
}

/// RMS rate of change by forward differences:
/// `sqrt(mean(((xᵢ₊₁ − xᵢ) / (tᵢ₊₁ − tᵢ))²))` over the consecutive pairs where
/// both samples and both times are finite and `tᵢ₊₁ > tᵢ`; NaN when there is
/// no such pair or the slices differ in length.
///
/// Units: those of `x` per unit of `t` (rad/s for a steering angle over s;
/// rad/s² for a yaw rate in rad/s over s).
pub fn rms_rate(x: &[f64], t: &[f64]) -> f64 {
    if x.len() != t.len() {
        return f64::NAN;
    }
    let (sum, n) = x
        .windows(2)
        .zip(t.windows(2))
        .filter_map(|(xw, tw)| {
            let dt = tw[1] - tw[0];
            let r = (xw[1] - xw[0]) / dt;
            (dt > 0.0 && r.is_finite()).then_some(r)
        })
        .fold((0.0, 0usize), |(s, n), r| (s + r * r, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// RMS yaw acceleration, rad/s²: [`rms_rate`] of the yaw rate `yaw_rate`
/// (rad/s) over the times `t` (s), i.e. the yaw acceleration by forward
/// finite differences. The seed's smoothness measure: lower is smoother.
pub fn rms_yaw_accel(yaw_rate: &[f64], t: &[f64]) -> f64 {
    rms_rate(yaw_rate, t)
}

/// The `p`-th percentile (`p` in [0, 100]) of the finite entries of `x`, by
/// linear interpolation between closest ranks: with the `n` finite values
/// sorted as `v₀ ≤ … ≤ vₙ₋₁`, rank `r = p/100 · (n − 1)`, the result is
/// `v⌊r⌋ + (r − ⌊r⌋)(v⌈r⌉ − v⌊r⌋)` (numpy's default `linear` method).
/// NaN when there is no finite entry or `p` is outside [0, 100] or NaN.
///
/// Allocates a sorted copy; not meant for per-step use.
pub fn percentile(x: &[f64], p: f64) -> f64 {
    if !(0.0..=100.0).contains(&p) {
        return f64::NAN;
    }
    let mut v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let r = p / 100.0 * (v.len() - 1) as f64;
    let lo = r.floor() as usize;
    let hi = r.ceil() as usize;
    let (a, b) = (v[lo], v[hi.min(v.len() - 1)]);
    a + (r - lo as f64) * (b - a)
}

/// Number of excursions of `|x|` above `threshold`: the rising edges
/// `|xᵢ| > threshold` with `i = 0` or `|xᵢ₋₁| ≤ threshold`. A run that
/// starts outside counts once; non-finite samples count as inside.
///
/// Units: `threshold` in the units of `x`.
pub fn count_excursions(x: &[f64], threshold: f64) -> usize {
    let mut outside = false;
    let mut n = 0;
    for v in x {
        let now = v.is_finite() && v.abs() > threshold;
        if now && !outside {
            n += 1;
        }
        outside = now;
    }
    n
}

/// Lane departures of a run: the excursions (rising edges, as in
/// [`count_excursions`]) of the true lateral error `|e_y|` (m) above the
/// departure threshold: [`Run::departure_threshold_m`], or, where the run
/// has a [`Run::departure_profile`], the profile's threshold at the row's
/// arc length `s` (linear interpolation, constant beyond the ends).
pub fn lane_departures(run: &Run) -> usize {
    let prof = &run.departure_profile;
    if prof.is_empty() {
        return count_excursions(&run.series.e_y, run.departure_threshold_m);
    }
    let mut outside = false;
    let mut n = 0;
    for (e, s) in run.series.e_y.iter().zip(&run.series.s) {
        let limit = crate::scenario::interp_table(prof, *s).unwrap_or(run.departure_threshold_m);
        let now = e.is_finite() && e.abs() > limit;
        if now && !outside {
            n += 1;
        }
        outside = now;
    }
    n
}

/// Serde helpers for `f64` fields that may be non-finite: written as `null`
/// when not finite, `null` read back as NaN.
pub mod nullable_f64 {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes a finite `v` as a number, anything else as `null`.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    /// Reads a number, or `null` as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// The metrics of one controller's run, the rows of a [`Summary`].
///
/// Every `f64` is `null` in JSON when it is not finite (no samples).
/// Errors are against the scenario's *true* centre line (see
/// [`crate::record`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerSummary {
    /// Controller name (`mpc`, `pid`, `stanley`, `pure-pursuit`, `lqr`).
    pub name: String,
    /// Lateral RMSE of the CoG against the true centre line, m: [`rms`] of `e_y`.
    #[serde(with = "nullable_f64")]
    pub rmse_lateral_m: f64,
    /// Largest |e_y|, m: [`max_abs`] of `e_y`.
    #[serde(with = "nullable_f64")]
    pub max_abs_lateral_m: f64,
    /// Heading RMSE, rad: [`rms`] of `e_psi` (car yaw minus path heading).
    #[serde(with = "nullable_f64")]
    pub rmse_heading_rad: f64,
    /// RMS yaw rate, rad/s: [`rms`] of `yaw_rate`.
    #[serde(with = "nullable_f64")]
    pub rms_yaw_rate_radps: f64,
    /// RMS yaw acceleration, rad/s²: [`rms_yaw_accel`] of `yaw_rate` over `t`
    /// (the smoothness measure; lower is smoother).
    #[serde(with = "nullable_f64")]
    pub rms_yaw_accel_radps2: f64,
    /// Total variation of the commanded steering angle, rad:
    /// [`total_variation`] of `steer_cmd`.
    #[serde(with = "nullable_f64")]
    pub steering_tv_rad: f64,
    /// RMS rate of the commanded steering angle, rad/s: [`rms_rate`] of
    /// `steer_cmd` over `t`.
    #[serde(with = "nullable_f64")]
    pub rms_steer_rate_radps: f64,
    /// Number of lane departures ([`lane_departures`]).
    pub lane_departures: usize,
    /// Whether the run completed ([`Run::completed`]).
    pub completed: bool,
    /// Median wall-clock time of a controller step, µs (periods without a
    /// reference skipped).
    #[serde(with = "nullable_f64")]
    pub step_time_us_p50: f64,
    /// 99th percentile of the controller step time, µs.
    #[serde(with = "nullable_f64")]
    pub step_time_us_p99: f64,
    /// Median wall-clock time of lane detection per processed frame, µs;
    /// `null` for truth perception.
    #[serde(with = "nullable_f64")]
    pub perception_time_us_p50: f64,
    /// 99th percentile of the lane-detection time per processed frame, µs;
    /// `null` for truth perception.
    #[serde(with = "nullable_f64")]
    pub perception_time_us_p99: f64,
    /// Simulated time covered by the recorded rows, s (last `t` minus first `t`).
    #[serde(with = "nullable_f64")]
    pub duration_s: f64,
    /// Number of recorded rows (control periods).
    pub samples: usize,
    /// Control periods in which the detector found no lane (`lost`), for
    /// camera perception; 0 for truth.
    pub lane_lost_periods: usize,
    /// The supervisor's safe stop (reason, time to standstill, distance
    /// travelled blind), or `None` when it did not stop the car.
    #[serde(default)]
    pub safe_stop: Option<SafeStopReport>,
    /// Why the run stopped early, or `null`.
    pub abort_reason: Option<String>,
}

/// Summary of one experiment: one scenario, one perception, one speed, one
/// row per controller. The JSON schema is documented in [`crate::report`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// [`SCHEMA_VERSION`] of this summary.
    pub schema_version: u32,
    /// Scenario name.
    pub scenario: String,
    /// Perception name (`truth` or `camera`).
    pub perception: String,
    /// Renderer of the camera frames (`reference` or `fast`); `null` under
    /// truth perception (and in summaries written before it was recorded).
    #[serde(default)]
    pub renderer: Option<String>,
    /// Nominal speed, m/s.
    #[serde(with = "nullable_f64")]
    pub speed_mps: f64,
    /// Random seed of the runs.
    pub seed: u64,
    /// Perception noise level of the runs: for truth perception the lateral
    /// noise standard deviation, m; for camera perception the sensor noise
    /// standard deviation, grey levels. `null` when unknown.
    pub noise: Option<f64>,
    /// One entry per controller, in the order they were run.
    pub controllers: Vec<ControllerSummary>,
}

/// Computes every metric of `run` (see the fields of [`ControllerSummary`]).
pub fn summarize(run: &Run) -> ControllerSummary {
    let ts = &run.series;
    let duration_s = match (ts.t.first(), ts.t.last()) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    ControllerSummary {
        name: run.controller.clone(),
        rmse_lateral_m: rms(&ts.e_y),
        max_abs_lateral_m: max_abs(&ts.e_y),
        rmse_heading_rad: rms(&ts.e_psi),
        rms_yaw_rate_radps: rms(&ts.yaw_rate),
        rms_yaw_accel_radps2: rms_yaw_accel(&ts.yaw_rate, &ts.t),
        steering_tv_rad: total_variation(&ts.steer_cmd),
        rms_steer_rate_radps: rms_rate(&ts.steer_cmd, &ts.t),
        lane_departures: lane_departures(run),
        completed: run.completed,
        step_time_us_p50: percentile(&ts.step_time_us, 50.0),
        step_time_us_p99: percentile(&ts.step_time_us, 99.0),
        perception_time_us_p50: percentile(&ts.perception_time_us, 50.0),
        perception_time_us_p99: percentile(&ts.perception_time_us, 99.0),
        duration_s,
        samples: ts.len(),
        lane_lost_periods: ts.lane.iter().filter(|l| **l == LaneState::Lost).count(),
        safe_stop: run.safe_stop,
        abort_reason: run.abort_reason.clone(),
    }
}

impl Summary {
    /// Summarises runs of one scenario, perception and speed (taken from
    /// the first run), one [`ControllerSummary`] per run in order, with the
    /// given noise level (see [`Summary::noise`]).
    ///
    /// Errors: [`TestbedError::InvalidConfig`] when `runs` is empty or the
    /// runs differ in scenario, perception, speed or seed.
    pub fn from_runs(runs: &[Run], noise: Option<f64>) -> Result<Self, TestbedError> {
        let first = runs
            .first()
            .ok_or_else(|| TestbedError::config("a summary needs at least one run"))?;
        if let Some(r) = runs.iter().find(|r| {
            r.scenario != first.scenario
                || r.perception != first.perception
                || r.renderer != first.renderer
                || r.speed_mps.to_bits() != first.speed_mps.to_bits()
                || r.seed != first.seed
        }) {
            // scenario/perception[:renderer]/speed/seed
            let label = |r: &Run| {
                let renderer = r.renderer.as_deref().map(|n| format!(":{n}"));
                format!(
                    "{}/{}{}/{}/{}",
                    r.scenario,
                    r.perception,
                    renderer.unwrap_or_default(),
                    r.speed_mps,
                    r.seed
                )
            };
            return Err(TestbedError::config(format!(
                "runs of one summary must share scenario, perception (and renderer), speed and seed \
                 ({} vs {})",
                label(first),
                label(r)
            )));
        }
        Ok(Self {
            schema_version: SCHEMA_VERSION,
            scenario: first.scenario.clone(),
            perception: first.perception.clone(),
            renderer: first.renderer.clone(),
            speed_mps: first.speed_mps,
            seed: first.seed,
            noise,
            controllers: runs.iter().map(summarize).collect(),
        })
    }

    /// The row of controller `name`, if present.
    pub fn controller(&self, name: &str) -> Option<&ControllerSummary> {
        self.controllers.iter().find(|c| c.name == name)
    }
}
