//! The `testbed` command: closed-loop lane-keeping experiments.
//!
//! With no subcommand it runs the seed experiment (camera in the loop, the
//! 1:10 car, the single-lane road and the lane change, MPC against PID) and
//! writes its report to `./testbed-out/`. See `testbed --help`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::error::ErrorKind;
use clap::parser::ValueSource;
use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};
use serde::Serialize;

use testbed::controllers::ControllerKind;
use testbed::experiment::{self, SeedOptions, SweepSpec};
use testbed::metrics::SCHEMA_VERSION;
use testbed::perception::{PerceptionConfig, Renderer};
use testbed::report;
use testbed::roads::bench::{self as road_bench, BenchConfig};
use testbed::roads::{self as gen_roads, Appearance, RoadGenConfig, RoadKind, SpeedKind};
use testbed::scenario::{Scale, Scenario};
use testbed::sim::SimConfig;
use testbed::speed_plan::SpeedPlan;
use testbed::TestbedError;

/// Closed-loop lane-keeping testbed: a simulated car on a road, seen by a
/// simulated camera, driven by MPC, PID, Stanley, pure pursuit or LQR.
///
/// With no subcommand, runs the seed experiment: camera in the loop, the 1:10
/// car, the single-lane road and the lane change, MPC against PID; prints a
/// markdown report ending with the lateral RMSE change of MPC against PID
/// and the yaw-rate smoothness ratio, and writes summary.json,
/// comparison.json, report.md, one CSV per run and PNG figures into --out.
///
/// Exit status: 0 on success, 1 when an experiment fails, 2 for bad
/// arguments.
#[derive(Debug, Parser)]
#[command(name = "testbed", version)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,

    /// Seed-experiment options (used when no subcommand is given).
    #[command(flatten)]
    seed: SeedArgs,

    /// Print the JSON summary on stdout instead of the markdown report.
    #[arg(long, global = true)]
    json: bool,

    /// Number of parallel runs (rayon threads, 1..=256); default: one per
    /// CPU. Use 1 for clean controller and perception timings.
    #[arg(long, global = true, value_name = "N", value_parser = parse_jobs)]
    jobs: Option<usize>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List the built-in scenarios, the controllers and the perceptions.
    List,
    /// Run one controller on one scenario.
    ///
    /// Prints the summary (markdown, or JSON with --json); with --out also
    /// writes the summary JSON, the CSV time series and the four figures.
    Run(RunArgs),
    /// Run several controllers on one scenario and compare them.
    ///
    /// Prints the comparison table (markdown, or JSON with --json); with --out
    /// also writes the summary JSON, one CSV per run and the four figures.
    Compare(CompareArgs),
    /// Sweep scenarios × speeds × noise levels × controllers in parallel.
    ///
    /// Prints one table per scenario × speed × noise level (or, with --json,
    /// the array of summaries); with --out also writes sweep.json and
    /// sweep.csv (one row per run). A progress bar is drawn on stderr when it
    /// is a terminal and --json is not given.
    Sweep(SweepArgs),
    /// Tune controllers by the procedure they all share (testbed::tune).
    ///
    /// For each controller: the full grid of its two knob factors (default
    /// 7 × 7 from 1/4 to 4) on the training roads (generated roads of seeds
    /// 0..40 at --scale, ground truth; or --scenarios), objective
    /// RMSE(e_y)/lane_width + RMS(yaw accel.) L/(v_max steer_rate_max).
    /// Prints the best factors with their objective, mean RMSE and yaw
    /// acceleration, and the objective at the factors in use
    /// (ControllerKind::tuned_knobs) and at the defaults (1, 1).
    Tune(TuneArgs),
    /// Calibrate a camera from chessboard photos (lanekit::calib).
    ///
    /// Finds the inner corners on every image (views with no complete board
    /// are skipped), runs Zhang's initialisation and Levenberg–Marquardt
    /// refinement of fx, fy, cx, cy, k1, k2, p1, p2, k3 and every view's pose,
    /// rejects outlier views, prints the result with per-view RMS
    /// reprojection errors, and with --out writes it as ROS camera_info YAML.
    Calibrate(CalibrateArgs),
    /// Generate reproducible random roads from seeds (testbed::roads).
    ///
    /// Straights and arcs joined by clothoids (radii from 1.5x the car's
    /// minimum turning radius to 40 lane widths), bends, S-bends, chicanes,
    /// hairpins, closed loops and self-crossing figure-eights, with
    /// constant, ramped or curvature-limited speed profiles. Prints one row
    /// per road (or, with --json, the list); with --out writes each road as
    /// a scenario file NAME.toml that `testbed run --scenario` loads.
    Roads(RoadsArgs),
    /// Run every controller on generated roads and summarise (testbed::roads::bench).
    ///
    /// Roads of seeds --seed .. --seed + --count, every controller on each
    /// (in parallel; the result does not depend on --jobs). Prints per
    /// controller the completion rate and the median and p95 of the lateral
    /// RMSE and RMS yaw acceleration over the completed runs (markdown, or
    /// the JSON summary with --json); with --out also writes
    /// bench-roads.json (with one row per road).
    BenchRoads(BenchRoadsArgs),
}

