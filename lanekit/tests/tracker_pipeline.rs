//! The lane tracker in the pipeline, on frames of the synthetic camera
//! driven along known roads (truth: `Road::lane_truth` at the rear axle)
//! and on random-noise frames.
#![allow(clippy::unwrap_used)]

#[path = "common/drive.rs"]
mod drive;

use drive::{errors, odometry_between, path_from_curvature, pose_on, XorShift};
use image::RgbImage;
use lanekit::pipeline::{LanePipeline, PipelineConfig};
use lanekit::search::{LaneEstimate, LaneStatus};
use lanekit::synth::{Ground, Marking, MarkingColor, Road, RoadStyle, SynthCamera, SynthConfig};
use lanekit::tracker::Odometry;

/// Every preset with its frame size.
fn presets() -> Vec<(&'static str, PipelineConfig)> {
    vec![
        ("synthetic_f1tenth", PipelineConfig::synthetic_f1tenth()),
        ("synthetic_full_size", PipelineConfig::synthetic_full_size()),
        ("monosim", PipelineConfig::monosim()),
        ("udacity_advanced", PipelineConfig::udacity_advanced()),
        ("udacity_p1", PipelineConfig::udacity_p1()),
    ]
}

/// Noise frames of several kinds: i.i.d. uniform colour, grey Gaussian
/// (σ 25 and 60 around mid grey), salt and pepper (5 % and 30 %), and
/// uniform noise over a dark frame's lower half only.
fn noise_frame(kind: usize, w: u32, h: u32, rng: &mut XorShift) -> RgbImage {
    let mut img = RgbImage::new(w, h);
    for (_, v, p) in img.enumerate_pixels_mut() {
        let px = match kind {
            0 => {
                let r = rng.next_u64();
                [r as u8, (r >> 8) as u8, (r >> 16) as u8]
            }
            1 | 2 => {
                let s = if kind == 1 { 25.0 } else { 60.0 };
                let g = (128.0 + s * rng.normal()).clamp(0.0, 255.0) as u8;
                [g, g, g]
            }
            3 | 4 => {
                let d = if kind == 3 { 0.05 } else { 0.3 };
                let u = rng.uniform();
                if u < 0.5 * d {
                    [255, 255, 255]
                } else if u < d {
                    [0, 0, 0]
                } else {
                    [90, 90, 90]
                }
            }
            _ => {
                if v > h / 2 {
                    let r = rng.next_u64();
                    [r as u8, (r >> 8) as u8, (r >> 16) as u8]
                } else {
                    [20, 20, 20]
                }
            }
        };
        *p = image::Rgb(px);
    }
    img
}

/// Issue 16 item 10: random-noise frames never count as lanes (never `Ok`
/// or `OneSide`), for every preset, frame by frame from a fresh state and
/// as a sequence. `LANEKIT_NOISE_FRAMES` sets the frames per kind and
/// preset (default 6; run once with 200).
#[test]
fn noise_frames_never_count_as_lanes() {
    let per_kind: usize = std::env::var("LANEKIT_NOISE_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(6);
    let mut counts = [0usize; 4];
    for (name, cfg) in presets() {
        let (w, h) = (cfg.input_width, cfg.input_height);
        let mut pipe = LanePipeline::new(cfg).unwrap();
        for kind in 0..6 {
            let mut rng = XorShift(0x9E37_79B9_7F4A_7C15 ^ ((kind as u64 + 1) * 7919));
            for i in 0..per_kind {
                let img = noise_frame(kind, w, h, &mut rng);
                if i % 2 == 0 {
                    pipe.reset();
                }
                let est = pipe.process(&img, 1.0 + i as f64).unwrap();
                counts[est.status as usize] += 1;
                assert!(
                    !matches!(est.status, LaneStatus::Ok | LaneStatus::OneSide),
                    "{name}: noise kind {kind} frame {i} counted as a lane: {est:?}"
                );
            }
        }
    }
    println!("statuses over the noise frames (ok, one_side, predicted, lost): {counts:?}");
}

/// The 1:10 camera and pipeline with a road style.
fn f1tenth_camera(road: &Road) -> (SynthCamera, LanePipeline) {
    let cam = SynthCamera::new(SynthConfig::f1tenth_default(), road.ground().unwrap()).unwrap();
    let pipe = LanePipeline::new(PipelineConfig::synthetic_f1tenth()).unwrap();
    (cam, pipe)
}

/// Which of the synthetic camera's renderers draws the frames.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Renderer {
    /// [`SynthCamera::render_into`], the reference renderer.
    Reference,
    /// [`SynthCamera::render_fast_into`], the closed loop's.
    Fast,
}

