//! The exact (analytic) world of the reference renderer: marking segments
//! in a uniform grid with box-filtered coverage of each pixel's ground
//! footprint, shadow polygons, worn-paint regions, the asphalt value noise,
//! and the mip-mapped texture ground. The fast renderer rasterises this same
//! world once ([`super::raster`]); [`super::SynthCamera::render_reference_into`]
//! evaluates it per pixel.

use image::RgbImage;

use super::{dist, Marking, MarkingColor, Shadow, Wear};

/// Largest footprint extent (metres) used by the marking anti-aliasing (0.2 m:
/// reached across a line only near the horizon, along a line beyond ~3.4 m for
/// the F1TENTH camera and ~8 m for monosim); pixels
/// whose ground footprint is wider (near the horizon) are treated as if it were
/// this wide. It also bounds how far from a marking the spatial grid looks.
pub(super) const FOOTPRINT_CAP_M: f64 = 0.2;
/// Smallest footprint extent (metres), to avoid dividing by zero.
const FOOTPRINT_MIN_M: f64 = 1e-6;
/// Period (metres, in x and in y) of the asphalt texture: the fast
/// renderer bakes it into one periodic raster.
pub(super) const ASPHALT_PERIOD_M: f64 = 10.24;
/// Cells per period of the two octaves of the asphalt value noise (cells of
/// 0.04 m and 0.301 m) and their weights.
pub(super) const NOISE_CELLS: [usize; 2] = [256, 34];
pub(super) const NOISE_WEIGHTS: [f32; 2] = [0.6, 0.4];
/// Cell sizes (metres) of the two octaves of the default renderer's asphalt
/// noise (the renderer before the fast one, kept byte for byte).
const REF_NOISE_CELLS_M: [f64; 2] = [0.04, 0.3];
/// Half width of the soft threshold of the worn-paint mask (noise units).
const WEAR_SOFT: f64 = 0.08;

#[derive(Clone, Copy, Debug)]
pub(super) struct Seg {
    pub(super) a: [f64; 2],
    pub(super) dir: [f64; 2],
    pub(super) len: f64,
    /// Arc length of `a` along its polyline.
    pub(super) s0: f64,
    /// Total length of the polyline.
    pub(super) total: f64,
    pub(super) half_w: f64,
    /// (on, period) of the dashes, or None for solid.
    pub(super) dash: Option<(f64, f64)>,
    /// Index into the colour table.
    pub(super) color: u8,
    /// Curvature the segment bends with (1/m, left +; 0 for straight).
    pub(super) kappa: f64,
}

impl Seg {
    #[inline]
    pub(super) fn bend(&self, a: f64) -> f64 {
        bend(self.kappa, self.len, a)
    }

    /// Coverage (0..1) of the pixel footprint at world point p (world
    /// Jacobian columns ju, jv, metres per pixel) by this segment's stripe:
    /// the footprint is a box filter, projected on the normal (a trapezoid)
    /// and along the segment (the painted part of its extent).
    #[inline]
    pub(super) fn coverage(&self, p: [f64; 2], ju: [f64; 2], jv: [f64; 2]) -> f64 {
        let d = [p[0] - self.a[0], p[1] - self.a[1]];
        let a = d[0] * self.dir[0] + d[1] * self.dir[1];
        let lat = self.dir[0] * d[1] - self.dir[1] * d[0] - self.bend(a);
        let hw = self.half_w;
        if lat.abs() >= hw + FOOTPRINT_CAP_M * 0.5 {
            return 0.0;
        }
        let n = [-self.dir[1], self.dir[0]];
        // The pixel footprint projected on the normal: the sum of two
        // uniform widths (a trapezoid), exact for an affine footprint.
        let na = (n[0] * ju[0] + n[1] * ju[1]).abs();
        let nb = (n[0] * jv[0] + n[1] * jv[1]).abs();
        let en = (na + nb).clamp(FOOTPRINT_MIN_M, FOOTPRINT_CAP_M);
        if lat.abs() >= hw + en * 0.5 {
            return 0.0;
        }
        let et = ((self.dir[0] * ju[0] + self.dir[1] * ju[1]).abs()
            + (self.dir[0] * jv[0] + self.dir[1] * jv[1]).abs())
        .clamp(FOOTPRINT_MIN_M, FOOTPRINT_CAP_M);
        let ext = hw + et * 0.5;
        if a < -ext || a > self.len + ext {
            return 0.0;
        }
        let scale = en / (na + nb).max(FOOTPRINT_MIN_M);
        let (wa, wb) = (na * scale, nb * scale);
        let lat_cov = trapezoid_cdf(hw - lat, wa, wb) - trapezoid_cdf(-hw - lat, wa, wb);
        let sc = self.s0 + a;
        let along = dash_overlap(sc - et * 0.5, sc + et * 0.5, self.total, self.dash) / et;
        lat_cov * along
    }
}

