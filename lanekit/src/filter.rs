//! Gaussian blur, binary threshold and morphology on 8-bit grey images, with
//! OpenCV semantics.
//!
//! - [`gaussian_kernel`] is `cv2.getGaussianKernel` (the fixed 3/5/7/9 tables
//!   for `sigma <= 0`, otherwise `exp(-x^2 / (2 sigma^2))` normalised, with
//!   `sigma = 0.3 ((k - 1) / 2 - 1) + 0.8` when `sigma <= 0`).
//! - [`gaussian_blur`] is `cv2.GaussianBlur` on `CV_8U` with the same `ksize`
//!   and `sigma` in both directions and `BORDER_REFLECT_101`: OpenCV's
//!   bit-exact 8-bit path quantises the kernel to 8 fractional bits (error
//!   diffusion, the centre tap absorbing the remainder so the taps sum to 256),
//!   sums exactly in integers and rounds once,
//!   `out = (sum_v ky sum_h kx src + 2^15) >> 16`. This module does the same.
//!   The sum is exact, so the order of the two passes does not matter; the
//!   vertical pass runs first here, into one row of scratch.
//! - [`threshold_binary`] is `cv2.threshold(.., THRESH_BINARY)` with
//!   `maxval = 255`: `p > t -> 255`, else `0`.
//! - [`erode`], [`dilate`], [`open`], [`close`] are `cv2.erode` /
//!   `cv2.dilate` / `cv2.morphologyEx(MORPH_OPEN / MORPH_CLOSE)` with a
//!   `k x k` rectangle of ones, anchor at the centre and OpenCV's default
//!   border (pixels outside the image are ignored: `+inf` for erosion, `-inf`
//!   for dilation). A rectangle is separable, so each is a 1-D running
//!   min / max along rows (van Herk / Gil-Werman for `k > 15`, a
//!   vectorised direct min for `k <= 15`) followed by one along columns.
//!
//! Kernel sizes are odd, at least 1 (`1` is the identity) and at most
//! [`MAX_KSIZE`]; anything else is [`LaneError::InvalidConfig`]. The `_into`
//! variants allocate nothing once their [`FilterScratch`] has grown to the
//! image size (first call).
//! A 0x0 image gives a 0x0 output.

use image::GrayImage;

use crate::color::{channel_into, ColorChannel};
use crate::contrast::{local_background_into, passes_table, LocalContrast};
use crate::{ChannelOrder, LaneError};

/// Largest accepted kernel size (pixels) for the blur and the morphology.
pub const MAX_KSIZE: usize = 4095;

/// Number of fractional bits of OpenCV's 8-bit Gaussian kernel (`ufixedpoint16`).
pub const GAUSSIAN_FRACTION_BITS: u32 = 8;

/// Reusable buffers for the `_into` filters (grown on first use, then reused
/// without allocation as long as the image size and kernel do not grow).
#[derive(Debug, Clone, Default)]
pub struct FilterScratch {
    /// Cached fixed-point kernel and the `(ksize, sigma bits)` it is for.
    kernel: Vec<u32>,
    kernel_key: Option<(usize, u64)>,
    /// One row of the vertical pass, padded by `ksize / 2` on both sides.
    row: Vec<u16>,
    /// Horizontal-pass accumulator, one row.
    acc: Vec<u32>,
    /// Padded line for the 1-D running min / max.
    line: Vec<u8>,
    /// van Herk / Gil-Werman prefix and suffix buffers.
    g: Vec<u8>,
    h: Vec<u8>,
    /// Two full-image intermediates for the separable morphology.
    img_a: Vec<u8>,
    img_b: Vec<u8>,
    /// Channel planes for [`ThresholdConfig::apply_into`].
    plane_a: GrayImage,
    plane_b: GrayImage,
    /// The intermediate of [`crate::contrast::local_background_into`].
    pub(crate) local: GrayImage,
}

impl FilterScratch {
    /// Empty scratch; buffers grow on first use.
    pub fn new() -> Self {
        Self::default()
    }
}

fn check_ksize(what: &str, ksize: usize) -> Result<(), LaneError> {
    if ksize % 2 != 1 {
        return Err(LaneError::InvalidConfig(format!(
            "{what}: kernel size must be odd and >= 1, got {ksize}"
        )));
    }
    if ksize > MAX_KSIZE {
        return Err(LaneError::InvalidConfig(format!(
            "{what}: kernel size {ksize} is larger than {MAX_KSIZE}"
        )));
    }
    Ok(())
}

