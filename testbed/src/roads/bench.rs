//! The Monte-Carlo bench on generated roads (`testbed bench-roads`).
//!
//! [`bench_roads`] generates the roads of seeds `seed .. seed + count`
//! ([`super::generate`]), runs every controller on every road with the same
//! closed-loop settings (the tuned controllers of
//! [`crate::controllers::build`]; the simulator's random seed is the road's
//! seed) and summarises them ([`summarize`]). Runs go in parallel on
//! rayon's pool, one task per (road, controller); each run is deterministic
//! and the results are put in a fixed order, so the summary is identical
//! for any number of threads.
//!
//! The pieces are separate so that another scheduler (a Ray cluster, see
//! the Python bindings) can map [`bench_run`] over the (seed, controller)
//! pairs and get the same summary from [`summarize`]: a [`BenchRun`] is
//! plain data (serde), and [`summarize`] orders runs by seed and by
//! [`ControllerKind::ALL`], whatever order they arrive in.
//!
//! # Summary JSON (`schema_version` 1; keys are only ever added)
//!
//! | key | meaning |
//! |---|---|
//! | `schema_version` | [`BENCH_SCHEMA_VERSION`] |
//! | `scale`, `perception` | `"tenth"`/`"full"`, `"truth"`/`"camera"` |
//! | `seed`, `count` | first seed and number of roads (seeds `seed .. seed + count`) |
//! | `controllers[]` | per controller: `name`, `runs`, `completed` (count), `completion_rate` (0–1), `lane_departures` (sum), `rmse_lateral_m` and `rms_yaw_accel_radps2` as `{median, p95, mean, max}` over the **completed** runs (m, rad/s²; `null` when none completed), `failed_seeds` |
//! | `roads[]` | per road: `seed`, `road` (scenario name), `kind`, `speed_kind`, `features`, `length_m`, `closed`, `min_radius_m`, `v_max_mps`, and `results[]`: per controller `controller`, `completed`, `lane_departures`, `rmse_lateral_m`, `rms_yaw_accel_radps2`, `max_abs_lateral_m`, `abort_reason` |
//!
//! Percentiles are numpy's `linear` ones ([`crate::metrics::percentile`]).
//! A baseline that fails some roads is summarised over the roads it
//! completed, which can only flatter it.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{generate, seeds, Feature, GeneratedRoad, RoadGenConfig, RoadKind, SpeedKind};
use crate::controllers::{self, ControllerKind};
use crate::metrics::{nullable_f64, percentile, summarize as summarize_run};
use crate::scenario::Scale;
use crate::sim::{self, SimConfig};
use crate::TestbedError;

/// Version of the bench summary schema (module docs).
pub const BENCH_SCHEMA_VERSION: u32 = 1;

/// Settings of [`bench_roads`].
#[derive(Debug, Clone)]
pub struct BenchConfig {
    /// The road generator (its `scale` is the bench's).
    pub roads: RoadGenConfig,
    /// First road seed.
    pub seed: u64,
    /// Number of roads (≥ 1).
    pub count: usize,
    /// Controllers (≥ 1, no repeats).
    pub controllers: Vec<ControllerKind>,
    /// Closed-loop settings; `seed` is replaced by each road's seed, and
    /// `speed` should be `None` (a constant speed replaces the roads' own).
    pub sim: SimConfig,
    /// Draw a progress bar on stderr (only when it is a terminal).
    pub progress: bool,
}

impl BenchConfig {
    /// Every controller on `count` roads from `seed` at `scale`, truth
    /// perception, no progress bar.
    pub fn new(scale: Scale, seed: u64, count: usize) -> Self {
        Self {
            roads: RoadGenConfig::new(scale),
            seed,
            count,
            controllers: ControllerKind::ALL.to_vec(),
            sim: SimConfig {
                perception: crate::perception::PerceptionConfig::truth(),
                ..SimConfig::default()
            },
            progress: false,
        }
    }

    /// Checks the fields (see their docs).
    pub fn validate(&self) -> Result<(), TestbedError> {
        if self.count == 0 {
            return Err(TestbedError::config("bench-roads needs at least one road"));
        }
        seeds(self.seed, self.count)?;
        check_controllers(&self.controllers)?;
        self.roads.validate()?;
        self.sim.validate()
    }
}

