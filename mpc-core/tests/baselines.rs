//! Baseline controllers (PID, Stanley, pure pursuit, LQR) and the speed
//! tracker: closed loop against the CommonRoad ST plant, geometric identities,
//! agreement of the LQR gains with the Riccati solution and scipy, anti-windup,
//! and bad-input handling.
#![allow(clippy::unwrap_used)]

mod common;

use common::{circle, run, straight_offset, SimConfig};
use mpc_core::lqr::{discrete_lateral_model, Lqr, LqrConfig};
use mpc_core::pid::{AntiWindup, Pid, PidConfig};
use mpc_core::pure_pursuit::{PurePursuit, PurePursuitConfig};
use mpc_core::riccati::dare;
use mpc_core::speed::{curvature_speed_limit, SpeedConfig, SpeedTracker};
use mpc_core::stanley::{Stanley, StanleyConfig};
use mpc_core::{Controller, MpcError, SolveStatus, VehicleState};
use nalgebra::{Matrix1, Matrix4};
use serde_json::Value;
use vehicle_models::{Path, VehicleParams};

const FIXTURE: &str = include_str!("data/riccati_scipy.json");

fn all_controllers() -> Vec<Box<dyn Controller>> {
    vec![
        Box::new(Pid::new(PidConfig::default()).unwrap()),
        Box::new(Stanley::new(StanleyConfig::default()).unwrap()),
        Box::new(PurePursuit::new(PurePursuitConfig::default()).unwrap()),
        Box::new(Lqr::new(LqrConfig::default()).unwrap()),
    ]
}

fn p() -> VehicleParams {
    VehicleParams::f1tenth()
}

// ---------------------------------------------------------------- closed loop

#[test]
fn every_controller_converges_on_straight_with_offset() {
    let cfg = SimConfig::default();
    for v in [1.0, 2.0, 4.0] {
        let sc = straight_offset(0.1, v);
        for mut c in all_controllers() {
            let r = run(c.as_mut(), &sc, &cfg).unwrap();
            let name = c.name();
            assert!(
                r.final_abs_e_y < 0.02,
                "{name} v={v}: final |e_y| = {}",
                r.final_abs_e_y
            );
            assert!(
                r.tail_max_abs_e_y(0.3) < 0.02,
                "{name} v={v}: tail {}",
                r.tail_max_abs_e_y(0.3)
            );
            assert!(
                r.max_abs_e_y < 0.13,
                "{name} v={v}: max |e_y| = {}",
                r.max_abs_e_y
            );
            assert!(r.max_abs_steer <= p().steer_max + 1e-12, "{name}");
            assert!(
                r.e_psi.iter().all(|e| e.abs() < 0.3),
                "{name} v={v}: heading error too large"
            );
            assert!(r.status.iter().all(|s| *s == SolveStatus::NotApplicable));
            // Starting left of the path, the first command steers right.
            assert!(
                r.steer_cmd[0] < 0.0,
                "{name}: first steer {}",
                r.steer_cmd[0]
            );
        }
    }
}

#[test]
fn every_controller_tracks_constant_radius_curve() {
    let cfg = SimConfig::default();
    let sc = circle(5.0, 2.0);
    // Steady-state bounds (m) at the CoG. Pure pursuit puts the rear axle on
    // the circle, so its CoG sits ~l_r²/(2R) + slip outside; Stanley likewise
    // for the front axle; the LQR has the exact feedforward. (Neither pure
    // pursuit nor Stanley compensates the rear-axle slip angle, so their
    // steady-state error grows with lateral acceleration: ≈0.14 m at 4 m/s
    // on this circle.)
    for (mut c, bound) in all_controllers().into_iter().zip([0.03, 0.03, 0.03, 0.01]) {
        let r = run(c.as_mut(), &sc, &cfg).unwrap();
        let name = c.name();
        let tail = r.tail_max_abs_e_y(0.3);
        assert!(tail < bound, "{name}: steady-state |e_y| = {tail}");
        assert!(r.max_abs_e_y < 0.1, "{name}: max |e_y| = {}", r.max_abs_e_y);
        // Steady state: no oscillation (steering settles near the kinematic value).
        let n = r.steer.len();
        let tail_steer = &r.steer[n - n / 4..];
        let (lo, hi) = tail_steer
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), d| {
                (l.min(*d), h.max(*d))
            });
        assert!(
            hi - lo < 0.01,
            "{name}: steering still varies by {}",
            hi - lo
        );
        let l_over_r = p().wheelbase() / 5.0;
        assert!(
            (lo - l_over_r).abs() < 0.03,
            "{name}: steady steer {lo} vs L/R {l_over_r}"
        );
    }
}

