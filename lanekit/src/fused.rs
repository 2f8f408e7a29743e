//! The per-frame image stage of [`crate::pipeline::LanePipeline`], fused:
//! the camera frame becomes the binary bird's-eye mask with each stage run
//! once, on the bird's-eye image only.
//!
//! 1. one gather per bird's-eye row ([`RemapTable::remap_rows_into`]), whose
//!    threshold channel(s) are extracted while the row is in cache (only
//!    the channels the threshold needs; the HLS `L`/`S` through their
//!    `(max, min)` lookup table); columns outside the row's view are 0
//!    without a gather;
//! 2. one Gaussian blur per channel, the main one written straight into
//!    the intensity image of the arc fit's weights (so it is not computed a
//!    second time);
//! 3. threshold (and the second channel's test) in one pass, then the opening;
//! 4. border-run suppression from a per-row description of the valid mask
//!    built once ([`BorderRuns`]): a fill and two short scans per row.
//!
//! Every step is the standalone stage function's arithmetic, so the outputs
//! (bird's-eye image, binary mask, intensity) are identical to the
//! stage-by-stage reference [`crate::pipeline::LanePipeline::process_staged`]
//! (tested bit for bit in `tests/pipeline_fused.rs`).

use std::ops::Deref;

use image::{GrayImage, ImageBuffer, Rgb, RgbImage};

use crate::color::{channel_pixel, channel_slice, hls_ls_slice, ColorChannel};
use crate::contrast::{local_background_into, passes_table};
use crate::filter::{gaussian_blur_into, open_into, Combine, FilterScratch, ThresholdConfig};
use crate::warp::RemapTable;
use crate::{ChannelOrder, LaneError};

/// Clears every horizontal run of marked pixels of one row that touches the
/// border of the valid region (`vrow` = 0 there): the run `s..u` is kept
/// only when `vrow[s − 1]`, `vrow[s]`, `vrow[u − 1]` and `vrow[u]` are all
/// valid (so neither end is at the image border either).
pub(crate) fn suppress_row(row: &mut [u8], vrow: &[u8]) {
    let w = row.len();
    let mut u = 0;
    while u < w {
        if row[u] == 0 {
            u += 1;
            continue;
        }
        let start = u;
        while u < w && row[u] != 0 {
            u += 1;
        }
        let left_ok = start > 0 && vrow[start - 1] != 0 && vrow[start] != 0;
        let right_ok = u < w && vrow[u] != 0 && vrow[u - 1] != 0;
        if !(left_ok && right_ok) {
            row[start..u].iter_mut().for_each(|p| *p = 0);
        }
    }
}

/// Clears every horizontal run of marked pixels that touches the border of
/// the camera's field of view in the bird's-eye image (`valid` = 0 there): a
/// lane line cut by the border has a biased centre, which would bend the
/// fit. The reference of [`BorderRuns::apply`].
pub(crate) fn suppress_border_runs(binary: &mut GrayImage, valid: &GrayImage) {
    let w = binary.width() as usize;
    if w == 0 || valid.dimensions() != binary.dimensions() {
        return;
    }
    let braw: &mut [u8] = binary;
    for (row, vrow) in braw.chunks_exact_mut(w).zip(valid.as_raw().chunks_exact(w)) {
        suppress_row(row, vrow);
    }
}

/// One row of the valid mask.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RowValid {
    /// No valid pixel: every run is cleared.
    Empty,
    /// Valid exactly on `a..b`: a run is kept iff it lies within
    /// `a + 1..b − 1`, i.e. it has no pixel at or left of `a` and none at or
    /// right of `b − 1`.
    Span(usize, usize),
    /// Several valid intervals: the generic scan ([`suppress_row`]).
    Mixed,
}

/// The valid mask described row by row, for [`BorderRuns::apply`].
#[derive(Debug, Clone)]
pub(crate) struct BorderRuns {
    w: usize,
    rows: Vec<RowValid>,
    valid: GrayImage,
}

impl BorderRuns {
    /// Describes `valid` (built once per pipeline).
    pub(crate) fn new(valid: &GrayImage) -> Self {
        let w = valid.width() as usize;
        let rows = if w == 0 {
            Vec::new()
        } else {
            valid.as_raw().chunks_exact(w).map(describe).collect()
        };
        Self {
            w,
            rows,
            valid: valid.clone(),
        }
    }