fn check_sigma(sigma: f64) -> Result<(), LaneError> {
    if !sigma.is_finite() {
        return Err(LaneError::InvalidConfig(format!(
            "gaussian: sigma must be finite, got {sigma}"
        )));
    }
    Ok(())
}

fn check_same_size(what: &str, a: &GrayImage, b: &GrayImage) -> Result<(), LaneError> {
    if a.dimensions() != b.dimensions() {
        return Err(LaneError::BadImage(format!(
            "{what}: output is {:?}, input is {:?}",
            b.dimensions(),
            a.dimensions()
        )));
    }
    Ok(())
}

/// OpenCV's fixed small kernels for `sigma <= 0`.
fn small_table(ksize: usize) -> Option<&'static [f64]> {
    match ksize {
        1 => Some(&[1.0]),
        3 => Some(&[0.25, 0.5, 0.25]),
        5 => Some(&[0.0625, 0.25, 0.375, 0.25, 0.0625]),
        7 => Some(&[
            0.03125, 0.109375, 0.21875, 0.28125, 0.21875, 0.109375, 0.03125,
        ]),
        9 => Some(&[
            4.0 / 256.0,
            13.0 / 256.0,
            30.0 / 256.0,
            51.0 / 256.0,
            60.0 / 256.0,
            51.0 / 256.0,
            30.0 / 256.0,
            13.0 / 256.0,
            4.0 / 256.0,
        ]),
        _ => None,
    }
}

/// Tap `i` (`0..ksize`) of the Gaussian kernel, following OpenCV's
/// `getGaussianKernelBitExact`: `t_i = exp(x^2 (-0.125 / sigma^2))` with
/// `x = 2 i - (k - 1)`, centre tap `1`, every tap times `1 / sum`.
/// `norm = (scale2x, 1 / sum)` comes from [`gaussian_norm`] (computed once
/// per kernel).
fn gaussian_tap(ksize: usize, sigma: f64, norm: (f64, f64), i: usize) -> f64 {
    if sigma <= 0.0 {
        if let Some(t) = small_table(ksize) {
            return t[i];
        }
    }
    let (scale2x, mul1) = norm;
    let n2 = (ksize - 1) / 2;
    let j = if i > n2 { ksize - 1 - i } else { i };
    if j == n2 {
        return mul1;
    }
    let x = 2.0 * j as f64 + 1.0 - ksize as f64;
    (x * x * scale2x).exp() * mul1
}

/// `(scale2x, 1 / sum)` of OpenCV's bit-exact Gaussian kernel (odd `ksize`).
fn gaussian_norm(ksize: usize, sigma: f64) -> (f64, f64) {
    let sigma_x = if sigma > 0.0 {
        sigma
    } else {
        (ksize as f64).mul_add(0.15, 0.35)
    };
    let scale2x = -0.125 / (sigma_x * sigma_x);
    let n2 = (ksize - 1) / 2;
    let mut sum = 0.0;
    for j in 0..n2 {
        let x = 2.0 * j as f64 + 1.0 - ksize as f64;
        sum += (x * x * scale2x).exp();
    }
    sum *= 2.0;
    sum += 1.0;
    (scale2x, 1.0 / sum)
}

/// The 1-D Gaussian kernel of `ksize` taps, `cv2.getGaussianKernel(ksize,
/// sigma)`: sums to 1, symmetric. `sigma <= 0` uses OpenCV's default
/// `0.3 ((ksize - 1) / 2 - 1) + 0.8` (in pixels) and, for `ksize` 1, 3, 5, 7, 9,
/// OpenCV's fixed tables (9: `[4, 13, 30, 51, 60, 51, 30, 13, 4] / 256`) (`ksize 5 = [1, 4, 6, 4, 1] / 16`).
///
/// Errors: even or zero `ksize`, non-finite `sigma` → [`LaneError::InvalidConfig`].
///
/// ```
/// use lanekit::filter::gaussian_kernel;
/// let k = gaussian_kernel(5, 0.0).unwrap();
/// assert_eq!(k, [1.0, 4.0, 6.0, 4.0, 1.0].map(|v| v / 16.0));
/// assert!(gaussian_kernel(4, 0.0).is_err());
/// ```
pub fn gaussian_kernel(ksize: usize, sigma: f64) -> Result<Vec<f64>, LaneError> {
    check_ksize("gaussian_kernel", ksize)?;
    check_sigma(sigma)?;
    let norm = gaussian_norm(ksize, sigma);
    Ok((0..ksize)
        .map(|i| gaussian_tap(ksize, sigma, norm, i))
        .collect())
}