#[test]
fn every_controller_tolerates_actuator_lag_and_delay_at_speed() {
    // 50 ms first-order servo lag plus 6 plant steps (33 ms) of pure delay.
    let mut cfg = SimConfig::default();
    cfg.steering.time_constant = 0.05;
    cfg.steering.delay_steps = 6;
    for v in [2.0, 5.0] {
        let sc = straight_offset(0.1, v);
        for mut c in all_controllers() {
            let r = run(c.as_mut(), &sc, &cfg).unwrap();
            let name = c.name();
            assert!(
                r.final_abs_e_y < 0.02,
                "{name} v={v}: final {}",
                r.final_abs_e_y
            );
            assert!(r.max_abs_e_y < 0.14, "{name} v={v}: max {}", r.max_abs_e_y);
        }
    }
    // Speed scheduling is what keeps the PID stable at 5 m/s with the delay:
    // with fixed gains the loop (ω_n = v sqrt(kp/L) ≈ 8.7 rad/s) oscillates.
    let sc = straight_offset(0.1, 5.0);
    let mut fixed = Pid::new(PidConfig {
        nominal_speed: 0.0,
        ..PidConfig::default()
    })
    .unwrap();
    let mut sched = Pid::new(PidConfig::default()).unwrap();
    let rf = run(&mut fixed, &sc, &cfg).unwrap();
    let rs = run(&mut sched, &sc, &cfg).unwrap();
    assert!(
        rf.tail_max_abs_e_y(0.3) > 5.0 * rs.tail_max_abs_e_y(0.3).max(0.01),
        "fixed {} vs scheduled {}",
        rf.tail_max_abs_e_y(0.3),
        rs.tail_max_abs_e_y(0.3)
    );
}

#[test]
fn pid_gain_schedule_scale() {
    let c = PidConfig::default();
    assert_eq!(c.gain_scale(1.0), 1.0);
    assert_eq!(c.gain_scale(c.nominal_speed), 1.0);
    assert!((c.gain_scale(4.0 * c.nominal_speed) - 0.25).abs() < 1e-15);
    let off = PidConfig {
        nominal_speed: 0.0,
        ..c
    };
    assert_eq!(off.gain_scale(100.0), 1.0);
}

#[test]
fn lqr_has_zero_steady_state_error_only_with_feedforward() {
    let cfg = SimConfig::default();
    let sc = circle(5.0, 3.0);
    let mut with = Lqr::new(LqrConfig::default()).unwrap();
    let mut without = Lqr::new(LqrConfig {
        feedforward: false,
        ..LqrConfig::default()
    })
    .unwrap();
    let a = run(&mut with, &sc, &cfg).unwrap();
    let b = run(&mut without, &sc, &cfg).unwrap();
    let ea = a.tail_mean_e_y(0.25).abs();
    let eb = b.tail_mean_e_y(0.25).abs();
    assert!(ea < 0.005, "with feedforward: {ea}");
    assert!(
        eb > 3.0 * ea && eb > 0.01,
        "without feedforward: {eb} (with: {ea})"
    );
}

// ------------------------------------------------------------ LQR vs Riccati

