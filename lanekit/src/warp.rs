//! Geometric image stages — resize, rotate, undistort, bird's-eye warp — and
//! the composed fixed-point lookup table that does them all in one gather.
//!
//! Every stage is an inverse map: each output pixel `(u, v)` (pixel centres at
//! integer coordinates) takes a bilinear sample of the source at a real-valued
//! position. [`RemapTable`] stores, per output pixel, the index of the top-left
//! source tap and four bilinear weights in fixed point (`2^-15`,
//! [`WEIGHT_BITS`]); applying it is integer arithmetic only and allocates nothing.
//!
//! The stage functions ([`resize`], [`rotate`], [`undistort`],
//! [`warp_perspective`], [`warp_birds_eye`]) build a one-off table and apply it
//! (they allocate; for notebooks and tests). [`GeometryChain::build_table`]
//! composes the whole chain into one table: each bird's-eye pixel maps back
//! through the warp inverse → undistorted pixel → distortion (the undistortion
//! remap samples the *distorted* image at `distort(p)`) → inverse rotation →
//! inverse resize (`src = (dst + 0.5) · scale − 0.5`). The composed result
//! differs from chaining the stage functions only by interpolation (one
//! bilinear sample instead of one per stage, so it is slightly sharper) and
//! within about one pixel of the borders of the intermediate images (where a
//! chained stage blends with its black constant border).
//!
//! Borders: resize replicates the edge (as `cv2.resize`); every other stage
//! uses a constant 0 border (`cv2.BORDER_CONSTANT`): a sample partly outside
//! the source blends with 0, a sample entirely outside is 0.
//!
//! ```
//! use lanekit::camera::CameraModel;
//! use lanekit::geometry::{BirdsEyeGrid, CameraMount};
//! use lanekit::warp::{BirdsEye, GeometryChain};
//!
//! // 1280x720 frames, resized to 640x480, metric bird's-eye of a 1:10 car camera.
//! let camera = CameraModel::pinhole(640, 480, 380.0, 380.0, 319.5, 239.5)?;
//! let chain = GeometryChain {
//!     resize: Some((640, 480)),
//!     rotate_deg: 0.0,
//!     undistort: None,
//!     birds_eye: BirdsEye::Mount { camera, mount: CameraMount::default(), grid: BirdsEyeGrid::default() },
//! };
//! let table = chain.build_table(1280, 720)?; // once per configuration
//! let frame = image::RgbImage::new(1280, 720);
//! let mut bev = image::RgbImage::new(table.width(), table.height());
//! table.remap_into(&frame, &mut bev)?; // per frame: one gather, no allocation
//! assert_eq!(bev.dimensions(), (120, 200)); // 1.2 m x 2 m at 100 px/m
//! // A frame of the wrong size is refused.
//! assert!(table.remap_into(&image::RgbImage::new(640, 480), &mut bev).is_err());
//! # Ok::<(), lanekit::LaneError>(())
//! ```

use crate::camera::CameraModel;
use crate::geometry::{rotation_matrix_2d, BirdsEyeGrid, CameraMount};
use crate::{ChannelOrder, LaneError};
// The image types of this module's API, re-exported so that callers (e.g.
// the Python bindings) need no direct `image` dependency.
pub use image::{GrayImage, ImageBuffer, Rgb, RgbImage};
use nalgebra::{Matrix3, Vector3};
use std::ops::Deref;

/// The 3×3 matrix type of the homographies taken by [`warp_perspective`] and
/// [`BirdsEye::Homography`] (re-exported so that callers, e.g. the Python
/// bindings, need no direct `nalgebra` dependency).
pub use nalgebra::Matrix3 as HomographyMatrix;

/// The seed's frame rotation, degrees counter-clockwise (set
/// [`GeometryChain::rotate_deg`] to it to reproduce the seed; the default chain
/// does not rotate).
pub const SEED_ROTATE_DEG: f64 = 10.0;

/// Decodes an image file (PNG or JPEG) into 8-bit 3-channel pixels in the
/// requested channel order: [`ChannelOrder::Bgr`] gives what `cv2.imread`
/// returns (up to JPEG decoder differences of a few levels: the `image`
/// crate's decoder is not libjpeg), [`ChannelOrder::Rgb`] what
/// `image::open(path)?.to_rgb8()` gives. Only regular files within the size
/// limits of [`crate::io::ImageLimits`] are read (see [`crate::io::read_image`]).
/// [`LaneError::Io`] when the file cannot be read or decoded,
/// [`LaneError::BadImage`] for an empty or too large image.
pub fn read_image(
    path: impl AsRef<std::path::Path>,
    order: ChannelOrder,
) -> Result<RgbImage, LaneError> {
    crate::io::read_image(path, order)
}

/// Swaps channels 0 and 2 in place (RGB ↔ BGR).
pub fn swap_red_blue_mut(img: &mut RgbImage) {
    for p in img.pixels_mut() {
        p.0.swap(0, 2);
    }
}

/// Fixed-point precision of the bilinear weights: weights sum to `2^15`.
pub const WEIGHT_BITS: u32 = 15;
const WEIGHT_ONE: u32 = 1 << WEIGHT_BITS;
const ROUND: u32 = 1 << (WEIGHT_BITS - 1);
/// Largest output or source side accepted by the remap tables, px.
pub const MAX_SIDE: u32 = 16384;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Tap {
    /// Index (in pixels) of the top-left tap; the taps are idx, idx+1, idx+w, idx+w+1.
    idx: u32,
    /// Weights of the four taps (top-left, top-right, bottom-left, bottom-right), 2^-15.
    w: [u16; 4],
}

