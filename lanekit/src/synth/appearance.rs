//! What a road looks like along its length besides its lines: worn or
//! missing paint, shadows and brightness changes, stop lines and crossings
//! ([`RoadAppearance`]), all placed in road coordinates (arc length `s`
//! along the centre line from its first point, metres, and lateral offset
//! `d`, metres, positive to the LEFT of the driving direction) and turned
//! into world features (markings, shadow polygons, wear regions) by
//! [`super::Road::ground`].

use serde::{Deserialize, Serialize};

use super::road::{miter_normals, Road, RoadStyle};
use super::{LineStyle, Marking, MarkingColor, Shadow, Wear};
use crate::LaneError;

/// Which painted line of a road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LineSel {
    /// The left line (`+lane_width / 2`).
    Left,
    /// The right line (`−lane_width / 2`).
    Right,
    /// The centre line (if the style paints one).
    Center,
    /// Every line of the road.
    All,
}

/// Worn or missing paint on a stretch of a line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineWear {
    /// Which line.
    pub line: LineSel,
    /// Stretch `[from, to]`, arc length along the centre line (metres, from < to).
    pub s: [f64; 2],
    /// 0: intact; 1: no paint at all; in between the paint is patchy, with
    /// roughly that fraction of it gone (in [0, 1]).
    pub amount: f64,
}

/// A shadow (`factor < 1`) or bright patch (`factor > 1`) over a stretch of
/// road, for example a bridge, a tree line or a sunlit gap. The brightness
/// of everything on the ground inside it (asphalt and paint) is multiplied by
/// `factor`; its edges are sharp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadShadow {
    /// Stretch `[from, to]`, arc length along the centre line (metres, from < to).
    pub s: [f64; 2],
    /// Lateral extent `[from, to]` (metres, left positive, from < to); `None`:
    /// ±2 lane widths, the whole road and its sides (a change of brightness
    /// along the road). Clipped on the inside of bends to 0.9 times the radius.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<[f64; 2]>,
    /// Brightness multiplier, in [0, 4].
    pub factor: f64,
}

/// A stop line: a transverse stripe across the lane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopLine {
    /// Arc length of its middle along the centre line (metres).
    pub s: f64,
    /// Thickness along the road (metres, > 0); `None`: 3 × marking width.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
    /// Lateral extent `[from, to]` (metres, left positive, from < to);
    /// `None`: between the centres of the right and left lines.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub span: Option<[f64; 2]>,
    /// Paint colour.
    #[serde(default)]
    pub color: MarkingColor,
}

/// What crosses the road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CrossingKind {
    /// Another road: its two edge lines cross ours.
    #[default]
    Road,
    /// A pedestrian (zebra) crossing: stripes along our road, side by side across the lane.
    Zebra,
}

/// A road or zebra crossing at arc length `s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Crossing {
    /// Arc length of the crossing's middle along the centre line (metres).
    pub s: f64,
    /// Road or zebra.
    #[serde(default)]
    pub kind: CrossingKind,
    /// Road: distance between the centres of the crossing road's two edge
    /// lines, measured along our road (metres, > 0; default 2 lane widths).
    /// Zebra: length of the stripes along our road (default 1 lane width).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
    /// Road: angle (rad) of the crossing road to our road's normal, |angle|
    /// < 1.2 (69°); 0 is a right-angle crossing. Ignored for zebras.
    #[serde(default)]
    pub angle: f64,
    /// Road: how far the crossing road's lines reach on each side of our
    /// centre line (metres, > 0; default 4 lane widths).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extent: Option<f64>,
    /// The crossing road's lines, or the stripes' colour (zebra; its width and
    /// dashes are not used); default: solid white of the road's marking width.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub line: Option<LineStyle>,
    /// Zebra `[stripe, gap]` widths across the lane (metres, > 0); default
    /// `[2, 2]` × marking width.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stripes: Option<[f64; 2]>,
    /// Whether our lines stop inside the crossing; default: yes for a road
    /// (they stop at the inner edges of its lines), no for a zebra.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gap: Option<bool>,
}

/// The appearance of a road along its length (all in road coordinates,
/// see the module docs). Empty by default.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadAppearance {
    /// Worn or missing paint.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wear: Vec<LineWear>,
    /// Shadows and brightness changes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shadows: Vec<RoadShadow>,
    /// Stop lines.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stop_lines: Vec<StopLine>,
    /// Road and zebra crossings.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub crossings: Vec<Crossing>,
}

fn range_ok(r: [f64; 2]) -> bool {
    r[0].is_finite() && r[1].is_finite() && r[0] < r[1]
}

