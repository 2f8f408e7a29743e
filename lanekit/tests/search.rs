//! Unit tests of the lane search on drawn binary images and of the
//! polynomial fit against analytic data.
#![allow(clippy::unwrap_used)]

use image::GrayImage;
use lanekit::search::*;
use lanekit::LaneError;

/// Draws a line `u = f(v)` of the given full width (px) into a binary image,
/// for rows `v_from..v_to`.
fn draw_line(img: &mut GrayImage, f: impl Fn(f64) -> f64, width: f64, v_from: u32, v_to: u32) {
    let (w, _) = img.dimensions();
    for v in v_from..v_to {
        let c = f(v as f64);
        let lo = (c - 0.5 * width).round().max(0.0) as i64;
        let hi = (c + 0.5 * width).round().min(w as f64 - 1.0) as i64;
        for u in lo..=hi {
            if u >= 0 && (u as u32) < w {
                img.put_pixel(u as u32, v, image::Luma([255]));
            }
        }
    }
}

fn eval(c: &[f64], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ck| acc * t + ck)
}

#[test]
fn polyfit_recovers_exact_quadratic_and_cubic() {
    let ys: Vec<f64> = (0..50).map(|i| i as f64 * 14.7).collect();
    for c in [vec![320.0, 0.25, -4e-4], vec![100.0, -0.3, 2e-3, -1.5e-6]] {
        let xs: Vec<f64> = ys.iter().map(|&y| eval(&c, y)).collect();
        let p = polyfit(&ys, &xs, c.len() - 1).unwrap();
        assert_eq!(p.degree, c.len() - 1);
        for (k, ck) in c.iter().enumerate() {
            let tol = 1e-9 * ck.abs().max(1e-12) + 1e-12;
            assert!(
                (p.coeffs[k] - ck).abs() <= tol,
                "coeff {k}: {} vs {ck}",
                p.coeffs[k]
            );
        }
        for k in c.len()..4 {
            assert_eq!(p.coeffs[k], 0.0);
        }
    }
}

#[test]
fn polyfit_is_accurate_on_an_ill_conditioned_abscissa_range() {
    // y in [1e4, 1e4 + 1]: the raw Vandermonde matrix has condition ~1e16 for
    // degree 2 (the normal equations would square that); the centred QR must
    // still reproduce the data.
    let c = [3.0, -2.0, 0.5];
    let ys: Vec<f64> = (0..40).map(|i| 1.0e4 + i as f64 / 39.0).collect();
    let xs: Vec<f64> = ys
        .iter()
        .map(|&y| {
            let t = y - 1.0e4;
            c[0] + c[1] * t + c[2] * t * t
        })
        .collect();
    let p = polyfit(&ys, &xs, 2).unwrap();
    // The coefficient in y^2 equals c2 (shift-invariant), the fitted values match.
    assert!((p.coeffs[2] - 0.5).abs() < 1e-4, "{:?}", p);
    for (&y, &x) in ys.iter().zip(&xs) {
        assert!((p.eval(y) - x).abs() < 1e-5, "{} vs {x}", p.eval(y));
    }
    // Degree 3 over a pixel-like range 0..720 with tiny cubic term.
    let c3 = [640.0, -0.5, 1e-3, -1e-6];
    let ys: Vec<f64> = (0..721).map(f64::from).collect();
    let xs: Vec<f64> = ys.iter().map(|&y| eval(&c3, y)).collect();
    let p = polyfit(&ys, &xs, 3).unwrap();
    for (k, ck) in c3.iter().enumerate() {
        assert!(
            (p.coeffs[k] - ck).abs() <= 1e-9 * ck.abs(),
            "k={k} {:?}",
            p.coeffs
        );
    }
}

