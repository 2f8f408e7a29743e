//! Colour conversions with OpenCV 8-bit semantics.
//!
//! Every function takes a 3-channel 8-bit image ([`RgbImage`]) whose channel
//! order is given separately by [`ChannelOrder`] (OpenCV frames are BGR, the
//! `image` crate decodes RGB). Outputs follow OpenCV's 8-bit conventions
//! (`cv2.cvtColor` with `COLOR_BGR2HSV` / `COLOR_RGB2HSV`, `..2HLS`,
//! `..2GRAY`):
//!
//! - HSV: `H` in `0..=179` (2 degrees per level), `S` and `V` in `0..=255`.
//!   Computed in integer arithmetic with OpenCV's 12-bit division tables, so
//!   the result is bit-exact with OpenCV.
//! - HLS: `H` in `0..=180` (2 degrees per level; OpenCV can round a hue just
//!   below 360 degrees up to 180), `L` and `S` in `0..=255`. OpenCV computes
//!   HLS in `f32`; this module repeats the same `f32` operations (including
//!   the fused multiply-adds of OpenCV 5's vectorised path), bit-exact with
//!   OpenCV 5.1 on all 2^24 colours.
//! - Grey: `Y = (9798 R + 19235 G + 3735 B + 16384) >> 15` (BT.601 weights
//!   in 15-bit fixed point), bit-exact with OpenCV 5.1 on all 2^24 colours.
//!   (OpenCV 3/4's 14-bit `(4899 R + 9617 G + 1868 B + 8192) >> 14` differs
//!   by 1 level on 43 864 colours, about 0.26 %.)
//!
//! The per-pixel functions ([`channel_pixel`]) compute only the requested
//! channel (for example `HsvS` never computes the hue), which is what the
//! fused per-frame path of the pipeline uses.

use image::{GrayImage, RgbImage};

use crate::{ChannelOrder, LaneError};

/// One scalar channel that can be extracted from a colour pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ColorChannel {
    /// HSV hue, OpenCV 8-bit: `0..=179`, 2 degrees per level.
    HsvH,
    /// HSV saturation `round(255 (max - min) / max)`, `0..=255`.
    #[default]
    HsvS,
    /// HSV value `max(R, G, B)`, `0..=255`.
    HsvV,
    /// HLS hue, OpenCV 8-bit: `0..=180`, 2 degrees per level.
    HlsH,
    /// HLS lightness `round((max + min) / 2)`, `0..=255`.
    HlsL,
    /// HLS saturation, `0..=255`.
    HlsS,
    /// Grey level with OpenCV's `COLOR_BGR2GRAY` fixed-point weights, `0..=255`.
    Gray,
    /// The red channel, `0..=255`.
    Red,
    /// The green channel, `0..=255`.
    Green,
    /// The blue channel, `0..=255`.
    Blue,
}

/// Fixed-point shift of OpenCV's HSV division tables.
const HSV_SHIFT: u32 = 12;

/// `round(n / d)` with ties to even (what OpenCV's `cvRound` does on the
/// exactly representable double quotient); `d > 0`.
const fn div_round_half_even(n: i64, d: i64) -> i64 {
    let q = n / d;
    let r = n % d;
    if 2 * r > d || (2 * r == d && q % 2 == 1) {
        q + 1
    } else {
        q
    }
}

/// OpenCV `sdiv_table[i] = cvRound((255 << 12) / (1.0 i))`, `sdiv_table[0] = 0`.
const SDIV_TABLE: [i32; 256] = {
    let mut t = [0i32; 256];
    let mut i = 1;
    while i < 256 {
        t[i] = div_round_half_even(255 << HSV_SHIFT, i as i64) as i32;
        i += 1;
    }
    t
};

/// OpenCV `hdiv_table180[i] = cvRound((180 << 12) / (6.0 i))`, `hdiv_table180[0] = 0`.
const HDIV_TABLE180: [i32; 256] = {
    let mut t = [0i32; 256];
    let mut i = 1;
    while i < 256 {
        t[i] = div_round_half_even(180 << HSV_SHIFT, 6 * i as i64) as i32;
        i += 1;
    }
    t
};

