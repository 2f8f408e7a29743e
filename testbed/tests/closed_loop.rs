//! Closed-loop properties of the testbed (issue #5): every controller
//! converges on the straight road from an offset without leaving the lane
//! (ground truth and camera), runs are deterministic for a seed, and MPC
//! completes the lane change and the curve at nominal speed with both
//! perceptions without a lane departure.
#![allow(clippy::unwrap_used)]

use testbed::controllers::ControllerKind;
use testbed::perception::{CameraConfig, PerceptionConfig, Renderer, TruthConfig};
use testbed::record::{LaneState, Run};
use testbed::scenario::{Scale, Scenario};
use testbed::sim::{run, SimConfig};

fn cfg(perception: PerceptionConfig, duration: Option<f64>) -> SimConfig {
    SimConfig {
        perception,
        duration_s: duration,
        ..SimConfig::default()
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn describe(r: &Run) -> String {
    let e = &r.series.e_y;
    format!(
        "{} {} {}: rows {} completed {} max|e_y| {:.4} (threshold {:.4}) final {:.4} {:?}",
        r.scenario,
        r.perception,
        r.controller,
        e.len(),
        r.completed,
        max_abs(e),
        r.departure_threshold_m,
        e.last().copied().unwrap_or(f64::NAN),
        r.abort_reason
    )
}

/// Converged: over the last 2 s |e_y| stays below 5 % of the initial offset
/// (8 mm at 1:10) and the lane was never left.
fn check_converged(r: &Run, e0: f64, fails: &mut Vec<String>) {
    let e = &r.series.e_y;
    let tail = &e[e.len().saturating_sub(60)..];
    println!("{}", describe(r));
    if !r.completed || max_abs(e) >= r.departure_threshold_m || max_abs(tail) > 0.05 * e0.abs() {
        fails.push(format!("{} tail {:.4}", describe(r), max_abs(tail)));
    }
}

#[test]
fn straight_every_controller_converges_with_truth() {
    let sc = Scenario::builtin("straight", Scale::Tenth).unwrap();
    assert!(
        sc.initial.e_y.abs() > 0.1,
        "the scenario starts off the centre"
    );
    let mut fails = Vec::new();
    for kind in ControllerKind::ALL {
        let r = run(&sc, kind, &cfg(PerceptionConfig::truth(), Some(12.0))).unwrap();
        check_converged(&r, sc.initial.e_y, &mut fails);
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

#[test]
fn straight_every_controller_converges_with_camera() {
    let sc = Scenario::builtin("straight", Scale::Tenth).unwrap();
    let mut fails = Vec::new();
    for kind in ControllerKind::ALL {
        let r = run(&sc, kind, &cfg(PerceptionConfig::camera(), Some(10.0))).unwrap();
        let frames = r
            .series
            .lane
            .iter()
            .filter(|l| **l != LaneState::NoFrame)
            .count();
        let ok = r
            .series
            .lane
            .iter()
            .filter(|l| **l == LaneState::Ok)
            .count();
        assert_eq!(
            frames,
            r.series.len(),
            "30 Hz camera at 30 Hz control: a frame every period"
        );
        assert!(
            ok as f64 >= 0.95 * frames as f64,
            "{kind}: lane Ok on {ok} of {frames} frames"
        );
        check_converged(&r, sc.initial.e_y, &mut fails);
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

#[test]
fn same_seed_same_run_other_seed_other_noise() {
    let sc = Scenario::builtin("straight", Scale::Tenth).unwrap();
    let noisy = PerceptionConfig::Truth(TruthConfig {
        noise_e_y_std_m: 0.01,
        noise_e_psi_std_rad: 0.01,
        latency_s: 0.05,
    });
    let a = run(&sc, ControllerKind::Mpc, &cfg(noisy.clone(), Some(4.0))).unwrap();
    let b = run(&sc, ControllerKind::Mpc, &cfg(noisy.clone(), Some(4.0))).unwrap();
    let c = run(
        &sc,
        ControllerKind::Mpc,
        &SimConfig {
            seed: 1,
            ..cfg(noisy, Some(4.0))
        },
    )
    .unwrap();
    assert_eq!(a.series.e_y, b.series.e_y);
    assert_eq!(a.series.steer, b.series.steer);
    assert_eq!(a.series.x, b.series.x);
    assert_ne!(a.series.e_y, c.series.e_y, "another seed draws other noise");

    // The camera (sensor noise, frame drops) is deterministic too.
    let cam = PerceptionConfig::Camera(CameraConfig {
        drop_probability: 0.2,
        sensor_noise_std: 4.0,
        ..CameraConfig::default()
    });
    let a = run(&sc, ControllerKind::Pid, &cfg(cam.clone(), Some(2.0))).unwrap();
    let b = run(&sc, ControllerKind::Pid, &cfg(cam, Some(2.0))).unwrap();
    assert_eq!(a.series.e_y, b.series.e_y);
    assert_eq!(a.series.lane, b.series.lane);
    let dropped = a
        .series
        .lane
        .iter()
        .filter(|l| **l == LaneState::NoFrame)
        .count();
    assert!(
        (3..=25).contains(&dropped),
        "about 20 % of 60 frames dropped, got {dropped}"
    );
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// MPC completes both roads with truth, with the camera and with the camera
/// drawn by the fast renderer; the fast renderer's run is another draw of
/// the same frames (its perceived offsets differ), and its lateral RMSE is
/// the reference renderer's to within 25 % + 0.5 mm.
#[test]
fn mpc_completes_lane_change_and_curve_with_both_perceptions() {
    let mut fails = Vec::new();
    let fast = PerceptionConfig::Camera(CameraConfig {
        renderer: Renderer::Fast,
        ..CameraConfig::default()
    });
    for name in ["lane-change", "curve"] {
        let sc = Scenario::builtin(name, Scale::Tenth).unwrap();
        let mut runs = Vec::new();
        for p in [
            PerceptionConfig::truth(),
            PerceptionConfig::camera(),
            fast.clone(),
        ] {
            let r = run(&sc, ControllerKind::Mpc, &cfg(p, None)).unwrap();
            println!("{}", describe(&r));
            let end = r.series.s.last().copied().unwrap_or(0.0);
            // The run reached the end of the road (the sim stops 6 lane widths before it).
            let reached = end >= r.path_length_m - 7.0 * r.lane_width_m;
            if !r.completed || !reached || max_abs(&r.series.e_y) >= r.departure_threshold_m {
                fails.push(format!("{} reached end {reached}", describe(&r)));
            }
            runs.push(r);
        }
        let (reference, fast) = (&runs[1], &runs[2]);
        assert_ne!(
            reference.series.e_y_perceived, fast.series.e_y_perceived,
            "{name}: the fast renderer draws other frames"
        );
        let (a, b) = (rms(&reference.series.e_y), rms(&fast.series.e_y));
        if (a - b).abs() > 0.25 * a + 5e-4 {
            fails.push(format!("{name}: RMSE reference {a:.5} m, fast {b:.5} m"));
        }
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

#[test]
fn bad_config_is_an_error_not_a_panic() {
    let sc = Scenario::builtin("straight", Scale::Tenth).unwrap();
    for bad in [
        SimConfig {
            control_rate_hz: 0.0,
            ..SimConfig::default()
        },
        SimConfig {
            plant_rate_hz: 50.0,
            ..SimConfig::default()
        },
        SimConfig {
            speed: Some(f64::NAN),
            ..SimConfig::default()
        },
        SimConfig {
            perception: PerceptionConfig::Camera(CameraConfig {
                drop_probability: 1.0,
                ..CameraConfig::default()
            }),
            ..SimConfig::default()
        },
        SimConfig {
            perception: PerceptionConfig::Truth(TruthConfig {
                latency_s: -1.0,
                ..TruthConfig::default()
            }),
            ..SimConfig::default()
        },
    ] {
        let e = run(&sc, ControllerKind::Mpc, &bad).unwrap_err();
        assert!(e.to_string().contains("must"), "{e}");
    }
    let mut broken = sc.clone();
    broken.centerline.truncate(1);
    assert!(run(&broken, ControllerKind::Pid, &SimConfig::default()).is_err());
    assert!(ControllerKind::parse("mcp").is_err());
    assert_eq!(
        ControllerKind::parse("Pure_Pursuit").unwrap(),
        ControllerKind::PurePursuit
    );
}

/// Sizes inside the ranges `validate` checks that would ask for more memory
/// than exists are configuration errors, not allocation panics (found by the
/// Python bindings' fuzzing: a 1e12 s truth latency).
#[test]
fn oversized_runs_are_config_errors_not_panics() {
    use testbed::TestbedError;
    let sc = Scenario::builtin("straight", Scale::Tenth).unwrap();
    let huge_latency = SimConfig {
        perception: PerceptionConfig::Truth(TruthConfig {
            latency_s: 1e12,
            ..TruthConfig::default()
        }),
        ..SimConfig::default()
    };
    let long = SimConfig {
        duration_s: Some(1e9),
        ..SimConfig::default()
    };
    let fast_plant = SimConfig {
        plant_rate_hz: 1e9,
        ..SimConfig::default()
    };
    for cfg in [huge_latency, long, fast_plant] {
        let e = run(&sc, ControllerKind::Pid, &cfg).unwrap_err();
        assert!(matches!(e, TestbedError::InvalidConfig(_)), "{e}");
    }
}
