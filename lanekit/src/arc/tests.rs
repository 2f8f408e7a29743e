//! Unit tests of the arc model and both concentric fits.
#![allow(clippy::unwrap_used)]

use super::*;

type FitFn = fn(&[[f64; 2]], &[[f64; 2]], f64, &ArcFitOptions) -> Result<ConcentricFit, LaneError>;

/// [`fit_concentric_weighted`] with [`ArcFitMethod::Pointwise`] whatever `opts` says.
fn fit_concentric_pointwise<P: ArcPoint>(
    left: &[P],
    right: &[P],
    width: f64,
    opts: &ArcFitOptions,
) -> Result<ConcentricFit, LaneError> {
    let o = ArcFitOptions {
        method: ArcFitMethod::Pointwise,
        ..*opts
    };
    fit_concentric_weighted(left, right, width, &o)
}

/// The row-run fit and its per-point reference.
const BOTH_FITS: [FitFn; 2] = [fit_concentric_weighted, fit_concentric_pointwise];

/// Points on the concentric line `d` metres left of `centre`, from arc
/// length `s0` in `n` steps of `ds` (the analytic circle).
fn line_points(centre: &LaneArc, d: f64, s0: f64, ds: f64, n: usize) -> Vec<[f64; 2]> {
    let line = centre.shifted(d).unwrap();
    (0..n)
        .map(|i| {
            let p = line.point_at(s0 + ds * i as f64);
            [p[0], p[1]]
        })
        .collect()
}

