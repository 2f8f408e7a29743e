//! The tuning procedure every controller gets: the same search, the same
//! budget, the same roads and the same objective, at each scale.
//!
//! Each controller has two knobs, multiplicative factors on two of its
//! `mpc-core` default parameters ([`ControllerKind::knob_names`]). The
//! search evaluates the full grid `factors × factors` (default
//! [`DEFAULT_FACTORS`]: 7 × 7 = 49 candidates per controller) on the
//! training roads with ground-truth perception, and keeps the candidate with
//! the smallest mean objective over the roads
//!
//! ```text
//! J = RMSE(e_y) / lane_width  +  RMS(ψ̈) · L / (v_max · δ̇_max)
//! ```
//!
//! the seed's two metrics made dimensionless: the lateral RMSE as a
//! fraction of the lane, plus the RMS yaw acceleration (the seed's
//! smoothness measure) as a fraction of the yaw acceleration the steering
//! servo can produce at the road's top speed (`ψ̇ = v tan δ / L`, so
//! `ψ̈ ≈ v δ̇ / L`; `L` the wheelbase, `δ̇_max` the car's steering-rate
//! limit). A run that does not complete, or leaves its lane (|e_y| above
//! `Run::departure_threshold_m`), scores infinity, so a candidate must
//! drive every training road.
//!
//! Training roads: generated roads ([`crate::roads`]) of seeds
//! [`TRAIN_SEED`] `..` `+` [`TRAIN_COUNT`] at the scale being tuned (`testbed
//! tune --scale S`); the results are reported on test roads of other seeds
//! (`testbed bench-roads --seed 1000 --count 200`), and stored per scale in
//! [`ControllerKind::tuned_knobs`]. Any list of scenarios can be tuned on
//! instead ([`tune`] takes scenarios; `testbed tune --scenarios ...`).

use rayon::prelude::*;
use vehicle_models::VehicleParams;

use crate::controllers::{self, ControllerKind};
use crate::record::Run;
use crate::scenario::Scenario;
use crate::sim::{self, SimConfig};
use crate::TestbedError;

/// The knob factors of the default grid (log-spaced from 1/4 to 4).
pub const DEFAULT_FACTORS: [f64; 7] = [0.25, 0.4, 0.63, 1.0, 1.6, 2.5, 4.0];

/// First seed of the generated training roads.
pub const TRAIN_SEED: u64 = 0;
/// Number of generated training roads per scale.
pub const TRAIN_COUNT: usize = 40;
/// First seed of the generated test roads (disjoint from the training ones).
pub const TEST_SEED: u64 = 1000;
/// Number of generated test roads per scale.
pub const TEST_COUNT: usize = 200;

/// One evaluated candidate.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Candidate {
    /// Knob factors.
    pub knobs: [f64; 2],
    /// Mean objective over the roads (infinity when a run failed).
    #[serde(with = "crate::metrics::nullable_f64")]
    pub objective: f64,
    /// Mean lateral RMSE over the roads, m.
    #[serde(with = "crate::metrics::nullable_f64")]
    pub rmse_lateral_m: f64,
    /// Mean RMS yaw acceleration over the roads, rad/s².
    #[serde(with = "crate::metrics::nullable_f64")]
    pub rms_yaw_accel_radps2: f64,
}

/// The outcome of tuning one controller.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TuneResult {
    /// Controller name.
    pub controller: String,
    /// Names of the two knobs.
    pub knob_names: [String; 2],
    /// The best candidate.
    pub best: Candidate,
    /// Every candidate, in grid order.
    pub candidates: Vec<Candidate>,
}

/// The objective `J` of one run (module docs) for the car `vehicle`;
/// infinity for a failed run.
pub fn objective(run: &Run, vehicle: &VehicleParams) -> f64 {
    let ts = &run.series;
    let n = ts.len();
    if !run.completed || n < 2 {
        return f64::INFINITY;
    }
    if ts.e_y.iter().any(|e| e.abs() > run.departure_threshold_m) {
        return f64::INFINITY;
    }
    let rmse = crate::metrics::rms(&ts.e_y);
    let yaw = crate::metrics::rms_yaw_accel(&ts.yaw_rate, &ts.t);
    let scale = vehicle.wheelbase() / (run.speed_mps * vehicle.steer_rate_max);
    let j = rmse / run.lane_width_m + yaw * scale;
    if j.is_finite() {
        j
    } else {
        f64::INFINITY
    }
}