/// Drives `poses` (every `dt` s) through the camera and pipeline, with
/// the odometry between them.
fn drive_poses(
    cam: &mut SynthCamera,
    pipe: &mut LanePipeline,
    road: &Road,
    poses: &[[f64; 3]],
    dt: f64,
    renderer: Renderer,
) -> Vec<(LaneEstimate, (f64, f64))> {
    let mut img = RgbImage::new(cam.width(), cam.height());
    let mut out = Vec::with_capacity(poses.len());
    for (i, p) in poses.iter().enumerate() {
        match renderer {
            Renderer::Reference => cam.render_into(*p, &mut img).unwrap(),
            Renderer::Fast => cam.render_fast_into(*p, &mut img).unwrap(),
        }
        let odo = if i == 0 {
            Odometry::new(0.0, 0.0, dt)
        } else {
            odometry_between(poses[i - 1], *p, dt)
        };
        let est = pipe.process(&img, odo).unwrap().clone();
        let truth = road.lane_truth(*p).unwrap();
        if std::env::var("LANEKIT_VERBOSE").is_ok() {
            println!(
                "frame {i}: {:?} e {:+.4} (truth {:+.4}) psi {:+.4} (truth {:+.4}) k {:+.3} (truth {:+.3}) k' {:+.3} w {:.3} sd {:?} px {}/{} method {:?}",
                est.status,
                est.lateral_offset,
                truth.lateral_offset,
                est.heading_error,
                truth.heading_error,
                est.curvature,
                truth.curvature,
                est.state.map_or(f64::NAN, |s| s.curvature_rate),
                est.lane_width,
                est.offset_heading_std(),
                est.left_pixels,
                est.right_pixels,
                pipe.tracker().method()
            );
        }
        out.push((est.clone(), errors(&est, &truth)));
    }
    out
}

/// Drives `frames` frames (30 Hz) along the road of `style` built from the
/// curvature `pieces` (from x = −1 m, see `path_from_curvature`), `e_y` m
/// left of its centre, from arc length `s0` m on in steps of `step` m.
fn drive_road(
    style: &RoadStyle,
    pieces: &[(f64, f64, f64)],
    (s0, step, e_y): (f64, f64, f64),
    frames: usize,
    renderer: Renderer,
) -> Vec<(LaneEstimate, (f64, f64))> {
    let (pts, hd) = path_from_curvature([-1.0, 0.0, 0.0], pieces, 0.01);
    let road = Road::from_path(&pts, style).unwrap();
    let (mut cam, mut pipe) = f1tenth_camera(&road);
    let poses: Vec<[f64; 3]> = (0..frames)
        .map(|i| pose_on(&pts, &hd, 0.01, s0 + i as f64 * step, e_y, 0.0))
        .collect();
    drive_poses(&mut cam, &mut pipe, &road, &poses, 1.0 / 30.0, renderer)
}

/// The hairpin of issue 13 at 1:10: 2 m straight, a 0.6 m clothoid into a
/// R = 1.2 m left bend turning 180°, 0.6 m back out, 2 m straight; the car
/// 1.5 m/s at 30 Hz, weaving ±4 cm around the centre line.
fn hairpin() -> (Road, Vec<[f64; 3]>) {
    let ds = 0.01;
    let k = 1.0 / 1.2;
    let arc = std::f64::consts::PI * 1.2 - 0.6;
    let (pts, hd) = path_from_curvature(
        [-1.0, 0.0, 0.0],
        &[
            (3.0, 0.0, 0.0),
            (0.6, 0.0, k),
            (arc, k, k),
            (0.6, k, 0.0),
            (3.0, 0.0, 0.0),
        ],
        ds,
    );
    let road = Road::from_path(&pts, &RoadStyle::f1tenth()).unwrap();
    let v = 1.5 / 30.0;
    let n = ((1.0 + 0.6 + arc + 0.6 + 2.0) / v) as usize;
    let poses = (0..n)
        .map(|i| {
            let s = 1.0 + i as f64 * v;
            let e = 0.04 * (0.9 * s).sin();
            pose_on(&pts, &hd, ds, s, e, 0.02 * (0.9 * s).cos())
        })
        .collect();
    (road, poses)
}