fn bad(msg: String) -> LaneError {
    LaneError::InvalidConfig(msg)
}

impl RoadAppearance {
    /// No feature at all.
    pub fn is_empty(&self) -> bool {
        self.wear.is_empty()
            && self.shadows.is_empty()
            && self.stop_lines.is_empty()
            && self.crossings.is_empty()
    }

    /// Checks every feature against the road's `style`: ranges finite with
    /// from < to, wear amount in [0, 1], shadow factor in [0, 4], widths,
    /// extents and stripes finite > 0 (at most 100 lane widths), crossing
    /// angle below 1.2 rad, line styles valid.
    pub fn validate(&self, style: &RoadStyle) -> Result<(), LaneError> {
        let lw = style.lane_width;
        let pos = |what: &str, v: Option<f64>| match v {
            Some(v) if !(v.is_finite() && v > 0.0 && v <= 100.0 * lw) => Err(bad(format!(
                "{what} must be finite in (0, 100 lane widths], got {v}"
            ))),
            _ => Ok(()),
        };
        for w in &self.wear {
            if !range_ok(w.s) || !(0.0..=1.0).contains(&w.amount) {
                return Err(bad(format!(
                    "wear needs s = [from < to] and amount in [0, 1], got {w:?}"
                )));
            }
        }
        for sh in &self.shadows {
            let ok = range_ok(sh.s)
                && sh.offset.is_none_or(range_ok)
                && sh.factor.is_finite()
                && (0.0..=4.0).contains(&sh.factor);
            if !ok {
                return Err(bad(format!(
                    "shadow needs s = [from < to], offset = [from < to] and factor in [0, 4], got {sh:?}"
                )));
            }
        }
        for st in &self.stop_lines {
            if !st.s.is_finite() || !st.span.is_none_or(range_ok) {
                return Err(bad(format!(
                    "stop line needs a finite s and span = [from < to], got {st:?}"
                )));
            }
            pos("stop line width", st.width)?;
        }
        for c in &self.crossings {
            if !(c.s.is_finite() && c.angle.is_finite() && c.angle.abs() < 1.2) {
                return Err(bad(format!(
                    "crossing needs a finite s and |angle| < 1.2 rad, got {c:?}"
                )));
            }
            pos("crossing width", c.width)?;
            pos("crossing extent", c.extent)?;
            for v in c.stripes.iter().flatten() {
                pos("zebra stripes", Some(*v))?;
            }
            if let Some(l) = c.line {
                let probe = RoadStyle { edge: l, ..*style };
                probe.validate()?;
            }
        }
        Ok(())
    }

    /// Pieces of a line (the polyline `poly` of the road's line at lateral
    /// `offset`, vertex for vertex beside the centre line) outside every gap.
    pub(super) fn cut_line(
        &self,
        road: &Road,
        poly: &[[f64; 2]],
        offset: f64,
    ) -> Vec<Vec<[f64; 2]>> {
        let geo = RoadGeom::new(road);
        let mut gaps: Vec<[f64; 2]> = self
            .crossings
            .iter()
            .filter_map(|c| gap_of(c, &road.style, offset))
            .collect();
        if gaps.is_empty() {
            return vec![poly.to_vec()];
        }
        gaps.sort_by(|a, b| a[0].total_cmp(&b[0]));
        let total = geo.length();
        let mut pieces = Vec::new();
        let mut from = 0.0;
        for g in gaps.iter().chain(std::iter::once(&[total, f64::INFINITY])) {
            if g[0] > from {
                let piece = geo.sub_polyline(poly, from, g[0].min(total));
                if piece.len() >= 2 {
                    pieces.push(piece);
                }
            }
            from = from.max(g[1]);
            if from >= total {
                break;
            }
        }
        pieces
    }

