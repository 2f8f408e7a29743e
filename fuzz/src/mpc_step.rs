//! The MPC step (`mpc_core::mpc::LateralMpc`): random configurations (valid
//! and not), vehicle states and reference paths.
//!
//! Building a controller costs a QP set-up, so most cases step one of a
//! pool of [`POOL`] controllers built from random valid configurations
//! (their state carries over between cases, as in a real run), and one case
//! in eight builds a fresh random configuration and steps it once.

use std::cell::RefCell;

use mpc_core::mpc::{
    Discretization, Formulation, LaneBounds, LateralMpc, MpcConfig, MpcWeights, ObserverConfig,
    PredictionModel, SpeedPrediction, MAX_HORIZON,
};
use mpc_core::{Controller, VehicleState};
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{RngAlgorithm, TestRng, TestRunner};
use vehicle_models::{Path, VehicleParams};

use crate::gen::{float, float_in};
use crate::{check, run_target, Outcome, Report};

/// Controllers in the pool.
pub const POOL: usize = 48;

/// A reference path.
#[derive(Debug, Clone)]
pub enum PathSpec {
    /// Spline through waypoints (any, possibly degenerate).
    Waypoints(Vec<[f64; 2]>, bool),
    /// Straight from `start` with `heading`, `length`.
    Straight([f64; 2], f64, f64),
    /// Circle: centre, radius, start angle, counter-clockwise.
    Circle([f64; 2], f64, f64, bool),
}

/// Which controller a case steps.
#[derive(Debug, Clone)]
pub enum Which {
    /// Pool member (index modulo [`POOL`]).
    Pool(usize),
    /// A fresh configuration, built and stepped once.
    Fresh(Box<MpcConfig>),
}

/// One input of the target.
#[derive(Debug, Clone)]
pub struct Input {
    which: Which,
    state: VehicleState,
    path: PathSpec,
    dt: f64,
}

fn config() -> impl Strategy<Value = MpcConfig> {
    let model = prop_oneof![
        float_in(0.01, 0.5).prop_map(|t| PredictionModel::Dynamic {
            steer_time_constant: t
        }),
        float_in(0.01, 0.5).prop_map(|t| PredictionModel::Kinematic {
            steer_time_constant: t
        }),
        (float_in(0.01, 0.5), float_in(0.01, 2.0)).prop_map(|(t, r)| PredictionModel::Auto {
            steer_time_constant: t,
            slip_ratio: r
        }),
    ];
    let observer = proptest::option::weighted(
        0.7,
        float_in(0.01, 5.0).prop_map(|t| ObserverConfig { time_constant: t }),
    );
    let speed_prediction = prop_oneof![
        Just(SpeedPrediction::Tracker),
        Just(SpeedPrediction::Measured)
    ];
    let disc = prop_oneof![
        (float_in(0.01, 0.3), float_in(0.0, 5.0)).prop_map(|(dt, m)| Discretization::Time {
            dt,
            min_lookahead: m
        }),
        (float_in(0.02, 1.0), float_in(0.1, 2.0))
            .prop_map(|(ds, v)| Discretization::Distance { ds, v_min: v }),
    ];
    let horizon = prop_oneof![8 => 1usize..40, 1 => 0usize..2, 1 => Just(MAX_HORIZON + 1)];
    let weights = [
        float_in(0.0, 10.0),
        float_in(0.0, 10.0),
        float_in(0.0, 1.0),
        float_in(0.0, 1.0),
        float_in(0.01, 2.0),
        float_in(0.0, 5.0),
    ]
    .prop_map(|w| MpcWeights {
        q_ey: w[0],
        q_epsi: w[1],
        q_ey_dot: w[2],
        q_epsi_dot: w[3],
        r_delta_ff: w[4],
        r_ddelta: w[5],
    });
    let lane = proptest::option::weighted(
        0.3,
        (
            float_in(0.2, 2.0),
            float_in(0.0, 0.5),
            float_in(0.0, 100.0),
            float_in(0.1, 1e4),
        )
            .prop_map(|(h, c, l1, l2)| LaneBounds {
                half_width: h,
                car_half_width: c,
                slack_weight_l1: l1,
                slack_weight_l2: l2,
            }),
    );
    (
        (model, disc, horizon, any::<bool>(), vec(1usize..8, 0..6)),
        (weights, float_in(0.05, 0.6), float_in(0.1, 5.0), lane),
        (
            0usize..70,
            float_in(0.0, 0.2),
            float_in(1e-4, 0.02),
            0u32..60,
            any::<bool>(),
        ),
        (
            any::<bool>(),
            float_in(0.0, 10.0),
            float_in(0.05, 1.0),
            observer,
            speed_prediction,
            // Mostly in range, sometimes out of it (a config error).
            float_in(-0.01, 0.06),
            float_in(-0.01, 0.12),
        ),
    )
        .prop_map(|(a, b, c, d)| {
            let (model, discretization, horizon, sparse, blocks) = a;
            let formulation = if sparse {
                Formulation::Sparse
            } else {
                // Blocks that sum to the horizon when possible, else as drawn.
                let sum: usize = blocks.iter().sum();
                let mb = if !blocks.is_empty() && sum < horizon {
                    let mut b = blocks;
                    b.push(horizon - sum);
                    b
                } else if sum == horizon {
                    blocks
                } else {
                    Vec::new()
                };
                Formulation::Condensed { move_blocking: mb }
            };
            MpcConfig {
                model,
                discretization,
                horizon,
                formulation,
                weights: b.0,
                steer_max: b.1,
                steer_rate_max: b.2,
                lane_bounds: b.3,
                delay_steps: c.0,
                delay_s: c.1,
                time_budget_s: c.2,
                max_iter: c.3,
                fast_path: c.4,
                params: if d.0 {
                    VehicleParams::f1tenth()
                } else {
                    VehicleParams::ford_escort()
                },
                v_ref: d.1,
                v_min_model: d.2,
                observer: d.3,
                speed_prediction: d.4,
                speed_resolution: d.5,
                curvature_resolution: d.6,
                ..MpcConfig::default()
            }
        })
}

