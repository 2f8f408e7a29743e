//! Per-side line styles and the road's appearance (worn paint, shadows, stop
//! lines, crossings) in scenario files (issue 13 item 2): they reach the
//! scenario, its lanekit road and the camera's frames, round-trip through
//! TOML and JSON, and bad values are configuration errors.
#![allow(clippy::unwrap_used)]

use lanekit::synth::{MarkingColor, SynthCamera};
use testbed::perception::CameraConfig;
use testbed::scenario::{Scale, Scenario, ScenarioFile};
use testbed::TestbedError;

const STYLED: &str = r#"
kind = "road"
name = "styled"
scale = "tenth"
waypoints = [[0, 0], [10, 0], [20, 0], [30, 0]]
left = { color = "yellow", dashed = [0.3, 0.2], width = 0.07 }
right = { color = "white" }
center = { color = "yellow", dashed = [0.5, 0.5] }

[[appearance.wear]]
line = "left"
s = [5.0, 8.0]
amount = 1.0

[[appearance.shadows]]
s = [12.0, 14.0]
factor = 0.4

[[appearance.stop_lines]]
s = 16.0

[[appearance.crossings]]
s = 22.0
kind = "zebra"
"#;

#[test]
fn per_side_styles_and_appearance_reach_the_road() {
    let sc = Scenario::from_toml_str(STYLED).unwrap();
    let st = &sc.road;
    let left = st.left.unwrap();
    assert_eq!(left.color, MarkingColor::Yellow);
    assert_eq!(left.dashed, Some((0.3, 0.2)));
    assert_eq!(left.width, Some(0.07));
    assert_eq!(st.right.unwrap().dashed, None);
    assert_eq!(st.center.unwrap().dashed, Some((0.5, 0.5)));
    let a = &sc.appearance;
    assert_eq!(
        (
            a.wear.len(),
            a.shadows.len(),
            a.stop_lines.len(),
            a.crossings.len()
        ),
        (1, 1, 1, 1)
    );
    let road = sc.road().unwrap();
    assert_eq!(road.appearance(), a);
    // The lines, the stop line and the zebra's stripes are all markings; the
    // same road without the appearance has only its three lines.
    let plain = Scenario {
        appearance: Default::default(),
        ..sc.clone()
    };
    let n_plain = plain.road().unwrap().markings().len();
    assert_eq!(n_plain, 3);
    assert!(road.markings().len() > n_plain + 2);
    let yellow_dashed = road
        .markings()
        .iter()
        .filter(|m| m.color == MarkingColor::Yellow && m.dashed == Some((0.3, 0.2)))
        .count();
    assert_eq!(yellow_dashed, 1, "the left line keeps its own style");
}

/// Mean grey level of the lower half of a frame taken `s` metres along the
/// straight road (the car on the centre line heading along it).
fn lower_half_mean(sc: &Scenario, s: f64) -> f64 {
    let cfg = CameraConfig {
        sensor_noise_std: 0.0,
        ..CameraConfig::default()
    };
    let synth = cfg.synth_for(sc.scale, sc.road.lane_width);
    let mut cam = SynthCamera::new(synth, sc.road().unwrap().ground().unwrap()).unwrap();
    let x0 = sc.centerline[0][0];
    let img = cam.render([x0 + s, 0.0, 0.0]).unwrap();
    let (w, h) = img.dimensions();
    let mut sum = 0.0;
    for y in h / 2..h {
        for x in 0..w {
            sum += f64::from(img.get_pixel(x, y)[1]);
        }
    }
    sum / f64::from(w * (h - h / 2))
}

#[test]
fn a_shadow_in_a_builtin_file_darkens_the_cameras_frames() {
    let plain = Scenario::builtin("straight", Scale::Tenth).unwrap();
    let file = r#"
kind = "builtin"
name = "straight"
[[appearance.shadows]]
s = [0.0, 1000.0]
factor = 0.5
"#;
    let dark = Scenario::from_toml_str(file).unwrap();
    assert_eq!(dark.appearance.shadows.len(), 1);
    assert_eq!(dark.centerline, plain.centerline);
    let (a, b) = (lower_half_mean(&plain, 5.0), lower_half_mean(&dark, 5.0));
    // Everything on the ground in the shadow is multiplied by its factor.
    assert!((b / a - 0.5).abs() < 0.05, "plain {a:.1}, shadowed {b:.1}");
}