const OUTSIDE: Tap = Tap { idx: 0, w: [0; 4] };

/// A precomputed inverse map with fixed-point bilinear weights: output pixel
/// `(u, v)` = Σ wᵢ · src\[tapᵢ\] / 2^15, rounded half up. Built once per
/// configuration; applying it ([`remap_into`](Self::remap_into)) allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct RemapTable {
    out_w: u32,
    out_h: u32,
    src_w: u32,
    src_h: u32,
    taps: Vec<Tap>,
    /// Per output row, the columns `lo..hi` from the first to one past the
    /// last pixel that samples the source (`0..0` when none): the rest of the
    /// row is 0 without a gather.
    spans: Vec<[u32; 2]>,
    valid: usize,
}

fn check_side(what: &str, w: u32, h: u32, min: u32) -> Result<(), LaneError> {
    if w < min || h < min || w > MAX_SIDE || h > MAX_SIDE {
        return Err(LaneError::InvalidConfig(format!(
            "{what} size {w}x{h} must be within {min}..={MAX_SIDE} per side"
        )));
    }
    Ok(())
}

/// 1-D bilinear taps at `x` in a source of `n ≥ 2` samples with a constant 0
/// border: (first tap index, [weight of it, weight of the next]).
#[inline]
fn taps_1d(x: f64, n: u32) -> (u32, [f64; 2]) {
    let x0 = x.floor();
    let f = x - x0;
    let mut w = [1.0 - f, f];
    let x0 = x0 as i64; // x ∈ (−1, n): x0 ∈ [−1, n−1]
    if x0 < 0 {
        // Left tap outside: the right tap (index 0) gets f; shift the pair to (0, 1).
        w = [f, 0.0];
        (0, w)
    } else if x0 >= i64::from(n) - 1 {
        // Right tap outside: shift the pair to (n−2, n−1).
        w = [0.0, w[0]];
        (n - 2, w)
    } else {
        (x0 as u32, w)
    }
}

impl RemapTable {
    /// Builds the table of an inverse map: `f(u, v)` gives the source position
    /// (px, real-valued) sampled by output pixel `(u, v)`, or `None` for "no
    /// source" (output 0). Positions outside `(−1, src_w) × (−1, src_h)`, or not
    /// finite, give 0; positions within one pixel of the border blend with 0.
    /// Errors ([`LaneError::InvalidConfig`]): output sides not in `1..=MAX_SIDE`,
    /// source sides not in `2..=MAX_SIDE`.
    pub fn from_fn(
        out_w: u32,
        out_h: u32,
        src_w: u32,
        src_h: u32,
        mut f: impl FnMut(f64, f64) -> Option<[f64; 2]>,
    ) -> Result<Self, LaneError> {
        check_side("remap output", out_w, out_h, 1)?;
        check_side("remap source", src_w, src_h, 2)?;
        let n = out_w as usize * out_h as usize;
        let mut taps = Vec::with_capacity(n);
        let mut spans = Vec::with_capacity(out_h as usize);
        let mut valid = 0;
        let (sw, sh) = (f64::from(src_w), f64::from(src_h));
        for v in 0..out_h {
            let mut span: Option<[u32; 2]> = None;
            for u in 0..out_w {
                let tap = match f(f64::from(u), f64::from(v)) {
                    Some([x, y])
                        if x.is_finite()
                            && y.is_finite()
                            && x > -1.0
                            && x < sw
                            && y > -1.0
                            && y < sh =>
                    {
                        let (x0, wx) = taps_1d(x, src_w);
                        let (y0, wy) = taps_1d(y, src_h);
                        make_tap(y0 * src_w + x0, wx, wy)
                    }
                    _ => OUTSIDE,
                };
                if tap.w != [0; 4] {
                    valid += 1;
                    span = Some(span.map_or([u, u + 1], |s| [s[0], u + 1]));
                }
                taps.push(tap);
            }
            spans.push(span.unwrap_or([0, 0]));
        }
        Ok(Self {
            out_w,
            out_h,
            src_w,
            src_h,
            taps,
            spans,
            valid,
        })
    }

    /// Output width, px.
    pub fn width(&self) -> u32 {
        self.out_w
    }

    /// Output height, px.
    pub fn height(&self) -> u32 {
        self.out_h
    }

    /// The source size `(width, height)` the table was built for, px.
    pub fn src_size(&self) -> (u32, u32) {
        (self.src_w, self.src_h)
    }

    /// Number of output pixels that sample the source (the others are 0).
    pub fn valid_pixels(&self) -> usize {
        self.valid
    }

    fn check(&self, src: (u32, u32), out: (u32, u32)) -> Result<(), LaneError> {
        if src != (self.src_w, self.src_h) {
            return Err(LaneError::BadImage(format!(
                "remap: source is {}x{}, the table was built for {}x{}",
                src.0, src.1, self.src_w, self.src_h
            )));
        }
        if out != (self.out_w, self.out_h) {
            return Err(LaneError::BadImage(format!(
                "remap: output is {}x{}, the table makes {}x{}",
                out.0, out.1, self.out_w, self.out_h
            )));
        }
        Ok(())
    }