/// Fills `out` with the 8-bit fixed-point kernel OpenCV uses for `CV_8U`
/// (`getGaussianKernelFixedPoint_ED`, 8 fractional bits, taps sum to 256).
fn fill_fixed_kernel(ksize: usize, sigma: f64, out: &mut Vec<u32>) {
    out.clear();
    out.resize(ksize, 0);
    let mult = (1u64 << GAUSSIAN_FRACTION_BITS) as f64;
    let n2 = ksize / 2;
    let norm = gaussian_norm(ksize, sigma);
    let mut err = 0.0f64;
    let mut sum: i64 = 0;
    for i in 0..n2 {
        let adj = gaussian_tap(ksize, sigma, norm, i) * mult + err;
        let v0 = adj.round_ties_even();
        err = adj - v0;
        let v = v0.max(0.0) as u32;
        out[i] = v;
        out[ksize - 1 - i] = v;
        sum += v as i64;
    }
    let centre = (1i64 << GAUSSIAN_FRACTION_BITS) - 2 * sum;
    out[n2] = centre.max(0) as u32;
}

/// OpenCV's 8-bit fixed-point Gaussian kernel (8 fractional bits; the taps
/// sum to 256), the one [`gaussian_blur`] convolves with.
///
/// Errors: as [`gaussian_kernel`].
pub fn gaussian_kernel_fixed(ksize: usize, sigma: f64) -> Result<Vec<u32>, LaneError> {
    check_ksize("gaussian_kernel_fixed", ksize)?;
    check_sigma(sigma)?;
    let mut k = Vec::new();
    fill_fixed_kernel(ksize, sigma, &mut k);
    Ok(k)
}

/// `BORDER_REFLECT_101` index (`gfedcb|abcdefgh|gfedcba`) of `p` in `0..len`.
#[inline]
fn reflect101(mut p: isize, len: usize) -> usize {
    let len = len as isize;
    if len <= 1 {
        return 0;
    }
    while p < 0 || p >= len {
        if p < 0 {
            p = -p;
        } else {
            p = 2 * len - 2 - p;
        }
    }
    p as usize
}

/// Gaussian blur of `img`, `cv2.GaussianBlur(img, (ksize, ksize), sigma)`
/// (`BORDER_REFLECT_101`, OpenCV's bit-exact 8-bit rounding). `sigma` is in
/// pixels; `sigma <= 0` derives it from `ksize` as OpenCV does.
///
/// Errors: even or zero `ksize`, non-finite `sigma` → [`LaneError::InvalidConfig`].
pub fn gaussian_blur(img: &GrayImage, ksize: usize, sigma: f64) -> Result<GrayImage, LaneError> {
    let mut out = GrayImage::new(img.width(), img.height());
    let mut scratch = FilterScratch::new();
    gaussian_blur_into(img, ksize, sigma, &mut scratch, &mut out)?;
    Ok(out)
}

/// [`gaussian_blur`] into `out` (same size as `img`), allocating nothing once
/// `scratch` has grown (the fixed-point kernel is cached in `scratch`).
///
/// Errors: bad `ksize` / `sigma` → [`LaneError::InvalidConfig`]; `out` of
/// another size → [`LaneError::BadImage`].
pub fn gaussian_blur_into(
    img: &GrayImage,
    ksize: usize,
    sigma: f64,
    scratch: &mut FilterScratch,
    out: &mut GrayImage,
) -> Result<(), LaneError> {
    check_ksize("gaussian_blur", ksize)?;
    check_sigma(sigma)?;
    check_same_size("gaussian_blur_into", img, out)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Ok(());
    }
    let key = (ksize, sigma.to_bits());
    if scratch.kernel_key != Some(key) {
        fill_fixed_kernel(ksize, sigma, &mut scratch.kernel);
        scratch.kernel_key = Some(key);
    }
    let k = &scratch.kernel;
    let src = img.as_raw();
    let dst: &mut [u8] = out;
    // Every tap a multiple of 16 (ksize 1, 3 and 5 with OpenCV's default
    // sigma): the same sums, exact in 16 bits.
    if blur_u16(src, w, h, k, &mut scratch.row, dst) {
        return Ok(());
    }
    let r = ksize / 2;
    let row = &mut scratch.row;
    row.clear();
    row.resize(w + 2 * r, 0);
    let acc = &mut scratch.acc;
    acc.clear();
    acc.resize(w, 0);
    for y in 0..h {
        // Vertical pass into row[r..r + w] in u16: exact, the taps sum to 256
        // so every partial sum is <= 255 * 256 = 65280.
        {
            let mid = &mut row[r..r + w];
            mid.iter_mut().for_each(|v| *v = 0);
            for (j, &kj) in k.iter().enumerate() {
                if kj == 0 {
                    continue;
                }
                let kj = kj as u16;
                let sy = reflect101(y as isize + j as isize - r as isize, h);
                let srow = &src[sy * w..sy * w + w];
                for (m, &s) in mid.iter_mut().zip(srow) {
                    *m += kj * s as u16;
                }
            }
        }
        // Reflect-101 padding of the row.
        for i in 0..r {
            let left = reflect101(-(i as isize) - 1, w);
            row[r - 1 - i] = row[r + left];
            let right = reflect101((w + i) as isize, w);
            row[r + w + i] = row[r + right];
        }
        // Horizontal pass (tap-major so it vectorises) and the single rounding.
        acc.iter_mut().for_each(|a| *a = 1 << 15);
        for (i, &ki) in k.iter().enumerate() {
            if ki == 0 {
                continue;
            }
            for (a, &t) in acc.iter_mut().zip(&row[i..i + w]) {
                *a += ki * t as u32;
            }
        }
        let drow = &mut dst[y * w..y * w + w];
        for (d, &a) in drow.iter_mut().zip(acc.iter()) {
            *d = (a >> 16).min(255) as u8;
        }
    }
    Ok(())
}

