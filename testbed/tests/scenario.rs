//! Scenario geometry against analytic truth, and the scenario file format.
#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;

use testbed::scenario::{Scale, Scenario, ScenarioFile, SpeedProfile};
use testbed::TestbedError;
use vehicle_models::Path;

const SCALES: [Scale; 2] = [Scale::Tenth, Scale::Full];

/// Hand-written per-scale layout numbers of the module docs: lane width (m),
/// straight approach (m), nominal speed (m/s).
fn layout(scale: Scale) -> (f64, f64, f64) {
    match scale {
        Scale::Tenth => (0.8, 4.0, 1.5),
        Scale::Full => (3.6, 40.0, 15.0),
    }
}

fn all_builtins() -> Vec<Scenario> {
    let mut v = Vec::new();
    for scale in SCALES {
        for name in Scenario::BUILTIN {
            let sc = Scenario::builtin(name, scale).unwrap();
            assert_eq!(sc.name, name);
            assert_eq!(sc.scale, scale);
            v.push(sc);
        }
    }
    v
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn seg_heading(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[1] - a[1]).atan2(b[0] - a[0])
}

fn wrap(a: f64) -> f64 {
    vehicle_models::path::wrap_angle(a)
}

/// Asserts |κ − k| ≤ tol on `n` samples of `[s0, s1]`.
fn assert_curvature(path: &Path, s0: f64, s1: f64, k: f64, tol: f64, what: &str) {
    assert!(s1 > s0, "{what}: empty range {s0}..{s1}");
    let n = 400;
    for i in 0..=n {
        let s = s0 + (s1 - s0) * i as f64 / n as f64;
        let c = path.sample(s).curvature;
        assert!(
            (c - k).abs() <= tol,
            "{what}: curvature {c} at s = {s}, expected {k} ± {tol}"
        );
    }
}

#[test]
fn every_builtin_validates_and_builds_path_and_road() {
    for sc in all_builtins() {
        let what = format!("{} {:?}", sc.name, sc.scale);
        sc.validate().unwrap_or_else(|e| panic!("{what}: {e}"));
        let path = sc.path().unwrap_or_else(|e| panic!("{what}: {e}"));
        let road = sc.road().unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(road.left_line().len() >= sc.centerline.len());
        assert!(
            !sc.description.is_empty() && sc.description.contains(" m"),
            "{what}"
        );
        // Vertex spacing at most a quarter of the (rendered) lane width.
        let lw = sc.road.lane_width;
        let mut pts = sc.centerline.clone();
        if sc.closed {
            pts.push(pts[0]);
        }
        let max_gap = pts.windows(2).map(|w| dist(w[0], w[1])).fold(0.0, f64::max);
        assert!(
            max_gap <= lw / 4.0 + 1e-9,
            "{what}: vertex gap {max_gap} > {}",
            lw / 4.0
        );
        // The spline and the polyline agree on the length.
        let l = sc.centerline_length();
        assert!(
            (path.length() - l).abs() < 1e-3 * l,
            "{what}: {} vs {l}",
            path.length()
        );
        if !sc.closed {
            // Run-in of at least 2 lane widths behind the start.
            assert!(
                sc.initial.s >= 2.0 * lw - 1e-9,
                "{what}: initial.s {}",
                sc.initial.s
            );
            // Run-out: the last 14 lane widths (8 to settle + 6 of camera
            // view) are straight.
            // (The spline rings by well under 1e-3 1/m after a curvature step.)
            assert_curvature(&path, l - 14.0 * lw, l, 0.0, 8e-4 / lw, &what);
            // Duration covers the road at the nominal speed, + 10 %.
            let t = (path.length() - sc.initial.s) / sc.speed.nominal();
            assert!(
                sc.duration_s >= t && sc.duration_s <= 1.15 * t,
                "{what}: duration {} vs time to the end {t}",
                sc.duration_s
            );
        }
        if sc.name != "monosim-track" {
            let (lw_expected, _, v) = layout(sc.scale);
            assert_eq!(lw, lw_expected, "{what}");
            assert_eq!(sc.speed, SpeedProfile::Constant(v), "{what}");
        }
        // Without a profile the departure width is the painted lane.
        if sc.lane_width_profile.is_none() {
            for s in [-1.0, 0.0, 0.5 * l, l, l + 5.0] {
                assert_eq!(sc.lane_width_at(s), lw, "{what}");
            }
        } else {
            assert_eq!(sc.name, "double-lane-change");
        }
    }
}