    /// Applies the table to a 3-channel image (channels are independent, so the
    /// order does not matter). No allocation. [`LaneError::BadImage`] when `src`
    /// or `out` does not have the table's size.
    ///
    /// `src` may own its pixels ([`RgbImage`]) or borrow them
    /// (`ImageBuffer<Rgb<u8>, &[u8]>`, e.g. a frame in a foreign buffer
    /// wrapped without a copy by `ImageBuffer::from_raw`).
    ///
    /// ```
    /// use image::{ImageBuffer, Rgb, RgbImage};
    /// use lanekit::warp::RemapTable;
    /// let t = RemapTable::from_fn(2, 2, 4, 4, |u, v| Some([2.0 * u + 0.5, 2.0 * v]))?;
    /// let pixels: Vec<u8> = (0..48).collect();
    /// let owned = RgbImage::from_raw(4, 4, pixels.clone()).unwrap();
    /// let borrowed = ImageBuffer::<Rgb<u8>, &[u8]>::from_raw(4, 4, &pixels[..]).unwrap();
    /// let (mut a, mut b) = (RgbImage::new(2, 2), RgbImage::new(2, 2));
    /// t.remap_into(&owned, &mut a)?;
    /// t.remap_into(&borrowed, &mut b)?;
    /// assert_eq!(a, b);
    /// # Ok::<(), lanekit::LaneError>(())
    /// ```
    pub fn remap_into<C>(
        &self,
        src: &ImageBuffer<Rgb<u8>, C>,
        out: &mut RgbImage,
    ) -> Result<(), LaneError>
    where
        C: Deref<Target = [u8]>,
    {
        self.remap_raw_into(src.dimensions(), src.as_raw(), out)
    }

    /// The body of [`remap_into`](Self::remap_into), not generic so that it
    /// is compiled once here (a generic body would be instantiated, and
    /// optimised, in the calling crate).
    fn remap_raw_into(
        &self,
        dims: (u32, u32),
        s: &[u8],
        out: &mut RgbImage,
    ) -> Result<(), LaneError> {
        self.check(dims, out.dimensions())?;
        let row = self.out_w as usize;
        let body = |((o_row, t_row), span): ((&mut [u8], &[Tap]), &[u32; 2])| {
            self.gather_row(s, t_row, *span, o_row);
        };
        let o: &mut [u8] = out;
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            o.par_chunks_mut(row * 3)
                .zip(self.taps.par_chunks(row))
                .zip(self.spans.par_iter())
                .for_each(body);
        }
        #[cfg(not(feature = "rayon"))]
        o.chunks_mut(row * 3)
            .zip(self.taps.chunks(row))
            .zip(self.spans.iter())
            .for_each(body);
        Ok(())
    }

    /// One output row (`o_row`, 3 bytes per pixel) from its taps: zeros
    /// outside the row's span, one bilinear gather per pixel inside.
    #[inline]
    fn gather_row(&self, s: &[u8], t_row: &[Tap], span: [u32; 2], o_row: &mut [u8]) {
        let stride = self.src_w as usize * 3;
        let (lo, hi) = (span[0] as usize, span[1] as usize);
        o_row[..3 * lo].fill(0);
        o_row[3 * hi..].fill(0);
        for (o, t) in o_row[3 * lo..3 * hi]
            .chunks_exact_mut(3)
            .zip(&t_row[lo..hi])
        {
            let p = gather3(s, stride, t);
            if let [o0, o1, o2] = o {
                (*o0, *o1, *o2) = (p[0], p[1], p[2]);
            }
        }
    }

    /// [`remap_into`](Self::remap_into) row by row, handing each finished
    /// output row to `per_row(v, row, span)` while it is still in cache
    /// (`row`: 3 bytes per pixel; `span`: the columns `lo..hi` outside which
    /// the row is 0). The fused per-frame path of
    /// [`crate::pipeline::LanePipeline`] extracts its colour channels there.
    /// No allocation; [`LaneError::BadImage`] on a size mismatch.
    pub fn remap_rows_into<C>(
        &self,
        src: &ImageBuffer<Rgb<u8>, C>,
        out: &mut RgbImage,
        mut per_row: impl FnMut(usize, &[u8], [u32; 2]),
    ) -> Result<(), LaneError>
    where
        C: Deref<Target = [u8]>,
    {
        self.check(src.dimensions(), out.dimensions())?;
        let s: &[u8] = src.as_raw();
        let row = self.out_w as usize;
        let o: &mut [u8] = out;
        for (v, ((o_row, t_row), span)) in o
            .chunks_mut(row * 3)
            .zip(self.taps.chunks(row))
            .zip(self.spans.iter())
            .enumerate()
        {
            self.gather_row(s, t_row, *span, o_row);
            per_row(v, o_row, *span);
        }
        Ok(())
    }

    /// Applies the table to a single-channel image. No allocation.
    /// [`LaneError::BadImage`] on a size mismatch.
    pub fn remap_gray_into(&self, src: &GrayImage, out: &mut GrayImage) -> Result<(), LaneError> {
        self.check(src.dimensions(), out.dimensions())?;
        let s: &[u8] = src.as_raw();
        let stride = self.src_w as usize;
        let o: &mut [u8] = out;
        for (o, t) in o.iter_mut().zip(&self.taps) {
            let i = t.idx as usize;
            let w = t.w.map(u32::from);
            let acc = w[0] * u32::from(s[i])
                + w[1] * u32::from(s[i + 1])
                + w[2] * u32::from(s[i + stride])
                + w[3] * u32::from(s[i + stride + 1]);
            *o = ((acc + ROUND) >> WEIGHT_BITS) as u8;
        }
        Ok(())
    }

    /// Gathers a 3-channel pixel per output pixel and converts it with `f`
    /// (e.g. [`crate::color::channel_pixel`]) into a single-channel output: the
    /// fused "warp then take one channel" step. Pixels with no source get
    /// `f([0, 0, 0])`. No allocation; [`LaneError::BadImage`] on a size mismatch.
    pub fn remap_map_into(
        &self,
        src: &RgbImage,
        mut f: impl FnMut([u8; 3]) -> u8,
        out: &mut GrayImage,
    ) -> Result<(), LaneError> {
        self.check(src.dimensions(), out.dimensions())?;
        let s: &[u8] = src.as_raw();
        let stride = self.src_w as usize * 3;
        let o: &mut [u8] = out;
        for (o, t) in o.iter_mut().zip(&self.taps) {
            let p = gather3(s, stride, t);
            *o = f(p);
        }
        Ok(())
    }

    /// Allocating convenience: [`remap_into`](Self::remap_into) into a new image.
    pub fn remap(&self, src: &RgbImage) -> Result<RgbImage, LaneError> {
        let mut out = RgbImage::new(self.out_w, self.out_h);
        self.remap_into(src, &mut out)?;
        Ok(out)
    }

    /// Allocating convenience: [`remap_gray_into`](Self::remap_gray_into).
    pub fn remap_gray(&self, src: &GrayImage) -> Result<GrayImage, LaneError> {
        let mut out = GrayImage::new(self.out_w, self.out_h);
        self.remap_gray_into(src, &mut out)?;
        Ok(out)
    }
}