    /// Stop lines, crossing roads' lines and zebra stripes.
    pub(super) fn extra_markings(&self, road: &Road) -> Vec<Marking> {
        let geo = RoadGeom::new(road);
        let st = &road.style;
        let lw = st.lane_width;
        let mut out = Vec::new();
        for sl in &self.stop_lines {
            let span = sl.span.unwrap_or([-lw / 2.0, lw / 2.0]);
            out.push(Marking::solid(
                vec![geo.point(sl.s, span[0]), geo.point(sl.s, span[1])],
                sl.width.unwrap_or(3.0 * st.marking_width),
                sl.color,
            ));
        }
        for c in &self.crossings {
            let line = c.line.unwrap_or(LineStyle::solid(MarkingColor::White));
            match c.kind {
                CrossingKind::Road => {
                    let w = c.width.unwrap_or(2.0 * lw);
                    let ext = c.extent.unwrap_or(4.0 * lw);
                    let (p, t) = geo.frame(c.s);
                    let n = [-t[1], t[0]];
                    let (sa, ca) = c.angle.sin_cos();
                    let axis = [-sa * t[0] + ca * n[0], -sa * t[1] + ca * n[1]];
                    // Half the width along our road is w/2; across the crossing's axis that is w cos(angle)/2.
                    let half = 0.5 * w * ca;
                    let e = [ca * t[0] + sa * n[0], ca * t[1] + sa * n[1]];
                    for side in [-1.0, 1.0] {
                        let q = [p[0] + side * half * e[0], p[1] + side * half * e[1]];
                        out.push(Marking {
                            polyline: vec![
                                [q[0] - ext * axis[0], q[1] - ext * axis[1]],
                                [q[0] + ext * axis[0], q[1] + ext * axis[1]],
                            ],
                            width: st.width_of(&line),
                            dashed: line.dashed,
                            color: line.color,
                        });
                    }
                }
                CrossingKind::Zebra => {
                    let len = c.width.unwrap_or(lw);
                    let [sw, sg] = c.stripes.unwrap_or([2.0 * st.marking_width; 2]);
                    let inner = lw / 2.0 - st.marking_width;
                    let mut d = -inner + sw / 2.0;
                    while d + sw / 2.0 <= inner + 1e-9 {
                        let poly = geo.offset_polyline_between(c.s - len / 2.0, c.s + len / 2.0, d);
                        if poly.len() >= 2 {
                            out.push(Marking::solid(poly, sw, line.color));
                        }
                        d += sw + sg;
                    }
                }
            }
        }
        out
    }

    /// The shadows as world polygons.
    pub(super) fn shadow_polygons(&self, road: &Road) -> Vec<Shadow> {
        let geo = RoadGeom::new(road);
        let lw = road.style.lane_width;
        self.shadows
            .iter()
            .filter_map(|sh| {
                let off = sh.offset.unwrap_or([-2.0 * lw, 2.0 * lw]);
                let polygon = geo.strip(sh.s, off);
                (polygon.len() >= 3).then_some(Shadow {
                    polygon,
                    factor: sh.factor,
                })
            })
            .collect()
    }

    /// The worn stretches as world regions around their lines.
    pub(super) fn wear_regions(&self, road: &Road) -> Vec<Wear> {
        let geo = RoadGeom::new(road);
        let st = &road.style;
        let lw = st.lane_width;
        let mut lines = vec![
            (LineSel::Left, lw / 2.0, st.width_of(&st.left_line())),
            (LineSel::Right, -lw / 2.0, st.width_of(&st.right_line())),
        ];
        if let Some(c) = st.center {
            lines.push((LineSel::Center, 0.0, st.width_of(&c)));
        }
        let mut out = Vec::new();
        for w in &self.wear {
            for &(sel, d, width) in &lines {
                if w.line != sel && w.line != LineSel::All {
                    continue;
                }
                // The line and its anti-aliasing fringe.
                let polygon = geo.strip(w.s, [d - width, d + width]);
                if polygon.len() >= 3 {
                    out.push(Wear {
                        polygon,
                        amount: w.amount,
                        patch_m: width / 2.0,
                    });
                }
            }
        }
        out
    }
}

/// The s-range (centre arc length, metres) where a crossing interrupts the
/// line at lateral `offset`, if it does.
fn gap_of(c: &Crossing, st: &RoadStyle, offset: f64) -> Option<[f64; 2]> {
    if !c.gap.unwrap_or(c.kind == CrossingKind::Road) {
        return None;
    }
    let lw = st.lane_width;
    let (sa, ca) = match c.kind {
        CrossingKind::Road => c.angle.sin_cos(),
        CrossingKind::Zebra => (0.0, 1.0),
    };
    let half = match c.kind {
        // Up to the inner edges of the crossing road's lines.
        CrossingKind::Road => {
            let lwc = c.line.map_or(st.marking_width, |l| st.width_of(&l));
            0.5 * c.width.unwrap_or(2.0 * lw) * ca - 0.5 * lwc
        }
        CrossingKind::Zebra => 0.5 * c.width.unwrap_or(lw),
    };
    if half <= 0.0 {
        return None;
    }
    // Local frame at the crossing: x along our road, y = offset; inside the
    // crossing where |x cos(angle) + y sin(angle)| < half.
    let a = (-half - offset * sa) / ca;
    let b = (half - offset * sa) / ca;
    Some([c.s + a, c.s + b])
}

