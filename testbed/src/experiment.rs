//! Experiments: compare controllers on one scenario, sweep a grid of
//! scenarios × speeds × noise levels × controllers, and the seed experiment.
//!
//! Runs go in parallel on rayon's thread pool. The wall-clock columns
//! (`step_time_us`, `perception_time_us`) of parallel runs share the CPU;
//! for clean timings run with one thread (`testbed --jobs 1`, or
//! `RAYON_NUM_THREADS=1`).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;

use crate::bound::RecoveryProblem;
use crate::controllers::ControllerKind;
use crate::metrics::{ControllerSummary, Summary};
use crate::perception::PerceptionConfig;
use crate::record::Run;
use crate::report::{self, Comparison};
use crate::scenario::{Scale, Scenario};
use crate::sim::{self, SimConfig};
use crate::{plot, TestbedError};

/// Most worker threads `testbed --jobs` accepts: runs are CPU-bound, so
/// threads beyond the cores only cost memory (each has its own stack), and
/// a hundred thousand of them never get going.
pub const MAX_JOBS: usize = 256;

/// Most runs of one [`sweep`] (scenarios × speeds × noise levels ×
/// controllers).
pub const MAX_SWEEP_RUNS: usize = 1_000_000;

/// Noise level of a perception (see [`Summary::noise`]): the lateral noise
/// standard deviation (m) for truth, the sensor noise standard deviation
/// (grey levels) for the camera.
pub fn noise_level(p: &PerceptionConfig) -> f64 {
    match p {
        PerceptionConfig::Truth(t) => t.noise_e_y_std_m,
        PerceptionConfig::Camera(c) => c.sensor_noise_std,
    }
}

/// `p` with its noise level (see [`noise_level`]) set to `level`.
pub fn with_noise(p: &PerceptionConfig, level: f64) -> PerceptionConfig {
    let mut p = p.clone();
    match &mut p {
        PerceptionConfig::Truth(t) => t.noise_e_y_std_m = level,
        PerceptionConfig::Camera(c) => c.sensor_noise_std = level,
    }
    p
}

/// Checks a list of controllers to run side by side: at least one, none
/// twice (a repeated controller would run again with the same seed and give
/// the same row twice, and its CSV would overwrite the first). The CLI's
/// `--controllers` and the Python `controllers=` arguments go through this.
///
/// Errors: [`TestbedError::InvalidConfig`] naming the repeated controller.
pub fn check_controllers(kinds: &[ControllerKind]) -> Result<(), TestbedError> {
    if kinds.is_empty() {
        return Err(TestbedError::config("at least one controller is needed"));
    }
    for (i, k) in kinds.iter().enumerate() {
        if kinds[..i].contains(k) {
            return Err(TestbedError::config(format!(
                "controller {k} is given twice"
            )));
        }
    }
    Ok(())
}

/// Runs every controller of `kinds` on `scenario` with `cfg` (in parallel)
/// and summarises them; runs and summary rows are in the order of `kinds`.
///
/// Errors: [`TestbedError::InvalidConfig`] when `kinds` is empty or names a
/// controller twice ([`check_controllers`]), as
/// [`SimConfig::validate_for`], or the first error of a run.
pub fn compare(
    scenario: &Scenario,
    kinds: &[ControllerKind],
    cfg: &SimConfig,
) -> Result<(Vec<Run>, Summary), TestbedError> {
    check_controllers(kinds)?;
    cfg.validate_for(scenario)?;
    let runs: Vec<Run> = kinds
        .par_iter()
        .map(|k| sim::run(scenario, *k, cfg))
        .collect::<Result<_, _>>()?;
    let summary = Summary::from_runs(&runs, Some(noise_level(&cfg.perception)))?;
    Ok((runs, summary))
}

/// The grid of a [`sweep`].
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// Scenarios (at least one).
    pub scenarios: Vec<Scenario>,
    /// Constant speeds, m/s; empty = each scenario's own speed profile.
    pub speeds: Vec<f64>,
    /// Noise levels (see [`noise_level`]); empty = the perception's own.
    pub noise: Vec<f64>,
    /// Controllers (at least one).
    pub controllers: Vec<ControllerKind>,
    /// Everything else (perception kind, seed, duration, rates).
    pub base: SimConfig,
    /// Show a progress bar on stderr (only drawn when stderr is a terminal).
    pub progress: bool,
}