/// The bilinear gather of one 3-channel output pixel (`stride` = source row, bytes).
#[inline(always)]
fn gather3(s: &[u8], stride: usize, t: &Tap) -> [u8; 3] {
    let i = t.idx as usize * 3;
    let (Some(a), Some(b)) = (s.get(i..i + 6), s.get(i + stride..i + stride + 6)) else {
        return [0; 3]; // unreachable for a table checked against the source size
    };
    let w = t.w.map(u32::from);
    let mut p = [0u8; 3];
    for (c, pc) in p.iter_mut().enumerate() {
        let acc = w[0] * u32::from(a[c])
            + w[1] * u32::from(a[c + 3])
            + w[2] * u32::from(b[c])
            + w[3] * u32::from(b[c + 3]);
        *pc = ((acc + ROUND) >> WEIGHT_BITS) as u8;
    }
    p
}

/// Fixed-point weights from the 1-D weights: each product rounded to 2^-15,
/// the rounding residual given to the largest weight so the sum is exact.
fn make_tap(idx: u32, wx: [f64; 2], wy: [f64; 2]) -> Tap {
    let fw = [wy[0] * wx[0], wy[0] * wx[1], wy[1] * wx[0], wy[1] * wx[1]];
    let one = f64::from(WEIGHT_ONE);
    let total = ((fw[0] + fw[1] + fw[2] + fw[3]) * one).round() as i64;
    let mut w = fw.map(|v| (v * one).round().clamp(0.0, one) as i64);
    let diff = total - w.iter().sum::<i64>();
    if diff != 0 {
        let k = (0..4).max_by(|&a, &b| fw[a].total_cmp(&fw[b])).unwrap_or(0);
        w[k] = (w[k] + diff).clamp(0, i64::from(WEIGHT_ONE));
    }
    Tap {
        idx,
        w: w.map(|v| v as u16),
    }
}

fn check_image(what: &str, w: u32, h: u32) -> Result<(), LaneError> {
    if w < 2 || h < 2 {
        return Err(LaneError::BadImage(format!(
            "{what}: image is {w}x{h}; at least 2x2 is needed"
        )));
    }
    if w > MAX_SIDE || h > MAX_SIDE {
        return Err(LaneError::BadImage(format!(
            "{what}: image is {w}x{h}; at most {MAX_SIDE} per side"
        )));
    }
    Ok(())
}

/// Inverse map of `cv2.resize(INTER_LINEAR)` from `sw×sh` to `dw×dh`: half-pixel
/// centres, edge replicated.
fn resize_map(sw: u32, sh: u32, dw: u32, dh: u32) -> impl Fn(f64, f64) -> Option<[f64; 2]> {
    let sx = f64::from(sw) / f64::from(dw);
    let sy = f64::from(sh) / f64::from(dh);
    let (mx, my) = (f64::from(sw - 1), f64::from(sh - 1));
    move |u, v| {
        Some([
            ((u + 0.5) * sx - 0.5).clamp(0.0, mx),
            ((v + 0.5) * sy - 0.5).clamp(0.0, my),
        ])
    }
}