#[test]
fn polyfit_least_squares_residual_is_orthogonal_to_the_design() {
    // Noisy data: the least-squares residual must be orthogonal to every column
    // 1, y, y^2 (normal-equation optimality, checked independently of the solver).
    let mut state = 12345u64;
    let mut rnd = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    let ys: Vec<f64> = (0..200).map(|i| i as f64 * 0.1).collect();
    let xs: Vec<f64> = ys
        .iter()
        .map(|&y| 1.0 + 0.2 * y - 0.01 * y * y + rnd())
        .collect();
    let p = polyfit(&ys, &xs, 2).unwrap();
    for k in 0..3 {
        let dot: f64 = ys
            .iter()
            .zip(&xs)
            .map(|(&y, &x)| (x - p.eval(y)) * y.powi(k))
            .sum();
        let scale: f64 = ys.iter().map(|&y| y.powi(k).abs()).sum();
        assert!(dot.abs() < 1e-9 * scale, "k={k}: {dot}");
    }
    // And it beats a perturbed fit.
    let rss = |q: &Poly| {
        ys.iter()
            .zip(&xs)
            .map(|(&y, &x)| (x - q.eval(y)).powi(2))
            .sum::<f64>()
    };
    let mut q = p;
    q.coeffs[1] += 1e-3;
    assert!(rss(&p) < rss(&q));
    // The streaming fitter reports the same residual sum of squares.
    let mut f = PolyFitter::new(2, 0.0, 19.9).unwrap();
    for (&y, &x) in ys.iter().zip(&xs) {
        f.push(y, x);
    }
    assert!((f.residual_sum_of_squares() - rss(&p)).abs() < 1e-9 * rss(&p));
}

#[test]
fn polyfit_rejects_bad_input_without_panicking() {
    assert!(matches!(polyfit(&[], &[], 2), Err(LaneError::Numerical(_))));
    assert!(matches!(
        polyfit(&[1.0, 2.0], &[1.0], 1),
        Err(LaneError::InvalidConfig(_))
    ));
    assert!(matches!(
        polyfit(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], 4),
        Err(LaneError::InvalidConfig(_))
    ));
    // Too few distinct abscissae for a quadratic.
    assert!(matches!(
        polyfit(&[1.0, 1.0, 2.0, 2.0], &[0.0, 1.0, 2.0, 3.0], 2),
        Err(LaneError::Numerical(_))
    ));
    assert!(matches!(
        polyfit(&[1.0, 2.0], &[0.0, 1.0], 2),
        Err(LaneError::Numerical(_))
    ));
    assert!(matches!(
        polyfit(&[1.0, f64::NAN, 3.0], &[0.0, 1.0, 2.0], 1),
        Err(LaneError::Numerical(_))
    ));
    // A constant fit through identical abscissae is fine (the mean).
    let p = polyfit(&[5.0, 5.0], &[1.0, 3.0], 0).unwrap();
    assert!((p.coeffs[0] - 2.0).abs() < 1e-12);
    assert!(fit_pixels(&[], 2).is_err());
}

#[test]
fn poly_calculus_and_affine_maps_match_direct_evaluation() {
    let p = Poly::new(&[1.0, -2.0, 0.3, 0.05]).unwrap();
    let q = p.compose_affine(-0.5, 3.0, 2.0, -1.0);
    for i in 0..10 {
        let s = i as f64 * 0.37 - 1.0;
        assert!((q.eval(s) - (-1.0 + 2.0 * p.eval(-0.5 * s + 3.0))).abs() < 1e-12);
        // Derivatives against central differences.
        let h = 1e-5;
        assert!((p.d1(s) - (p.eval(s + h) - p.eval(s - h)) / (2.0 * h)).abs() < 1e-6);
        assert!((p.d2(s) - (p.d1(s + h) - p.d1(s - h)) / (2.0 * h)).abs() < 1e-6);
    }
    // Circle of radius R: y = R - sqrt(R^2 - x^2) ~ x^2/(2R) has curvature 1/R at 0.
    let circ = Poly::new(&[0.0, 0.0, 1.0 / (2.0 * 20.0)]).unwrap();
    assert!((circ.curvature(0.0) - 0.05).abs() < 1e-15);
    assert!(Poly::new(&[]).is_err() && Poly::new(&[0.0; 5]).is_err());

    let map = MetricMap {
        x0: 30.0,
        dx_per_row: -0.05,
        y0: 8.0,
        dy_per_col: -0.025,
    };
    let pix = Poly::new(&[320.0, 0.1, -2e-4]).unwrap();
    let met = map.poly_to_metric(&pix);
    for v in [0.0, 100.0, 399.0] {
        let x = map.row_to_x(v);
        assert!((met.eval(x) - map.col_to_y(pix.eval(v))).abs() < 1e-9);
        assert!((map.x_to_row(x) - v).abs() < 1e-9);
    }
    let back = map.poly_to_pixels(&met);
    for k in 0..3 {
        assert!((back.coeffs[k] - pix.coeffs[k]).abs() < 1e-9 * pix.coeffs[k].abs().max(1.0));
    }
    let from = MetricMap::from_fn(|u, v| [30.0 - 0.05 * v, 8.0 - 0.025 * u]).unwrap();
    assert!((from.dx_per_row + 0.05).abs() < 1e-12 && (from.dy_per_col + 0.025).abs() < 1e-12);
    assert!(MetricMap::from_fn(|u, v| [v, u]).is_ok());
    assert!(MetricMap::from_fn(|u, v| [u + v, v]).is_err());
    let mpp = MetricMap::from_meters_per_pixel(720, 5.0, 30.0 / 720.0, 640.0, 3.7 / 700.0).unwrap();
    assert!((mpp.row_to_x(719.0) - 5.0).abs() < 1e-12);
    assert!(mpp.col_to_y(640.0).abs() < 1e-12 && mpp.col_to_y(0.0) > 0.0);
}