#[test]
fn headings_are_continuous() {
    for sc in all_builtins() {
        let mut pts = sc.centerline.clone();
        if sc.closed {
            pts.push(pts[0]);
            pts.push(pts[1]);
        }
        let mut worst = 0.0f64;
        for w in pts.windows(3) {
            let turn = wrap(seg_heading(w[1], w[2]) - seg_heading(w[0], w[1])).abs();
            worst = worst.max(turn);
        }
        // Spacing ≤ R_min / 20 gives ≤ 0.05 rad per vertex.
        assert!(
            worst <= 0.051,
            "{} {:?}: kink of {worst} rad",
            sc.name,
            sc.scale
        );
    }
}

#[test]
fn builtin_names_are_normalised_and_unknown_names_are_reported() {
    let a = Scenario::builtin("Lane_Change", Scale::Tenth).unwrap();
    assert_eq!(a, Scenario::lane_change(Scale::Tenth));
    match Scenario::builtin("hairpin", Scale::Tenth) {
        Err(TestbedError::Unknown { what, name, known }) => {
            assert_eq!((what, name.as_str()), ("scenario", "hairpin"));
            for n in Scenario::BUILTIN {
                assert!(known.contains(n), "{known}");
            }
        }
        other => panic!("expected Unknown, got {other:?}"),
    }
}

#[test]
fn straight_starts_offset_at_the_origin() {
    for scale in SCALES {
        let (lw, _, v) = layout(scale);
        let sc = Scenario::straight(scale);
        let path = sc.path().unwrap();
        let p = path.sample(sc.initial.s);
        assert!(p.x.abs() < 1e-9 && p.y.abs() < 1e-12 && p.heading.abs() < 1e-12);
        assert!((sc.initial.e_y - 0.2 * lw).abs() < 1e-12);
        assert!(sc.centerline.iter().all(|q| q[1] == 0.0));
        assert_curvature(&path, 0.0, path.length(), 0.0, 1e-9, "straight");
        // The run to the simulator's stop (6 lane widths before the end).
        let run = (path.length() - 6.0 * lw - sc.initial.s) / v;
        if scale == Scale::Tenth {
            assert!(
                (15.0..=20.0).contains(&run),
                "straight 1:10 run lasts {run} s"
            );
        }
    }
}

#[test]
fn curve_has_the_designed_radius() {
    for scale in SCALES {
        let (lw, approach, v) = layout(scale);
        let (r, ang) = match scale {
            Scale::Tenth => (5.0, 120f64.to_radians()),
            Scale::Full => (60.0, 120f64.to_radians()),
        };
        assert!(v * v / r <= 0.45 * 9.81);
        let sc = Scenario::curve(scale);
        let path = sc.path().unwrap();
        let s_a = 2.0 * lw + approach;
        let s_b = s_a + r * ang;
        let m = 1.5 * lw;
        assert_curvature(&path, s_a + m, s_b - m, 1.0 / r, 0.01 / r, "curve arc");
        assert_curvature(&path, 0.0, s_a - m, 0.0, 0.01 / r, "curve approach");
        assert_curvature(
            &path,
            s_b + m,
            path.length(),
            0.0,
            0.01 / r,
            "curve run-out",
        );
        // Arc start at the origin heading +x; arc points on the circle about (0, R).
        let p = path.sample(s_a);
        assert!(
            p.x.abs() < 1e-4 && p.y.abs() < 1e-4 && p.heading.abs() < 0.02,
            "{p:?}"
        );
        for q in &sc.centerline {
            let ang_q = (q[0]).atan2(r - q[1]); // swept angle from the start
            if q[0] >= 0.0 && (0.0..=ang).contains(&ang_q) && q[1] > 1e-9 {
                assert!((dist(*q, [0.0, r]) - r).abs() < 1e-9, "{q:?}");
            }
        }
        let end = path.sample(path.length());
        assert!(
            (wrap(end.heading - ang)).abs() < 1e-6,
            "end heading {}",
            end.heading
        );
        assert_eq!(sc.initial.e_y, 0.0);
    }
}

