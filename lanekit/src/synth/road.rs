//! Roads: a centre polyline, its painted lines and their style, the ground
//! truth of a pose ([`Road::lane_truth`]) and the road builders.

use super::analytic::{bend, bend_slope, vertex_curvatures};
use super::appearance::RoadAppearance;
use super::{dist, finite_coord, Ground, Marking, MarkingColor, MAX_COORD_M};
use crate::LaneError;

/// Style of one painted line of a [`Road`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LineStyle {
    /// Paint colour.
    pub color: MarkingColor,
    /// `None`: solid; `Some((on, off))`: dashes, metres.
    pub dashed: Option<(f64, f64)>,
    /// Full width of the painted stripe (metres, > 0, below the lane width);
    /// `None`: [`RoadStyle::marking_width`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
}

impl LineStyle {
    /// A solid line of the road's marking width.
    pub const fn solid(color: MarkingColor) -> Self {
        Self {
            color,
            dashed: None,
            width: None,
        }
    }

    /// Dashes of `on` metres painted, `off` metres gap, of the road's marking width.
    pub const fn dashed(color: MarkingColor, on: f64, off: f64) -> Self {
        Self {
            color,
            dashed: Some((on, off)),
            width: None,
        }
    }

    /// The same line with its own width (metres).
    pub const fn with_width(self, width: f64) -> Self {
        Self {
            width: Some(width),
            ..self
        }
    }
}

/// How a [`Road`] is painted and surfaced.
///
/// The left and right lines follow `edge` unless `left` / `right` give
/// their own style (colour, dashes, width), so a yellow dashed left line
/// beside a solid white right line is
/// `RoadStyle { left: Some(LineStyle::dashed(MarkingColor::Yellow, 0.3, 0.3)), ..RoadStyle::f1tenth() }`.
/// A missing line is a [`super::LineWear`] of amount 1 over the whole road.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoadStyle {
    /// Distance between the centres of the left and right lines (metres, > 0);
    /// each is offset by `lane_width / 2` from the centre polyline.
    pub lane_width: f64,
    /// Width of each painted line without its own width (metres, > 0, < lane_width).
    pub marking_width: f64,
    /// Left and right lines (unless `left` / `right` are set).
    pub edge: LineStyle,
    /// The left line's own style; `None`: `edge`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left: Option<LineStyle>,
    /// The right line's own style; `None`: `edge`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right: Option<LineStyle>,
    /// Optional line on the centre polyline itself.
    pub center: Option<LineStyle>,
    /// Asphalt grey level.
    pub asphalt_gray: u8,
    /// Asphalt noise amplitude (grey levels).
    pub noise_amplitude: u8,
}

impl Default for RoadStyle {
    /// [`RoadStyle::f1tenth`].
    fn default() -> Self {
        Self::f1tenth()
    }
}

impl RoadStyle {
    /// A 1:10 car lane: 0.8 m between line centres, 0.05 m solid white lines,
    /// no centre line, asphalt grey 80 with noise amplitude 12.
    pub fn f1tenth() -> Self {
        Self {
            lane_width: 0.8,
            marking_width: 0.05,
            edge: LineStyle::solid(MarkingColor::White),
            left: None,
            right: None,
            center: None,
            asphalt_gray: 80,
            noise_amplitude: 12,
        }
    }

    /// The monosim track's painting: lines ±0.5 m from the centre, 0.113 m
    /// wide, solid white, black flat ground.
    pub fn monosim() -> Self {
        Self {
            lane_width: 1.0,
            marking_width: 0.113,
            asphalt_gray: 0,
            noise_amplitude: 0,
            ..Self::f1tenth()
        }
    }

    /// The left line's style (`left`, else `edge`).
    pub fn left_line(&self) -> LineStyle {
        self.left.unwrap_or(self.edge)
    }

    /// The right line's style (`right`, else `edge`).
    pub fn right_line(&self) -> LineStyle {
        self.right.unwrap_or(self.edge)
    }

