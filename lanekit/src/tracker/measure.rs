//! Per-line measurements: the marked pixels of a binary bird's-eye image
//! around a predicted lane line, reduced to one point per row.
//!
//! For each bird's-eye row the predicted line crosses, the row is scanned
//! within a band around the crossing (half width given per row by the
//! caller, in metres across the line, widened by `1/|cos φ|` along the row for
//! a line at angle `φ` to the x axis). Of the runs of marked pixels in the
//! band the one nearest to the crossing is the line's cross-section; a run
//! wider than a painted line (`max_line_width_px · 1/|cos φ|`) is not (a stop
//! line, a crossing, a bright area) and the row is skipped. The kept run's
//! (intensity-weighted) centroid is the row's measurement; the other marked
//! pixels in the band are counted as clutter. [`LineRows::consensus`] (most
//! rows on one smooth curve, with a small spread) and
//! [`LineRows::clutter_ratio`] tell a painted line (smooth centroids, an
//! empty band around it) from noise.

use image::GrayImage;

use super::clothoid::Clothoid;
use crate::search::MetricMap;

/// One row's measurement of a lane line.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RowHit {
    /// Bird's-eye row.
    pub v: u32,
    /// First and one-past-last column of the kept run.
    pub u_lo: u32,
    /// One past the last column of the kept run.
    pub u_hi: u32,
    /// Distance ahead of the row (m, vehicle frame).
    pub x: f64,
    /// Lateral position of the run's centroid (m, left +).
    pub y: f64,
    /// Arc length of the predicted crossing on the centre line (m): the
    /// starting guess of the projection.
    pub s: f64,
    /// `|cos φ|` of the predicted line direction at the crossing.
    pub cos_phi: f64,
    /// Residual of the centroid across the predicted line (m, left +),
    /// filled by the caller.
    pub residual: f64,
    /// Whether the row passed the caller's gate (rows failing it are left
    /// out of the update).
    pub inlier: bool,
    /// Mean intensity of the run minus that of its flanks (the pixels one
    /// to three run widths beside it), grey levels; NaN without an
    /// intensity image or flanks inside the image.
    pub contrast: f64,
    /// [`RowHit::contrast`] over the flanks' mean intensity (at least 1
    /// grey level): a shadow scales paint and asphalt alike, so this ratio
    /// survives it; NaN where `contrast` is.
    pub relative_contrast: f64,
}

/// The rows of one line in one frame.
#[derive(Debug, Clone, Default)]
pub struct LineRows {
    /// The rows with a kept run.
    pub hits: Vec<RowHit>,
    /// Marked pixels in the kept runs.
    pub core_pixels: usize,
    /// Other marked pixels inside the bands.
    pub clutter_pixels: usize,
    /// Rows the predicted line crosses inside the search region and the
    /// camera's view ([`Collect::valid`]).
    pub rows_crossed: usize,
    /// Rows skipped because the nearest run was wider than a painted line.
    pub rows_wide: usize,
    /// Rows skipped as a crossing's ([`crossing_rows`]): not counted in
    /// `rows_crossed`, and their clutter not counted either.
    pub rows_skipped: usize,
    /// Scratch: rows already crossed (each row is used once).
    row_used: Vec<bool>,
}

impl LineRows {
    /// Clears everything (keeps capacity).
    pub fn clear(&mut self) {
        self.hits.clear();
        self.core_pixels = 0;
        self.clutter_pixels = 0;
        self.rows_crossed = 0;
        self.rows_wide = 0;
        self.rows_skipped = 0;
    }

    /// Clutter pixels per kept pixel (∞ when nothing was kept).
    pub fn clutter_ratio(&self) -> f64 {
        if self.core_pixels == 0 {
            f64::INFINITY
        } else {
            self.clutter_pixels as f64 / self.core_pixels as f64
        }
    }

    /// Hits per row between the first and the last row with a hit (0 when
    /// empty): about 1 for a solid line, its duty cycle for a dashed one,
    /// low for scattered blobs.
    pub fn fill(&self) -> f64 {
        let (lo, hi) = self
            .hits
            .iter()
            .fold((u32::MAX, 0u32), |(l, h), r| (l.min(r.v), h.max(r.v)));
        if self.hits.is_empty() {
            0.0
        } else {
            self.hits.len() as f64 / f64::from(hi - lo + 1)
        }
    }