#[test]
fn lane_change_shifts_by_one_lane_width() {
    for scale in SCALES {
        let (lw, approach, _) = layout(scale);
        let l = match scale {
            Scale::Tenth => 8.0,
            Scale::Full => 50.0,
        };
        let sc = Scenario::lane_change(scale);
        let first = sc.centerline[0];
        let last = *sc.centerline.last().unwrap();
        assert!(
            (last[1] - first[1] - lw).abs() < 1e-9,
            "displacement {}",
            last[1] - first[1]
        );
        assert!((first[0] + 2.0 * lw + approach).abs() < 1e-9);
        for q in &sc.centerline {
            let expected = if q[0] <= 0.0 {
                0.0
            } else if q[0] >= l {
                lw
            } else {
                lw * (1.0 - (PI * q[0] / l).cos()) / 2.0
            };
            assert!((q[1] - expected).abs() < 1e-9, "{q:?} vs {expected}");
        }
        let path = sc.path().unwrap();
        assert!(path.sample(0.0).heading.abs() < 1e-6);
        assert!(path.sample(path.length()).heading.abs() < 1e-6);
        // Curvature of the cosine blend y'' / (1 + y'²)^1.5 away from its ends.
        let kmax = lw * PI * PI / (2.0 * l * l);
        for x in [0.25 * l, 0.4 * l, 0.6 * l, 0.75 * l] {
            let a = PI / l;
            let (d1, d2) = (
                lw / 2.0 * a * (a * x).sin(),
                lw / 2.0 * a * a * (a * x).cos(),
            );
            let k = d2 / (1.0 + d1 * d1).powf(1.5);
            let y = lw * (1.0 - (a * x).cos()) / 2.0;
            let pr = path.project(x, y, 0.0, None).unwrap();
            assert!(pr.e_y.abs() < 1e-6);
            assert!(
                (pr.curvature - k).abs() < 0.01 * kmax,
                "x = {x}: {} vs {k}",
                pr.curvature
            );
        }
    }
}

