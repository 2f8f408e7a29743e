//! The fast renderer's per-pixel table, the texture ground's fast rows, the
//! exact reference renderer's rows (the analytic world per pixel), and the
//! sensor noise pass every renderer shares.

use super::analytic::{mix64, Mip, TexWorld};
use super::fast::quantise;
use super::table::{Ray, KIND_FAR, KIND_GROUND, KIND_SKY, KIND_VOID};

/// Most lookups along a pixel footprint's long axis: the footprint
/// anisotropy the fast renderer resolves (beyond it the texel grows).
const MAX_TAPS: f64 = 8.0;
/// A footprint of extent `e` reads the level whose texel is closest to
/// `e · 2^-LEVEL_BIAS` (0.6 e): bilinear reconstruction of box-averaged
/// texels of side T blurs like a box of side √3 T, so this matches the
/// reference's box filter over the footprint.
const LEVEL_BIAS: f64 = 0.75;

/// One pixel of the fast renderer's table.
#[derive(Clone, Copy, Debug)]
pub(super) struct FastRay {
    /// Ground point (vehicle frame, m).
    pub(super) g: [f32; 2],
    /// Step between taps along the footprint's long axis (vehicle frame, m).
    pub(super) step: [f32; 2],
    /// Pyramid level (paint, light and asphalt) or texture mip level.
    pub(super) level: u8,
    /// Lookups along the long axis (1 ..= MAX_TAPS).
    pub(super) taps: u8,
    /// KIND_* of the reference table.
    pub(super) kind: u8,
}

/// The fast table from the reference one. A ground pixel's footprint has
/// extents σ_min ≤ σ_max (the singular values of its Jacobian); it reads the
/// level whose texel (`t0 · 2^level` m) is closest in log scale to
/// `0.6 T` (see [`LEVEL_BIAS`]), `T = max(σ_min, σ_max / MAX_TAPS)`, at
/// `round(σ_max / T)` points spread evenly over its long axis (anisotropic
/// filtering; one point where the raster is magnified).
pub(super) fn fast_table(table: &[Ray], t0: f64, levels: usize) -> Vec<FastRay> {
    table
        .iter()
        .map(|r| {
            let (smin, smax) = (f64::from(r.sv[0]), f64::from(r.sv[1]));
            let ext = smin.max(smax / MAX_TAPS);
            let l = ((ext / t0).log2() - LEVEL_BIAS).round();
            let level = if l.is_finite() {
                l.clamp(0.0, levels.saturating_sub(1) as f64) as u8
            } else {
                0
            };
            // One tap per `ext` of the long axis (each tap's filter is about
            // `ext` wide, or √3 t0 where the raster is magnified).
            let taps = (smax / ext.max(1.7 * t0)).round().clamp(1.0, MAX_TAPS);
            let taps = if taps.is_finite() { taps } else { 1.0 };
            // Long axis: the major eigenvector of J Jᵀ.
            let j = r.j.map(f64::from);
            let (a, b, c, d) = (j[0], j[1], j[2], j[3]);
            let th = 0.5 * (2.0 * (a * b + c * d)).atan2(a * a + c * c - b * b - d * d);
            let len = smax / taps;
            FastRay {
                g: r.g,
                step: [(len * th.cos()) as f32, (len * th.sin()) as f32],
                level,
                taps: taps as u8,
                kind: r.kind,
            }
        })
        .collect()
}

/// The texture's level per pixel: the reference renderer's (from the footprint area).
pub(super) fn texture_table(table: &[Ray]) -> Vec<FastRay> {
    table
        .iter()
        .map(|r| FastRay {
            g: r.g,
            step: [0.0; 2],
            level: r.lod,
            taps: 1,
            kind: r.kind,
        })
        .collect()
}

/// Per-frame constants.
#[derive(Clone, Copy, Debug)]
pub(super) struct FrameCtx {
    pub(super) x: f64,
    pub(super) y: f64,
    pub(super) c: f64,
    pub(super) s: f64,
    pub(super) brightness: f32,
    pub(super) sky: [f32; 3],
    pub(super) bgr: bool,
    /// Plain asphalt output byte per noise value + 128 (fast procedural renderer).
    pub(super) lut: [u8; 256],
    /// Sensor noise std (grey levels) of the default renderer, 0 for none.
    pub(super) noise_std: f32,
    /// The default renderer's sensor noise hash of this frame.
    pub(super) noise_seed: u64,
}

