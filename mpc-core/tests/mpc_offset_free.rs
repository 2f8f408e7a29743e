//! Offset-free tracking: the MPC with its disturbance observer drives a
//! plant it does not know exactly — the CommonRoad single-track model
//! (`vehicle_models::models::SingleTrack`, tyre slip, load transfer) behind a
//! steering servo with pure delay, first-order lag and the car's rate and
//! angle limits (`vehicle_models::actuators`), see `common/mod.rs` — and
//! settles on a constant bend with no lateral offset:
//!
//! - 1:10 car (f1tenth), R = 5 m at 1.5 m/s: steady |e_y| ≤ 2 mm, also with
//!   the kinematic model, which lacks the tyre slip entirely (without the
//!   observer that model sits several mm off, which the test also checks);
//! - full size (ford_escort), R = 60 m at 15 m/s: ≤ 1 cm, with the model by
//!   regime and with a model whose mass and cornering stiffnesses are 20–30 %
//!   wrong;
//! - the original authors' track (monosim, full size) at their 2.5 m/s:
//!   |e_y| ≤ 1 cm over the lap after the first 5 s.
//!
//! The servo is the testbed's (0.02 s delay, 0.08 s lag); the MPC is told
//! the lag and the delay (`steer_time_constant`, `delay_s`).
#![allow(clippy::unwrap_used)]

mod common;

use common::{circle, run, Scenario, SimConfig};
use mpc_core::mpc::{
    Discretization, LateralMpc, MpcConfig, ObserverConfig, PredictionModel, SpeedPrediction,
};
use nalgebra::SVector;
use vehicle_models::actuators::SteeringConfig;
use vehicle_models::models::st::{PSI, SX, SY, V, YAW_RATE};
use vehicle_models::{Path, VehicleParams};

const SERVO_LAG: f64 = 0.08;
const SERVO_DELAY: f64 = 0.02;

/// The plant: ST model of `vehicle` behind the testbed's servo, 30 Hz
/// control, 180 Hz plant (the delay is 4 plant steps = 0.022 s).
fn plant(vehicle: VehicleParams) -> SimConfig {
    let h = 1.0 / 180.0;
    SimConfig {
        vehicle,
        control_rate_hz: 30.0,
        substeps: 6,
        steering: SteeringConfig {
            time_constant: SERVO_LAG,
            delay_steps: (SERVO_DELAY / h).round() as usize,
            ..SteeringConfig::from_params(&vehicle)
        },
        ..SimConfig::default()
    }
}

/// The MPC as the testbed wires it: `model` for `params`, time stages of
/// 0.05 s × 30, the servo's lag and delay, speed held (the plant keeps it).
fn mpc(params: VehicleParams, model: PredictionModel, observer: bool, v: f64) -> LateralMpc {
    LateralMpc::new(MpcConfig {
        model,
        discretization: Discretization::Time {
            dt: 0.05,
            min_lookahead: 0.0,
        },
        horizon: 30,
        observer: observer.then(ObserverConfig::default),
        delay_s: SERVO_DELAY,
        steer_max: params.steer_max,
        steer_rate_max: params.steer_rate_max,
        params,
        v_ref: v,
        speed_prediction: SpeedPrediction::Measured,
        time_budget_s: f64::INFINITY,
        weights: mpc_core::mpc::MpcWeights {
            // A tracking-oriented lateral weight (the default is 1/m²).
            q_ey: 4.0,
            ..Default::default()
        },
        ..MpcConfig::default()
    })
    .unwrap()
}

fn auto() -> PredictionModel {
    PredictionModel::Auto {
        steer_time_constant: SERVO_LAG,
        slip_ratio: 0.1,
    }
}

fn kinematic() -> PredictionModel {
    PredictionModel::Kinematic {
        steer_time_constant: SERVO_LAG,
    }
}

/// max |e_y| over the last 5 s of `sc` (m).
fn steady_offset(ctrl: &mut LateralMpc, sc: &Scenario, sim: &SimConfig) -> f64 {
    let r = run(ctrl, sc, sim).unwrap();
    r.tail_max_abs_e_y(5.0 / sc.duration_s)
}

fn bend(radius: f64, v: f64, seconds: f64) -> Scenario {
    Scenario {
        duration_s: seconds,
        ..circle(radius, v)
    }
}

