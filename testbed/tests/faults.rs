//! Fault injection and the controlled safe stop (issue 16): every fault on the
//! straight and the curve ends with the car standing still inside its lane,
//! short glitches do not stop it, and the fault specs parse and validate.
#![allow(clippy::unwrap_used)]

use testbed::controllers::ControllerKind;
use testbed::faults::{
    FaultConfig, FaultWindow, FrameFault, SafeStopConfig, ServoFaultKind, StopReason, Supervisor,
};
use testbed::perception::PerceptionConfig;
use testbed::record::{LaneState, Run};
use testbed::scenario::{Scale, Scenario};
use testbed::sim::{run, SimConfig};

// ---------------------------------------------------------------------------
// specs, windows, servo model, supervisor (pure logic)
// ---------------------------------------------------------------------------

#[test]
fn specs_parse_into_the_documented_faults() {
    let f = FaultConfig::from_specs(&[
        "freeze:1:0.5",
        "blackout:2:1",
        "drop-burst:0.5:2:6",
        "latency:3:1:0.2",
        "servo-left:4",
    ])
    .unwrap();
    assert_eq!(
        f.frozen,
        Some(FaultWindow {
            start_s: 1.0,
            duration_s: 0.5
        })
    );
    assert_eq!(
        f.blackout,
        Some(FaultWindow {
            start_s: 2.0,
            duration_s: 1.0
        })
    );
    let b = f.drop_bursts.unwrap();
    assert_eq!((b.start_s, b.period_s, b.frames), (0.5, 2.0, 6));
    let l = f.latency_spike.unwrap();
    assert_eq!(
        (l.window.start_s, l.window.duration_s, l.extra_s),
        (3.0, 1.0, 0.2)
    );
    assert_eq!(f.servo.unwrap().kind, ServoFaultKind::SaturatedLeft);
    assert!(f.has_camera_faults() && !f.is_empty());
    let s = FaultConfig::from_specs(&["servo-stuck:0"]).unwrap();
    assert!(!s.has_camera_faults());
}

#[test]
fn bad_specs_are_errors_that_show_the_forms() {
    for bad in [
        "",
        "smoke:1:2",
        "freeze:1",
        "freeze:1:2:3",
        "blackout:-1:1",
        "blackout:1:0",
        "blackout:nan:1",
        "drop-burst:0:1:0",
        "drop-burst:0:1:2.5",
        "drop-burst:0:0:2",
        "latency:0:1:-0.1",
        "servo-left:inf",
    ] {
        let e = FaultConfig::from_specs(&[bad]).unwrap_err().to_string();
        assert!(
            e.contains("faults") || e.contains("--fault"),
            "{bad:?}: {e}"
        );
    }
    let e = FaultConfig::from_specs(&["smoke:1"])
        .unwrap_err()
        .to_string();
    assert!(e.contains("freeze:START:DURATION"), "{e}");
}

#[test]
fn frame_faults_follow_their_windows() {
    let f = FaultConfig::from_specs(&["blackout:1:0.5", "drop-burst:2:1:3", "freeze:4:1"]).unwrap();
    let p = 1.0 / 30.0;
    assert_eq!(f.frame(0.99, p), FrameFault::None);
    assert_eq!(f.frame(1.0, p), FrameFault::Black);
    assert_eq!(f.frame(1.49, p), FrameFault::Black);
    assert_eq!(f.frame(1.5, p), FrameFault::None);
    // Bursts of 3 frames every second from t = 2 s.
    let dropped: Vec<bool> = (0..60)
        .map(|k| f.frame(2.0 + k as f64 * p, p) == FrameFault::Dropped)
        .collect();
    assert_eq!(dropped.iter().filter(|d| **d).count(), 6);
    assert!(dropped[0] && dropped[1] && dropped[2] && !dropped[3]);
    assert!(dropped[30] && dropped[32] && !dropped[33]);
    assert_eq!(f.frame(4.5, p), FrameFault::Frozen);
    assert_eq!(f.extra_latency(4.5), 0.0);
}