/// Left offset (m) from its chord, at along-coordinate `a`, of a segment of
/// length `len` bent with curvature `kappa`: the parabola `−κ a (L − a) / 2`
/// on the chord, continued along its end tangents beyond the ends.
#[inline]
pub(super) fn bend(kappa: f64, len: f64, a: f64) -> f64 {
    if kappa == 0.0 {
        0.0
    } else if a < 0.0 {
        -0.5 * kappa * len * a
    } else if a > len {
        0.5 * kappa * len * (a - len)
    } else {
        -0.5 * kappa * a * (len - a)
    }
}

/// Heading (rad) of the bent segment's tangent relative to its chord at `a`.
#[inline]
pub(super) fn bend_slope(kappa: f64, len: f64, a: f64) -> f64 {
    let a = a.clamp(0.0, len);
    (-0.5 * kappa * (len - 2.0 * a)).atan()
}

/// Turn angle (rad) under which a polyline vertex is treated as a sample of a
/// smooth curve (its segments bend with the local curvature) rather than a corner.
pub const SMOOTH_TURN_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// Curvature at each vertex of a polyline without repeated points: the circle
/// through the vertex and its neighbours where the turn there is under
/// [`SMOOTH_TURN_RAD`], else 0 (a corner); end vertices copy their neighbour.
pub(super) fn vertex_curvatures(p: &[[f64; 2]]) -> Vec<f64> {
    let n = p.len();
    let mut k = vec![0.0; n];
    for i in 1..n.saturating_sub(1) {
        let (a, b, c) = (p[i - 1], p[i], p[i + 1]);
        let d0 = [b[0] - a[0], b[1] - a[1]];
        let d1 = [c[0] - b[0], c[1] - b[1]];
        let cross = d0[0] * d1[1] - d0[1] * d1[0];
        let dot = d0[0] * d1[0] + d0[1] * d1[1];
        let turn = cross.atan2(dot);
        let denom = dist(a, b) * dist(b, c) * dist(a, c);
        if turn.abs() < SMOOTH_TURN_RAD && denom > 0.0 {
            k[i] = 2.0 * cross / denom;
        }
    }
    if n >= 3 {
        k[0] = k[1];
        k[n - 1] = k[n - 2];
    }
    k
}

struct Grid {
    x0: f64,
    y0: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    fn empty() -> Self {
        Self {
            x0: 0.0,
            y0: 0.0,
            inv_cell: 1.0,
            nx: 0,
            ny: 0,
            start: vec![0],
            items: Vec::new(),
        }
    }