/// Which roads to generate (shared by `roads` and `bench-roads`).
#[derive(Debug, Clone, Args)]
struct RoadGenArgs {
    /// Number of roads (seeds --seed, --seed + 1, ...).
    #[arg(long, default_value_t = 1, value_name = "K")]
    count: usize,

    /// First road seed.
    #[arg(long, default_value_t = 0, value_name = "S")]
    seed: u64,

    /// Scale: the 1:10 car or the full-size car.
    #[arg(long, value_enum, default_value_t = ScaleArg::Tenth)]
    scale: ScaleArg,

    /// Only roads of this kind: open, loop or figure-eight (default: drawn per road).
    #[arg(long, value_name = "KIND")]
    kind: Option<RoadKind>,

    /// Only this speed profile: constant, ramp or curvature-limited (default: drawn per road).
    #[arg(long, value_name = "KIND")]
    speed_kind: Option<SpeedKind>,

    /// Painting: plain (the scale's default lines) or random (per-side line
    /// styles, worn paint, shadows, stop lines, crossings; only the camera
    /// sees them).
    #[arg(long, default_value = "plain", value_name = "A")]
    appearance: Appearance,
}

impl RoadGenArgs {
    fn config(&self) -> RoadGenConfig {
        RoadGenConfig {
            kind: self.kind,
            speed: self.speed_kind,
            appearance: self.appearance,
            ..RoadGenConfig::new(self.scale.into())
        }
    }
}

#[derive(Debug, Clone, Args)]
struct RoadsArgs {
    #[command(flatten)]
    gen: RoadGenArgs,

    /// Write every road as DIR/NAME.toml.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

#[derive(Debug, Clone, Args)]
struct BenchRoadsArgs {
    #[command(flatten)]
    gen: RoadGenArgs,

    /// Controllers, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "C,..",
        default_value = "mpc,pid,stanley,pure-pursuit,lqr"
    )]
    controllers: Vec<ControllerKind>,

    /// Perception (truth by default: camera runs take much longer).
    #[arg(long, value_enum, default_value_t = PerceptionArg::Truth)]
    perception: PerceptionArg,

    /// Simulated duration of every run, s (> 0); default: each road's own
    /// (to its end, or one lap). Short runs are for quick checks and tests.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,

    /// Write bench-roads.json into this folder.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,

    /// Renderer of the camera's frames (camera perception only): reference
    /// (the exact renderer, every published figure) or fast (the
    /// world-raster renderer, about ten times faster).
    #[arg(long, default_value = "reference", value_name = "R")]
    renderer: Renderer,
}

#[derive(Debug, Clone, Args)]
struct CalibrateArgs {
    /// Inner corners of the board, COLUMNSxROWS (e.g. 9x6).
    #[arg(long, default_value = "9x6", value_name = "CxR")]
    pattern: String,

    /// Side of one square, m (> 0).
    #[arg(long, default_value_t = 0.025, value_name = "M")]
    square: f64,

    /// Keep k3 at 0.
    #[arg(long)]
    fix_k3: bool,

    /// Keep the tangential terms p1, p2 at 0.
    #[arg(long)]
    fix_tangential: bool,

    /// Camera name written into the camera_info YAML.
    #[arg(long, default_value = "camera")]
    name: String,

    /// Write the calibration as ROS camera_info YAML to this file.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,

    /// The chessboard photos (PNG or JPEG, all the size of the first within
    /// 1 %; regular files of at most 16384 px a side and 50 megapixels).
    #[arg(required = true, value_name = "IMAGES")]
    images: Vec<PathBuf>,
}

#[derive(Debug, Clone, Args)]
struct TuneArgs {
    /// Controllers, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "C,..",
        default_value = "mpc,pid,stanley,pure-pursuit,lqr"
    )]
    controllers: Vec<ControllerKind>,

    /// Tuning scenarios (built-in names or files), comma-separated, instead
    /// of the generated training roads.
    #[arg(long, value_delimiter = ',', value_name = "S,..")]
    scenarios: Vec<String>,

    /// First seed of the generated training roads.
    #[arg(long, default_value_t = testbed::tune::TRAIN_SEED, value_name = "S")]
    train_seed: u64,

    /// Number of generated training roads.
    #[arg(long, default_value_t = testbed::tune::TRAIN_COUNT, value_name = "K")]
    train_count: usize,

    /// Knob factors of the grid, comma-separated (> 0).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "F,..",
        default_value = "0.25,0.4,0.63,1,1.6,2.5,4"
    )]
    factors: Vec<f64>,

    /// Centre the grid on the factors in use at --scale
    /// (ControllerKind::tuned_knobs) instead of the defaults (1, 1): a
    /// second round around the first round's best.
    #[arg(long)]
    around_in_use: bool,

    #[command(flatten)]
    sim: SimArgs,
}