    /// Fraction of the inlier hits that belong to runs of consecutive rows
    /// (no gap) at least `min_len_m` m long along x
    /// (`m_per_row` m per row): painted lines and dashes give long runs,
    /// scattered blobs short ones. 0 without inliers.
    pub fn segment_fraction(&self, min_len_m: f64, m_per_row: f64) -> f64 {
        let min_rows = (min_len_m / m_per_row.abs().max(1e-12)).ceil().max(2.0) as u32;
        let (mut total, mut in_long) = (0usize, 0usize);
        let (mut run_start, mut last, mut run_hits): (Option<u32>, u32, usize) = (None, 0, 0);
        let close = |start: Option<u32>, last: u32, hits: usize, in_long: &mut usize| {
            if let Some(s0) = start {
                if last.abs_diff(s0) + 1 >= min_rows {
                    *in_long += hits;
                }
            }
        };
        for h in self.hits.iter().filter(|h| h.inlier) {
            total += 1;
            match run_start {
                Some(_) if h.v.abs_diff(last) == 1 => {
                    run_hits += 1;
                }
                _ => {
                    close(run_start, last, run_hits, &mut in_long);
                    run_start = Some(h.v);
                    run_hits = 1;
                }
            }
            last = h.v;
        }
        close(run_start, last, run_hits, &mut in_long);
        if total == 0 {
            0.0
        } else {
            in_long as f64 / total as f64
        }
    }

    /// Median [`RowHit::contrast`] of the inlier hits that have one (grey
    /// levels; NaN when none has). Uses `scratch` (cleared).
    pub fn median_contrast(&self, scratch: &mut Vec<f64>) -> f64 {
        self.median_of(|h| h.contrast, scratch)
    }

    /// Median [`RowHit::relative_contrast`] of the inlier hits that have
    /// one (NaN when none has). Uses `scratch` (cleared).
    pub fn median_relative_contrast(&self, scratch: &mut Vec<f64>) -> f64 {
        self.median_of(|h| h.relative_contrast, scratch)
    }

    fn median_of(&self, f: impl Fn(&RowHit) -> f64, scratch: &mut Vec<f64>) -> f64 {
        scratch.clear();
        scratch.extend(
            self.hits
                .iter()
                .filter(|h| h.inlier)
                .map(f)
                .filter(|c| c.is_finite()),
        );
        if scratch.is_empty() {
            return f64::NAN;
        }
        let mid = scratch.len() / 2;
        let (_, m, _) = scratch.select_nth_unstable_by(mid, f64::total_cmp);
        *m
    }

    /// Arc-length span of the hits along the centre line (m).
    pub fn span(&self) -> f64 {
        let (lo, hi) = self
            .hits
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), r| {
                (l.min(r.s), h.max(r.s))
            });
        (hi - lo).max(0.0)
    }
}

impl LineRows {
    /// Marks the rows that agree on one smooth curve: a deterministic
    /// consensus over quadratics (in the arc length) through one row from
    /// each third of the line (24 triples), the one with the most rows
    /// within `tol_px` px (across the line; `px_m` m per px) refitted by
    /// least squares on them; rows beyond `tol_px` of the refit are marked
    /// outliers (`inlier = false`), the others inliers. Returns the number
    /// of inliers and their robust spread (1.4826 × median absolute
    /// deviation, px). A painted line cut by shadows or scattered blobs
    /// keeps its clean rows; noise has no consensus. Uses the rows'
    /// `residual` (relative to any smooth prediction) and `s`.
    pub fn consensus(&mut self, px_m: f64, tol_px: f64, scratch: &mut Vec<f64>) -> (usize, f64) {
        let n = self.hits.len();
        if n < 6 {
            for h in &mut self.hits {
                h.inlier = false;
            }
            return (0, f64::INFINITY);
        }
        let (lo, hi) = self
            .hits
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), r| {
                (l.min(r.s), h.max(r.s))
            });
        let c = 0.5 * (lo + hi);
        let half = (0.5 * (hi - lo)).max(1e-9);
        let tol = tol_px * px_m;
        let pt = |r: &RowHit| ((r.s - c) / half, r.residual * r.cos_phi);
        // Hits are in arc-length order within a line (collected along it).
        let third = n / 3;
        let mut best = (0usize, [0.0f64; 3]);
        for a in 0..24usize {
            let i = (a * 7) % third.max(1);
            let j = third + (a * 5) % third.max(1);
            let k = 2 * third + (a * 3) % (n - 2 * third).max(1);
            let (p0, p1, p2) = (pt(&self.hits[i]), pt(&self.hits[j]), pt(&self.hits[k]));
            let Some(q) = quadratic_through(p0, p1, p2) else {
                continue;
            };
            let count = self
                .hits
                .iter()
                .filter(|r| {
                    let (t, y) = pt(r);
                    (y - (q[0] + t * (q[1] + t * q[2]))).abs() <= tol
                })
                .count();
            if count > best.0 {
                best = (count, q);
            }
        }
        if best.0 < 3 {
            for h in &mut self.hits {
                h.inlier = false;
            }
            return (0, f64::INFINITY);
        }
        let q = best.1;
        let Ok(mut f) = crate::search::PolyFitter::new(2, -1.0, 1.0) else {
            return (0, f64::INFINITY);
        };
        for r in &self.hits {
            let (t, y) = pt(r);
            if (y - (q[0] + t * (q[1] + t * q[2]))).abs() <= tol {
                f.push(t, y);
            }
        }
        let Ok(fit) = f.solve() else {
            return (0, f64::INFINITY);
        };
        scratch.clear();
        let mut inliers = 0;
        for r in &mut self.hits {
            let (t, y) = pt(r);
            let d = (y - fit.eval(t)).abs();
            r.inlier = d <= tol && r.residual.is_finite();
            if r.inlier {
                inliers += 1;
                scratch.push(d);
            }
        }
        if scratch.is_empty() {
            return (0, f64::INFINITY);
        }
        let mid = scratch.len() / 2;
        let (_, med, _) = scratch.select_nth_unstable_by(mid, f64::total_cmp);
        (inliers, 1.4826 * *med / px_m)
    }
}