    /// Painted width of a line of this road (metres): its own or `marking_width`.
    pub fn width_of(&self, line: &LineStyle) -> f64 {
        line.width.unwrap_or(self.marking_width)
    }

    /// Checks lane_width finite in (0, 100] m, every line's width in
    /// (0, lane_width), dashes valid.
    pub fn validate(&self) -> Result<(), LaneError> {
        if !(self.lane_width.is_finite() && self.lane_width > 0.0 && self.lane_width <= 100.0) {
            return Err(LaneError::InvalidConfig(format!(
                "RoadStyle::lane_width must be in (0, 100] m, got {}",
                self.lane_width
            )));
        }
        let lines = [Some(self.edge), self.left, self.right, self.center];
        for ls in std::iter::once(None).chain(lines.iter().flatten().map(Some)) {
            let (what, w) = match ls {
                None => ("marking_width", self.marking_width),
                Some(l) => ("line width", self.width_of(l)),
            };
            if !(w.is_finite() && w > 0.0 && w < self.lane_width) {
                return Err(LaneError::InvalidConfig(format!(
                    "RoadStyle::{what} must be in (0, lane_width = {}) m, got {w}",
                    self.lane_width
                )));
            }
            if let Some(l) = ls {
                Marking {
                    polyline: vec![[0.0, 0.0], [1.0, 0.0]],
                    width: w,
                    dashed: l.dashed,
                    color: l.color,
                }
                .validate()?;
            }
        }
        Ok(())
    }
}

/// Ground-truth lane errors of a pose relative to a [`Road`]'s centre line,
/// with the sign conventions of `search::LaneEstimate`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneTruth {
    /// Arc length of the closest centre point (metres from the first point).
    pub s: f64,
    /// Lateral offset of the vehicle origin from the centre line (metres,
    /// positive when the car is LEFT of the centre line).
    pub lateral_offset: f64,
    /// Car yaw minus lane heading, wrapped to (−π, π] (rad, positive = the car
    /// points left of the lane direction).
    pub heading_error: f64,
    /// Signed curvature of the centre line there (1/m, positive = turning left).
    pub curvature: f64,
}

/// A road: a centre polyline (world metres), its left and right line
/// polylines, its painting ([`RoadStyle`]) and its appearance along the road
/// ([`RoadAppearance`]: worn paint, shadows, stop lines, crossings).
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    pub(super) center: Vec<[f64; 2]>,
    pub(super) curvature: Vec<f64>,
    pub(super) left: Vec<[f64; 2]>,
    pub(super) right: Vec<[f64; 2]>,
    pub(super) style: RoadStyle,
    pub(super) appearance: RoadAppearance,
}

impl Road {
    /// A road along a centre polyline (world metres, at least two distinct
    /// points); the lines are [`offset_polyline`]s at ± lane_width / 2 and the
    /// curvature is estimated from the vertices (circle through three points).
    pub fn from_path(path: &[[f64; 2]], style: &RoadStyle) -> Result<Self, LaneError> {
        style.validate()?;
        let center = clean_path(path)?;
        let left = offset_polyline(&center, style.lane_width / 2.0)?;
        let right = offset_polyline(&center, -style.lane_width / 2.0)?;
        let curvature = vertex_curvatures(&center);
        Ok(Self {
            center,
            curvature,
            left,
            right,
            style: *style,
            appearance: RoadAppearance::default(),
        })
    }

    /// The same road with `appearance` (validated against this road).
    pub fn with_appearance(mut self, appearance: RoadAppearance) -> Result<Self, LaneError> {
        appearance.validate(&self.style)?;
        self.appearance = appearance;
        Ok(self)
    }

    /// The centre polyline (world metres).
    pub fn center(&self) -> &[[f64; 2]] {
        &self.center
    }

    /// The left line's centre polyline (world metres).
    pub fn left_line(&self) -> &[[f64; 2]] {
        &self.left
    }

    /// The right line's centre polyline (world metres).
    pub fn right_line(&self) -> &[[f64; 2]] {
        &self.right
    }

    /// The painting style.
    pub fn style(&self) -> &RoadStyle {
        &self.style
    }