#[test]
fn servo_faults_hold_or_ramp_at_the_rate_limit() {
    let stuck = FaultConfig::from_specs(&["servo-stuck:1"]).unwrap();
    let mut at = None;
    assert_eq!(stuck.servo_angle(0.5, 0.2, 0.1, 0.01, 0.4, &mut at), 0.2);
    assert_eq!(stuck.servo_angle(1.0, 0.2, 0.1, 0.01, 0.4, &mut at), 0.1);
    assert_eq!(stuck.servo_angle(2.0, -0.3, 0.15, 0.01, 0.4, &mut at), 0.1);
    let left = FaultConfig::from_specs(&["servo-left:0"]).unwrap();
    let mut at = None;
    assert!((left.servo_angle(0.1, -0.2, 0.0, 0.01, 0.4, &mut at) - 0.01).abs() < 1e-15);
    assert_eq!(left.servo_angle(0.1, -0.2, 0.395, 0.01, 0.4, &mut at), 0.4);
    let right = FaultConfig::from_specs(&["servo-right:0"]).unwrap();
    assert!((right.servo_angle(0.1, 0.3, 0.0, 0.02, 0.4, &mut at) + 0.02).abs() < 1e-15);
}

#[test]
fn a_predicted_lane_is_trusted_for_the_predicted_timeout_only() {
    let cfg = SafeStopConfig::default();
    assert!(cfg.predicted_timeout_s > cfg.lost_timeout_s);
    let mut s = Supervisor::new(cfg, 0.0);
    s.trusted(0.1, 0.1, 0.1); // the last measured lane
                              // Predicted lanes every 1/30 s keep the car going past lost_timeout_s ...
    let mut t = 0.1;
    while t + 1.0 / 30.0 < 0.1 + cfg.predicted_timeout_s - 0.01 {
        t += 1.0 / 30.0;
        assert!(s.is_fresh(t));
        s.predicted(t, t);
        assert!(s.update(t, t, true, 0.0, 0.0).is_none(), "{t}");
    }
    // ... but not past predicted_timeout_s after the last measured one.
    let t_stop = 0.1 + cfg.predicted_timeout_s + 0.01;
    s.predicted(t_stop, t_stop);
    let r = *s.update(t_stop, t_stop, true, 0.0, 0.0).unwrap();
    assert_eq!(r.reason, StopReason::LaneLost);
    assert!((r.t_onset_s - 0.1).abs() < 1e-12, "{r:?}");
}

#[test]
fn supervisor_stops_on_lane_timeout_and_servo_mismatch_only() {
    let cfg = SafeStopConfig::default();
    let mut s = Supervisor::new(cfg, 0.0);
    // Fresh detections every 1/30 s: no stop.
    for k in 1..30 {
        let t = k as f64 / 30.0;
        assert!(s.is_fresh(t));
        s.trusted(t, t, t);
        assert!(s.update(t, t, true, 0.1, 0.1).is_none());
    }
    // A frozen camera's repeated exposure is not fresh.
    assert!(!s.is_fresh(29.0 / 30.0));
    let t_last = 29.0 / 30.0;
    assert!(s
        .update(t_last + cfg.lost_timeout_s - 0.01, 1.2, true, 0.0, 0.0)
        .is_none());
    let r = *s
        .update(t_last + cfg.lost_timeout_s + 0.01, 1.3, true, 0.0, 0.0)
        .unwrap();
    assert_eq!(r.reason, StopReason::LaneLost);
    assert!((r.t_onset_s - t_last).abs() < 1e-12);
    assert!(!s.finish(1.5, 1.5, 0.5));
    assert!(s.finish(1.8, 1.6, 0.01));
    let r = *s.report().unwrap();
    assert!((r.blind_distance_m - (1.6 - t_last)).abs() < 1e-12);
    assert!((r.time_to_safe_stop_s.unwrap() - (1.8 - t_last)).abs() < 1e-12);

    // Truth perception (camera = false): no lane timeout; a short steering
    // deviation is no fault, a lasting one is.
    let mut s = Supervisor::new(cfg, 0.0);
    assert!(s.update(5.0, 5.0, false, 0.0, 0.0).is_none());
    assert!(s.update(5.01, 5.0, false, 0.2, 0.0).is_none());
    assert!(s.update(5.02, 5.0, false, 0.0, 0.0).is_none()); // back in line
    assert!(s.update(5.03, 5.0, false, 0.2, 0.0).is_none());
    let r = *s
        .update(5.03 + cfg.servo_mismatch_s, 5.1, false, 0.2, 0.0)
        .unwrap();
    assert_eq!(r.reason, StopReason::ServoFault);
    assert!((r.t_onset_s - 5.03).abs() < 1e-12);
    // Disabled: never.
    let mut s = Supervisor::new(
        SafeStopConfig {
            enabled: false,
            ..cfg
        },
        0.0,
    );
    assert!(s.update(100.0, 1.0, true, 1.0, 0.0).is_none());
}