#[test]
fn lqr_gain_table_matches_dare_and_scipy() {
    let fx: Value = serde_json::from_str(FIXTURE).unwrap();
    let cases: Vec<&Value> = fx["cases"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| {
            c["name"]
                .as_str()
                .unwrap()
                .starts_with("lateral_error_f1tenth")
        })
        .collect();
    assert_eq!(cases.len(), 3);
    let dt = cases[0]["dt"].as_f64().unwrap();
    let cfg = LqrConfig {
        q: Matrix4::from_fn(|i, j| cases[0]["q"][i][j].as_f64().unwrap()),
        r: cases[0]["r"][0][0].as_f64().unwrap(),
        dt,
        speed_min: 1.0,
        speed_max: 6.0,
        speed_points: 11,
        ..LqrConfig::default()
    };
    let lqr = Lqr::new(cfg).unwrap();
    for c in cases {
        let v = c["vx"].as_f64().unwrap();
        let i = ((v - 1.0) / 0.5).round() as usize;
        assert!((cfg.grid_speed(i) - v).abs() < 1e-12);
        // Our discrete model equals the fixture's (independent Python build + scipy expm).
        let (ad, bd) = discrete_lateral_model(&cfg.vehicle, v, dt).unwrap();
        for r in 0..4 {
            assert!((bd[r] - c["b"][r][0].as_f64().unwrap()).abs() < 1e-10 * bd.norm());
            for k in 0..4 {
                let want = c["a"][r][k].as_f64().unwrap();
                assert!(
                    (ad[(r, k)] - want).abs() < 1e-10 * ad.norm(),
                    "A[{r},{k}] v={v}"
                );
            }
        }
        let sol = dare(&ad, &bd, &cfg.q, &Matrix1::new(cfg.r)).unwrap();
        let k_table = lqr.gains()[i];
        let k_sched = lqr.gain_at(v);
        assert!((k_table - sol.k).norm() <= 1e-14 * sol.k.norm());
        assert!((k_sched - sol.k).norm() <= 1e-12 * sol.k.norm());
        let k_scipy = nalgebra::RowVector4::from_fn(|_, j| c["k"][0][j].as_f64().unwrap());
        let rel = (k_sched - k_scipy).norm() / k_scipy.norm();
        assert!(rel < 1e-8, "v={v}: |K - K_scipy|/|K| = {rel:e}");
    }
    // Between grid points the gain is the linear interpolation.
    let mid = lqr.gain_at(2.25);
    let want = lqr.gains()[2] * 0.5 + lqr.gains()[3] * 0.5;
    assert!((mid - want).norm() < 1e-12 * want.norm());
    // Clamped outside the grid.
    assert_eq!(lqr.gain_at(0.2), lqr.gains()[0]);
    assert_eq!(lqr.gain_at(50.0), lqr.gains()[10]);
}

#[test]
fn lqr_redesigns_for_a_different_control_period() {
    let mut lqr = Lqr::new(LqrConfig::default()).unwrap();
    let fresh = Lqr::new(LqrConfig {
        dt: 0.02,
        ..LqrConfig::default()
    })
    .unwrap();
    let path = Path::straight([0.0, 0.0], 0.0, 50.0).unwrap();
    let st = VehicleState {
        x: 1.0,
        y: 0.05,
        v: 2.0,
        ..VehicleState::default()
    };
    // Within the tolerance (5 %): no redesign.
    let before = lqr.gains().to_vec();
    lqr.step(&st, &path, 1.0 / 30.0 * 1.04).unwrap();
    assert_eq!(lqr.design_dt(), 1.0 / 30.0);
    assert_eq!(lqr.gains(), &before[..]);
    lqr.step(&st, &path, 0.02).unwrap();
    assert!((lqr.design_dt() - 0.02).abs() < 1e-15);
    assert_eq!(lqr.gains(), fresh.gains());
    assert_ne!(lqr.gains(), &before[..]);
}