fn check_controllers(kinds: &[ControllerKind]) -> Result<(), TestbedError> {
    if kinds.is_empty() {
        return Err(TestbedError::config(
            "bench-roads needs at least one controller",
        ));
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

/// One controller's run on one generated road: what the road was and how
/// the run went (plain data; the unit of a distributed map).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchRun {
    /// Road seed.
    pub seed: u64,
    /// Scale of the road.
    pub scale: Scale,
    /// Perception name (`truth` or `camera`).
    pub perception: String,
    /// Scenario name of the road (`gen-tenth-42`).
    pub road: String,
    /// Road kind.
    pub kind: RoadKind,
    /// Speed profile kind.
    pub speed_kind: SpeedKind,
    /// Road features.
    pub features: Vec<Feature>,
    /// Road length, m (one lap on closed tracks).
    #[serde(with = "nullable_f64")]
    pub length_m: f64,
    /// Closed track.
    pub closed: bool,
    /// Designed tightest radius, m.
    #[serde(with = "nullable_f64")]
    pub min_radius_m: f64,
    /// Largest speed of the road's profile, m/s.
    #[serde(with = "nullable_f64")]
    pub v_max_mps: f64,
    /// Controller name.
    pub controller: String,
    /// The run completed (did not leave the road, no controller error).
    pub completed: bool,
    /// Lane departures ([`crate::metrics::lane_departures`]).
    pub lane_departures: usize,
    /// Lateral RMSE, m.
    #[serde(with = "nullable_f64")]
    pub rmse_lateral_m: f64,
    /// RMS yaw acceleration, rad/s².
    #[serde(with = "nullable_f64")]
    pub rms_yaw_accel_radps2: f64,
    /// Largest |e_y|, m.
    #[serde(with = "nullable_f64")]
    pub max_abs_lateral_m: f64,
    /// Why the run stopped early.
    pub abort_reason: Option<String>,
}

/// Runs `kind` (tuned, or with the knob factors `knobs`) on the generated
/// `road` with `sim` (its seed replaced by the road's).
pub fn bench_run_on(
    road: &GeneratedRoad,
    kind: ControllerKind,
    knobs: Option<[f64; 2]>,
    sim: &SimConfig,
) -> Result<BenchRun, TestbedError> {
    let sc = &road.scenario;
    let cfg = SimConfig {
        seed: road.seed,
        ..sim.clone()
    };
    let mut ctrl = controllers::build_for(
        kind,
        &sc.vehicle(),
        cfg.nominal_speed(sc),
        1.0 / cfg.control_rate_hz,
        knobs.unwrap_or(kind.tuned_knobs(sc.scale)),
        controllers::Servo::of(&cfg),
    )?;
    let mut run = sim::run_with(sc, ctrl.as_mut(), &cfg)?;
    run.controller = kind.name().to_string();
    let m = summarize_run(&run);
    Ok(BenchRun {
        seed: road.seed,
        scale: sc.scale,
        perception: run.perception.clone(),
        road: sc.name.clone(),
        kind: road.kind,
        speed_kind: road.speed_kind,
        features: road.features.clone(),
        length_m: sc.centerline_length(),
        closed: sc.closed,
        min_radius_m: road.min_radius_m,
        v_max_mps: cfg.nominal_speed(sc),
        controller: run.controller,
        completed: m.completed,
        lane_departures: m.lane_departures,
        rmse_lateral_m: m.rmse_lateral_m,
        rms_yaw_accel_radps2: m.rms_yaw_accel_radps2,
        max_abs_lateral_m: m.max_abs_lateral_m,
        abort_reason: m.abort_reason,
    })
}

/// Generates the road of `seed` with `roads` and runs `kind` on it
/// ([`bench_run_on`] with the tuned knobs): the unit of work of
/// [`bench_roads`].
pub fn bench_run(
    seed: u64,
    kind: ControllerKind,
    roads: &RoadGenConfig,
    sim: &SimConfig,
) -> Result<BenchRun, TestbedError> {
    bench_run_on(&generate(seed, roads)?, kind, None, sim)
}

/// A distribution's median, 95th percentile, mean and maximum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    /// Median.
    #[serde(with = "nullable_f64")]
    pub median: f64,
    /// 95th percentile.
    #[serde(with = "nullable_f64")]
    pub p95: f64,
    /// Mean.
    #[serde(with = "nullable_f64")]
    pub mean: f64,
    /// Maximum.
    #[serde(with = "nullable_f64")]
    pub max: f64,
}

impl Distribution {
    /// Of the finite values of `x` (NaN fields when there is none).
    pub fn of(x: &[f64]) -> Self {
        let v: Vec<f64> = x.iter().copied().filter(|v| v.is_finite()).collect();
        let mean = if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        };
        Self {
            median: percentile(&v, 50.0),
            p95: percentile(&v, 95.0),
            mean,
            max: v.iter().copied().fold(f64::NAN, f64::max),
        }
    }
}