/// Which perception the controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PerceptionArg {
    /// Exact ground truth (optionally with --noise).
    Truth,
    /// The synthetic camera and the lanekit lane detector, 30 frames/s.
    Camera,
}

/// Which car the built-in scenarios are sized for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ScaleArg {
    /// The 1:10 car, 0.8 m lane.
    Tenth,
    /// A full-size car, 3.6 m lane.
    Full,
}

impl From<ScaleArg> for Scale {
    fn from(s: ScaleArg) -> Self {
        match s {
            ScaleArg::Tenth => Scale::Tenth,
            ScaleArg::Full => Scale::Full,
        }
    }
}

/// Closed-loop options shared by every experiment.
#[derive(Debug, Clone, Args)]
struct SimArgs {
    /// Random seed (perception noise, frame drops, sensor noise).
    #[arg(long, default_value_t = 0, value_name = "N")]
    seed: u64,

    /// Simulated duration, s (> 0); default: the scenario's. Short runs are
    /// for quick checks and tests.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,

    /// Scale of the built-in scenarios.
    #[arg(long, value_enum, default_value_t = ScaleArg::Tenth)]
    scale: ScaleArg,

    /// Inject a fault (repeatable; seconds): freeze:START:DURATION,
    /// blackout:START:DURATION, drop-burst:START:PERIOD:FRAMES,
    /// latency:START:DURATION:EXTRA, servo-stuck:START, servo-left:START,
    /// servo-right:START. Camera faults need camera perception.
    #[arg(long = "fault", value_name = "SPEC")]
    faults: Vec<String>,

    /// Disable the safe stop (by default the car is stopped along the last
    /// trusted path when the lane is lost too long or the servo fails).
    #[arg(long)]
    no_safe_stop: bool,

    /// Stop when no usable lane detection arrived for this long, s (> 0).
    #[arg(long, value_name = "S", default_value_t = testbed::faults::SafeStopConfig::default().lost_timeout_s)]
    safe_stop_timeout: f64,

    /// Stop when no measured lane arrived for this long, s (> 0): a lane the
    /// tracker only predicts from odometry is trusted that long.
    #[arg(long, value_name = "S", default_value_t = testbed::faults::SafeStopConfig::default().predicted_timeout_s)]
    safe_stop_predicted_timeout: f64,

    /// Renderer of the camera's frames (camera perception only): reference
    /// (the exact renderer, every published figure) or fast (the
    /// world-raster renderer, about ten times faster).
    #[arg(long, default_value = "reference", value_name = "R")]
    renderer: Renderer,
}

#[derive(Debug, Clone, Args)]
struct SeedArgs {
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "testbed-out")]
    out: PathBuf,

    /// Perception of the seed experiment.
    #[arg(long, value_enum, default_value_t = PerceptionArg::Camera)]
    perception: PerceptionArg,

    /// Scenarios (built-in names or scenario files), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "S,..",
        default_value = "straight,lane-change"
    )]
    scenarios: Vec<String>,

    /// Constant speed overriding the scenarios' profiles, m/s (> 0).
    #[arg(long, value_name = "V")]
    speed: Option<f64>,

    /// Write only the JSON files and report.md (no CSV, no figures).
    #[arg(long)]
    no_series: bool,

    #[command(flatten)]
    sim: SimArgs,
}

#[derive(Debug, Clone, Args)]
struct RunArgs {
    /// Scenario: a built-in name (see `testbed list`) or a .toml/.json file.
    #[arg(long, value_name = "S")]
    scenario: String,

    /// Controller: mpc, pid, stanley, pure-pursuit or lqr.
    #[arg(long, value_name = "C")]
    controller: ControllerKind,

    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Debug, Clone, Args)]
struct CompareArgs {
    /// Scenario: a built-in name (see `testbed list`) or a .toml/.json file.
    #[arg(long, value_name = "S")]
    scenario: String,

    /// Controllers, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "C,..",
        default_value = "mpc,pid,stanley,pure-pursuit,lqr"
    )]
    controllers: Vec<ControllerKind>,

    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Debug, Clone, Args)]
struct CommonArgs {
    /// Perception.
    #[arg(long, value_enum, default_value_t = PerceptionArg::Camera)]
    perception: PerceptionArg,