fn resize_table(sw: u32, sh: u32, width: u32, height: u32) -> Result<RemapTable, LaneError> {
    check_image("resize", sw, sh)?;
    check_side("resize target", width, height, 1)?;
    RemapTable::from_fn(width, height, sw, sh, resize_map(sw, sh, width, height))
}

/// Bilinear resize (= `cv2.resize(img, (width, height), interpolation=INTER_LINEAR)`
/// up to fixed-point rounding: OpenCV uses 2^-11 weights, this 2^-15).
/// Errors: image smaller than 2×2 ([`LaneError::BadImage`]), target side 0
/// ([`LaneError::InvalidConfig`]).
pub fn resize(img: &RgbImage, width: u32, height: u32) -> Result<RgbImage, LaneError> {
    resize_table(img.width(), img.height(), width, height)?.remap(img)
}

/// Grey twin of [`resize`].
pub fn resize_gray(img: &GrayImage, width: u32, height: u32) -> Result<GrayImage, LaneError> {
    resize_table(img.width(), img.height(), width, height)?.remap_gray(img)
}

/// The inverse of a 2×3 affine map (`None` when singular or non-finite).
fn invert_affine(m: &nalgebra::Matrix2x3<f64>) -> Option<nalgebra::Matrix2x3<f64>> {
    let full = Matrix3::new(
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 0)],
        m[(1, 1)],
        m[(1, 2)],
        0.0,
        0.0,
        1.0,
    );
    let inv = full.try_inverse()?;
    inv.iter()
        .all(|v| v.is_finite())
        .then(|| inv.fixed_view::<2, 3>(0, 0).into_owned())
}

/// The inverse rotation map of [`rotate`] for a `w×h` image: destination pixel → source pixel.
fn rotate_map(w: u32, h: u32, angle_deg: f64) -> Result<nalgebra::Matrix2x3<f64>, LaneError> {
    if !angle_deg.is_finite() {
        return Err(LaneError::InvalidConfig(format!(
            "rotation angle {angle_deg} deg must be finite"
        )));
    }
    let c = [f64::from(w - 1) / 2.0, f64::from(h - 1) / 2.0];
    invert_affine(&rotation_matrix_2d(c, angle_deg, 1.0))
        .ok_or_else(|| LaneError::Geometry("rotation matrix is singular".into()))
}

fn rotate_table(w: u32, h: u32, angle_deg: f64) -> Result<RemapTable, LaneError> {
    check_image("rotate", w, h)?;
    let mi = rotate_map(w, h, angle_deg)?;
    RemapTable::from_fn(w, h, w, h, move |u, v| {
        let p = mi * Vector3::new(u, v, 1.0);
        Some([p.x, p.y])
    })
}

/// Rotation by `angle_deg` degrees counter-clockwise (as displayed) about the
/// image centre `((w − 1)/2, (h − 1)/2)`, same size, bilinear, constant 0
/// border (= `cv2.warpAffine(img, cv2.getRotationMatrix2D(c, angle, 1), (w, h))`).
/// Errors: image smaller than 2×2, non-finite angle.
pub fn rotate(img: &RgbImage, angle_deg: f64) -> Result<RgbImage, LaneError> {
    rotate_table(img.width(), img.height(), angle_deg)?.remap(img)
}

/// Grey twin of [`rotate`].
pub fn rotate_gray(img: &GrayImage, angle_deg: f64) -> Result<GrayImage, LaneError> {
    rotate_table(img.width(), img.height(), angle_deg)?.remap_gray(img)
}

fn undistort_table(w: u32, h: u32, cam: &CameraModel) -> Result<RemapTable, LaneError> {
    check_image("undistort", w, h)?;
    cam.validate()?;
    let k = &cam.intrinsics;
    if (w, h) != (k.width, k.height) {
        return Err(LaneError::BadImage(format!(
            "undistort: image is {w}x{h}, the camera is calibrated for {}x{}",
            k.width, k.height
        )));
    }
    RemapTable::from_fn(w, h, w, h, |u, v| cam.distort_pixel_checked([u, v]))
}

/// Removes the lens distortion keeping the camera matrix (= `cv2.undistort(img,
/// K, D)` with `newCameraMatrix = K`): output pixel `p` samples the input at
/// `distort(p)`. Ideal pixels beyond the fold of the distortion polynomial are
/// 0. (OpenCV ignores the skew of `K` here; this uses it. Skew is 0 for real
/// calibrations.) Errors: image size different from the camera's
/// ([`LaneError::BadImage`]), invalid camera.
pub fn undistort(img: &RgbImage, cam: &CameraModel) -> Result<RgbImage, LaneError> {
    undistort_table(img.width(), img.height(), cam)?.remap(img)
}

/// Grey twin of [`undistort`].
pub fn undistort_gray(img: &GrayImage, cam: &CameraModel) -> Result<GrayImage, LaneError> {
    undistort_table(img.width(), img.height(), cam)?.remap_gray(img)
}

fn check_homography(h: &Matrix3<f64>) -> Result<Matrix3<f64>, LaneError> {
    if !h.iter().all(|v| v.is_finite()) {
        return Err(LaneError::Geometry(
            "homography has non-finite entries".into(),
        ));
    }
    let hi = h
        .try_inverse()
        .ok_or_else(|| LaneError::Geometry("homography is singular".into()))?;
    if !hi.iter().all(|v| v.is_finite()) {
        return Err(LaneError::Geometry("homography is singular".into()));
    }
    Ok(hi)
}