#[test]
fn double_lane_change_matches_iso_3888_1() {
    // ISO 3888-1 by hand: sections 15/30/25/25/15/15 m, offset 3.5 m, gate
    // widths 1.1 w + 0.25, w + 1, 1.3 w + 0.25 (m); 1:10: lengths, offset
    // and constants × 0.1 with the 1:10 car's width.
    let cases = [
        (Scale::Tenth, 0.1, 0.31, [0.366, 0.41, 0.428]),
        (Scale::Full, 1.0, 1.674, [2.0914, 2.674, 2.4262]),
    ];
    for (scale, k, w, widths) in cases {
        let sc = Scenario::double_lane_change(scale);
        assert_eq!(sc.vehicle().width, w);
        let g = Scenario::dlc_geometry(scale);
        assert!((g.width_1 - widths[0]).abs() < 1e-12);
        assert!((g.width_3 - widths[1]).abs() < 1e-12);
        assert!((g.width_5 - widths[2]).abs() < 1e-12);
        // Painted lane: the scale's nominal lane (the gates are in the profile).
        assert_eq!(sc.road.lane_width, layout(scale).0);
        let path = sc.path().unwrap();
        let off = 3.5 * k;
        // Gate sections: [x0, x1], centre y, width. (The spline through the
        // vertices smooths the curvature steps at the section ends: 0.1 % of
        // a lane width.)
        let gates = [
            (0.0, 15.0 * k, 0.0, widths[0]),
            (45.0 * k, 70.0 * k, off, widths[1]),
            (95.0 * k, 125.0 * k, 0.0, widths[2]),
        ];
        for (x0, x1, y, wd) in gates {
            for i in 0..=20 {
                let x = x0 + (x1 - x0) * i as f64 / 20.0;
                let f = path.project(x, y, 0.0, None).unwrap();
                assert!(
                    f.e_y.abs() < 1e-3 * sc.road.lane_width,
                    "gate at x = {x}: centre line off by {}",
                    f.e_y
                );
                assert!(
                    f.heading.abs() < 0.01,
                    "gate at x = {x}: heading {}",
                    f.heading
                );
                assert!(
                    (sc.lane_width_at(f.s) - wd).abs() < 1e-6,
                    "width {} at x = {x}",
                    sc.lane_width_at(f.s)
                );
            }
        }
        // Transition midpoints: half the offset, cosine blends.
        for (xm, y) in [(30.0 * k, off / 2.0), (82.5 * k, off / 2.0)] {
            let f = path.project(xm, y, 0.0, None).unwrap();
            assert!(
                f.e_y.abs() < 1e-3 * sc.road.lane_width,
                "transition midpoint off by {}",
                f.e_y
            );
        }
        // Everything after section 6 is on y = 0.
        for q in sc.centerline.iter().filter(|q| q[0] >= 95.0 * k) {
            assert!(q[1].abs() < 1e-9);
        }
    }
}

#[test]
fn s_curve_is_left_then_right_arc() {
    for scale in SCALES {
        let (lw, approach, _) = layout(scale);
        let r = match scale {
            Scale::Tenth => 4.0,
            Scale::Full => 80.0,
        };
        let sc = Scenario::s_curve(scale);
        let path = sc.path().unwrap();
        let s_a = 2.0 * lw + approach;
        let s_b = s_a + r * PI / 2.0;
        let s_c = s_b + r * PI / 2.0;
        let m = 1.5 * lw;
        assert_curvature(&path, s_a + m, s_b - m, 1.0 / r, 0.01 / r, "left arc");
        assert_curvature(&path, s_b + m, s_c - m, -1.0 / r, 0.01 / r, "right arc");
        assert_curvature(&path, s_c + m, path.length(), 0.0, 0.01 / r, "run-out");
        let c = path.sample(s_c);
        assert!(
            (c.x - 2.0 * r).abs() < 1e-4 && (c.y - 2.0 * r).abs() < 1e-4 && c.heading.abs() < 0.02,
            "{c:?}"
        );
        let b = path.sample(s_b);
        assert!((b.x - r).abs() < 1e-4 && (b.y - r).abs() < 1e-4, "{b:?}");
        assert!((b.heading - PI / 2.0).abs() < 0.02);
        let end = path.sample(path.length());
        assert!(end.heading.abs() < 1e-6 && (end.y - 2.0 * r).abs() < 1e-9);
    }
}

/// The monosim centre radius, written out again from the README.
fn r_of_t(t: f64) -> f64 {
    50.0 + 10.0 * (2.0 * t).sin() + 4.0 * (3.0 * t).sin() + 6.0 * (5.0 * t).cos()
}

