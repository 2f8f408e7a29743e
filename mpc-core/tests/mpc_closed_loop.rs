//! Closed loop: the lateral MPC drives the CommonRoad single-track (ST)
//! plant of `vehicle-models` (f1tenth preset) through a steering actuator
//! with rate limit, on a straight road from a 0.1 m offset and on a
//! constant-radius curve. Checks convergence, boundedness and that the
//! commanded steering never violates its angle and rate limits.
#![allow(clippy::unwrap_used)]

mod common;

use mpc_core::mpc::{Discretization, Formulation, LateralMpc, MpcConfig, PredictionModel};
use mpc_core::{Controller, SolveStatus, VehicleState};
use nalgebra::SVector;
use vehicle_models::actuators::{SteeringActuator, SteeringConfig};
use vehicle_models::integrate::rk4_step;
use vehicle_models::models::st;
use vehicle_models::models::SingleTrack;
use vehicle_models::{Path, VehicleParams};

struct Trace {
    e_y: Vec<f64>,
    e_psi: Vec<f64>,
    steer_cmd: Vec<f64>,
    speed: Vec<f64>,
    statuses: Vec<SolveStatus>,
}

/// ST plant + actuator driven by `ctrl` for `steps` control periods of `dt`.
fn simulate(
    ctrl: &mut dyn Controller,
    path: &Path,
    start: [f64; 3],
    v0: f64,
    dt: f64,
    steps: usize,
) -> Trace {
    let params = VehicleParams::f1tenth();
    let plant = SingleTrack::new(params);
    let mut act = SteeringActuator::new(SteeringConfig {
        time_constant: 0.05,
        ..SteeringConfig::from_params(&params)
    })
    .unwrap();
    let mut x = SVector::<f64, 7>::zeros();
    x[st::SX] = start[0];
    x[st::SY] = start[1];
    x[st::PSI] = start[2];
    x[st::V] = v0;
    let mut tr = Trace {
        e_y: vec![],
        e_psi: vec![],
        steer_cmd: vec![],
        speed: vec![],
        statuses: vec![],
    };
    let sub = 4;
    let h = dt / sub as f64;
    for _ in 0..steps {
        let vs = VehicleState::from_single_track(&x);
        let cmd = ctrl.step(&vs, path, dt).unwrap();
        let d = ctrl.diagnostics();
        tr.e_y.push(d.e_y);
        tr.e_psi.push(d.e_psi);
        tr.steer_cmd.push(cmd.steer);
        tr.speed.push(x[st::V]);
        tr.statuses.push(d.status);
        let accel = cmd.accel.unwrap_or(0.0);
        for _ in 0..sub {
            let v_delta = act.rate_for_st(x[st::DELTA], cmd.steer, h);
            act.step(cmd.steer, h);
            let u = SVector::<f64, 2>::new(v_delta, accel);
            x = rk4_step(&plant, &x, &u, h);
        }
        assert!(x.iter().all(|v| v.is_finite()), "plant state diverged");
    }
    tr
}

fn check_limits(tr: &Trace, cfg: &MpcConfig, dt: f64, first: f64) {
    let mut prev = first;
    for &u in &tr.steer_cmd {
        assert!(u.abs() <= cfg.steer_max + 1e-12, "steer {u} beyond limit");
        assert!(
            (u - prev).abs() <= cfg.steer_rate_max * dt + 1e-12,
            "rate {} beyond {}",
            (u - prev) / dt,
            cfg.steer_rate_max
        );
        prev = u;
    }
}

fn configs() -> Vec<(&'static str, MpcConfig)> {
    // No wall-clock budget in tests: the outcome must not depend on timing.
    let base = MpcConfig {
        time_budget_s: f64::INFINITY,
        ..MpcConfig::default()
    };
    vec![
        ("kinematic/distance/condensed", base.clone()),
        (
            "kinematic/time/sparse",
            MpcConfig {
                discretization: Discretization::Time {
                    dt: 0.05,
                    min_lookahead: 1.0,
                },
                formulation: Formulation::Sparse,
                ..base.clone()
            },
        ),
        (
            "dynamic/distance/condensed",
            MpcConfig {
                model: PredictionModel::Dynamic {
                    steer_time_constant: 0.1,
                },
                ..base.clone()
            },
        ),
        (
            "kinematic/distance/blocked",
            MpcConfig {
                formulation: Formulation::Condensed {
                    move_blocking: vec![1, 1, 2, 4, 4, 8],
                },
                ..base.clone()
            },
        ),
    ]
}

#[test]
fn straight_road_offset_converges() {
    let path = Path::straight([0.0, 0.0], 0.0, 200.0).unwrap();
    let dt = 0.02;
    for (name, cfg) in configs() {
        let mut mpc = LateralMpc::new(cfg.clone()).unwrap();
        let tr = simulate(&mut mpc, &path, [0.0, 0.1, 0.0], 3.0, dt, 400);
        check_limits(&tr, &cfg, dt, 0.0);
        let max_abs = tr.e_y.iter().fold(0.0f64, |a, e| a.max(e.abs()));
        assert!(max_abs < 0.15, "{name}: |e_y| reached {max_abs}");
        let tail = &tr.e_y[300..];
        let tail_max = tail.iter().fold(0.0f64, |a, e| a.max(e.abs()));
        assert!(tail_max < 0.005, "{name}: e_y tail {tail_max}");
        let psi_tail = tr.e_psi[300..].iter().fold(0.0f64, |a, e| a.max(e.abs()));
        assert!(psi_tail < 0.01, "{name}: e_psi tail {psi_tail}");
        // Speed tracked to v_ref on a straight road.
        let v_end = *tr.speed.last().unwrap();
        assert!((v_end - cfg.v_ref).abs() < 0.1, "{name}: v_end {v_end}");
    }
}