/// Runs the whole grid of `spec` in parallel (one rayon task per run) and
/// returns one [`Summary`] per scenario × speed × noise level, in that
/// nesting order, each with one row per controller in `spec.controllers`
/// order.
///
/// Errors: [`TestbedError::InvalidConfig`] for an empty scenario list, a
/// controller list [`check_controllers`] refuses, an invalid speed/noise
/// ([`SimConfig::validate_for`] of every cell, before the first run), more
/// than [`MAX_SWEEP_RUNS`] runs, or the first run's error.
pub fn sweep(spec: &SweepSpec) -> Result<Vec<Summary>, TestbedError> {
    if spec.scenarios.is_empty() {
        return Err(TestbedError::config("sweep needs at least one scenario"));
    }
    check_controllers(&spec.controllers)?;
    let speeds: Vec<Option<f64>> = if spec.speeds.is_empty() {
        vec![spec.base.speed]
    } else {
        spec.speeds.iter().map(|v| Some(*v)).collect()
    };
    let noise: Vec<f64> = if spec.noise.is_empty() {
        vec![noise_level(&spec.base.perception)]
    } else {
        spec.noise.clone()
    };
    if let Some(n) = noise.iter().find(|n| !n.is_finite() || **n < 0.0) {
        return Err(TestbedError::config(format!(
            "noise levels must be finite and ≥ 0, got {n}"
        )));
    }
    // One config per (speed, noise) cell, validated up front.
    let mut cells = Vec::new();
    for sc in &spec.scenarios {
        for v in &speeds {
            for n in &noise {
                let cfg = SimConfig {
                    speed: *v,
                    perception: with_noise(&spec.base.perception, *n),
                    ..spec.base.clone()
                };
                cfg.validate_for(sc)?;
                cells.push((sc, cfg, *n));
            }
        }
    }
    let total = cells.len().saturating_mul(spec.controllers.len());
    if total > MAX_SWEEP_RUNS {
        return Err(TestbedError::config(format!(
            "sweep of {total} runs, more than the limit of {MAX_SWEEP_RUNS} (MAX_SWEEP_RUNS)"
        )));
    }
    let jobs: Vec<(usize, ControllerKind)> = (0..cells.len())
        .flat_map(|c| spec.controllers.iter().map(move |k| (c, *k)))
        .collect();
    let bar = if spec.progress && std::io::stderr().is_terminal() {
        let b = ProgressBar::new(jobs.len() as u64);
        if let Ok(style) =
            ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} runs {msg}")
        {
            b.set_style(style.progress_chars("=> "));
        }
        b
    } else {
        ProgressBar::hidden()
    };
    // Each run is summarised as soon as it ends, so a sweep keeps one
    // summary row per run, not every time series.
    let rows: Vec<Summary> = jobs
        .par_iter()
        .map(|(c, k)| {
            let (sc, cfg, n) = &cells[*c];
            let r = sim::run(sc, *k, cfg).and_then(|r| Summary::from_runs(&[r], Some(*n)));
            bar.inc(1);
            r
        })
        .collect::<Result<_, _>>()?;
    bar.finish_and_clear();
    let per = spec.controllers.len();
    Ok(rows
        .chunks(per)
        .filter_map(|part| {
            let mut s = part.first()?.clone();
            s.controllers = part.iter().flat_map(|p| p.controllers.clone()).collect();
            Some(s)
        })
        .collect())
}

