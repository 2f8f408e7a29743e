//! The tuning procedure every controller gets: the same search, the same
//! budget, the same scenarios and the same objective.
//!
//! Each controller has two knobs, multiplicative factors on two of its
//! `mpc-core` default parameters ([`ControllerKind::knob_names`]). The
//! search evaluates the full grid `factors × factors` (default
//! [`DEFAULT_FACTORS`]: 7 × 7 = 49 candidates per controller) on the tuning
//! scenarios with ground-truth perception at their nominal speeds, and keeps
//! the candidate with the smallest mean objective
//!
//! ```text
//! J = RMSE(e_y) / lane_width + RMS(dδ/dt) / steer_rate_max
//! ```
//!
//! (dimensionless: the tracking error as a fraction of the lane plus the
//! steering effort as a fraction of the actuator's rate limit, from the
//! recorded actual steering angle). A run that does not complete, or leaves
//! its lane (|e_y| above `Run::departure_threshold_m`), scores infinity.
//!
//! Tuning scenarios: `straight` and `curve` at 1:10. Not used for tuning:
//! `lane-change`, `double-lane-change`, `s-curve`, `monosim-track`, the
//! full-size scale and the camera perception.

use rayon::prelude::*;

use crate::controllers::{self, ControllerKind};
use crate::record::Run;
use crate::scenario::Scenario;
use crate::sim::{self, SimConfig};
use crate::TestbedError;

/// The knob factors of the default grid (log-spaced from 1/4 to 4).
pub const DEFAULT_FACTORS: [f64; 7] = [0.25, 0.4, 0.63, 1.0, 1.6, 2.5, 4.0];

/// One evaluated candidate.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Candidate {
    /// Knob factors.
    pub knobs: [f64; 2],
    /// Mean objective over the tuning scenarios (infinity when a run failed).
    pub objective: f64,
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

/// The objective `J` of one run (module docs); infinity for a failed run.
pub fn objective(run: &Run, steer_rate_max: f64) -> f64 {
    let ts = &run.series;
    let n = ts.len();
    if !run.completed || n < 2 {
        return f64::INFINITY;
    }
    let mut sum_e2 = 0.0;
    let mut sum_r2 = 0.0;
    for i in 0..n {
        let e = ts.e_y[i];
        if e.abs() > run.departure_threshold_m {
            return f64::INFINITY;
        }
        sum_e2 += e * e;
        if i > 0 {
            let r = (ts.steer[i] - ts.steer[i - 1]) / (ts.t[i] - ts.t[i - 1]);
            sum_r2 += r * r;
        }
    }
    (sum_e2 / n as f64).sqrt() / run.lane_width_m
        + (sum_r2 / (n - 1) as f64).sqrt() / steer_rate_max
}

/// Evaluates the grid `factors × factors` for `kind` on `scenarios` with
/// `cfg` (its perception should be truth), in parallel.
pub fn tune(
    kind: ControllerKind,
    scenarios: &[Scenario],
    factors: &[f64],
    cfg: &SimConfig,
) -> Result<TuneResult, TestbedError> {
    if scenarios.is_empty() || factors.is_empty() {
        return Err(TestbedError::config(
            "tuning needs at least one scenario and one factor",
        ));
    }
    let grid: Vec<[f64; 2]> = factors
        .iter()
        .flat_map(|&a| factors.iter().map(move |&b| [a, b]))
        .collect();
    let dt = 1.0 / cfg.control_rate_hz;
    let candidates = grid
        .par_iter()
        .map(|&knobs| -> Result<Candidate, TestbedError> {
            let mut total = 0.0;
            for sc in scenarios {
                let p = sc.vehicle();
                let servo = controllers::Servo::of(cfg);
                let mut c =
                    controllers::build_for(kind, &p, cfg.nominal_speed(sc), dt, knobs, servo)?;
                let r = sim::run_with(sc, c.as_mut(), cfg)?;
                total += objective(&r, p.steer_rate_max);
            }
            Ok(Candidate {
                knobs,
                objective: total / scenarios.len() as f64,
            })
        })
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
