//! The road appearance of the synthetic camera (issue 13 item 2) against
//! ground truth: per-side colours and widths, stop lines, worn paint and
//! shadows appear exactly where their definition in road coordinates puts
//! them. A straight road along the world x axis from x = -2 (arc length
//! s = x + 2, lateral offset d = y) seen from the pose [0, 0, 0], so each
//! pixel's ground point ([`SynthCamera::ground_point`], itself checked
//! against the projection in `tests/synth.rs`) is its world point. Flat
//! asphalt (no noise texture), so every pixel well inside or well outside a
//! feature has an exact expected colour; pixels within a margin of a
//! feature's edge (anti-aliased) are not judged.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use lanekit::synth::{
    straight_road, LineSel, LineStyle, LineWear, MarkingColor, Road, RoadAppearance, RoadShadow,
    RoadStyle, StopLine, SynthCamera, SynthConfig,
};
use lanekit::ChannelOrder;

const ASPHALT: u8 = 80;
const WHITE: [u8; 3] = [235, 235, 235];
const YELLOW: [u8; 3] = [230, 190, 40];
/// Margin (metres) around every feature edge inside which pixels are not
/// judged: larger than the footprint of the 1:10 camera's pixels up to the
/// range judged (2 m).
const M: f64 = 0.02;
/// Judged ground range (metres ahead of the rear axle).
const X_MAX: f64 = 2.0;

fn style() -> RoadStyle {
    RoadStyle {
        noise_amplitude: 0,
        asphalt_gray: ASPHALT,
        ..RoadStyle::f1tenth()
    }
}

fn render(road: &Road) -> (SynthCamera, image::RgbImage) {
    let mut cfg = SynthConfig::f1tenth_default();
    cfg.order = ChannelOrder::Rgb;
    let mut cam = SynthCamera::new(cfg, road.ground().unwrap()).unwrap();
    let img = cam.render([0.0, 0.0, 0.0]).unwrap();
    (cam, img)
}

