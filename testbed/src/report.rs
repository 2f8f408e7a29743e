//! Reports: the markdown table, the JSON summary, the CSV time series and
//! the MPC-against-PID comparison.
//!
//! # JSON summary schema (version [`SCHEMA_VERSION`])
//!
//! One experiment (one scenario, perception and speed) is one object; the
//! seed experiment and `testbed sweep` write an array of them.
//!
//! ```text
//! {
//!   "schema_version": 1,            // integer, SCHEMA_VERSION
//!   "scenario": "straight",         // string, scenario name
//!   "perception": "camera",         // string, "truth" | "camera"
//!   "renderer": "fast",             // string | null: the camera's renderer,
//!                                   //   "reference" | "fast"; null under truth
//!   "speed_mps": 1.5,               // number, nominal speed, m/s
//!   "seed": 0,                      // integer, random seed
//!   "noise": 2.0,                   // number | null: truth: lateral noise std, m;
//!                                   //   camera: sensor noise std, grey levels
//!   "controllers": [                // one object per controller, in run order
//!     {
//!       "name": "mpc",                   // string
//!       "rmse_lateral_m": 0.012,         // number, RMS of e_y vs the true centre line, m
//!       "max_abs_lateral_m": 0.16,       // number, max |e_y|, m
//!       "rmse_heading_rad": 0.01,        // number, RMS of e_psi, rad
//!       "rms_yaw_rate_radps": 0.05,      // number, RMS yaw rate, rad/s
//!       "rms_yaw_accel_radps2": 0.3,     // number, RMS yaw acceleration, rad/s²
//!       "steering_tv_rad": 0.4,          // number, total variation of the steering command, rad
//!       "rms_steer_rate_radps": 0.2,     // number, RMS steering-command rate, rad/s
//!       "lane_departures": 0,            // integer, rising edges of |e_y| above the threshold
//!       "completed": true,               // boolean
//!       "step_time_us_p50": 150.0,       // number, controller step wall time, µs
//!       "step_time_us_p99": 400.0,       // number
//!       "perception_time_us_p50": 900.0, // number | null (truth perception: null)
//!       "perception_time_us_p99": 1500.0,// number | null
//!       "duration_s": 19.97,             // number, simulated time covered, s
//!       "samples": 600,                  // integer, recorded control periods
//!       "lane_lost_periods": 0,          // integer, periods with no lane found
//!       "safe_stop": null,               // object | null: the supervisor stopped the car
//!                                        //   {"reason": "lane-lost" | "servo-fault",
//!                                        //    "t_trigger_s", "t_onset_s", "t_stopped_s" (s | null),
//!                                        //    "time_to_safe_stop_s" (s | null), "blind_distance_m"}
//!       "abort_reason": null             // string | null
//!     }
//!   ]
//! }
//! ```
//!
//! Rules: every number that is not finite (no samples, e.g. perception
//! times under truth perception) is written as `null`. Keys may be **added**
//! in later versions; a key is never removed or renamed without bumping
//! `schema_version`. Readers should ignore keys they do not know.
//!
//! # CSV time series
//!
//! One file per run, `<scenario>_<perception>_<controller>.csv`
//! ([`csv_file_name`]), header [`CSV_COLUMNS`] (the [`TimeSeries`] fields in
//! order), one row per control period; `lane` as [`LaneState::as_str`],
//! non-finite numbers as `NaN`.
//!
//! [`LaneState::as_str`]: crate::record::LaneState::as_str

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::metrics::{nullable_f64, ControllerSummary, Summary, SCHEMA_VERSION};
use crate::record::{Run, TimeSeries};
use crate::TestbedError;

/// Header of the CSV time series: the [`TimeSeries`] field names in order.
pub const CSV_COLUMNS: [&str; 16] = [
    "t",
    "x",
    "y",
    "yaw",
    "v",
    "steer",
    "steer_cmd",
    "yaw_rate",
    "s",
    "e_y",
    "e_psi",
    "e_y_perceived",
    "lane",
    "solve_status",
    "step_time_us",
    "perception_time_us",
];

/// `v` with about four significant digits; `–` when not finite.
fn num(v: f64) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor() as i32;
    let decimals = (3 - mag).clamp(0, 6) as usize;
    format!("{v:.decimals$}")
}

