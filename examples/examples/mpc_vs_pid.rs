//! MPC against PID on the 1:10 car: a 0.1 m initial offset on a straight road
//! followed by an S-shaped lane change, with ground-truth perception (the
//! camera-in-the-loop version is the `testbed` command's job).
//!
//! The plant is the CommonRoad single-track model (f1tenth preset) at 180 Hz
//! behind a steering actuator; both controllers run at 30 Hz and see the
//! state at the CoG. Prints lateral RMSE and RMS yaw rate for each.
//!
//! Run with `cargo run --release -p examples --example mpc_vs_pid`.

use std::process::ExitCode;

use mpc_core::mpc::{LateralMpc, MpcConfig};
use mpc_core::pid::{Pid, PidConfig};
use mpc_core::{Controller, MpcError, VehicleState};
use nalgebra::SVector;
use vehicle_models::actuators::{SteeringActuator, SteeringConfig};
use vehicle_models::integrate::rk4_step;
use vehicle_models::models::{st, SingleTrack};
use vehicle_models::{Path, VehicleParams};

/// Lateral RMSE (m) and RMS yaw rate (rad/s) of one closed-loop run.
fn drive(ctrl: &mut dyn Controller, path: &Path, speed: f64) -> Result<(f64, f64), MpcError> {
    let params = VehicleParams::f1tenth();
    let car = SingleTrack::try_new(params)?;
    let mut steering = SteeringActuator::new(SteeringConfig::from_params(&params))?;
    let (control_dt, substeps) = (1.0 / 30.0, 6);
    let h = control_dt / substeps as f64;

    // Start 0.1 m left of the path, aligned with it, at speed.
    let mut x = SVector::<f64, 7>::zeros();
    x[st::SY] = 0.1;
    x[st::V] = speed;
    let (mut sum_ey2, mut sum_r2, mut n) = (0.0, 0.0, 0usize);
    let mut s_hint = None;
    while n < 600 {
        let pose = path.project(x[st::SX], x[st::SY], x[st::PSI] + x[st::BETA], s_hint)?;
        s_hint = Some(pose.s);
        if pose.s > path.length() - 1.0 {
            break;
        }
        sum_ey2 += pose.e_y * pose.e_y;
        sum_r2 += x[st::YAW_RATE] * x[st::YAW_RATE];
        n += 1;
        let state = VehicleState::from_single_track(&x);
        let cmd = ctrl.step(&state, path, control_dt)?;
        let target = cmd.speed.unwrap_or(speed);
        for _ in 0..substeps {
            let delta = steering.step(cmd.steer, h);
            let u = SVector::<f64, 2>::new((delta - x[st::DELTA]) / h, 2.0 * (target - x[st::V]));
            x = rk4_step(&car, &x, &u, h);
        }
    }
    let n = n.max(1) as f64;
    Ok(((sum_ey2 / n).sqrt(), (sum_r2 / n).sqrt()))
}

fn run() -> Result<(), MpcError> {
    // 5 m straight, a 0.6 m lane change over 6 m (cosine blend), 10 m straight.
    let lane_change = |t: f64| {
        let y = if t < 5.0 {
            0.0
        } else if t < 11.0 {
            0.3 * (1.0 - (std::f64::consts::PI * (t - 5.0) / 6.0).cos())
        } else {
            0.6
        };
        [t, y]
    };
    let path = Path::from_fn(lane_change, 0.0, 21.0, 211, false)?;
    let speed = 2.0;

    let mut mpc = LateralMpc::new(MpcConfig {
        v_ref: speed,
        ..MpcConfig::default()
    })?;
    let mut pid = Pid::new(PidConfig::default())?;
    println!("controller  lateral RMSE [m]  RMS yaw rate [rad/s]");
    for ctrl in [&mut mpc as &mut dyn Controller, &mut pid] {
        let (rmse, yaw) = drive(ctrl, &path, speed)?;
        println!("{:<10}  {rmse:16.4}  {yaw:20.4}", ctrl.name());
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