/// `(r, g, b)` of a pixel stored in `order`.
#[inline(always)]
fn rgb_of(p: [u8; 3], order: ChannelOrder) -> (i32, i32, i32) {
    match order {
        ChannelOrder::Bgr => (p[2] as i32, p[1] as i32, p[0] as i32),
        ChannelOrder::Rgb => (p[0] as i32, p[1] as i32, p[2] as i32),
    }
}

/// HSV saturation from `(r, g, b)` (OpenCV integer table).
#[inline(always)]
fn hsv_s(r: i32, g: i32, b: i32) -> u8 {
    let v = r.max(g).max(b);
    let vmin = r.min(g).min(b);
    let diff = v - vmin;
    // `v as u8 as usize` < 256: no bounds check on the 256-entry table.
    ((diff * SDIV_TABLE[v as u8 as usize] + (1 << (HSV_SHIFT - 1))) >> HSV_SHIFT) as u8
}

/// HSV hue from `(r, g, b)` (OpenCV integer table, 180 range), branch-free
/// with OpenCV's masks: `v == r` wins over `v == g`.
#[inline(always)]
fn hsv_h(r: i32, g: i32, b: i32) -> u8 {
    let v = r.max(g).max(b);
    let vmin = r.min(g).min(b);
    let diff = v - vmin;
    let vr = -((v == r) as i32);
    let vg = -((v == g) as i32);
    let h = (vr & (g - b)) | (!vr & ((vg & (b - r + 2 * diff)) | (!vg & (r - g + 4 * diff))));
    let h = (h * HDIV_TABLE180[diff as u8 as usize] + (1 << (HSV_SHIFT - 1))) >> HSV_SHIFT;
    // h in -30..=150 here; negative hues wrap by 180 (OpenCV: h += h < 0 ? 180 : 0).
    (h + (180 & (h >> 31))) as u8
}

/// `saturate_cast<uchar>(float)`: round half to even, clamp to `0..=255`.
#[inline(always)]
fn sat_u8_f32(x: f32) -> u8 {
    // `round_ties_even` is what `cvRound` (lrintf, default rounding mode) does.
    let r = x.round_ties_even();
    if r.is_nan() || r <= 0.0 {
        0
    } else if r >= 255.0 {
        255
    } else {
        r as u8
    }
}

/// HLS `(h in degrees 0..360, l in 0..1, s in 0..1)` in `f32`, repeating
/// OpenCV 5's `RGB2HLS_f` (vectorised) operation by operation.
#[inline(always)]
fn hls_f32(r: i32, g: i32, b: i32) -> (f32, f32, f32) {
    const INV255: f32 = 1.0 / 255.0;
    let r = r as f32 * INV255;
    let g = g as f32 * INV255;
    let b = b as f32 * INV255;
    let mut vmax = r;
    let mut vmin = r;
    if vmax < g {
        vmax = g;
    }
    if vmax < b {
        vmax = b;
    }
    if vmin > g {
        vmin = g;
    }
    if vmin > b {
        vmin = b;
    }
    let mut diff = vmax - vmin;
    let l = (vmax + vmin) * 0.5;
    let mut h = 0.0f32;
    let mut s = 0.0f32;
    if diff > f32::EPSILON {
        s = if l < 0.5 {
            diff / (vmax + vmin)
        } else {
            diff / (2.0 - (vmax + vmin))
        };
        diff = 60.0 / diff;
        // OpenCV 5's vectorised path uses fused multiply-adds here; with
        // them the result is bit-exact on all 2^24 colours.
        h = if vmax == r {
            let t = (g - b) * diff;
            if t < 0.0 {
                (g - b).mul_add(diff, 360.0)
            } else {
                t
            }
        } else if vmax == g {
            (b - r).mul_add(diff, 120.0)
        } else {
            (r - g).mul_add(diff, 240.0)
        };
    }
    (h, l, s)
}

#[inline(always)]
fn hls_h(r: i32, g: i32, b: i32) -> u8 {
    sat_u8_f32(hls_f32(r, g, b).0 * 0.5)
}

