//! The fast renderer of a procedural world: per frame, each pixel's
//! precomputed ground point is moved by the pose (a 2-D rigid transform) into
//! world-raster coordinates and shaded from the raster.
//!
//! Coordinates are fixed point: level-0 texels × 2^32 (`i64`), texel corners
//! at integers. Where the ground points of an image row are affine in the
//! column (every pinhole camera without roll: a row is a line on the ground),
//! the row is a [`Run::Affine`] and its pixels step by a constant increment;
//! a run is then cut where it crosses raster tiles, a tile without paint or
//! shadow is filled with asphalt at once, and only tiles with paint do
//! per-pixel bilinear lookups. Other pixels ([`Run::Pixels`]) transform their
//! own ground point.

use std::sync::Arc;

use super::analytic::{ProcWorld, ASPHALT_PERIOD_M};
use super::raster::{
    texel_index, AsphaltNoise, Group, WorldRaster, ASPHALT_MAX_LOG2, NEAR, TILE_LEN, TILE_SHIFT, TS,
};
use super::render::{FastRay, FrameCtx};
use super::table::{Ray, KIND_FAR, KIND_GROUND, KIND_SKY};
use super::MarkingColor;

thread_local! {
/// Per-thread work counters of the fast renderer (see [`stats`]): one cell
/// each, so that the per-pixel update is three increments (a copy of the
/// whole array in and out was a tenth of the full-path pixel's time).
pub static STATS: [std::cell::Cell<u64>; 8] = const { [const { std::cell::Cell::new(0) }; 8] }; }
/// This thread's work counters of the fast renderer, for
/// `examples/synth_time.rs`: pixels on the full (per-pixel) path, lookups,
/// then lookups per pyramid level.
pub fn stats() -> [u64; 8] {
    STATS.with(|c| c.each_ref().map(std::cell::Cell::get))
}
/// Fractional bits of the fixed-point coordinates.
const FRAC: u32 = 32;
/// Shortest affine run; shorter stretches are per-pixel.
const MIN_AFFINE: usize = 4;

/// A stretch `[u0, u1)` of one image row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Run {
    /// One colour: sky, far ground or no ray (`kind`).
    Fill { u0: u32, u1: u32, kind: u8 },
    /// Each pixel from its own table entry.
    Pixels { u0: u32, u1: u32 },
    /// Ground points `g0 + (u − u0) dg` (vehicle frame, m), one level and
    /// tap count (taps spread by `step`, m).
    Affine {
        u0: u32,
        u1: u32,
        g0: [f64; 2],
        dg: [f64; 2],
        level: u8,
        taps: u8,
        step: [f32; 2],
    },
}

/// The runs of every row: `runs[starts[v]..starts[v + 1]]` is row `v`.
#[derive(Debug, Default)]
pub(super) struct RowPlan {
    runs: Vec<Run>,
    starts: Vec<usize>,
}

impl RowPlan {
    /// Cuts each row into runs. An affine run needs every pixel's ground
    /// point within 1 % of its smallest footprint extent of the line through
    /// the run's end points (f32 table points); otherwise it is split in two.
    pub(super) fn build(table: &[Ray], fast: &[FastRay], width: usize) -> Self {
        let mut runs = Vec::new();
        let mut starts = vec![0];
        for (rays, frs) in table.chunks(width).zip(fast.chunks(width)) {
            let mut u = 0;
            while u < width {
                let k = frs[u].kind;
                let mut e = u + 1;
                if k != KIND_GROUND {
                    while e < width && frs[e].kind == k {
                        e += 1;
                    }
                    runs.push(Run::Fill {
                        u0: u as u32,
                        u1: e as u32,
                        kind: k,
                    });
                } else {
                    let (l, t) = (frs[u].level, frs[u].taps);
                    while e < width
                        && frs[e].kind == KIND_GROUND
                        && frs[e].level == l
                        && frs[e].taps == t
                    {
                        e += 1;
                    }
                    split_affine(rays, frs, u, e, &mut runs);
                }
                u = e;
            }
            starts.push(runs.len());
        }
        Self { runs, starts }
    }

