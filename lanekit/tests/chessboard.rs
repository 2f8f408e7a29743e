#![allow(clippy::unwrap_used)]
//! Chessboard corner detection: OpenCV 5.1 parity on the Udacity camera_cal
//! photos (fixture written by scripts/fixtures/opencv_calibration.py), a
//! synthetic anti-aliased board under a known homography, and bad input.

use image::GrayImage;
use lanekit::calib::chessboard::{corner_subpix, find_chessboard_corners, ChessboardConfig};
use lanekit::LaneError;

fn photo_path(name: &str) -> String {
    format!(
        "{}/../data/udacity/CarND-Advanced-Lane-Lines/camera_cal/{name}",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// Grey as the fixture's `cv2.cvtColor(cv2.imread(f), COLOR_BGR2GRAY)`:
/// lanekit's bit-exact OpenCV grey conversion (the image crate's own luma
/// uses Rec. 709 weights, not OpenCV's Rec. 601).
fn load_gray(name: &str) -> GrayImage {
    let rgb = image::open(photo_path(name)).unwrap().to_rgb8();
    lanekit::color::to_gray(&rgb, lanekit::ChannelOrder::Rgb)
}

fn fixture() -> serde_json::Value {
    let path = format!(
        "{}/tests/data/opencv_calibration.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The four labellings of a `cols × rows` grid that keep rows as rows.
fn variants(c: &[[f64; 2]], cols: usize, rows: usize) -> Vec<Vec<[f64; 2]>> {
    let mut out = Vec::new();
    for &(fr, fc) in &[(false, false), (true, false), (false, true), (true, true)] {
        let mut v = Vec::with_capacity(c.len());
        for r in 0..rows {
            for k in 0..cols {
                let rr = if fr { rows - 1 - r } else { r };
                let kk = if fc { cols - 1 - k } else { k };
                v.push(c[rr * cols + kk]);
            }
        }
        out.push(v);
    }
    out
}

fn errors(a: &[[f64; 2]], b: &[[f64; 2]]) -> Vec<f64> {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
        .collect()
}

/// OpenCV corners left on the half-pixel grid of `findChessboardCorners`
/// (both coordinates multiples of 0.5): `cornerSubPix` rejected its move
/// for them, which happens where OpenCV's own quad detection placed the
/// corner wrongly (calibration15: 4 corners on the motion-blurred left
/// column, calibration17: corner 0; checked by eye on the photos).
fn unrefined(p: [f64; 2]) -> bool {
    p.iter().all(|c| (c * 2.0 - (c * 2.0).round()).abs() < 1e-9)
}

/// Independent check of a corner that OpenCV could not refine: the
/// quadratic extrapolation from its three neighbours along the row or the
/// column (whichever lies inside the grid) predicts it within 6 % of the grid step
/// (OpenCV's unrefined corners there are 7–19 px off, 16–45 % of the step).
fn plausible(c: &[[f64; 2]], k: usize, cols: usize, rows: usize) -> bool {
    let (r, q) = (k / cols, k % cols);
    let mut preds = Vec::new();
    let line = |dr: i64, dq: i64| -> Option<[f64; 2]> {
        let mut p = [[0.0; 2]; 3];
        for (n, item) in p.iter_mut().enumerate() {
            let rr = r as i64 + dr * (n as i64 + 1);
            let qq = q as i64 + dq * (n as i64 + 1);
            if rr < 0 || qq < 0 || rr >= rows as i64 || qq >= cols as i64 {
                return None;
            }
            *item = c[rr as usize * cols + qq as usize];
        }
        Some([
            3.0 * p[0][0] - 3.0 * p[1][0] + p[2][0],
            3.0 * p[0][1] - 3.0 * p[1][1] + p[2][1],
        ])
    };
    for (dr, dq) in [(0, 1), (0, -1), (1, 0), (-1, 0)] {
        if let Some(p) = line(dr, dq) {
            preds.push(p);
        }
    }
    let step = c
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != k)
        .map(|(_, p)| (p[0] - c[k][0]).hypot(p[1] - c[k][1]))
        .fold(f64::MAX, f64::min);
    let e: Vec<f64> = preds
        .iter()
        .map(|p| (p[0] - c[k][0]).hypot(p[1] - c[k][1]))
        .collect();
    eprintln!("  corner {k}: extrapolation errors {e:?} px, step {step:.1} px");
    !e.is_empty() && e.iter().all(|&x| x < 0.06 * step)
}

#[test]
fn udacity_photos_match_opencv() {
    let fx = fixture();
    let pattern = (
        fx["pattern"][0].as_u64().unwrap() as usize,
        fx["pattern"][1].as_u64().unwrap() as usize,
    );
    assert_eq!(pattern, (9, 6));
    let cfg = ChessboardConfig {
        pattern,
        ..ChessboardConfig::default()
    };
    let mut n_found = 0;
    let mut all_err = Vec::new();
    let mut n_unrefined = 0;
    for im in fx["images"].as_array().unwrap() {
        let name = im["file"].as_str().unwrap();
        let gray = load_gray(name);
        let ours = find_chessboard_corners(&gray, &cfg).unwrap();
        let cv_found = im["found"].as_bool().unwrap();
        match (cv_found, ours) {
            (true, Some(ours)) => {
                n_found += 1;
                let cv: Vec<[f64; 2]> = im["corners"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
                    .collect();
                assert_eq!(cv.len(), 54);
                assert_eq!(ours.len(), 54);
                let skip: Vec<bool> = cv.iter().map(|&p| unrefined(p)).collect();
                // Our labelling matched to OpenCV's (one of the four row-preserving ones).
                let (variant, (best, ours_m)) = variants(&ours, pattern.0, pattern.1)
                    .into_iter()
                    .map(|v| {
                        let e: Vec<f64> = errors(&v, &cv)
                            .into_iter()
                            .zip(&skip)
                            .filter(|(_, &s)| !s)
                            .map(|(e, _)| e)
                            .collect();
                        (e, v)
                    })
                    .enumerate()
                    .min_by(|a, b| {
                        let ma = a.1 .0.iter().cloned().fold(0.0, f64::max);
                        let mb = b.1 .0.iter().cloned().fold(0.0, f64::max);
                        ma.total_cmp(&mb)
                    })
                    .unwrap();
                // Our documented order is OpenCV's on every one of these
                // views (not only up to the board's 180° symmetry), so that
                // calibration pairs them with the same board points.
                assert!(
                    variant == 0,
                    "{name}: our order differs from OpenCV's (variant {variant})"
                );
                let max = best.iter().cloned().fold(0.0, f64::max);
                let mean = best.iter().sum::<f64>() / best.len() as f64;
                let ns = skip.iter().filter(|&&s| s).count();
                eprintln!(
                    "{name}: found, vs OpenCV max {max:.4} px, mean {mean:.4} px ({ns} unrefined OpenCV corners skipped)"
                );
                assert!(ns <= 4, "{name}: {ns} unrefined OpenCV corners");
                assert!(max < 0.5, "{name}: max corner error {max} px");
                assert!(mean < 0.1, "{name}: mean corner error {mean} px");
                for k in (0..54).filter(|&k| skip[k]) {
                    assert!(
                        plausible(&ours_m, k, pattern.0, pattern.1),
                        "{name}: our corner {k} {:?} is off its row/column",
                        ours_m[k]
                    );
                }
                n_unrefined += ns;
                all_err.extend(best);
            }
            (true, None) => panic!("{name}: OpenCV finds the board, we do not"),
            (false, Some(_)) => panic!("{name}: OpenCV rejects this view, we found a board"),
            (false, None) => eprintln!("{name}: rejected, as OpenCV"),
        }
    }
    assert_eq!(n_found, fx["found_files"].as_array().unwrap().len());
    assert!(n_found >= 17);
    let mean = all_err.iter().sum::<f64>() / all_err.len() as f64;
    let max = all_err.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "all: max {max:.4} px, mean {mean:.4} px over {} corners ({n_unrefined} skipped)",
        all_err.len()
    );
    // Parity much tighter than the per-view bounds: the same refinement on
    // the same grey image (decoders differ: libjpeg-turbo vs the image crate).
    assert!(
        max < 0.05 && mean < 0.005,
        "overall max {max} mean {mean} px"
    );
}

/// Board → image homography applied to a board point (board units = px of
/// the square grid before the projective map).
fn apply(h: &[[f64; 3]; 3], p: [f64; 2]) -> [f64; 2] {
    let x = h[0][0] * p[0] + h[0][1] * p[1] + h[0][2];
    let y = h[1][0] * p[0] + h[1][1] * p[1] + h[1][2];
    let w = h[2][0] * p[0] + h[2][1] * p[1] + h[2][2];
    [x / w, y / w]
}

/// Renders a 10 × 7-square board (9 × 6 inner corners at (i·s, j·s)) with a
/// white margin on a grey background, anti-aliased by 6 × 6 supersampling
/// and blurred (σ = 1 px);
/// returns the image and the true inner corners, row-major.
fn render_board(h: &[[f64; 3]; 3], width: u32, height: u32) -> (GrayImage, Vec<[f64; 2]>) {
    let s = 1.0;
    let m = nalgebra::Matrix3::from_fn(|r, c| h[r][c]);
    let inv = m.try_inverse().unwrap();
    let hi: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| inv[(r, c)]));
    let n = 6;
    let img = GrayImage::from_fn(width, height, |u, v| {
        let mut acc = 0.0;
        for a in 0..n {
            for b in 0..n {
                let x = u as f64 + (a as f64 + 0.5) / n as f64 - 0.5;
                let y = v as f64 + (b as f64 + 0.5) / n as f64 - 0.5;
                let q = apply(&hi, [x, y]);
                let (bx, by) = (q[0] / s + 1.0, q[1] / s + 1.0);
                let val = if (0.0..10.0).contains(&bx) && (0.0..7.0).contains(&by) {
                    if (bx.floor() as i64 + by.floor() as i64) % 2 == 0 {
                        25.0
                    } else {
                        230.0
                    }
                } else if (-0.6..10.6).contains(&bx) && (-0.6..7.6).contains(&by) {
                    230.0
                } else {
                    120.0
                };
                acc += val;
            }
        }
        image::Luma([(acc / (n * n) as f64).round() as u8])
    });
    // A lens-like blur (σ = 1 px); it keeps the inner corners where they are
    // (an X-junction is point-symmetric about its centre).
    let img = lanekit::filter::gaussian_blur(&img, 7, 1.0).unwrap();
    let truth = (0..6)
        .flat_map(|j| (0..9).map(move |i| (i, j)))
        .map(|(i, j)| apply(h, [i as f64 * s, j as f64 * s]))
        .collect();
    (img, truth)
}

/// A perspective view: 40 px squares, rotated, sheared and foreshortened
/// (the projective scale changes by 5 % across the board).
fn synthetic_h() -> [[f64; 3]; 3] {
    [
        [40.0, 6.0, 150.0],
        [-4.0, 38.0, 120.0],
        [0.004, 0.0025, 1.0],
    ]
}

#[test]
fn synthetic_board_corners_within_0_05_px() {
    let h = synthetic_h();
    let (img, truth) = render_board(&h, 640, 480);
    let found = find_chessboard_corners(&img, &ChessboardConfig::default())
        .unwrap()
        .expect("synthetic board found");
    assert_eq!(found.len(), 54);
    // Documented order: rows of 9, row direction to the right, column
    // direction clockwise from it (down): the truth's own order here.
    let e = errors(&found, &truth);
    let max = e.iter().cloned().fold(0.0, f64::max);
    eprintln!("synthetic: max error {max:.4} px");
    assert!(max < 0.05, "max error {max} px");
}

/// Strong perspective (the projective scale changes by 30 % across the
/// board): the board is still found in the documented order; the
/// gradient-orthogonality refinement itself is biased by up to ~0.1 px on
/// this render (OpenCV 5.1's cornerSubPix started at the truth gives 0.0995 px
/// max, 0.035 px mean on the same image), so the bound here is 0.15 px.
#[test]
fn synthetic_board_strong_perspective() {
    let mut h = synthetic_h();
    h[2] = [0.024, 0.016, 1.0];
    let (img, truth) = render_board(&h, 640, 480);
    let found = find_chessboard_corners(&img, &ChessboardConfig::default())
        .unwrap()
        .expect("synthetic board found");
    let e = errors(&found, &truth);
    let max = e.iter().cloned().fold(0.0, f64::max);
    let mean = e.iter().sum::<f64>() / e.len() as f64;
    eprintln!("synthetic strong perspective: max error {max:.4} px, mean {mean:.4} px");
    assert!(max < 0.15 && mean < 0.05, "max {max} mean {mean} px");
}

#[test]
fn corner_subpix_converges_from_offset_start() {
    let h = synthetic_h();
    let (img, truth) = render_board(&h, 640, 480);
    let mut c: Vec<[f64; 2]> = truth
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let a = k as f64 * 0.7;
            [p[0] + 1.5 * a.cos(), p[1] + 1.5 * a.sin()]
        })
        .collect();
    corner_subpix(&img, &mut c, 5, 30, 1e-3).unwrap();
    let max = errors(&c, &truth).into_iter().fold(0.0, f64::max);
    assert!(max < 0.05, "max error {max} px");
}