fn state() -> impl Strategy<Value = VehicleState> {
    (
        [
            float_in(-20.0, 40.0),
            float_in(-5.0, 5.0),
            float_in(-4.0, 4.0),
            float_in(-2.0, 30.0),
        ],
        [
            float_in(-2.0, 2.0),
            float_in(-3.0, 3.0),
            float_in(-0.6, 0.6),
        ],
    )
        .prop_map(|(a, b)| VehicleState {
            x: a[0],
            y: a[1],
            yaw: a[2],
            v: a[3],
            v_y: b[0],
            yaw_rate: b[1],
            steer: b[2],
        })
}

fn path() -> impl Strategy<Value = PathSpec> {
    prop_oneof![
        3 => (vec((0.3f64..6.0, -1.5f64..1.5), 1..12)).prop_map(|steps| {
            let mut x = -2.0;
            let mut pts = vec![[x, 0.0]];
            for (dx, dy) in steps {
                x += dx;
                pts.push([x, dy]);
            }
            PathSpec::Waypoints(pts, false)
        }),
        1 => (vec([float(20.0), float(20.0)], 0..8), any::<bool>())
            .prop_map(|(p, c)| PathSpec::Waypoints(p, c)),
        1 => ([float_in(-5.0, 5.0), float_in(-5.0, 5.0)], float_in(-4.0, 4.0), float_in(0.1, 100.0))
            .prop_map(|(s, h, l)| PathSpec::Straight(s, h, l)),
        1 => ([float_in(-5.0, 5.0), float_in(-5.0, 5.0)], float_in(0.3, 50.0), float_in(-4.0, 4.0), any::<bool>())
            .prop_map(|(c, r, a, ccw)| PathSpec::Circle(c, r, a, ccw)),
    ]
}

/// The strategy of the target's inputs.
pub fn input() -> impl Strategy<Value = Input> {
    let which = prop_oneof![
        7 => (0..POOL).prop_map(Which::Pool),
        1 => config().prop_map(|c| Which::Fresh(Box::new(c))),
    ];
    (which, state(), path(), float_in(0.005, 0.2)).prop_map(|(which, state, path, dt)| Input {
        which,
        state,
        path,
        dt,
    })
}

fn build_path(p: &PathSpec) -> Option<Path> {
    match p {
        PathSpec::Waypoints(w, c) => Path::from_waypoints(w, *c).ok(),
        PathSpec::Straight(s, h, l) => Path::straight(*s, *h, *l).ok(),
        PathSpec::Circle(c, r, a, ccw) => Path::circle(*c, *r, *a, *ccw).ok(),
    }
}

/// The pool: controllers of random valid configurations (fixed seed).
fn pool() -> Vec<(MpcConfig, LateralMpc)> {
    let mut runner = TestRunner::new_with_rng(
        proptest::test_runner::Config::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    );
    let strategy = config();
    let mut out = Vec::with_capacity(POOL);
    let mut tries = 0;
    while out.len() < POOL && tries < 100 * POOL {
        tries += 1;
        let Ok(tree) = strategy.new_tree(&mut runner) else {
            continue;
        };
        let cfg = tree.current();
        if let Ok(m) = LateralMpc::new(cfg.clone()) {
            out.push((cfg, m));
        }
    }
    out
}

thread_local! {
    static POOL_CELL: RefCell<Vec<(MpcConfig, LateralMpc)>> = RefCell::new(pool());
}

fn step(cfg: &MpcConfig, mpc: &mut LateralMpc, input: &Input, path: &Path) -> Result<(), String> {
    if let Ok(cmd) = mpc.step(&input.state, path, input.dt) {
        let limit = cfg.steer_max * (1.0 + 1e-9);
        check(cmd.steer.is_finite() && cmd.steer.abs() <= limit, || {
            format!(
                "steer {} beyond ±{} for {input:?}",
                cmd.steer, cfg.steer_max
            )
        })?;
    }
    Ok(())
}

fn case(input: Input) -> Result<Outcome, String> {
    let Some(path) = build_path(&input.path) else {
        return Ok(Outcome::Rejected);
    };
    match &input.which {
        Which::Pool(i) => POOL_CELL.with(|p| {
            let mut p = p.borrow_mut();
            let n = p.len();
            if n == 0 {
                return Err("empty controller pool".to_string());
            }
            let (cfg, mpc) = &mut p[*i % n];
            step(cfg, mpc, &input, &path)?;
            Ok(Outcome::Accepted)
        }),
        Which::Fresh(cfg) => match LateralMpc::new((**cfg).clone()) {
            Ok(mut m) => {
                step(cfg, &mut m, &input, &path)?;
                Ok(Outcome::Accepted)
            }
            Err(_) => Ok(Outcome::Rejected),
        },
    }
}

/// Runs the target.
pub fn run(cases: u32, seed: u64) -> Report {
    run_target("mpc", input(), cases, seed, case)
}