#[test]
fn histogram_counts_columns_of_the_lower_rows() {
    let mut img = GrayImage::new(20, 10);
    draw_line(&mut img, |_| 4.0, 1.0, 0, 10); // columns 4 (and 5 from rounding? width 1 -> 4..=5)
    draw_line(&mut img, |_| 15.0, 0.0, 6, 10);
    let h = histogram(&img, 5);
    assert_eq!(h.len(), 20);
    let col4 = (5..10).filter(|&v| img.get_pixel(4, v).0[0] != 0).count() as u32;
    assert_eq!(h[4], col4);
    assert_eq!(h[15], 4);
    assert_eq!(h[0], 0);
    assert_eq!(histogram(&img, 10).iter().sum::<u32>(), 0);
    assert!(histogram(&GrayImage::new(0, 0), 0).is_empty());
}

#[test]
fn lane_bases_use_separation_and_width_prior() {
    let mut hist = vec![0u32; 100];
    hist[20] = 50;
    hist[22] = 45; // same line, within the minimum separation
    hist[60] = 30; // the true right line, 40 px away
    hist[95] = 35; // a stronger distractor 75 px away
    let mut cfg = WindowConfig {
        min_separation_px: 10,
        lane_width_px_prior: 40.0,
        ..WindowConfig::default()
    };
    assert_eq!(lane_bases(&hist, &cfg), (Some(20), Some(60)));
    cfg.lane_width_px_prior = 0.0;
    assert_eq!(lane_bases(&hist, &cfg), (Some(20), Some(95)));
    // One line only: its side from the image centre.
    let mut one = vec![0u32; 100];
    one[70] = 40;
    assert_eq!(lane_bases(&one, &cfg), (None, Some(70)));
    one[70] = 0;
    one[10] = 40;
    assert_eq!(lane_bases(&one, &cfg), (Some(10), None));
    // Below the minimum count: nothing.
    cfg.min_base_count = 50;
    assert_eq!(lane_bases(&one, &cfg), (None, None));
    assert_eq!(lane_bases(&[], &cfg), (None, None));
}

#[test]
fn lane_bases_take_the_pair_around_the_car_over_a_stronger_line_inside_it() {
    // Issue 13: a painted centre line under the car, denser than the
    // sparse dashed lines of its lane, was the highest column and one base;
    // the lane was acquired on it, half a lane off (generated roads 1015).
    let cfg = WindowConfig {
        min_separation_px: 40,
        lane_width_px_prior: 80.0,
        ..WindowConfig::default()
    };
    let mut hist = vec![0u32; 200];
    hist[100] = 60; // the centre line, under the car (column 99.5)
    hist[60] = 30; // left line
    hist[140] = 20; // right line
    assert_eq!(lane_bases(&hist, &cfg), (Some(60), Some(140)));
    // The next lane's line beside a lane, stronger than the lane's own.
    let mut hist = vec![0u32; 200];
    hist[58] = 30;
    hist[141] = 25;
    hist[185] = 50;
    assert_eq!(lane_bases(&hist, &cfg), (Some(58), Some(141)));
    // A flat-topped peak counts once, at its first column.
    let mut hist = vec![0u32; 200];
    hist[60..64].fill(30);
    hist[140] = 20;
    assert_eq!(lane_bases(&hist, &cfg), (Some(60), Some(140)));
}