/// Pools the summaries of one controller over several runs (for example the
/// seed's two scenarios): the RMS values are recombined exactly from their
/// sample counts (`sqrt(Σ nᵢ·rmsᵢ² / Σ nᵢ)`, with `nᵢ = samples` for values
/// and `samples − 1` for rates), `max_abs_lateral_m` is the maximum, total
/// variation, departures, samples, lost periods and duration are sums,
/// `completed` is the conjunction; time percentiles cannot be pooled from
/// summaries and are NaN.
///
/// Errors: [`TestbedError::InvalidConfig`] when `parts` is empty.
pub fn pool(parts: &[&ControllerSummary]) -> Result<ControllerSummary, TestbedError> {
    let first = parts
        .first()
        .ok_or_else(|| TestbedError::config("nothing to pool"))?;
    let pooled = |f: fn(&ControllerSummary) -> f64, rate: bool| {
        let (mut num, mut den) = (0.0, 0.0);
        for p in parts {
            let n = p.samples as f64 - if rate { 1.0 } else { 0.0 };
            let v = f(p);
            if n > 0.0 && v.is_finite() {
                num += n * v * v;
                den += n;
            }
        }
        if den > 0.0 {
            (num / den).sqrt()
        } else {
            f64::NAN
        }
    };
    Ok(ControllerSummary {
        name: first.name.clone(),
        rmse_lateral_m: pooled(|c| c.rmse_lateral_m, false),
        max_abs_lateral_m: parts
            .iter()
            .map(|p| p.max_abs_lateral_m)
            .filter(|v| v.is_finite())
            .fold(f64::NAN, f64::max),
        rmse_heading_rad: pooled(|c| c.rmse_heading_rad, false),
        rms_yaw_rate_radps: pooled(|c| c.rms_yaw_rate_radps, false),
        rms_yaw_accel_radps2: pooled(|c| c.rms_yaw_accel_radps2, true),
        steering_tv_rad: parts.iter().map(|p| p.steering_tv_rad).sum(),
        rms_steer_rate_radps: pooled(|c| c.rms_steer_rate_radps, true),
        lane_departures: parts.iter().map(|p| p.lane_departures).sum(),
        completed: parts.iter().all(|p| p.completed),
        step_time_us_p50: f64::NAN,
        step_time_us_p99: f64::NAN,
        perception_time_us_p50: f64::NAN,
        perception_time_us_p99: f64::NAN,
        duration_s: parts.iter().map(|p| p.duration_s).sum(),
        samples: parts.iter().map(|p| p.samples).sum(),
        lane_lost_periods: parts.iter().map(|p| p.lane_lost_periods).sum(),
        safe_stop: None,
        abort_reason: None,
    })
}

/// The scenarios of the seed experiment (single-lane road, lane change).
pub const SEED_SCENARIOS: [&str; 2] = ["straight", "lane-change"];

/// Options of the [`seed_experiment`].
#[derive(Debug, Clone)]
pub struct SeedOptions {
    /// Output folder (created; default `testbed-out`).
    pub out_dir: PathBuf,
    /// Scenarios by name or file (default [`SEED_SCENARIOS`]).
    pub scenarios: Vec<String>,
    /// Scale of built-in scenarios (default 1:10).
    pub scale: Scale,
    /// Closed-loop settings (default: camera in the loop, seed 0, the
    /// scenarios' own speed and duration).
    pub sim: SimConfig,
    /// Write the CSV files and figures (the JSON files are always written).
    pub write_series: bool,
}

impl Default for SeedOptions {
    fn default() -> Self {
        Self {
            out_dir: PathBuf::from("testbed-out"),
            scenarios: SEED_SCENARIOS.iter().map(|s| s.to_string()).collect(),
            scale: Scale::Tenth,
            sim: SimConfig::default(),
            write_series: true,
        }
    }
}

/// What the seed experiment produced.
#[derive(Debug, Clone, Serialize)]
pub struct SeedReport {
    /// One summary per scenario (MPC and PID rows).
    pub summaries: Vec<Summary>,
    /// MPC against PID per scenario, then pooled over all scenarios (`scope` `all`).
    pub comparisons: Vec<Comparison>,
    /// The recovery bound ([`crate::bound`]) of each scenario that has one
    /// (a straight road at a constant speed).
    pub bounds: Vec<SeedBound>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// The markdown report (tables and the closing statements).
    pub text: String,
}

/// Writes the outputs of one compared scenario into `dir`: one CSV per run
/// and the four figures `<scenario>_<perception>_*.png` (names through
/// [`report::file_component`]: always inside `dir`). Returns the paths.
pub fn write_outputs(dir: &Path, runs: &[Run]) -> Result<Vec<PathBuf>, TestbedError> {
    let mut files = Vec::new();
    for r in runs {
        files.push(report::write_csv(dir, r)?);
    }
    if let Some(r) = runs.first() {
        files.extend(plot::write_figures(
            dir,
            &report::output_prefix(&r.scenario, &r.perception),
            runs,
        )?);
    }
    Ok(files)
}

