//! The reuse of stages, Hessian and factor, and what it costs in accuracy.
//!
//! 1. The dynamic error model is affine in the curvature (`A`, `B` do not
//!    depend on it; the affine term and the equilibrium are linear in it):
//!    the engine caches one stage per speed and duration on that property.
//!    The kinematic model is not (its `A` depends on the curvature), so its
//!    stages keep the curvature in their key.
//! 2. With `speed_resolution = r` the model speed is the nearest grid speed
//!    `v_ref (1 + r)^k`: on a straight road with nothing active the first
//!    input is exactly the augmented LQR law of the model at that grid
//!    speed (the invariant of `mpc_invariants.rs`, moved to the grid).
//! 3. While the speed stays within a grid cell, every step's `P` is the
//!    same bit for bit, so the active-set solver factors it once; at
//!    `r = 0` it factors it every step. The steering differs by far less
//!    than the model's own speed error would suggest.
#![allow(clippy::unwrap_used)]

mod lqr_law;
use lqr_law::augmented_lqr;

use mpc_core::mpc::{
    Discretization, DynamicErrorModel, KinematicErrorModel, LateralMpc, MpcConfig, PredictionModel,
    SpeedPrediction, MAX_CURVATURE_RESOLUTION, MAX_SPEED_RESOLUTION,
};
use mpc_core::{Controller, MpcError, VehicleState};
use nalgebra::SVector;
use vehicle_models::{Path, VehicleParams};

#[test]
fn the_dynamic_stage_is_affine_in_the_curvature_and_the_kinematic_one_is_not() {
    let mut dynamic = DynamicErrorModel::new(VehicleParams::f1tenth(), 0.1).unwrap();
    for (v, dt) in [(0.8, 0.05), (3.0, 0.02), (7.5, 0.1)] {
        let unit = dynamic.stage(v, 1.0, dt).unwrap();
        for kappa in [-0.9, -0.05, 0.0, 0.3, 2.0] {
            let st = dynamic.stage(v, kappa, dt).unwrap();
            assert_eq!(st.a, unit.a);
            assert_eq!(st.b, unit.b);
            let tol = 1e-12 * (1.0 + kappa.abs());
            assert!((st.w - unit.w * kappa).amax() < tol, "w at {kappa}");
            assert!(
                (st.x_ref - unit.x_ref * kappa).amax() < tol,
                "x_ref at {kappa}"
            );
            assert!((st.delta_ref - unit.delta_ref * kappa).abs() < tol);
            assert!(unit.w.amax() > 1e-6 && unit.delta_ref.abs() > 1e-3);
        }
    }
    let kinematic = KinematicErrorModel {
        wheelbase: 0.33,
        l_r: 0.17,
        tau: 0.1,
    };
    let (a0, a1) = (
        kinematic.stage(2.0, 0.0, 0.05).unwrap().a,
        kinematic.stage(2.0, 1.0, 0.05).unwrap().a,
    );
    assert!(
        (a0 - a1).amax() > 1e-3,
        "the kinematic A depends on the curvature"
    );
}

/// The nearest speed of the grid `anchor (1 + r)^k`, by search (independent
/// of the engine's formula).
fn grid_speed(v: f64, anchor: f64, r: f64) -> f64 {
    (-400..=400)
        .map(|k| anchor * (1.0 + r).powi(k))
        .min_by(|a, b| (a / v).ln().abs().total_cmp(&(b / v).ln().abs()))
        .unwrap()
}

fn config(model: PredictionModel, disc: Discretization, r: f64) -> MpcConfig {
    MpcConfig {
        model,
        discretization: disc,
        horizon: 25,
        steer_max: 1.0,
        steer_rate_max: 1e3,
        time_budget_s: f64::INFINITY,
        observer: None,
        v_ref: 2.0,
        // The horizon holds the measured speed (off the grid here).
        speed_prediction: SpeedPrediction::Measured,
        speed_resolution: r,
        ..MpcConfig::default()
    }
}

fn state(v: f64) -> VehicleState {
    VehicleState {
        x: 0.0,
        y: 0.05,
        yaw: 0.03,
        v,
        v_y: 0.0,
        yaw_rate: 0.0,
        steer: 0.02,
    }
}

#[test]
fn the_first_input_is_the_lqr_law_at_the_grid_speed() {
    let params = VehicleParams::f1tenth();
    let path = Path::straight([-10.0, 0.0], 0.0, 200.0).unwrap();
    let tau = 0.08;
    let discs = [
        Discretization::Time {
            dt: 0.05,
            min_lookahead: 0.0,
        },
        Discretization::Distance {
            ds: 0.12,
            v_min: 0.5,
        },
    ];
    let mut checked = 0;
    for r in [0.005, 0.02] {
        // Off the grid, on both sides of the anchor, several cells away.
        for v in [1.37, 1.9951, 2.013, 2.9] {
            let vq = grid_speed(v, 2.0, r);
            assert!((vq / v - 1.0).abs() <= 0.5 * r + 1e-12);
            for disc in discs {
                let dt_k = match disc {
                    Discretization::Time { dt, .. } => dt,
                    Discretization::Distance { ds, .. } => ds / vq,
                };
                let st = state(v);
                let kin = PredictionModel::Kinematic {
                    steer_time_constant: tau,
                };
                let cfg = config(kin, disc, r);
                let w = cfg.weights;
                let mut mpc = LateralMpc::new(cfg).unwrap();
                let u = mpc.step(&st, &path, 0.02).unwrap().steer;
                let m = KinematicErrorModel {
                    wheelbase: params.wheelbase(),
                    l_r: params.l_r,
                    tau,
                };
                let s = m.stage(vq, 0.0, dt_k).unwrap();
                let x = SVector::<f64, 3>::from_column_slice(mpc.initial_state());
                let q = SVector::from([w.q_ey, w.q_epsi, 0.0]);
                let u_lqr = augmented_lqr::<3, 4>(&s.a, &s.b, &q, &w, &x, st.steer);
                assert!(
                    (u - u_lqr).abs() < 1e-6,
                    "kinematic v={v} r={r}: {u} vs {u_lqr}"
                );
                let dy = PredictionModel::Dynamic {
                    steer_time_constant: tau,
                };
                let mut mpc = LateralMpc::new(config(dy, disc, r)).unwrap();
                let u = mpc.step(&st, &path, 0.02).unwrap().steer;
                let s = DynamicErrorModel::new(params, tau)
                    .unwrap()
                    .stage(vq, 0.0, dt_k)
                    .unwrap();
                let x = SVector::<f64, 5>::from_column_slice(mpc.initial_state());
                let q = SVector::from([w.q_ey, w.q_ey_dot, w.q_epsi, w.q_epsi_dot, 0.0]);
                let u_lqr = augmented_lqr::<5, 6>(&s.a, &s.b, &q, &w, &x, st.steer);
                assert!(
                    (u - u_lqr).abs() < 1e-6,
                    "dynamic v={v} r={r}: {u} vs {u_lqr}"
                );
                checked += 2;
            }
        }
    }
    assert_eq!(checked, 32);
}