    /// Constant speed overriding the scenario's profile, m/s (> 0).
    #[arg(long, value_name = "V")]
    speed: Option<f64>,

    /// Replace the scenario's speed profile by a speed plan towards V m/s:
    /// curvature- and friction-limited (testbed::speed_plan), the same for
    /// every controller.
    #[arg(long, value_name = "V", conflicts_with = "speed")]
    speed_plan: Option<f64>,

    /// Perception noise: for truth the lateral noise std, m; for the camera
    /// the sensor noise std, grey levels (default: 0 for truth, 2 for the camera).
    #[arg(long, value_name = "X")]
    noise: Option<f64>,

    /// Write the summary JSON, CSV time series and PNG figures into this folder.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,

    #[command(flatten)]
    sim: SimArgs,
}

#[derive(Debug, Clone, Args)]
struct SweepArgs {
    /// Scenarios (built-in names or files), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "S,..",
        default_value = "straight,curve,lane-change,s-curve"
    )]
    scenarios: Vec<String>,

    /// Constant speeds, m/s, comma-separated; default: each scenario's own.
    #[arg(long, value_delimiter = ',', value_name = "V,..")]
    speeds: Vec<f64>,

    /// Noise levels, comma-separated (truth: lateral noise std, m; camera:
    /// sensor noise std, grey levels); default: the perception's own.
    #[arg(long, value_delimiter = ',', value_name = "X,..")]
    noise: Vec<f64>,

    /// Controllers, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "C,..",
        default_value = "mpc,pid,stanley,pure-pursuit,lqr"
    )]
    controllers: Vec<ControllerKind>,

    /// Perception (truth by default: camera sweeps take much longer).
    #[arg(long, value_enum, default_value_t = PerceptionArg::Truth)]
    perception: PerceptionArg,

    /// Write sweep.json and sweep.csv into this folder.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,

    #[command(flatten)]
    sim: SimArgs,
}

/// `--jobs`: a thread count in `1..=MAX_JOBS` (a usage error otherwise).
fn parse_jobs(s: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|e| format!("not a thread count: {e}"))?;
    if (1..=experiment::MAX_JOBS).contains(&n) {
        Ok(n)
    } else {
        Err(format!(
            "must be in 1..={} (testbed::experiment::MAX_JOBS), got {n}",
            experiment::MAX_JOBS
        ))
    }
}

fn perception(p: PerceptionArg, noise: Option<f64>) -> PerceptionConfig {
    let base = match p {
        PerceptionArg::Truth => PerceptionConfig::truth(),
        PerceptionArg::Camera => PerceptionConfig::camera(),
    };
    match noise {
        Some(n) => experiment::with_noise(&base, n),
        None => base,
    }
}

/// `p` with the camera's renderer set to `r` (truth unchanged).
fn with_renderer(mut p: PerceptionConfig, r: Renderer) -> PerceptionConfig {
    if let PerceptionConfig::Camera(c) = &mut p {
        c.renderer = r;
    }
    p
}

fn sim_config(
    s: &SimArgs,
    p: PerceptionConfig,
    speed: Option<f64>,
) -> Result<SimConfig, TestbedError> {
    let cfg = SimConfig {
        perception: with_renderer(p, s.renderer),
        seed: s.seed,
        speed,
        duration_s: s.duration,
        faults: testbed::faults::FaultConfig::from_specs(&s.faults)?,
        safe_stop: testbed::faults::SafeStopConfig {
            enabled: !s.no_safe_stop,
            lost_timeout_s: s.safe_stop_timeout,
            predicted_timeout_s: s.safe_stop_predicted_timeout,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    cfg.validate()?;
    Ok(cfg)
}

/// Writes `text` to stdout; a closed pipe is not an error worth a panic.
fn out(text: &str) {
    let mut o = std::io::stdout().lock();
    let _ = o.write_all(text.as_bytes());
    if !text.ends_with('\n') {
        let _ = o.write_all(b"\n");
    }
    let _ = o.flush();
}

/// Parses the command line; seed-experiment options given together with a
/// subcommand are a usage error (they would be ignored), global ones
/// (`--json`, `--jobs`) are fine before or after the subcommand.
fn parse() -> Cli {
    let mut cmd = Cli::command();
    let matches = cmd.clone().get_matches();
    if let Some((sub, _)) = matches.subcommand() {
        let misplaced: Vec<String> = cmd
            .get_arguments()
            .filter(|a| !a.is_global_set())
            .filter(|a| matches.value_source(a.get_id().as_str()) == Some(ValueSource::CommandLine))
            .filter_map(|a| a.get_long().map(|l| format!("--{l}")))
            .collect();
        if !misplaced.is_empty() {
            cmd.error(
                ErrorKind::ArgumentConflict,
                format!(
                    "{}: seed-experiment option given with `{sub}`; \
                     options of `{sub}` go after it (see `testbed {sub} --help`)",
                    misplaced.join(", ")
                ),
            )
            .exit();
        }
    }
    Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}

fn main() -> ExitCode {
    let cli = parse();
    match real_main(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("testbed: error: {e}");
            ExitCode::from(1)
        }
    }
}

fn real_main(cli: Cli) -> Result<(), TestbedError> {
    if let Some(n) = cli.jobs {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| TestbedError::config(format!("cannot set up {n} threads: {e}")))?;
    }
    match cli.command {
        None => seed(&cli.seed, cli.json),
        Some(Command::List) => list(cli.json),
        Some(Command::Run(a)) => {
            run_compare(&a.scenario, &[a.controller], &a.common, cli.json, true)
        }
        Some(Command::Compare(a)) => {
            run_compare(&a.scenario, &a.controllers, &a.common, cli.json, false)
        }
        Some(Command::Sweep(a)) => sweep(&a, cli.json),
        Some(Command::Tune(a)) => tune(&a, cli.json),
        Some(Command::Calibrate(a)) => calibrate(&a, cli.json),
        Some(Command::Roads(a)) => roads(&a, cli.json),
        Some(Command::BenchRoads(a)) => bench_roads(&a, cli.json),
    }
}