/// The seed experiment: every scenario of `opts` with MPC and PID (camera in
/// the loop by default), then `summary.json` (array of [`Summary`]),
/// `comparison.json` (array of [`Comparison`]), `report.md`, and unless
/// disabled one CSV per run and four figures per scenario in
/// `opts.out_dir`. The report ends with the lateral RMSE change of MPC
/// against PID in percent and the yaw-rate smoothness ratio.
pub fn seed_experiment(opts: &SeedOptions) -> Result<SeedReport, TestbedError> {
    let kinds = [ControllerKind::Mpc, ControllerKind::Pid];
    let scenarios = opts
        .scenarios
        .iter()
        .map(|s| Scenario::resolve(s, opts.scale))
        .collect::<Result<Vec<_>, _>>()?;
    if scenarios.is_empty() {
        return Err(TestbedError::config("the seed experiment needs a scenario"));
    }
    let results = scenarios
        .par_iter()
        .map(|sc| compare(sc, &kinds, &opts.sim))
        .collect::<Result<Vec<_>, _>>()?;
    let mut files = Vec::new();
    let mut summaries = Vec::new();
    let mut comparisons = Vec::new();
    let mut text = String::from("# Seed experiment: MPC against PID\n\n");
    for (runs, summary) in &results {
        if opts.write_series {
            files.extend(write_outputs(&opts.out_dir, runs)?);
        }
        text.push_str(&report::markdown_table(summary));
        text.push('\n');
        if let (Some(m), Some(p)) = (summary.controller("mpc"), summary.controller("pid")) {
            comparisons.push(report::comparison(&summary.scenario, m, p));
        }
        summaries.push(summary.clone());
    }
    if summaries.len() > 1 {
        let m: Vec<&ControllerSummary> = summaries
            .iter()
            .filter_map(|s| s.controller("mpc"))
            .collect();
        let p: Vec<&ControllerSummary> = summaries
            .iter()
            .filter_map(|s| s.controller("pid"))
            .collect();
        comparisons.push(report::comparison("all", &pool(&m)?, &pool(&p)?));
    }
    text.push_str("## MPC against PID\n\n");
    for c in &comparisons {
        text.push_str("- ");
        text.push_str(&c.sentence());
        text.push('\n');
    }
    let (bounds, bound_text) = seed_bounds(&scenarios, &summaries);
    if !bound_text.is_empty() {
        text.push_str("\n## What any controller can reach\n\n");
        text.push_str(&bound_text);
    }
    if let Some(c) = comparisons.last() {
        text.push_str(&format!(
            "\nLateral RMSE change of MPC against PID: {} (seed: 27.65% reduction); \
             yaw-rate smoothness ratio PID/MPC (RMS yaw acceleration): {}.\n",
            signed_pct(c.rmse_lateral_reduction_pct),
            if c.yaw_smoothness_ratio.is_finite() {
                format!("{:.2}", c.yaw_smoothness_ratio)
            } else {
                "undefined".into()
            }
        ));
    }
    let p = opts.out_dir.join("summary.json");
    report::write_json(&p, &summaries)?;
    files.push(p);
    let p = opts.out_dir.join("comparison.json");
    report::write_json(&p, &comparisons)?;
    files.push(p);
    let p = opts.out_dir.join("report.md");
    report::write_file(&p, &text)?;
    files.push(p);
    Ok(SeedReport {
        summaries,
        comparisons,
        files,
        text,
        bounds,
    })
}

/// What any controller can reach on one scenario of the seed experiment:
/// the recovery bound ([`crate::bound`]) at the yaw smoothness of its runs.
#[derive(Debug, Clone, Serialize)]
pub struct SeedBound {
    /// The scenario.
    pub scenario: String,
    /// The lowest lateral RMSE of any run at most as jerky as PID's (RMS yaw
    /// acceleration), m.
    #[serde(with = "crate::metrics::nullable_f64")]
    pub min_rmse_at_pid_smoothness_m: f64,
    /// The same at MPC's RMS yaw acceleration, m.
    #[serde(with = "crate::metrics::nullable_f64")]
    pub min_rmse_at_mpc_smoothness_m: f64,
    /// MPC's lateral RMSE over the bound at its own smoothness (≥ about 1).
    #[serde(with = "crate::metrics::nullable_f64")]
    pub mpc_over_bound: f64,
    /// PID's lateral RMSE over the bound at its own smoothness.
    #[serde(with = "crate::metrics::nullable_f64")]
    pub pid_over_bound: f64,
    /// The largest pooled lateral-RMSE reduction against PID, %, that any
    /// controller at least as smooth as PID on this scenario could show: this
    /// scenario at its bound, every other scenario at zero error, weighted by
    /// PID's sample counts.
    #[serde(with = "crate::metrics::nullable_f64")]
    pub max_pooled_reduction_pct: f64,
}