    /// The appearance along the road.
    pub fn appearance(&self) -> &RoadAppearance {
        &self.appearance
    }

    /// Length of the centre polyline (metres).
    pub fn length(&self) -> f64 {
        self.center.windows(2).map(|w| dist(w[0], w[1])).sum()
    }

    /// The markings: left line, right line, the centre line if styled (each
    /// cut where a crossing with a gap passes), then the stop lines and the
    /// crossings' own lines or zebra stripes.
    pub fn markings(&self) -> Vec<Marking> {
        let st = &self.style;
        let mut lines = vec![
            (&self.left, st.left_line(), st.lane_width / 2.0),
            (&self.right, st.right_line(), -st.lane_width / 2.0),
        ];
        if let Some(c) = st.center {
            lines.push((&self.center, c, 0.0));
        }
        let mut m = Vec::new();
        for (poly, ls, offset) in lines {
            let base = Marking {
                polyline: Vec::new(),
                width: st.width_of(&ls),
                dashed: ls.dashed,
                color: ls.color,
            };
            for piece in self.appearance.cut_line(self, poly, offset) {
                m.push(Marking {
                    polyline: piece,
                    ..base.clone()
                });
            }
        }
        m.extend(self.appearance.extra_markings(self));
        m
    }

    /// A procedural ground with this road's asphalt, markings
    /// ([`Road::markings`]), shadows and worn paint.
    pub fn ground(&self) -> Result<Ground, LaneError> {
        let g = Ground::Procedural {
            asphalt_gray: self.style.asphalt_gray,
            noise_amplitude: self.style.noise_amplitude,
            markings: self.markings(),
            shadows: self.appearance.shadow_polygons(self),
            wear: self.appearance.wear_regions(self),
        };
        g.validate()?;
        Ok(g)
    }

    /// Lane errors of the vehicle origin at `pose = [x, y, yaw]` (world metres,
    /// radians) against the closest point of the centre polyline; `None` for a
    /// non-finite pose.
    pub fn lane_truth(&self, pose: [f64; 3]) -> Option<LaneTruth> {
        if !pose.iter().all(|v| v.is_finite()) {
            return None;
        }
        let p = [pose[0], pose[1]];
        let mut best: Option<(f64, LaneTruth)> = None;
        let mut s0 = 0.0;
        for (i, w) in self.center.windows(2).enumerate() {
            let len = dist(w[0], w[1]);
            let dir = [(w[1][0] - w[0][0]) / len, (w[1][1] - w[0][1]) / len];
            let kappa = 0.5 * (self.curvature[i] + self.curvature[i + 1]);
            let d = [p[0] - w[0][0], p[1] - w[0][1]];
            let mut t = (d[0] * dir[0] + d[1] * dir[1]).clamp(0.0, len);
            // Closest point on the bent segment (the curve the renderer draws):
            // Newton steps on the foot of the perpendicular from p.
            let point = |t: f64| {
                let b = bend(kappa, len, t);
                [
                    w[0][0] + t * dir[0] - b * dir[1],
                    w[0][1] + t * dir[1] + b * dir[0],
                ]
            };
            for _ in 0..3 {
                let q = point(t);
                let slope = -0.5 * kappa * (len - 2.0 * t);
                let tan = [dir[0] - slope * dir[1], dir[1] + slope * dir[0]];
                let step =
                    ((p[0] - q[0]) * tan[0] + (p[1] - q[1]) * tan[1]) / (1.0 + slope * slope);
                t = (t + step).clamp(0.0, len);
            }
            let q = point(t);
            let e = dist(p, q);
            if best.as_ref().is_none_or(|(be, _)| e < *be) {
                let slope = -0.5 * kappa * (len - 2.0 * t);
                let tan = [dir[0] - slope * dir[1], dir[1] + slope * dir[0]];
                let e_vec = [p[0] - q[0], p[1] - q[1]];
                let lat = (tan[0] * e_vec[1] - tan[1] * e_vec[0]) / (1.0 + slope * slope).sqrt();
                let f = t / len;
                let k = self.curvature[i] * (1.0 - f) + self.curvature[i + 1] * f;
                let heading = dir[1].atan2(dir[0]) + bend_slope(kappa, len, t);
                best = Some((
                    e,
                    LaneTruth {
                        s: s0 + t,
                        lateral_offset: lat,
                        heading_error: wrap_angle(pose[2] - heading),
                        curvature: k,
                    },
                ));
            }
            s0 += len;
        }
        best.map(|(_, t)| t)
    }
}