/// One controller over the bench's roads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerBench {
    /// Controller name.
    pub name: String,
    /// Roads run.
    pub runs: usize,
    /// Runs that completed.
    pub completed: usize,
    /// `completed / runs`.
    pub completion_rate: f64,
    /// Lane departures over all runs.
    pub lane_departures: usize,
    /// Lateral RMSE over the completed runs, m.
    pub rmse_lateral_m: Distribution,
    /// RMS yaw acceleration over the completed runs, rad/s².
    pub rms_yaw_accel_radps2: Distribution,
    /// Seeds of the roads it did not complete.
    pub failed_seeds: Vec<u64>,
}

/// One controller's result on one road (a row of [`RoadRow::results`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoadResult {
    /// Controller name.
    pub controller: String,
    /// Completed.
    pub completed: bool,
    /// Lane departures.
    pub lane_departures: usize,
    /// Lateral RMSE, m.
    #[serde(with = "nullable_f64")]
    pub rmse_lateral_m: f64,
    /// RMS yaw acceleration, rad/s².
    #[serde(with = "nullable_f64")]
    pub rms_yaw_accel_radps2: f64,
    /// Largest |e_y|, m.
    #[serde(with = "nullable_f64")]
    pub max_abs_lateral_m: f64,
    /// Why it stopped early.
    pub abort_reason: Option<String>,
}

/// One road of the bench and every controller's result on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoadRow {
    /// Road seed.
    pub seed: u64,
    /// Scenario name.
    pub road: String,
    /// Kind.
    pub kind: RoadKind,
    /// Speed profile kind.
    pub speed_kind: SpeedKind,
    /// Features.
    pub features: Vec<Feature>,
    /// Length, m.
    #[serde(with = "nullable_f64")]
    pub length_m: f64,
    /// Closed track.
    pub closed: bool,
    /// Designed tightest radius, m.
    #[serde(with = "nullable_f64")]
    pub min_radius_m: f64,
    /// Largest profile speed, m/s.
    #[serde(with = "nullable_f64")]
    pub v_max_mps: f64,
    /// One result per controller, in [`ControllerKind::ALL`] order.
    pub results: Vec<RoadResult>,
}

/// The bench summary (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchSummary {
    /// [`BENCH_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Scale of the roads.
    pub scale: Scale,
    /// Perception name.
    pub perception: String,
    /// Smallest road seed.
    pub seed: u64,
    /// Number of roads.
    pub count: usize,
    /// Per controller, in [`ControllerKind::ALL`] order.
    pub controllers: Vec<ControllerBench>,
    /// Per road, by seed.
    pub roads: Vec<RoadRow>,
}

fn controller_rank(name: &str) -> usize {
    ControllerKind::ALL
        .iter()
        .position(|k| k.name() == name)
        .unwrap_or(usize::MAX)
}

/// Summarises bench runs (module docs), whatever order they come in.
/// Errors: [`TestbedError::InvalidConfig`] for no runs, runs of different
/// scales or perceptions, or a (seed, controller) pair given twice.
pub fn summarize(runs: &[BenchRun]) -> Result<BenchSummary, TestbedError> {
    let first = runs
        .first()
        .ok_or_else(|| TestbedError::config("a bench summary needs at least one run"))?;
    if let Some(r) = runs
        .iter()
        .find(|r| r.scale != first.scale || r.perception != first.perception)
    {
        return Err(TestbedError::config(format!(
            "bench runs must share scale and perception ({:?}/{} vs {:?}/{})",
            first.scale, first.perception, r.scale, r.perception
        )));
    }
    let mut sorted: Vec<&BenchRun> = runs.iter().collect();
    sorted.sort_by(|a, b| {
        (a.seed, controller_rank(&a.controller), &a.controller).cmp(&(
            b.seed,
            controller_rank(&b.controller),
            &b.controller,
        ))
    });
    if let Some(w) = sorted
        .windows(2)
        .find(|w| w[0].seed == w[1].seed && w[0].controller == w[1].controller)
    {
        return Err(TestbedError::config(format!(
            "bench run of {} on seed {} is given twice",
            w[0].controller, w[0].seed
        )));
    }
    let mut names: Vec<&str> = sorted.iter().map(|r| r.controller.as_str()).collect();
    names.sort_by_key(|n| (controller_rank(n), n.to_string()));
    names.dedup();
    let controllers = names
        .iter()
        .map(|name| {
            let mine: Vec<&&BenchRun> = sorted.iter().filter(|r| r.controller == *name).collect();
            let done: Vec<&&BenchRun> = mine.iter().copied().filter(|r| r.completed).collect();
            ControllerBench {
                name: name.to_string(),
                runs: mine.len(),
                completed: done.len(),
                completion_rate: done.len() as f64 / mine.len() as f64,
                lane_departures: mine.iter().map(|r| r.lane_departures).sum(),
                rmse_lateral_m: Distribution::of(
                    &done.iter().map(|r| r.rmse_lateral_m).collect::<Vec<_>>(),
                ),
                rms_yaw_accel_radps2: Distribution::of(
                    &done
                        .iter()
                        .map(|r| r.rms_yaw_accel_radps2)
                        .collect::<Vec<_>>(),
                ),
                failed_seeds: mine
                    .iter()
                    .filter(|r| !r.completed)
                    .map(|r| r.seed)
                    .collect(),
            }
        })
        .collect();
    let mut roads: Vec<RoadRow> = Vec::new();
    for r in &sorted {
        if roads.last().is_none_or(|row| row.seed != r.seed) {
            roads.push(RoadRow {
                seed: r.seed,
                road: r.road.clone(),
                kind: r.kind,
                speed_kind: r.speed_kind,
                features: r.features.clone(),
                length_m: r.length_m,
                closed: r.closed,
                min_radius_m: r.min_radius_m,
                v_max_mps: r.v_max_mps,
                results: Vec::new(),
            });
        }
        if let Some(row) = roads.last_mut() {
            row.results.push(RoadResult {
                controller: r.controller.clone(),
                completed: r.completed,
                lane_departures: r.lane_departures,
                rmse_lateral_m: r.rmse_lateral_m,
                rms_yaw_accel_radps2: r.rms_yaw_accel_radps2,
                max_abs_lateral_m: r.max_abs_lateral_m,
                abort_reason: r.abort_reason.clone(),
            });
        }
    }
    Ok(BenchSummary {
        schema_version: BENCH_SCHEMA_VERSION,
        scale: first.scale,
        perception: first.perception.clone(),
        seed: sorted.first().map_or(0, |r| r.seed),
        count: roads.len(),
        controllers,
        roads,
    })
}

