//! Metric functions against hand-computed series.
#![allow(clippy::unwrap_used)]

use approx::assert_relative_eq;
use testbed::experiment::pool;
use testbed::metrics::{
    count_excursions, lane_departures, max_abs, percentile, rms, rms_rate, rms_yaw_accel, rmse,
    summarize, total_variation, Summary,
};
use testbed::record::{LaneState, Run, TimeSeries};

/// A run with the given columns; the others are zero / truth.
fn run_with(t: &[f64], e_y: &[f64], yaw_rate: &[f64], steer_cmd: &[f64]) -> Run {
    let n = t.len();
    let ts = TimeSeries {
        t: t.to_vec(),
        x: t.to_vec(),
        y: vec![0.0; n],
        yaw: vec![0.0; n],
        v: vec![1.0; n],
        steer: steer_cmd.to_vec(),
        steer_cmd: steer_cmd.to_vec(),
        yaw_rate: yaw_rate.to_vec(),
        s: t.to_vec(),
        e_y: e_y.to_vec(),
        e_psi: vec![0.0; n],
        e_y_perceived: vec![f64::NAN; n],
        lane: vec![LaneState::Truth; n],
        solve_status: vec!["Solved".into(); n],
        step_time_us: vec![10.0; n],
        perception_time_us: vec![f64::NAN; n],
        ..TimeSeries::default()
    };
    Run {
        scenario: "hand".into(),
        controller: "mpc".into(),
        perception: "truth".into(),
        renderer: None,
        speed_mps: 1.0,
        seed: 0,
        lane_width_m: 0.8,
        car_width_m: 0.3,
        departure_threshold_m: 0.25,
        departure_profile: Vec::new(),
        path_length_m: 10.0,
        completed: true,
        abort_reason: None,
        series: ts,
        reference: vec![[0.0, 0.0], [10.0, 0.0]],
        safe_stop: None,
    }
}

#[test]
fn rms_and_rmse_by_hand() {
    // sqrt((9 + 16) / 2) = sqrt(12.5)
    assert_relative_eq!(rms(&[3.0, -4.0]), 12.5f64.sqrt(), epsilon = 1e-15);
    // the NaN is skipped: same two samples
    assert_relative_eq!(rms(&[3.0, f64::NAN, -4.0]), 12.5f64.sqrt(), epsilon = 1e-15);
    assert!(rms(&[]).is_nan());
    assert!(rms(&[f64::NAN, f64::INFINITY]).is_nan());
    // differences 0, 1, 2: sqrt((0 + 1 + 4) / 3)
    assert_relative_eq!(
        rmse(&[1.0, 2.0, 3.0], &[1.0, 1.0, 1.0]),
        (5.0f64 / 3.0).sqrt(),
        epsilon = 1e-15
    );
    // the pair with a NaN reference is skipped: differences 0 and 2
    assert_relative_eq!(
        rmse(&[1.0, 2.0, 3.0], &[1.0, f64::NAN, 1.0]),
        2.0f64.sqrt(),
        epsilon = 1e-15
    );
    assert!(rmse(&[1.0, 2.0], &[1.0]).is_nan());
}

#[test]
fn max_abs_by_hand() {
    assert_eq!(max_abs(&[1.0, -3.0, 2.0, f64::NAN]), 3.0);
    assert_eq!(max_abs(&[-0.5]), 0.5);
    assert!(max_abs(&[]).is_nan());
}

#[test]
fn total_variation_by_hand() {
    // |1−0| + |−1−1| + |−1−(−1)| + |2−(−1)| = 1 + 2 + 0 + 3
    assert_eq!(total_variation(&[0.0, 1.0, -1.0, -1.0, 2.0]), 6.0);
    // a constant signal has none; a single sample has none
    assert_eq!(total_variation(&[0.3; 5]), 0.0);
    assert_eq!(total_variation(&[1.0]), 0.0);
    // pairs touching the NaN are skipped: only |4 − 3|
    assert_eq!(total_variation(&[0.0, f64::NAN, 3.0, 4.0]), 1.0);
}