#[test]
fn board_cut_off_by_the_border_is_rejected() {
    // The same board shifted so that its last column of squares leaves the image.
    let mut h = synthetic_h();
    h[0][2] += 300.0;
    let (img, truth) = render_board(&h, 640, 480);
    assert!(truth.iter().any(|p| p[0] > 639.0));
    let r = find_chessboard_corners(&img, &ChessboardConfig::default()).unwrap();
    assert!(r.is_none(), "cut-off board must be rejected");
}

#[test]
fn bad_input_gives_none_or_clear_error() {
    let cfg = ChessboardConfig::default();
    match find_chessboard_corners(&GrayImage::new(0, 0), &cfg) {
        Err(LaneError::BadImage(m)) => assert!(m.contains("empty")),
        other => panic!("empty image: {other:?}"),
    }
    let one = ChessboardConfig {
        pattern: (1, 1),
        ..cfg.clone()
    };
    let photo = load_gray("calibration2.jpg");
    match find_chessboard_corners(&photo, &one) {
        Err(LaneError::Calibration(m)) => assert!(m.contains("pattern"), "{m}"),
        other => panic!("1x1 pattern: {other:?}"),
    }
    let huge = ChessboardConfig {
        pattern: (usize::MAX, 3),
        max_candidates: usize::MAX,
        ..cfg.clone()
    };
    assert!(matches!(
        find_chessboard_corners(&photo, &huge),
        Ok(None) | Err(LaneError::Calibration(_))
    ));
    let black = GrayImage::new(640, 480);
    assert_eq!(find_chessboard_corners(&black, &cfg).unwrap(), None);
    // Wrong pattern sizes, on the photo and on the synthetic board: a clear
    // error naming both sizes (never a detection).
    let (syn, _) = render_board(&synthetic_h(), 640, 480);
    for pattern in [(8, 8), (7, 5), (10, 7), (8, 6)] {
        let wrong = ChessboardConfig {
            pattern,
            ..cfg.clone()
        };
        let r = find_chessboard_corners(&photo, &wrong);
        eprintln!("pattern {pattern:?} on calibration2: {r:?}");
        match r {
            Err(LaneError::Calibration(m)) => {
                assert!(m.contains("wrong pattern size") && m.contains("9x6"), "{m}")
            }
            other => panic!("pattern {pattern:?} on the 9x6 photo: {other:?}"),
        }
        match find_chessboard_corners(&syn, &wrong) {
            Err(LaneError::Calibration(m)) => assert!(
                m.contains("wrong pattern size")
                    && m.contains("9x6")
                    && m.contains(&format!("{}x{}", pattern.0, pattern.1)),
                "{m}"
            ),
            other => panic!("pattern {pattern:?} on the synthetic 9x6 board: {other:?}"),
        }
    }
    // The transposed pattern is the same board, rows of 6.
    let transposed = ChessboardConfig {
        pattern: (6, 9),
        ..cfg.clone()
    };
    let t = find_chessboard_corners(&photo, &transposed)
        .unwrap()
        .unwrap();
    assert_eq!(t.len(), 54);
    // Deterministic noise texture: many saddle points, no board.
    let mut state = 12345u64;
    let noise = GrayImage::from_fn(640, 480, |_, _| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        image::Luma([(state >> 56) as u8])
    });
    assert_eq!(find_chessboard_corners(&noise, &cfg).unwrap(), None);
    let tiny = GrayImage::new(3, 2);
    assert_eq!(find_chessboard_corners(&tiny, &cfg).unwrap(), None);
    let mut nan = [[f64::NAN, 1.0]];
    assert!(matches!(
        corner_subpix(&photo, &mut nan, 5, 30, 1e-3),
        Err(LaneError::InvalidConfig(_))
    ));
    assert!(ChessboardConfig { eps: -1.0, ..cfg }.validate().is_err());
}