fn check_monosim(sc: &Scenario, f: f64, speed: f64) {
    assert!(sc.closed);
    let path = sc.path().unwrap();
    let lap = path.length();
    assert!((lap - 356.6 * f).abs() <= 0.5 * f, "lap {lap}");
    // Every vertex on the analytic curve x = r cos t, y = −r sin t.
    for q in &sc.centerline {
        let t = (-q[1]).atan2(q[0]);
        let r = q[0].hypot(q[1]);
        assert!((r - f * r_of_t(t)).abs() < 1e-9 * f.max(1.0), "{q:?}");
    }
    // Minimum radius of curvature 4.92 m (scaled).
    let n = 20_000;
    let kmax = (0..n)
        .map(|i| path.sample(lap * i as f64 / n as f64).curvature.abs())
        .fold(0.0, f64::max);
    assert!(
        (1.0 / kmax - 4.92 * f).abs() <= 0.05 * f,
        "min radius {}",
        1.0 / kmax
    );
    // Driven clockwise (increasing t): negative signed area.
    let pts = &sc.centerline;
    let area: f64 = (0..pts.len())
        .map(|i| {
            let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum();
    assert!(area < 0.0);
    // The authors' start pose (0, −46) m, yaw 135°.
    let p = path.sample(sc.initial.s);
    let (sn, cs) = p.heading.sin_cos();
    let x = p.x - sn * sc.initial.e_y;
    let y = p.y + cs * sc.initial.e_y;
    assert!(dist([x, y], [0.0, -46.0 * f]) < 1.0 * f, "start ({x}, {y})");
    let yaw = p.heading + sc.initial.e_psi;
    assert!(
        wrap(yaw - 135f64.to_radians()).abs() < 0.01,
        "start yaw {yaw}"
    );
    assert_eq!(sc.speed, SpeedProfile::Constant(speed));
    assert!((sc.duration_s - lap / speed).abs() < 0.01 * sc.duration_s);
}

#[test]
fn monosim_track_matches_the_authors_track() {
    let full = Scenario::monosim_track(Scale::Full);
    check_monosim(&full, 1.0, 2.5);
    assert_eq!(full.road, lanekit::synth::RoadStyle::monosim());
    assert_eq!(
        full.vehicle().width,
        vehicle_models::VehicleParams::ford_escort().width
    );
    let tenth = Scenario::monosim_track(Scale::Tenth);
    check_monosim(&tenth, 0.1, 0.8);
    assert_eq!(tenth.road.lane_width, 0.8);
    assert!(tenth.description.contains("BELOW"), "{}", tenth.description);
    let fifth = Scenario::monosim_track_scaled(0.2).unwrap();
    check_monosim(&fifth, 0.2, 1.1);
    fifth.validate().unwrap();
    for bad in [0.05, f64::NAN, 1.5] {
        assert!(matches!(
            Scenario::monosim_track_scaled(bad),
            Err(TestbedError::InvalidConfig(_))
        ));
    }
}

// ---------------------------------------------------------------------------
// Files.

fn scenarios_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

#[test]
fn example_files_load_and_build() {
    let mut n = 0;
    for e in std::fs::read_dir(scenarios_dir()).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "toml") {
            let sc = Scenario::load(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            sc.path().unwrap();
            sc.road().unwrap();
            n += 1;
        }
    }
    assert!(n >= 3, "only {n} example files");
    // The lane change with a bigger initial offset.
    let lc = Scenario::load(&scenarios_dir().join("lane-change-offset.toml")).unwrap();
    let base = Scenario::lane_change(Scale::Tenth);
    assert_eq!(lc.centerline, base.centerline);
    assert!(lc.initial.e_y > base.initial.e_y && lc.initial.e_y > 0.0);
    // The oval is closed and its lap is what its waypoints say.
    let oval = Scenario::load(&scenarios_dir().join("oval.toml")).unwrap();
    assert!(oval.closed);
    let lap = oval.path().unwrap().length();
    let truth = 2.0 * 12.0 + 2.0 * PI * 3.0;
    assert!(
        (lap - truth).abs() < 0.01 * truth,
        "oval lap {lap} vs {truth}"
    );
    assert_eq!(oval.speed, SpeedProfile::Constant(1.5));
    assert!((oval.duration_s - lap / 1.5).abs() < 0.01 * oval.duration_s);
    // The chicane ends back on y = 0 after two 1 m jogs.
    let ch = Scenario::load(&scenarios_dir().join("chicane.toml")).unwrap();
    let ymax = ch.centerline.iter().map(|q| q[1]).fold(f64::MIN, f64::max);
    // (A cubic spline through coarse waypoints overshoots a little.)
    assert!((ymax - 1.0).abs() < 0.1, "chicane peak offset {ymax}");
    assert!(ch.centerline.last().unwrap()[1].abs() < 1e-9);
    assert_eq!(ch.road.edge.color, lanekit::synth::MarkingColor::Yellow);
    assert_eq!(ch.road.edge.dashed, Some((0.4, 0.4)));
}

#[test]
fn builtin_file_applies_overrides() {
    let text = r#"
kind = "builtin"
name = "curve"
scale = "full"
label = "fast-curve"
speed = 18.0
initial = { s = 10.0, e_y = -0.5, e_psi = 0.02 }
"#;
    let sc = Scenario::from_toml_str(text).unwrap();
    let base = Scenario::curve(Scale::Full);
    assert_eq!(sc.name, "fast-curve");
    assert_eq!(sc.centerline, base.centerline);
    assert_eq!(sc.speed, SpeedProfile::Constant(18.0));
    assert_eq!(
        (sc.initial.s, sc.initial.e_y, sc.initial.e_psi),
        (10.0, -0.5, 0.02)
    );
    // The duration follows the new speed and start.
    let t = (sc.centerline_length() - 10.0) / 18.0 * 1.1;
    assert!(
        (sc.duration_s - t).abs() < 1e-6 * t,
        "{} vs {t}",
        sc.duration_s
    );
    // An explicit duration wins; the scale defaults to the caller's.
    let sc =
        ScenarioFile::from_toml_str("kind = \"builtin\"\nname = \"s-curve\"\nduration_s = 3.5")
            .unwrap()
            .build(Scale::Full)
            .unwrap();
    assert_eq!((sc.duration_s, sc.scale), (3.5, Scale::Full));
}

#[test]
fn files_round_trip_through_toml_and_json() {
    let texts = [
        r#"
kind = "builtin"
name = "lane-change"
scale = "tenth"
speed = [[0.0, 1.0], [5.0, 2.0]]
duration_s = 12.0
initial = { e_y = 0.25, v = 0.5 }
"#,
        r#"
kind = "road"
name = "bend"
scale = "full"
waypoints = [[0, 0], [50, 0], [90, 20], [120, 60], [130, 120]]
lane_width = 3.5
marking_width = 0.12
dashes = [3.0, 9.0]
color = "yellow"
center_line = true
asphalt_gray = 60
noise_amplitude = 5
speed = 12.0
initial = { s = 8.0, e_y = 0.3 }
"#,
    ];
    for text in texts {
        let file = ScenarioFile::from_toml_str(text).unwrap();
        let sc = file.build(Scale::Tenth).unwrap();
        let toml = file.to_toml_string().unwrap();
        let back = ScenarioFile::from_toml_str(&toml).unwrap();
        assert_eq!(back, file, "TOML:\n{toml}");
        let json = file.to_json_string().unwrap();
        let back = ScenarioFile::from_json_str(&json).unwrap();
        assert_eq!(back, file, "JSON:\n{json}");
        assert_eq!(Scenario::from_json_str(&json).unwrap(), sc);
        // Through real files with both extensions.
        let dir = tempfile::tempdir().unwrap();
        for (ext, body) in [("toml", &toml), ("json", &json)] {
            let p = dir.path().join(format!("s.{ext}"));
            std::fs::write(&p, body).unwrap();
            assert_eq!(Scenario::load(&p).unwrap(), sc);
            assert_eq!(
                Scenario::resolve(p.to_str().unwrap(), Scale::Tenth).unwrap(),
                sc
            );
        }
    }
}

#[test]
fn waypoint_road_is_densified_smoothly() {
    // 16 waypoints on a circle of radius 10 m, closed, 0.8 m lane.
    let wp: Vec<String> = (0..16)
        .map(|i| {
            let a = 2.0 * PI * i as f64 / 16.0;
            format!("[{}, {}]", 10.0 * a.cos(), 10.0 * a.sin())
        })
        .collect();
    let text = format!(
        "kind = \"road\"\nclosed = true\nwaypoints = [{}]\nspeed = 2.0\n",
        wp.join(", ")
    );
    let sc = Scenario::from_toml_str(&text).unwrap();
    assert_eq!(sc.name, "custom");
    assert!(sc.closed && sc.initial.s == 0.0);
    let path = sc.path().unwrap();
    assert!((path.length() - 2.0 * PI * 10.0).abs() < 0.01 * 2.0 * PI * 10.0);
    for q in &sc.centerline {
        assert!((q[0].hypot(q[1]) - 10.0).abs() < 0.02, "{q:?}");
    }
    assert_curvature(&path, 0.0, path.length(), 0.1, 0.003, "circle");
    let gaps = sc
        .centerline
        .windows(2)
        .map(|w| dist(w[0], w[1]))
        .fold(0.0, f64::max);
    assert!(gaps <= 0.2 + 1e-9);
    // One lap at 2 m/s.
    assert!((sc.duration_s - path.length() / 2.0).abs() < 0.01 * sc.duration_s);
    // Open road: starts 2 lane widths in, duration to the end + 10 %.
    let sc = Scenario::from_toml_str("kind = \"road\"\nwaypoints = [[0, 0], [20, 0]]").unwrap();
    assert_eq!(sc.initial.s, 1.6);
    assert!((sc.duration_s - (20.0 - 1.6) / 1.5 * 1.1).abs() < 1e-6);
}

fn parse_err(text: &str) -> (String, String) {
    match Scenario::from_toml_str(text) {
        Err(TestbedError::Parse { path, message }) => (path, message),
        other => panic!("expected Parse for {text:?}, got {other:?}"),
    }
}

fn config_err(r: Result<Scenario, TestbedError>) -> String {
    match r {
        Err(TestbedError::InvalidConfig(m)) => m,
        other => panic!("expected InvalidConfig, got {other:?}"),
    }
}

#[test]
fn bad_files_give_the_right_errors() {
    let (_, m) = parse_err("kind = \"spiral\"\nname = \"x\"");
    assert!(
        m.contains("spiral") && m.contains("builtin") && m.contains("road"),
        "{m}"
    );
    let (_, m) = parse_err("name = \"curve\"");
    assert!(m.contains("kind"), "{m}");
    // A road needs its geometry: waypoints or a curvature table.
    let m = config_err(Scenario::from_toml_str("kind = \"road\"\nlane_width = 0.8"));
    assert!(m.contains("waypoints") && m.contains("curvature"), "{m}");
    let (_, m) = parse_err("kind = \"road\"\nwaypoint = [[0, 0], [1, 0]]");
    assert!(m.contains("waypoints"), "{m}");
    let (_, m) = parse_err("kind = \"builtin\"\nscale = \"tenth\"");
    assert!(m.contains("name"), "{m}");
    let (_, m) = parse_err("kind = \"builtin\"\nname = \"curve\"\nsped = 2.0");
    assert!(m.contains("sped"), "{m}");
    let (_, m) = parse_err("kind = \"builtin\"\nname = \"curve\"\nspeed = \"fast\"");
    assert!(m.contains("speed in m/s"), "{m}");
    let (_, m) = parse_err("kind = \"builtin\"\nname = \"curve\"\nscale = \"huge\"");
    assert!(m.contains("huge"), "{m}");
    let (_, m) = parse_err("kind = [");
    assert!(!m.is_empty());

    let m = config_err(Scenario::from_toml_str(
        "kind = \"road\"\nwaypoints = [[0, 0], [nan, 1]]",
    ));
    assert!(m.contains("waypoint 1") && m.contains("finite"), "{m}");
    let m = config_err(Scenario::from_toml_str(
        "kind = \"road\"\nwaypoints = [[0, 0]]",
    ));
    assert!(m.contains("at least 2 waypoints"), "{m}");
    let m = config_err(Scenario::from_toml_str(
        "kind = \"road\"\nwaypoints = [[0, 0], [5, 0]]\nspeed = -1.0",
    ));
    assert!(m.contains("speed") && m.contains("-1"), "{m}");
    let m = config_err(Scenario::from_toml_str(
        "kind = \"builtin\"\nname = \"curve\"\nspeed = [[0, 1], [5, -2]]",
    ));
    assert!(m.contains("speed table") && m.contains("-2"), "{m}");
    let m = config_err(Scenario::from_toml_str(
        "kind = \"builtin\"\nname = \"curve\"\nduration_s = nan",
    ));
    assert!(m.contains("duration_s"), "{m}");
    let m = config_err(Scenario::from_toml_str(
        "kind = \"builtin\"\nname = \"straight\"\ninitial = { s = -3.0 }",
    ));
    assert!(m.contains("initial.s"), "{m}");
    let m = config_err(Scenario::from_toml_str(
        "kind = \"road\"\nwaypoints = [[0, 0], [10, 0]]\nlane_width = -0.8",
    ));
    assert!(m.contains("lane_width"), "{m}");
    // A circle of radius 0.3 m cannot carry a 0.8 m lane.
    let m = config_err(Scenario::from_toml_str(
        "kind = \"road\"\nclosed = true\nwaypoints = [[0.3, 0], [0, 0.3], [-0.3, 0], [0, -0.3]]",
    ));
    assert!(m.contains("radius"), "{m}");
    assert!(matches!(
        Scenario::from_toml_str("kind = \"builtin\"\nname = \"hairpin\""),
        Err(TestbedError::Unknown { .. })
    ));
    // JSON has no NaN: a parse error.
    assert!(matches!(
        Scenario::from_json_str(r#"{"kind": "road", "waypoints": [[0, 0], [NaN, 1]]}"#),
        Err(TestbedError::Parse { .. })
    ));
}

#[test]
fn load_and_resolve_report_paths() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.toml");
    match Scenario::load(&missing) {
        Err(TestbedError::Io { path, .. }) => assert!(path.contains("nope.toml")),
        other => panic!("expected Io, got {other:?}"),
    }
    let txt = dir.path().join("s.txt");
    std::fs::write(&txt, "kind = \"builtin\"\nname = \"curve\"").unwrap();
    assert!(config_err(Scenario::load(&txt)).contains(".toml or .json"));
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "kind = \"road\"\nwaypoint = [[0, 0], [1, 0]]").unwrap();
    match Scenario::load(&bad) {
        Err(TestbedError::Parse { path, message }) => {
            assert!(
                path.contains("bad.toml") && message.contains("waypoints"),
                "{path}: {message}"
            );
        }
        other => panic!("expected Parse, got {other:?}"),
    }
    // resolve: builtin names, files (with the default scale), unknowns.
    assert_eq!(
        Scenario::resolve("curve", Scale::Full).unwrap(),
        Scenario::curve(Scale::Full)
    );
    let f = dir.path().join("lc.toml");
    std::fs::write(&f, "kind = \"builtin\"\nname = \"lane-change\"").unwrap();
    let sc = Scenario::resolve(f.to_str().unwrap(), Scale::Full).unwrap();
    assert_eq!(sc.scale, Scale::Full);
    assert_eq!(sc.centerline, Scenario::lane_change(Scale::Full).centerline);
    assert!(matches!(
        Scenario::resolve("hairpin", Scale::Tenth),
        Err(TestbedError::Unknown { .. })
    ));
    assert!(matches!(
        Scenario::resolve(dir.path().join("gone.json").to_str().unwrap(), Scale::Tenth),
        Err(TestbedError::Io { .. })
    ));
}
