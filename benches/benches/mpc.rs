//! Lateral MPC step time over a recorded closed-loop sequence.
//!
//! For every horizon N ∈ {10, 20, 30, 50}, both formulations (condensed with
//! the exact fast path, sparse) and two scenarios — `inactive` (gentle sine
//! road, loose limits: almost every step is answered by the unconstrained
//! fast path) and `active` (tight steering-rate limit, soft lane bounds and
//! three 0.3 m sideways pushes: many steps need the interior-point solver) —
//! a closed loop (CommonRoad ST plant, f1tenth) is run once at setup and its
//! measured states are recorded; the benchmark then times `Controller::step`
//! over that sequence (one iteration = one step, cycling through the
//! recording), so the figure is an average over realistic problems rather
//! than one lucky QP. The horizon always spans 3 m (ds = 3 m / N).
//! `exact/*` replays the sine road at N = 30 with `speed_resolution = 0` and
//! `curvature_resolution = 0`, which turns off the reuse of stages, Hessian
//! and factor that the default speed and curvature grids allow.
#![allow(missing_docs, clippy::unwrap_used)]

use std::hint::black_box;
use std::time::Duration;

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, BenchmarkId, Criterion};
use mpc_core::mpc::{Discretization, Formulation, LaneBounds, LateralMpc, MpcConfig};
use mpc_core::{Controller, SolveStatus, VehicleState};
use nalgebra::SVector;
use vehicle_models::integrate::rk4_step;
use vehicle_models::models::{st, SingleTrack};
use vehicle_models::{Path, VehicleParams};

const DT: f64 = 0.02;
const STEPS: usize = 400;

fn road() -> Path {
    Path::from_fn(|t| [t, 0.5 * (t / 3.0).sin()], 0.0, 120.0, 600, false).unwrap()
}

fn config(n: usize, sparse: bool, active: bool) -> MpcConfig {
    let base = MpcConfig::default();
    MpcConfig {
        horizon: n,
        discretization: Discretization::Distance {
            ds: 3.0 / n as f64,
            v_min: 0.5,
        },
        formulation: if sparse {
            Formulation::Sparse
        } else {
            Formulation::Condensed {
                move_blocking: vec![],
            }
        },
        steer_rate_max: if active { 0.6 } else { base.steer_rate_max },
        lane_bounds: active.then_some(LaneBounds {
            half_width: 0.3,
            car_half_width: 0.155,
            slack_weight_l1: 10.0,
            slack_weight_l2: 200.0,
        }),
        time_budget_s: f64::INFINITY,
        ..base
    }
}

/// Closed loop once; returns the measured states.
fn record(cfg: &MpcConfig, path: &Path, active: bool) -> Vec<VehicleState> {
    let plant = SingleTrack::new(VehicleParams::f1tenth());
    let mut mpc = LateralMpc::new(cfg.clone()).unwrap();
    let mut x = SVector::<f64, 7>::zeros();
    x[st::SY] = if active { 0.2 } else { 0.05 };
    x[st::V] = 3.0;
    let mut out = Vec::with_capacity(STEPS);
    for k in 0..STEPS {
        if active && k > 0 && k % 100 == 0 {
            x[st::SY] += if k % 200 == 0 { -0.3 } else { 0.3 };
        }
        let vs = VehicleState::from_single_track(&x);
        out.push(vs);
        let cmd = mpc.step(&vs, path, DT).unwrap();
        let rate = ((cmd.steer - x[st::DELTA]) / DT).clamp(-3.2, 3.2);
        let u = SVector::<f64, 2>::new(rate, cmd.accel.unwrap_or(0.0));
        for _ in 0..4 {
            x = rk4_step(&plant, &x, &u, DT / 4.0);
        }
    }
    out
}

/// Times `Controller::step` over the recorded states, one step an
/// iteration, cycling through the recording.
fn replay(
    group: &mut BenchmarkGroup<'_, WallTime>,
    id: BenchmarkId,
    mpc: &mut LateralMpc,
    states: &[VehicleState],
    path: &Path,
) {
    let mut i = 0usize;
    group.bench_function(id, |b| {
        b.iter(|| {
            let s = &states[i % states.len()];
            i += 1;
            black_box(mpc.step(black_box(s), path, DT).unwrap())
        })
    });
}

fn bench_mpc_step(c: &mut Criterion) {
    let path = road();
    let mut group = c.benchmark_group("mpc_step");
    group
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for active in [false, true] {
        for n in [10usize, 20, 30, 50] {
            // Record with the condensed controller; replay the same states
            // through both formulations.
            let states = record(&config(n, false, active), &path, active);
            for sparse in [false, true] {
                let cfg = config(n, sparse, active);
                let mut mpc = LateralMpc::new(cfg).unwrap();
                // Share of steps that needed the interior-point solver.
                let mut ip = 0;
                for s in &states {
                    mpc.step(s, &path, DT).unwrap();
                    if mpc.diagnostics().status != SolveStatus::Unconstrained {
                        ip += 1;
                    }
                }
                let name = format!(
                    "{}/{}",
                    if sparse { "sparse" } else { "condensed" },
                    if active { "active" } else { "inactive" }
                );
                eprintln!(
                    "mpc_step {name} N={n}: {ip}/{} steps used the interior-point solver",
                    states.len()
                );
                mpc.reset();
                let id = BenchmarkId::new(name, n);
                replay(&mut group, id, &mut mpc, &states, &path);
            }
        }
    }
    // Straight road, 0.05 m offset: constant stages (exact stage reuse, no
    // matrix exponentials) and the fast path: the cheapest realistic step.
    let straight = Path::straight([0.0, 0.0], 0.0, 200.0).unwrap();
    for n in [10usize, 20, 30, 50] {
        let cfg = config(n, false, false);
        let states = record(&cfg, &straight, false);
        let mut mpc = LateralMpc::new(cfg).unwrap();
        let id = BenchmarkId::new("condensed/straight", n);
        replay(&mut group, id, &mut mpc, &states, &straight);
    }
    // The same sine-road replay at the exact speed and curvature:
    // every stage's matrix exponential, the Hessian and its factor are
    // rebuilt each step. Side by side with `condensed/inactive` and
    // `condensed/active` (the default speed grid, which reuses them).
    for active in [false, true] {
        let n = 30;
        let cfg = MpcConfig {
            speed_resolution: 0.0,
            curvature_resolution: 0.0,
            ..config(n, false, active)
        };
        let states = record(&cfg, &path, active);
        let mut mpc = LateralMpc::new(cfg).unwrap();
        let name = if active {
            "exact/active"
        } else {
            "exact/inactive"
        };
        let id = BenchmarkId::new(name, n);
        replay(&mut group, id, &mut mpc, &states, &path);
    }
    group.finish();
}

criterion_group!(benches, bench_mpc_step);
criterion_main!(benches);