/// Coefficients `[a, b, c]` of `a + b t + c t²` through three points (`None`
/// when two share an abscissa).
fn quadratic_through(p0: (f64, f64), p1: (f64, f64), p2: (f64, f64)) -> Option<[f64; 3]> {
    let (t0, y0) = p0;
    let (t1, y1) = p1;
    let (t2, y2) = p2;
    let d01 = t0 - t1;
    let d02 = t0 - t2;
    let d12 = t1 - t2;
    if d01.abs() < 1e-12 || d02.abs() < 1e-12 || d12.abs() < 1e-12 {
        return None;
    }
    // Lagrange form expanded.
    let l0 = y0 / (d01 * d02);
    let l1 = -y1 / (d01 * d12);
    let l2 = y2 / (d02 * d12);
    let c = l0 + l1 + l2;
    let b = -(l0 * (t1 + t2) + l1 * (t0 + t2) + l2 * (t0 + t1));
    let a = l0 * t1 * t2 + l1 * t0 * t2 + l2 * t0 * t1;
    [a, b, c].iter().all(|v| v.is_finite()).then_some([a, b, c])
}

/// Per-pixel weight of a centroid: the intensity above the threshold (at
/// least 1) when an intensity image is given, else 1.
#[inline]
fn weight(intensity: Option<(&GrayImage, u8)>, u: u32, v: u32) -> f64 {
    match intensity {
        Some((img, t)) if img.width() > u && img.height() > v => {
            f64::from(img.get_pixel(u, v).0[0].saturating_sub(t).max(1))
        }
        _ => 1.0,
    }
}

/// Inputs of [`collect_line`] that do not change between the two lines.
#[derive(Debug, Clone, Copy)]
pub struct Collect<'a> {
    /// Binary bird's-eye mask (non-zero = marked).
    pub binary: &'a GrayImage,
    /// Optional intensity image and threshold for the centroid weights.
    pub intensity: Option<(&'a GrayImage, u8)>,
    /// Pixel-to-metre map of the bird's-eye image.
    pub map: &'a MetricMap,
    /// First row of the search region.
    pub row_top: u32,
    /// Widest run across a line that still counts as paint (px).
    pub max_line_width_px: f64,
    /// Where the bird's-eye image sees the camera frame (non-zero), if
    /// known: crossings outside it are not counted in
    /// [`LineRows::rows_crossed`].
    pub valid: Option<&'a GrayImage>,
}

/// Collects the rows of the line `side · w/2` from the centre line `curve`
/// (`side` +1 left, −1 right) into `out` (cleared first). `half_band_m(x)`
/// gives the half width (m, across the line) of the band searched at the
/// distance ahead `x`. The line's crossings of the rows are found along the
/// cached samples of `curve` in order of arc length (linear interpolation
/// between samples); a row crossed twice (a bend turning back towards the
/// car) is used at its first crossing only.
pub fn collect_line(
    c: &Collect<'_>,
    curve: &Clothoid,
    side: f64,
    half_band_m: impl Fn(f64) -> f64,
    skip: &[bool],
    out: &mut LineRows,
) {
    out.clear();
    let (w, h) = c.binary.dimensions();
    if w == 0 || h == 0 {
        return;
    }
    let map = c.map;
    let raw = c.binary.as_raw();
    let px_m = map.dy_per_col.abs();
    let d = 0.5 * side * curve.state().width;
    let mut used = std::mem::take(&mut out.row_used);
    for_each_row(c, curve, d, &mut used, |v, y, s, phi| {
        if skip.get(v as usize).copied().unwrap_or(false) {
            out.rows_skipped += 1;
            return;
        }
        let col = map.y_to_col(y);
        let seen = match c.valid {
            Some(m) if col >= 0.0 && col < f64::from(w) && m.width() == w => {
                m.as_raw()[v as usize * w as usize + col as usize] != 0
            }
            Some(_) => false,
            None => true,
        };
        if seen {
            out.rows_crossed += 1;
        }
        let x = map.row_to_x(f64::from(v));
        let cos_phi = phi.cos().abs().max(0.05);
        let half_px = half_band_m(x) / px_m / cos_phi;
        scan_row(c, raw, w, v, col, half_px, s, cos_phi, out);
    });
    out.row_used = used;
}