/// The 16-bit form of the blur for kernels whose taps are all multiples of
/// `g = 256 / S` with `S <= 16` (the reduced taps `k / g` sum to `S`): the
/// vertical sums stay below `255 S` and the horizontal ones below
/// `255 S² <= 65280`, so both passes are exact in `u16`, and OpenCV's
/// rounding `(Σ k k p + 2^15) >> 16 = (g² T + 2^15) >> 16` with
/// `T = Σ (k/g)(k/g) p` is `(T + S²/2) >> log2(S²)`. Twice the lanes of the
/// 32-bit path per vector. Returns false (nothing written) for other kernels.
fn blur_u16(src: &[u8], w: usize, h: usize, k: &[u32], row: &mut Vec<u16>, dst: &mut [u8]) -> bool {
    let total: u32 = k.iter().sum();
    let g = k.iter().fold(256u32, |g, &t| {
        if t == 0 {
            g
        } else {
            g.min(1 << t.trailing_zeros())
        }
    });
    if total != 256 || 256 / g > 16 {
        return false;
    }
    let s = 256 / g;
    let shift = 2 * s.trailing_zeros();
    let reduced = |i: usize| (k[i] / g) as u16;
    match k.len() {
        1 => dst.copy_from_slice(&src[..w * h]),
        3 => blur_u16_k::<3>(src, w, h, [0, 1, 2].map(reduced), shift, row, dst),
        5 => blur_u16_k::<5>(src, w, h, [0, 1, 2, 3, 4].map(reduced), shift, row, dst),
        _ => return false,
    }
    true
}

/// [`blur_u16`] for a kernel of `K` taps, tap-major so every pass is one
/// vectorised sweep over a row (`row` holds the padded vertical sums, then
/// the horizontal accumulator).
fn blur_u16_k<const K: usize>(
    src: &[u8],
    w: usize,
    h: usize,
    k: [u16; K],
    shift: u32,
    row: &mut Vec<u16>,
    dst: &mut [u8],
) {
    let r = K / 2;
    row.clear();
    row.resize(2 * w + 2 * r, 0);
    let (mid, acc) = row.split_at_mut(w + 2 * r);
    let half = (1u16 << shift) >> 1;
    for y in 0..h {
        {
            let m = &mut mid[r..r + w];
            for (j, &kj) in k.iter().enumerate() {
                let sy = reflect101(y as isize + j as isize - r as isize, h);
                let srow = &src[sy * w..sy * w + w];
                if j == 0 {
                    for (m, &s) in m.iter_mut().zip(srow) {
                        *m = kj * u16::from(s);
                    }
                } else {
                    for (m, &s) in m.iter_mut().zip(srow) {
                        *m += kj * u16::from(s);
                    }
                }
            }
        }
        for i in 0..r {
            let left = reflect101(-(i as isize) - 1, w);
            mid[r - 1 - i] = mid[r + left];
            let right = reflect101((w + i) as isize, w);
            mid[r + w + i] = mid[r + right];
        }
        acc.iter_mut().for_each(|a| *a = half);
        for (i, &ki) in k.iter().enumerate() {
            for (a, &t) in acc.iter_mut().zip(&mid[i..i + w]) {
                *a += ki * t;
            }
        }
        for (d, &a) in dst[y * w..y * w + w].iter_mut().zip(acc.iter()) {
            *d = (a >> shift) as u8;
        }
    }
}