/// HLS `L` and `S` depend only on `(max, min)` of the pixel: a 256 x 256
/// table of `[L, S]` (index `max * 256 + min`) filled once, on first use, with
/// the same `f32` computation as [`hls_f32`] (so it is exactly as accurate).
fn hls_ls_table() -> &'static [[u8; 2]] {
    static TABLE: std::sync::OnceLock<Vec<[u8; 2]>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = vec![[0u8; 2]; 256 * 256];
        for vmax in 0..256i32 {
            for vmin in 0..=vmax {
                let (_, l, s) = hls_f32(vmax, vmin, vmin);
                t[(vmax * 256 + vmin) as usize] = [sat_u8_f32(l * 255.0), sat_u8_f32(s * 255.0)];
            }
        }
        t
    })
}

#[inline(always)]
fn ls_index(r: i32, g: i32, b: i32) -> usize {
    (r.max(g).max(b) * 256 + r.min(g).min(b)) as usize
}

#[inline(always)]
fn hls_l(r: i32, g: i32, b: i32) -> u8 {
    hls_ls_table()[ls_index(r, g, b)][0]
}

#[inline(always)]
fn hls_s(r: i32, g: i32, b: i32) -> u8 {
    hls_ls_table()[ls_index(r, g, b)][1]
}

/// Grey level, OpenCV 5 `COLOR_BGR2GRAY` 8-bit fixed point (15 bits).
#[inline(always)]
fn gray(r: i32, g: i32, b: i32) -> u8 {
    ((r * 9798 + g * 19235 + b * 3735 + (1 << 14)) >> 15) as u8
}

/// The value of channel `ch` of one pixel `p` stored in `order`.
///
/// Same values as the image functions ([`to_hsv`], [`to_hls`], [`to_gray`])
/// but only the requested channel is computed. Never panics.
///
/// ```
/// use lanekit::color::{channel_pixel, ColorChannel};
/// use lanekit::ChannelOrder;
/// // Pure green (BGR storage): hue 120 degrees = 60 in OpenCV's 8-bit scale.
/// assert_eq!(channel_pixel([0, 255, 0], ChannelOrder::Bgr, ColorChannel::HsvH), 60);
/// // 255 (200 - 100) / 200 = 127.5; OpenCV's 12-bit table rounds it to 127.
/// assert_eq!(channel_pixel([100, 150, 200], ChannelOrder::Rgb, ColorChannel::HsvS), 127);
/// ```
#[inline]
pub fn channel_pixel(p: [u8; 3], order: ChannelOrder, ch: ColorChannel) -> u8 {
    let (r, g, b) = rgb_of(p, order);
    match ch {
        ColorChannel::HsvH => hsv_h(r, g, b),
        ColorChannel::HsvS => hsv_s(r, g, b),
        ColorChannel::HsvV => r.max(g).max(b) as u8,
        ColorChannel::HlsH => hls_h(r, g, b),
        ColorChannel::HlsL => hls_l(r, g, b),
        ColorChannel::HlsS => hls_s(r, g, b),
        ColorChannel::Gray => gray(r, g, b),
        ColorChannel::Red => r as u8,
        ColorChannel::Green => g as u8,
        ColorChannel::Blue => b as u8,
    }
}

/// Applies `f(r, g, b)` to every pixel of the packed 3-byte pixels `src`
/// (stored in `order`) into `dst` (one byte per pixel).
#[inline(always)]
fn map_gray<F: Fn(i32, i32, i32) -> u8>(src: &[u8], order: ChannelOrder, dst: &mut [u8], f: F) {
    match order {
        ChannelOrder::Bgr => {
            for (d, p) in dst.iter_mut().zip(src.chunks_exact(3)) {
                *d = f(p[2] as i32, p[1] as i32, p[0] as i32);
            }
        }
        ChannelOrder::Rgb => {
            for (d, p) in dst.iter_mut().zip(src.chunks_exact(3)) {
                *d = f(p[0] as i32, p[1] as i32, p[2] as i32);
            }
        }
    }
}