    /// [`suppress_border_runs`] with this mask, the same result: per row a
    /// fill outside `a + 1..b − 1` and a scan inwards only from a marked
    /// pixel at `a` or `b − 1` (whose run reaches the border).
    pub(crate) fn apply(&self, binary: &mut GrayImage) {
        let w = self.w;
        if w == 0 || binary.dimensions() != self.valid.dimensions() {
            return;
        }
        let raw: &mut [u8] = binary;
        for (v, row) in raw.chunks_exact_mut(w).enumerate() {
            match self.rows[v] {
                RowValid::Empty => row.fill(0),
                RowValid::Span(a, b) => {
                    let (at_a, at_b) = (row[a] != 0, row[b - 1] != 0);
                    row[..=a].fill(0);
                    row[b - 1..].fill(0);
                    if at_a {
                        row[a + 1..]
                            .iter_mut()
                            .take_while(|p| **p != 0)
                            .for_each(|p| *p = 0);
                    }
                    if at_b {
                        row[..b - 1]
                            .iter_mut()
                            .rev()
                            .take_while(|p| **p != 0)
                            .for_each(|p| *p = 0);
                    }
                }
                RowValid::Mixed => {
                    let vrow = &self.valid.as_raw()[v * w..(v + 1) * w];
                    suppress_row(row, vrow);
                }
            }
        }
    }
}

/// Classifies one row of the valid mask.
fn describe(vrow: &[u8]) -> RowValid {
    let Some(a) = vrow.iter().position(|&p| p != 0) else {
        return RowValid::Empty;
    };
    let b = a + vrow[a..].iter().take_while(|&&p| p != 0).count();
    if vrow[b..].iter().any(|&p| p != 0) {
        RowValid::Mixed
    } else {
        RowValid::Span(a, b)
    }
}

/// The buffers of the fused stage (allocated once per pipeline).
#[derive(Debug, Clone)]
pub(crate) struct Fused {
    /// The main and the second threshold channel of the bird's-eye image.
    planes: [GrayImage; 2],
    /// The blurred second channel, and the blurred main one when it is not
    /// kept as the intensity image.
    blurred: [GrayImage; 2],
    /// The thresholded mask before the opening.
    pre: GrayImage,
    /// The local-contrast background (when the threshold has one).
    background: GrayImage,
    border: BorderRuns,
}

impl Fused {
    /// Buffers for a `w x h` bird's-eye image whose valid mask is `valid`.
    pub(crate) fn new(w: u32, h: u32, valid: &GrayImage) -> Self {
        let g = || GrayImage::new(w, h);
        Self {
            planes: [g(), g()],
            blurred: [g(), g()],
            pre: g(),
            background: g(),
            border: BorderRuns::new(valid),
        }
    }