#[test]
fn constant_radius_curve_tracks() {
    let radius = 5.0;
    // Counter-clockwise circle centred at (0, R): starts at the origin heading +x.
    let path = Path::circle([0.0, radius], radius, -std::f64::consts::FRAC_PI_2, true).unwrap();
    let dt = 0.02;
    for (name, cfg) in configs() {
        let mut mpc = LateralMpc::new(cfg.clone()).unwrap();
        let tr = simulate(&mut mpc, &path, [0.0, 0.0, 0.0], 3.0, dt, 600);
        check_limits(&tr, &cfg, dt, 0.0);
        let max_abs = tr.e_y.iter().fold(0.0f64, |a, e| a.max(e.abs()));
        assert!(max_abs < 0.1, "{name}: |e_y| reached {max_abs}");
        let tail = tr.e_y[400..].iter().fold(0.0f64, |a, e| a.max(e.abs()));
        assert!(tail < 0.03, "{name}: e_y tail {tail}");
        // Steady steering close to the kinematic + understeer feedforward.
        let st_end = *tr.steer_cmd.last().unwrap();
        assert!(
            st_end > 0.0 && st_end < cfg.steer_max,
            "{name}: steer {st_end}"
        );
    }
}

#[test]
fn tight_rate_limit_is_never_exceeded() {
    let path = Path::straight([0.0, 0.0], 0.0, 200.0).unwrap();
    let dt = 0.02;
    let cfg = MpcConfig {
        steer_rate_max: 0.5,
        time_budget_s: f64::INFINITY,
        ..MpcConfig::default()
    };
    let mut mpc = LateralMpc::new(cfg.clone()).unwrap();
    let tr = simulate(&mut mpc, &path, [0.0, 0.3, 0.0], 3.0, dt, 400);
    check_limits(&tr, &cfg, dt, 0.0);
    // The rate limit was actually binding (constrained solves happened).
    assert!(tr.statuses.contains(&SolveStatus::Solved));
    let tail = tr.e_y[350..].iter().fold(0.0f64, |a, e| a.max(e.abs()));
    assert!(tail < 0.02, "e_y tail {tail}");
}

/// The shared closed-loop harness (`tests/common`): ST plant at 180 Hz,
/// controller at camera rate (30 Hz), rate- and angle-limited actuator.
#[test]
fn shared_harness_camera_rate_straight_and_curve() {
    let sim = common::SimConfig::default();
    let dt = sim.control_dt();
    for (name, cfg) in configs() {
        for sc in [common::straight_offset(0.1, 3.0), common::circle(4.0, 3.0)] {
            let mut mpc = LateralMpc::new(MpcConfig {
                v_ref: sc.v_ref,
                ..cfg.clone()
            })
            .unwrap();
            let r = common::run(&mut mpc, &sc, &sim).unwrap();
            let tag = format!("{name} / {}", sc.name);
            // Converges and stays bounded.
            assert!(r.max_abs_e_y < 0.15, "{tag}: max |e_y| {}", r.max_abs_e_y);
            let tail = r.tail_max_abs_e_y(0.25);
            assert!(tail < 0.02, "{tag}: tail |e_y| {tail}");
            // Commanded and actual steering within limits.
            assert!(r.max_abs_steer <= cfg.steer_max + 1e-9, "{tag}");
            let mut prev = 0.0;
            for &u in &r.steer_cmd {
                assert!(u.abs() <= cfg.steer_max + 1e-12, "{tag}: {u}");
                assert!(
                    (u - prev).abs() <= cfg.steer_rate_max * dt + 1e-12,
                    "{tag}: rate"
                );
                prev = u;
            }
            assert!(r
                .status
                .iter()
                .all(|s| matches!(s, SolveStatus::Unconstrained | SolveStatus::Solved)));
        }
    }
}

/// With the Riccati terminal cost even a very short horizon (3 stages,
/// 0.45 m) stabilises the loop.
#[test]
fn short_horizon_is_stable_with_terminal_cost() {
    let sim = common::SimConfig::default();
    for model in [
        PredictionModel::Kinematic {
            steer_time_constant: 0.1,
        },
        PredictionModel::Dynamic {
            steer_time_constant: 0.1,
        },
    ] {
        let cfg = MpcConfig {
            horizon: 3,
            model,
            time_budget_s: f64::INFINITY,
            ..MpcConfig::default()
        };
        for sc in [common::straight_offset(0.1, 3.0), common::circle(4.0, 3.0)] {
            let mut mpc = LateralMpc::new(cfg.clone()).unwrap();
            let r = common::run(&mut mpc, &sc, &sim).unwrap();
            assert!(
                r.max_abs_e_y < 0.15,
                "{model:?} {}: {}",
                sc.name,
                r.max_abs_e_y
            );
            let tail = r.tail_max_abs_e_y(0.25);
            // Measured: kinematic circle 0.009 m; with P_f = Q instead of the
            // Riccati cost-to-go the same loop settles at 0.024 m.
            assert!(tail < 0.015, "{model:?} {}: tail {tail}", sc.name);
        }
    }
}