/// Checks every pixel whose ground point `p` (world x, y) gets an expected
/// colour from `expect` (None: not judged); returns how many were judged.
/// Fails on any judged pixel more than one grey level off.
fn judge(road: &Road, what: &str, mut expect: impl FnMut([f64; 2]) -> Option<[u8; 3]>) -> usize {
    let (cam, img) = render(road);
    let (mut n, mut bad) = (0usize, Vec::new());
    for v in 0..cam.height() {
        for u in 0..cam.width() {
            let Some(p) = cam.ground_point(u, v) else {
                continue;
            };
            if p[0] > X_MAX {
                continue;
            }
            let Some(want) = expect(p) else { continue };
            n += 1;
            let got = img.get_pixel(u, v).0;
            if got
                .iter()
                .zip(want)
                .any(|(g, w)| (i32::from(*g) - i32::from(w)).abs() > 1)
            {
                bad.push((u, v, p, got, want));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "{what}: {} of {n} judged pixels are off, first {:?}",
        bad.len(),
        &bad[..bad.len().min(5)]
    );
    n
}

/// Distance-band test: Some(true) well inside |t - c| < half, Some(false)
/// well outside, None within the margin of the edge.
fn band(t: f64, c: f64, half: f64) -> Option<bool> {
    let e = (t - c).abs();
    if e < half - M {
        Some(true)
    } else if e > half + M {
        Some(false)
    } else {
        None
    }
}

#[test]
fn per_side_colours_and_widths_render_as_given() {
    // Left: yellow, 0.12 m wide; right: white of the road's 0.05 m.
    let st = RoadStyle {
        left: Some(LineStyle::solid(MarkingColor::Yellow).with_width(0.12)),
        right: Some(LineStyle::solid(MarkingColor::White)),
        ..style()
    };
    let road = straight_road(-2.0, 30.0, &st).unwrap();
    let (mut yellow, mut white) = (0, 0);
    let n = judge(&road, "per-side lines", |p| {
        let l = band(p[1], 0.4, 0.06)?;
        let r = band(p[1], -0.4, 0.025)?;
        Some(if l {
            YELLOW
        } else if r {
            WHITE
        } else {
            [ASPHALT; 3]
        })
    });
    // The same rule, counted: the bands are seen, and the yellow one where a
    // line of the default width would not reach (0.03 < |d - 0.4| < 0.06 - M).
    let (cam, _) = render(&road);
    for v in 0..cam.height() {
        for u in 0..cam.width() {
            if let Some(p) = cam.ground_point(u, v) {
                if p[0] <= X_MAX {
                    let e = (p[1] - 0.4).abs();
                    if e > 0.03 && e < 0.06 - M {
                        yellow += 1;
                    }
                    if (p[1] + 0.4).abs() < 0.025 - M {
                        white += 1;
                    }
                }
            }
        }
    }
    assert!(
        n > 10_000 && yellow > 200 && white > 200,
        "{n} {yellow} {white}"
    );
}

#[test]
fn stop_line_appears_where_its_arc_length_puts_it() {
    // At s = 3 (x = 1), 3 marking widths (0.15 m) thick, between the line centres.
    let road = straight_road(-2.0, 30.0, &style())
        .unwrap()
        .with_appearance(RoadAppearance {
            stop_lines: vec![StopLine {
                s: 3.0,
                width: None,
                span: None,
                color: MarkingColor::White,
            }],
            ..RoadAppearance::default()
        })
        .unwrap();
    let mut inside = 0;
    let n = judge(&road, "stop line", |p| {
        let on_line = band(p[1], 0.4, 0.025)? || band(p[1], -0.4, 0.025)?;
        if on_line {
            return Some(WHITE);
        }
        let across = band(p[0], 1.0, 0.075)?;
        if across && p[1].abs() < 0.3 {
            inside += 1;
        }
        Some(if across && p[1].abs() < 0.4 - 0.025 - M {
            WHITE
        } else if !across || p[1].abs() > 0.4 + 0.025 + M {
            [ASPHALT; 3]
        } else {
            return None;
        })
    });
    assert!(n > 10_000 && inside > 500, "{n} {inside}");
}

#[test]
fn fully_worn_stretch_has_no_paint_and_the_rest_is_intact() {
    // The left line's paint is gone over s in [1.5, 3.0] (x in [-0.5, 1.0]).
    let road = straight_road(-2.0, 30.0, &style())
        .unwrap()
        .with_appearance(RoadAppearance {
            wear: vec![LineWear {
                line: LineSel::Left,
                s: [1.5, 3.0],
                amount: 1.0,
            }],
            ..RoadAppearance::default()
        })
        .unwrap();
    let (mut worn, mut kept) = (0, 0);
    let n = judge(&road, "worn paint", |p| {
        let l = band(p[1], 0.4, 0.025)?;
        let r = band(p[1], -0.4, 0.025)?;
        if r {
            return Some(WHITE);
        }
        if !l {
            return Some([ASPHALT; 3]);
        }
        // On the left line: no paint in the worn stretch, paint after it.
        if p[0] < 1.0 - M {
            worn += 1;
            Some([ASPHALT; 3])
        } else if p[0] > 1.0 + M {
            kept += 1;
            Some(WHITE)
        } else {
            None
        }
    });
    assert!(n > 10_000 && worn > 200 && kept > 100, "{n} {worn} {kept}");
}

#[test]
fn shadow_darkens_asphalt_and_paint_over_its_stretch_only() {
    // Half brightness over s in [2.5, 3.5] (x in [0.5, 1.5]), across the road.
    let road = straight_road(-2.0, 30.0, &style())
        .unwrap()
        .with_appearance(RoadAppearance {
            shadows: vec![RoadShadow {
                s: [2.5, 3.5],
                offset: None,
                factor: 0.5,
            }],
            ..RoadAppearance::default()
        })
        .unwrap();
    let n = judge(&road, "shadow", |p| {
        let l = band(p[1], 0.4, 0.025)?;
        let r = band(p[1], -0.4, 0.025)?;
        let shade = band(p[0], 1.0, 0.5)?;
        let f = if shade { 0.5 } else { 1.0 };
        let g = if l || r { 235.0 } else { f64::from(ASPHALT) };
        let v = (g * f + 0.5) as u8;
        Some([v; 3])
    });
    assert!(n > 10_000, "{n}");
}
