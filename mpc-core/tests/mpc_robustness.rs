//! Bad inputs, configuration errors, solver budget fallbacks, short paths,
//! input delay compensation and soft lane bounds of the lateral MPC.
#![allow(clippy::unwrap_used)]

use mpc_core::mpc::{
    Discretization, Formulation, LaneBounds, LateralMpc, MpcConfig, MpcWeights, PredictionModel,
};
use mpc_core::{Controller, MpcError, SolveStatus, VehicleState};
use nalgebra::SVector;
use vehicle_models::actuators::{SteeringActuator, SteeringConfig};
use vehicle_models::integrate::rk4_step;
use vehicle_models::models::{st, SingleTrack};
use vehicle_models::{Path, VehicleParams};

fn state(x: f64, y: f64, yaw: f64, v: f64) -> VehicleState {
    VehicleState {
        x,
        y,
        yaw,
        v,
        ..Default::default()
    }
}

#[test]
fn configuration_errors_are_reported() {
    let bad = [
        MpcConfig {
            horizon: 0,
            ..MpcConfig::default()
        },
        MpcConfig {
            weights: MpcWeights {
                q_ey: -1.0,
                ..MpcWeights::default()
            },
            ..MpcConfig::default()
        },
        MpcConfig {
            weights: MpcWeights {
                r_delta_ff: 0.0,
                ..MpcWeights::default()
            },
            ..MpcConfig::default()
        },
        MpcConfig {
            steer_max: 0.0,
            ..MpcConfig::default()
        },
        MpcConfig {
            steer_max: -0.3,
            ..MpcConfig::default()
        },
        MpcConfig {
            steer_rate_max: f64::NAN,
            ..MpcConfig::default()
        },
        MpcConfig {
            model: PredictionModel::Kinematic {
                steer_time_constant: 0.0,
            },
            ..MpcConfig::default()
        },
        MpcConfig {
            discretization: Discretization::Distance {
                ds: 0.0,
                v_min: 0.5,
            },
            ..MpcConfig::default()
        },
        MpcConfig {
            discretization: Discretization::Time {
                dt: -0.1,
                min_lookahead: 1.0,
            },
            ..MpcConfig::default()
        },
        MpcConfig {
            formulation: Formulation::Condensed {
                move_blocking: vec![5, 5],
            },
            ..MpcConfig::default()
        },
        MpcConfig {
            lane_bounds: Some(LaneBounds {
                half_width: 0.1,
                car_half_width: 0.2,
                slack_weight_l1: 1.0,
                slack_weight_l2: 10.0,
            }),
            ..MpcConfig::default()
        },
        MpcConfig {
            delay_steps: 1000,
            ..MpcConfig::default()
        },
        MpcConfig {
            max_iter: 0,
            ..MpcConfig::default()
        },
    ];
    for (i, c) in bad.into_iter().enumerate() {
        match LateralMpc::new(c) {
            Err(MpcError::InvalidConfig(_)) => {}
            other => panic!("case {i}: expected InvalidConfig, got {other:?}"),
        }
    }
    assert!(MpcConfig::default().validate().is_ok());
}

#[test]
fn bad_inputs_error_without_panic() {
    let path = Path::straight([0.0, 0.0], 0.0, 50.0).unwrap();
    for formulation in [
        Formulation::Sparse,
        Formulation::Condensed {
            move_blocking: vec![],
        },
    ] {
        let mut mpc = LateralMpc::new(MpcConfig {
            formulation,
            time_budget_s: f64::INFINITY,
            ..MpcConfig::default()
        })
        .unwrap();
        let mut s = state(0.0, 0.1, 0.0, 3.0);
        s.y = f64::NAN;
        assert!(matches!(
            mpc.step(&s, &path, 0.02),
            Err(MpcError::NonFinite(_))
        ));
        let s = state(0.0, 0.1, 0.0, f64::INFINITY);
        assert!(mpc.step(&s, &path, 0.02).is_err());
        let s = state(0.0, 0.1, 0.0, 3.0);
        for dt in [0.0, -0.01, f64::NAN] {
            assert!(matches!(
                mpc.step(&s, &path, dt),
                Err(MpcError::InvalidTimeStep(_))
            ));
        }
        // Still usable after the errors.
        let cmd = mpc.step(&s, &path, 0.02).unwrap();
        assert!(cmd.steer.is_finite() && cmd.steer < 0.0);
        // Standing still is fine (model speed floored).
        let cmd = mpc.step(&state(0.0, 0.1, 0.0, 0.0), &path, 0.02).unwrap();
        assert!(cmd.steer.is_finite());
    }
    // An empty path cannot even be built.
    assert!(Path::from_waypoints(&[], false).is_err());
}