/// Binary threshold, `cv2.threshold(img, thresh, 255, THRESH_BINARY)`:
/// `p > thresh → 255`, else `0` (so `p == thresh → 0`).
///
/// ```
/// use image::GrayImage;
/// use lanekit::filter::threshold_binary;
/// let img = GrayImage::from_raw(3, 1, vec![29, 30, 31]).unwrap();
/// assert_eq!(threshold_binary(&img, 30).into_raw(), vec![0, 0, 255]);
/// ```
pub fn threshold_binary(img: &GrayImage, thresh: u8) -> GrayImage {
    let mut out = img.clone();
    threshold_binary_mut(&mut out, thresh);
    out
}

/// [`threshold_binary`] in place.
pub fn threshold_binary_mut(img: &mut GrayImage, thresh: u8) {
    let d: &mut [u8] = img;
    for p in d.iter_mut() {
        *p = if *p > thresh { 255 } else { 0 };
    }
}

/// [`threshold_binary`] into `out` (same size as `img`), allocating nothing.
///
/// Errors: `out` of another size → [`LaneError::BadImage`].
pub fn threshold_binary_into(
    img: &GrayImage,
    thresh: u8,
    out: &mut GrayImage,
) -> Result<(), LaneError> {
    check_same_size("threshold_binary_into", img, out)?;
    let d: &mut [u8] = out;
    for (o, &p) in d.iter_mut().zip(img.as_raw()) {
        *o = if p > thresh { 255 } else { 0 };
    }
    Ok(())
}

/// 1-D running min (`is_min`) or max of `src` over windows `[x - a, x - a + k - 1]`
/// clipped to the line (outside ignored), into `dst`.
fn line_minmax(
    src: &[u8],
    k: usize,
    is_min: bool,
    line: &mut Vec<u8>,
    g: &mut Vec<u8>,
    h: &mut Vec<u8>,
    dst: &mut [u8],
) {
    let n = src.len();
    let a = k / 2;
    let ident = if is_min { 255u8 } else { 0u8 };
    let len = n + k - 1;
    line.clear();
    line.resize(len, ident);
    line[a..a + n].copy_from_slice(src);
    let op = |x: u8, y: u8| if is_min { x.min(y) } else { x.max(y) };
    if k <= 15 {
        dst.copy_from_slice(&line[0..n]);
        for i in 1..k {
            let shifted = &line[i..i + n];
            if is_min {
                for (d, &s) in dst.iter_mut().zip(shifted) {
                    *d = (*d).min(s);
                }
            } else {
                for (d, &s) in dst.iter_mut().zip(shifted) {
                    *d = (*d).max(s);
                }
            }
        }
        return;
    }
    // van Herk / Gil-Werman: running min / max forward within blocks of k
    // (g) and backward within the same blocks (h); then each window is
    // op(h[x], g[x + k - 1]): 3 ops per sample whatever k.
    g.clear();
    g.resize(len, ident);
    h.clear();
    h.resize(len, ident);
    for ((gb, hb), lb) in g.chunks_mut(k).zip(h.chunks_mut(k)).zip(line.chunks(k)) {
        let mut acc = ident;
        for (gv, &v) in gb.iter_mut().zip(lb) {
            acc = op(acc, v);
            *gv = acc;
        }
        let mut acc = ident;
        for (hv, &v) in hb.iter_mut().zip(lb).rev() {
            acc = op(acc, v);
            *hv = acc;
        }
    }
    for ((d, &hv), &gv) in dst.iter_mut().zip(h.iter()).zip(&g[k - 1..]) {
        *d = op(hv, gv);
    }
}