/// A straight road along the world x axis, centre line `y = 0` from `x_from`
/// to `x_to` (metres, `x_from < x_to`).
pub fn straight_road(x_from: f64, x_to: f64, style: &RoadStyle) -> Result<Road, LaneError> {
    if !(x_from.is_finite()
        && x_to.is_finite()
        && x_from < x_to
        && x_to - x_from <= 2.0 * MAX_COORD_M)
    {
        return Err(LaneError::InvalidConfig(format!(
            "straight_road: need finite x_from < x_to, got {x_from}, {x_to}"
        )));
    }
    Road::from_path(&[[x_from, 0.0], [x_to, 0.0]], style)
}

/// A constant-curvature road: the centre line passes through the world
/// origin heading along +x at arc length 0 and turns with signed `radius`
/// (metres; positive = turning left, centre of the circle at (0, radius)),
/// from arc length `s_from` to `s_to` (metres, `s_from < s_to`; a full circle
/// is 2π|radius|). The lines are offset arcs (radius ∓ lane_width/2) sampled
/// every (|radius| − lane_width/2)/10 (at most 0.25 m) exactly on the arcs;
/// the renderer bends each segment with the curvature of its circle, so the
/// drawn lines are the arcs to within 0.1 mm. The curvature is exactly
/// `1/radius`.
pub fn curved_road(
    radius: f64,
    s_from: f64,
    s_to: f64,
    style: &RoadStyle,
) -> Result<Road, LaneError> {
    style.validate()?;
    if !(radius.is_finite()
        && radius.abs() > style.lane_width / 2.0 + style.marking_width
        && radius.abs() <= 1e5)
    {
        return Err(LaneError::InvalidConfig(format!(
            "curved_road: |radius| must exceed lane_width/2 + marking_width and be <= 1e5 m, got {radius}"
        )));
    }
    if !(s_from.is_finite() && s_to.is_finite() && s_from < s_to && s_to - s_from <= 1e5) {
        return Err(LaneError::InvalidConfig(format!(
            "curved_road: need finite s_from < s_to (span <= 1e5 m), got {s_from}, {s_to}"
        )));
    }
    // Segments bend with the exact curvature of their circle, so a coarse step
    // is exact to O(L^4 / R^3) (under 0.1 mm with L = R/10, L <= 0.25 m).
    let step = (0.1 * (radius.abs() - style.lane_width / 2.0)).clamp(0.005, 0.25);
    let n = (((s_to - s_from) / step).ceil() as usize).max(1);
    let hw = style.lane_width / 2.0;
    let mut center = Vec::with_capacity(n + 1);
    let mut left = Vec::with_capacity(n + 1);
    let mut right = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let s = s_from + (s_to - s_from) * i as f64 / n as f64;
        let th = s / radius;
        let c = [radius * th.sin(), radius * (1.0 - th.cos())];
        let nrm = [-th.sin(), th.cos()];
        center.push(c);
        left.push([c[0] + hw * nrm[0], c[1] + hw * nrm[1]]);
        right.push([c[0] - hw * nrm[0], c[1] - hw * nrm[1]]);
    }
    let curvature = vec![1.0 / radius; center.len()];
    Ok(Road {
        center,
        curvature,
        left,
        right,
        style: *style,
        appearance: RoadAppearance::default(),
    })
}

/// Markings of a lane along a centre polyline (see [`Road::from_path`]).
pub fn lane_markings_for_path(
    path: &[[f64; 2]],
    style: &RoadStyle,
) -> Result<Vec<Marking>, LaneError> {
    Ok(Road::from_path(path, style)?.markings())
}