#[test]
fn camera_faults_need_the_camera_and_configs_validate() {
    let truth = SimConfig {
        perception: PerceptionConfig::truth(),
        faults: FaultConfig::from_specs(&["blackout:1:1"]).unwrap(),
        ..SimConfig::default()
    };
    assert!(truth
        .validate()
        .unwrap_err()
        .to_string()
        .contains("camera perception"));
    let servo = SimConfig {
        perception: PerceptionConfig::truth(),
        faults: FaultConfig::from_specs(&["servo-left:1"]).unwrap(),
        ..SimConfig::default()
    };
    servo.validate().unwrap();
    let bad = SimConfig {
        safe_stop: SafeStopConfig {
            lost_timeout_s: 0.0,
            ..SafeStopConfig::default()
        },
        ..SimConfig::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("lost_timeout_s"));
}

// ---------------------------------------------------------------------------
// closed loop: each fault on the straight and the curve
// ---------------------------------------------------------------------------

/// Simulated time (s) at which the car, starting at the scenario's initial arc
/// length and driving its nominal speed, reaches the first point of the road
/// whose curvature exceeds half the maximum (the curve's entry).
fn time_to_curve(sc: &Scenario) -> f64 {
    let path = sc.path().unwrap();
    let (n, len) = (2000, path.length());
    let kmax = (0..=n)
        .map(|i| path.sample(len * i as f64 / n as f64).curvature.abs())
        .fold(0.0, f64::max);
    let s_entry = (0..=n)
        .map(|i| len * i as f64 / n as f64)
        .find(|&s| s > sc.initial.s && path.sample(s).curvature.abs() > 0.5 * kmax)
        .unwrap();
    (s_entry - sc.initial.s) / sc.speed.nominal()
}

/// Runs `faults` with the MPC and the camera in the loop, long enough to stop.
fn run_fault(name: &str, faults: &[String], t_end: f64) -> Run {
    let sc = Scenario::builtin(name, Scale::Tenth).unwrap();
    let cfg = SimConfig {
        perception: PerceptionConfig::camera(),
        duration_s: Some(t_end),
        faults: FaultConfig::from_specs(faults).unwrap(),
        ..SimConfig::default()
    };
    run(&sc, ControllerKind::Mpc, &cfg).unwrap()
}

/// The car stood still, by the supervisor's decision, without leaving its lane
/// (|e_y| of the CoG never above the departure threshold).
fn assert_stopped_in_lane(r: &Run, what: &str, reason: StopReason) {
    let ss = r
        .safe_stop
        .unwrap_or_else(|| panic!("{what}: no safe stop ({:?})", r.abort_reason));
    assert_eq!(ss.reason, reason, "{what}");
    let t_stop = ss
        .t_stopped_s
        .unwrap_or_else(|| panic!("{what}: still moving at the end"));
    assert!(!r.completed, "{what}");
    assert!(
        r.abort_reason
            .as_deref()
            .unwrap_or("")
            .contains("safe stop"),
        "{what}"
    );
    let max_ey = r.series.e_y.iter().fold(0.0_f64, |m, e| m.max(e.abs()));
    assert!(
        max_ey < r.departure_threshold_m,
        "{what}: |e_y| reached {max_ey:.3} m (threshold {:.3} m)",
        r.departure_threshold_m
    );
    let v_last = *r.series.v.last().unwrap();
    assert!(v_last < 0.2, "{what}: v = {v_last} m/s at the last row");
    // Metrics are consistent: standstill after the trigger, the trigger after
    // the onset, and the blind distance about what the speed profile covers.
    assert!(
        ss.t_onset_s <= ss.t_trigger_s && ss.t_trigger_s <= t_stop,
        "{what}: {ss:?}"
    );
    let v0 = 1.5; // the 1:10 scenarios' speed
    let ttss = ss.time_to_safe_stop_s.unwrap();
    assert!(
        ss.blind_distance_m > 0.0 && ss.blind_distance_m <= v0 * ttss + 1e-6,
        "{what}: {ss:?}"
    );
}