#[test]
fn lqr_feedforward_is_steady_state_of_linear_model() {
    // x_ss with e_y = 0 must be an equilibrium of the discrete linear model
    // under δ = −K x + δ_ff and ψ̇_des = v κ.
    let lqr = Lqr::new(LqrConfig::default()).unwrap();
    let cfg = lqr.config();
    let (v, kappa) = (3.0, 0.2);
    let model = vehicle_models::models::LateralErrorModel::new(cfg.vehicle, v).unwrap();
    let (a, b, e) = model.matrices();
    let k = lqr.gain_at(v);
    let pp = cfg.vehicle;
    let e_psi_ss = -pp.l_r * kappa
        + pp.l_f * pp.mass * v * v * kappa / (pp.cornering_stiffness_rear * pp.wheelbase());
    let x = nalgebra::Vector4::new(0.0, 0.0, e_psi_ss, 0.0);
    let delta = -(k * x)[(0, 0)] + lqr.feedforward(v, kappa, k[2]);
    let xdot = a * x + b * delta + e * (v * kappa);
    assert!(xdot.norm() < 1e-10, "residual {xdot}");
}

// ------------------------------------------------------------ PID anti-windup

fn saturating_state() -> (VehicleState, Path) {
    let path = Path::straight([0.0, 0.0], 0.0, 100.0).unwrap();
    let st = VehicleState {
        x: 5.0,
        y: 1.0,
        v: 2.0,
        ..VehicleState::default()
    };
    (st, path)
}

#[test]
fn pid_integral_does_not_wind_up_when_saturated() {
    let (st, path) = saturating_state();
    let dt = 0.02;
    let mk = |aw| {
        Pid::new(PidConfig {
            anti_windup: aw,
            ..PidConfig::default()
        })
        .unwrap()
    };
    let mut none = mk(AntiWindup::None);
    let mut clamp = mk(AntiWindup::Clamping);
    let tt = 0.3;
    let mut back = mk(AntiWindup::BackCalculation { tracking_time: tt });
    let ki = PidConfig::default().ki;
    let mut i_back_300 = 0.0;
    for n in 1..=600 {
        for c in [&mut none, &mut clamp, &mut back] {
            let cmd = c.step(&st, &path, dt).unwrap();
            assert_eq!(cmd.steer, p().steer_min, "saturated right");
        }
        if n == 300 {
            i_back_300 = back.integral();
        }
        // Plain integration of e = -1 m.
        assert!((none.integral() + ki * n as f64 * dt).abs() < 1e-9);
    }
    assert!(none.integral() < -2.0);
    assert_eq!(clamp.integral(), 0.0);
    // Back-calculation settles where ki e + (u_sat − u)/T_t = 0, i.e. the
    // unsaturated output exceeds the limit by ki |e| T_t.
    let kp = PidConfig::default().kp;
    let want = p().steer_min + kp * 1.0 - ki * tt;
    assert!(
        (back.integral() - want).abs() < 1e-6,
        "{} vs {want}",
        back.integral()
    );
    assert!((back.integral() - i_back_300).abs() < 1e-6, "still moving");
}

#[test]
fn pid_anti_windup_reduces_overshoot_in_closed_loop() {
    // 1.5 m initial offset saturates the steering for a while; a strong
    // integrator then winds up (measured: none ≈ 0.69 m, clamping ≈ 0.33 m,
    // back-calculation ≈ 0.21 m of overshoot).
    let cfg = SimConfig::default();
    let mut sc = straight_offset(1.5, 2.0);
    sc.duration_s = 15.0;
    let run_with = |aw| {
        let mut c = Pid::new(PidConfig {
            ki: 1.0,
            anti_windup: aw,
            ..PidConfig::default()
        })
        .unwrap();
        run(&mut c, &sc, &cfg).unwrap()
    };
    let none = run_with(AntiWindup::None);
    let clamp = run_with(AntiWindup::Clamping);
    let back = run_with(AntiWindup::BackCalculation { tracking_time: 0.2 });
    assert!(
        none.max_abs_steer >= p().steer_max - 1e-9,
        "scenario must saturate"
    );
    let (o_n, o_c, o_b) = (none.overshoot(), clamp.overshoot(), back.overshoot());
    assert!(
        o_n > 1.8 * o_c && o_n > 1.8 * o_b,
        "overshoot none {o_n}, clamp {o_c}, back {o_b}"
    );
    assert!(clamp.final_abs_e_y < 0.02 && back.final_abs_e_y < 0.02);
}