fn homography_map(hi: Matrix3<f64>) -> impl Fn(f64, f64) -> Option<[f64; 2]> {
    move |u, v| {
        let p = hi * Vector3::new(u, v, 1.0);
        (p.z != 0.0).then(|| [p.x / p.z, p.y / p.z])
    }
}

fn warp_table(
    sw: u32,
    sh: u32,
    h: &Matrix3<f64>,
    width: u32,
    height: u32,
) -> Result<RemapTable, LaneError> {
    check_image("warp_perspective", sw, sh)?;
    check_side("warp_perspective output", width, height, 1)?;
    let hi = check_homography(h)?;
    RemapTable::from_fn(width, height, sw, sh, homography_map(hi))
}

/// Perspective warp with the forward homography `h` (source pixel → output
/// pixel), bilinear, constant 0 border (= `cv2.warpPerspective(img, h, (width,
/// height), flags=INTER_LINEAR)`). Errors: image smaller than 2×2, output side 0,
/// non-finite or singular `h` ([`LaneError::Geometry`]).
pub fn warp_perspective(
    img: &RgbImage,
    h: &Matrix3<f64>,
    width: u32,
    height: u32,
) -> Result<RgbImage, LaneError> {
    warp_table(img.width(), img.height(), h, width, height)?.remap(img)
}

/// Grey twin of [`warp_perspective`].
pub fn warp_perspective_gray(
    img: &GrayImage,
    h: &Matrix3<f64>,
    width: u32,
    height: u32,
) -> Result<GrayImage, LaneError> {
    warp_table(img.width(), img.height(), h, width, height)?.remap_gray(img)
}

/// The vehicle → optical point map of a mount with `R`, `t` computed once.
fn vehicle_to_camera(mount: &CameraMount) -> impl Fn([f64; 3]) -> [f64; 3] {
    let (r, t) = mount.camera_to_vehicle();
    let rt = r.transpose();
    move |p| {
        let q = rt * (Vector3::new(p[0], p[1], p[2]) - t);
        [q.x, q.y, q.z]
    }
}

fn mount_table(
    sw: u32,
    sh: u32,
    cam: &CameraModel,
    mount: &CameraMount,
    grid: &BirdsEyeGrid,
) -> Result<RemapTable, LaneError> {
    check_image("warp_birds_eye", sw, sh)?;
    cam.validate()?;
    mount.validate()?;
    grid.validate()?;
    let k = &cam.intrinsics;
    if (sw, sh) != (k.width, k.height) {
        return Err(LaneError::BadImage(format!(
            "warp_birds_eye: image is {sw}x{sh}, the camera is {}x{}",
            k.width, k.height
        )));
    }
    let to_cam = vehicle_to_camera(mount);
    let t = RemapTable::from_fn(grid.width(), grid.height(), sw, sh, |u, v| {
        let g = grid.pixel_to_ground(u, v);
        cam.project_checked(to_cam([g[0], g[1], 0.0]))
    })?;
    if t.valid_pixels() == 0 {
        return Err(LaneError::Geometry(
            "bird's-eye grid: no ground cell is seen by the camera (looking at the sky, or the grid is behind / outside the view)".into(),
        ));
    }
    Ok(t)
}

/// Metric bird's-eye view from the camera mounting: bird's-eye pixel →
/// ground point (`grid`) → camera pixel through the full model of `cam`
/// (including its distortion; pass a camera with zero distortion for an
/// already undistorted image). Errors: image size different from the camera's
/// ([`LaneError::BadImage`]), invalid camera/mount/grid, no grid cell visible
/// ([`LaneError::Geometry`], e.g. a camera looking at the sky).
pub fn warp_birds_eye(
    img: &RgbImage,
    cam: &CameraModel,
    mount: &CameraMount,
    grid: &BirdsEyeGrid,
) -> Result<RgbImage, LaneError> {
    mount_table(img.width(), img.height(), cam, mount, grid)?.remap(img)
}

/// Grey twin of [`warp_birds_eye`].
pub fn warp_birds_eye_gray(
    img: &GrayImage,
    cam: &CameraModel,
    mount: &CameraMount,
    grid: &BirdsEyeGrid,
) -> Result<GrayImage, LaneError> {
    mount_table(img.width(), img.height(), cam, mount, grid)?.remap_gray(img)
}

/// How the bird's-eye view is made.
#[derive(Debug, Clone, PartialEq)]
pub enum BirdsEye {
    /// A 4-point (or any) homography from the resized, rotated, undistorted
    /// image to the bird's-eye image (px → px), e.g. from
    /// [`crate::geometry::perspective_transform`]; output `width × height` px.
    Homography {
        /// Forward homography (image pixel → bird's-eye pixel).
        h: Matrix3<f64>,
        /// Bird's-eye width, px.
        width: u32,
        /// Bird's-eye height, px.
        height: u32,
    },
    /// Metric view from the camera mounting on a [`BirdsEyeGrid`].
    Mount {
        /// Camera of the image entering this stage (the resized one; size must
        /// match). When the chain has an `undistort` stage the image is already
        /// undistorted and only this camera's intrinsics are used; without one,
        /// its distortion is applied too (bird's-eye straight from the
        /// distorted image).
        camera: CameraModel,
        /// Camera pose on the vehicle.
        mount: CameraMount,
        /// Metric grid of the output.
        grid: BirdsEyeGrid,
    },
}

