//! Random painting and lighting of a generated road ([`super::Appearance::Random`]):
//! per-side line styles, a centre line, worn paint, shadows and bright
//! patches, stop lines and crossings, all sized in lane widths so that both
//! scales get the same look, and placed in road coordinates along the
//! road's length (see `lanekit::synth::RoadAppearance`).
//!
//! Probabilities per road (each feature drawn independently):
//!
//! | feature | probability | size |
//! |---|---|---|
//! | left / right line yellow | 0.3 each | — |
//! | left / right line dashed | 0.3 each | on 0.4–1 lane widths, off 0.4–2.5 |
//! | line width | always | 0.7–1.5 × the scale's marking width |
//! | dashed centre line | 0.15 | on 0.4–1 lane widths, off 0.4–2.5 |
//! | worn paint | 0–2 stretches | one line (4 in 5): 2–10 lane widths long, 30–100 % gone; both: 1–3 lane widths, 30–70 % gone |
//! | shadows / bright patches | 0–3 | 1–6 lane widths long, factor 0.4–0.8 (or 1.2–1.6, one in four), whole road or one side |
//! | stop line | 0.2 | across the lane |
//! | crossing | 0.15 | a road (angle up to ±0.6 rad) or a zebra |

use lanekit::synth::{
    Crossing, CrossingKind, LineSel, LineStyle, LineWear, MarkingColor, RoadAppearance, RoadShadow,
    StopLine,
};
use rand::rngs::StdRng;
use rand::Rng;

use crate::scenario::RoadSpec;

/// Draws the random painting of `spec` (a road of `length` m with lanes
/// `lane_width` m wide and lines `marking_width` m wide) into its per-side
/// styles and its appearance; features are placed between 10 % and 90 %
/// of the length.
pub(super) fn draw_random(
    rng: &mut StdRng,
    spec: &mut RoadSpec,
    length: f64,
    lane_width: f64,
    marking_width: f64,
) {
    let lw = lane_width;
    let line = |rng: &mut StdRng| LineStyle {
        color: if rng.random_bool(0.3) {
            MarkingColor::Yellow
        } else {
            MarkingColor::White
        },
        dashed: rng.random_bool(0.3).then(|| dashes(rng, lw)),
        width: Some(round_mm(marking_width * rng.random_range(0.7..1.5))),
    };
    spec.left = Some(line(rng));
    spec.right = Some(line(rng));
    if rng.random_bool(0.15) {
        spec.center = Some(LineStyle {
            color: MarkingColor::White,
            dashed: Some(dashes(rng, lw)),
            width: None,
        });
    }
    let mut a = RoadAppearance::default();
    let at = |rng: &mut StdRng, span: f64| {
        let from = rng.random_range(0.1..0.9) * length;
        [round_mm(from), round_mm(from + span)]
    };
    for _ in 0..rng.random_range(0..=2u32) {
        // One line worn over up to 10 lane widths, or both (patchy, up to
        // 70 % gone) over up to 3: a stretch with no paint at all on either
        // side is a blind stretch, which the safe stop ends.
        let (line, span, amount) = match rng.random_range(0..5u32) {
            0 | 1 => (
                LineSel::Left,
                rng.random_range(2.0..10.0),
                rng.random_range(0.3..=1.0),
            ),
            2 | 3 => (
                LineSel::Right,
                rng.random_range(2.0..10.0),
                rng.random_range(0.3..=1.0),
            ),
            _ => (
                LineSel::All,
                rng.random_range(1.0..3.0),
                rng.random_range(0.3..0.7),
            ),
        };
        let s = at(rng, span * lw);
        a.wear.push(LineWear {
            line,
            s,
            amount: round_mm(amount),
        });
    }
    for _ in 0..rng.random_range(0..=3u32) {
        let span = rng.random_range(1.0..6.0) * lw;
        let s = at(rng, span);
        let factor = if rng.random_bool(0.25) {
            rng.random_range(1.2..1.6)
        } else {
            rng.random_range(0.4..0.8)
        };
        let offset = match rng.random_range(0..3u32) {
            0 => Some([round_mm(-2.0 * lw), 0.0]),
            1 => Some([0.0, round_mm(2.0 * lw)]),
            _ => None,
        };
        a.shadows.push(RoadShadow {
            s,
            offset,
            factor: round_mm(factor),
        });
    }
    if rng.random_bool(0.2) {
        a.stop_lines.push(StopLine {
            s: at(rng, 0.0)[0],
            width: None,
            span: None,
            color: MarkingColor::White,
        });
    }
    if rng.random_bool(0.15) {
        let zebra = rng.random_bool(0.5);
        a.crossings.push(Crossing {
            s: at(rng, 0.0)[0],
            kind: if zebra {
                CrossingKind::Zebra
            } else {
                CrossingKind::Road
            },
            width: None,
            angle: if zebra {
                0.0
            } else {
                round_mm(rng.random_range(-0.6..0.6))
            },
            extent: None,
            line: None,
            stripes: None,
            gap: None,
        });
    }
    spec.appearance = (!a.is_empty()).then_some(a);
}

/// Dashes `(on, off)`: 0.4–1 and 0.4–2.5 lane widths (m, to the mm).
fn dashes(rng: &mut StdRng, lw: f64) -> (f64, f64) {
    (
        round_mm(rng.random_range(0.4..1.0) * lw),
        round_mm(rng.random_range(0.4..2.5) * lw),
    )
}

/// `v` rounded to 1 mm (readable scenario files).
fn round_mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}