fn calibrate(a: &CalibrateArgs, json: bool) -> Result<(), TestbedError> {
    use lanekit::calib::chessboard::{find_chessboard_corners, ChessboardConfig};
    use lanekit::calib::intrinsics::{board_points, calibrate, CalibrationConfig};
    let pattern = a
        .pattern
        .split_once(['x', 'X'])
        .and_then(|(c, r)| {
            Some((
                c.trim().parse::<usize>().ok()?,
                r.trim().parse::<usize>().ok()?,
            ))
        })
        .ok_or_else(|| {
            TestbedError::config(format!(
                "--pattern must be COLUMNSxROWS inner corners such as 9x6, got {:?}",
                a.pattern
            ))
        })?;
    if !(a.square.is_finite() && a.square > 0.0) {
        return Err(TestbedError::config(format!(
            "--square must be finite and > 0 m, got {}",
            a.square
        )));
    }
    let board = ChessboardConfig {
        pattern,
        ..ChessboardConfig::default()
    };
    board.validate()?;
    let mut views = Vec::new();
    let mut used = Vec::new();
    let mut skipped = Vec::new();
    let mut first: Option<(String, (u32, u32))> = None;
    for path in &a.images {
        let img = lanekit::io::read_image(path, lanekit::ChannelOrder::Rgb)?;
        // Photos within 1 % of the first one's size are used as they are
        // (the first one's size is the camera's), others are an error: the
        // same rule as Python's lane.calibrate.
        let label = path.display().to_string();
        match &first {
            None => first = Some((label, img.dimensions())),
            Some((l0, s0)) => {
                lanekit::calib::check_photo_size(l0, *s0, &label, img.dimensions())?;
            }
        }
        let gray = lanekit::color::to_gray(&img, lanekit::ChannelOrder::Rgb);
        match find_chessboard_corners(&gray, &board)? {
            Some(c) => {
                views.push(c);
                used.push(path.display().to_string());
            }
            None => skipped.push(path.display().to_string()),
        }
    }
    let size = first.map_or((0, 0), |f| f.1);
    let mut cfg = CalibrationConfig::default();
    cfg.flags.fix_k3 = a.fix_k3;
    cfg.flags.fix_tangential = a.fix_tangential;
    let cal = calibrate(&views, &board_points(pattern, a.square), size, &cfg)?;
    let info = cal.camera_info(&a.name);
    if let Some(p) = &a.out {
        std::fs::write(p, info.to_yaml()).map_err(|e| TestbedError::Io {
            path: p.display().to_string(),
            source: e,
        })?;
    }
    let i = cal.camera.intrinsics;
    let d = cal.camera.distortion;
    if json {
        #[derive(Serialize)]
        struct View<'a> {
            image: &'a str,
            rms_px: f64,
            rejected: bool,
        }
        #[derive(Serialize)]
        struct CalJson<'a> {
            pattern: (usize, usize),
            square_m: f64,
            image_size: (u32, u32),
            fx: f64,
            fy: f64,
            cx: f64,
            cy: f64,
            distortion_k1_k2_p1_p2_k3: [f64; 5],
            rms_px: f64,
            converged: bool,
            views: Vec<View<'a>>,
            skipped: &'a [String],
        }
        let views: Vec<View> = used
            .iter()
            .enumerate()
            .map(|(k, f)| View {
                image: f,
                rms_px: cal.view_rms_px[k],
                rejected: cal.rejected.contains(&k),
            })
            .collect();
        out_json(&CalJson {
            pattern,
            square_m: a.square,
            image_size: size,
            fx: i.fx,
            fy: i.fy,
            cx: i.cx,
            cy: i.cy,
            distortion_k1_k2_p1_p2_k3: [d.k1, d.k2, d.p1, d.p2, d.k3],
            rms_px: cal.rms_px,
            converged: cal.converged,
            views,
            skipped: &skipped,
        })?;
    } else {
        let mut t = format!(
            "Calibrated from {} of {} photos ({}x{} px, {}x{} inner corners, {} m squares), {} rejected as outliers, converged: {}\n\n\
             fx {:.3} px, fy {:.3} px, cx {:.3} px, cy {:.3} px\n\
             k1 {:.6}, k2 {:.6}, p1 {:.6}, p2 {:.6}, k3 {:.6}\n\
             overall RMS reprojection error {:.4} px\n\n| view | RMS (px) | used |\n|---|---:|:---:|\n",
            views.len() - cal.rejected.len(),
            a.images.len(),
            size.0,
            size.1,
            pattern.0,
            pattern.1,
            a.square,
            cal.rejected.len(),
            cal.converged,
            i.fx, i.fy, i.cx, i.cy, d.k1, d.k2, d.p1, d.p2, d.k3, cal.rms_px
        );
        for (k, f) in used.iter().enumerate() {
            let ok = if cal.rejected.contains(&k) {
                "rejected"
            } else {
                "yes"
            };
            t.push_str(&format!("| {f} | {:.4} | {ok} |\n", cal.view_rms_px[k]));
        }
        for f in &skipped {
            t.push_str(&format!("| {f} | — | no board found |\n"));
        }
        if let Some(p) = &a.out {
            t.push_str(&format!("\nWrote {}\n", p.display()));
        }
        out(&t);
    }
    Ok(())
}

