//! Synthetic camera tests: geometry against `CameraMount::ground_to_pixel`
//! (the forward projection, independent of the renderer's inverse table),
//! determinism, pose changes, horizon, the monosim texture against its
//! centre-line formula, and bad input.
#![allow(clippy::unwrap_used)]

use lanekit::camera::Distortion;
use lanekit::synth::*;
use lanekit::{ChannelOrder, LaneError};

const ASPHALT: f64 = 40.0;
const PAINT: f64 = 235.0;

fn rgb_cfg() -> SynthConfig {
    let mut c = SynthConfig::f1tenth_default();
    c.order = ChannelOrder::Rgb;
    c
}

fn distorted_cfg() -> SynthConfig {
    let mut c = rgb_cfg();
    c.camera.distortion = Distortion {
        k1: -0.25,
        k2: 0.06,
        p1: 0.001,
        p2: -0.0005,
        k3: 0.0,
    };
    c
}

fn flat(markings: Vec<Marking>) -> Ground {
    Ground::Procedural {
        asphalt_gray: ASPHALT as u8,
        noise_amplitude: 0,
        markings,
        shadows: vec![],
        wear: vec![],
    }
}

/// Marking coverage of a pixel recovered from the red channel.
fn cov(img: &image::RgbImage, u: u32, v: u32) -> f64 {
    (f64::from(img.get_pixel(u, v)[0]) - ASPHALT) / (PAINT - ASPHALT)
}

/// World point to the vehicle frame of `pose`.
fn to_vehicle(pose: [f64; 3], p: [f64; 2]) -> [f64; 2] {
    let (s, c) = pose[2].sin_cos();
    let d = [p[0] - pose[0], p[1] - pose[1]];
    [c * d[0] + s * d[1], -s * d[0] + c * d[1]]
}