    fn row(&self, v: usize) -> &[Run] {
        &self.runs[self.starts[v]..self.starts[v + 1]]
    }
}

/// Affine runs over `[u0, u1)` (same level and taps), split where the ground
/// points leave the line through the end points.
fn split_affine(rays: &[Ray], frs: &[FastRay], u0: usize, u1: usize, out: &mut Vec<Run>) {
    if u1 - u0 < MIN_AFFINE {
        out.push(Run::Pixels {
            u0: u0 as u32,
            u1: u1 as u32,
        });
        return;
    }
    let g = |u: usize| rays[u].g.map(f64::from);
    let (a, b) = (g(u0), g(u1 - 1));
    let n = (u1 - 1 - u0) as f64;
    let dg = [(b[0] - a[0]) / n, (b[1] - a[1]) / n];
    let mut worst = (0.0, u0);
    for (u, ray) in rays.iter().enumerate().take(u1).skip(u0) {
        let f = (u - u0) as f64;
        let p = ray.g.map(f64::from);
        let err = (p[0] - a[0] - f * dg[0]).hypot(p[1] - a[1] - f * dg[1]);
        let rel = err / f64::from(ray.sv[0]).max(1e-12);
        if rel > worst.0 {
            worst = (rel, u);
        }
    }
    if worst.0 <= 0.01 {
        let mid = &frs[(u0 + u1) / 2];
        out.push(Run::Affine {
            u0: u0 as u32,
            u1: u1 as u32,
            g0: a,
            dg,
            level: mid.level,
            taps: mid.taps,
            step: mid.step,
        });
    } else {
        let m = worst.1.clamp(u0 + 1, u1 - 1);
        split_affine(rays, frs, u0, m, out);
        split_affine(rays, frs, m, u1, out);
    }
}

/// Pixels from fixed-point coordinate `c` (one axis, level-l tile `t` of
/// `2^shift` units) moving by `d` per pixel that stay in the tile.
#[inline]
fn stay(c: i64, d: i64, t: i64, shift: u32) -> usize {
    // The number of k >= 0 with c + k d inside the tile, from a float
    // quotient corrected to the exact integer answer.
    let (room, step) = if d > 0 {
        (((t + 1) << shift) - 1 - c, d)
    } else if d < 0 {
        (c - (t << shift), -d)
    } else {
        return usize::MAX;
    };
    let mut k = (room as f64 / step as f64) as i64;
    while k > 0 && k * step > room {
        k -= 1;
    }
    while (k + 1) * step <= room {
        k += 1;
    }
    (k + 1) as usize
}

/// The fast renderer of a procedural world.
#[derive(Debug)]
pub(super) struct FastProc {
    pub(super) raster: WorldRaster,
    asphalt: Arc<AsphaltNoise>,
    /// Asphalt texel = t0 · 2^asphalt_shift.
    asphalt_shift: u32,
    /// World offset of the asphalt texture, fixed point.
    asphalt_origin: [i64; 2],
    gray: f32,
    /// Noise amplitude per noise unit (grey levels / 127).
    amp: f32,
    colors: [[f32; 3]; MarkingColor::COUNT],
    plan: RowPlan,
}

/// Per-frame constants of [`FastProc::row`].
struct Frame<'a> {
    ctx: &'a FrameCtx,
    /// Rotation × 2^FRAC / t0 (row-major).
    rot: [f64; 4],
    /// Pose translation, fixed point.
    b: [i64; 2],
    /// Plain asphalt output byte per noise value (+128).
    lut: &'a [u8; 256],
}

impl Frame<'_> {
    #[inline]
    fn fix(&self, g: [f64; 2]) -> [i64; 2] {
        let r = &self.rot;
        [
            (r[0] * g[0] + r[1] * g[1]).round() as i64,
            (r[2] * g[0] + r[3] * g[1]).round() as i64,
        ]
    }
}