#[test]
fn pid_derivative_on_measurement_has_no_setpoint_kick() {
    let path = Path::straight([0.0, 0.0], 0.0, 100.0).unwrap();
    let st = VehicleState {
        x: 5.0,
        y: 0.0,
        v: 2.0,
        ..VehicleState::default()
    };
    let mut pid = Pid::new(PidConfig::default()).unwrap();
    pid.step(&st, &path, 0.02).unwrap();
    pid.set_setpoint(0.2);
    let cmd = pid.step(&st, &path, 0.02).unwrap();
    assert_eq!(pid.derivative(), 0.0);
    // Only P on the new error (the integral was 0 and e was 0 before).
    assert!((cmd.steer - PidConfig::default().kp * 0.2).abs() < 1e-12);
    // A measurement step produces the filtered derivative kd Δy/(Tf + dt).
    let c = PidConfig::default();
    let st2 = VehicleState { y: 0.01, ..st };
    pid.step(&st2, &path, 0.02).unwrap();
    let want = -c.kd * 0.01 / (c.derivative_filter_time + 0.02);
    assert!((pid.derivative() - want).abs() < 1e-12);
}

// ------------------------------------------------------- geometric identities

/// CoG state of a kinematic car whose rear axle is at polar angle `th` on a
/// circle of radius `r` about the origin, heading tangentially (CCW or CW).
fn rear_on_circle(r: f64, th: f64, ccw: bool, v: f64) -> VehicleState {
    let yaw = if ccw {
        th + std::f64::consts::FRAC_PI_2
    } else {
        th - std::f64::consts::FRAC_PI_2
    };
    let l_r = p().l_r;
    VehicleState {
        x: r * th.cos() + l_r * yaw.cos(),
        y: r * th.sin() + l_r * yaw.sin(),
        yaw,
        v,
        ..VehicleState::default()
    }
}

#[test]
fn pure_pursuit_on_circle_gives_exact_circle_steering() {
    let l = p().wheelbase();
    for (r, ccw, v, th) in [
        (5.0, true, 2.0, 0.3),
        (2.0, true, 1.0, -2.0),
        (10.0, false, 5.0, 1.0),
        (3.0, false, 0.0, 2.5),
    ] {
        let path = Path::circle([0.0, 0.0], r, 0.0, ccw).unwrap();
        let mut pp = PurePursuit::new(PurePursuitConfig::default()).unwrap();
        let st = rear_on_circle(r, th, ccw, v);
        let cmd = pp.step(&st, &path, 0.05).unwrap();
        let want = if ccw { (l / r).atan() } else { -(l / r).atan() };
        assert!(
            (cmd.steer - want).abs() < 1e-9,
            "R={r} ccw={ccw}: {} vs {want}",
            cmd.steer
        );
        // The goal point is on the circle at the look-ahead distance.
        let g = pp.goal();
        let ld = PurePursuitConfig::default().lookahead(v);
        assert!((pp.lookahead() - ld).abs() < 1e-15);
        assert!((g[0].hypot(g[1]) - r).abs() < 1e-9);
        let rear = [st.x - p().l_r * st.yaw.cos(), st.y - p().l_r * st.yaw.sin()];
        assert!(((g[0] - rear[0]).hypot(g[1] - rear[1]) - ld).abs() < 1e-9);
    }
}

#[test]
fn pure_pursuit_lookahead_is_clamped() {
    let c = PurePursuitConfig::default();
    assert_eq!(c.lookahead(0.0), c.lookahead_min);
    assert_eq!(c.lookahead(-3.0), c.lookahead_min);
    assert!((c.lookahead(2.0) - (c.lookahead_gain * 2.0 + c.lookahead_min)).abs() < 1e-15);
    assert_eq!(c.lookahead(1e3), c.lookahead_max);
}

#[test]
fn stanley_zero_error_on_straight_gives_zero_steering() {
    let path = Path::straight([0.0, 1.0], 0.7, 50.0).unwrap();
    let mut s = Stanley::new(StanleyConfig::default()).unwrap();
    // CoG placed so that the FRONT axle is on the line, heading along it.
    let l_f = p().l_f;
    let (sn, cs) = 0.7f64.sin_cos();
    let st = VehicleState {
        x: 3.0 * cs - l_f * cs,
        y: 1.0 + 3.0 * sn - l_f * sn,
        yaw: 0.7,
        v: 2.0,
        ..VehicleState::default()
    };
    let cmd = s.step(&st, &path, 0.05).unwrap();
    assert!(cmd.steer.abs() < 1e-12, "{}", cmd.steer);
    assert!(s.front_axle_error().abs() < 1e-12);
}