/// Every controller on every road of `cfg`, in parallel (module docs).
pub fn bench_runs(cfg: &BenchConfig) -> Result<Vec<BenchRun>, TestbedError> {
    cfg.validate()?;
    let seeds = seeds(cfg.seed, cfg.count)?;
    let roads: Vec<GeneratedRoad> = seeds
        .par_iter()
        .map(|&s| generate(s, &cfg.roads))
        .collect::<Result<_, _>>()?;
    for r in &roads {
        cfg.sim.validate_for(&r.scenario)?;
    }
    let jobs: Vec<(usize, ControllerKind)> = (0..roads.len())
        .flat_map(|i| cfg.controllers.iter().map(move |k| (i, *k)))
        .collect();
    let bar = if cfg.progress && std::io::stderr().is_terminal() {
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
    let runs = jobs
        .par_iter()
        .map(|&(i, k)| {
            let r = bench_run_on(&roads[i], k, None, &cfg.sim);
            bar.inc(1);
            r
        })
        .collect::<Result<Vec<_>, _>>()?;
    bar.finish_and_clear();
    Ok(runs)
}

/// Bench runs from JSON text (an array of [`BenchRun`] objects, as
/// `serde_json` writes them; `null` numbers read as NaN).
/// Errors: [`TestbedError::Parse`] naming what is wrong.
pub fn runs_from_json(text: &str) -> Result<Vec<BenchRun>, TestbedError> {
    serde_json::from_str(text).map_err(|e| TestbedError::Parse {
        path: "<bench runs>".into(),
        message: e.to_string(),
    })
}

/// [`bench_runs`] then [`summarize`].
pub fn bench_roads(cfg: &BenchConfig) -> Result<BenchSummary, TestbedError> {
    summarize(&bench_runs(cfg)?)
}

/// The bench summary as a markdown table (one row per controller).
pub fn markdown(s: &BenchSummary) -> String {
    let scale = match s.scale {
        Scale::Tenth => "tenth",
        Scale::Full => "full",
    };
    let mut t = format!(
        "Generated roads: {} at scale {scale}, seeds {}..{}, perception {}\n\n\
         | controller | completed | departures | RMSE median (m) | RMSE p95 (m) | yaw accel median (rad/s²) | yaw accel p95 (rad/s²) |\n\
         |---|---:|---:|---:|---:|---:|---:|\n",
        s.count,
        s.seed,
        s.seed + s.count as u64,
        s.perception
    );
    for c in &s.controllers {
        t.push_str(&format!(
            "| {} | {}/{} | {} | {:.4} | {:.4} | {:.3} | {:.3} |\n",
            c.name,
            c.completed,
            c.runs,
            c.lane_departures,
            c.rmse_lateral_m.median,
            c.rmse_lateral_m.p95,
            c.rms_yaw_accel_radps2.median,
            c.rms_yaw_accel_radps2.p95
        ));
    }
    t
}