/// Separable `k x k` min or max of `src` (`w x h`) into `dst`, via `tmp`.
#[allow(clippy::too_many_arguments)]
fn morph_sep(
    src: &[u8],
    w: usize,
    hgt: usize,
    k: usize,
    is_min: bool,
    tmp: &mut [u8],
    line: &mut Vec<u8>,
    g: &mut Vec<u8>,
    h: &mut Vec<u8>,
    dst: &mut [u8],
) {
    if k == 1 {
        dst.copy_from_slice(src);
        return;
    }
    for y in 0..hgt {
        line_minmax(
            &src[y * w..y * w + w],
            k,
            is_min,
            line,
            g,
            h,
            &mut tmp[y * w..y * w + w],
        );
    }
    let a = k / 2;
    for y in 0..hgt {
        let lo = y.saturating_sub(a);
        let hi = (y + k - 1 - a).min(hgt - 1);
        let drow = &mut dst[y * w..y * w + w];
        drow.copy_from_slice(&tmp[lo * w..lo * w + w]);
        for yy in lo + 1..=hi {
            let srow = &tmp[yy * w..yy * w + w];
            if is_min {
                for (d, &s) in drow.iter_mut().zip(srow) {
                    *d = (*d).min(s);
                }
            } else {
                for (d, &s) in drow.iter_mut().zip(srow) {
                    *d = (*d).max(s);
                }
            }
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum MorphOp {
    Erode,
    Dilate,
    Open,
    Close,
}

fn morph_into(
    what: &str,
    op: MorphOp,
    img: &GrayImage,
    k: usize,
    scratch: &mut FilterScratch,
    out: &mut GrayImage,
) -> Result<(), LaneError> {
    check_ksize(what, k)?;
    check_same_size(what, img, out)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Ok(());
    }
    let n = w * h;
    let FilterScratch {
        line,
        g,
        h: hb,
        img_a,
        img_b,
        ..
    } = scratch;
    img_a.resize(n, 0);
    img_b.resize(n, 0);
    let src = img.as_raw();
    let dst: &mut [u8] = out;
    match op {
        MorphOp::Erode | MorphOp::Dilate => {
            morph_sep(src, w, h, k, op == MorphOp::Erode, img_a, line, g, hb, dst);
        }
        MorphOp::Open | MorphOp::Close => {
            let first_min = op == MorphOp::Open;
            morph_sep(src, w, h, k, first_min, img_a, line, g, hb, img_b);
            morph_sep(img_b, w, h, k, !first_min, img_a, line, g, hb, dst);
        }
    }
    Ok(())
}

/// Erosion with a `k x k` rectangle (`cv2.erode(img, ones((k, k)))`): the
/// minimum over the window, pixels outside the image ignored.
///
/// Errors: even or zero `k` → [`LaneError::InvalidConfig`].
pub fn erode(img: &GrayImage, k: usize) -> Result<GrayImage, LaneError> {
    let mut out = GrayImage::new(img.width(), img.height());
    erode_into(img, k, &mut FilterScratch::new(), &mut out)?;
    Ok(out)
}

/// Dilation with a `k x k` rectangle (`cv2.dilate(img, ones((k, k)))`): the
/// maximum over the window, pixels outside the image ignored.
///
/// Errors: even or zero `k` → [`LaneError::InvalidConfig`].
pub fn dilate(img: &GrayImage, k: usize) -> Result<GrayImage, LaneError> {
    let mut out = GrayImage::new(img.width(), img.height());
    dilate_into(img, k, &mut FilterScratch::new(), &mut out)?;
    Ok(out)
}

/// Opening (erosion then dilation) with a `k x k` rectangle,
/// `cv2.morphologyEx(img, MORPH_OPEN, ones((k, k)))`: removes bright blobs
/// that do not contain a `k x k` square.
///
/// Errors: even or zero `k` → [`LaneError::InvalidConfig`].
pub fn open(img: &GrayImage, k: usize) -> Result<GrayImage, LaneError> {
    let mut out = GrayImage::new(img.width(), img.height());
    open_into(img, k, &mut FilterScratch::new(), &mut out)?;
    Ok(out)
}

/// Closing (dilation then erosion) with a `k x k` rectangle,
/// `cv2.morphologyEx(img, MORPH_CLOSE, ones((k, k)))`.
///
/// Errors: even or zero `k` → [`LaneError::InvalidConfig`].
pub fn close(img: &GrayImage, k: usize) -> Result<GrayImage, LaneError> {
    let mut out = GrayImage::new(img.width(), img.height());
    close_into(img, k, &mut FilterScratch::new(), &mut out)?;
    Ok(out)
}

/// [`erode`] into `out` (same size), no allocation once `scratch` has grown.
///
/// Errors: bad `k` → [`LaneError::InvalidConfig`]; other size → [`LaneError::BadImage`].
pub fn erode_into(
    img: &GrayImage,
    k: usize,
    scratch: &mut FilterScratch,
    out: &mut GrayImage,
) -> Result<(), LaneError> {
    morph_into("erode", MorphOp::Erode, img, k, scratch, out)
}

/// [`dilate`] into `out` (same size), no allocation once `scratch` has grown.
///
/// Errors: bad `k` → [`LaneError::InvalidConfig`]; other size → [`LaneError::BadImage`].
pub fn dilate_into(
    img: &GrayImage,
    k: usize,
    scratch: &mut FilterScratch,
    out: &mut GrayImage,
) -> Result<(), LaneError> {
    morph_into("dilate", MorphOp::Dilate, img, k, scratch, out)
}

/// [`open`] into `out` (same size), no allocation once `scratch` has grown.
///
/// Errors: bad `k` → [`LaneError::InvalidConfig`]; other size → [`LaneError::BadImage`].
pub fn open_into(
    img: &GrayImage,
    k: usize,
    scratch: &mut FilterScratch,
    out: &mut GrayImage,
) -> Result<(), LaneError> {
    morph_into("open", MorphOp::Open, img, k, scratch, out)
}

/// [`close`] into `out` (same size), no allocation once `scratch` has grown.
///
/// Errors: bad `k` → [`LaneError::InvalidConfig`]; other size → [`LaneError::BadImage`].
pub fn close_into(
    img: &GrayImage,
    k: usize,
    scratch: &mut FilterScratch,
    out: &mut GrayImage,
) -> Result<(), LaneError> {
    morph_into("close", MorphOp::Close, img, k, scratch, out)
}

/// How a second channel threshold is merged with the first in
/// [`ThresholdConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Combine {
    /// A pixel is marked when either channel is above its threshold.
    Or,
    /// A pixel is marked when both channels are above their thresholds.
    And,
}

/// An optional second channel test, merged with the main one before the opening.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SecondChannel {
    /// The channel.
    pub channel: ColorChannel,
    /// Marked when the (blurred) channel value is `> threshold` (0..=255).
    pub threshold: u8,
    /// How it is merged with the main test.
    pub combine: Combine,
}

