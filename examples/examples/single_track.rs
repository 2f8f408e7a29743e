//! Drive the CommonRoad single-track model of the 1:10 car with a constant
//! steering command and print its Frenet errors against the circle that the
//! kinematic bicycle predicts for that command: the CoG circles the point
//! (-l_r, R) at radius sqrt(R² + l_r²), with R = L / tan(delta) at the rear
//! axle. The dynamic model's lateral tyre slip makes it drift outside.
//!
//! Run with `cargo run -p examples --example single_track`.

use std::process::ExitCode;

use nalgebra::SVector;
use vehicle_models::actuators::{SteeringActuator, SteeringConfig};
use vehicle_models::integrate::rk4_step;
use vehicle_models::models::{st, SingleTrack};
use vehicle_models::{Path, VehicleError, VehicleParams};

fn run() -> Result<(), VehicleError> {
    let params = VehicleParams::f1tenth();
    params.validate()?;
    let car = SingleTrack::try_new(params)?;
    let mut steering = SteeringActuator::new(SteeringConfig::from_params(&params))?;

    // Kinematic prediction: a steady 0.1 rad command turns the rear axle on
    // R = L / tan(delta) about (-l_r, R); the CoG (the ST reference point,
    // starting at the origin) is on the circle through it about that centre.
    let delta_cmd = 0.1_f64;
    let r_rear = params.wheelbase() / delta_cmd.tan();
    let centre = [-params.l_r, r_rear];
    let radius = r_rear.hypot(params.l_r);
    let start_angle = (-r_rear).atan2(params.l_r);
    let speed = 1.5; // m/s
    let circle = Path::circle(centre, radius, start_angle, true)?;

    // State at the CoG: [s_x, s_y, delta, v, psi, yaw_rate, beta].
    // Start in the kinematic steady state of that command.
    let mut x = SVector::<f64, 7>::zeros();
    let beta = (params.l_r * delta_cmd.tan() / params.wheelbase()).atan();
    x[st::V] = speed;
    x[st::DELTA] = delta_cmd;
    x[st::BETA] = beta;
    x[st::YAW_RATE] = speed * beta.cos() * delta_cmd.tan() / params.wheelbase();
    steering.reset(delta_cmd);
    let dt = 0.005; // s, 200 Hz plant
    let mut s_hint = None;
    println!("   t [s]    e_y [m]  e_psi [rad]  delta [rad]");
    for k in 0..=2000 {
        let rate = steering.rate_for_st(x[st::DELTA], delta_cmd, dt);
        steering.step(delta_cmd, dt);
        let u = SVector::<f64, 2>::new(rate, 0.0);
        if k % 200 == 0 {
            let pose = circle.project(x[st::SX], x[st::SY], x[st::PSI] + x[st::BETA], s_hint)?;
            s_hint = Some(pose.s);
            println!(
                "{:8.2} {:10.4} {:12.4} {:12.4}",
                k as f64 * dt,
                pose.e_y,
                pose.e_psi,
                x[st::DELTA]
            );
        }
        x = rk4_step(&car, &x, &u, dt);
    }
    println!(
        "Lateral tyre slip (CommonRoad ST) makes the car run outside the kinematic circle: e_y < 0 on this left turn."
    );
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
