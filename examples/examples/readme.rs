//! The README's Rust snippets, compiled and run so that they stay true.
//!
//! Run with `cargo run -p examples --example readme`.

use std::error::Error;

use mpc_core::mpc::{Discretization, Formulation, LateralMpc, MpcConfig, PredictionModel};
use mpc_core::{Controller, VehicleState};
use nalgebra::SVector;
use testbed::controllers::ControllerKind;
use testbed::metrics::summarize;
use testbed::perception::PerceptionConfig;
use testbed::scenario::{Scale, Scenario};
use testbed::sim::{run, SimConfig};
use vehicle_models::discretize::zoh;
use vehicle_models::integrate::rk4_step;
use vehicle_models::models::{st, LateralErrorModel, SingleTrack};
use vehicle_models::{Path, VehicleParams};

fn main() -> Result<(), Box<dyn Error>> {
    // --- vehicle-models ---
    let params = VehicleParams::f1tenth(); // also ford_escort(), bmw_320i(), vw_vanagon()
    params.validate()?;
    let car = SingleTrack::try_new(params)?; // CommonRoad ST, x = [s_x, s_y, δ, v, ψ, ψ̇, β]
    let mut x = SVector::<f64, 7>::zeros();
    x[st::V] = 2.0; // m/s
    let u = SVector::<f64, 2>::new(0.1, 0.0); // [steering rate rad/s, acceleration m/s²]
    x = rk4_step(&car, &x, &u, 0.005); // fixed step; dopri5 for reference runs

    // Lateral-error model (e_y, ė_y, e_ψ, ė_ψ) at 2 m/s, discretised exactly (ZOH) at 30 Hz.
    let (a, b, e) = LateralErrorModel::new(params, 2.0)?.matrices();
    let bu = nalgebra::Matrix4x2::from_columns(&[b, e]); // inputs [δ, ψ̇_des = v κ]
    let (ad, bd) = zoh::<4, 2, 6>(&a, &bu, 1.0 / 30.0)?;

    // Reference path and Frenet projection (s, e_y, e_ψ), robust on loops with a hint.
    let path = Path::from_waypoints(&[[0.0, 0.0], [5.0, 0.5], [10.0, 0.0]], false)?;
    let pose = path.project(2.0, 0.3, 0.0, None)?;

    // --- mpc-core ---
    let mut mpc = LateralMpc::new(MpcConfig {
        // or Kinematic { .. }, or Auto { .., slip_ratio } (model by regime)
        model: PredictionModel::Dynamic {
            steer_time_constant: 0.08, // steering servo lag, s
        },
        discretization: Discretization::Distance {
            ds: 0.15,
            v_min: 0.5,
        }, // metres per stage
        formulation: Formulation::Sparse, // default: Condensed (faster)
        horizon: 20,
        v_ref: 2.0,
        ..MpcConfig::default()
    })?;
    let state = VehicleState {
        v: 2.0,
        y: 0.1,
        ..VehicleState::default()
    };
    let cmd = mpc.step(&state, &path, 1.0 / 30.0)?; // cmd.steer (rad), cmd.speed, cmd.accel
    let d = mpc.diagnostics(); // status, iterations, predicted e_y ...

    // --- testbed ---
    let scenario = Scenario::builtin("lane-change", Scale::Tenth)?; // or Scenario::load(path)
    let cfg = SimConfig {
        perception: PerceptionConfig::truth(), // or ::camera() (the default)
        duration_s: Some(5.0),                 // default: the scenario's
        ..SimConfig::default()
    };
    let result = run(&scenario, ControllerKind::Mpc, &cfg)?; // time series in result.series
    let m = summarize(&result); // the JSON summary's numbers

    println!("ST state after one step: {:?}", x.as_slice());
    println!(
        "A_d[0][1] = {:.6}, B_d[1][0] = {:.6}",
        ad[(0, 1)],
        bd[(1, 0)]
    );
    println!(
        "Frenet pose: s = {:.3} m, e_y = {:.3} m, e_psi = {:.3} rad",
        pose.s, pose.e_y, pose.e_psi
    );
    println!(
        "MPC: steer = {:.4} rad, speed = {:?}, status = {:?}, {} iterations",
        cmd.steer, cmd.speed, d.status, d.iterations
    );
    println!(
        "testbed: {} on {}: lateral RMSE {:.4} m, RMS yaw rate {:.4} rad/s",
        m.name, result.scenario, m.rmse_lateral_m, m.rms_yaw_rate_radps
    );
    Ok(())
}