/// A photo turned by 90°: the same corners are found (pixel-exact image
/// rotation, so the refined positions map exactly), relabelled by the
/// documented rule (rows of 9 with the mean row direction to the right, the
/// column direction clockwise from it).
#[test]
fn rotated_photo_gives_the_same_corners_in_the_documented_order() {
    let gray = load_gray("calibration2.jpg");
    let cfg = ChessboardConfig::default();
    let base = find_chessboard_corners(&gray, &cfg).unwrap().unwrap();
    // rotate90: (u, v) → (H − 1 − v, u) for a W × H image.
    let hgt = gray.height() as f64;
    let rot = image::imageops::rotate90(&gray);
    let found = find_chessboard_corners(&rot, &cfg).unwrap().unwrap();
    let mapped: Vec<[f64; 2]> = base.iter().map(|p| [hgt - 1.0 - p[1], p[0]]).collect();
    let best = variants(&found, 9, 6)
        .into_iter()
        .map(|v| errors(&v, &mapped).into_iter().fold(0.0, f64::max))
        .fold(f64::MAX, f64::min);
    assert!(best < 1e-6, "rotated corners differ by {best} px");
    let rd = (0..6).fold([0.0, 0.0], |a, r| {
        [
            a[0] + found[r * 9 + 8][0] - found[r * 9][0],
            a[1] + found[r * 9 + 8][1] - found[r * 9][1],
        ]
    });
    let cd = [found[45][0] - found[0][0], found[45][1] - found[0][1]];
    assert!(rd[0] > 0.0, "mean row direction {rd:?} points right");
    assert!(rd[0] * cd[1] - rd[1] * cd[0] > 0.0, "clockwise labelling");
}