impl BirdsEye {
    /// Output size `(width, height)`, px.
    pub fn size(&self) -> (u32, u32) {
        match self {
            Self::Homography { width, height, .. } => (*width, *height),
            Self::Mount { grid, .. } => (grid.width(), grid.height()),
        }
    }

    /// Bird's-eye pixel to the ground point (m, vehicle frame); `None` for a
    /// homography (it has no metric scale).
    pub fn pixel_to_ground(&self, u: f64, v: f64) -> Option<[f64; 2]> {
        match self {
            Self::Homography { .. } => None,
            Self::Mount { grid, .. } => Some(grid.pixel_to_ground(u, v)),
        }
    }

    /// Checks the homography (finite, invertible, output sides 1..=MAX_SIDE) or
    /// the camera, mount and grid.
    pub fn validate(&self) -> Result<(), LaneError> {
        match self {
            Self::Homography { h, width, height } => {
                check_side("bird's-eye", *width, *height, 1)?;
                check_homography(h).map(|_| ())
            }
            Self::Mount {
                camera,
                mount,
                grid,
            } => {
                camera.validate()?;
                mount.validate()?;
                grid.validate()
            }
        }
    }
}

/// The geometric part of the pipeline, in order: resize → rotate → undistort
/// → bird's-eye. Build the single composed gather with
/// [`build_table`](Self::build_table); run the stages one by one (for
/// notebooks) with [`apply_stages`](Self::apply_stages).
#[derive(Debug, Clone, PartialEq)]
pub struct GeometryChain {
    /// Resize the input to `(width, height)` px first (`None`: keep the input size).
    pub resize: Option<(u32, u32)>,
    /// Then rotate by this many degrees counter-clockwise about the image
    /// centre (0: no rotation stage).
    pub rotate_deg: f64,
    /// Then undistort with this camera (of the resized image; `None`: no stage).
    pub undistort: Option<CameraModel>,
    /// Finally the bird's-eye warp.
    pub birds_eye: BirdsEye,
}

impl Default for GeometryChain {
    /// 640×480, no rotation, no undistortion, metric bird's-eye of the default
    /// camera (640×480, 90° FOV), mount and grid.
    fn default() -> Self {
        Self {
            resize: Some((640, 480)),
            rotate_deg: 0.0,
            undistort: None,
            birds_eye: BirdsEye::Mount {
                camera: CameraModel::default(),
                mount: CameraMount::default(),
                grid: BirdsEyeGrid::default(),
            },
        }
    }
}

impl GeometryChain {
    /// Checks each stage: resize sides in `2..=MAX_SIDE`, finite rotation,
    /// valid undistortion camera and bird's-eye stage. Sizes that depend on the
    /// input are checked by [`build_table`](Self::build_table).
    pub fn validate(&self) -> Result<(), LaneError> {
        if let Some((w, h)) = self.resize {
            check_side("resize", w, h, 2)?;
        }
        if !self.rotate_deg.is_finite() {
            return Err(LaneError::InvalidConfig(format!(
                "rotate_deg {} must be finite",
                self.rotate_deg
            )));
        }
        if let Some(c) = &self.undistort {
            c.validate()?;
        }
        self.birds_eye.validate()
    }

    /// Size of the images between resize and bird's-eye for an input of `w×h`.
    pub fn working_size(&self, input_w: u32, input_h: u32) -> (u32, u32) {
        self.resize.unwrap_or((input_w, input_h))
    }

    fn check_sizes(&self, input_w: u32, input_h: u32) -> Result<(u32, u32), LaneError> {
        self.validate()?;
        check_side("chain input", input_w, input_h, 2)?;
        let (w1, h1) = self.working_size(input_w, input_h);
        if let Some(c) = &self.undistort {
            if (c.intrinsics.width, c.intrinsics.height) != (w1, h1) {
                return Err(LaneError::InvalidConfig(format!(
                    "undistort camera is {}x{} but the resized image is {w1}x{h1}",
                    c.intrinsics.width, c.intrinsics.height
                )));
            }
        }
        if let BirdsEye::Mount { camera, .. } = &self.birds_eye {
            if (camera.intrinsics.width, camera.intrinsics.height) != (w1, h1) {
                return Err(LaneError::InvalidConfig(format!(
                    "bird's-eye camera is {}x{} but the resized image is {w1}x{h1}",
                    camera.intrinsics.width, camera.intrinsics.height
                )));
            }
        }
        Ok((w1, h1))
    }