/// Colour-to-binary stage: `channel → Gaussian blur → p > threshold →
/// opening`, optionally merged with a second channel test before the opening.
///
/// Defaults are camera/scene dependent (see the presets):
/// - [`ThresholdConfig::seed`]: the seed project's `HSV S > 30`, 5x5 blur, 5x5 opening;
/// - [`ThresholdConfig::monosim`]: the original authors' `HSV V > 30` with a 5x5 opening
///   (bright markings on a dark simulated floor);
/// - [`ThresholdConfig::udacity_daylight`]: real daylight highway photos, where
///   `S > 30` marks most of the road.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ThresholdConfig {
    /// The channel thresholded.
    pub channel: ColorChannel,
    /// Gaussian blur kernel size (odd, `1` = no blur), pixels.
    pub blur_ksize: usize,
    /// Gaussian sigma in pixels (`<= 0`: OpenCV's default for `blur_ksize`).
    pub blur_sigma: f64,
    /// Marked when the blurred channel value is `> threshold` (0..=255).
    pub threshold: u8,
    /// Opening kernel size (odd, `1` = no opening), pixels.
    pub open_ksize: usize,
    /// Optional second channel test, merged before the opening.
    pub second: Option<SecondChannel>,
    /// Optional local-contrast test (markings in shadow), OR-ed with the
    /// main threshold before the second channel is merged
    /// ([`crate::contrast`]). `None` in files saved without it.
    #[serde(default)]
    pub local: Option<LocalContrast>,
}

impl Default for ThresholdConfig {
    /// The seed configuration ([`ThresholdConfig::seed`]).
    fn default() -> Self {
        Self::seed()
    }
}

impl ThresholdConfig {
    /// The seed project's setting: HSV `S > 30`, 5x5 Gaussian (sigma from
    /// ksize), 5x5 opening.
    pub fn seed() -> Self {
        Self {
            channel: ColorChannel::HsvS,
            blur_ksize: 5,
            blur_sigma: 0.0,
            threshold: 30,
            open_ksize: 5,
            second: None,
            local: None,
        }
    }

    /// The original authors' monocular-simulator setting: HSV `V > 30`, 5x5
    /// Gaussian, 5x5 opening (white markings on a dark floor).
    pub fn monosim() -> Self {
        Self {
            channel: ColorChannel::HsvV,
            ..Self::seed()
        }
    }

    /// Real daylight highway photos at full resolution (Udacity
    /// `CarND-Advanced-Lane-Lines` 1280x720 / `CarND-LaneLines-P1` 960x540
    /// test images): HLS `S > 120` (yellow paint; grey asphalt has low HLS
    /// saturation) OR HLS `L > 200` (white paint), 5x5 Gaussian, 3x3 opening.
    ///
    /// Measured with OpenCV on the 14 committed test photos, lower 38 % of
    /// the frame: HSV `S > 30` (the seed) marks 25-85 % of it, HSV `V > 30`
    /// 90-100 %, this preset 1.0-8.4 %. Known limits: light concrete
    /// (`test1`, `test4`, `test5`) floods the mask if `L` goes below about
    /// 190 (14.5 % of `test1` at 180), and at `L > 200` thin or distant white
    /// dashes are only partly marked; a gradient (Sobel) test would be the
    /// next step and is not part of this module.
    pub fn udacity_daylight() -> Self {
        Self {
            channel: ColorChannel::HlsS,
            blur_ksize: 5,
            blur_sigma: 0.0,
            threshold: 120,
            open_ksize: 3,
            second: Some(SecondChannel {
                channel: ColorChannel::HlsL,
                threshold: 200,
                combine: Combine::Or,
            }),
            local: None,
        }
    }