fn tune(a: &TuneArgs, json: bool) -> Result<(), TestbedError> {
    let scale: Scale = a.sim.scale.into();
    let scenarios = if a.scenarios.is_empty() {
        if a.train_count == 0 {
            return Err(TestbedError::config("--train-count must be at least 1"));
        }
        gen_roads::generate_many(a.train_seed, a.train_count, &RoadGenConfig::new(scale))?
            .into_iter()
            .map(|r| r.scenario)
            .collect()
    } else {
        a.scenarios
            .iter()
            .map(|s| Scenario::resolve(s, scale))
            .collect::<Result<Vec<_>, _>>()?
    };
    experiment::check_controllers(&a.controllers)?;
    let cfg = sim_config(&a.sim, PerceptionConfig::truth(), None)?;
    #[derive(Serialize)]
    struct TuneJson {
        #[serde(flatten)]
        result: testbed::tune::TuneResult,
        in_use: testbed::tune::Candidate,
        defaults: testbed::tune::Candidate,
    }
    let mut results = Vec::new();
    let mut text = String::from(
        "| controller | knobs | best factors | J best | RMSE (m) | yaw accel (rad/s²) | factors in use | J in use | J at (1, 1) |\n|---|---|---|---:|---:|---:|---|---:|---:|\n",
    );
    for &kind in &a.controllers {
        let center = if a.around_in_use {
            kind.tuned_knobs(scale)
        } else {
            [1.0, 1.0]
        };
        let r = testbed::tune::tune_around(kind, center, &scenarios, &a.factors, &cfg)?;
        // The factors in use and the defaults are evaluated whether or not
        // they lie on the grid.
        let at = |knobs: [f64; 2]| -> Result<testbed::tune::Candidate, TestbedError> {
            match r.candidates.iter().find(|c| c.knobs == knobs) {
                Some(c) => Ok(c.clone()),
                None => testbed::tune::evaluate(kind, knobs, &scenarios, &cfg),
            }
        };
        let in_use = at(kind.tuned_knobs(scale))?;
        let defaults = at([1.0, 1.0])?;
        text.push_str(&format!(
            "| {} | {} | {:?} | {:.4} | {:.4} | {:.3} | {:?} | {:.4} | {:.4} |\n",
            kind,
            kind.knob_names().join(", "),
            r.best.knobs,
            r.best.objective,
            r.best.rmse_lateral_m,
            r.best.rms_yaw_accel_radps2,
            in_use.knobs,
            in_use.objective,
            defaults.objective
        ));
        results.push(TuneJson {
            result: r,
            in_use,
            defaults,
        });
    }
    if json {
        out(&report::to_json(&results)?);
    } else {
        out(&text);
    }
    Ok(())
}