/// The asphalt raster level read at pyramid level `l`: its data, the log2
/// of its side and the shift from fixed point to its texels.
struct AsphaltLevel<'a> {
    data: &'a [i8],
    lg: usize,
    shift: u32,
}

impl AsphaltLevel<'_> {
    /// Noise value (−127..=127) at asphalt-frame fixed point `q`, nearest texel.
    #[inline]
    fn at(&self, q: [i64; 2]) -> i8 {
        let m = (1i64 << self.lg) - 1;
        let (ix, iy) = (
            ((q[0] >> self.shift) & m) as usize,
            ((q[1] >> self.shift) & m) as usize,
        );
        self.data[texel_index(ix, iy, self.lg) & (self.data.len() - 1)]
    }
}

impl FastProc {
    pub(super) fn new(world: &ProcWorld, t0: f64) -> Self {
        let raster = WorldRaster::build(world, t0);
        let t0 = raster.t0;
        let n0 = (ASPHALT_PERIOD_M / t0).log2().round() as u32;
        // A flat asphalt needs no noise raster.
        let log2 = if world.noise_amp > 0.0 {
            n0.min(ASPHALT_MAX_LOG2)
        } else {
            0
        };
        let asphalt = AsphaltNoise::shared(log2);
        let fx = |o: f64, off: f64| ((o + off) / t0 * (FRAC as f64).exp2()).round() as i64;
        Self {
            asphalt_shift: n0 - asphalt.log2,
            asphalt_origin: [
                fx(raster.origin[0], world.noise_offset[0]),
                fx(raster.origin[1], world.noise_offset[1]),
            ],
            gray: world.asphalt,
            amp: world.noise_amp / 127.0,
            colors: world.colors,
            raster,
            asphalt,
            plan: RowPlan::default(),
        }
    }

    /// The output byte of plain asphalt per noise value + 128 at `brightness`.
    pub(super) fn asphalt_lut(&self, brightness: f32) -> [u8; 256] {
        let mut lut = [0u8; 256];
        for (i, o) in lut.iter_mut().enumerate() {
            let a = self.gray + self.amp * (i as f32 - 128.0);
            *o = quantise([a; 3], brightness, false)[0];
        }
        lut
    }

    /// Sets the row plan of the camera's tables.
    pub(super) fn plan(&mut self, table: &[Ray], fast: &[FastRay], width: usize) {
        self.plan = RowPlan::build(table, fast, width);
    }