/// Channel `ch` of the packed 3-byte pixels `src` (stored in `order`) into
/// `dst`, one byte per pixel (as many as both hold): the body of
/// [`channel_into`], on slices so that the fused per-frame path can run it
/// on one bird's-eye row at a time.
pub(crate) fn channel_slice(src: &[u8], order: ChannelOrder, ch: ColorChannel, dst: &mut [u8]) {
    match ch {
        ColorChannel::HsvH => map_gray(src, order, dst, hsv_h),
        ColorChannel::HsvS => map_gray(src, order, dst, hsv_s),
        ColorChannel::HsvV => map_gray(src, order, dst, |r, g, b| r.max(g).max(b) as u8),
        ColorChannel::HlsH => map_gray(src, order, dst, hls_h),
        ColorChannel::HlsL => {
            let t = hls_ls_table();
            map_gray(src, order, dst, |r, g, b| t[ls_index(r, g, b)][0])
        }
        ColorChannel::HlsS => {
            let t = hls_ls_table();
            map_gray(src, order, dst, |r, g, b| t[ls_index(r, g, b)][1])
        }
        ColorChannel::Gray => map_gray(src, order, dst, gray),
        ColorChannel::Red => map_gray(src, order, dst, |r, _, _| r as u8),
        ColorChannel::Green => map_gray(src, order, dst, |_, g, _| g as u8),
        ColorChannel::Blue => map_gray(src, order, dst, |_, _, b| b as u8),
    }
}

/// Writes channel `ch` of `img` (stored in `order`) into `out`, allocating
/// nothing. `out` must have the size of `img`, otherwise
/// [`LaneError::BadImage`]. A 0x0 image gives a 0x0 output (nothing to do).
pub fn channel_into(
    img: &RgbImage,
    order: ChannelOrder,
    ch: ColorChannel,
    out: &mut GrayImage,
) -> Result<(), LaneError> {
    if img.dimensions() != out.dimensions() {
        return Err(LaneError::BadImage(format!(
            "channel_into: output is {:?}, input is {:?}",
            out.dimensions(),
            img.dimensions()
        )));
    }
    channel_slice(img.as_raw(), order, ch, out);
    Ok(())
}

/// Channel `ch` of `img` (stored in `order`) as a new grey image of the same
/// size (a 0x0 image gives a 0x0 image).
pub fn channel(img: &RgbImage, order: ChannelOrder, ch: ColorChannel) -> GrayImage {
    let mut out = GrayImage::new(img.width(), img.height());
    // Sizes match by construction, so this cannot fail.
    let _ = channel_into(img, order, ch, &mut out);
    out
}

/// Converts `img` (stored in `order`) to packed `H, S, V` (in that order,
/// whatever `order` is), bit-exact with OpenCV's 8-bit `COLOR_BGR2HSV` /
/// `COLOR_RGB2HSV`: `H` in `0..=179`, `S`, `V` in `0..=255`.
pub fn to_hsv(img: &RgbImage, order: ChannelOrder) -> RgbImage {
    let mut out = RgbImage::new(img.width(), img.height());
    // Sizes match by construction, so this cannot fail.
    let _ = to_hsv_into(img, order, &mut out);
    out
}

fn check_same_size3(what: &str, img: &RgbImage, out: &RgbImage) -> Result<(), LaneError> {
    if img.dimensions() != out.dimensions() {
        return Err(LaneError::BadImage(format!(
            "{what}: output is {:?}, input is {:?}",
            out.dimensions(),
            img.dimensions()
        )));
    }
    Ok(())
}

/// [`to_hsv`] into `out` (same size as `img`), allocating nothing.
///
/// Errors: `out` of another size → [`LaneError::BadImage`].
pub fn to_hsv_into(
    img: &RgbImage,
    order: ChannelOrder,
    out: &mut RgbImage,
) -> Result<(), LaneError> {
    check_same_size3("to_hsv_into", img, out)?;
    let dst: &mut [u8] = out;
    for (d, p) in dst.chunks_exact_mut(3).zip(img.as_raw().chunks_exact(3)) {
        let (r, g, b) = rgb_of([p[0], p[1], p[2]], order);
        d[0] = hsv_h(r, g, b);
        d[1] = hsv_s(r, g, b);
        d[2] = r.max(g).max(b) as u8;
    }
    Ok(())
}