#[test]
fn rms_rate_by_hand() {
    // rates (2−0)/1 = 2, (2−2)/2 = 0, (5−2)/1 = 3: sqrt((4 + 0 + 9) / 3)
    let x = [0.0, 2.0, 2.0, 5.0];
    let t = [0.0, 1.0, 3.0, 4.0];
    assert_relative_eq!(rms_rate(&x, &t), (13.0f64 / 3.0).sqrt(), epsilon = 1e-15);
    // a repeated time is skipped: rates 1 and 1
    assert_relative_eq!(
        rms_rate(&[0.0, 1.0, 5.0, 6.0], &[0.0, 1.0, 1.0, 2.0]),
        1.0,
        epsilon = 1e-15
    );
    assert!(rms_rate(&[1.0], &[0.0]).is_nan());
    assert!(rms_rate(&[1.0, 2.0], &[0.0]).is_nan());
}

#[test]
fn yaw_acceleration_of_a_ramp_and_a_sine() {
    // yaw rate 0.3 t rad/s: the yaw acceleration is 0.3 rad/s² everywhere.
    let t: Vec<f64> = (0..100).map(|i| i as f64 / 30.0).collect();
    let r: Vec<f64> = t.iter().map(|t| 0.3 * t).collect();
    assert_relative_eq!(rms_yaw_accel(&r, &t), 0.3, epsilon = 1e-12);
    // yaw rate A sin(ωt) over whole periods: the acceleration is Aω cos(ωt),
    // RMS Aω/√2 (forward differences at 1 kHz: within 1e-4 relative).
    let (a, w) = (0.2, 2.0 * std::f64::consts::PI);
    let t: Vec<f64> = (0..=3000).map(|i| i as f64 / 1000.0).collect();
    let r: Vec<f64> = t.iter().map(|t| a * (w * t).sin()).collect();
    assert_relative_eq!(
        rms_yaw_accel(&r, &t),
        a * w / 2.0f64.sqrt(),
        max_relative = 1e-4
    );
}

#[test]
fn percentile_by_hand() {
    let x = [4.0, 1.0, 3.0, 2.0];
    // sorted 1 2 3 4; p50: rank 1.5 → 2.5; p99: rank 2.97 → 3.97 (numpy: 3.97)
    assert_relative_eq!(percentile(&x, 50.0), 2.5, epsilon = 1e-15);
    assert_relative_eq!(percentile(&x, 99.0), 3.97, epsilon = 1e-12);
    assert_eq!(percentile(&x, 0.0), 1.0);
    assert_eq!(percentile(&x, 100.0), 4.0);
    // NaNs are skipped
    assert_relative_eq!(
        percentile(&[f64::NAN, 10.0, 20.0, 30.0], 50.0),
        20.0,
        epsilon = 1e-15
    );
    assert_eq!(percentile(&[7.0], 99.0), 7.0);
    assert!(percentile(&[], 50.0).is_nan());
    assert!(percentile(&[f64::NAN], 50.0).is_nan());
    assert!(percentile(&x, 101.0).is_nan());
    assert!(percentile(&x, f64::NAN).is_nan());
}

#[test]
fn excursions_are_rising_edges() {
    // above 0.25 at indices 1–2, 4 and 6: three excursions
    let x = [0.0, 0.3, 0.4, 0.1, -0.5, 0.2, 0.3];
    assert_eq!(count_excursions(&x, 0.25), 3);
    // starting outside counts once; equal to the threshold is inside
    assert_eq!(count_excursions(&[0.5, 0.6, 0.1], 0.25), 1);
    assert_eq!(count_excursions(&[0.25, -0.25], 0.25), 0);
    assert_eq!(count_excursions(&[], 0.25), 0);
    // a NaN sample is inside: two excursions around it
    assert_eq!(count_excursions(&[0.3, f64::NAN, 0.3], 0.25), 2);
}