#[test]
fn styled_files_round_trip_through_toml_and_json() {
    let file = ScenarioFile::from_toml_str(STYLED).unwrap();
    let sc = file.build(Scale::Tenth).unwrap();
    let back = ScenarioFile::from_toml_str(&file.to_toml_string().unwrap()).unwrap();
    assert_eq!(back, file);
    let back = ScenarioFile::from_json_str(&file.to_json_string().unwrap()).unwrap();
    assert_eq!(back, file);
    // The built scenario itself serialises with its appearance.
    let json = serde_json::to_string(&sc).unwrap();
    assert_eq!(serde_json::from_str::<Scenario>(&json).unwrap(), sc);
    // A plain scenario writes no appearance key.
    let plain = serde_json::to_value(Scenario::builtin("curve", Scale::Tenth).unwrap()).unwrap();
    assert!(plain.get("appearance").is_none());
}

fn config_err(text: &str) -> String {
    match Scenario::from_toml_str(text) {
        Err(e @ TestbedError::InvalidConfig(_)) => e.to_string(),
        other => panic!("expected a configuration error, got {other:?}"),
    }
}

#[test]
fn bad_appearance_and_styles_are_configuration_errors() {
    let road = "kind = \"road\"\nwaypoints = [[0, 0], [10, 0]]\n";
    let e = config_err(&format!(
        "{road}[[appearance.shadows]]\ns = [2.0, 1.0]\nfactor = 0.5\n"
    ));
    assert!(e.contains("shadow"), "{e}");
    let e = config_err(&format!(
        "{road}[[appearance.wear]]\nline = \"left\"\ns = [1.0, 2.0]\namount = 1.5\n"
    ));
    assert!(e.contains("wear"), "{e}");
    let e = config_err(&format!(
        "{road}center_line = true\ncenter = {{ color = \"white\" }}\n"
    ));
    assert!(e.contains("center"), "{e}");
    let e = config_err(&format!(
        "{road}left = {{ color = \"white\", width = 5.0 }}\n"
    ));
    assert!(e.contains("width"), "{e}");
    let e = config_err(
        "kind = \"builtin\"\nname = \"curve\"\n[[appearance.crossings]]\ns = 3.0\nangle = 1.5\n",
    );
    assert!(e.contains("angle"), "{e}");
    // Unknown keys inside the appearance are parse errors.
    match Scenario::from_toml_str(&format!(
        "{road}[[appearance.shadows]]\ns = [1.0, 2.0]\nfactor = 0.5\nblur = 1\n"
    )) {
        Err(TestbedError::Parse { .. }) => {}
        other => panic!("expected a parse error, got {other:?}"),
    }
}

fn random_cfg(scale: Scale) -> testbed::roads::RoadGenConfig {
    testbed::roads::RoadGenConfig {
        appearance: testbed::roads::Appearance::Random,
        ..testbed::roads::RoadGenConfig::new(scale)
    }
}

/// `--appearance random` paints the same roads: geometry, speed and start
/// are the plain road's of the seed, only the painting keys are drawn, the
/// same for the same seed; over 60 seeds every feature kind occurs, every
/// feature lies on the road, and every road builds and renders.
#[test]
fn random_appearance_paints_the_plain_roads_reproducibly() {
    use testbed::roads::{generate, Appearance, RoadGenConfig};
    let mut seen = [0usize; 6];
    for scale in [Scale::Tenth, Scale::Full] {
        for seed in 0..30u64 {
            let plain = generate(seed, &RoadGenConfig::new(scale)).unwrap();
            let a = generate(seed, &random_cfg(scale)).unwrap();
            let b = generate(seed, &random_cfg(scale)).unwrap();
            assert_eq!(a.file, b.file, "seed {seed}: reproducible");
            let (p, r) = (&plain.scenario, &a.scenario);
            assert_eq!(p.centerline, r.centerline, "seed {seed}: same geometry");
            assert_eq!(p.speed, r.speed, "seed {seed}: same speed");
            assert_eq!(p.initial, r.initial);
            assert!(p.appearance.is_empty());
            let len = r.centerline_length();
            let ap = &r.appearance;
            let inside = |s: f64| (0.0..=len).contains(&s);
            assert!(ap.wear.iter().all(|w| inside(w.s[0])));
            assert!(ap.shadows.iter().all(|w| inside(w.s[0])));
            assert!(ap.stop_lines.iter().all(|w| inside(w.s)));
            assert!(ap.crossings.iter().all(|w| inside(w.s)));
            let st = &r.road;
            seen[0] += usize::from(st.left.is_some_and(|l| l.dashed.is_some()));
            seen[1] += usize::from(st.center.is_some());
            seen[2] += ap.wear.len();
            seen[3] += ap.shadows.len();
            seen[4] += ap.stop_lines.len();
            seen[5] += ap.crossings.len();
            // The painting reaches the ground the camera renders.
            r.road().unwrap().ground().unwrap();
        }
        // Plain stays the default.
        assert_eq!(RoadGenConfig::new(scale).appearance, Appearance::Plain);
    }
    assert!(seen.iter().all(|&n| n > 0), "feature counts {seen:?}");
}