#[test]
fn hairpin_is_tracked_with_odometry_and_no_line_goes_to_the_wrong_side() {
    let (road, poses) = hairpin();
    let (mut cam, mut pipe) = f1tenth_camera(&road);
    let run = drive_poses(
        &mut cam,
        &mut pipe,
        &road,
        &poses,
        1.0 / 30.0,
        Renderer::Reference,
    );
    let mut worst = (0.0f64, 0.0f64);
    let mut counts = [0usize; 4];
    for (i, (est, (ey, epsi))) in run.iter().enumerate() {
        counts[est.status as usize] += 1;
        if i > 0 {
            assert_ne!(est.status, LaneStatus::Lost, "frame {i}: {est:?}");
        }
        if est.status != LaneStatus::Lost {
            worst = (worst.0.max(ey.abs()), worst.1.max(epsi.abs()));
            // A line given to the wrong side is off by a lane width (0.8 m).
            assert!(
                ey.abs() < 0.04,
                "frame {i}: offset error {ey} ({:?})",
                est.status
            );
            assert!(
                epsi.abs() < 3f64.to_radians(),
                "frame {i}: heading error {epsi}"
            );
        }
    }
    println!(
        "hairpin: {} frames, statuses (ok, one_side, predicted, lost) {counts:?}, worst offset {:.4} m, heading {:.3} deg",
        run.len(),
        worst.0,
        worst.1.to_degrees()
    );
}

/// A straight 1:10 road with a stop line across the lane and a crossing
/// road (two lines at right angles) ahead.
fn straight_with_stop_line_and_crossing() -> Road {
    let style = RoadStyle::f1tenth();
    let (pts, _) = path_from_curvature([-1.0, 0.0, 0.0], &[(12.0, 0.0, 0.0)], 0.01);
    Road::from_path(&pts, &style).unwrap()
}

fn ground_with_extras(road: &Road) -> Ground {
    let mut markings: Vec<Marking> = road.markings();
    let w = road.style().marking_width;
    // Stop line at x = 3 m, 0.1 m wide, across the lane.
    markings.push(Marking::solid(
        vec![[3.0, -0.4], [3.0, 0.4]],
        0.1,
        MarkingColor::White,
    ));
    // A crossing road's two lines at x = 6 m and 6.8 m, far beyond the lane.
    for x in [6.0, 6.8] {
        markings.push(Marking::solid(
            vec![[x, -3.0], [x, 3.0]],
            w,
            MarkingColor::White,
        ));
    }
    Ground::Procedural {
        asphalt_gray: road.style().asphalt_gray,
        noise_amplitude: road.style().noise_amplitude,
        markings,
        shadows: Vec::new(),
        wear: Vec::new(),
    }
}

#[test]
fn stop_lines_and_crossings_are_not_lane_lines() {
    let road = straight_with_stop_line_and_crossing();
    let mut cam =
        SynthCamera::new(SynthConfig::f1tenth_default(), ground_with_extras(&road)).unwrap();
    let mut pipe = LanePipeline::new(PipelineConfig::synthetic_f1tenth()).unwrap();
    let v = 1.5 / 30.0;
    let poses: Vec<[f64; 3]> = (0..150)
        .map(|i| [i as f64 * v, 0.05, 0.01 * (i as f64 * 0.1).sin()])
        .collect();
    let run = drive_poses(
        &mut cam,
        &mut pipe,
        &road,
        &poses,
        1.0 / 30.0,
        Renderer::Reference,
    );
    let mut worst = 0.0f64;
    for (i, (est, (ey, epsi))) in run.iter().enumerate() {
        assert!(
            matches!(
                est.status,
                LaneStatus::Ok | LaneStatus::OneSide | LaneStatus::Predicted
            ),
            "frame {i}: {est:?}"
        );
        worst = worst.max(ey.abs());
        assert!(ey.abs() < 0.02, "frame {i}: offset error {ey} {est:?}");
        assert!(
            epsi.abs() < 1.5f64.to_radians(),
            "frame {i}: heading error {epsi}"
        );
    }
    println!("stop line and crossing: worst offset error {worst:.4} m");
}