    fn build(segs: &[Seg]) -> Self {
        if segs.is_empty() {
            return Self::empty();
        }
        let reach = |s: &Seg| s.half_w + FOOTPRINT_CAP_M + sagitta(s);
        let bbox = |s: &Seg| {
            let b = [s.a[0] + s.dir[0] * s.len, s.a[1] + s.dir[1] * s.len];
            let e = reach(s) + s.half_w + FOOTPRINT_CAP_M; // along-extension + lateral reach
            [
                s.a[0].min(b[0]) - e,
                s.a[1].min(b[1]) - e,
                s.a[0].max(b[0]) + e,
                s.a[1].max(b[1]) + e,
            ]
        };
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for s in segs {
            let b = bbox(s);
            lo = [lo[0].min(b[0]), lo[1].min(b[1])];
            hi = [hi[0].max(b[2]), hi[1].max(b[3])];
        }
        let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        let cell = 0.25f64.max((area / 4.0e6).sqrt());
        let nx = (((hi[0] - lo[0]) / cell).ceil() as usize).max(1);
        let ny = (((hi[1] - lo[1]) / cell).ceil() as usize).max(1);
        let inv = 1.0 / cell;
        let cell_range = |b: [f64; 4]| {
            let cx0 = (((b[0] - lo[0]) * inv).floor().max(0.0) as usize).min(nx - 1);
            let cy0 = (((b[1] - lo[1]) * inv).floor().max(0.0) as usize).min(ny - 1);
            let cx1 = (((b[2] - lo[0]) * inv).floor().max(0.0) as usize).min(nx - 1);
            let cy1 = (((b[3] - lo[1]) * inv).floor().max(0.0) as usize).min(ny - 1);
            (cx0, cy0, cx1, cy1)
        };
        // Counting pass, then fill (CSR layout).
        let mut count = vec![0u32; nx * ny + 1];
        for s in segs {
            let (cx0, cy0, cx1, cy1) = cell_range(bbox(s));
            for cy in cy0..=cy1 {
                for cx in cx0..=cx1 {
                    if seg_near_cell(s, lo, cell, cx, cy) {
                        count[cy * nx + cx + 1] += 1;
                    }
                }
            }
        }
        for i in 1..count.len() {
            count[i] += count[i - 1];
        }
        let start = count.clone();
        let mut fill = count;
        let mut items = vec![0u32; start[nx * ny] as usize];
        for (si, s) in segs.iter().enumerate() {
            let (cx0, cy0, cx1, cy1) = cell_range(bbox(s));
            for cy in cy0..=cy1 {
                for cx in cx0..=cx1 {
                    if seg_near_cell(s, lo, cell, cx, cy) {
                        let k = cy * nx + cx;
                        items[fill[k] as usize] = si as u32;
                        fill[k] += 1;
                    }
                }
            }
        }
        Self {
            x0: lo[0],
            y0: lo[1],
            inv_cell: inv,
            nx,
            ny,
            start,
            items,
        }
    }

    #[inline]
    fn cell_items(&self, x: f64, y: f64) -> &[u32] {
        let fx = (x - self.x0) * self.inv_cell;
        let fy = (y - self.y0) * self.inv_cell;
        if !(fx >= 0.0 && fy >= 0.0) {
            return &[];
        }
        let (cx, cy) = (fx as usize, fy as usize);
        if cx >= self.nx || cy >= self.ny {
            return &[];
        }
        let k = cy * self.nx + cx;
        &self.items[self.start[k] as usize..self.start[k + 1] as usize]
    }
}

/// Largest bend of a segment off its chord, plus its end-tangent drift over
/// the along-extension (m).
pub(super) fn sagitta(s: &Seg) -> f64 {
    s.kappa.abs() * s.len * (s.len / 8.0 + 0.5 * (s.half_w + FOOTPRINT_CAP_M))
}

/// Conservative test: can a point of the cell be within the segment's reach?
fn seg_near_cell(s: &Seg, lo: [f64; 2], cell: f64, cx: usize, cy: usize) -> bool {
    let centre = [
        lo[0] + (cx as f64 + 0.5) * cell,
        lo[1] + (cy as f64 + 0.5) * cell,
    ];
    let half_diag = cell * std::f64::consts::FRAC_1_SQRT_2;
    let reach = s.half_w + FOOTPRINT_CAP_M + sagitta(s) * 2.0;
    let ext = s.half_w + FOOTPRINT_CAP_M; // along-extension beyond the segment ends
    let d = [centre[0] - s.a[0], centre[1] - s.a[1]];
    let a = d[0] * s.dir[0] + d[1] * s.dir[1];
    let lat = (s.dir[0] * d[1] - s.dir[1] * d[0]).abs();
    let along_out = if a < -ext {
        -ext - a
    } else if a > s.len + ext {
        a - s.len - ext
    } else {
        0.0
    };
    let lat_out = (lat - reach).max(0.0);
    (along_out * along_out + lat_out * lat_out).sqrt() <= half_diag + 1e-9
}

/// A polygon (even-odd rule) with its bounding box and a value: a shadow's
/// brightness factor or a wear region's amount.
pub(super) struct Poly {
    pub(super) pts: Vec<[f64; 2]>,
    /// `[x_min, y_min, x_max, y_max]`.
    pub(super) bbox: [f64; 4],
    pub(super) value: f32,
    /// Worn-paint patch size (m), for wear regions.
    pub(super) patch_m: f64,
}