    /// The asphalt raster level for pyramid level `l` (nearest texel: the
    /// noise raster's texel is at most 2.5 mm, finer than the noise's cells
    /// by 16).
    fn asphalt_level(&self, l: u32) -> AsphaltLevel<'_> {
        let a = &*self.asphalt;
        let la = (l.saturating_sub(self.asphalt_shift) as usize).min(a.offsets.len() - 1);
        let lg = a.log2 as usize - la;
        AsphaltLevel {
            data: &a.data[a.offsets[la]..a.offsets[la] + (1 << (2 * lg))],
            lg,
            shift: FRAC + self.asphalt_shift + la as u32,
        }
    }

    /// Asphalt grey at fixed point `p` (level `al` of the asphalt raster).
    #[inline]
    fn asphalt_at(&self, al: &AsphaltLevel<'_>, p: [i64; 2]) -> f32 {
        if self.amp == 0.0 {
            return self.gray;
        }
        let q = [p[0] + self.asphalt_origin[0], p[1] + self.asphalt_origin[1]];
        self.gray + self.amp * f32::from(al.at(q))
    }

    /// Paint and light of a ground point at fixed point `p` in a tile of
    /// group `g` at level `l`: `[alpha, r, g, b]` with the colour
    /// `alpha · asphalt + rgb` (RGB, before brightness).
    #[inline]
    fn shade_group(&self, g: &Group, p: [i64; 2], l: u32) -> [f32; 4] {
        let (i, wx, wy) = Self::texel(p, l);
        let mut sum = 0.0f32;
        let mut acc = [0.0f32; 3];
        for (k, &r) in g.paint.iter().enumerate() {
            if r == 0 {
                continue;
            }
            let c = bilerp_u8(&self.raster.paint[r as usize - 1], i, wx, wy);
            if c > 0.0 {
                sum += c;
                for (a, col) in acc.iter_mut().zip(self.colors[k]) {
                    *a += c * col;
                }
            }
        }
        if sum > 1.0 {
            let inv = 1.0 / sum;
            acc = acc.map(|a| a * inv);
            sum = 1.0;
        }
        let light = if g.light == 0 {
            g.light_const
        } else {
            bilerp_f32(&self.raster.light[g.light as usize - 1], i, wx, wy)
        };
        [
            (1.0 - sum) * light,
            acc[0] * light,
            acc[1] * light,
            acc[2] * light,
        ]
    }

    /// Index in its tile of the upper-left texel a bilinear lookup at fixed
    /// point `p` (level `l`) reads, and the 8-bit weights.
    #[inline]
    fn texel(p: [i64; 2], l: u32) -> (usize, u32, u32) {
        // Level-l coordinates × 256 with texel centres at integers.
        let q = [
            (p[0] >> (FRAC - 8 + l)) - 128,
            (p[1] >> (FRAC - 8 + l)) - 128,
        ];
        let mask = (1 << TILE_SHIFT) - 1;
        let (ix, iy) = (((q[0] >> 8) & mask) as usize, ((q[1] >> 8) & mask) as usize);
        (iy * TS + ix, (q[0] & 255) as u32, (q[1] & 255) as u32)
    }

    /// Tile of fixed point `p` at level `l`.
    #[inline]
    fn tile(p: [i64; 2], l: u32) -> (i64, i64) {
        let h = 1i64 << (FRAC - 1 + l);
        let shift = FRAC + TILE_SHIFT + l;
        ((p[0] - h) >> shift, (p[1] - h) >> shift)
    }

    /// The full shading of one pixel at fixed point `p` (level `l`, its tile
    /// holding group `gi`): `taps` paint lookups spread by `d` along the
    /// footprint's long axis, averaged, over the asphalt at `p`.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn pixel(
        &self,
        f: &Frame<'_>,
        al: &AsphaltLevel<'_>,
        p: [i64; 2],
        d: [i64; 2],
        l: u32,
        taps: u8,
        gi: u32,
    ) -> [u8; 3] {
        let dir = &self.raster.levels[l as usize];
        let n = i64::from(taps.max(1));
        STATS.with(|c| {
            let bump = |i: usize, by: u64| c[i].set(c[i].get() + by);
            bump(0, 1);
            bump(1, n as u64);
            bump(2 + l.min(5) as usize, 1);
        });
        let centre = Self::tile(p, l);
        let mut acc = [0.0f32; 4];
        let half = [d[0] * (n - 1) / 2, d[1] * (n - 1) / 2];
        let g = &self.raster.groups[gi as usize];
        let same_tile = gi > NEAR
            && g.light == 0
            && Self::tile([p[0] - half[0], p[1] - half[1]], l) == centre
            && Self::tile([p[0] + half[0], p[1] + half[1]], l) == centre;
        if same_tile {
            // Every tap in this tile, light constant: sum each plane's coverage.
            let mut cov = [0.0f32; MarkingColor::COUNT];
            for t in 0..n {
                let f2 = 2 * t + 1 - n;
                let pt = [p[0] + d[0] * f2 / 2, p[1] + d[1] * f2 / 2];
                let (i, wx, wy) = Self::texel(pt, l);
                for (c, &r) in cov.iter_mut().zip(&g.paint) {
                    if r != 0 {
                        *c += bilerp_u8(&self.raster.paint[r as usize - 1], i, wx, wy);
                    }
                }
            }
            let mut sum: f32 = cov.iter().sum();
            let nf = n as f32;
            if sum > nf {
                cov = cov.map(|c| c * nf / sum);
                sum = nf;
            }
            acc[0] = (nf - sum) * g.light_const;
            for (c, col) in cov.iter().zip(&self.colors) {
                for (a, x) in acc[1..].iter_mut().zip(col) {
                    *a += c * x * g.light_const;
                }
            }
        } else {
            for t in 0..n {
                // Tap centres at (t + 1/2) / n of the footprint's long axis.
                let f2 = 2 * t + 1 - n;
                let pt = [p[0] + d[0] * f2 / 2, p[1] + d[1] * f2 / 2];
                let tt = Self::tile(pt, l);
                let g = if tt == centre {
                    gi
                } else {
                    dir.get(tt.0, tt.1)
                };
                if g <= NEAR {
                    acc[0] += 1.0;
                } else {
                    let v = self.shade_group(&self.raster.groups[g as usize], pt, l);
                    for (a, x) in acc.iter_mut().zip(v) {
                        *a += x;
                    }
                }
            }
        }
        let inv = 1.0 / n as f32;
        let a = self.asphalt_at(al, p) * acc[0];
        quantise(
            [(a + acc[1]) * inv, (a + acc[2]) * inv, (a + acc[3]) * inv],
            f.ctx.brightness,
            f.ctx.bgr,
        )
    }

    /// Plain asphalt pixels `seg` (3 bytes each) from fixed point `p`
    /// stepping by `dp`, bytes straight from the frame's table.
    fn asphalt_run(
        &self,
        f: &Frame<'_>,
        al: &AsphaltLevel<'_>,
        p: [i64; 2],
        dp: [i64; 2],
        seg: &mut [u8],
    ) {
        if self.amp == 0.0 {
            seg.fill(f.lut[128]);
            return;
        }
        // Asphalt texels × 2^16 in u32, wrapping with the raster's period.
        let sh = al.shift - 16;
        let q = [p[0] + self.asphalt_origin[0], p[1] + self.asphalt_origin[1]];
        let (mut qx, mut qy) = ((q[0] >> sh) as u32, (q[1] >> sh) as u32);
        let (dx, dy) = ((dp[0] >> sh) as u32, (dp[1] >> sh) as u32);
        let lg = al.lg;
        let m = (1u32 << lg) - 1;
        let last = al.data.len() - 1;
        for o in seg.chunks_exact_mut(3) {
            let i = texel_index(((qx >> 16) & m) as usize, ((qy >> 16) & m) as usize, lg);
            let v = f.lut[(al.data[i & last] as u8).wrapping_add(128) as usize];
            o.copy_from_slice(&[v, v, v]);
            qx = qx.wrapping_add(dx);
            qy = qy.wrapping_add(dy);
        }
    }

    /// Pixels `out` (3 bytes each) from fixed point `p` stepping by `dp` at
    /// level `l`, cut at tile borders. Pixels whose footprint (its `taps`
    /// spread by `d`) reads no paint and no light change take the asphalt
    /// byte straight from the frame's table; the others the full shading.
    #[allow(clippy::too_many_arguments)]
    fn span(
        &self,
        f: &Frame<'_>,
        mut p: [i64; 2],
        dp: [i64; 2],
        d: [i64; 2],
        l: u32,
        taps: u8,
        out: &mut [u8],
    ) {
        let h = 1i64 << (FRAC - 1 + l);
        let shift = FRAC + TILE_SHIFT + l;
        let dir = &self.raster.levels[l as usize];
        let al = self.asphalt_level(l);
        let half = [
            d[0] * (i64::from(taps) - 1) / 2,
            d[1] * (i64::from(taps) - 1) / 2,
        ];
        let npx = out.len() / 3;
        let mut i = 0;
        while i < npx {
            let c = [p[0] - h, p[1] - h];
            let (tx, ty) = (c[0] >> shift, c[1] >> shift);
            let n = stay(c[0], dp[0], tx, shift)
                .min(stay(c[1], dp[1], ty, shift))
                .min(npx - i);
            let gi = dir.get(tx, ty);
            let seg = &mut out[3 * i..3 * (i + n)];
            if gi == 0 || (gi == NEAR && taps <= 1) {
                self.asphalt_run(f, &al, p, dp, seg);
                p = [p[0] + dp[0] * n as i64, p[1] + dp[1] * n as i64];
            } else if gi == NEAR {
                // The footprint's ends may reach a tile with paint.
                let plain_at = |t: (i64, i64)| t == (tx, ty) || dir.get(t.0, t.1) <= NEAR;
                for o in seg.chunks_exact_mut(3) {
                    let a = Self::tile([p[0] - half[0], p[1] - half[1]], l);
                    let b = Self::tile([p[0] + half[0], p[1] + half[1]], l);
                    let plain = plain_at(a)
                        && plain_at(b)
                        && (a.0 == b.0
                            || a.1 == b.1
                            || (plain_at((a.0, b.1)) && plain_at((b.0, a.1))));
                    if plain {
                        self.asphalt_run(f, &al, p, dp, o);
                    } else {
                        o.copy_from_slice(&self.pixel(f, &al, p, d, l, taps, gi));
                    }
                    p = [p[0] + dp[0], p[1] + dp[1]];
                }
            } else {
                let g = &self.raster.groups[gi as usize];
                for o in seg.chunks_exact_mut(3) {
                    if self.cells_clear(g, p, half, l, (tx, ty)) {
                        if g.plain_light == 1.0 {
                            self.asphalt_run(f, &al, p, dp, o);
                        } else {
                            let a = self.asphalt_at(&al, p) * g.plain_light;
                            o.copy_from_slice(&quantise([a; 3], f.ctx.brightness, false));
                        }
                    } else {
                        o.copy_from_slice(&self.pixel(f, &al, p, d, l, taps, gi));
                    }
                    p = [p[0] + dp[0], p[1] + dp[1]];
                }
            }
            i += n;
        }
    }

    /// Whether the footprint from `p − half` to `p + half` (level `l`) stays
    /// in tile `t` and covers only cells of group `g` without paint or light.
    #[inline]
    fn cells_clear(&self, g: &Group, p: [i64; 2], half: [i64; 2], l: u32, t: (i64, i64)) -> bool {
        let cell = |p: [i64; 2]| {
            let c = [(p[0] >> (FRAC - 1 + l)) - 1, (p[1] >> (FRAC - 1 + l)) - 1];
            // Tile and cell (2 × 2 texels) of the texel-centre coordinates.
            (
                (c[0] >> (TILE_SHIFT + 1), c[1] >> (TILE_SHIFT + 1)),
                ((c[0] >> 2) & 7, (c[1] >> 2) & 7),
            )
        };
        if half == [0, 0] {
            let (_, (cx, cy)) = cell(p);
            return g.occ >> (8 * cy + cx) & 1 == 0;
        }
        let (ta, (ax, ay)) = cell([p[0] - half[0], p[1] - half[1]]);
        let (tb, (bx, by)) = cell([p[0] + half[0], p[1] + half[1]]);
        if ta != t || tb != t {
            return false;
        }
        let (x0, x1, y0, y1) = (ax.min(bx), ax.max(bx), ay.min(by), ay.max(by));
        let cols = ((1u64 << (x1 + 1)) - 1) & !((1u64 << x0) - 1);
        let rows = (y0..=y1).fold(0u64, |m, y| m | (cols << (8 * y)));
        g.occ & rows == 0
    }

    /// Renders image row `v`.
    pub(super) fn row(&self, ctx: &FrameCtx, v: usize, rays: &[FastRay], row: &mut [u8]) {
        let r = &self.raster;
        let k = (FRAC as f64).exp2() / r.t0;
        let f = Frame {
            ctx,
            rot: [ctx.c * k, -ctx.s * k, ctx.s * k, ctx.c * k],
            b: [
                ((ctx.x - r.origin[0]) * k).round() as i64,
                ((ctx.y - r.origin[1]) * k).round() as i64,
            ],
            lut: &ctx.lut,
        };
        for run in self.plan.row(v) {
            match *run {
                Run::Fill { u0, u1, kind } => {
                    let rgb = match kind {
                        KIND_SKY => ctx.sky,
                        KIND_FAR => [self.gray; 3],
                        _ => [0.0; 3],
                    };
                    let px = quantise(rgb, ctx.brightness, ctx.bgr);
                    for o in row[3 * u0 as usize..3 * u1 as usize].chunks_exact_mut(3) {
                        o.copy_from_slice(&px);
                    }
                }
                Run::Pixels { u0, u1 } => {
                    for u in u0 as usize..u1 as usize {
                        let ray = &rays[u];
                        let g = f.fix(ray.g.map(f64::from));
                        let p = [g[0] + f.b[0], g[1] + f.b[1]];
                        let d = f.fix(ray.step.map(f64::from));
                        let l = u32::from(ray.level);
                        let (tx, ty) = Self::tile(p, l);
                        let gi = r.levels[l as usize].get(tx, ty);
                        let al = self.asphalt_level(l);
                        let px = self.pixel(&f, &al, p, d, l, ray.taps, gi);
                        row[3 * u..3 * u + 3].copy_from_slice(&px);
                    }
                }
                Run::Affine {
                    u0,
                    u1,
                    g0,
                    dg,
                    level,
                    taps,
                    step,
                } => {
                    let g = f.fix(g0);
                    let p = [g[0] + f.b[0], g[1] + f.b[1]];
                    let dp = f.fix(dg);
                    let ds = f.fix(step.map(f64::from));
                    let out = &mut row[3 * u0 as usize..3 * u1 as usize];
                    self.span(&f, p, dp, ds, u32::from(level), taps, out);
                }
            }
        }
    }
}