#[test]
fn summarize_a_hand_made_run() {
    let t = [0.0, 0.5, 1.0, 1.5];
    let e_y = [0.3, -0.1, 0.1, -0.3];
    let yaw_rate = [0.0, 0.1, 0.1, 0.0];
    let steer = [0.0, 0.02, -0.02, 0.0];
    let mut run = run_with(&t, &e_y, &yaw_rate, &steer);
    run.series.e_psi = vec![0.1, 0.0, 0.0, -0.1];
    run.series.step_time_us = vec![f64::NAN, 10.0, 20.0, 30.0];
    run.series.perception_time_us = vec![f64::NAN, 100.0, f64::NAN, 300.0];
    run.series.lane = vec![
        LaneState::Ok,
        LaneState::Lost,
        LaneState::NoFrame,
        LaneState::Lost,
    ];
    let s = summarize(&run);
    assert_eq!(s.name, "mpc");
    // sqrt((0.09 + 0.01 + 0.01 + 0.09) / 4) = sqrt(0.05)
    assert_relative_eq!(s.rmse_lateral_m, 0.05f64.sqrt(), epsilon = 1e-15);
    assert_relative_eq!(s.max_abs_lateral_m, 0.3, epsilon = 1e-15);
    // sqrt((0.01 + 0.01) / 4)
    assert_relative_eq!(s.rmse_heading_rad, 0.005f64.sqrt(), epsilon = 1e-15);
    // sqrt((0.01 + 0.01) / 4)
    assert_relative_eq!(s.rms_yaw_rate_radps, 0.005f64.sqrt(), epsilon = 1e-15);
    // yaw accelerations 0.2, 0, −0.2 rad/s²: sqrt(0.08 / 3)
    assert_relative_eq!(
        s.rms_yaw_accel_radps2,
        (0.08f64 / 3.0).sqrt(),
        epsilon = 1e-14
    );
    // 0.02 + 0.04 + 0.02
    assert_relative_eq!(s.steering_tv_rad, 0.08, epsilon = 1e-15);
    // steering rates 0.04, −0.08, 0.04 rad/s: sqrt(0.0096 / 3)
    assert_relative_eq!(
        s.rms_steer_rate_radps,
        (0.0096f64 / 3.0).sqrt(),
        epsilon = 1e-14
    );
    // |e_y| > 0.25 at the first and last sample
    assert_eq!(s.lane_departures, 2);
    assert_eq!(lane_departures(&run), 2);
    assert!(s.completed);
    // step times without the NaN: 10 20 30 → p50 20, p99 rank 1.98 → 29.8
    assert_relative_eq!(s.step_time_us_p50, 20.0, epsilon = 1e-12);
    assert_relative_eq!(s.step_time_us_p99, 29.8, epsilon = 1e-12);
    // perception times 100, 300 → p50 200, p99 298
    assert_relative_eq!(s.perception_time_us_p50, 200.0, epsilon = 1e-12);
    assert_relative_eq!(s.perception_time_us_p99, 298.0, epsilon = 1e-12);
    assert_relative_eq!(s.duration_s, 1.5, epsilon = 1e-15);
    assert_eq!(s.samples, 4);
    assert_eq!(s.lane_lost_periods, 2);
    assert_eq!(s.abort_reason, None);
}

#[test]
fn summarize_an_empty_run_is_nan_not_a_panic() {
    let run = run_with(&[], &[], &[], &[]);
    let s = summarize(&run);
    assert!(s.rmse_lateral_m.is_nan());
    assert!(s.max_abs_lateral_m.is_nan());
    assert!(s.rms_yaw_accel_radps2.is_nan());
    assert!(s.duration_s.is_nan());
    assert_eq!(s.steering_tv_rad, 0.0);
    assert_eq!(s.lane_departures, 0);
    assert_eq!(s.samples, 0);
}