#[test]
fn lane_loss_faults_stop_the_car_in_its_lane_on_the_straight() {
    for spec in [
        "blackout:1.5:1",
        "freeze:1.5:1",
        "drop-burst:1.5:10:20",
        "latency:1.5:1:0.6",
    ] {
        let r = run_fault("straight", &[spec.to_string()], 3.5);
        assert_stopped_in_lane(&r, spec, StopReason::LaneLost);
        let ss = r.safe_stop.unwrap();
        // Triggered once the lane was missing for the timeout after the fault;
        // black frames leave the tracker predicting from odometry, which is
        // trusted for the longer predicted_timeout_s.
        let d = SafeStopConfig::default();
        let timeout = if spec.starts_with("blackout") {
            d.predicted_timeout_s
        } else {
            d.lost_timeout_s
        };
        assert!(ss.t_trigger_s >= 1.5 + timeout - 0.05, "{spec}: {ss:?}");
        assert!(ss.t_trigger_s <= 1.5 + timeout + 0.1, "{spec}: {ss:?}");
        if spec.starts_with("freeze") {
            assert!(r.series.lane.contains(&LaneState::Stale), "{spec}");
        }
    }
}

#[test]
fn lane_loss_faults_stop_the_car_in_its_lane_on_the_curve() {
    let sc = Scenario::builtin("curve", Scale::Tenth).unwrap();
    let t0 = time_to_curve(&sc) + 1.0; // well inside the arc
    for kind in [
        "blackout:{t}:1",
        "freeze:{t}:1",
        "drop-burst:{t}:10:20",
        "latency:{t}:1:0.6",
    ] {
        let spec = kind.replace("{t}", &format!("{t0:.2}"));
        let r = run_fault("curve", std::slice::from_ref(&spec), t0 + 2.0);
        assert_stopped_in_lane(&r, &spec, StopReason::LaneLost);
    }
}

#[test]
fn servo_faults_stop_the_car_in_its_lane() {
    let sc = Scenario::builtin("curve", Scale::Tenth).unwrap();
    // Stuck just before the curve entry (wheels straight while the road bends),
    // saturated on the arc; on the straight the car is still correcting its
    // initial 0.16 m offset at 0.3 s.
    let t_entry = time_to_curve(&sc);
    let cases = [
        ("straight", "servo-stuck:0.3".to_string()),
        ("straight", "servo-left:1.0".to_string()),
        ("straight", "servo-right:1.0".to_string()),
        ("curve", format!("servo-stuck:{:.2}", t_entry - 0.2)),
        ("curve", format!("servo-left:{:.2}", t_entry + 1.0)),
        ("curve", format!("servo-right:{:.2}", t_entry + 1.0)),
    ];
    for (name, spec) in cases {
        let t_fault: f64 = spec.split(':').nth(1).unwrap().parse().unwrap();
        let r = run_fault(name, std::slice::from_ref(&spec), t_fault + 3.0);
        assert_stopped_in_lane(&r, &format!("{name} {spec}"), StopReason::ServoFault);
    }
}

#[test]
fn short_glitches_do_not_stop_the_car() {
    // Bursts of 3 dropped frames (0.1 s) every second and a 0.1 s latency
    // spike stay below the 0.25 s lane timeout.
    let r = run_fault(
        "straight",
        &[
            "drop-burst:0.5:1:3".to_string(),
            "latency:2:0.5:0.1".to_string(),
        ],
        4.0,
    );
    assert!(r.safe_stop.is_none(), "{:?}", r.safe_stop);
    assert!(r.completed, "{:?}", r.abort_reason);
    assert_eq!(r.series.len(), 120);
}