#[test]
fn sliding_windows_follow_curved_lines_and_the_fit_recovers_them() {
    let (w, h) = (400u32, 400u32);
    let left = [120.0, 0.25, -4e-4]; // u(v), curving
    let right = [280.0, 0.25, -4e-4];
    let mut img = GrayImage::new(w, h);
    draw_line(&mut img, |v| eval(&left, v), 8.0, 0, h);
    draw_line(&mut img, |v| eval(&right, v), 8.0, 0, h);
    let cfg = WindowConfig {
        n_windows: 10,
        margin_px: 30,
        min_pixels: 20,
        lane_width_px_prior: 160.0,
        min_separation_px: 60,
        histogram_fraction: 0.25,
        min_base_count: 5,
    };
    let res = sliding_windows(&img, &cfg, 0).unwrap();
    assert_eq!(res.windows.len(), 20);
    assert!(res.windows.iter().all(|wd| wd.recentred));
    let lb = res.left_base.unwrap() as f64;
    assert!((lb - eval(&left, 399.0)).abs() <= 6.0, "left base {lb}");
    for (px, truth) in [(&res.left_pixels, left), (&res.right_pixels, right)] {
        let p = fit_pixels(px, 2).unwrap();
        for v in (0..h).step_by(20) {
            let e = (p.eval(v as f64) - eval(&truth, v as f64)).abs();
            assert!(e < 0.6, "v={v} err {e}");
        }
        // Degree 3 recovers a near-zero cubic term.
        let p3 = fit_pixels(px, 3).unwrap();
        assert!(p3.coeffs[3].abs() < 1e-7, "{:?}", p3);
    }
    // The _into variant reuses buffers and gives the same result.
    let mut again = SlidingResult::default();
    sliding_windows_into(&img, &cfg, 0, &mut again).unwrap();
    sliding_windows_into(&img, &cfg, 0, &mut again).unwrap();
    assert_eq!(again.left_pixels, res.left_pixels);
    assert_eq!(again.windows, res.windows);
    // A region starting at row 200 only collects pixels below it.
    let half = sliding_windows(&img, &cfg, 200).unwrap();
    assert!(half.left_pixels.iter().all(|p| p[1] >= 200));
    assert!(half.windows.iter().all(|wd| wd.v_lo >= 200));
}

#[test]
fn search_around_keeps_only_the_band() {
    let mut img = GrayImage::new(200, 100);
    draw_line(&mut img, |v| 50.0 + 0.2 * v, 4.0, 0, 100);
    draw_line(&mut img, |_| 150.0, 4.0, 0, 100);
    let prev = Poly::new(&[52.0, 0.2]).unwrap();
    let px = search_around(&img, &prev, 10, 0).unwrap();
    assert!(!px.is_empty());
    assert!(px
        .iter()
        .all(|p| (p[0] as f64 - (50.0 + 0.2 * p[1] as f64)).abs() <= 3.0));
    let total_line: usize = (0..100u32)
        .map(|v| {
            (0..120u32)
                .filter(|&u| img.get_pixel(u, v).0[0] != 0)
                .count()
        })
        .sum();
    assert_eq!(px.len(), total_line);
    let nan = Poly::new(&[f64::NAN]).unwrap();
    assert_eq!(search_around(&img, &nan, 10, 0).unwrap().len(), 0);
    assert!(search_around(&GrayImage::new(0, 5), &prev, 10, 0).is_err());
}