#[inline]
fn put(px: &mut [u8], rgb: [f32; 3], bgr: bool) {
    px.copy_from_slice(&quantise(rgb, 1.0, bgr));
}

/// Bilinear RGB sample of a mip level at level coordinates × 256 (texel
/// centres at integers), clamped to the edge.
#[inline]
fn mip_sample(m: &Mip, qx: i64, qy: i64) -> [f32; 3] {
    let max_x = ((m.w - 1) as i64) << 8;
    let max_y = ((m.h - 1) as i64) << 8;
    let (qx, qy) = (qx.clamp(0, max_x), qy.clamp(0, max_y));
    let (c0, r0) = ((qx >> 8) as usize, (qy >> 8) as usize);
    let (c1, r1) = ((c0 + 1).min(m.w - 1), (r0 + 1).min(m.h - 1));
    let (wx, wy) = ((qx & 255) as u32, (qy & 255) as u32);
    let (i00, i10) = ((r0 * m.w + c0) * 3, (r0 * m.w + c1) * 3);
    let (i01, i11) = ((r1 * m.w + c0) * 3, (r1 * m.w + c1) * 3);
    let mut out = [0.0f32; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let px = |i: usize| u32::from(m.data[i + k]);
        let top = px(i00) * (256 - wx) + px(i10) * wx;
        let bot = px(i01) * (256 - wx) + px(i11) * wx;
        *o = (top * (256 - wy) + bot * wy) as f32 * (1.0 / 65536.0);
    }
    out
}

/// The fast renderer of a texture ground: one row.
pub(super) fn texture_row(tw: &TexWorld, ctx: &FrameCtx, rays: &[FastRay], row: &mut [u8]) {
    let k = tw.px_per_m * 256.0;
    let ys = tw.y_sign;
    let (a00, a01) = ((ctx.c * k) as f32, (-ctx.s * k) as f32);
    let (a10, a11) = ((ys * ctx.s * k) as f32, (ys * ctx.c * k) as f32);
    let bx = ((tw.origin[0] + ctx.x * tw.px_per_m) * 256.0).round() as i64;
    let by = ((tw.origin[1] + ys * ctx.y * tw.px_per_m) * 256.0).round() as i64;
    let (lim_x, lim_y) = (
        ((tw.size[0] - 0.5) * 256.0) as i64,
        ((tw.size[1] - 0.5) * 256.0) as i64,
    );
    let b = ctx.brightness;
    let sky = ctx.sky.map(|v| v * b);
    let mean = tw.mean.map(|v| v * b);
    for (ray, px) in rays.iter().zip(row.chunks_exact_mut(3)) {
        let rgb = match ray.kind {
            KIND_GROUND => {
                let p = [
                    (ray.g[0] * a00 + ray.g[1] * a01) as i64 + bx,
                    (ray.g[0] * a10 + ray.g[1] * a11) as i64 + by,
                ];
                if p[0] < -128 || p[1] < -128 || p[0] > lim_x || p[1] > lim_y {
                    mean
                } else {
                    let l = u32::from(ray.level).min(tw.mips.len() as u32 - 1);
                    let q = [((p[0] + 128) >> l) - 128, ((p[1] + 128) >> l) - 128];
                    let rgb = mip_sample(&tw.mips[l as usize], q[0], q[1]);
                    rgb.map(|v| v * b)
                }
            }
            KIND_FAR => mean,
            KIND_SKY => sky,
            _ => [0.0; 3],
        };
        put(px, rgb, ctx.bgr);
    }
}