/// Calls `f(v, y, s, phi)` once for each bird's-eye row from `row_top` that
/// the curve offset by `d` (m, left +) from the centre line `curve` crosses,
/// in order of arc length, at its first crossing (linear interpolation
/// between the cached samples): `y` the crossing's lateral position (m),
/// `s` its arc length on the centre line (m), `phi` the line's direction.
/// `used` is scratch (one flag a row).
fn for_each_row(
    c: &Collect<'_>,
    curve: &Clothoid,
    d: f64,
    used: &mut Vec<bool>,
    mut f: impl FnMut(u32, f64, f64, f64),
) {
    let h = c.binary.height();
    used.clear();
    used.resize(h as usize, false);
    let map = c.map;
    let row_top = c.row_top.min(h.saturating_sub(1));
    let samples = curve.samples();
    let line_pt = |i: usize| {
        let sm = &samples[i];
        let n = sm.normal();
        [sm.p[0] + d * n[0], sm.p[1] + d * n[1], sm.s, sm.phi]
    };
    for i in 1..samples.len() {
        let a = line_pt(i - 1);
        let b = line_pt(i);
        let (va, vb) = (map.x_to_row(a[0]), map.x_to_row(b[0]));
        if !(va.is_finite() && vb.is_finite()) {
            continue;
        }
        let (lo, hi) = if va <= vb { (va, vb) } else { (vb, va) };
        let v_first = lo.ceil().max(f64::from(row_top));
        let v_last = hi.floor().min(f64::from(h - 1));
        if v_first > v_last {
            continue;
        }
        // Rows in the order the line runs through them (increasing arc
        // length), so the hits stay in order along the line.
        let (first, last) = (v_first as u32, v_last as u32);
        let descending = vb < va;
        for step in 0..=(last - first) {
            let v = if descending {
                last - step
            } else {
                first + step
            };
            if !used[v as usize] {
                used[v as usize] = true;
                let t = if vb != va {
                    (f64::from(v) - va) / (vb - va)
                } else {
                    0.5
                };
                f(
                    v,
                    a[1] + t * (b[1] - a[1]),
                    a[2] + t * (b[2] - a[2]),
                    a[3] + t * (b[3] - a[3]),
                );
            }
        }
    }
}

/// Fraction of a lane's interior that is marked above which a row is a
/// crossing's (a zebra's stripes, a crossing road's lines, a stop line):
/// a dashed centre line fills about 15 % of the interior, zebra stripes
/// about half, noise frames about 1 %.
pub const CROSSING_FILL: f64 = 0.3;

/// Flags into `out` (one entry a row of `c.binary`, cleared first) the rows
/// where paint fills more than [`CROSSING_FILL`] of the lane's interior:
/// the columns within `half_m / |cos φ|` (m → px) of the centre line
/// `curve`'s crossing of the row, where the camera sees (`c.valid`). A row
/// with less than a quarter of that span in view is not flagged. The lines'
/// rows in flagged rows are skipped ([`collect_line`]'s `skip`): across a
/// crossing the nearest run in a line's band is as likely a stripe as the
/// line, and its stripes would count as clutter against a good line.
pub fn crossing_rows(
    c: &Collect<'_>,
    curve: &Clothoid,
    half_m: f64,
    out: &mut Vec<bool>,
    used: &mut Vec<bool>,
) {
    let (w, h) = c.binary.dimensions();
    out.clear();
    out.resize(h as usize, false);
    if w == 0 || h == 0 || half_m.is_nan() || half_m <= 0.0 {
        return;
    }
    let map = c.map;
    let raw = c.binary.as_raw();
    let px_m = map.dy_per_col.abs();
    let valid = c.valid.filter(|m| m.dimensions() == c.binary.dimensions());
    for_each_row(c, curve, 0.0, used, |v, y, _, phi| {
        let col = map.y_to_col(y);
        let half = half_m / px_m / phi.cos().abs().max(0.05);
        let lo = (col - half).round().max(0.0);
        let hi = (col + half).round().min(f64::from(w));
        if lo.is_nan() || hi.is_nan() || lo >= hi {
            return;
        }
        let (lo, hi) = (lo as usize, hi as usize);
        let base = v as usize * w as usize;
        let row = &raw[base + lo..base + hi];
        let (seen, marked) = match valid {
            Some(m) => {
                let vr = &m.as_raw()[base + lo..base + hi];
                vr.iter()
                    .zip(row)
                    .fold((0usize, 0usize), |(s, k), (&q, &p)| {
                        (s + usize::from(q != 0), k + usize::from(q != 0 && p != 0))
                    })
            }
            None => (hi - lo, row.iter().filter(|&&p| p != 0).count()),
        };
        if 4 * seen >= hi - lo && seen > 0 && marked as f64 > CROSSING_FILL * seen as f64 {
            out[v as usize] = true;
        }
    });
}