/// Converts `img` (stored in `order`) to packed `H, L, S` (OpenCV's 8-bit
/// `COLOR_BGR2HLS` / `COLOR_RGB2HLS`): `H` in `0..=180`, `L`, `S` in `0..=255`.
pub fn to_hls(img: &RgbImage, order: ChannelOrder) -> RgbImage {
    let mut out = RgbImage::new(img.width(), img.height());
    // Sizes match by construction, so this cannot fail.
    let _ = to_hls_into(img, order, &mut out);
    out
}

/// [`to_hls`] into `out` (same size as `img`), allocating nothing (after the
/// one-time global `L`/`S` table).
///
/// Errors: `out` of another size → [`LaneError::BadImage`].
pub fn to_hls_into(
    img: &RgbImage,
    order: ChannelOrder,
    out: &mut RgbImage,
) -> Result<(), LaneError> {
    check_same_size3("to_hls_into", img, out)?;
    let t = hls_ls_table();
    let dst: &mut [u8] = out;
    for (d, p) in dst.chunks_exact_mut(3).zip(img.as_raw().chunks_exact(3)) {
        let (r, g, b) = rgb_of([p[0], p[1], p[2]], order);
        let ls = t[ls_index(r, g, b)];
        d[0] = hls_h(r, g, b);
        d[1] = ls[0];
        d[2] = ls[1];
    }
    Ok(())
}

/// Converts `img` (stored in `order`) to grey, bit-exact with OpenCV's 8-bit
/// `COLOR_BGR2GRAY` / `COLOR_RGB2GRAY`.
pub fn to_gray(img: &RgbImage, order: ChannelOrder) -> GrayImage {
    channel(img, order, ColorChannel::Gray)
}

/// Splits a 3-channel image into its three planes, in storage order
/// (`[c0, c1, c2]`, e.g. `[B, G, R]` for a BGR image, `[H, S, V]` for the
/// output of [`to_hsv`]); `cv2.split`.
pub fn split(img: &RgbImage) -> [GrayImage; 3] {
    let (w, h) = img.dimensions();
    let mut planes = [
        GrayImage::new(w, h),
        GrayImage::new(w, h),
        GrayImage::new(w, h),
    ];
    let [a, b, c] = &mut planes;
    let (a, b, c): (&mut [u8], &mut [u8], &mut [u8]) = (a, b, c);
    for (((p, x), y), z) in img
        .as_raw()
        .chunks_exact(3)
        .zip(a.iter_mut())
        .zip(b.iter_mut())
        .zip(c.iter_mut())
    {
        *x = p[0];
        *y = p[1];
        *z = p[2];
    }
    planes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_match_known_values() {
        // 255 * 4096 / 1 and 180 * 4096 / 6.
        assert_eq!(SDIV_TABLE[1], 1_044_480);
        assert_eq!(HDIV_TABLE180[1], 122_880);
        assert_eq!(SDIV_TABLE[0], 0);
        // round(1044480 / 255) = 4096.
        assert_eq!(SDIV_TABLE[255], 4096);
    }

    #[test]
    fn primaries() {
        let o = ChannelOrder::Rgb;
        assert_eq!(channel_pixel([255, 0, 0], o, ColorChannel::HsvH), 0);
        assert_eq!(channel_pixel([0, 255, 0], o, ColorChannel::HsvH), 60);
        assert_eq!(channel_pixel([0, 0, 255], o, ColorChannel::HsvH), 120);
        assert_eq!(
            channel_pixel([0, 0, 255], ChannelOrder::Bgr, ColorChannel::HsvH),
            0
        );
        assert_eq!(channel_pixel([10, 20, 30], o, ColorChannel::HsvV), 30);
        assert_eq!(channel_pixel([0, 0, 0], o, ColorChannel::HsvS), 0);
        assert_eq!(channel_pixel([255, 255, 255], o, ColorChannel::Gray), 255);
    }
}