#[test]
fn stanley_crosstrack_term_and_front_axle_reference() {
    let path = Path::straight([0.0, 0.0], 0.0, 50.0).unwrap();
    let c = StanleyConfig::default();
    let mut s = Stanley::new(c).unwrap();
    // CoG on the path but yawed: the front axle is left by l_f sin ψ.
    let yaw = 0.1;
    let st = VehicleState {
        x: 2.0,
        y: 0.0,
        yaw,
        v: 1.5,
        ..VehicleState::default()
    };
    let cmd = s.step(&st, &path, 0.05).unwrap();
    let e_f = p().l_f * yaw.sin();
    assert!((s.front_axle_error() - e_f).abs() < 1e-12);
    let want = -yaw - (c.k * e_f / (c.k_soft + 1.5)).atan();
    assert!((cmd.steer - want).abs() < 1e-12, "{} vs {want}", cmd.steer);
}

#[test]
fn stanley_front_axle_on_circle_gives_kinematic_steering() {
    // Kinematic steady state: rear axle on radius r_r, front axle on the path
    // circle of radius R = sqrt(r_r² + L²); then δ = asin(L/R).
    let l = p().wheelbase();
    let r = 4.0;
    let r_r = (r * r - l * l).sqrt();
    let path = Path::circle([0.0, 0.0], r, 0.0, true).unwrap();
    let mut s = Stanley::new(StanleyConfig {
        k_yaw: 0.0,
        ..StanleyConfig::default()
    })
    .unwrap();
    let th: f64 = 0.4;
    let yaw = th + std::f64::consts::FRAC_PI_2;
    let st = VehicleState {
        x: r_r * th.cos() + p().l_r * yaw.cos(),
        y: r_r * th.sin() + p().l_r * yaw.sin(),
        yaw,
        v: 2.0,
        ..VehicleState::default()
    };
    let cmd = s.step(&st, &path, 0.05).unwrap();
    assert!(s.front_axle_error().abs() < 1e-12);
    assert!((cmd.steer - (l / r).asin()).abs() < 1e-12, "{}", cmd.steer);
}

// ---------------------------------------------------------------- bad inputs

#[test]
fn bad_inputs_are_errors_not_panics() {
    let path = Path::straight([0.0, 0.0], 0.0, 50.0).unwrap();
    let good = VehicleState {
        x: 1.0,
        y: 0.1,
        v: 2.0,
        ..VehicleState::default()
    };
    for mut c in all_controllers() {
        let name = c.name();
        for field in 0..7 {
            let mut st = good;
            let v = [
                &mut st.x,
                &mut st.y,
                &mut st.yaw,
                &mut st.v,
                &mut st.v_y,
                &mut st.yaw_rate,
                &mut st.steer,
            ];
            *v.into_iter().nth(field).unwrap() = if field % 2 == 0 {
                f64::NAN
            } else {
                f64::INFINITY
            };
            assert!(
                matches!(c.step(&st, &path, 0.05), Err(MpcError::NonFinite(_))),
                "{name}: field {field}"
            );
        }
        for dt in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(c.step(&good, &path, dt), Err(MpcError::InvalidTimeStep(_))),
                "{name}: dt {dt}"
            );
        }
        // Still usable after the errors, and reset works.
        let cmd = c.step(&good, &path, 0.05).unwrap();
        assert!(cmd.steer < 0.0 && cmd.steer.is_finite(), "{name}");
        assert!(
            (c.diagnostics().e_y - 0.1).abs() < 0.02,
            "{name}: {}",
            c.diagnostics().e_y
        );
        c.reset();
        assert!(c.step(&good, &path, 0.05).is_ok());
    }
    // A degenerate path cannot even be built (the Path type is never empty).
    assert!(Path::from_waypoints(&[], false).is_err());
    assert!(Path::from_waypoints(&[[1.0, 1.0], [1.0, 1.0]], false).is_err());
    assert!(Path::straight([0.0, 0.0], 0.0, 0.0).is_err());
}