/// Scans row `v` for the run nearest to column `col` within `half_px`
/// columns and records it (see [`collect_line`]).
#[allow(clippy::too_many_arguments)]
fn scan_row(
    c: &Collect<'_>,
    raw: &[u8],
    w: u32,
    v: u32,
    col: f64,
    half_px: f64,
    s: f64,
    cos_phi: f64,
    out: &mut LineRows,
) {
    let lo = (col - half_px).round();
    let hi = (col + half_px).round();
    if !(hi >= 0.0 && lo < f64::from(w) && col.is_finite()) {
        return;
    }
    let (u_lo, u_hi) = (
        lo.max(0.0) as usize,
        (hi.min(f64::from(w) - 1.0)) as usize + 1,
    );
    let row = &raw[v as usize * w as usize..(v as usize + 1) * w as usize];
    // Runs inside the band, extended past its edges to their true ends.
    let mut best: Option<(f64, usize, usize)> = None;
    let mut band_marked = 0usize;
    let mut u = u_lo;
    while u < u_hi {
        if row[u] == 0 {
            u += 1;
            continue;
        }
        let mut a = u;
        while a > 0 && row[a - 1] != 0 {
            a -= 1;
        }
        let mut b = u;
        while b < row.len() && row[b] != 0 {
            b += 1;
        }
        band_marked += b.min(u_hi) - u;
        let centre = 0.5 * (a + b - 1) as f64;
        let dist = (centre - col).abs();
        if best.is_none_or(|(d, _, _)| dist < d) {
            best = Some((dist, a, b));
        }
        u = b;
    }
    let Some((_, a, b)) = best else { return };
    let len = (b - a) as f64;
    let in_band = b.min(u_hi) - a.max(u_lo);
    out.clutter_pixels += band_marked.saturating_sub(in_band);
    if len * cos_phi > c.max_line_width_px {
        out.rows_wide += 1;
        return;
    }
    let (mut sw, mut su) = (0.0, 0.0);
    for uu in a..b {
        let wt = weight(c.intensity, uu as u32, v);
        sw += wt;
        su += wt * uu as f64;
    }
    out.core_pixels += b - a;
    let (contrast, relative_contrast) = match c.intensity {
        Some((img, _)) if img.width() == w => {
            let irow = &img.as_raw()[v as usize * w as usize..(v as usize + 1) * w as usize];
            let core = irow[a..b].iter().map(|&p| f64::from(p)).sum::<f64>() / (b - a) as f64;
            let l = b - a;
            let (mut fs, mut fn_) = (0.0, 0usize);
            if a > l {
                for &p in &irow[a.saturating_sub(3 * l)..a - l] {
                    fs += f64::from(p);
                    fn_ += 1;
                }
            }
            for &p in irow.iter().take((b + 3 * l).min(irow.len())).skip(b + l) {
                fs += f64::from(p);
                fn_ += 1;
            }
            if fn_ > 0 {
                let flank = fs / fn_ as f64;
                (core - flank, (core - flank) / flank.max(1.0))
            } else {
                (f64::NAN, f64::NAN)
            }
        }
        _ => (f64::NAN, f64::NAN),
    };
    out.hits.push(RowHit {
        v,
        u_lo: a as u32,
        u_hi: b as u32,
        x: c.map.row_to_x(f64::from(v)),
        y: c.map.col_to_y(su / sw),
        s,
        cos_phi,
        residual: 0.0,
        inlier: true,
        contrast,
        relative_contrast,
    });
}