    /// The composed single-gather table from an input frame of
    /// `input_w × input_h` px to the bird's-eye image. Each output pixel maps
    /// back: bird's-eye → undistorted pixel (homography inverse, or grid →
    /// ground → camera) → distorted pixel (`undistort` camera's forward
    /// distortion) → pre-rotation pixel (inverse rotation) → input pixel
    /// (`(p + 0.5) · scale − 0.5`, clamped to the input as `cv2.resize`
    /// replicates its edge). A position that leaves an intermediate image gives 0.
    ///
    /// Errors: invalid configuration or a camera whose size is not the resized
    /// size ([`LaneError::InvalidConfig`]); no output pixel sees the input
    /// ([`LaneError::Geometry`]: e.g. a mount looking at the sky).
    pub fn build_table(&self, input_w: u32, input_h: u32) -> Result<RemapTable, LaneError> {
        let (w1, h1) = self.check_sizes(input_w, input_h)?;
        let (fw1, fh1) = (f64::from(w1), f64::from(h1));
        let inside = |p: [f64; 2]| p[0] > -1.0 && p[0] < fw1 && p[1] > -1.0 && p[1] < fh1;
        let rot = if self.rotate_deg != 0.0 {
            Some(rotate_map(w1, h1, self.rotate_deg)?)
        } else {
            None
        };
        let (sx, sy) = (f64::from(input_w) / fw1, f64::from(input_h) / fh1);
        let (mx, my) = (f64::from(input_w - 1), f64::from(input_h - 1));
        let resized = self.resize.is_some();
        let hi = match &self.birds_eye {
            BirdsEye::Homography { h, .. } => Some(check_homography(h)?),
            BirdsEye::Mount { .. } => None,
        };
        let und = self.undistort.as_ref();
        let (out_w, out_h) = self.birds_eye.size();
        let be = &self.birds_eye;
        let to_cam = match be {
            BirdsEye::Mount { mount, .. } => vehicle_to_camera(mount),
            BirdsEye::Homography { .. } => vehicle_to_camera(&CameraMount::default()),
        };
        let table = RemapTable::from_fn(out_w, out_h, input_w, input_h, |u, v| {
            // Bird's-eye → pixel of the image entering the bird's-eye stage.
            let p3 = match (be, hi) {
                (BirdsEye::Homography { .. }, Some(hi)) => {
                    let p = hi * Vector3::new(u, v, 1.0);
                    if p.z == 0.0 {
                        return None;
                    }
                    [p.x / p.z, p.y / p.z]
                }
                (BirdsEye::Mount { camera, grid, .. }, _) => {
                    let g = grid.pixel_to_ground(u, v);
                    let pc = to_cam([g[0], g[1], 0.0]);
                    if und.is_some() {
                        camera.project_ideal(pc)?
                    } else {
                        camera.project_checked(pc)?
                    }
                }
                _ => return None,
            };
            if !inside(p3) {
                return None;
            }
            // Undistorted → distorted (rotated image).
            let p2 = match und {
                Some(c) => {
                    let p = c.distort_pixel_checked(p3)?;
                    if !inside(p) {
                        return None;
                    }
                    p
                }
                None => p3,
            };
            // Rotated → pre-rotation (resized image).
            let p1 = match &rot {
                Some(mi) => {
                    let p = mi * Vector3::new(p2[0], p2[1], 1.0);
                    let p = [p.x, p.y];
                    if !inside(p) {
                        return None;
                    }
                    p
                }
                None => p2,
            };
            // Resized → input frame.
            if resized {
                Some([
                    ((p1[0] + 0.5) * sx - 0.5).clamp(0.0, mx),
                    ((p1[1] + 0.5) * sy - 0.5).clamp(0.0, my),
                ])
            } else {
                Some(p1)
            }
        })?;
        if table.valid_pixels() == 0 {
            return Err(LaneError::Geometry(
                "geometry chain: no bird's-eye pixel sees the input (camera looking at the sky, or the bird's-eye region is outside the view)".into(),
            ));
        }
        Ok(table)
    }

    /// Runs the stages one by one with the stage functions (one bilinear
    /// resampling per stage), for notebooks and to check
    /// [`build_table`](Self::build_table). Returns the bird's-eye image.
    /// [`LaneError::BadImage`] for an image smaller than 2×2; other errors as
    /// `build_table`.
    pub fn apply_stages(&self, img: &RgbImage) -> Result<RgbImage, LaneError> {
        check_image("geometry chain", img.width(), img.height())?;
        self.check_sizes(img.width(), img.height())?;
        let mut cur = match self.resize {
            Some((w, h)) => resize(img, w, h)?,
            None => img.clone(),
        };
        if self.rotate_deg != 0.0 {
            cur = rotate(&cur, self.rotate_deg)?;
        }
        if let Some(c) = &self.undistort {
            cur = undistort(&cur, c)?;
        }
        match &self.birds_eye {
            BirdsEye::Homography { h, width, height } => warp_perspective(&cur, h, *width, *height),
            BirdsEye::Mount {
                camera,
                mount,
                grid,
            } => {
                let cam = if self.undistort.is_some() {
                    CameraModel {
                        distortion: crate::camera::Distortion::default(),
                        ..*camera
                    }
                } else {
                    *camera
                };
                warp_birds_eye(&cur, &cam, mount, grid)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_exactly() {
        for &(x, y) in &[(0.3, 0.7), (0.123456, 0.987654), (-0.5, 0.5), (9.5, 9.25)] {
            let (x0, wx) = taps_1d(x, 10);
            let (y0, wy) = taps_1d(y, 10);
            let t = make_tap(y0 * 10 + x0, wx, wy);
            let s: u32 = t.w.iter().map(|&w| u32::from(w)).sum();
            let expect = ((wx[0] + wx[1]) * (wy[0] + wy[1]) * 32768.0).round() as u32;
            assert_eq!(s, expect, "{x},{y}");
        }
    }
}