#[test]
fn invalid_configs_are_rejected() {
    assert!(matches!(
        Pid::new(PidConfig {
            kp: -1.0,
            ..PidConfig::default()
        }),
        Err(MpcError::InvalidConfig(_))
    ));
    assert!(Pid::new(PidConfig {
        anti_windup: AntiWindup::BackCalculation {
            tracking_time: f64::NAN
        },
        ..PidConfig::default()
    })
    .is_err());
    assert!(Stanley::new(StanleyConfig {
        k_soft: 0.0,
        ..StanleyConfig::default()
    })
    .is_err());
    assert!(Stanley::new(StanleyConfig {
        k_steer: 1.0,
        ..StanleyConfig::default()
    })
    .is_err());
    assert!(PurePursuit::new(PurePursuitConfig {
        lookahead_max: 0.1,
        ..PurePursuitConfig::default()
    })
    .is_err());
    assert!(Lqr::new(LqrConfig {
        r: 0.0,
        ..LqrConfig::default()
    })
    .is_err());
    assert!(Lqr::new(LqrConfig {
        speed_points: 1,
        ..LqrConfig::default()
    })
    .is_err());
    let mut q = Matrix4::identity();
    q[(0, 0)] = -1.0;
    assert!(matches!(
        Lqr::new(LqrConfig {
            q,
            ..LqrConfig::default()
        }),
        Err(MpcError::InvalidConfig(_))
    ));
    let mut veh = p();
    veh.mass = f64::NAN;
    assert!(matches!(
        Lqr::new(LqrConfig {
            vehicle: veh,
            ..LqrConfig::default()
        }),
        Err(MpcError::Vehicle(_))
    ));
    assert!(SpeedTracker::new(SpeedConfig {
        v_min: 5.0,
        v_max: 1.0,
        ..SpeedConfig::default()
    })
    .is_err());
    assert!(SpeedTracker::new(SpeedConfig {
        decel_max: 0.0,
        ..SpeedConfig::default()
    })
    .is_err());
}

// -------------------------------------------------------------- speed tracker

#[test]
fn speed_tracker_converges_within_limits_and_respects_curvature() {
    let cfg = SpeedConfig::default();
    let mut t = SpeedTracker::new(cfg).unwrap();
    let dt = 0.02;
    let mut v = 0.0;
    let mut prev_a = 0.0;
    for _ in 0..2500 {
        let cmd = t.step(v, 3.0, 0.0, dt);
        assert!(cmd.accel <= cfg.accel_max + 1e-12 && cmd.accel >= -cfg.decel_max - 1e-12);
        assert!((cmd.accel - prev_a).abs() <= cfg.jerk_max * dt + 1e-12);
        prev_a = cmd.accel;
        v += cmd.accel * dt;
    }
    assert!((v - 3.0).abs() < 1e-3, "v = {v}");
    // Curvature 0.5 1/m with a_y,max 4: target sqrt(8) m/s; the car slows down to it.
    let kappa = 0.5;
    let v_lim = curvature_speed_limit(kappa, cfg.lat_accel_max);
    assert!((v_lim - 8.0f64.sqrt()).abs() < 1e-15);
    for _ in 0..2500 {
        let cmd = t.step(v, 3.0, kappa, dt);
        assert!((cmd.speed - v_lim).abs() < 1e-15);
        v += cmd.accel * dt;
    }
    assert!((v - v_lim).abs() < 1e-3, "v = {v}");
    assert!(v * v * kappa <= cfg.lat_accel_max + 1e-2);
    // Limits on the target: v_max clamps.
    assert_eq!(t.step(v, 100.0, 0.0, dt).speed, cfg.v_max);
}