fn seed(a: &SeedArgs, json: bool) -> Result<(), TestbedError> {
    let opts = SeedOptions {
        out_dir: a.out.clone(),
        scenarios: a.scenarios.clone(),
        scale: a.sim.scale.into(),
        sim: sim_config(&a.sim, perception(a.perception, None), a.speed)?,
        write_series: !a.no_series,
    };
    let rep = experiment::seed_experiment(&opts)?;
    if json {
        #[derive(Serialize)]
        struct SeedJson<'a> {
            schema_version: u32,
            summaries: &'a [testbed::metrics::Summary],
            comparisons: &'a [report::Comparison],
            bounds: &'a [experiment::SeedBound],
        }
        out(&report::to_json(&SeedJson {
            schema_version: SCHEMA_VERSION,
            summaries: &rep.summaries,
            comparisons: &rep.comparisons,
            bounds: &rep.bounds,
        })?);
    } else {
        out(&rep.text);
    }
    eprintln!(
        "testbed: wrote {} files to {}",
        rep.files.len(),
        opts.out_dir.display()
    );
    Ok(())
}

fn list(json: bool) -> Result<(), TestbedError> {
    #[derive(Serialize)]
    struct Item {
        name: String,
        description: String,
    }
    let scenarios = Scenario::BUILTIN
        .iter()
        .map(|n| {
            Scenario::builtin(n, Scale::Tenth).map(|s| Item {
                name: s.name,
                description: s.description,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let controllers: Vec<Item> = ControllerKind::ALL
        .iter()
        .map(|k| Item {
            name: k.name().into(),
            description: controller_description(*k).into(),
        })
        .collect();
    let perceptions = vec![
        Item {
            name: "truth".into(),
            description: "exact ground truth (optional Gaussian noise and latency)".into(),
        },
        Item {
            name: "camera".into(),
            description: "synthetic camera + lanekit lane detection, 30 frames/s".into(),
        },
    ];
    if json {
        #[derive(Serialize)]
        struct ListJson {
            schema_version: u32,
            scenarios: Vec<Item>,
            controllers: Vec<Item>,
            perceptions: Vec<Item>,
        }
        return out_json(&ListJson {
            schema_version: SCHEMA_VERSION,
            scenarios,
            controllers,
            perceptions,
        });
    }
    let mut s =
        String::from("Scenarios (descriptions at 1:10 scale; --scale full for full size):\n");
    for i in &scenarios {
        s.push_str(&format!("  {:<20} {}\n", i.name, i.description));
    }
    s.push_str("\nControllers:\n");
    for i in &controllers {
        s.push_str(&format!("  {:<20} {}\n", i.name, i.description));
    }
    s.push_str("\nPerceptions:\n");
    for i in &perceptions {
        s.push_str(&format!("  {:<20} {}\n", i.name, i.description));
    }
    out(&s);
    Ok(())
}

fn controller_description(k: ControllerKind) -> &'static str {
    match k {
        ControllerKind::Mpc => "linear time-varying MPC on the lateral-error model",
        ControllerKind::Pid => {
            "PID on the lateral error with heading term and curvature feedforward"
        }
        ControllerKind::Stanley => "Stanley front-axle law",
        ControllerKind::PurePursuit => "pure pursuit with speed-proportional look-ahead",
        ControllerKind::Lqr => "infinite-horizon discrete LQR on the lateral-error model",
    }
}

fn out_json<T: Serialize + ?Sized>(v: &T) -> Result<(), TestbedError> {
    out(&report::to_json(v)?);
    Ok(())
}

fn run_compare(
    scenario: &str,
    kinds: &[ControllerKind],
    a: &CommonArgs,
    json: bool,
    single: bool,
) -> Result<(), TestbedError> {
    let mut sc = Scenario::resolve(scenario, a.sim.scale.into())?;
    if let Some(v) = a.speed_plan {
        sc = sc.with_speed_plan(&SpeedPlan {
            target: v.into(),
            ..SpeedPlan::default()
        })?;
    }
    let cfg = sim_config(&a.sim, perception(a.perception, a.noise), a.speed)?;
    let (runs, summary) = experiment::compare(&sc, kinds, &cfg)?;
    if let Some(dir) = &a.out {
        write_run_outputs(dir, &runs, &summary, single)?;
    }
    if json {
        out_json(&summary)
    } else {
        out(&report::markdown_table(&summary));
        Ok(())
    }
}

fn write_run_outputs(
    dir: &Path,
    runs: &[testbed::record::Run],
    summary: &testbed::metrics::Summary,
    single: bool,
) -> Result<(), TestbedError> {
    let mut prefix = report::output_prefix(&summary.scenario, &summary.perception);
    if single {
        if let Some(r) = runs.first() {
            prefix = format!("{prefix}_{}", report::file_component(&r.controller));
        }
    }
    report::write_json(&dir.join(format!("{prefix}_summary.json")), summary)?;
    for r in runs {
        report::write_csv(dir, r)?;
    }
    testbed::plot::write_figures(dir, &prefix, runs)?;
    eprintln!(
        "testbed: wrote the summary, CSV and figures to {}",
        dir.display()
    );
    Ok(())
}

fn sweep(a: &SweepArgs, json: bool) -> Result<(), TestbedError> {
    let scale: Scale = a.sim.scale.into();
    let scenarios = a
        .scenarios
        .iter()
        .map(|s| Scenario::resolve(s, scale))
        .collect::<Result<Vec<_>, _>>()?;
    let spec = SweepSpec {
        scenarios,
        speeds: a.speeds.clone(),
        noise: a.noise.clone(),
        controllers: a.controllers.clone(),
        base: sim_config(&a.sim, perception(a.perception, None), None)?,
        progress: !json,
    };
    let summaries = experiment::sweep(&spec)?;
    if let Some(dir) = &a.out {
        report::write_json(&dir.join("sweep.json"), &summaries)?;
        report::write_file(&dir.join("sweep.csv"), &report::summaries_csv(&summaries))?;
        eprintln!(
            "testbed: wrote sweep.json and sweep.csv to {}",
            dir.display()
        );
    }
    if json {
        out_json(&summaries)
    } else {
        let text: Vec<String> = summaries.iter().map(report::markdown_table).collect();
        out(&text.join("\n"));
        Ok(())
    }
}

fn roads(a: &RoadsArgs, json: bool) -> Result<(), TestbedError> {
    if a.gen.count == 0 {
        return Err(TestbedError::config("--count must be at least 1"));
    }
    let cfg = a.gen.config();
    let roads = gen_roads::generate_many(a.gen.seed, a.gen.count, &cfg)?;
    let mut files = Vec::new();
    if let Some(dir) = &a.out {
        for r in &roads {
            let p = dir.join(format!("{}.toml", r.scenario.name));
            report::write_file(&p, &r.file.to_toml_string()?)?;
            files.push(p.display().to_string());
        }
    }
    if json {
        #[derive(Serialize)]
        struct Row<'a> {
            seed: u64,
            name: &'a str,
            kind: RoadKind,
            speed_kind: SpeedKind,
            features: &'a [gen_roads::Feature],
            closed: bool,
            length_m: f64,
            min_radius_m: f64,
            v_max_mps: f64,
            duration_s: f64,
            description: &'a str,
            file: Option<&'a str>,
        }
        let rows: Vec<Row> = roads
            .iter()
            .enumerate()
            .map(|(i, r)| Row {
                seed: r.seed,
                name: &r.scenario.name,
                kind: r.kind,
                speed_kind: r.speed_kind,
                features: &r.features,
                closed: r.scenario.closed,
                length_m: r.scenario.centerline_length(),
                min_radius_m: r.min_radius_m,
                v_max_mps: r.scenario.speed.nominal(),
                duration_s: r.scenario.duration_s,
                description: &r.scenario.description,
                file: files.get(i).map(String::as_str),
            })
            .collect();
        return out_json(&rows);
    }
    let mut t = String::from(
        "| seed | name | kind | speed | features | length (m) | min radius (m) | v max (m/s) |\n|---:|---|---|---|---|---:|---:|---:|\n",
    );
    for r in &roads {
        let f: Vec<&str> = r.features.iter().map(|f| f.name()).collect();
        t.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.1} | {:.2} | {:.2} |\n",
            r.seed,
            r.scenario.name,
            r.kind,
            r.speed_kind,
            f.join(", "),
            r.scenario.centerline_length(),
            r.min_radius_m,
            r.scenario.speed.nominal()
        ));
    }
    out(&t);
    if let Some(dir) = &a.out {
        eprintln!(
            "testbed: wrote {} scenario files to {}",
            files.len(),
            dir.display()
        );
    }
    Ok(())
}

fn bench_roads(a: &BenchRoadsArgs, json: bool) -> Result<(), TestbedError> {
    if a.gen.count == 0 {
        return Err(TestbedError::config("--count must be at least 1"));
    }
    let cfg = BenchConfig {
        roads: a.gen.config(),
        seed: a.gen.seed,
        count: a.gen.count,
        controllers: a.controllers.clone(),
        sim: SimConfig {
            perception: with_renderer(perception(a.perception, None), a.renderer),
            duration_s: a.duration,
            ..SimConfig::default()
        },
        progress: !json,
    };
    let summary = road_bench::bench_roads(&cfg)?;
    if let Some(dir) = &a.out {
        let p = dir.join("bench-roads.json");
        report::write_json(&p, &summary)?;
        eprintln!("testbed: wrote {}", p.display());
    }
    if json {
        out_json(&summary)
    } else {
        out(&road_bench::markdown(&summary));
        Ok(())
    }
}