impl Poly {
    fn new(pts: &[[f64; 2]], value: f64, patch_m: f64) -> Self {
        let mut bbox = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in pts {
            bbox = [
                bbox[0].min(p[0]),
                bbox[1].min(p[1]),
                bbox[2].max(p[0]),
                bbox[3].max(p[1]),
            ];
        }
        Self {
            pts: pts.to_vec(),
            bbox,
            value: value as f32,
            patch_m,
        }
    }

    #[inline]
    pub(super) fn contains(&self, x: f64, y: f64) -> bool {
        if x < self.bbox[0] || x > self.bbox[2] || y < self.bbox[1] || y > self.bbox[3] {
            return false;
        }
        let n = self.pts.len();
        let mut inside = false;
        let mut j = n - 1;
        for i in 0..n {
            let (pi, pj) = (self.pts[i], self.pts[j]);
            if (pi[1] > y) != (pj[1] > y) {
                let xc = pi[0] + (y - pi[1]) / (pj[1] - pi[1]) * (pj[0] - pi[0]);
                if x < xc {
                    inside = !inside;
                }
            }
            j = i;
        }
        inside
    }
}

pub(super) struct ProcWorld {
    pub(super) asphalt: f32,
    pub(super) noise_amp: f32,
    pub(super) segs: Vec<Seg>,
    grid: Grid,
    /// Paint colours (RGB) by [`MarkingColor::index`].
    pub(super) colors: [[f32; 3]; MarkingColor::COUNT],
    pub(super) shadows: Vec<Poly>,
    pub(super) wear: Vec<Poly>,
    /// World offset (m) of the noise patterns: the seed's share of the texture.
    pub(super) noise_offset: [f64; 2],
    /// The seed's own lattice of the default renderer's asphalt noise.
    seed_lattice: Vec<f32>,
}

impl ProcWorld {
    pub(super) fn new(
        asphalt_gray: u8,
        noise_amplitude: u8,
        markings: &[Marking],
        shadows: &[Shadow],
        wear: &[Wear],
        seed: u64,
    ) -> Self {
        let mut segs = Vec::new();
        for m in markings {
            let ci = m.color.index();
            let total: f64 = m.polyline.windows(2).map(|w| dist(w[0], w[1])).sum();
            let dash = m.dashed.and_then(|(on, off)| {
                if off > 0.0 {
                    Some((on, on + off))
                } else {
                    None
                }
            });
            let mut pts: Vec<[f64; 2]> = Vec::with_capacity(m.polyline.len());
            for &q in &m.polyline {
                if pts.last().is_none_or(|l| dist(*l, q) > 1e-12) {
                    pts.push(q);
                }
            }
            let kv = vertex_curvatures(&pts);
            let mut s0 = 0.0;
            for (i, w) in pts.windows(2).enumerate() {
                let len = dist(w[0], w[1]);
                segs.push(Seg {
                    kappa: 0.5 * (kv[i] + kv[i + 1]),
                    a: w[0],
                    dir: [(w[1][0] - w[0][0]) / len, (w[1][1] - w[0][1]) / len],
                    len,
                    s0,
                    total,
                    half_w: m.width / 2.0,
                    dash,
                    color: ci as u8,
                });
                s0 += len;
            }
        }
        let grid = Grid::build(&segs);
        Self {
            asphalt: f32::from(asphalt_gray),
            noise_amp: f32::from(noise_amplitude),
            segs,
            grid,
            colors: MarkingColor::ALL.map(|c| c.rgb().map(f32::from)),
            shadows: shadows
                .iter()
                .map(|s| Poly::new(&s.polygon, s.factor, 0.0))
                .collect(),
            wear: wear
                .iter()
                .map(|w| Poly::new(&w.polygon, w.amount, w.patch_m))
                .collect(),
            noise_offset: noise_offset(seed),
            seed_lattice: if noise_amplitude > 0 {
                seed_lattice(seed)
            } else {
                Vec::new()
            },
        }
    }

    /// Brightness factor of the shadows at world point p (their product).
    #[inline]
    pub(super) fn light(&self, x: f64, y: f64) -> f32 {
        let mut f = 1.0;
        for sh in &self.shadows {
            if sh.contains(x, y) {
                f *= sh.value;
            }
        }
        f
    }