#[test]
fn tenth_scale_bend_has_no_steady_offset() {
    let p = VehicleParams::f1tenth();
    let sim = plant(p);
    let sc = bend(5.0, 1.5, 20.0);
    for (name, model) in [("auto", auto()), ("kinematic", kinematic())] {
        let e = steady_offset(&mut mpc(p, model, true, 1.5), &sc, &sim);
        eprintln!("1:10 {name}: {e:e} m");
        assert!(e <= 0.002, "{name}: steady |e_y| {e} m > 2 mm");
    }
    // The kinematic model knows no tyre slip: without the observer it keeps
    // a visible offset, so the observer is what removes it.
    let e = steady_offset(&mut mpc(p, kinematic(), false, 1.5), &sc, &sim);
    eprintln!("1:10 kinematic, no observer: {e:e} m");
    assert!(e > 0.003, "kinematic without observer: {e} m");
}

#[test]
fn full_size_bend_has_no_steady_offset_even_with_wrong_parameters() {
    let p = VehicleParams::ford_escort();
    let sim = plant(p);
    let sc = bend(60.0, 15.0, 25.0);
    let e = steady_offset(&mut mpc(p, auto(), true, 15.0), &sc, &sim);
    eprintln!("full auto: {e:e} m");
    assert!(e <= 0.01, "auto: steady |e_y| {e} m > 1 cm");
    // The MPC believes a car 20 % heavier with 30 % softer tyres.
    let wrong = VehicleParams {
        mass: 1.2 * p.mass,
        yaw_inertia: 1.2 * p.yaw_inertia,
        cornering_stiffness_front: 0.7 * p.cornering_stiffness_front,
        cornering_stiffness_rear: 0.7 * p.cornering_stiffness_rear,
        ..p
    };
    let e = steady_offset(&mut mpc(wrong, auto(), true, 15.0), &sc, &sim);
    eprintln!("full wrong parameters: {e:e} m");
    assert!(e <= 0.01, "wrong parameters: steady |e_y| {e} m > 1 cm");
    let e_off = steady_offset(&mut mpc(wrong, auto(), false, 15.0), &sc, &sim);
    eprintln!("full wrong parameters, no observer: {e_off:e} m");
    assert!(
        e_off > 2.0 * e,
        "wrong parameters without observer: {e_off} m"
    );
}

/// The original authors' track (monosim): centre line
/// `r(t) = 50 + 10 sin 2t + 4 sin 3t + 6 cos 5t` m at angle `−t` (clockwise),
/// as in `testbed::scenario` (lap ≈ 330 m, min radius 4.92 m); the car
/// starts on it at `t = 0` heading along it.
fn monosim(v: f64) -> Scenario {
    let n = 2000;
    let pts: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let t = std::f64::consts::TAU * i as f64 / n as f64;
            let r = 50.0 + 10.0 * (2.0 * t).sin() + 4.0 * (3.0 * t).sin() + 6.0 * (5.0 * t).cos();
            [r * t.cos(), -r * t.sin()]
        })
        .collect();
    let path = Path::from_waypoints(&pts, true).unwrap();
    let p0 = path.sample(0.0);
    let mut x0 = SVector::<f64, 7>::zeros();
    x0[SX] = p0.x;
    x0[SY] = p0.y;
    x0[PSI] = p0.heading;
    x0[V] = v;
    x0[YAW_RATE] = v * p0.curvature;
    Scenario {
        name: "monosim",
        duration_s: path.length() / v,
        path,
        x0,
        v_ref: v,
    }
}

#[test]
fn authors_track_at_their_speed_stays_within_a_centimetre() {
    let p = VehicleParams::ford_escort();
    let sim = plant(p);
    let sc = monosim(2.5);
    let r = run(&mut mpc(p, auto(), true, 2.5), &sc, &sim).unwrap();
    let skip = (5.0 * sim.control_rate_hz) as usize;
    let worst = r.e_y[skip..].iter().fold(0.0f64, |m, e| m.max(e.abs()));
    eprintln!("monosim: max {worst:e} m");
    assert!(
        worst <= 0.01,
        "monosim at 2.5 m/s: max |e_y| {worst} m > 1 cm"
    );
}
