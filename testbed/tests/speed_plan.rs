//! The speed plan against analytic truth: the curve speed √(a_y R) on a
//! circle, the braking parabola v² = v_b² + 2 a (s_b − s) before a bend, the
//! steering-rate limit in a clothoid, and the limits on generated roads.
#![allow(clippy::unwrap_used)]

use testbed::roads::{generate, RoadGenConfig, RoadKind};
use testbed::scenario::{Scale, Scenario, ScenarioFile, SpeedProfile};
use testbed::speed_plan::{PlanTarget, SpeedPlan};
use vehicle_models::{Path, VehicleParams};

const G: f64 = 9.81;

fn table(p: &SpeedProfile) -> &[(f64, f64)] {
    match p {
        SpeedProfile::Table(t) => t,
        SpeedProfile::Constant(_) => panic!("a plan is a table"),
    }
}

#[test]
fn a_circle_is_driven_at_the_friction_limited_curve_speed() {
    let car = VehicleParams::f1tenth();
    for r in [1.5, 4.0, 20.0] {
        let path = Path::circle([0.0, 0.0], r, 0.0, true).unwrap();
        let plan = SpeedPlan {
            target: 10.0.into(),
            ..SpeedPlan::default()
        };
        let p = plan.plan(&path, &car).unwrap();
        // 40 % of mu g, mu = 1.0489 (the f1tenth preset).
        let want = (0.4 * 1.0489 * G * r).sqrt();
        for i in 0..100 {
            let s = path.length() * i as f64 / 100.0;
            assert!(
                (p.at(s) - want).abs() < 1e-9,
                "R {r}: {} vs {want}",
                p.at(s)
            );
        }
        // Below the limit the wish is kept.
        let slow = SpeedPlan {
            target: (0.5 * want).into(),
            ..SpeedPlan::default()
        };
        let p = slow.plan(&path, &car).unwrap();
        assert!((p.at(1.0) - 0.5 * want).abs() < 1e-12);
    }
}

/// A 40 m straight into a 1 m clothoid and a 2 m-radius arc (curvature file road).
fn straight_into_bend() -> Scenario {
    let toml = r#"
kind = "road"
name = "brake"
scale = "tenth"
curvature = [[0, 0], [40, 0], [41, 0.5], [56, 0.5]]
speed = 1.0
"#;
    Scenario::from_toml_str(toml).unwrap()
}

#[test]
fn braking_before_a_bend_follows_the_constant_deceleration_parabola() {
    let sc = straight_into_bend();
    let path = sc.path().unwrap();
    let car = sc.vehicle();
    let plan = SpeedPlan {
        target: 6.0.into(),
        lead_s: 0.0,
        decel_max: 1.2,
        accel_max: 0.8,
        ..SpeedPlan::default()
    };
    let p = plan.plan(&path, &car).unwrap();
    let v_arc = (0.4 * car.mu * G / 0.5).sqrt();
    // In the arc: the curve speed.
    assert!(
        (p.at(52.0) - v_arc).abs() < 1e-3 * v_arc,
        "{} vs {v_arc}",
        p.at(52.0)
    );
    // On the straight, where braking is active, v² falls linearly with
    // slope 2 a_dec (the table is exact at its points; take two far apart).
    let v40 = p.at(40.0);
    assert!(v40 < 6.0 - 1.0, "no braking before the clothoid: {v40}");
    let mut checked = 0;
    for s in [28.0, 32.0, 34.0, 36.0, 38.0] {
        let v = p.at(s);
        if v < 6.0 - 1e-6 {
            checked += 1;
            let slope = (v * v - v40 * v40) / (40.0 - s);
            assert!(
                (slope - 2.0 * 1.2).abs() < 0.01 * 2.4,
                "v² slope {slope} at s = {s}"
            );
        }
    }
    assert!(checked >= 3, "braking zone too short: {checked}");
    // Starting from the wish at s = 0; the table never asks for more.
    assert!((p.at(0.0) - 6.0).abs() < 1e-9);
    assert!(table(&p).iter().all(|&(_, v)| v <= 6.0 + 1e-12));
}

#[test]
fn a_clothoid_is_driven_within_the_share_of_the_steering_rate() {
    // Full-size car (steering rate 0.4 rad/s): a short clothoid is rate-limited.
    let toml = r#"
kind = "road"
name = "clothoid"
scale = "full"
curvature = [[0, 0], [100, 0], [110, 0.3], [200, 0.3], [210, 0], [300, 0]]
speed = { target = 20.0, lead_s = 0.0 }
"#;
    let sc = Scenario::from_toml_str(toml).unwrap();
    let car = VehicleParams::ford_escort();
    let l = car.l_f + car.l_r;
    let path = sc.path().unwrap();
    // Mid-clothoid: kappa = 0.15 1/m, dkappa/ds = 0.03 1/m², where the
    // rate limit is below the curve speed (5.2 m/s) and the braking for the
    // arc (5.8 m/s).
    let k: f64 = 0.15;
    let want = 0.5 * 0.4 * (1.0 + (l * k).powi(2)) / (l * 0.03);
    let v = sc.speed.at(105.0);
    assert!(v <= want * 1.02, "{v} above the rate speed {want}");
    assert!(v >= 0.9 * want, "{v} far below the rate speed {want}");
    // The steering rate the profile asks for, from the path itself.
    for i in 0..600 {
        let s = 300.0 * i as f64 / 600.0;
        let (a, b) = (path.sample(s - 0.25), path.sample(s + 0.25));
        let dk = (b.curvature - a.curvature) / 0.5;
        let kap = path.sample(s).curvature;
        let rate = l * sc.speed.at(s) * dk.abs() / (1.0 + (l * kap).powi(2));
        assert!(rate <= 0.5 * 0.4 * 1.05, "steering rate {rate} at s = {s}");
    }
}