/// The [`SeedBound`] of each scenario with a recovery problem, and its
/// report lines; a scenario whose bound fails to compute gets a line saying
/// so instead (the bound is a commentary, not part of the experiment).
fn seed_bounds(scenarios: &[Scenario], summaries: &[Summary]) -> (Vec<SeedBound>, String) {
    let pid: Vec<&ControllerSummary> = summaries
        .iter()
        .filter_map(|s| s.controller("pid"))
        .collect();
    let total: f64 = pid.iter().map(|p| p.samples as f64).sum();
    let pooled_pid = pool(&pid).map_or(f64::NAN, |p| p.rmse_lateral_m);
    let (mut out, mut text) = (Vec::new(), String::new());
    for (sc, summary) in scenarios.iter().zip(summaries) {
        let (Some(m), Some(p)) = (summary.controller("mpc"), summary.controller("pid")) else {
            continue;
        };
        // The bounds at PID's and at MPC's smoothness.
        let bounds = RecoveryProblem::for_scenario(sc).and_then(|prob| {
            prob.map(|prob| {
                let at = |c: &ControllerSummary| {
                    prob.min_rmse(c.duration_s, c.rms_yaw_accel_radps2)
                        .map(|b| b.rmse_lateral_m)
                };
                Ok((at(p)?, at(m)?))
            })
            .transpose()
        });
        let (bp, bm) = match bounds {
            Ok(Some(b)) => b,
            Ok(None) => continue,
            Err(e) => {
                text.push_str(&format!("- {}: bound not computed ({e})\n", sc.name));
                continue;
            }
        };
        let pooled_min = (p.samples as f64 * bp * bp / total).sqrt();
        let b = SeedBound {
            scenario: sc.name.clone(),
            min_rmse_at_pid_smoothness_m: bp,
            min_rmse_at_mpc_smoothness_m: bm,
            mpc_over_bound: m.rmse_lateral_m / bm,
            pid_over_bound: p.rmse_lateral_m / bp,
            max_pooled_reduction_pct: 100.0 * (1.0 - pooled_min / pooled_pid),
        };
        text.push_str(&b.sentence(p.rms_yaw_accel_radps2, p.rmse_lateral_m));
        out.push(b);
    }
    (out, text)
}

impl SeedBound {
    /// The report line; `pid_yaw_accel` and `pid_rmse` are PID's figures.
    fn sentence(&self, pid_yaw_accel: f64, pid_rmse: f64) -> String {
        format!(
            "- {}: no run at most as jerky as PID (RMS yaw acceleration {:.4} rad/s²) has a \
             lateral RMSE below {:.5} m ({:.1}% below PID's; the LQ bound of the linearised \
             plant, testbed::bound); MPC is at {:.2}x the bound at its own smoothness, PID at \
             {:.2}x. So no controller at least as smooth as PID here shows more than {:.1}% \
             lower pooled RMSE than PID.\n",
            self.scenario,
            pid_yaw_accel,
            self.min_rmse_at_pid_smoothness_m,
            100.0 * (1.0 - self.min_rmse_at_pid_smoothness_m / pid_rmse),
            self.mpc_over_bound,
            self.pid_over_bound,
            self.max_pooled_reduction_pct,
        )
    }
}

/// `"x.xx% reduction"` / `"x.xx% increase"` of a reduction percentage.
fn signed_pct(reduction: f64) -> String {
    if !reduction.is_finite() {
        "undefined".into()
    } else if reduction >= 0.0 {
        format!("{reduction:.2}% reduction")
    } else {
        format!("{:.2}% increase", -reduction)
    }
}