/// The centre line's arc lengths and miter normals, for placing features in
/// road coordinates. Points at lateral `d` are on the road's offset polylines
/// (the same miter joins as its lines), clipped on the inside of bends.
struct RoadGeom<'a> {
    center: &'a [[f64; 2]],
    curvature: &'a [f64],
    cum: Vec<f64>,
    miter: Vec<[f64; 2]>,
}

impl<'a> RoadGeom<'a> {
    fn new(road: &'a Road) -> Self {
        let c = &road.center;
        let mut cum = Vec::with_capacity(c.len());
        let mut s = 0.0;
        cum.push(0.0);
        for w in c.windows(2) {
            s += super::dist(w[0], w[1]);
            cum.push(s);
        }
        Self {
            center: c,
            curvature: &road.curvature,
            cum,
            miter: miter_normals(c),
        }
    }

    fn length(&self) -> f64 {
        self.cum.last().copied().unwrap_or(0.0)
    }

    /// Segment index and fraction of arc length `s` (clamped to the road).
    fn locate(&self, s: f64) -> (usize, f64) {
        let n = self.cum.len();
        let s = s.clamp(0.0, self.length());
        let i = self.cum.partition_point(|&c| c <= s).clamp(1, n - 1) - 1;
        let len = self.cum[i + 1] - self.cum[i];
        (
            i,
            if len > 0.0 {
                (s - self.cum[i]) / len
            } else {
                0.0
            },
        )
    }

    /// Lateral offset `d` clipped to 0.9 radii on the inside of the bend at vertex `i`.
    fn clip(&self, i: usize, d: f64) -> f64 {
        let k = self.curvature[i];
        if k * d > 0.0 {
            d.signum() * d.abs().min(0.9 / k.abs())
        } else {
            d
        }
    }

    fn vertex_offset(&self, i: usize, d: f64) -> [f64; 2] {
        let d = self.clip(i, d);
        [
            self.center[i][0] + d * self.miter[i][0],
            self.center[i][1] + d * self.miter[i][1],
        ]
    }

    /// The point at arc length `s`, lateral offset `d`.
    fn point(&self, s: f64, d: f64) -> [f64; 2] {
        let (i, f) = self.locate(s);
        let (a, b) = (self.vertex_offset(i, d), self.vertex_offset(i + 1, d));
        [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
    }

    /// Centre point and unit tangent (of its segment) at arc length `s`.
    fn frame(&self, s: f64) -> ([f64; 2], [f64; 2]) {
        let (i, _) = self.locate(s);
        let (a, b) = (self.center[i], self.center[i + 1]);
        let l = super::dist(a, b).max(1e-12);
        (self.point(s, 0.0), [(b[0] - a[0]) / l, (b[1] - a[1]) / l])
    }

    /// Arc lengths from `s0` to `s1` (clamped): the ends and the vertices between.
    fn samples(&self, s0: f64, s1: f64) -> Vec<f64> {
        let (a, b) = (s0.clamp(0.0, self.length()), s1.clamp(0.0, self.length()));
        let mut out = vec![a];
        out.extend(self.cum.iter().copied().filter(|&c| c > a && c < b));
        if b > a {
            out.push(b);
        }
        out
    }

    /// The offset polyline at lateral `d` between arc lengths `s0` and `s1`.
    fn offset_polyline_between(&self, s0: f64, s1: f64, d: f64) -> Vec<[f64; 2]> {
        self.samples(s0, s1)
            .into_iter()
            .map(|s| self.point(s, d))
            .collect()
    }

    /// The polygon between lateral offsets `off[0]` and `off[1]` over the
    /// stretch `s` (empty if the stretch is off the road).
    fn strip(&self, s: [f64; 2], off: [f64; 2]) -> Vec<[f64; 2]> {
        let ss = self.samples(s[0], s[1]);
        if ss.len() < 2 {
            return Vec::new();
        }
        let mut poly: Vec<[f64; 2]> = ss.iter().map(|&t| self.point(t, off[1])).collect();
        poly.extend(ss.iter().rev().map(|&t| self.point(t, off[0])));
        poly
    }

    /// The part of a polyline that runs vertex for vertex beside the centre
    /// line (an offset line) between centre arc lengths `s0` and `s1`.
    fn sub_polyline(&self, poly: &[[f64; 2]], s0: f64, s1: f64) -> Vec<[f64; 2]> {
        let at = |s: f64| {
            let (i, f) = self.locate(s);
            let (a, b) = (poly[i], poly[i + 1]);
            [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
        };
        let mut out = vec![at(s0)];
        for (i, &c) in self.cum.iter().enumerate() {
            if c > s0 && c < s1 {
                out.push(poly[i]);
            }
        }
        out.push(at(s1));
        out.dedup_by(|a, b| super::dist(*a, *b) <= 1e-9);
        out
    }
}