#[test]
fn speed_tracker_anti_windup_limits_overshoot() {
    // Strong integrator and a long acceleration-limited ramp: without
    // anti-windup the integral winds up and the speed overshoots.
    let mk = |aw| {
        SpeedTracker::new(SpeedConfig {
            ki: 2.0,
            anti_windup: aw,
            ..SpeedConfig::default()
        })
        .unwrap()
    };
    let sim = |mut t: SpeedTracker| {
        let (dt, mut v, mut vmax) = (0.02, 0.0f64, 0.0f64);
        for _ in 0..1500 {
            v += t.step(v, 6.0, 0.0, dt).accel * dt;
            vmax = vmax.max(v);
        }
        (vmax - 6.0, v)
    };
    let (o_none, _) = sim(mk(AntiWindup::None));
    let (o_clamp, v_c) = sim(mk(AntiWindup::Clamping));
    let (o_back, v_b) = sim(mk(AntiWindup::BackCalculation { tracking_time: 0.5 }));
    assert!(o_none > 0.5, "none overshoot {o_none}");
    assert!(
        o_clamp < 0.2 * o_none && o_back < 0.3 * o_none,
        "{o_clamp} {o_back} vs {o_none}"
    );
    assert!((v_c - 6.0).abs() < 1e-3 && (v_b - 6.0).abs() < 1e-3);
}

#[test]
fn speed_tracker_bad_inputs() {
    let mut t = SpeedTracker::new(SpeedConfig::default()).unwrap();
    let first = t.step(0.0, 2.0, 0.0, 0.02);
    let i0 = t.integral();
    assert!(matches!(
        t.try_step(f64::NAN, 2.0, 0.0, 0.02),
        Err(MpcError::NonFinite(_))
    ));
    assert!(matches!(
        t.try_step(0.0, 2.0, f64::NAN, 0.02),
        Err(MpcError::NonFinite(_))
    ));
    assert!(matches!(
        t.try_step(0.0, 2.0, 0.0, 0.0),
        Err(MpcError::InvalidTimeStep(_))
    ));
    // The infallible step holds the last command and state.
    assert_eq!(t.step(0.0, f64::NAN, 0.0, 0.02), first);
    assert_eq!(t.step(0.0, 2.0, 0.0, -1.0), first);
    assert_eq!(t.integral(), i0);
    t.reset();
    assert_eq!(t.last_command().accel, 0.0);
}

// ------------------------------------------------------------ harness sanity

/// Open-loop controller holding a constant steering angle.
struct ConstSteer(f64, mpc_core::Diagnostics);

impl Controller for ConstSteer {
    fn name(&self) -> &'static str {
        "const"
    }
    fn step(&mut self, _: &VehicleState, _: &Path, _: f64) -> Result<mpc_core::Command, MpcError> {
        Ok(mpc_core::Command {
            steer: self.0,
            speed: None,
            accel: None,
        })
    }
    fn diagnostics(&self) -> &mpc_core::Diagnostics {
        &self.1
    }
    fn reset(&mut self) {}
}

#[test]
fn harness_steady_state_matches_linear_single_track() {
    // Constant small steering: the ST plant settles at the linear
    // single-track yaw rate r = v δ / (L + K_v v²), turning left for δ > 0,
    // and the recorded e_y on a straight path grows to the left.
    let cfg = SimConfig::default();
    let (v, delta) = (2.0, 0.02);
    let mut sc = straight_offset(0.0, v);
    sc.duration_s = 3.0;
    let r = run(&mut ConstSteer(delta, Default::default()), &sc, &cfg).unwrap();
    let pp = p();
    let r_lin = v * delta / (pp.wheelbase() + pp.understeer_gradient() * v * v);
    let r_end = *r.yaw_rate.last().unwrap();
    assert!((r_end - r_lin).abs() < 0.02 * r_lin, "{r_end} vs {r_lin}");
    assert!((r.steer.last().unwrap() - delta).abs() < 1e-12);
    assert!(r.e_y.last().unwrap() > &0.05);
    assert!((r.v.last().unwrap() - v).abs() < 1e-6);
    // The steering reached δ at the actuator rate limit.
    assert!((r.max_steer_rate - pp.steer_rate_max).abs() < 1e-9);
}