#[test]
fn roi_far_edge_follows_speed_and_rejects_nan() {
    let roi = RoiConfig {
        d0: 5.0,
        t_preview: 2.0,
        d_min: 6.0,
        d_max: 20.0,
    };
    assert_eq!(roi.far_edge(0.0).unwrap(), 6.0);
    assert_eq!(roi.far_edge(3.0).unwrap(), 11.0);
    assert_eq!(roi.far_edge(-3.0).unwrap(), 11.0);
    assert_eq!(roi.far_edge(100.0).unwrap(), 20.0);
    assert!(roi.far_edge(f64::NAN).is_err());
    assert!(roi.far_edge(f64::INFINITY).is_err());
    let map = MetricMap {
        x0: 25.0,
        dx_per_row: -0.05,
        y0: 5.0,
        dy_per_col: -0.05,
    };
    // 11 m ahead is row (11 - 25) / -0.05 = 280.
    assert_eq!(roi.top_row(3.0, &map, 400).unwrap(), 280);
    assert!(roi.top_row(0.0, &map, 400).unwrap() > roi.top_row(3.0, &map, 400).unwrap());
    assert!(RoiConfig { d_min: 30.0, ..roi }.validate().is_err());
    assert!(RoiConfig::default().validate().is_ok());
}

/// A metric bird's-eye image: 10 cm pixels, 4..44 m ahead, +-10 m lateral.
fn metric_map() -> MetricMap {
    MetricMap {
        x0: 44.0,
        dx_per_row: -0.1,
        y0: 10.0,
        dy_per_col: -0.1,
    }
}

fn draw_metric_line(img: &mut GrayImage, map: &MetricMap, y_of_x: impl Fn(f64) -> f64) {
    let w_px = 0.15 / map.dy_per_col.abs();
    let (_, h) = img.dimensions();
    draw_line(img, |v| map.y_to_col(y_of_x(map.row_to_x(v))), w_px, 0, h);
}

#[test]
fn tracker_reports_offset_heading_curvature_with_the_right_signs() {
    let map = metric_map();
    let (w, h) = (201, 401);
    let cfg = TrackerConfig {
        search_margin_px: 10,
        ..TrackerConfig::default()
    };
    let wcfg = WindowConfig {
        margin_px: 12,
        min_pixels: 10,
        lane_width_px_prior: 37.0,
        min_separation_px: 20,
        ..WindowConfig::default()
    };
    // Car 0.4 m left of the centre, lane heading +0.02 rad relative to the car
    // (car points right of the lane: heading error -0.02), lane bends left with R = 500 m.
    let e_y = 0.4;
    let psi_lane = 0.02f64;
    let kappa = 1.0 / 500.0;
    let centre = move |x: f64| -e_y + psi_lane.tan() * x + 0.5 * kappa * x * x;
    let mut img = GrayImage::new(w, h);
    draw_metric_line(&mut img, &map, |x| centre(x) + 1.85);
    draw_metric_line(&mut img, &map, |x| centre(x) - 1.85);
    let mut tr = LaneTracker::new(cfg, wcfg, 2).unwrap();
    let est = tr.update(&img, &map, 0).unwrap().clone();
    assert_eq!(est.status, LaneStatus::Ok);
    assert!((est.lateral_offset - e_y).abs() < 0.05, "{est:?}");
    assert!((est.heading_error + psi_lane).abs() < 0.003, "{est:?}");
    assert!(
        est.curvature > 0.0 && (est.curvature - kappa).abs() < 5e-4,
        "{est:?}"
    );
    assert!((est.lane_width - 3.7).abs() < 0.05);
    assert!(est.confidence > 0.5 && est.left_pixels > 0 && est.right_pixels > 0);
    let mut pts = [[0.0; 4]; 5];
    assert_eq!(est.sample_center(0.0, 5.0, &mut pts), 5);
    for p in &pts {
        assert!((p[1] - centre(p[0])).abs() < 0.06);
        assert!((p[2] - (psi_lane.tan() + kappa * p[0]).atan()).abs() < 0.004);
    }
    // Second frame is tracked around the previous fit.
    tr.update(&img, &map, 0).unwrap();
    assert_eq!(tr.method(), SearchMethod::AroundPrevious);
    assert_eq!(tr.estimate().status, LaneStatus::Ok);

    // Mirror: car right of centre, pointing left of the lane, lane bends right.
    let centre2 = |x: f64| 0.3 - 0.03 * x - 0.5 * 0.004 * x * x;
    let mut img2 = GrayImage::new(w, h);
    draw_metric_line(&mut img2, &map, |x| centre2(x) + 1.85);
    draw_metric_line(&mut img2, &map, |x| centre2(x) - 1.85);
    tr.reset();
    let est2 = tr.update(&img2, &map, 0).unwrap();
    assert!(
        est2.lateral_offset < -0.25 && est2.heading_error > 0.025 && est2.curvature < 0.0,
        "{est2:?}"
    );
}

