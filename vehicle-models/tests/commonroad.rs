//! The CommonRoad models against commonroad-vehicle-models 3.0.2.
//!
//! Reference values come from `scripts/fixtures/commonroad_models.py`, which
//! runs the package's own functions (and scipy `solve_ivp`, DOP853,
//! rtol = atol = 1e-12, for trajectories) and writes
//! `tests/data/commonroad_models.json`.
#![allow(clippy::unwrap_used)]

use nalgebra::SVector;
use serde_json::Value;
use vehicle_models::integrate::{dopri5, AdaptiveOptions};
use vehicle_models::models::{KinematicBicycle, KinematicBicycleCog, SingleTrack};
use vehicle_models::{Model, VehicleParams};

const FIXTURE: &str = include_str!("data/commonroad_models.json");

fn fixture() -> Value {
    serde_json::from_str(FIXTURE).unwrap()
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn sv<const N: usize>(v: &[f64]) -> SVector<f64, N> {
    assert_eq!(v.len(), N);
    SVector::<f64, N>::from_column_slice(v)
}

fn preset(id: u64) -> VehicleParams {
    match id {
        1 => VehicleParams::ford_escort(),
        2 => VehicleParams::bmw_320i(),
        3 => VehicleParams::vw_vanagon(),
        _ => panic!("unknown vehicle {id}"),
    }
}

/// `|a − b| ≤ tol · max(1, |b|)` for every component.
fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: length");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * y.abs().max(1.0),
            "{what}: component {i}: got {x}, expected {y} (diff {:e})",
            (x - y).abs()
        );
    }
}

#[test]
fn presets_equal_package_parameters() {
    let fx = fixture();
    for id in 1..=3u64 {
        let p = preset(id);
        let q = &fx["params"][id.to_string()];
        let g = |k: &str| q[k].as_f64().unwrap();
        let pairs = [
            (p.mass, g("m")),
            (p.yaw_inertia, g("I_z")),
            (p.l_f, g("a")),
            (p.l_r, g("b")),
            (p.cog_height, g("h_s")),
            (p.track_width, g("T_f")),
            (p.length, g("l")),
            (p.width, g("w")),
            (p.mu, g("mu")),
            (p.c_sf, g("C_Sf")),
            (p.c_sr, g("C_Sr")),
            (p.steer_min, g("steering_min")),
            (p.steer_max, g("steering_max")),
            (p.steer_rate_min, g("steering_v_min")),
            (p.steer_rate_max, g("steering_v_max")),
            (p.v_min, g("v_min")),
            (p.v_max, g("v_max")),
            (p.v_switch, g("v_switch")),
            (p.accel_max, g("a_max")),
        ];
        for (k, (mine, theirs)) in pairs.iter().enumerate() {
            assert!(
                (mine - theirs).abs() <= 1e-15 * theirs.abs(),
                "vehicle {id} field #{k}: {mine} vs {theirs}"
            );
        }
    }
}

/// The derivative test points of the package's `unit_tests/test_derivatives.py`
/// (vehicle 2, `u = [0.15, 0.63 g]`). The expected vectors are the
/// package's ground truth as printed in that file, and the package's output
/// stored by the fixture script.
#[test]
fn unit_test_points_ks_and_st() {
    let fx = fixture();
    let ut = &fx["unit_tests"];
    let u = sv::<2>(&vec_of(&ut["u"]));
    let p = VehicleParams::bmw_320i();

    let ks = KinematicBicycle::new(p);
    let x = sv::<5>(&vec_of(&ut["ks"]["x"]));
    let f = ks.derivatives(&x, &u);
    assert_close(
        f.as_slice(),
        &vec_of(&ut["ks"]["f"]),
        1e-12,
        "KS vs package",
    );
    let ks_gt = [
        16.347_593_593_425_02,
        0.481_931_488_601_312_1,
        0.15,
        5.146_442_410_233_975,
        0.240_142_657_862_762_9,
    ];
    assert_close(f.as_slice(), &ks_gt, 1e-12, "KS vs package unit test");

    let st = SingleTrack::new(p);
    let x = sv::<7>(&vec_of(&ut["st"]["x"]));
    let f = st.derivatives(&x, &u);
    assert_close(
        f.as_slice(),
        &vec_of(&ut["st"]["f"]),
        1e-12,
        "ST vs package",
    );
    let st_gt = [
        15.721_351_203_086_24,
        0.092_552_797_971_935_5,
        0.15,
        5.353_677_327_641_392,
        0.052_900_105_665_403_8,
        0.643_558_939_774_860_6,
        0.031_329_797_164_129_1,
    ];
    assert_close(f.as_slice(), &st_gt, 1e-12, "ST vs package unit test");
}