/// Runs `kind` with `knobs` on every scenario with `cfg` and averages the
/// objective, the lateral RMSE and the RMS yaw acceleration (in this
/// thread; [`tune`] parallelises over candidates).
pub fn evaluate(
    kind: ControllerKind,
    knobs: [f64; 2],
    scenarios: &[Scenario],
    cfg: &SimConfig,
) -> Result<Candidate, TestbedError> {
    if scenarios.is_empty() {
        return Err(TestbedError::config("tuning needs at least one scenario"));
    }
    let dt = 1.0 / cfg.control_rate_hz;
    let (mut j, mut e, mut y) = (0.0, 0.0, 0.0);
    for sc in scenarios {
        let p = sc.vehicle();
        let servo = controllers::Servo::of(cfg);
        let mut c = controllers::build_for(kind, &p, cfg.nominal_speed(sc), dt, knobs, servo)?;
        let r = sim::run_with(sc, c.as_mut(), cfg)?;
        j += objective(&r, &p);
        e += crate::metrics::rms(&r.series.e_y);
        y += crate::metrics::rms_yaw_accel(&r.series.yaw_rate, &r.series.t);
    }
    let n = scenarios.len() as f64;
    Ok(Candidate {
        knobs,
        objective: j / n,
        rmse_lateral_m: e / n,
        rms_yaw_accel_radps2: y / n,
    })
}

/// Evaluates the grid `factors × factors` for `kind` on `scenarios` with
/// `cfg` (its perception should be truth), in parallel, and keeps the best
/// (the first of equals, in grid order): [`tune_around`] the defaults
/// `[1, 1]`.
pub fn tune(
    kind: ControllerKind,
    scenarios: &[Scenario],
    factors: &[f64],
    cfg: &SimConfig,
) -> Result<TuneResult, TestbedError> {
    tune_around(kind, [1.0, 1.0], scenarios, factors, cfg)
}

/// Like [`tune`], with the grid centred on the knobs `center` (finite and
/// positive): the candidates are `[center[0]·a, center[1]·b]` for `a`, `b`
/// in `factors`. A second round around the first round's best refines it
/// with the same budget for every controller (`testbed tune
/// --around-in-use`).
pub fn tune_around(
    kind: ControllerKind,
    center: [f64; 2],
    scenarios: &[Scenario],
    factors: &[f64],
    cfg: &SimConfig,
) -> Result<TuneResult, TestbedError> {
    if center.iter().any(|c| !(c.is_finite() && *c > 0.0)) {
        return Err(TestbedError::config(format!(
            "the grid centre must be finite and > 0, got {center:?}"
        )));
    }
    if scenarios.is_empty() || factors.is_empty() {
        return Err(TestbedError::config(
            "tuning needs at least one scenario and one factor",
        ));
    }
    if let Some(f) = factors.iter().find(|f| !(f.is_finite() && **f > 0.0)) {
        return Err(TestbedError::config(format!(
            "tuning factors must be finite and > 0, got {f}"
        )));
    }
    for sc in scenarios {
        cfg.validate_for(sc)?;
    }
    let grid: Vec<[f64; 2]> = factors
        .iter()
        .flat_map(|&a| factors.iter().map(move |&b| [center[0] * a, center[1] * b]))
        .collect();
    let candidates = grid
        .par_iter()
        .map(|&knobs| evaluate(kind, knobs, scenarios, cfg))
        .collect::<Result<Vec<_>, _>>()?;
    let best = candidates
        .iter()
        .min_by(|a, b| a.objective.total_cmp(&b.objective))
        .cloned()
        .ok_or_else(|| TestbedError::config("empty grid"))?;
    Ok(TuneResult {
        controller: kind.name().to_string(),
        knob_names: kind.knob_names().map(str::to_string),
        best,
        candidates,
    })
}