#[test]
fn planned_profiles_respect_every_limit_on_generated_roads() {
    for scale in [Scale::Tenth, Scale::Full] {
        for kind in [RoadKind::Open, RoadKind::Loop, RoadKind::FigureEight] {
            for seed in 0..4 {
                let c = RoadGenConfig {
                    kind: Some(kind),
                    ..RoadGenConfig::new(scale)
                };
                let g = generate(seed, &c).unwrap();
                let sc = &g.scenario;
                let path = sc.path().unwrap();
                let car = sc.vehicle();
                let plan = SpeedPlan {
                    target: PlanTarget::Constant(2.0 * sc.speed.nominal()),
                    lead_s: 0.0,
                    ..SpeedPlan::default()
                };
                let p = plan.plan(&path, &car).unwrap();
                let a_lat = 0.4 * car.mu * G;
                let t = table(&p);
                for &(s, v) in t {
                    let k = path.sample(s).curvature.abs();
                    assert!(
                        v * v * k <= a_lat * 1.001,
                        "{}: a_y {} at s {s}",
                        sc.name,
                        v * v * k
                    );
                    assert!(v <= 2.0 * sc.speed.nominal() + 1e-12);
                }
                // Longitudinal: |d(v²)/ds| / 2 within the limits between
                // table points (the table is thinned, so slopes are means).
                for w in t.windows(2) {
                    let a = (w[1].1 * w[1].1 - w[0].1 * w[0].1) / (2.0 * (w[1].0 - w[0].0));
                    assert!(
                        (-2.0 - 1e-6..=1.5 + 1e-6).contains(&a),
                        "{}: accel {a}",
                        sc.name
                    );
                }
                if sc.closed {
                    // Periodic: the lap's end meets its start.
                    assert!((p.at(0.0) - p.at(path.length())).abs() < 1e-9);
                }
                // The lead only lowers the profile.
                let led = SpeedPlan {
                    lead_s: 0.5,
                    ..plan.clone()
                }
                .plan(&path, &car)
                .unwrap();
                for i in 0..200 {
                    let s = path.length() * i as f64 / 200.0;
                    assert!(
                        led.at(s) <= p.at(s) + 2e-3,
                        "{}: lead raised v at {s}",
                        sc.name
                    );
                }
            }
        }
    }
}

#[test]
fn plans_in_scenario_files_and_bad_plans() {
    let sc = Scenario::from_toml_str(
        "kind = \"builtin\"\nname = \"monosim-track\"\nscale = \"full\"\nspeed = { target = 7.5 }",
    )
    .unwrap();
    let direct = Scenario::builtin("monosim-track", Scale::Full)
        .unwrap()
        .with_speed_plan(&SpeedPlan {
            target: 7.5.into(),
            ..SpeedPlan::default()
        })
        .unwrap();
    assert_eq!(sc.speed, direct.speed);
    assert_eq!(sc.duration_s, direct.duration_s);
    // One lap: the duration is the lap time of the profile.
    let path = sc.path().unwrap();
    let n = 20_000;
    let lap: f64 = (0..n)
        .map(|i| {
            path.length() / n as f64 / sc.speed.at((i as f64 + 0.5) * path.length() / n as f64)
        })
        .sum();
    assert!(
        (sc.duration_s - lap).abs() < 0.01 * lap,
        "{} vs {lap}",
        sc.duration_s
    );
    assert!(sc.speed.nominal() > 7.49 && sc.speed.nominal() <= 7.5);
    // Unknown keys and bad values are refused.
    for bad in [
        "speed = { target = 7.5, friction = 0.3 }",
        "speed = { target = -1 }",
        "speed = { target = 2, friction_use = 1.5 }",
        "speed = { target = [[0, 2], [0, 3]] }",
    ] {
        let text = format!("kind = \"builtin\"\nname = \"curve\"\n{bad}");
        assert!(Scenario::from_toml_str(&text).is_err(), "{bad}");
    }
    // A plan survives the file round trip.
    let f = ScenarioFile::from_toml_str(
        "kind = \"builtin\"\nname = \"curve\"\nspeed = { target = 2.5, lead_s = 0.2 }",
    )
    .unwrap();
    let back = ScenarioFile::from_toml_str(&f.to_toml_string().unwrap()).unwrap();
    assert_eq!(back, f);
}