/// Half-size photos (640 × 360, squares 10–65 px): the views OpenCV finds
/// at full size are all still found, at half the full-size positions
/// (centres at integer coordinates: p_half = (p_full + 0.5) / 2 − 0.5)
/// within 1 half-size px (measured: 0.11–0.62 px; the 11 × 11 refinement
/// window covers twice the board area at half size, and the most blurred
/// views differ most).
#[test]
fn half_size_photos_are_found() {
    let fx = fixture();
    let cfg = ChessboardConfig::default();
    let mut found = 0;
    for im in fx["images"].as_array().unwrap() {
        if !im["found"].as_bool().unwrap() {
            continue;
        }
        let name = im["file"].as_str().unwrap();
        let gray = load_gray(name);
        let full = find_chessboard_corners(&gray, &cfg).unwrap().unwrap();
        let half = image::imageops::resize(&gray, 640, 360, image::imageops::FilterType::Triangle);
        match find_chessboard_corners(&half, &cfg).unwrap() {
            Some(h) => {
                let expect: Vec<[f64; 2]> = full
                    .iter()
                    .map(|p| [(p[0] + 0.5) / 2.0 - 0.5, (p[1] + 0.5) / 2.0 - 0.5])
                    .collect();
                let best = variants(&h, 9, 6)
                    .into_iter()
                    .map(|v| errors(&v, &expect).into_iter().fold(0.0, f64::max))
                    .fold(f64::MAX, f64::min);
                eprintln!("{name} half size: max {best:.3} px");
                assert!(best < 1.0, "{name}: half-size corners off by {best} px");
                found += 1;
            }
            None => eprintln!("{name} half size: not found"),
        }
    }
    assert_eq!(found, 17);
}