#[test]
fn the_appearance_parses_from_its_name() {
    use testbed::roads::Appearance;
    assert_eq!("Random".parse::<Appearance>().unwrap(), Appearance::Random);
    assert_eq!(" plain ".parse::<Appearance>().unwrap(), Appearance::Plain);
    let e = "shiny".parse::<Appearance>().unwrap_err().to_string();
    assert!(e.contains("plain, random"), "{e}");
}

#[test]
fn sparse_dashes_of_generated_road_1140_are_acquired_from_the_start() {
    // Issue 13: generated 1:10 road 1140 (random painting) has a 0.6 m
    // yellow dash every 2.08 m on the left and a 0.32 m white dash every
    // 2.22 m on the right. Driven along its centre line from the start, its
    // camera frames gave no lane at all: the right line covers 18 % of its
    // rows (20 % for a line alone), and the lane of one dash of each line
    // has a heading sigma beyond the lost bound. With the pair's coverage
    // counted together and the tentative lane it is found within a few
    // frames (at frame 6 when this test was written).
    use lanekit::pipeline::LanePipeline;
    use lanekit::search::LaneStatus;
    use testbed::perception::{odometry_between, Renderer};
    use testbed::roads::{generate, Appearance, RoadGenConfig};
    let cfg = RoadGenConfig {
        appearance: Appearance::Random,
        ..RoadGenConfig::new(Scale::Tenth)
    };
    let sc = generate(1140, &cfg).unwrap().scenario;
    let road = sc.road().unwrap();
    let lw = sc.road.lane_width;
    let cc = CameraConfig {
        renderer: Renderer::Fast,
        ..CameraConfig::default()
    };
    let mut cam = SynthCamera::new(cc.synth_for(sc.scale, lw), road.ground().unwrap()).unwrap();
    let mut pipe = LanePipeline::new(cc.pipeline_for(sc.scale, lw)).unwrap();
    let c = road.center();
    let (dt, v) = (1.0 / 30.0, sc.speed.at(0.0));
    // Poses on the first (straight) 2 m of the centre polyline.
    let heading = (c[1][1] - c[0][1]).atan2(c[1][0] - c[0][0]);
    let pose = |s: f64| {
        [
            c[0][0] + s * heading.cos(),
            c[0][1] + s * heading.sin(),
            heading,
        ]
    };
    assert!(
        road.lane_truth(pose(2.0)).unwrap().curvature.abs() < 1e-9,
        "the road starts straight"
    );
    let mut img = image::RgbImage::new(cam.width(), cam.height());
    let mut first = None;
    for i in 0..40 {
        let (p0, p) = (
            pose(0.5 + (i as f64 - 1.0) * v * dt),
            pose(0.5 + i as f64 * v * dt),
        );
        cam.render_fast_into(p, &mut img).unwrap();
        let est = if i == 0 {
            pipe.process(&img, v).unwrap()
        } else {
            pipe.process(&img, odometry_between(p0, p, dt)).unwrap()
        };
        if est.status == LaneStatus::Lost {
            assert!(first.is_none(), "frame {i}: lost again");
            continue;
        }
        first.get_or_insert(i);
        let truth = road.lane_truth(p).unwrap();
        let de = est.lateral_offset - truth.lateral_offset;
        assert!(de.abs() < 0.02, "frame {i}: offset error {de}");
    }
    let first = first.expect("a lane is acquired");
    assert!(first <= 12, "first lane at frame {first}");
}