/// Markdown report of one summary: a heading line naming the scenario,
/// perception and speed, then a table with one row per controller and the
/// units in the header.
pub fn markdown_table(summary: &Summary) -> String {
    let mut s = String::new();
    let noise = match (summary.noise, summary.perception.as_str()) {
        (Some(n), "truth") => format!(", lateral noise {} m", num(n)),
        (Some(n), "camera") => format!(", sensor noise {} grey levels", num(n)),
        (Some(n), _) => format!(", noise {}", num(n)),
        (None, _) => String::new(),
    };
    let _ = writeln!(
        s,
        "### {} — {} perception — {} m/s{} — seed {}\n",
        summary.scenario,
        summary.perception,
        num(summary.speed_mps),
        noise,
        summary.seed
    );
    s.push_str(
        "| controller | lat. RMSE (m) | max \\|e_y\\| (m) | heading RMSE (rad) | RMS yaw rate (rad/s) \
         | RMS yaw accel. (rad/s²) | steer TV (rad) | RMS steer rate (rad/s) | departures \
         | completed | step p50 (µs) | step p99 (µs) | perception p50 (µs) | perception p99 (µs) |\n",
    );
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|:---:|---:|---:|---:|---:|\n");
    for c in &summary.controllers {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            c.name,
            num(c.rmse_lateral_m),
            num(c.max_abs_lateral_m),
            num(c.rmse_heading_rad),
            num(c.rms_yaw_rate_radps),
            num(c.rms_yaw_accel_radps2),
            num(c.steering_tv_rad),
            num(c.rms_steer_rate_radps),
            c.lane_departures,
            if c.completed { "yes" } else { "no" },
            num(c.step_time_us_p50),
            num(c.step_time_us_p99),
            num(c.perception_time_us_p50),
            num(c.perception_time_us_p99),
        );
    }
    for c in &summary.controllers {
        if let Some(r) = &c.abort_reason {
            let _ = writeln!(s, "\n{} stopped early: {r}", c.name);
        }
    }
    s
}

/// Pretty JSON of any serialisable report value (a [`Summary`], a slice of
/// them, a [`Comparison`]).
pub fn to_json<T: Serialize + ?Sized>(value: &T) -> Result<String, TestbedError> {
    serde_json::to_string_pretty(value)
        .map_err(|e| TestbedError::config(format!("cannot serialise the report: {e}")))
}

/// Writes `value` as pretty JSON (with a final newline) to `path`.
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<(), TestbedError> {
    let mut text = to_json(value)?;
    text.push('\n');
    write_file(path, &text)
}

/// Writes `text` to `path`, creating the parent folders.
pub fn write_file(path: &Path, text: &str) -> Result<(), TestbedError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| TestbedError::Io {
            path: dir.display().to_string(),
            source,
        })?;
    }
    std::fs::write(path, text).map_err(|source| TestbedError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// The CSV text of a time series: header [`CSV_COLUMNS`], one line per row.
///
/// ```
/// use testbed::record::TimeSeries;
/// use testbed::report::{csv_string, CSV_COLUMNS};
/// let csv = csv_string(&TimeSeries::default());
/// assert_eq!(csv, format!("{}\n", CSV_COLUMNS.join(",")));
/// ```
pub fn csv_string(ts: &TimeSeries) -> String {
    let mut s = String::with_capacity(160 * (ts.len() + 1));
    s.push_str(&CSV_COLUMNS.join(","));
    s.push('\n');
    for i in 0..ts.len() {
        let f = |c: &Vec<f64>| c.get(i).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            f(&ts.t),
            f(&ts.x),
            f(&ts.y),
            f(&ts.yaw),
            f(&ts.v),
            f(&ts.steer),
            f(&ts.steer_cmd),
            f(&ts.yaw_rate),
            f(&ts.s),
            f(&ts.e_y),
            f(&ts.e_psi),
            f(&ts.e_y_perceived),
            ts.lane.get(i).map(|l| l.as_str()).unwrap_or(""),
            ts.solve_status.get(i).map(String::as_str).unwrap_or(""),
            f(&ts.step_time_us),
            f(&ts.perception_time_us),
        );
    }
    s
}

/// Longest file-name component [`file_component`] returns, bytes.
pub const MAX_FILE_COMPONENT_BYTES: usize = 100;