/// An RGB value times the brightness, rounded (half up) to u8 in the
/// output channel order.
#[inline]
pub(super) fn quantise(rgb: [f32; 3], brightness: f32, bgr: bool) -> [u8; 3] {
    // `as` saturates; NaN cannot occur.
    let q = rgb
        .map(|x| (x * brightness).clamp(0.0, 255.0) + 0.5)
        .map(|x| x as u8);
    if bgr {
        [q[2], q[1], q[0]]
    } else {
        q
    }
}

/// Bilinear coverage (0..1) in a paint tile at texel index `i` (of the
/// upper-left tap) with 8-bit weights.
#[inline]
fn bilerp_u8(t: &[u8; TILE_LEN], i: usize, wx: u32, wy: u32) -> f32 {
    let i = i.min(TILE_LEN - TS - 2);
    let (a, b) = (u32::from(t[i]), u32::from(t[i + 1]));
    let (c, d) = (u32::from(t[i + TS]), u32::from(t[i + TS + 1]));
    let top = a * (256 - wx) + b * wx;
    let bot = c * (256 - wx) + d * wx;
    (top * (256 - wy) + bot * wy) as f32 * (1.0 / (255.0 * 65536.0))
}

/// Bilinear value in a light tile.
#[inline]
fn bilerp_f32(t: &[f32; TILE_LEN], i: usize, wx: u32, wy: u32) -> f32 {
    let i = i.min(TILE_LEN - TS - 2);
    let (fx, fy) = (wx as f32 / 256.0, wy as f32 / 256.0);
    let top = t[i] + (t[i + 1] - t[i]) * fx;
    let bot = t[i + TS] + (t[i + TS + 1] - t[i + TS]) * fx;
    top + (bot - top) * fy
}