#[test]
fn lost_only_when_the_covariance_passes_its_bound() {
    // Track a straight road, then frames of bare asphalt: the estimate is
    // the prediction (status Predicted) while its offset and heading
    // standard deviations are within the bound, then Lost.
    let style = RoadStyle::f1tenth();
    let (pts, hd) = path_from_curvature([-1.0, 0.0, 0.0], &[(20.0, 0.0, 0.0)], 0.01);
    let road = Road::from_path(&pts, &style).unwrap();
    let (mut cam, mut pipe) = f1tenth_camera(&road);
    let mut bare = SynthCamera::new(
        SynthConfig::f1tenth_default(),
        Ground::Procedural {
            asphalt_gray: style.asphalt_gray,
            noise_amplitude: style.noise_amplitude,
            markings: Vec::new(),
            shadows: Vec::new(),
            wear: Vec::new(),
        },
    )
    .unwrap();
    let dt = 1.0 / 30.0;
    let mut img = RgbImage::new(640, 480);
    let mut prev = pose_on(&pts, &hd, 0.01, 0.0, 0.0, 0.0);
    let bound = pipe.config().tracker.filter.max_offset_std;
    let hbound = pipe.config().tracker.filter.max_heading_std;
    let mut seen_predicted = 0;
    let mut lost_at = None;
    for i in 0..400 {
        let p = pose_on(&pts, &hd, 0.01, 0.05 * i as f64, 0.0, 0.0);
        if i < 20 {
            cam.render_into(p, &mut img).unwrap();
        } else {
            bare.render_into(p, &mut img).unwrap();
        }
        let est = pipe
            .process(&img, odometry_between(prev, p, dt))
            .unwrap()
            .clone();
        prev = p;
        if i < 20 {
            assert_eq!(est.status, LaneStatus::Ok, "frame {i}");
            continue;
        }
        match est.status {
            LaneStatus::Predicted => {
                assert!(lost_at.is_none(), "frame {i}: predicted after lost");
                let (se, sh) = est.offset_heading_std().unwrap();
                assert!(se <= bound && sh <= hbound, "frame {i}: {se} {sh}");
                seen_predicted += 1;
            }
            LaneStatus::Lost => {
                lost_at.get_or_insert(i);
            }
            s => panic!("frame {i}: bare asphalt gave {s:?}"),
        }
    }
    assert!(seen_predicted > 10, "{seen_predicted}");
    assert!(lost_at.is_some(), "never lost");
    println!("predicted for {seen_predicted} frames, lost at frame {lost_at:?}");
}

#[test]
fn noise_after_a_tracked_lane_is_never_a_lane() {
    // A lane tracked for a second, then noise frames: the estimate is the
    // prediction (its covariance growing) until lost, never `Ok`/`OneSide`.
    let style = RoadStyle::f1tenth();
    let (pts, hd) = path_from_curvature([-1.0, 0.0, 0.0], &[(30.0, 0.0, 0.0)], 0.01);
    let road = Road::from_path(&pts, &style).unwrap();
    let (mut cam, mut pipe) = f1tenth_camera(&road);
    let mut img = RgbImage::new(640, 480);
    let dt = 1.0 / 30.0;
    let mut prev = pose_on(&pts, &hd, 0.01, 0.0, 0.0, 0.0);
    let mut rng = XorShift(77);
    let mut statuses = [0usize; 4];
    for i in 0..120 {
        let p = pose_on(&pts, &hd, 0.01, 0.05 * i as f64, 0.02, 0.0);
        if i < 30 {
            cam.render_into(p, &mut img).unwrap();
        } else {
            img = noise_frame(i % 6, 640, 480, &mut rng);
        }
        let est = pipe
            .process(&img, odometry_between(prev, p, dt))
            .unwrap()
            .clone();
        prev = p;
        if i >= 30 {
            statuses[est.status as usize] += 1;
            assert!(
                matches!(est.status, LaneStatus::Predicted | LaneStatus::Lost),
                "noise frame {i}: {est:?}"
            );
        }
    }
    println!("noise after tracking (ok, one_side, predicted, lost): {statuses:?}");
}