    /// Runs the stage on `frame`: the bird's-eye image into `birds`, the
    /// blurred main channel into `intensity` when `keep_intensity`, the
    /// binary mask (border runs cleared) into `binary`. Errors on size
    /// mismatches and an invalid threshold configuration, like the stage
    /// functions.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run<C>(
        &mut self,
        table: &RemapTable,
        frame: &ImageBuffer<Rgb<u8>, C>,
        order: ChannelOrder,
        th: &ThresholdConfig,
        scratch: &mut FilterScratch,
        keep_intensity: bool,
        birds: &mut RgbImage,
        intensity: &mut GrayImage,
        binary: &mut GrayImage,
    ) -> Result<(), LaneError>
    where
        C: Deref<Target = [u8]>,
    {
        th.validate()?;
        let w = birds.width() as usize;
        let second = th.second;
        let chans = [Some(th.channel), second.map(|s| s.channel)];
        let zero = chans.map(|c| c.map_or(0, |c| channel_pixel([0, 0, 0], order, c)));
        let [pa, pb] = &mut self.planes;
        let (pa, pb): (&mut [u8], &mut [u8]) = (pa, pb);
        // HLS L and S (the daylight preset) come from one table lookup.
        let ls_pair = match chans {
            [Some(ColorChannel::HlsL), Some(ColorChannel::HlsS)] => Some(false),
            [Some(ColorChannel::HlsS), Some(ColorChannel::HlsL)] => Some(true),
            _ => None,
        };
        table.remap_rows_into(frame, birds, |v, row, [lo, hi]| {
            let (lo, hi) = (lo as usize, hi as usize);
            for (plane, z) in [(&mut *pa, zero[0]), (&mut *pb, zero[1])] {
                let out = &mut plane[v * w..(v + 1) * w];
                out[..lo].fill(z);
                out[hi..].fill(z);
            }
            let px = &row[3 * lo..3 * hi];
            let (a, b) = (
                &mut pa[v * w + lo..v * w + hi],
                &mut pb[v * w + lo..v * w + hi],
            );
            match ls_pair {
                Some(false) => hls_ls_slice(px, a, b),
                Some(true) => hls_ls_slice(px, b, a),
                None => {
                    for (out, ch) in [(a, chans[0]), (b, chans[1])] {
                        if let Some(ch) = ch {
                            channel_slice(px, order, ch, out);
                        }
                    }
                }
            }
        })?;
        let [ba, bb] = &mut self.blurred;
        let main = if keep_intensity { intensity } else { ba };
        gaussian_blur_into(&self.planes[0], th.blur_ksize, th.blur_sigma, scratch, main)?;
        if let Some(lc) = th.local {
            let bg = &mut self.background;
            local_background_into(&self.planes[0], main, th.blur_ksize, lc.ksize, scratch, bg)?;
        }
        let pre: &mut [u8] = &mut self.pre;
        let t1 = th.threshold;
        match (second, th.local) {
            (None, None) => {
                for (p, &a) in pre.iter_mut().zip(main.as_raw()) {
                    *p = if a > t1 { 255 } else { 0 };
                }
            }
            (Some(sec), None) => {
                gaussian_blur_into(&self.planes[1], th.blur_ksize, th.blur_sigma, scratch, bb)?;
                let t2 = sec.threshold;
                let it = pre.iter_mut().zip(main.as_raw().iter().zip(bb.as_raw()));
                match sec.combine {
                    Combine::Or => {
                        it.for_each(|(p, (&a, &b))| *p = if a > t1 || b > t2 { 255 } else { 0 })
                    }
                    Combine::And => {
                        it.for_each(|(p, (&a, &b))| *p = if a > t1 && b > t2 { 255 } else { 0 })
                    }
                }
            }
            (_, Some(lc)) => {
                // The main test (threshold OR local contrast), then the
                // second channel merged into it, as the staged stage does.
                let (raw, bg) = (self.planes[0].as_raw(), self.background.as_raw());
                let it = pre
                    .iter_mut()
                    .zip(main.as_raw().iter().zip(raw.iter().zip(bg)));
                let lt = lc.table();
                it.for_each(|(p, (&a, (&r, &b)))| {
                    *p = if a > t1 || passes_table(&lt, a, r, b) {
                        255
                    } else {
                        0
                    }
                });
                if let Some(sec) = second {
                    gaussian_blur_into(&self.planes[1], th.blur_ksize, th.blur_sigma, scratch, bb)?;
                    sec.merge_mut(pre, bb.as_raw());
                }
            }
        }
        open_into(&self.pre, th.open_ksize, scratch, binary)?;
        self.border.apply(binary);
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A small deterministic generator (SplitMix64).
    fn next(state: &mut u64) -> u64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    #[test]
    fn border_runs_equal_the_reference_scan() {
        // Valid masks with one interval per row (the common case), empty
        // rows, several intervals and full rows; random runs of marks.
        let (w, h) = (37u32, 60u32);
        let mut st = 3u64;
        let valid = GrayImage::from_fn(w, h, |u, v| {
            let on = match v % 6 {
                0 => (5..30).contains(&u),
                1 => false,
                2 => (0..w).contains(&u),
                3 => (3..10).contains(&u) || (14..33).contains(&u),
                4 => (v % 7..w - v % 5).contains(&u),
                _ => u == 18,
            };
            image::Luma([if on { 255 } else { 0 }])
        });
        let br = BorderRuns::new(&valid);
        for _ in 0..200 {
            let density = next(&mut st) % 4;
            let binary = GrayImage::from_fn(w, h, |_, _| {
                image::Luma([if next(&mut st) % 4 <= density { 255 } else { 0 }])
            });
            let (mut a, mut b) = (binary.clone(), binary);
            suppress_border_runs(&mut a, &valid);
            br.apply(&mut b);
            assert_eq!(a, b);
        }
    }
}