#[test]
fn summary_of_runs_checks_that_they_belong_together() {
    let a = run_with(&[0.0, 1.0], &[0.0, 0.1], &[0.0, 0.0], &[0.0, 0.0]);
    let mut b = a.clone();
    b.controller = "pid".into();
    let s = Summary::from_runs(&[a.clone(), b.clone()], Some(0.0)).unwrap();
    assert_eq!(s.scenario, "hand");
    assert_eq!(s.perception, "truth");
    assert_eq!(s.speed_mps, 1.0);
    assert_eq!(s.schema_version, testbed::metrics::SCHEMA_VERSION);
    let names: Vec<&str> = s.controllers.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["mpc", "pid"]);
    assert_eq!(s.controller("pid").unwrap().name, "pid");
    assert!(s.controller("lqr").is_none());

    assert!(Summary::from_runs(&[], None).is_err());
    let mut c = b.clone();
    c.scenario = "other".into();
    assert!(Summary::from_runs(&[a.clone(), c], None).is_err());
    let mut d = b.clone();
    d.speed_mps = 2.0;
    assert!(Summary::from_runs(&[a.clone(), d], None).is_err());
    // Camera runs drawn by different renderers: the error names both.
    let (mut e, mut f) = (a, b);
    (e.perception, f.perception) = ("camera".into(), "camera".into());
    (e.renderer, f.renderer) = (Some("reference".into()), Some("fast".into()));
    let err = Summary::from_runs(&[e, f], None).unwrap_err().to_string();
    assert!(
        err.contains("camera:reference") && err.contains("camera:fast"),
        "{err}"
    );
}

#[test]
fn pooled_summary_equals_metrics_of_the_concatenated_series() {
    let t1 = [0.0, 0.5, 1.0];
    let t2 = [0.0, 0.25, 0.5, 0.75];
    let a = run_with(&t1, &[0.1, 0.2, -0.3], &[0.0, 0.2, 0.1], &[0.0, 0.1, 0.0]);
    let b = run_with(
        &t2,
        &[0.4, 0.0, 0.0, 0.1],
        &[0.3, 0.3, 0.0, -0.1],
        &[0.0, -0.1, 0.1, 0.1],
    );
    let (sa, sb) = (summarize(&a), summarize(&b));
    let p = pool(&[&sa, &sb]).unwrap();

    let e: Vec<f64> = a.series.e_y.iter().chain(&b.series.e_y).copied().collect();
    assert_relative_eq!(p.rmse_lateral_m, rms(&e), epsilon = 1e-15);
    let r: Vec<f64> = a
        .series
        .yaw_rate
        .iter()
        .chain(&b.series.yaw_rate)
        .copied()
        .collect();
    assert_relative_eq!(p.rms_yaw_rate_radps, rms(&r), epsilon = 1e-15);
    // rates of each run, pooled: (0.4, −0.2) and (0, −1.2, −0.4) rad/s²
    let accel = [0.4, -0.2, 0.0, -1.2, -0.4];
    assert_relative_eq!(p.rms_yaw_accel_radps2, rms(&accel), epsilon = 1e-14);
    assert_relative_eq!(p.max_abs_lateral_m, 0.4, epsilon = 1e-15);
    assert_relative_eq!(p.steering_tv_rad, 0.2 + 0.3, epsilon = 1e-15);
    assert_eq!(p.samples, 7);
    assert_eq!(p.lane_departures, sa.lane_departures + sb.lane_departures);
    assert!(p.step_time_us_p50.is_nan());
    assert!(pool(&[]).is_err());
}

#[test]
fn departures_follow_the_gate_profile_along_s() {
    // |e_y| = 0.1 everywhere: inside the constant 0.25 m threshold, but the
    // profile narrows to 0.05 m between s = 4 and s = 6 (linear from s = 3 to 4
    // and 6 to 7), so rows at s = 4, 5, 6 are out: one departure.
    let t: Vec<f64> = (0..11).map(f64::from).collect();
    let e = vec![0.1; 11];
    let z = vec![0.0; 11];
    let mut r = run_with(&t, &e, &z, &z);
    r.series.s = t.clone();
    assert_eq!(lane_departures(&r), 0);
    r.departure_profile = vec![(3.0, 0.25), (4.0, 0.05), (6.0, 0.05), (7.0, 0.25)];
    assert_eq!(lane_departures(&r), 1);
    // s = 3.5 interpolates to 0.15 > 0.1: still inside there.
    r.series.s = vec![0.0, 3.5, 3.5, 5.0, 8.0, 5.0, 9.0, 9.0, 9.0, 9.0, 9.0];
    assert_eq!(
        lane_departures(&r),
        2,
        "out at s = 5 twice, back inside between"
    );
}