#[test]
fn lines_stay_measured_while_a_zebra_or_a_crossing_road_is_in_view() {
    // Issue 13: a zebra's stripes run along the road, side by side across
    // the lane, and look like lane lines in the bird's-eye view; a crossing
    // road's lines run across it. Their rows (paint over more than 30 % of
    // the lane's interior) are skipped, so the lines' other rows still
    // measure them: no frame falls back to the prediction while the car
    // approaches and crosses (before, 0.9 s of prediction and a safe stop
    // on a generated road with a zebra), and the estimate stays on truth.
    use lanekit::synth::{Crossing, CrossingKind, RoadAppearance};
    let style = RoadStyle::f1tenth();
    let (pts, hd) = path_from_curvature([-1.0, 0.0, 0.0], &[(14.0, 0.0, 0.0)], 0.01);
    for kind in [CrossingKind::Zebra, CrossingKind::Road] {
        let crossing = Crossing {
            s: 6.0,
            kind,
            width: None,
            angle: if kind == CrossingKind::Road { 0.3 } else { 0.0 },
            extent: None,
            line: None,
            stripes: None,
            gap: None,
        };
        let appearance = RoadAppearance {
            crossings: vec![crossing],
            ..RoadAppearance::default()
        };
        let road = Road::from_path(&pts, &style)
            .unwrap()
            .with_appearance(appearance)
            .unwrap();
        let (mut cam, mut pipe) = f1tenth_camera(&road);
        let v = 1.5 / 30.0;
        let poses: Vec<[f64; 3]> = (0..120)
            .map(|i| pose_on(&pts, &hd, 0.01, 2.0 + i as f64 * v, 0.03, 0.0))
            .collect();
        let run = drive_poses(
            &mut cam,
            &mut pipe,
            &road,
            &poses,
            1.0 / 30.0,
            Renderer::Reference,
        );
        let mut predicted = 0;
        for (i, (est, (ey, epsi))) in run.iter().enumerate() {
            let ctx = format!("{kind:?} frame {i}");
            assert_ne!(est.status, LaneStatus::Lost, "{ctx}: {est:?}");
            predicted += usize::from(est.status == LaneStatus::Predicted);
            assert!(ey.abs() < 0.02, "{ctx}: offset error {ey}");
            assert!(
                epsi.abs() < 1.5f64.to_radians(),
                "{ctx}: heading error {epsi}"
            );
        }
        // A road crossing interrupts our lines over its width, so a few
        // frames there may be predicted; a zebra leaves them whole.
        let allowed = if kind == CrossingKind::Zebra { 0 } else { 10 };
        assert!(
            predicted <= allowed,
            "{kind:?}: {predicted} predicted frames"
        );
    }
}

#[test]
fn lines_stay_measured_beside_a_painted_centre_line() {
    // Issue 13: a road whose centre line is painted (dashes half a lane from
    // each edge line) and whose right edge is dashed. The band searched
    // around a predicted line grows with its uncertainty far ahead; when it
    // reached half a lane, the centre dashes were taken for the right line
    // in its gaps and counted as clutter against the left one, so both
    // lines were rejected from the second frame on and the lane was only
    // predicted, or the right one rejected (before the band stopped at a
    // quarter lane: 121 of these 160 frames Ok, 39 one-sided, and generated
    // roads with a centre line ended in safe stops; now 159 Ok, and the same
    // estimates as on this road without its centre line). Straight, then
    // into a 4 m-radius bend and out of it again, at 1.5 m/s, 3 cm left of
    // the centre.
    let mut style = RoadStyle::f1tenth();
    style.center = Some(lanekit::synth::LineStyle::dashed(
        MarkingColor::White,
        0.5,
        0.5,
    ));
    style.right = Some(lanekit::synth::LineStyle::dashed(
        MarkingColor::White,
        0.6,
        0.9,
    ));
    let pieces = [
        (4.0, 0.0, 0.0),
        (1.5, 0.0, 0.25),
        (3.0, 0.25, 0.25),
        (1.5, 0.25, 0.0),
        (4.0, 0.0, 0.0),
    ];
    let run = drive_road(
        &style,
        &pieces,
        (1.0, 1.5 / 30.0, 0.03),
        160,
        Renderer::Reference,
    );
    let mut both = 0;
    for (i, (est, (ey, epsi))) in run.iter().enumerate() {
        let ctx = format!("frame {i}");
        assert!(
            matches!(est.status, LaneStatus::Ok | LaneStatus::OneSide),
            "{ctx}: {est:?}"
        );
        both += usize::from(est.status == LaneStatus::Ok);
        // The bend's entry and exit lag (by up to 2.4° and 1.5 cm, as
        // without the centre line).
        assert!(ey.abs() < 0.02, "{ctx}: offset error {ey}");
        assert!(
            epsi.abs() < 3f64.to_radians(),
            "{ctx}: heading error {epsi}"
        );
    }
    assert!(
        both * 20 >= run.len() * 19,
        "{both} of {} frames Ok",
        run.len()
    );
}