/// Where the world line `p(t) = a + t·dir` crosses image row `v` (bisection
/// on t with the forward projection), as the pixel u.
fn row_crossing(cfg: &SynthConfig, pose: [f64; 3], a: [f64; 2], dir: [f64; 2], v: f64) -> f64 {
    // Points behind the camera count as below the image (v = +inf).
    let proj = |t: f64| {
        let q = to_vehicle(pose, [a[0] + t * dir[0], a[1] + t * dir[1]]);
        if q[0] < cfg.mount.x + 0.01 {
            return [f64::NAN, f64::INFINITY];
        }
        cfg.mount.ground_to_pixel(&cfg.camera, q[0], q[1]).unwrap()
    };
    // v decreases as the point goes away from the camera.
    let (mut lo, mut hi) = (-10.0, 30.0);
    assert!(proj(lo)[1] > v && proj(hi)[1] < v, "row {v} not crossed");
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if proj(mid)[1] > v {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    proj(0.5 * (lo + hi))[0]
}

/// Coverage sum and centroid over columns [u0, u1] of row v.
fn row_blob(img: &image::RgbImage, v: u32, u0: u32, u1: u32) -> (f64, f64) {
    let (mut s, mut m) = (0.0, 0.0);
    for u in u0..=u1 {
        let c = cov(img, u, v);
        s += c;
        m += c * f64::from(u);
    }
    (s, m / s)
}

/// Area centroid of a polygon (shoelace).
fn polygon_centroid(p: &[[f64; 2]]) -> [f64; 2] {
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..p.len() {
        let (q, r) = (p[i], p[(i + 1) % p.len()]);
        let cr = q[0] * r[1] - r[0] * q[1];
        a += cr;
        cx += (q[0] + r[0]) * cr;
        cy += (q[1] + r[1]) * cr;
    }
    [cx / (3.0 * a), cy / (3.0 * a)]
}

/// A square marker of side `a` centred at vehicle (x, y), rendered at pose 0;
/// its coverage centroid must be the centroid of the projected square outline.
fn check_marker(cfg: SynthConfig, x: f64, y: f64, a: f64) -> (f64, [f64; 2]) {
    let m = Marking::solid(
        vec![[x - a / 2.0, y], [x + a / 2.0, y]],
        a,
        MarkingColor::White,
    );
    let mut cam = SynthCamera::new(cfg.clone(), flat(vec![m])).unwrap();
    let img = cam.render([0.0, 0.0, 0.0]).unwrap();
    // Truth: outline of the square through the forward projection.
    let corners = [
        [x - a / 2.0, y - a / 2.0],
        [x + a / 2.0, y - a / 2.0],
        [x + a / 2.0, y + a / 2.0],
        [x - a / 2.0, y + a / 2.0],
    ];
    let mut outline = Vec::new();
    for k in 0..4 {
        let (p, q) = (corners[k], corners[(k + 1) % 4]);
        for i in 0..200 {
            let t = f64::from(i) / 200.0;
            let g = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
            outline.push(cfg.mount.ground_to_pixel(&cfg.camera, g[0], g[1]).unwrap());
        }
    }
    let truth = polygon_centroid(&outline);
    let (mut s, mut mu, mut mv) = (0.0, 0.0, 0.0);
    let r = 40i64;
    for v in (truth[1] as i64 - r)..=(truth[1] as i64 + r) {
        for u in (truth[0] as i64 - r)..=(truth[0] as i64 + r) {
            let c = cov(&img, u as u32, v as u32);
            s += c;
            mu += c * u as f64;
            mv += c * v as f64;
        }
    }
    let meas = [mu / s, mv / s];
    let err = ((meas[0] - truth[0]).powi(2) + (meas[1] - truth[1]).powi(2)).sqrt();
    (err, truth)
}

#[test]
fn marker_appears_where_the_projection_says_pinhole_and_distorted() {
    for &(x, y) in &[(0.9, 0.0), (0.7, 0.25), (1.5, -0.3)] {
        let (err, _) = check_marker(rgb_cfg(), x, y, 0.06);
        assert!(
            err < 0.1,
            "pinhole marker at ({x}, {y}): centroid error {err} px"
        );
    }
    // With distortion the marker must follow the distorted projection, which
    // is far from the pinhole one there (so the test can tell them apart).
    for &(x, y) in &[(0.6, 0.3), (0.9, -0.35), (1.2, 0.0)] {
        let cfg = distorted_cfg();
        let (err, truth) = check_marker(cfg.clone(), x, y, 0.06);
        assert!(
            err < 0.1,
            "distorted marker at ({x}, {y}): centroid error {err} px"
        );
        let ideal = cfg.mount.ground_to_ideal_pixel(&cfg.camera, x, y).unwrap();
        let shift = ((ideal[0] - truth[0]).powi(2) + (ideal[1] - truth[1]).powi(2)).sqrt();
        if y != 0.0 {
            assert!(
                shift > 5.0,
                "distortion shift only {shift} px at ({x}, {y})"
            );
        }
    }
}

#[test]
fn line_edges_match_the_projection_in_each_row() {
    for cfg in [rgb_cfg(), distorted_cfg()] {
        let mut checked = 0;
        // A 0.8 m lane (lines leave the view below row ~220) and a 0.3 m one.
        for lane_width in [0.8, 0.3] {
            let style = RoadStyle {
                lane_width,
                asphalt_gray: ASPHALT as u8,
                noise_amplitude: 0,
                ..RoadStyle::f1tenth()
            };
            let road = straight_road(-1.0, 40.0, &style).unwrap();
            let mut cam = SynthCamera::new(cfg.clone(), road.ground().unwrap()).unwrap();
            let img = cam.render([0.0, 0.0, 0.0]).unwrap();
            let hw = style.marking_width / 2.0;
            for v in (130u32..480).step_by(25) {
                for yc in [lane_width / 2.0, -lane_width / 2.0] {
                    let ul = row_crossing(&cfg, [0.0; 3], [0.0, yc + hw], [1.0, 0.0], f64::from(v));
                    let ur = row_crossing(&cfg, [0.0; 3], [0.0, yc - hw], [1.0, 0.0], f64::from(v));
                    if ul < 5.0 || ur > 634.0 {
                        continue;
                    }
                    let (s, m) = row_blob(&img, v, (ul - 4.0) as u32, (ur + 4.0) as u32);
                    let (left, right) = (m - s / 2.0, m + s / 2.0);
                    assert!(
                        (left - ul).abs() < 0.1 && (right - ur).abs() < 0.1,
                        "row {v}, line {yc}: edges measured ({left:.3}, {right:.3}) vs projected ({ul:.3}, {ur:.3}), distortion {:?}",
                        cfg.camera.distortion
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked >= 20, "only {checked} edge pairs checked");
    }
}

#[test]
fn pose_change_moves_the_lines_as_projected() {
    let cfg = rgb_cfg();
    let road = straight_road(
        -5.0,
        40.0,
        &RoadStyle {
            asphalt_gray: ASPHALT as u8,
            noise_amplitude: 0,
            ..RoadStyle::f1tenth()
        },
    )
    .unwrap();
    let mut cam = SynthCamera::new(cfg.clone(), road.ground().unwrap()).unwrap();
    let v = 180u32;
    let centre_at = |img: &image::RgbImage, pose: [f64; 3], yc: f64| {
        let u = row_crossing(&cfg, pose, [-2.0, yc], [1.0, 0.0], f64::from(v));
        let ul = row_crossing(&cfg, pose, [-2.0, yc + 0.025], [1.0, 0.0], f64::from(v));
        let ur = row_crossing(&cfg, pose, [-2.0, yc - 0.025], [1.0, 0.0], f64::from(v));
        let (_, m) = row_blob(img, v, (ul.min(ur) - 4.0) as u32, (ul.max(ur) + 4.0) as u32);
        (m, u)
    };
    let p0 = [0.0, 0.0, 0.0];
    let img0 = cam.render(p0).unwrap();
    // Car 0.1 m to the left: both lines move right.
    let p1 = [0.0, 0.1, 0.0];
    let img1 = cam.render(p1).unwrap();
    for yc in [0.4, -0.4] {
        let (m0, u0) = centre_at(&img0, p0, yc);
        let (m1, u1) = centre_at(&img1, p1, yc);
        assert!(
            (m0 - u0).abs() < 0.1 && (m1 - u1).abs() < 0.1,
            "{m0} {u0} {m1} {u1}"
        );
        assert!(
            m1 - m0 > 20.0,
            "line {yc} moved by {} px, expected right",
            m1 - m0
        );
        assert!(((m1 - m0) - (u1 - u0)).abs() < 0.15);
    }
    // A general pose (translation and yaw).
    let p2 = [0.7, -0.06, 0.07];
    let img2 = cam.render(p2).unwrap();
    for yc in [0.4, -0.4] {
        let (m, u) = centre_at(&img2, p2, yc);
        assert!((m - u).abs() < 0.1, "pose {p2:?} line {yc}: {m} vs {u}");
    }
}

#[test]
fn sub_pixel_offsets_are_measurable() {
    let cfg = rgb_cfg();
    let road = straight_road(
        -5.0,
        40.0,
        &RoadStyle {
            asphalt_gray: ASPHALT as u8,
            noise_amplitude: 0,
            ..RoadStyle::f1tenth()
        },
    )
    .unwrap();
    let mut cam = SynthCamera::new(cfg.clone(), road.ground().unwrap()).unwrap();
    let v = 180u32;
    let mut prev: Option<(f64, f64)> = None;
    // Steps of 0.5 mm lateral: about 0.15 px at this row.
    for i in 0..6 {
        let pose = [0.0, 0.0005 * f64::from(i), 0.0];
        let img = cam.render(pose).unwrap();
        let u = row_crossing(&cfg, pose, [-2.0, 0.4], [1.0, 0.0], f64::from(v));
        let ul = row_crossing(&cfg, pose, [-2.0, 0.425], [1.0, 0.0], f64::from(v));
        let ur = row_crossing(&cfg, pose, [-2.0, 0.375], [1.0, 0.0], f64::from(v));
        let (_, m) = row_blob(&img, v, (ul - 4.0) as u32, (ur + 4.0) as u32);
        if let Some((pm, pu)) = prev {
            let (dm, du) = (m - pm, u - pu);
            assert!(du > 0.05 && du < 0.5, "step {du}");
            assert!(
                (dm - du).abs() < 0.02,
                "measured step {dm} vs projected {du}"
            );
        }
        prev = Some((m, u));
    }
}

#[test]
fn sky_exactly_above_the_horizon_row() {
    for mut cfg in [SynthConfig::f1tenth_default(), SynthConfig::monosim()] {
        cfg.order = ChannelOrder::Bgr;
        let i = cfg.camera.intrinsics;
        let v_h = i.cy - i.fy * cfg.mount.pitch.tan();
        let mut cam = SynthCamera::new(cfg.clone(), flat(vec![])).unwrap();
        let img = cam.render([3.0, -1.0, 0.4]).unwrap();
        let sky_bgr = [cfg.sky[2], cfg.sky[1], cfg.sky[0]];
        for v in 0..i.height {
            for u in (0..i.width).step_by(7) {
                let p = img.get_pixel(u, v).0;
                if f64::from(v) < v_h - 0.01 {
                    assert_eq!(p, sky_bgr, "row {v} (horizon {v_h}) should be sky");
                } else if f64::from(v) > v_h + 0.01 {
                    assert_eq!(
                        p, [ASPHALT as u8; 3],
                        "row {v} (horizon {v_h}) should be ground"
                    );
                }
            }
        }
    }
}

#[test]
fn deterministic_per_seed_and_noise_has_the_configured_std() {
    let style = RoadStyle {
        noise_amplitude: 20,
        ..RoadStyle::f1tenth()
    };
    let ground = curved_road(4.0, -1.0, 8.0, &style)
        .unwrap()
        .ground()
        .unwrap();
    let mut cfg = SynthConfig::f1tenth_default();
    cfg.sensor_noise_std = 4.0;
    cfg.seed = 7;
    let pose = [0.2, 0.03, 0.05];
    let mut a = SynthCamera::new(cfg.clone(), ground.clone()).unwrap();
    let mut b = SynthCamera::new(cfg.clone(), ground.clone()).unwrap();
    let (a0, a1) = (a.render(pose).unwrap(), a.render(pose).unwrap());
    let (b0, b1) = (b.render(pose).unwrap(), b.render(pose).unwrap());
    assert_eq!(a0.as_raw(), b0.as_raw());
    assert_eq!(a1.as_raw(), b1.as_raw());
    assert_ne!(
        a0.as_raw(),
        a1.as_raw(),
        "sensor noise must change from frame to frame"
    );
    a.set_frame_index(0);
    assert_eq!(
        a.render(pose).unwrap().as_raw(),
        a0.as_raw(),
        "replaying frame 0"
    );
    let mut cfg2 = cfg.clone();
    cfg2.seed = 8;
    let c0 = SynthCamera::new(cfg2, ground.clone())
        .unwrap()
        .render(pose)
        .unwrap();
    assert_ne!(c0.as_raw(), a0.as_raw());
    // Sensor noise statistics against a noiseless render of the same scene.
    let mut clean_cfg = cfg.clone();
    clean_cfg.sensor_noise_std = 0.0;
    let clean = SynthCamera::new(clean_cfg, ground.clone())
        .unwrap()
        .render(pose)
        .unwrap();
    let (mut n, mut s1, mut s2) = (0.0, 0.0, 0.0);
    for (p, q) in a0.as_raw().iter().zip(clean.as_raw()) {
        if (20..235).contains(q) {
            let d = f64::from(*p) - f64::from(*q);
            n += 1.0;
            s1 += d;
            s2 += d * d;
        }
    }
    let mean = s1 / n;
    let std = (s2 / n - mean * mean).sqrt();
    assert!(mean.abs() < 0.05, "noise mean {mean}");
    assert!(
        (std - 4.0).abs() < 0.1,
        "noise std {std} (quantised, expected ~4.0)"
    );
    // The asphalt texture depends on the seed too (no sensor noise here).
    let mut t1 = clean_cfg_with_seed(&cfg, 1);
    let mut t2 = clean_cfg_with_seed(&cfg, 2);
    let g1 = SynthCamera::new(t1.clone(), ground.clone())
        .unwrap()
        .render(pose)
        .unwrap();
    let g2 = SynthCamera::new(t2.clone(), ground.clone())
        .unwrap()
        .render(pose)
        .unwrap();
    assert_ne!(g1.as_raw(), g2.as_raw());
    t1.seed = 2;
    t2.seed = 2;
    assert_eq!(
        SynthCamera::new(t1, ground.clone())
            .unwrap()
            .render(pose)
            .unwrap()
            .as_raw(),
        g2.as_raw()
    );
    let _ = t2;
}

fn clean_cfg_with_seed(cfg: &SynthConfig, seed: u64) -> SynthConfig {
    let mut c = cfg.clone();
    c.sensor_noise_std = 0.0;
    c.seed = seed;
    c
}

#[test]
fn asphalt_noise_is_centred_and_bounded() {
    let style = RoadStyle {
        asphalt_gray: 100,
        noise_amplitude: 20,
        ..RoadStyle::f1tenth()
    };
    let g = Ground::Procedural {
        asphalt_gray: style.asphalt_gray,
        noise_amplitude: 20,
        markings: vec![],
        shadows: vec![],
        wear: vec![],
    };
    let mut cam = SynthCamera::new(rgb_cfg(), g).unwrap();
    let (mut n, mut s1, mut s2) = (0.0, 0.0, 0.0);
    // Near ground (about 1 m²) from 30 poses spread over 30 m.
    for k in 0..30 {
        let img = cam
            .render([f64::from(k), 0.3 * f64::from(k % 5), 0.0])
            .unwrap();
        for v in (300..480).step_by(2) {
            for u in (0..640).step_by(2) {
                let p = f64::from(img.get_pixel(u, v)[0]);
                assert!((79.0..=121.0).contains(&p), "asphalt {p} outside 100 ± 20");
                n += 1.0;
                s1 += p;
                s2 += p * p;
            }
        }
    }
    let mean = s1 / n;
    let std = (s2 / n - mean * mean).sqrt();
    assert!((mean - 100.0).abs() < 1.5, "asphalt mean {mean}");
    assert!(std > 2.0, "asphalt texture std {std}");
}

#[test]
fn dashes_colours_shadows_and_brightness() {
    let cfg = rgb_cfg();
    // Dashed yellow line on the vehicle x axis: 0.2 m on, 0.2 m off from x = 0.
    let m = Marking {
        polyline: vec![[0.0, 0.0], [30.0, 0.0]],
        width: 0.05,
        dashed: Some((0.2, 0.2)),
        color: MarkingColor::Yellow,
    };
    let shadow = Shadow {
        polygon: vec![[0.3, 0.15], [3.0, 0.15], [3.0, 0.6], [0.3, 0.6]],
        factor: 0.5,
    };
    let g = Ground::Procedural {
        asphalt_gray: 100,
        noise_amplitude: 0,
        markings: vec![m],
        shadows: vec![shadow],
        wear: vec![],
    };
    let mut cam = SynthCamera::new(cfg.clone(), g.clone()).unwrap();
    let img = cam.render([0.0, 0.0, 0.0]).unwrap();
    let (mut on_rows, mut off_rows) = (0, 0);
    for v in (130..480).step_by(3) {
        let u = row_crossing(&cfg, [0.0; 3], [0.0, 0.0], [1.0, 0.0], f64::from(v)).round() as u32;
        let x = cam.ground_point(u, v).unwrap()[0];
        let phase = x.rem_euclid(0.4);
        let p = img.get_pixel(u, v).0;
        // Pixel footprint along x is at most ~0.02 m here: stay clear of dash ends.
        if (0.03..0.17).contains(&phase) {
            assert_eq!(p, [230, 190, 40], "row {v}, x {x}: expected yellow paint");
            on_rows += 1;
        } else if (0.23..0.37).contains(&phase) {
            assert_eq!(p, [100, 100, 100], "row {v}, x {x}: expected asphalt");
            off_rows += 1;
        }
        // The shadow: ground left of the line between x 0.3 and 3 m.
        if let Some(gp) = cam.ground_point(u.saturating_sub(120), v) {
            if gp[0] > 0.32 && gp[0] < 2.9 && gp[1] > 0.17 && gp[1] < 0.58 {
                assert_eq!(
                    img.get_pixel(u - 120, v).0,
                    [50, 50, 50],
                    "shadow at {gp:?}"
                );
            }
        }
    }
    assert!(on_rows > 10 && off_rows > 10, "{on_rows} {off_rows}");
    // Brightness scales everything, sky included; BGR swaps the channels.
    let mut c2 = cfg.clone();
    c2.brightness = 0.5;
    c2.order = ChannelOrder::Bgr;
    let dim = SynthCamera::new(c2, g)
        .unwrap()
        .render([0.0, 0.0, 0.0])
        .unwrap();
    for (u, v) in [(10u32, 10u32), (320, 470), (600, 300), (320, 250)] {
        let a = img.get_pixel(u, v).0;
        let b = dim.get_pixel(u, v).0;
        for k in 0..3 {
            let expect = (f64::from(a[k]) * 0.5).round();
            assert!(
                (f64::from(b[2 - k]) - expect).abs() <= 1.0,
                "({u},{v}) {a:?} vs {b:?}"
            );
        }
    }
    cam.set_brightness(2.0).unwrap();
    assert!(cam.set_brightness(f64::NAN).is_err());
    assert!(cam.set_sensor_noise_std(-1.0).is_err());
}

fn monosim_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/monosim/track00.png")
}

/// Centre-line point, unit tangent of the monosim track at parameter t.
fn monosim_point(t: f64) -> ([f64; 2], [f64; 2]) {
    let r = 50.0 + 10.0 * (2.0 * t).sin() + 4.0 * (3.0 * t).sin() + 6.0 * (5.0 * t).cos();
    let rp = 20.0 * (2.0 * t).cos() + 12.0 * (3.0 * t).cos() - 30.0 * (5.0 * t).sin();
    let d = [rp * t.cos() - r * t.sin(), -rp * t.sin() - r * t.cos()];
    let l = (d[0] * d[0] + d[1] * d[1]).sqrt();
    ([r * t.cos(), -r * t.sin()], [d[0] / l, d[1] / l])
}

#[test]
fn monosim_track_lines_appear_where_the_centre_line_formula_projects() {
    let ground = monosim_texture(monosim_path()).unwrap();
    let mut cfg = SynthConfig::monosim();
    cfg.order = ChannelOrder::Rgb;
    let mut cam = SynthCamera::new(cfg.clone(), ground).unwrap();
    let pose = MONOSIM_START_POSE;
    let img = cam.render(pose).unwrap();
    // Projected lines: centre ± 0.5 m along the left normal.
    let mut lines: [Vec<[f64; 2]>; 2] = [Vec::new(), Vec::new()];
    for i in 0..2000 {
        let t = std::f64::consts::FRAC_PI_2 + 0.3 * f64::from(i) / 2000.0;
        let (c, d) = monosim_point(t);
        for (k, off) in [0.5, -0.5].into_iter().enumerate() {
            let w = [c[0] - off * d[1], c[1] + off * d[0]];
            let q = to_vehicle(pose, w);
            if q[0] > 2.2 {
                if let Some(px) = cfg.mount.ground_to_pixel(&cfg.camera, q[0], q[1]) {
                    lines[k].push(px);
                }
            }
        }
    }
    let mut worst: f64 = 0.0;
    let mut sum = 0.0;
    let mut count = 0.0;
    for v in (60..470).step_by(10) {
        for line in &lines {
            // Predicted u at this row: interpolate along the projected polyline.
            let vf = f64::from(v);
            let Some(u) = line.windows(2).find_map(|w| {
                let (a, b) = (w[0], w[1]);
                ((a[1] - vf) * (b[1] - vf) <= 0.0 && a[1] != b[1])
                    .then(|| a[0] + (vf - a[1]) / (b[1] - a[1]) * (b[0] - a[0]))
            }) else {
                continue;
            };
            if !(25.0..615.0).contains(&u) {
                continue;
            }
            let (mut s, mut m) = (0.0, 0.0);
            for uu in (u - 25.0) as u32..=(u + 25.0) as u32 {
                let c = f64::from(img.get_pixel(uu, v)[0]);
                s += c;
                m += c * f64::from(uu);
            }
            assert!(s > 255.0, "row {v}: no line near {u}");
            let err = (m / s - u).abs();
            worst = worst.max(err);
            sum += err;
            count += 1.0;
        }
    }
    assert!(count > 40.0, "only {count} line crossings checked");
    assert!(
        sum / count < 1.0,
        "mean line position error {} px",
        sum / count
    );
    // The drawing itself deviates from the formula by up to 1 cm (see the
    // mapping test), i.e. up to ~2.5 px at 250 px/m around row 240.
    assert!(worst < 2.5, "worst line position error {worst} px");
}

#[test]
fn monosim_texture_mapping_fits_the_centre_line_formula() {
    let Ground::Texture {
        image,
        px_per_m,
        origin_px,
        y_down,
    } = monosim_texture(monosim_path()).unwrap()
    else {
        panic!("texture expected");
    };
    assert!(y_down && px_per_m == 64.0);
    let sample = |col: f64, row: f64| {
        let (c0, r0) = (col.floor(), row.floor());
        let (tc, tr) = (col - c0, row - r0);
        let g = |c: f64, r: f64| f64::from(image.get_pixel(c as u32, r as u32)[0]);
        (g(c0, r0) * (1.0 - tc) + g(c0 + 1.0, r0) * tc) * (1.0 - tr)
            + (g(c0, r0 + 1.0) * (1.0 - tc) + g(c0 + 1.0, r0 + 1.0) * tc) * tr
    };
    // Intensity centroid across each line, along the normal, at 360 places a lap.
    let (mut n, mut sq) = (0.0, 0.0);
    let mut shift = [0.0; 2];
    for i in 0..360 {
        let t = std::f64::consts::TAU * f64::from(i) / 360.0;
        let (c, d) = monosim_point(t);
        let nrm = [-d[1], d[0]];
        for off in [0.5, -0.5] {
            let (mut s0, mut s1) = (0.0, 0.0);
            for k in -128..=128 {
                let e = f64::from(k) / 512.0;
                let w = [c[0] + (off + e) * nrm[0], c[1] + (off + e) * nrm[1]];
                let val = sample(
                    origin_px[0] + w[0] * px_per_m,
                    origin_px[1] + w[1] * px_per_m,
                );
                s0 += val;
                s1 += val * e;
            }
            let delta = s1 / s0;
            sq += delta * delta;
            shift[0] += delta * nrm[0];
            shift[1] += delta * nrm[1];
            n += 1.0;
        }
    }
    let rms = (sq / n).sqrt();
    assert!(rms < 0.005, "line centres off the formula by {rms} m RMS");
    // No systematic offset left (a half-pixel error would be 0.0078 m).
    assert!(
        shift[0].abs() / n < 0.002 && shift[1].abs() / n < 0.002,
        "{shift:?}"
    );
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let ground = straight_road(-1.0, 10.0, &RoadStyle::f1tenth())
        .unwrap()
        .ground()
        .unwrap();
    let mut cam = SynthCamera::new(SynthConfig::f1tenth_default(), ground.clone()).unwrap();
    let mut small = image::RgbImage::new(320, 240);
    assert!(matches!(
        cam.render_into([0.0; 3], &mut small),
        Err(LaneError::BadImage(_))
    ));
    for pose in [
        [f64::NAN, 0.0, 0.0],
        [0.0, f64::INFINITY, 0.0],
        [0.0, 0.0, f64::NAN],
        [1e7, 0.0, 0.0],
    ] {
        assert!(cam.render(pose).is_err(), "{pose:?}");
    }
    let bad_cfgs: Vec<SynthConfig> = vec![
        SynthConfig {
            brightness: f64::NAN,
            ..SynthConfig::default()
        },
        SynthConfig {
            brightness: -1.0,
            ..SynthConfig::default()
        },
        SynthConfig {
            sensor_noise_std: f64::INFINITY,
            ..SynthConfig::default()
        },
        {
            let mut c = SynthConfig::default();
            c.mount.height = 0.0;
            c
        },
        {
            let mut c = SynthConfig::default();
            c.camera.intrinsics.width = 0;
            c
        },
        {
            let mut c = SynthConfig::default();
            c.camera.intrinsics.fx = f64::NAN;
            c
        },
    ];
    for c in bad_cfgs {
        assert!(c.validate().is_err());
        assert!(SynthCamera::new(c, ground.clone()).is_err());
    }
    let bad_grounds = vec![
        flat(vec![Marking::solid(
            vec![[0.0, 0.0]],
            0.05,
            MarkingColor::White,
        )]),
        flat(vec![Marking::solid(
            vec![[0.0, 0.0], [1.0, 0.0]],
            0.0,
            MarkingColor::White,
        )]),
        flat(vec![Marking::solid(
            vec![[0.0, 0.0], [f64::NAN, 0.0]],
            0.05,
            MarkingColor::White,
        )]),
        flat(vec![Marking {
            dashed: Some((0.0, 0.1)),
            ..Marking::solid(vec![[0.0, 0.0], [1.0, 0.0]], 0.05, MarkingColor::White)
        }]),
        Ground::Procedural {
            asphalt_gray: 0,
            noise_amplitude: 0,
            markings: vec![],
            shadows: vec![Shadow {
                polygon: vec![[0.0, 0.0], [1.0, 0.0]],
                factor: 0.5,
            }],
            wear: vec![],
        },
        Ground::Procedural {
            asphalt_gray: 0,
            noise_amplitude: 0,
            markings: vec![],
            shadows: vec![Shadow {
                polygon: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
                factor: f64::NAN,
            }],
            wear: vec![],
        },
        Ground::Texture {
            image: image::RgbImage::new(0, 0),
            px_per_m: 10.0,
            origin_px: [0.0, 0.0],
            y_down: false,
        },
        Ground::Texture {
            image: image::RgbImage::new(4, 4),
            px_per_m: 0.0,
            origin_px: [0.0, 0.0],
            y_down: false,
        },
        Ground::Texture {
            image: image::RgbImage::new(4, 4),
            px_per_m: 1.0,
            origin_px: [f64::NAN, 0.0],
            y_down: false,
        },
    ];
    for g in bad_grounds {
        assert!(SynthCamera::new(SynthConfig::default(), g).is_err());
    }
    assert!(straight_road(1.0, 1.0, &RoadStyle::f1tenth()).is_err());
    assert!(straight_road(f64::NAN, 1.0, &RoadStyle::f1tenth()).is_err());
    assert!(curved_road(0.3, 0.0, 1.0, &RoadStyle::f1tenth()).is_err());
    assert!(curved_road(5.0, 1.0, 0.0, &RoadStyle::f1tenth()).is_err());
    assert!(curved_road(f64::NAN, 0.0, 1.0, &RoadStyle::f1tenth()).is_err());
    assert!(lane_world(&[[0.0, 0.0], [0.0, 0.0]], &RoadStyle::f1tenth()).is_err());
    assert!(lane_world(
        &[[0.0, 0.0], [1.0, 0.0]],
        &RoadStyle {
            lane_width: -1.0,
            ..RoadStyle::f1tenth()
        }
    )
    .is_err());
    assert!(offset_polyline(&[[0.0, 0.0], [1.0, 0.0], [0.0, 0.01]], 0.1).is_err());
    assert!(monosim_texture("/nonexistent/track.png").is_err());
    // Strong distortion: corners without a ray render black, no error.
    let mut c = SynthConfig::default();
    c.camera.distortion.k1 = -0.6;
    let mut cam = SynthCamera::new(c, ground).unwrap();
    assert!(cam.render([0.0; 3]).is_ok());
}

#[test]
fn road_builders_offset_lines_and_lane_truth() {
    let style = RoadStyle::f1tenth();
    // Curved road: lines on circles of radius R ∓ w/2 about (0, R).
    for radius in [3.0, -5.0] {
        let road = curved_road(radius, -1.0, 12.0, &style).unwrap();
        let centre = [0.0, radius];
        let rad = |p: &[f64; 2]| ((p[0] - centre[0]).powi(2) + (p[1] - centre[1]).powi(2)).sqrt();
        for p in road.left_line() {
            assert!((rad(p) - (radius.abs() - radius.signum() * 0.4)).abs() < 1e-9);
        }
        for p in road.right_line() {
            assert!((rad(p) - (radius.abs() + radius.signum() * 0.4)).abs() < 1e-9);
        }
        // Truth at a pose 0.1 m left of the centre at s = 2 m, yawed 0.05 rad left.
        let th = 2.0 / radius;
        let c = [radius * th.sin(), radius * (1.0 - th.cos())];
        let n = [-th.sin(), th.cos()];
        let pose = [c[0] + 0.1 * n[0], c[1] + 0.1 * n[1], th + 0.05];
        let t = road.lane_truth(pose).unwrap();
        assert!((t.s - 3.0).abs() < 0.02, "{t:?}");
        assert!((t.lateral_offset - 0.1).abs() < 1e-5, "{t:?}");
        assert!((t.heading_error - 0.05).abs() < 1e-4, "{t:?}");
        assert!((t.curvature - 1.0 / radius).abs() < 1e-12);
    }
    // Generic offset: every offset segment parallel at exactly |d|.
    let path: Vec<[f64; 2]> = (0..50)
        .map(|i| {
            let x = f64::from(i) * 0.2;
            [x, 0.5 * (0.4 * x).sin()]
        })
        .collect();
    for d in [0.4, -0.4] {
        let off = offset_polyline(&path, d).unwrap();
        for (w, o) in path.windows(2).zip(off.windows(2)) {
            let dir = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
            let l = (dir[0] * dir[0] + dir[1] * dir[1]).sqrt();
            for q in o {
                let signed = (dir[0] * (q[1] - w[0][1]) - dir[1] * (q[0] - w[0][0])) / l;
                assert!((signed - d).abs() < 1e-9, "{signed} vs {d}");
            }
        }
    }
    // Lane truth on a generic path matches the curvature of a circle.
    let circle: Vec<[f64; 2]> = (0..100)
        .map(|i| {
            let a = f64::from(i) * 0.02;
            [10.0 * a.sin(), 10.0 * (1.0 - a.cos())]
        })
        .collect();
    let road = Road::from_path(&circle, &style).unwrap();
    let t = road
        .lane_truth([10.0 * 1.0f64.sin(), 10.0 * (1.0 - 1.0f64.cos()), 1.0])
        .unwrap();
    assert!(
        (t.curvature - 0.1).abs() < 1e-3
            && t.lateral_offset.abs() < 1e-3
            && t.heading_error.abs() < 1e-3,
        "{t:?}"
    );
    assert_eq!(lane_world(&circle, &style).unwrap(), road.ground().unwrap());
    assert_eq!(lane_markings_for_path(&circle, &style).unwrap().len(), 2);
    let with_centre = RoadStyle {
        center: Some(LineStyle::dashed(MarkingColor::Yellow, 0.3, 0.3)),
        ..style
    };
    assert_eq!(
        lane_markings_for_path(&circle, &with_centre).unwrap().len(),
        3
    );
    // Monosim centre line starts at the start pose and is closed.
    let cl = monosim_centerline(720);
    assert!(
        (cl[0][0] - MONOSIM_START_POSE[0]).abs() < 1e-9
            && (cl[0][1] - MONOSIM_START_POSE[1]).abs() < 1e-9
    );
    assert!((cl[0][0] - cl[720][0]).abs() < 1e-9);
}

#[test]
fn curved_road_lines_follow_the_exact_arcs() {
    // Coarse sampling (R/10) with bent segments must still render the arcs.
    for radius in [2.0, -3.5] {
        let cfg = rgb_cfg();
        let style = RoadStyle {
            asphalt_gray: ASPHALT as u8,
            noise_amplitude: 0,
            ..RoadStyle::f1tenth()
        };
        let road = curved_road(radius, -1.0, 6.0, &style).unwrap();
        let mut cam = SynthCamera::new(cfg.clone(), road.ground().unwrap()).unwrap();
        let pose = [0.1, 0.02, 0.03];
        let img = cam.render(pose).unwrap();
        let hw = style.marking_width / 2.0;
        let mut checked = 0;
        for v in (150u32..470).step_by(10) {
            for off in [0.4, -0.4] {
                // Exact offset arc: c(s) + o n(s), c(s) = (R sin(s/R), R (1 − cos(s/R))).
                let crossing = |dr: f64| {
                    let o = off + dr;
                    let proj = |sa: f64| {
                        let th = sa / radius;
                        let w = [
                            radius * th.sin() - o * th.sin(),
                            radius * (1.0 - th.cos()) + o * th.cos(),
                        ];
                        let q = to_vehicle(pose, w);
                        if q[0] < cfg.mount.x + 0.01 {
                            return None;
                        }
                        cfg.mount.ground_to_pixel(&cfg.camera, q[0], q[1])
                    };
                    let (mut lo, mut hi) = (0.0, 1.6_f64);
                    let vf = f64::from(v);
                    if !(proj(lo).is_none_or(|p| p[1] > vf) && proj(hi).is_some_and(|p| p[1] < vf))
                    {
                        return None;
                    }
                    for _ in 0..80 {
                        let mid = 0.5 * (lo + hi);
                        if proj(mid).is_none_or(|p| p[1] > vf) {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    proj(0.5 * (lo + hi)).map(|p| p[0])
                };
                let (Some(ua), Some(ub)) = (crossing(-hw), crossing(hw)) else {
                    continue;
                };
                let (ul, ur) = (ua.min(ub), ua.max(ub));
                if ul < 4.0 || ur > 635.0 {
                    continue;
                }
                let (s, m) = row_blob(&img, v, (ul - 4.0) as u32, (ur + 4.0) as u32);
                let (left, right) = (m - s / 2.0, m + s / 2.0);
                assert!(
                    (left - ul).abs() < 0.25 && (right - ur).abs() < 0.25,
                    "R {radius} row {v} line {off}: edges ({left:.3}, {right:.3}) vs arc ({ul:.3}, {ur:.3})"
                );
                checked += 1;
            }
        }
        assert!(
            checked >= 5,
            "only {checked} crossings checked for R {radius}"
        );
    }
}