    /// Checks the kernel sizes (odd, >= 1) and that sigma is finite.
    pub fn validate(&self) -> Result<(), LaneError> {
        check_ksize("ThresholdConfig.blur_ksize", self.blur_ksize)?;
        check_ksize("ThresholdConfig.open_ksize", self.open_ksize)?;
        if !self.blur_sigma.is_finite() {
            return Err(LaneError::InvalidConfig(format!(
                "ThresholdConfig.blur_sigma must be finite, got {}",
                self.blur_sigma
            )));
        }
        if let Some(lc) = &self.local {
            lc.validate()?;
        }
        Ok(())
    }

    /// Runs the stage on `img` (stored in `order`) into the binary mask `out`
    /// (0/255, same size), allocating nothing once `scratch` has grown.
    ///
    /// Errors: invalid config → [`LaneError::InvalidConfig`]; `out` of
    /// another size → [`LaneError::BadImage`].
    pub fn apply_into(
        &self,
        img: &image::RgbImage,
        order: ChannelOrder,
        scratch: &mut FilterScratch,
        out: &mut GrayImage,
    ) -> Result<(), LaneError> {
        self.validate()?;
        if img.dimensions() != out.dimensions() {
            return Err(LaneError::BadImage(format!(
                "ThresholdConfig::apply_into: output is {:?}, input is {:?}",
                out.dimensions(),
                img.dimensions()
            )));
        }
        let (w, h) = img.dimensions();
        let mut plane_a = std::mem::take(&mut scratch.plane_a);
        let mut plane_b = std::mem::take(&mut scratch.plane_b);
        if plane_a.dimensions() != (w, h) {
            plane_a = GrayImage::new(w, h);
        }
        if plane_b.dimensions() != (w, h) {
            plane_b = GrayImage::new(w, h);
        }
        let res = self.apply_planes(img, order, scratch, &mut plane_a, &mut plane_b, out);
        scratch.plane_a = plane_a;
        scratch.plane_b = plane_b;
        res
    }

    fn apply_planes(
        &self,
        img: &image::RgbImage,
        order: ChannelOrder,
        scratch: &mut FilterScratch,
        a: &mut GrayImage,
        b: &mut GrayImage,
        out: &mut GrayImage,
    ) -> Result<(), LaneError> {
        // Main test: channel -> blur -> threshold into `b`.
        channel_into(img, order, self.channel, a)?;
        gaussian_blur_into(a, self.blur_ksize, self.blur_sigma, scratch, b)?;
        match self.local {
            None => threshold_binary_mut(b, self.threshold),
            Some(lc) => {
                // The background into `out` (free until the second channel).
                local_background_into(a, b, self.blur_ksize, lc.ksize, scratch, out)?;
                let t = self.threshold;
                let bb: &mut [u8] = b;
                let lt = lc.table();
                let it = bb.iter_mut().zip(out.as_raw().iter().zip(a.as_raw()));
                for (m, (&bg, &raw)) in it {
                    *m = if *m > t || passes_table(&lt, *m, raw, bg) {
                        255
                    } else {
                        0
                    };
                }
            }
        }
        if let Some(sec) = self.second {
            channel_into(img, order, sec.channel, a)?;
            gaussian_blur_into(a, self.blur_ksize, self.blur_sigma, scratch, out)?;
            sec.merge_mut(b, out);
        }
        open_into(b, self.open_ksize, scratch, out)
    }
}

impl SecondChannel {
    /// Merges this test on the blurred second channel `blurred` into the
    /// main test's 0/255 `mask` (same size), by [`SecondChannel::combine`].
    pub(crate) fn merge_mut(&self, mask: &mut [u8], blurred: &[u8]) {
        for (m, &s) in mask.iter_mut().zip(blurred) {
            let second = s > self.threshold;
            let first = *m != 0;
            let v = match self.combine {
                Combine::Or => first || second,
                Combine::And => first && second,
            };
            *m = if v { 255 } else { 0 };
        }
    }
}