#[test]
fn a_filter_the_gates_lock_out_is_replaced_by_the_lane_found_anew() {
    // Issue 13: two 1.4 m-radius hairpins (0.4 m clothoids, 3 m straights
    // around them), a sparse dashed left line and a solid right one, at
    // 1.4 m/s on the centre line. Leaving a hairpin the filter kept a wrong
    // curvature with a small covariance, the χ² gates rejected the painted
    // lines that would correct it, and the lane was predicted off the road:
    // 307 of these 332 frames predicted or lost in one run, errors of
    // metres. After three gated frames the lane is now searched anew in the
    // frame and replaces the track.
    let mut style = RoadStyle::f1tenth();
    style.left = Some(lanekit::synth::LineStyle::dashed(
        MarkingColor::White,
        0.566,
        1.982,
    ));
    style.right = Some(lanekit::synth::LineStyle::solid(MarkingColor::Yellow));
    let k = 0.7;
    let pieces = [
        (3.0, 0.0, 0.0),
        (0.4, 0.0, k),
        (3.1, k, k),
        (0.4, k, 0.0),
        (3.0, 0.0, 0.0),
        (0.4, 0.0, -k),
        (3.1, -k, -k),
        (0.4, -k, 0.0),
        (3.0, 0.0, 0.0),
    ];
    // The fast renderer (the closed loop's): its frames differ from the
    // reference renderer's in the asphalt noise, and the lock-out needs the
    // particular wrong curvature they led to.
    let run = drive_road(&style, &pieces, (1.0, 1.4 / 30.0, 0.0), 332, Renderer::Fast);
    let (mut blind, mut longest) = (0usize, 0usize);
    for (i, (est, (ey, _))) in run.iter().enumerate() {
        if matches!(est.status, LaneStatus::Predicted | LaneStatus::Lost) {
            blind += 1;
            longest = longest.max(blind);
        } else {
            blind = 0;
        }
        if est.status != LaneStatus::Lost {
            assert!(ey.abs() < 0.25, "frame {i}: offset error {ey}: {est:?}");
        }
    }
    assert!(longest <= 30, "{longest} frames in a row without a line");
}

#[test]
fn sparse_dashes_on_both_sides_start_a_track_after_a_few_frames() {
    // Issue 13 (generated road 1140): a 0.6 m dash every 2.08 m on the left,
    // a 0.32 m dash every 2.22 m on the right (14 % duty), as at 1:10. In one
    // frame the view holds one dash of each: too few rows for a line alone,
    // and too short for the lane's direction (heading σ 0.22 rad, beyond the
    // lost bound), so no lane was ever acquired and the car stopped at once.
    // The pair now passes together, and the lane acquired beyond the bound
    // is predicted with the odometry and updated as a track until its
    // covariance is within the bound (tentative, reported `Lost` till then).
    let mut style = RoadStyle::f1tenth();
    style.left = Some(
        lanekit::synth::LineStyle::dashed(MarkingColor::Yellow, 0.603, 1.473).with_width(0.055),
    );
    style.right = Some(
        lanekit::synth::LineStyle::dashed(MarkingColor::White, 0.323, 1.897).with_width(0.044),
    );
    // A straight: what is asserted is the start of the track. (Entering a
    // tight bend with lines this sparse is not yet tracked: the lane is
    // predicted with the straight's curvature until it is lost.)
    let pieces = [(9.0, 0.0, 0.0)];
    let run = drive_road(
        &style,
        &pieces,
        (0.5, 1.2 / 30.0, 0.02),
        150,
        Renderer::Fast,
    );
    let first = run
        .iter()
        .position(|(e, _)| e.status != LaneStatus::Lost)
        .expect("a lane is acquired");
    assert!(first <= 15, "first lane at frame {first}");
    for (i, (est, (ey, epsi))) in run.iter().enumerate().skip(first) {
        assert!(est.status != LaneStatus::Lost, "frame {i}: lost again");
        assert!(ey.abs() < 0.02, "frame {i}: offset error {ey}: {est:?}");
        assert!(
            epsi.abs() < 3f64.to_radians(),
            "frame {i}: heading error {epsi}"
        );
    }
}