    /// Fraction of the paint left at world point p by the wear regions (1 = intact).
    #[inline]
    pub(super) fn wear_mask(&self, x: f64, y: f64) -> f64 {
        let mut m = 1.0;
        for w in &self.wear {
            if w.contains(x, y) {
                // Noise in [0, 1] with cells of patch_m; paint survives where
                // it is above a threshold that rises with the amount.
                let n = 0.5
                    + 0.5
                        * f64::from(value_noise(
                            lattice(),
                            (x + self.noise_offset[0]) / w.patch_m,
                            (y + self.noise_offset[1]) / w.patch_m,
                            211,
                            LATTICE_N,
                        ));
                let t = f64::from(w.value) * (1.0 + 2.0 * WEAR_SOFT) - WEAR_SOFT;
                m *= ((n - t) / (2.0 * WEAR_SOFT) + 0.5).clamp(0.0, 1.0);
            }
        }
        m
    }

    /// Asphalt grey at world point p for a ground footprint of side `fp`
    /// metres, as the default renderer draws it: two octaves of value noise
    /// over the seed's own lattice (cells of 0.04 m and 0.3 m, so the
    /// pattern repeats every 256 cells), each attenuated by cell / footprint
    /// where the footprint is larger than its cell. These are exactly the
    /// bytes of the renderer before the split; the fast renderer's asphalt
    /// (one periodic pattern shifted by the seed, [`noise_offset`]) is a
    /// different pattern of the same statistics.
    #[inline]
    pub(super) fn asphalt_at(&self, x: f64, y: f64, fp: f32) -> f32 {
        let mut base = self.asphalt;
        if self.noise_amp > 0.0 {
            let mut n = 0.0f32;
            for k in 0..2 {
                let att = (REF_NOISE_CELLS_M[k] as f32 / fp.max(1e-6)).min(1.0);
                if att > 0.02 {
                    n += NOISE_WEIGHTS[k]
                        * att
                        * value_noise(
                            &self.seed_lattice,
                            x * (1.0 / REF_NOISE_CELLS_M[k]),
                            y * (1.0 / REF_NOISE_CELLS_M[k]),
                            k * 101,
                            LATTICE_N,
                        );
                }
            }
            base += self.noise_amp * n;
        }
        base
    }

    /// The reference shading of a ground pixel at world point p whose
    /// footprint has world Jacobian columns ju, jv and size fp (RGB, before
    /// brightness and sensor noise).
    pub(super) fn shade(&self, p: [f64; 2], ju: [f64; 2], jv: [f64; 2], fp: f32) -> [f32; 3] {
        let base = self.asphalt_at(p[0], p[1], fp);
        let (cov, ci) = self.coverage(p, ju, jv);
        let mut rgb = [base; 3];
        if cov > 0.0 {
            let c = (cov * self.wear_mask(p[0], p[1])) as f32;
            let col = self.colors[ci];
            for k in 0..3 {
                rgb[k] = base * (1.0 - c) + col[k] * c;
            }
        }
        let l = self.light(p[0], p[1]);
        rgb.map(|v| v * l)
    }

    /// Marking coverage (0..1) of the pixel footprint at world point p with
    /// world Jacobian columns ju, jv, and the colour index of the best marking.
    #[inline]
    pub(super) fn coverage(&self, p: [f64; 2], ju: [f64; 2], jv: [f64; 2]) -> (f64, usize) {
        let mut best = 0.0;
        let mut best_c = 0usize;
        for &si in self.grid.cell_items(p[0], p[1]) {
            let s = &self.segs[si as usize];
            let c = s.coverage(p, ju, jv);
            if c > best {
                best = c;
                best_c = s.color as usize;
            }
        }
        (best.min(1.0), best_c)
    }
}

/// CDF at `x` of the sum of two centred uniform variables of widths `a` and
/// `b` (a trapezoid density; a box when one width is zero).
#[inline]
pub(super) fn trapezoid_cdf(x: f64, a: f64, b: f64) -> f64 {
    let (a, b) = if a >= b { (a, b) } else { (b, a) };
    if a <= 0.0 {
        return if x >= 0.0 { 1.0 } else { 0.0 };
    }
    let ax = -x.abs();
    let lo = if ax <= -(a + b) * 0.5 {
        0.0
    } else if ax < -(a - b) * 0.5 {
        let t = ax + (a + b) * 0.5;
        t * t / (2.0 * a * b)
    } else {
        0.5 + ax / a
    };
    if x < 0.0 {
        lo
    } else {
        1.0 - lo
    }
}