/// A small deterministic generator: uniform in [0, 1) (SplitMix64).
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Standard normal by Box–Muller.
fn normal(state: &mut u64) -> f64 {
    let u1 = uniform(state).max(1e-300);
    let u2 = uniform(state);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[test]
fn distance_matches_the_circle_geometry() {
    // κ = 0.5: centre C = F + n/κ; d(p) = 1/κ − |p − C|.
    let a = LaneArc {
        offset: 0.3,
        heading: 0.2,
        curvature: 0.5,
    };
    let f = a.foot();
    let n = [-a.heading.sin(), a.heading.cos()];
    let c = [f[0] + 2.0 * n[0], f[1] + 2.0 * n[1]];
    for p in [[1.0, 0.5], [-0.5, 2.0], [3.0, -1.0], [0.0, 0.0]] {
        let want = 2.0 - ((p[0] - c[0]).hypot(p[1] - c[1]));
        assert!((a.signed_distance(p) - want).abs() < 1e-12, "{p:?}");
    }
    // The origin is `offset` left of the arc, and the foot is on it.
    assert!((a.signed_distance([0.0, 0.0]) - 0.3).abs() < 1e-12);
    assert!(a.signed_distance(f).abs() < 1e-12);
    let (d, th) = a.frenet([0.0, 0.0]);
    assert!((d - 0.3).abs() < 1e-12 && (th - 0.2).abs() < 1e-12);
    // Negative curvature: centre on the right, d = |p − C| − 1/|κ|.
    let b = LaneArc {
        curvature: -0.25,
        ..a
    };
    let cb = [f[0] - 4.0 * n[0], f[1] - 4.0 * n[1]];
    let p = [2.0, -0.7];
    let want = (p[0] - cb[0]).hypot(p[1] - cb[1]) - 4.0;
    assert!((b.signed_distance(p) - want).abs() < 1e-12);
    // Straight: the signed distance from the line.
    let s = LaneArc {
        curvature: 0.0,
        ..a
    };
    let p = [5.0, 1.0];
    let want = (p[0] - f[0]) * -a.heading.sin() + (p[1] - f[1]) * a.heading.cos();
    assert!((s.signed_distance(p) - want).abs() < 1e-12);
}

#[test]
fn sampling_stays_on_the_arc_through_a_hairpin() {
    let a = LaneArc {
        offset: -0.05,
        heading: 0.03,
        curvature: 0.5, // R = 2 m: the extreme in x is about 2 m ahead
    };
    let mut out = [[0.0; 4]; 60];
    assert_eq!(a.sample_x(0.0, 0.1, &mut out), 60);
    for (i, o) in out.iter().enumerate() {
        assert!(a.signed_distance([o[0], o[1]]).abs() < 1e-9, "{i}: {o:?}");
        assert_eq!(o[3], 0.5);
        if i < 19 {
            assert!((o[0] - 0.1 * i as f64).abs() < 1e-12);
            // Heading = the direction of the arc: the derivative of y(x).
            let (y1, _) = a.y_at(o[0] + 1e-6).unwrap();
            let (y0, _) = a.y_at(o[0] - 1e-6).unwrap();
            assert!(((y1 - y0) / 2e-6 - o[2].tan()).abs() < 1e-5);
        }
    }
    // Past the extreme the samples go on along the arc (x decreasing,
    // heading beyond 90°), one step of arc length apart.
    assert!(out[59][0] < out[30][0] && out[59][2] > std::f64::consts::FRAC_PI_2);
    let step = (out[40][0] - out[41][0]).hypot(out[40][1] - out[41][1]);
    assert!((step - 0.1).abs() < 1e-3, "{step}");
    // Non-finite inputs: nothing written.
    let mut o = [[7.0; 4]; 2];
    assert_eq!(a.sample_x(f64::NAN, 0.1, &mut o), 0);
    assert_eq!(o[0][0], 7.0);
}

#[test]
fn noise_free_concentric_circles_are_recovered_exactly() {
    for (fit_fn, (e, th, k, w)) in BOTH_FITS.into_iter().flat_map(|f| {
        [
            (0.1, 0.05, 0.25, 0.8),
            (-0.16, -0.05, -0.5, 0.8),
            (0.3, 0.08, 0.02, 0.8),
            (0.7, 0.05, 1.0 / 60.0, 3.6),
            (-0.5, -0.03, -1.0 / 500.0, 3.6),
            (0.2, 0.1, 0.0, 3.6),
            (0.0, 0.0, 1e-9, 1.0),
        ]
        .map(|c| (f, c))
    }) {
        let c = LaneArc {
            offset: e,
            heading: th,
            curvature: k,
        };
        let scale = w / 0.8;
        let l = line_points(&c, 0.5 * w, 0.5 * scale, 0.03 * scale, 40);
        let r = line_points(&c, -0.5 * w, 0.6 * scale, 0.03 * scale, 35);
        let fit = fit_fn(&l, &r, f64::NAN, &ArcFitOptions::default()).unwrap();
        let ctx = format!("{c:?} w {w}: {fit:?}");
        assert!((fit.center.offset - e).abs() < 1e-9, "{ctx}");
        assert!((fit.center.heading - th).abs() < 1e-9, "{ctx}");
        assert!((fit.center.curvature - k).abs() < 1e-9, "{ctx}");
        assert!((fit.width - w).abs() < 1e-9, "{ctx}");
        assert!(fit.rms < 1e-9 && fit.used == 75, "{ctx}");
        // One side alone with the true width gives the same centre arc.
        for (lft, rgt) in [(&l[..], &r[..0]), (&l[..0], &r[..])] {
            let one = fit_fn(lft, rgt, w, &ArcFitOptions::default()).unwrap();
            assert!((one.center.offset - e).abs() < 1e-9, "{ctx}");
            assert!((one.center.heading - th).abs() < 1e-9, "{ctx}");
            assert!((one.center.curvature - k).abs() < 1e-9, "{ctx}");
            assert_eq!(one.width, w);
        }
    }
}

#[test]
fn straight_limit_is_continuous() {
    // Curvatures shrinking to zero through both signs: the estimates
    // converge to the straight-line fit, no blow-up.
    let mut prev: Option<ConcentricFit> = None;
    for k in [1e-2, 1e-4, 1e-6, 1e-8, 0.0, -1e-8, -1e-6] {
        let c = LaneArc {
            offset: 0.12,
            heading: -0.04,
            curvature: k,
        };
        let l = line_points(&c, 0.4, 0.5, 0.02, 60);
        let r = line_points(&c, -0.4, 0.5, 0.02, 60);
        let fit = fit_concentric(&l, &r, f64::NAN, &ArcFitOptions::default()).unwrap();
        assert!((fit.center.curvature - k).abs() < 1e-9, "{k}: {fit:?}");
        assert!((fit.center.offset - 0.12).abs() < 1e-9);
        assert!((fit.center.heading + 0.04).abs() < 1e-9);
        if let Some(p) = prev {
            assert!((p.center.offset - fit.center.offset).abs() < 1e-6);
        }
        prev = Some(fit);
    }
}

#[test]
fn noisy_recovery_is_unbiased_with_the_expected_spread() {
    // 1:10-like lane: R = 4 m, points 0.5..2.0 m ahead, Gaussian noise of
    // 5 mm normal to the lines (half a bird's-eye pixel). 200 trials.
    let c = LaneArc {
        offset: 0.08,
        heading: -0.06,
        curvature: 0.25,
    };
    let clean_l = line_points(&c, 0.4, 0.45, 0.01, 150);
    let clean_r = line_points(&c, -0.4, 0.5, 0.01, 150);
    let mut st = 12345u64;
    let sigma = 0.005;
    let trials = 200;
    let (mut se, mut sth, mut sk, mut sw) = (0.0, 0.0, 0.0, 0.0);
    let (mut se2, mut sth2) = (0.0, 0.0);
    for _ in 0..trials {
        let mut noisy = |pts: &[[f64; 2]], d: f64| -> Vec<[f64; 2]> {
            let line = c.shifted(d).unwrap();
            pts.iter()
                .map(|p| {
                    // Move along the line's normal at p (towards its centre).
                    let (_, th) = line.frenet(*p);
                    let n = normal(&mut st) * sigma;
                    [p[0] - n * th.sin(), p[1] + n * th.cos()]
                })
                .collect()
        };
        let l = noisy(&clean_l, 0.4);
        let r = noisy(&clean_r, -0.4);
        let opts = ArcFitOptions {
            trim_sigma: 0.0,
            ..ArcFitOptions::default()
        };
        let f = fit_concentric(&l, &r, f64::NAN, &opts).unwrap();
        // The RMS residual estimates the noise level.
        assert!((f.rms / sigma - 1.0).abs() < 0.15, "{f:?}");
        let de = f.center.offset - c.offset;
        let dth = f.center.heading - c.heading;
        se += de;
        sth += dth;
        sk += f.center.curvature - c.curvature;
        sw += f.width - 0.8;
        se2 += de * de;
        sth2 += dth * dth;
    }
    let n = trials as f64;
    let (sd_e, sd_th) = ((se2 / n).sqrt(), (sth2 / n).sqrt());
    // Spread: a few mm and under 0.35° with 300 points of 5 mm noise
    // (measured 2.2 mm and 0.22°).
    assert!(
        sd_e < 0.004 && sd_th < 0.35f64.to_radians(),
        "{sd_e} {sd_th}"
    );
    // Unbiased: the means are within 3 standard errors of zero.
    assert!(
        (se / n).abs() < 3.0 * sd_e / n.sqrt(),
        "offset bias {}",
        se / n
    );
    assert!(
        (sth / n).abs() < 3.0 * sd_th / n.sqrt(),
        "heading bias {}",
        sth / n
    );
    assert!((sk / n).abs() < 0.01 && (sw / n).abs() < 0.002);
}

#[test]
fn weighted_points_and_outliers() {
    let c = LaneArc {
        offset: 0.0,
        heading: 0.0,
        curvature: 0.1,
    };
    let mut l: Vec<[f64; 3]> = line_points(&c, 0.4, 0.5, 0.02, 60)
        .iter()
        .map(|p| [p[0], p[1], 2.0])
        .collect();
    let r: Vec<[f64; 3]> = line_points(&c, -0.4, 0.5, 0.02, 60)
        .iter()
        .map(|p| [p[0], p[1], 1.0])
        .collect();
    // A zero-weight point far off and a NaN weight are ignored.
    l.push([1.0, 5.0, 0.0]);
    l.push([1.0, 5.0, f64::NAN]);
    let f = fit_concentric_weighted(&l, &r, f64::NAN, &ArcFitOptions::default()).unwrap();
    assert!((f.center.curvature - 0.1).abs() < 1e-9 && f.used == 120);
    // Gross outliers are trimmed (unit weights).
    let mut lo: Vec<[f64; 2]> = line_points(&c, 0.4, 0.5, 0.02, 60);
    let ro = line_points(&c, -0.4, 0.5, 0.02, 60);
    let mut st = 7u64;
    for p in lo.iter_mut() {
        p[1] += 0.002 * normal(&mut st);
    }
    lo.push([1.0, 0.9]);
    lo.push([1.2, 1.0]);
    let opts = ArcFitOptions {
        trim_floor: 0.01,
        ..ArcFitOptions::default()
    };
    let f = fit_concentric(&lo, &ro, f64::NAN, &opts).unwrap();
    assert_eq!(f.used, 120);
    assert!((f.center.curvature - 0.1).abs() < 0.01 && (f.width - 0.8).abs() < 0.003);
}

#[test]
fn degenerate_input_is_an_error_never_a_panic() {
    for fit_concentric in BOTH_FITS {
        degenerate_cases(fit_concentric);
    }
}

fn degenerate_cases(fit_concentric: FitFn) {
    let o = ArcFitOptions::default();
    let c = LaneArc {
        offset: 0.0,
        heading: 0.0,
        curvature: 0.2,
    };
    let l = line_points(&c, 0.4, 0.5, 0.05, 10);
    // Nothing, too few points, non-finite points only.
    assert!(fit_concentric(&[], &[], 0.8, &o).is_err());
    assert!(fit_concentric(&l[..2], &[], 0.8, &o).is_err());
    assert!(fit_concentric(&[[f64::NAN, 1.0]; 10], &[[1.0, f64::INFINITY]; 10], 0.8, &o).is_err());
    // One side needs a valid width.
    assert!(matches!(
        fit_concentric(&l, &[], f64::NAN, &o),
        Err(LaneError::InvalidConfig(_))
    ));
    assert!(fit_concentric(&l, &[], -1.0, &o).is_err());
    // All points at one spot; all points across the car at one x.
    assert!(fit_concentric(&[[1.0, 0.4]; 10], &[[1.0, -0.4]; 10], 0.8, &o).is_err());
    let across: Vec<[f64; 2]> = (0..10).map(|i| [1.0, 0.1 * i as f64]).collect();
    assert!(fit_concentric(&across, &[], 0.8, &o).is_err());
    // Collinear points along the car are a straight line, not an error.
    let along_l: Vec<[f64; 2]> = (0..10).map(|i| [0.5 + 0.1 * i as f64, 0.4]).collect();
    let along_r: Vec<[f64; 2]> = (0..10).map(|i| [0.5 + 0.1 * i as f64, -0.4]).collect();
    let f = fit_concentric(&along_l, &along_r, f64::NAN, &o).unwrap();
    assert!(f.center.curvature.abs() < 1e-12 && (f.width - 0.8).abs() < 1e-12);
    // Invalid options.
    let bad = ArcFitOptions {
        max_iterations: 0,
        ..o
    };
    assert!(fit_concentric(&along_l, &along_r, f64::NAN, &bad).is_err());
    // A shift past the centre has no arc.
    assert!(c.shifted(5.0).is_none());
    assert!(c.y_at(100.0).is_none());
}

/// Bird's-eye pixels of a lane's two painted lines: rows of constant `x`
/// (`x0..x1` in steps of `dx`), columns of constant `y` (multiples of
/// `dy`); a pixel within half the painted width `paint` of a line is a line
/// pixel weighted like a blurred profile, `1 + 100 (1 − 2|d|/paint)`, plus
/// `noise` (uniform, weight units). Row by row, as the tracker collects them.
#[allow(clippy::too_many_arguments)]
fn pixel_lane(
    centre: &LaneArc,
    width: f64,
    paint: f64,
    (x0, x1, dx): (f64, f64, f64),
    dy: f64,
    noise: f64,
    seed: u64,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let mut st = seed;
    let mut out = [Vec::new(), Vec::new()];
    for (o, d) in out.iter_mut().zip([0.5 * width, -0.5 * width]) {
        let line = centre.shifted(d).unwrap();
        let mut x = x0;
        while x <= x1 {
            if let Some((y, _)) = line.y_at(x) {
                let (lo, hi) = (((y - paint) / dy).floor(), ((y + paint) / dy).ceil());
                for u in lo as i64..=hi as i64 {
                    let p = [x, u as f64 * dy];
                    let dist = line.signed_distance(p).abs();
                    if dist <= 0.5 * paint {
                        let w = 1.0 + 100.0 * (1.0 - 2.0 * dist / paint) + noise * uniform(&mut st);
                        o.push([p[0], p[1], w]);
                    }
                }
            }
            x += dx;
        }
    }
    let [l, r] = out;
    (l, r)
}

#[test]
fn row_runs_agree_with_the_pointwise_fit_on_pixel_lanes() {
    // (centre, width, paint, rows, column pitch): 1:10 lanes at 100 px/m
    // down to R = 2 m, full-size lanes at 20 px/m down to R = 60 m.
    let tenth = |e, th, k| {
        (
            LaneArc {
                offset: e,
                heading: th,
                curvature: k,
            },
            0.8,
            0.05,
            (0.4, 2.2, 0.01),
            0.01,
        )
    };
    let full = |e, th, k| {
        (
            LaneArc {
                offset: e,
                heading: th,
                curvature: k,
            },
            3.6,
            0.15,
            (7.0, 27.0, 0.05),
            0.05,
        )
    };
    let cases = [
        tenth(0.0, 0.0, 0.0),
        tenth(0.16, 0.05, 0.1),
        tenth(-0.1, -0.08, -0.25),
        tenth(0.05, 0.03, 0.5),
        full(0.7, 0.05, 0.0),
        full(-0.5, -0.03, 1.0 / 60.0),
        full(0.3, 0.02, -1.0 / 150.0),
    ];
    let opts = ArcFitOptions {
        trim_floor: 0.05,
        ..ArcFitOptions::default()
    };
    let mut worst = 0.0f64;
    for (i, (c, w, paint, rows, dy)) in cases.into_iter().enumerate() {
        for noise in [0.0, 30.0] {
            let (l, r) = pixel_lane(&c, w, paint, rows, dy, noise, 11 + i as u64);
            let fast = fit_concentric_weighted(&l, &r, f64::NAN, &opts).unwrap();
            let slow = fit_concentric_pointwise(&l, &r, f64::NAN, &opts).unwrap();
            let ctx = format!("{c:?} noise {noise}: fast {fast:?} slow {slow:?}");
            // The two fits agree far below a pixel and within 0.06 degrees
            // (the rows' second-order expansion and the per-point fit's
            // cross-section term differ most on the R = 2 m lane, whose
            // rows cut the lines at up to 50 degrees; see arc/rows.rs)...
            assert!(
                (fast.center.offset - slow.center.offset).abs() < 0.05 * dy,
                "{ctx}"
            );
            assert!((fast.width - slow.width).abs() < 0.05 * dy, "{ctx}");
            assert!(
                (fast.center.heading - slow.center.heading).abs() < 1e-3,
                "{ctx}"
            );
            assert!(
                (fast.center.curvature - slow.center.curvature).abs()
                    < 5e-3 * c.curvature.abs().max(0.1),
                "{ctx}"
            );
            assert!((fast.rms / slow.rms - 1.0).abs() < 0.02, "{ctx}");
            assert!(fast.used.abs_diff(slow.used) * 100 <= slow.used, "{ctx}");
            // ...and both recover the analytic lane to a tenth of a pixel and
            // a twentieth of a degree.
            for f in [fast, slow] {
                assert!((f.center.offset - c.offset).abs() < 0.1 * dy, "{ctx}");
                assert!((f.width - w).abs() < 0.1 * dy, "{ctx}");
                assert!((f.center.heading - c.heading).abs() < 1e-3, "{ctx}");
            }
            worst = worst.max((fast.center.heading - slow.center.heading).abs());
            println!(
                "R {:>7.1} noise {noise:>4}: heading error rows {:+.2e} pointwise {:+.2e} rad, offset error rows {:+.2e} pointwise {:+.2e} m",
                1.0 / c.curvature,
                fast.center.heading - c.heading,
                slow.center.heading - c.heading,
                fast.center.offset - c.offset,
                slow.center.offset - c.offset
            );
        }
    }
    println!("largest heading difference rows vs pointwise: {worst:.2e} rad");
}

#[test]
fn points_out_of_row_order_give_the_pointwise_fit() {
    // Points that never share an x with their neighbour are runs of one:
    // the row-run fit is then the per-point fit to round-off.
    let c = LaneArc {
        offset: 0.1,
        heading: -0.04,
        curvature: 0.2,
    };
    let mut st = 5u64;
    let mut noisy = |d: f64| -> Vec<[f64; 2]> {
        line_points(&c, d, 0.45, 0.013, 120)
            .into_iter()
            .map(|p| [p[0], p[1] + 0.004 * normal(&mut st)])
            .collect()
    };
    let (l, r) = (noisy(0.4), noisy(-0.4));
    let o = ArcFitOptions::default();
    let a = fit_concentric_weighted(&l, &r, f64::NAN, &o).unwrap();
    let b = fit_concentric_pointwise(&l, &r, f64::NAN, &o).unwrap();
    assert!(
        (a.center.offset - b.center.offset).abs() < 1e-9,
        "{a:?} {b:?}"
    );
    assert!((a.center.heading - b.center.heading).abs() < 1e-9);
    assert!((a.center.curvature - b.center.curvature).abs() < 1e-8);
    assert!((a.width - b.width).abs() < 1e-9 && (a.rms - b.rms).abs() < 1e-9);
    assert_eq!(a.used, b.used);
    // One side with the width given.
    let a = fit_concentric_weighted(&l, &r[..0], 0.8, &o).unwrap();
    let b = fit_concentric_pointwise(&l, &r[..0], 0.8, &o).unwrap();
    assert!(
        (a.center.offset - b.center.offset).abs() < 1e-9
            && (a.center.curvature - b.center.curvature).abs() < 1e-8
    );
}