/// Random states/inputs for vehicles 1–3 (nominal, |v| < 0.1, saturating
/// inputs, states at the steering/speed limits): every derivative vector
/// equals the package's within 1e-12 (relative to max(1, |f|)).
#[test]
fn random_derivatives_match_package() {
    let fx = fixture();
    let cases = fx["derivatives"].as_array().unwrap();
    assert!(cases.len() >= 180);
    let mut counts = [0usize; 3];
    for (k, c) in cases.iter().enumerate() {
        let p = preset(c["vehicle"].as_u64().unwrap());
        let x = vec_of(&c["x"]);
        let u = sv::<2>(&vec_of(&c["u"]));
        let f_ref = vec_of(&c["f"]);
        let what = format!("case {k} ({} {})", c["model"], c["kind"]);
        match c["model"].as_str().unwrap() {
            "ks" => {
                let f = KinematicBicycle::new(p).derivatives(&sv::<5>(&x), &u);
                assert_close(f.as_slice(), &f_ref, 1e-12, &what);
                counts[0] += 1;
            }
            "ks_cog" => {
                let f = KinematicBicycleCog::new(p).derivatives(&sv::<5>(&x), &u);
                assert_close(f.as_slice(), &f_ref, 1e-12, &what);
                counts[1] += 1;
            }
            "st" => {
                let f = SingleTrack::new(p).derivatives(&sv::<7>(&x), &u);
                assert_close(f.as_slice(), &f_ref, 1e-12, &what);
                counts[2] += 1;
            }
            m => panic!("unknown model {m}"),
        }
    }
    assert!(counts.iter().all(|&n| n >= 60), "{counts:?}");
}

fn opts() -> AdaptiveOptions {
    AdaptiveOptions {
        rtol: 1e-12,
        atol: 1e-12,
        h_max: 0.01,
        ..AdaptiveOptions::default()
    }
}

/// Constant-input trajectories: our Dormand–Prince integration of our models
/// equals scipy's DOP853 integration of the package's models within 1e-6.
#[test]
fn trajectories_match_package() {
    let fx = fixture();
    let cases = fx["trajectories"].as_array().unwrap();
    assert!(cases.len() >= 10);
    for c in cases {
        let p = preset(c["vehicle"].as_u64().unwrap());
        let x0 = vec_of(&c["x0"]);
        let u = sv::<2>(&vec_of(&c["u"]));
        let t_end = c["t_end"].as_f64().unwrap();
        let x_ref = vec_of(&c["x_end"]);
        let name = c["name"].as_str().unwrap();
        match c["model"].as_str().unwrap() {
            "ks" => {
                let x =
                    dopri5(&KinematicBicycle::new(p), &sv::<5>(&x0), &u, t_end, &opts()).unwrap();
                assert_close(x.as_slice(), &x_ref, 1e-6, name);
            }
            "st" => {
                let x = dopri5(&SingleTrack::new(p), &sv::<7>(&x0), &u, t_end, &opts()).unwrap();
                assert_close(x.as_slice(), &x_ref, 1e-6, name);
            }
            m => panic!("unknown model {m}"),
        }
    }
}

/// §11 of the CommonRoad vehicle-models document (vehicle 2, v0 = 15 m/s,
/// v_δ = 0.15 rad/s, a = 0, all other initial states zero) at t = 1 s.
#[test]
fn section_11_scenario() {
    let p = VehicleParams::bmw_320i();
    let u = SVector::<f64, 2>::new(0.15, 0.0);
    let x0 = SVector::<f64, 5>::new(0.0, 0.0, 0.0, 15.0, 0.0);
    let x = dopri5(&KinematicBicycle::new(p), &x0, &u, 1.0, &opts()).unwrap();
    let ks_ref = [14.7155507624, 2.1563531036, 0.15, 15.0, 0.4378760835];
    assert_close(x.as_slice(), &ks_ref, 1e-6, "KS §11");

    let x0 = SVector::<f64, 7>::from([0.0, 0.0, 0.0, 15.0, 0.0, 0.0, 0.0]);
    let x = dopri5(&SingleTrack::new(p), &x0, &u, 1.0, &opts()).unwrap();
    let st_ref = [
        14.7626395879,
        1.9598580417,
        0.15,
        15.0,
        0.3798144736,
        0.8118316049,
        0.0245937333,
    ];
    assert_close(x.as_slice(), &st_ref, 1e-6, "ST §11");
}

/// The package's `test_zeroInitialVelocity` for ST and KS: a rolling car at
/// v = 0 with zero input stays exactly at rest, and braking at −0.7 g from
/// rest drives backwards to v = −6.867 m/s, s_x = −3.4335 m at t = 1 s
/// (acceleration constraints inactive, low-speed branch of ST at the start).
#[test]
fn zero_initial_velocity() {
    let p = VehicleParams::bmw_320i();
    let st = SingleTrack::new(p);
    let ks = KinematicBicycle::new(p);
    let x0 = SVector::<f64, 7>::zeros();
    let x0_ks = SVector::<f64, 5>::zeros();
    let zero = SVector::<f64, 2>::zeros();
    assert_eq!(dopri5(&st, &x0, &zero, 1.0, &opts()).unwrap(), x0);
    assert_eq!(dopri5(&ks, &x0_ks, &zero, 1.0, &opts()).unwrap(), x0_ks);

    let u = SVector::<f64, 2>::new(0.0, -0.7 * 9.81);
    let st_gt = [-3.4335, 0.0, 0.0, -6.867, 0.0, 0.0, 0.0];
    let x = dopri5(&st, &x0, &u, 1.0, &opts()).unwrap();
    assert_close(x.as_slice(), &st_gt, 1e-8, "ST braking from rest");
    let x = dopri5(&ks, &x0_ks, &u, 1.0, &opts()).unwrap();
    assert_close(x.as_slice(), &st_gt[..5], 1e-8, "KS braking from rest");
}