/// The default (reference) renderer: the analytic world at every pixel,
/// row `v`, with its own sensor noise (a hash per pixel and frame added
/// before rounding; the fast renderer adds a precomputed table instead).
pub(super) fn reference_row(
    world: &super::analytic::World,
    ctx: &FrameCtx,
    v: usize,
    rays: &[Ray],
    row: &mut [u8],
) {
    use super::analytic::World;
    let w = rays.len();
    for (u, (ray, px)) in rays.iter().zip(row.chunks_exact_mut(3)).enumerate() {
        let rgb = match ray.kind {
            KIND_SKY => ctx.sky,
            KIND_VOID => [0.0; 3],
            _ => {
                let (gx, gy) = (f64::from(ray.g[0]), f64::from(ray.g[1]));
                let p = [
                    ctx.x + ctx.c * gx - ctx.s * gy,
                    ctx.y + ctx.s * gx + ctx.c * gy,
                ];
                match world {
                    World::Texture(t) => {
                        if ray.kind == KIND_FAR {
                            t.mean
                        } else {
                            t.shade(p, ray.lod)
                        }
                    }
                    World::Procedural(pw) => {
                        if ray.kind == KIND_FAR {
                            [pw.asphalt; 3]
                        } else {
                            let j = ray.j.map(f64::from);
                            let ju = [ctx.c * j[0] - ctx.s * j[1], ctx.s * j[0] + ctx.c * j[1]];
                            let jv = [ctx.c * j[2] - ctx.s * j[3], ctx.s * j[2] + ctx.c * j[3]];
                            pw.shade(p, ju, jv, ray.fp)
                        }
                    }
                }
            }
        };
        let mut val = rgb.map(|x| x * ctx.brightness);
        if ctx.noise_std > 0.0 {
            let idx = (v * w + u) as u64;
            let h1 = mix64(ctx.noise_seed ^ idx.wrapping_mul(0xD6E8_FEB8_6659_FD93));
            let h2 = mix64(h1 ^ 0xA076_1D64_78BD_642F);
            let bits = [h1, h1 >> 32, h2];
            for (vk, b) in val.iter_mut().zip(bits) {
                let sum = (b & 0xFF) + ((b >> 8) & 0xFF) + ((b >> 16) & 0xFF) + ((b >> 24) & 0xFF);
                // Irwin–Hall(4) of U{0..255}: mean 510, std 147.8.
                *vk += (sum as f32 - 510.0) * (ctx.noise_std / 147.80);
            }
        }
        put(px, val, ctx.bgr);
    }
}

/// The default renderer's sensor noise hash of frame `frame`.
pub(super) fn reference_noise_seed(seed: u64, frame: u64) -> u64 {
    mix64(seed ^ 0x5EED_0F5E_4501_u64).wrapping_add(mix64(frame))
}

/// Extra entries of the sensor noise table beyond one frame: the range of
/// the per-frame random offset into it.
const NOISE_SLACK: usize = 1 << 18;

/// The sensor noise table: `len` (one frame's bytes) + `NOISE_SLACK` values
/// `round(std · z)`, z an Irwin–Hall(4) approximation of a unit Gaussian
/// (bounded at ±3.46) hashed from the seed; a frame adds the values from a
/// random offset. Refilled in place when the std changes.
pub(super) fn fill_noise(table: &mut Vec<i16>, len: usize, seed: u64, std: f64) {
    table.resize(len + NOISE_SLACK, 0);
    let base = mix64(seed ^ 0x5EED_0F5E_4501_u64);
    for (i, v) in table.iter_mut().enumerate() {
        let h = mix64(base ^ (i as u64).wrapping_mul(0xD6E8_FEB8_6659_FD93));
        let sum = (h & 0xFF) + ((h >> 8) & 0xFF) + ((h >> 16) & 0xFF) + ((h >> 24) & 0xFF);
        // Irwin–Hall(4) of U{0..255}: mean 510, std 147.8.
        let z = (sum as f64 - 510.0) / 147.80;
        *v = (std * z).round() as i16;
    }
}

/// Adds frame `frame`'s sensor noise to `buf` (saturating).
pub(super) fn add_noise(buf: &mut [u8], table: &[i16], seed: u64, frame: u64) {
    if table.len() < buf.len() {
        return;
    }
    let slack = (table.len() - buf.len()) as u64;
    let off = (mix64(mix64(seed ^ 0x000F_F5E7) ^ frame) % slack.max(1)) as usize;
    let n = buf.len();
    for (o, &n) in buf.iter_mut().zip(&table[off..off + n]) {
        *o = (i16::from(*o) + n).clamp(0, 255) as u8;
    }
}