/// `name` made safe as (part of) one file name inside an output folder:
/// every character other than a letter, a digit, `-`, `_`, `.` or `+`
/// (path separators, `..` hops are then harmless, spaces, control
/// characters) becomes `_`, a leading `.` (hidden file, `..`) or an empty
/// name gets a `_` in front, and the result is cut to
/// [`MAX_FILE_COMPONENT_BYTES`]. Scenario names come from scenario files,
/// so `name = "../escaped"` or `"/tmp/x"` must not write outside `--out`;
/// the reports keep the name as given. Idempotent.
///
/// ```
/// use testbed::report::file_component;
/// assert_eq!(file_component("lane-change"), "lane-change");
/// assert_eq!(file_component("../escaped"), "_.._escaped");
/// assert_eq!(file_component("/tmp/x y"), "_tmp_x_y");
/// assert_eq!(file_component(""), "_");
/// ```
pub fn file_component(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| {
            if c.is_alphanumeric() || matches!(c, '-' | '_' | '.' | '+') {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() || s.starts_with('.') {
        s.insert(0, '_');
    }
    if s.len() > MAX_FILE_COMPONENT_BYTES {
        let mut end = MAX_FILE_COMPONENT_BYTES;
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        s.truncate(end);
    }
    s
}

/// Prefix of the output files of one scenario and perception,
/// `<scenario>_<perception>`, each part through [`file_component`] (the
/// figures are `<prefix>_*.png`, the CLI's summary `<prefix>[_<controller>]_summary.json`).
pub fn output_prefix(scenario: &str, perception: &str) -> String {
    format!(
        "{}_{}",
        file_component(scenario),
        file_component(perception)
    )
}

/// File name of a run's CSV: `<scenario>_<perception>_<controller>.csv`,
/// each part through [`file_component`].
pub fn csv_file_name(run: &Run) -> String {
    format!(
        "{}_{}.csv",
        output_prefix(&run.scenario, &run.perception),
        file_component(&run.controller)
    )
}

/// Writes the run's time series to `<dir>/<scenario>_<perception>_<controller>.csv`
/// and returns the path.
pub fn write_csv(dir: &Path, run: &Run) -> Result<PathBuf, TestbedError> {
    let path = dir.join(csv_file_name(run));
    write_file(&path, &csv_string(&run.series))?;
    Ok(path)
}

/// MPC against PID (or any candidate against a baseline).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// What was compared (a scenario name, or `all` for pooled results).
    pub scope: String,
    /// The candidate controller (`mpc`).
    pub candidate: String,
    /// The baseline controller (`pid`).
    pub baseline: String,
    /// Candidate lateral RMSE, m.
    #[serde(with = "nullable_f64")]
    pub candidate_rmse_lateral_m: f64,
    /// Baseline lateral RMSE, m.
    #[serde(with = "nullable_f64")]
    pub baseline_rmse_lateral_m: f64,
    /// Lateral RMSE reduction of the candidate, %:
    /// `(baseline − candidate) / baseline · 100` (negative: the candidate is worse).
    #[serde(with = "nullable_f64")]
    pub rmse_lateral_reduction_pct: f64,
    /// Yaw-rate smoothness ratio: RMS yaw acceleration of the baseline over
    /// that of the candidate (> 1: the candidate's yaw rate is smoother).
    #[serde(with = "nullable_f64")]
    pub yaw_smoothness_ratio: f64,
    /// RMS yaw rate of the baseline over that of the candidate.
    #[serde(with = "nullable_f64")]
    pub yaw_rate_rms_ratio: f64,
    /// Steering-command total variation of the baseline over that of the candidate.
    #[serde(with = "nullable_f64")]
    pub steering_tv_ratio: f64,
}

/// `a / b`, NaN unless both are finite and `b > 0`.
fn ratio(a: f64, b: f64) -> f64 {
    if a.is_finite() && b.is_finite() && b > 0.0 {
        a / b
    } else {
        f64::NAN
    }
}

/// Compares `candidate` (MPC) against `baseline` (PID) over `scope` (see
/// the fields of [`Comparison`] for the formulas).
pub fn comparison(
    scope: &str,
    candidate: &ControllerSummary,
    baseline: &ControllerSummary,
) -> Comparison {
    let (c, b) = (candidate.rmse_lateral_m, baseline.rmse_lateral_m);
    Comparison {
        schema_version: SCHEMA_VERSION,
        scope: scope.to_string(),
        candidate: candidate.name.clone(),
        baseline: baseline.name.clone(),
        candidate_rmse_lateral_m: c,
        baseline_rmse_lateral_m: b,
        rmse_lateral_reduction_pct: ratio(b - c, b) * 100.0,
        yaw_smoothness_ratio: ratio(
            baseline.rms_yaw_accel_radps2,
            candidate.rms_yaw_accel_radps2,
        ),
        yaw_rate_rms_ratio: ratio(baseline.rms_yaw_rate_radps, candidate.rms_yaw_rate_radps),
        steering_tv_ratio: ratio(baseline.steering_tv_rad, candidate.steering_tv_rad),
    }
}

impl Comparison {
    /// One sentence stating the lateral RMSE change in percent and the
    /// yaw-rate smoothness ratio.
    pub fn sentence(&self) -> String {
        let (cand, base) = (self.candidate.to_uppercase(), self.baseline.to_uppercase());
        let change = if !self.rmse_lateral_reduction_pct.is_finite() {
            "an undefined change".to_string()
        } else if self.rmse_lateral_reduction_pct >= 0.0 {
            format!("a {:.2}% reduction", self.rmse_lateral_reduction_pct)
        } else {
            format!("a {:.2}% increase", -self.rmse_lateral_reduction_pct)
        };
        format!(
            "{}: {cand} lateral RMSE {} m against {base} {} m, {change}; yaw-rate smoothness ratio \
             (RMS yaw acceleration {base}/{cand}) {} (RMS yaw rate {base}/{cand} {}, \
             steering TV {base}/{cand} {}).",
            self.scope,
            num(self.candidate_rmse_lateral_m),
            num(self.baseline_rmse_lateral_m),
            ratio_text(self.yaw_smoothness_ratio),
            ratio_text(self.yaw_rate_rms_ratio),
            ratio_text(self.steering_tv_ratio),
        )
    }
}

fn ratio_text(r: f64) -> String {
    if r.is_finite() {
        format!("{r:.2}x")
    } else {
        "undefined".into()
    }
}

/// Header of the flat summary CSV ([`summaries_csv`]): the experiment keys,
/// then the [`ControllerSummary`] keys of the JSON schema (`name` as `controller`).
pub const SUMMARY_CSV_COLUMNS: [&str; 23] = [
    "scenario",
    "perception",
    "speed_mps",
    "noise",
    "seed",
    "controller",
    "rmse_lateral_m",
    "max_abs_lateral_m",
    "rmse_heading_rad",
    "rms_yaw_rate_radps",
    "rms_yaw_accel_radps2",
    "steering_tv_rad",
    "rms_steer_rate_radps",
    "lane_departures",
    "completed",
    "step_time_us_p50",
    "step_time_us_p99",
    "perception_time_us_p50",
    "perception_time_us_p99",
    "duration_s",
    "samples",
    "lane_lost_periods",
    "abort_reason",
];

/// `s` as a CSV field: quoted (with `"` doubled) when it holds a comma, quote or newline.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// One CSV row per controller of every summary (header
/// [`SUMMARY_CSV_COLUMNS`]); non-finite numbers are `NaN` (as in the time
/// series), a missing noise level or abort reason is empty.
pub fn summaries_csv(summaries: &[Summary]) -> String {
    let f = |v: f64| {
        if v.is_finite() {
            v.to_string()
        } else {
            "NaN".into()
        }
    };
    let mut s = SUMMARY_CSV_COLUMNS.join(",");
    s.push('\n');
    for sm in summaries {
        for c in &sm.controllers {
            let fields = [
                csv_field(&sm.scenario),
                csv_field(&sm.perception),
                f(sm.speed_mps),
                sm.noise.map(f).unwrap_or_default(),
                sm.seed.to_string(),
                csv_field(&c.name),
                f(c.rmse_lateral_m),
                f(c.max_abs_lateral_m),
                f(c.rmse_heading_rad),
                f(c.rms_yaw_rate_radps),
                f(c.rms_yaw_accel_radps2),
                f(c.steering_tv_rad),
                f(c.rms_steer_rate_radps),
                c.lane_departures.to_string(),
                c.completed.to_string(),
                f(c.step_time_us_p50),
                f(c.step_time_us_p99),
                f(c.perception_time_us_p50),
                f(c.perception_time_us_p99),
                f(c.duration_s),
                c.samples.to_string(),
                c.lane_lost_periods.to_string(),
                c.abort_reason.as_deref().map(csv_field).unwrap_or_default(),
            ];
            s.push_str(&fields.join(","));
            s.push('\n');
        }
    }
    s
}