/// Measure of the painted part of [lo, hi] on a polyline of length `total`.
#[inline]
pub(super) fn dash_overlap(lo: f64, hi: f64, total: f64, dash: Option<(f64, f64)>) -> f64 {
    let lo = lo.max(0.0);
    let hi = hi.min(total);
    if hi <= lo {
        return 0.0;
    }
    match dash {
        None => hi - lo,
        Some((on, period)) => {
            let f = |x: f64| {
                let k = (x / period).floor();
                k * on + (x - k * period).min(on)
            };
            (f(hi) - f(lo)).max(0.0)
        }
    }
}

// ---------------------------------------------------------------------------
// Texture world.

pub(super) struct Mip {
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) data: Vec<u8>,
}

impl Mip {
    fn half(&self) -> Mip {
        let w = self.w.div_ceil(2);
        let h = self.h.div_ceil(2);
        let mut data = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            let y0 = 2 * y;
            let y1 = (2 * y + 1).min(self.h - 1);
            for x in 0..w {
                let x0 = 2 * x;
                let x1 = (2 * x + 1).min(self.w - 1);
                for c in 0..3 {
                    let s = u32::from(self.data[(y0 * self.w + x0) * 3 + c])
                        + u32::from(self.data[(y0 * self.w + x1) * 3 + c])
                        + u32::from(self.data[(y1 * self.w + x0) * 3 + c])
                        + u32::from(self.data[(y1 * self.w + x1) * 3 + c]);
                    data.push(((s + 2) / 4) as u8);
                }
            }
        }
        Mip { w, h, data }
    }

    /// Bilinear sample at (col, row) in this level's pixel coordinates (centres
    /// at integers), clamped to the edge.
    #[inline]
    fn sample(&self, col: f64, row: f64) -> [f32; 3] {
        let c = col.clamp(0.0, (self.w - 1) as f64);
        let r = row.clamp(0.0, (self.h - 1) as f64);
        let c0 = c as usize;
        let r0 = r as usize;
        let c1 = (c0 + 1).min(self.w - 1);
        let r1 = (r0 + 1).min(self.h - 1);
        let tc = (c - c0 as f64) as f32;
        let tr = (r - r0 as f64) as f32;
        let i00 = (r0 * self.w + c0) * 3;
        let i10 = (r0 * self.w + c1) * 3;
        let i01 = (r1 * self.w + c0) * 3;
        let i11 = (r1 * self.w + c1) * 3;
        let mut out = [0.0f32; 3];
        for (k, o) in out.iter_mut().enumerate() {
            let a = f32::from(self.data[i00 + k]) * (1.0 - tc) + f32::from(self.data[i10 + k]) * tc;
            let b = f32::from(self.data[i01 + k]) * (1.0 - tc) + f32::from(self.data[i11 + k]) * tc;
            *o = a * (1.0 - tr) + b * tr;
        }
        out
    }
}

pub(super) struct TexWorld {
    pub(super) mips: Vec<Mip>,
    pub(super) px_per_m: f64,
    pub(super) origin: [f64; 2],
    pub(super) y_sign: f64,
    pub(super) mean: [f32; 3],
    pub(super) size: [f64; 2],
}

impl TexWorld {
    pub(super) fn new(image: RgbImage, px_per_m: f64, origin: [f64; 2], y_down: bool) -> Self {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let mut mips = vec![Mip {
            w,
            h,
            data: image.into_raw(),
        }];
        while let Some(last) = mips.last() {
            if last.w == 1 && last.h == 1 {
                break;
            }
            let next = last.half();
            mips.push(next);
        }
        let top = mips.last().map(|m| m.sample(0.0, 0.0)).unwrap_or([0.0; 3]);
        Self {
            mips,
            px_per_m,
            origin,
            y_sign: if y_down { 1.0 } else { -1.0 },
            mean: top,
            size: [w as f64, h as f64],
        }
    }