/// A procedural ground with a lane along a centre polyline (see [`Road::from_path`]).
pub fn lane_world(path: &[[f64; 2]], style: &RoadStyle) -> Result<Ground, LaneError> {
    Road::from_path(path, style)?.ground()
}

/// Offsets a polyline (world metres) by `offset` metres to its left
/// (negative = right): each vertex moves along the bisector of the adjacent
/// segment normals by `offset / cos(half turn angle)` (a miter join), so every
/// offset segment is parallel to its original at exactly `|offset|`.
/// Repeated points are dropped; errors for fewer than two distinct points,
/// non-finite input, or a turn sharper than 150° at a vertex.
pub fn offset_polyline(path: &[[f64; 2]], offset: f64) -> Result<Vec<[f64; 2]>, LaneError> {
    if !offset.is_finite() {
        return Err(LaneError::InvalidConfig(
            "offset_polyline: offset must be finite".into(),
        ));
    }
    let p = clean_path(path)?;
    if let Some(i) = sharp_vertex(&p) {
        return Err(LaneError::Geometry(format!(
            "offset_polyline: turn sharper than 150 degrees at vertex {i}"
        )));
    }
    Ok(p.iter()
        .zip(miter_normals(&p))
        .map(|(q, m)| [q[0] + offset * m[0], q[1] + offset * m[1]])
        .collect())
}

/// The first interior vertex of a polyline without repeated points that
/// turns by more than 150°.
fn sharp_vertex(p: &[[f64; 2]]) -> Option<usize> {
    (1..p.len().saturating_sub(1)).find(|&i| {
        let (a, b, c) = (p[i - 1], p[i], p[i + 1]);
        let d0 = [b[0] - a[0], b[1] - a[1]];
        let d1 = [c[0] - b[0], c[1] - b[1]];
        let cos = (d0[0] * d1[0] + d0[1] * d1[1]) / (dist(a, b) * dist(b, c));
        // Half the turn above 75° <=> cos(turn) < cos(150°).
        cos < (150f64).to_radians().cos()
    })
}

/// Per vertex of a polyline without repeated points, the vector by which a
/// unit left offset moves it: the left normal at the ends, the bisector of
/// the adjacent normals scaled by 1 / cos(half turn) between (a miter join).
pub(super) fn miter_normals(p: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let n = p.len();
    let normal = |a: [f64; 2], b: [f64; 2]| {
        let l = dist(a, b).max(1e-300);
        [-(b[1] - a[1]) / l, (b[0] - a[0]) / l]
    };
    (0..n)
        .map(|i| {
            if n < 2 {
                [0.0, 0.0]
            } else if i == 0 {
                normal(p[0], p[1])
            } else if i + 1 == n {
                normal(p[n - 2], p[n - 1])
            } else {
                let n0 = normal(p[i - 1], p[i]);
                let n1 = normal(p[i], p[i + 1]);
                let b = [n0[0] + n1[0], n0[1] + n1[1]];
                let bl = (b[0] * b[0] + b[1] * b[1]).sqrt().max(1e-300);
                let cos_half = (bl / 2.0).max(1e-3);
                [b[0] / bl / cos_half, b[1] / bl / cos_half]
            }
        })
        .collect()
}

pub(super) fn clean_path(path: &[[f64; 2]]) -> Result<Vec<[f64; 2]>, LaneError> {
    if !path.iter().all(|p| finite_coord(*p)) {
        return Err(LaneError::InvalidConfig(
            "path points must be finite and within ±1e6 m".into(),
        ));
    }
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(path.len());
    for &q in path {
        if out.last().is_none_or(|l| dist(*l, q) > 1e-9) {
            out.push(q);
        }
    }
    if out.len() < 2 {
        return Err(LaneError::InvalidConfig(
            "path needs at least 2 distinct points".into(),
        ));
    }
    Ok(out)
}

fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r - t
    } else {
        r
    }
}