/// Factorisations of `P` and the steering over 120 steps on a sine road,
/// speed wandering by ±0.1 % around `v_ref`, default model (dynamic at
/// this speed) and curvature grid.
fn wander(r: f64) -> (u64, Vec<f64>) {
    wander_with(MpcConfig {
        speed_resolution: r,
        ..MpcConfig::default()
    })
}

fn wander_with(base: MpcConfig) -> (u64, Vec<f64>) {
    let path = Path::from_fn(|t| [t, 0.6 * (t / 2.5).sin()], 0.0, 60.0, 300, false).unwrap();
    let cfg = MpcConfig {
        v_ref: 2.0,
        horizon: 30,
        ..base
    };
    let mut mpc = LateralMpc::new(cfg).unwrap();
    let mut steer = Vec::new();
    for k in 0..120 {
        let x = 0.05 * k as f64;
        let p = path.sample(x);
        let st = VehicleState {
            x: p.x,
            y: p.y + 0.02 * (0.1 * k as f64).sin(),
            yaw: p.heading,
            v: 2.0 * (1.0 + 0.001 * (0.37 * k as f64).sin()),
            v_y: 0.0,
            yaw_rate: 0.0,
            steer: steer.last().copied().unwrap_or(0.0),
        };
        steer.push(mpc.step(&st, &path, 0.025).unwrap().steer);
    }
    (mpc.dense_qp().unwrap().factorizations(), steer)
}

#[test]
fn a_steady_speed_reuses_the_factor_and_barely_moves_the_steering() {
    let (f_grid, u_grid) = wander(0.005);
    let (f_exact, u_exact) = wander(0.0);
    assert!(f_exact >= 115, "exact speed: {f_exact} factorisations");
    assert!(f_grid <= 3, "grid speed: {f_grid} factorisations");
    let (diff, peak) = steer_gap(&u_grid, &u_exact);
    assert!(peak > 0.05, "the road must ask for steering ({peak})");
    assert!(diff < 0.01 * peak, "steering moved by {diff} of {peak}");
}

/// Largest steering difference between two runs, and the peak steering.
fn steer_gap(a: &[f64], b: &[f64]) -> (f64, f64) {
    let peak = b.iter().fold(0.0f64, |m, u| m.max(u.abs()));
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    (diff, peak)
}

#[test]
fn the_kinematic_curvature_grid_barely_moves_the_steering() {
    let kin = |r: f64| MpcConfig {
        model: PredictionModel::Kinematic {
            steer_time_constant: 0.1,
        },
        speed_resolution: 0.0,
        curvature_resolution: r,
        ..MpcConfig::default()
    };
    let (_, u_grid) = wander_with(kin(0.01));
    let (_, u_coarse) = wander_with(kin(0.1));
    let (_, u_exact) = wander_with(kin(0.0));
    let (diff, peak) = steer_gap(&u_grid, &u_exact);
    assert!(peak > 0.05, "the road must ask for steering ({peak})");
    assert!(
        diff < 0.01 * peak,
        "grid 0.01: steering moved by {diff} of {peak}"
    );
    // The test sees the grid: the coarsest one moves it more.
    let (diff_coarse, _) = steer_gap(&u_coarse, &u_exact);
    assert!(diff_coarse > diff, "{diff_coarse} vs {diff}");
}

#[test]
fn a_curvature_resolution_out_of_range_is_a_config_error() {
    for r in [-1e-3, MAX_CURVATURE_RESOLUTION * 1.01, f64::NAN] {
        let cfg = MpcConfig {
            curvature_resolution: r,
            ..MpcConfig::default()
        };
        let err = LateralMpc::new(cfg).unwrap_err();
        assert!(
            matches!(&err, MpcError::InvalidConfig(m) if m.contains("curvature_resolution")),
            "{r}: {err}"
        );
    }
}

#[test]
fn a_speed_resolution_out_of_range_is_a_config_error() {
    for r in [-1e-3, MAX_SPEED_RESOLUTION * 1.01, f64::NAN, f64::INFINITY] {
        let cfg = MpcConfig {
            speed_resolution: r,
            ..MpcConfig::default()
        };
        let err = LateralMpc::new(cfg).unwrap_err();
        assert!(
            matches!(&err, MpcError::InvalidConfig(m) if m.contains("speed_resolution")),
            "{r}: {err}"
        );
    }
}