#[test]
fn tracker_infers_a_lost_side_and_reports_lost_on_empty_frames() {
    let map = metric_map();
    let (w, h) = (201, 401);
    let wcfg = WindowConfig {
        margin_px: 12,
        min_pixels: 10,
        lane_width_px_prior: 37.0,
        min_separation_px: 20,
        ..WindowConfig::default()
    };
    let mut tr = LaneTracker::new(
        TrackerConfig {
            smoothing: 1.0,
            ..TrackerConfig::default()
        },
        wcfg,
        2,
    )
    .unwrap();
    let mut both = GrayImage::new(w, h);
    draw_metric_line(&mut both, &map, |_| 1.5);
    draw_metric_line(&mut both, &map, |_| -1.5);
    assert_eq!(tr.update(&both, &map, 0).unwrap().status, LaneStatus::Ok);
    let width = tr.estimate().lane_width;
    assert!((width - 3.0).abs() < 0.05);
    // Only the right line left: inferred left = right + measured width.
    let mut right_only = GrayImage::new(w, h);
    draw_metric_line(&mut right_only, &map, |_| -1.5);
    let est = tr.update(&right_only, &map, 0).unwrap().clone();
    assert_eq!(est.status, LaneStatus::OneSide);
    assert_eq!(est.left_pixels, 0);
    assert!(est.lateral_offset.abs() < 0.05, "{est:?}");
    assert!((est.left.unwrap().eval(10.0) - 1.5).abs() < 0.06);
    assert!(est.confidence <= 0.5);
    // Empty and all-white frames: Lost (or a consistent estimate), never an error.
    let est = tr.update(&GrayImage::new(w, h), &map, 0).unwrap();
    assert_eq!(est.status, LaneStatus::Lost);
    assert_eq!(est.confidence, 0.0);
    assert!(est.center.is_none());
    let mut pts = [[7.0; 4]; 3];
    assert_eq!(est.sample_center(0.0, 1.0, &mut pts), 0);
    assert_eq!(pts[0][0], 7.0);
    let white = GrayImage::from_pixel(w, h, image::Luma([255]));
    let est = tr.update(&white, &map, 0).unwrap();
    assert_ne!(est.status, LaneStatus::Ok);
    assert!(tr.update(&GrayImage::new(0, 0), &map, 0).is_err());
    assert!(LaneTracker::new(TrackerConfig::default(), wcfg, 4).is_err());
    assert!(LaneTracker::new(
        TrackerConfig {
            smoothing: 0.0,
            ..TrackerConfig::default()
        },
        wcfg,
        2
    )
    .is_err());
}

#[test]
fn parallel_fit_recovers_shared_shape_and_offsets() {
    let (w, h) = (400u32, 300u32);
    let shape = |v: f64| 0.2 * v - 3e-4 * v * v;
    let mut img = GrayImage::new(w, h);
    draw_line(&mut img, |v| 100.0 + shape(v), 5.0, 0, h);
    // The right line is only seen over the lower third (as near the edge of the view).
    draw_line(&mut img, |v| 260.0 + shape(v), 5.0, 200, h);
    let mut left = Vec::new();
    let mut right = Vec::new();
    for v in 0..h {
        for u in 0..w {
            if img.get_pixel(u, v).0[0] != 0 {
                if u < 180 {
                    left.push([u, v])
                } else {
                    right.push([u, v])
                }
            }
        }
    }
    let (pl, pr, rms) = fit_parallel_pixels(&left, &right, 2).unwrap();
    assert!(rms < 2.0, "rms {rms}");
    for v in (0..h).step_by(25) {
        let v = v as f64;
        assert!((pl.eval(v) - 100.0 - shape(v)).abs() < 0.5, "left at {v}");
        assert!((pr.eval(v) - 260.0 - shape(v)).abs() < 0.5, "right at {v}");
    }
    assert_eq!(pl.coeffs[1], pr.coeffs[1]);
    assert_eq!(pl.coeffs[2], pr.coeffs[2]);
    assert!(fit_parallel_pixels(&left, &[], 2).is_err());
    assert!(fit_parallel_pixels(&left, &right, 0).is_err());
}