    pub(super) fn lod(&self, footprint_m: f32) -> u8 {
        let texels = f64::from(footprint_m) * self.px_per_m;
        if texels.is_nan() || texels <= 1.0 {
            return 0;
        }
        (texels.log2().floor() as usize).min(self.mips.len() - 1) as u8
    }

    #[inline]
    pub(super) fn shade(&self, p: [f64; 2], lod: u8) -> [f32; 3] {
        let col = self.origin[0] + p[0] * self.px_per_m;
        let row = self.origin[1] + self.y_sign * p[1] * self.px_per_m;
        if !(col >= -0.5 && row >= -0.5 && col <= self.size[0] - 0.5 && row <= self.size[1] - 0.5) {
            return self.mean;
        }
        let m = &self.mips[lod as usize];
        let scale = 0.5f64.powi(i32::from(lod));
        m.sample((col + 0.5) * scale - 0.5, (row + 0.5) * scale - 0.5)
    }
}

pub(super) enum World {
    Procedural(ProcWorld),
    Texture(TexWorld),
}

// ---------------------------------------------------------------------------
// Hashing / noise.

#[inline]
pub(super) fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// `x.floor()` without a libm call (the baseline x86-64 target has no
/// rounding instruction); exact for |x| < 2^52.
#[inline]
pub(super) fn fast_floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// Side of the periodic lattice of the asphalt value noise (cells).
pub(super) const LATTICE_N: usize = 256;

/// The lattice of values in [-1, 1] (LATTICE_N² entries) of every noise
/// pattern; seeds shift the patterns instead ([`noise_offset`]), so the
/// fast renderer's baked asphalt texture is built once per process.
pub(super) fn lattice() -> &'static [f32] {
    static LATTICE: std::sync::OnceLock<Vec<f32>> = std::sync::OnceLock::new();
    LATTICE.get_or_init(|| {
        (0..LATTICE_N * LATTICE_N)
            .map(|i| {
                ((mix64(0x1A77_1CE5 ^ mix64(i as u64)) >> 40) as f32) * (2.0 / 16_777_216.0) - 1.0
            })
            .collect()
    })
}

/// The seed's lattice of values in [-1, 1] (LATTICE_N² entries) of the
/// default renderer's asphalt noise.
fn seed_lattice(seed: u64) -> Vec<f32> {
    (0..LATTICE_N * LATTICE_N)
        .map(|i| ((mix64(seed ^ mix64(i as u64)) >> 40) as f32) * (2.0 / 16_777_216.0) - 1.0)
        .collect()
}

/// The world offset (metres, in [0, ASPHALT_PERIOD_M)²) by which a seed
/// shifts the asphalt and wear patterns.
pub(super) fn noise_offset(seed: u64) -> [f64; 2] {
    let h = mix64(seed ^ 0xA5F4_17E5);
    let frac = |b: u64| (b & 0xFFFF_FFFF) as f64 / 4_294_967_296.0;
    [frac(h) * ASPHALT_PERIOD_M, frac(h >> 32) * ASPHALT_PERIOD_M]
}

/// Value noise in [-1, 1] at (x, y) in cell units (smoothstep bilinear over
/// the lattice, periodic with `period` ≤ [`LATTICE_N`] cells; `shift`
/// decorrelates uses).
#[inline]
pub(super) fn value_noise(lat: &[f32], fx: f64, fy: f64, shift: usize, period: usize) -> f32 {
    let ix = fast_floor(fx);
    let iy = fast_floor(fy);
    let tx = (fx - ix) as f32;
    let ty = (fy - iy) as f32;
    let sx = tx * tx * (3.0 - 2.0 * tx);
    let sy = ty * ty * (3.0 - 2.0 * ty);
    let p = period.clamp(1, LATTICE_N) as i64;
    let x0 = (ix as i64).rem_euclid(p) as usize;
    let y0 = (iy as i64).rem_euclid(p) as usize;
    let x1 = (x0 + 1) % p as usize;
    let y1 = (y0 + 1) % p as usize;
    let m = LATTICE_N - 1;
    let (sxo, syo) = (shift & m, shift.wrapping_mul(7) & m);
    let at = |x: usize, y: usize| lat[((y + syo) & m) * LATTICE_N + ((x + sxo) & m)];
    let (a, b, c, d) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
    let top = a + (b - a) * sx;
    let bot = c + (d - c) * sx;
    top + (bot - top) * sy
}