#[test]
fn path_shorter_than_horizon_extends_last_curvature() {
    // 1.2 m arc of radius 2 m (horizon is 20 × 0.15 = 3 m).
    let r = 2.0;
    let pts: Vec<[f64; 2]> = (0..=12)
        .map(|i| {
            let th = 0.1 * i as f64 / r;
            [r * th.sin(), r * (1.0 - th.cos())]
        })
        .collect();
    let path = Path::from_waypoints(&pts, false).unwrap();
    assert!(path.length() < 1.5);
    for model in [
        PredictionModel::Dynamic {
            steer_time_constant: 0.1,
        },
        PredictionModel::Kinematic {
            steer_time_constant: 0.1,
        },
    ] {
        let mut mpc = LateralMpc::new(MpcConfig {
            model,
            time_budget_s: f64::INFINITY,
            ..MpcConfig::default()
        })
        .unwrap();
        let cmd = mpc.step(&state(0.0, 0.0, 0.0, 2.0), &path, 0.02).unwrap();
        assert!(cmd.steer.is_finite() && cmd.steer > 0.0);
        let (_, kappa) = mpc.stage_profile();
        let k_end = path.sample(path.length()).curvature;
        // Beyond the end the curvature is the end curvature (about 1/r).
        assert!((kappa[19] - k_end).abs() < 1e-12);
        assert!((k_end - 1.0 / r).abs() < 0.1, "end curvature {k_end}");
        let d = mpc.diagnostics();
        assert_eq!(d.predicted_e_y.len(), 20);
        assert!(d.predicted_e_y.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn solver_budget_gives_clamped_fallback() {
    let path = Path::straight([0.0, 0.0], 0.0, 50.0).unwrap();
    // Large offset and a tight rate limit: the constrained solve is needed.
    for (cfg, expect) in [
        (
            MpcConfig {
                max_iter: 1,
                steer_rate_max: 0.5,
                fast_path: false,
                ..MpcConfig::default()
            },
            SolveStatus::FallbackBudget,
        ),
        (
            MpcConfig {
                time_budget_s: 1e-12,
                steer_rate_max: 0.5,
                ..MpcConfig::default()
            },
            SolveStatus::FallbackBudget,
        ),
        (
            MpcConfig {
                time_budget_s: 1e-12,
                steer_rate_max: 0.5,
                formulation: Formulation::Sparse,
                ..MpcConfig::default()
            },
            SolveStatus::FallbackBudget,
        ),
    ] {
        let rate = cfg.steer_rate_max;
        let smax = cfg.steer_max;
        let mut mpc = LateralMpc::new(cfg).unwrap();
        let mut prev = 0.0;
        for k in 0..5 {
            let s = state(0.1 * k as f64, 0.4, 0.0, 3.0);
            let cmd = mpc.step(&s, &path, 0.02).unwrap();
            assert_eq!(mpc.diagnostics().status, expect);
            assert!(cmd.steer.is_finite());
            assert!(cmd.steer.abs() <= smax);
            assert!((cmd.steer - prev).abs() <= rate * 0.02 + 1e-12);
            prev = cmd.steer;
        }
    }
    // Without a time budget the same problem is solved.
    let mut mpc = LateralMpc::new(MpcConfig {
        steer_rate_max: 0.5,
        time_budget_s: f64::INFINITY,
        ..MpcConfig::default()
    })
    .unwrap();
    mpc.step(&state(0.0, 0.4, 0.0, 3.0), &path, 0.02).unwrap();
    assert_eq!(mpc.diagnostics().status, SolveStatus::Solved);
}

/// ST plant with an actuator that has `delay` steps of pure delay.
fn run_delay(comp: usize, delay: usize, steps: usize) -> Vec<f64> {
    let params = VehicleParams::f1tenth();
    let plant = SingleTrack::new(params);
    let dt = 0.02;
    // Servo lag equal to the prediction model's (0.1 s), plus pure delay.
    let mut act = SteeringActuator::new(SteeringConfig {
        delay_steps: delay,
        time_constant: 0.1,
        ..SteeringConfig::from_params(&params)
    })
    .unwrap();
    let mut mpc = LateralMpc::new(MpcConfig {
        delay_steps: comp,
        time_budget_s: f64::INFINITY,
        ..MpcConfig::default()
    })
    .unwrap();
    let path = Path::straight([0.0, 0.0], 0.0, 200.0).unwrap();
    let mut x = SVector::<f64, 7>::zeros();
    x[st::SY] = 0.2;
    x[st::V] = 3.0;
    let mut ey = vec![];
    for _ in 0..steps {
        let vs = VehicleState::from_single_track(&x);
        let cmd = mpc.step(&vs, &path, dt).unwrap();
        ey.push(mpc.diagnostics().e_y);
        let before = act.angle();
        let after = act.step(cmd.steer, dt);
        let u = SVector::<f64, 2>::new((after - before) / dt, cmd.accel.unwrap());
        for _ in 0..4 {
            x = rk4_step(&plant, &x, &u, dt / 4.0);
        }
        assert!(x.iter().all(|v| v.is_finite()));
    }
    ey
}

#[test]
fn delay_compensation_improves_delayed_loop() {
    // 0.2 s of pure steering delay: uncompensated the loop loses the path,
    // compensated (commands in flight propagated) it converges cleanly.
    let delay = 10;
    let with = run_delay(delay, delay, 400);
    let without = run_delay(0, delay, 400);
    let overshoot = |e: &[f64]| e.iter().fold(0.0f64, |a, v| a.max(-v));
    let tail = |e: &[f64]| e[300..].iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let iae = |e: &[f64]| e.iter().map(|v| v.abs()).sum::<f64>() * 0.02;
    assert!(tail(&with) < 0.005, "compensated tail {}", tail(&with));
    assert!(
        overshoot(&with) < 0.02,
        "compensated overshoot {}",
        overshoot(&with)
    );
    assert!(
        iae(&with) < 0.5 * iae(&without),
        "IAE with {} without {}",
        iae(&with),
        iae(&without)
    );
}

#[test]
fn soft_lane_bounds_bring_car_back_where_hard_bounds_are_infeasible() {
    let path = Path::straight([0.0, 0.0], 0.0, 200.0).unwrap();
    let lane = LaneBounds {
        half_width: 0.275,
        car_half_width: 0.155,
        slack_weight_l1: 10.0,
        slack_weight_l2: 200.0,
    };
    let margin = lane.margin();
    for formulation in [
        Formulation::Sparse,
        Formulation::Condensed {
            move_blocking: vec![],
        },
    ] {
        let cfg = MpcConfig {
            lane_bounds: Some(lane),
            formulation,
            time_budget_s: f64::INFINITY,
            weights: MpcWeights {
                q_ey: 0.05,
                ..MpcWeights::default()
            },
            ..MpcConfig::default()
        };
        let mut with = LateralMpc::new(cfg.clone()).unwrap();
        let mut without = LateralMpc::new(MpcConfig {
            lane_bounds: None,
            ..cfg
        })
        .unwrap();
        // Start 0.25 m left with a heading error towards the outside: the
        // next predicted e_y already exceeds the 0.12 m margin, so hard
        // bounds are infeasible; the soft ones must still give a solution
        // that pulls the prediction back inside the lane faster.
        let s = state(0.0, 0.25, 0.1, 3.0);
        let cw = with.step(&s, &path, 0.02).unwrap();
        let st_with = with.diagnostics().status;
        assert!(
            matches!(st_with, SolveStatus::Solved | SolveStatus::SolvedInaccurate),
            "{st_with:?}"
        );
        let pe = with.diagnostics().predicted_e_y.clone();
        assert!(pe[0] > margin, "first predicted e_y {} inside", pe[0]);
        let cwo = without.step(&s, &path, 0.02).unwrap();
        let pe_wo = without.diagnostics().predicted_e_y.clone();
        // More aggressive correction with lane bounds, prediction back
        // inside. The first move may sit at the rate bound in both (then
        // they are equal up to round-off): compare the next planned one too.
        assert!(cw.steer <= cwo.steer + 1e-12);
        assert!(with.plan()[1] < without.plan()[1]);
        let k_in_with = pe.iter().position(|e| e.abs() <= margin + 1e-3);
        let k_in_wo = pe_wo.iter().position(|e| e.abs() <= margin + 1e-3);
        assert!(k_in_with.is_some(), "{pe:?}");
        assert!(k_in_with.unwrap() <= k_in_wo.unwrap_or(usize::MAX));
    }
}

#[test]
fn both_discretizations_converge_across_speeds() {
    let path = Path::straight([0.0, 0.0], 0.0, 400.0).unwrap();
    let time = Discretization::Time {
        dt: 0.05,
        min_lookahead: 0.5,
    };
    for (disc, v) in [
        (None, 1.0),
        (None, 3.0),
        (None, 6.0),
        (Some(time), 1.0),
        (Some(time), 3.0),
        (Some(time), 6.0),
    ] {
        let e = {
            let params = VehicleParams::f1tenth();
            let plant = SingleTrack::new(params);
            let base = MpcConfig::default();
            let mut mpc = LateralMpc::new(MpcConfig {
                v_ref: v,
                time_budget_s: f64::INFINITY,
                discretization: disc.unwrap_or(base.discretization),
                ..base
            })
            .unwrap();
            let mut x = SVector::<f64, 7>::zeros();
            x[st::SY] = 0.1;
            x[st::V] = v;
            let mut out = vec![];
            let dt = 0.02;
            for _ in 0..500 {
                let vs = VehicleState::from_single_track(&x);
                let cmd = mpc.step(&vs, &path, dt).unwrap();
                out.push(mpc.diagnostics().e_y);
                let rate = ((cmd.steer - x[st::DELTA]) / dt).clamp(-3.2, 3.2);
                let u = SVector::<f64, 2>::new(rate, cmd.accel.unwrap());
                for _ in 0..4 {
                    x = rk4_step(&plant, &x, &u, dt / 4.0);
                }
            }
            out
        };
        let tail = e[400..].iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let peak = e.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        assert!(tail < 0.01, "{disc:?} v = {v}: tail {tail}");
        assert!(peak < 0.15, "{disc:?} v = {v}: peak {peak}");
    }
}

#[test]
fn delay_in_seconds_equals_delay_in_steps() {
    let path = Path::straight([0.0, 0.0], 0.0, 100.0).unwrap();
    let mk = |steps: usize, secs: f64| {
        LateralMpc::new(MpcConfig {
            delay_steps: steps,
            delay_s: secs,
            time_budget_s: f64::INFINITY,
            ..MpcConfig::default()
        })
        .unwrap()
    };
    let mut a = mk(4, 0.0);
    let mut b = mk(0, 0.08);
    let mut c = mk(0, 0.0);
    let mut differs = false;
    for k in 0..30 {
        let s = VehicleState {
            x: 0.06 * k as f64,
            y: 0.2 - 0.004 * k as f64,
            yaw: -0.01,
            v: 3.0,
            ..Default::default()
        };
        let ua = a.step(&s, &path, 0.02).unwrap().steer;
        let ub = b.step(&s, &path, 0.02).unwrap().steer;
        let uc = c.step(&s, &path, 0.02).unwrap().steer;
        assert_eq!(ua, ub, "step {k}");
        assert_eq!(a.initial_state(), b.initial_state());
        differs |= (ua - uc).abs() > 1e-6;
    }
    // The compensation changes the answer once commands are in flight.
    assert!(differs);
}

/// Found by the `mpc` fuzz target: a finite budget too long for a
/// `std::time::Duration` (1e44 s) panicked in `Duration::from_secs_f64`. It is
/// no deadline, and the constrained solve gives the same command as an
/// infinite budget.
#[test]
fn a_budget_too_long_for_a_duration_is_no_deadline() {
    let path = Path::straight([0.0, 0.0], 0.0, 50.0).unwrap();
    let s = state(0.0, 0.4, 0.0, 3.0); // the rate limit is active
    let mut cmds = Vec::new();
    for budget in [1.0765336852218887e44, f64::MAX, f64::INFINITY] {
        let mut mpc = LateralMpc::new(MpcConfig {
            time_budget_s: budget,
            steer_rate_max: 0.5,
            ..MpcConfig::default()
        })
        .unwrap();
        let cmd = mpc.step(&s, &path, 0.02).unwrap();
        assert_eq!(mpc.diagnostics().status, SolveStatus::Solved, "{budget}");
        cmds.push(cmd.steer);
    }
    assert!(
        cmds.iter().all(|c| *c == cmds[2] && c.is_finite()),
        "{cmds:?}"
    );
}
