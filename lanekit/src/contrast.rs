//! The local-contrast test of the binarization: a white top-hat, for
//! markings in shadow.
//!
//! A global threshold (`blurred > t`) loses a marking wherever a shadow
//! darkens it below `t`: the synthetic presets' grey `> 140` loses white
//! paint (235) under a shadow factor below 0.6 and yellow paint (grey 185)
//! below 0.76. A shadow scales the marking and the asphalt around it alike,
//! so their *ratio* survives it. [`LocalContrast`] marks a pixel whose
//! blurred value `v` stands out from the local background `b`:
//!
//! `v >= ratio * b` and `v - b >= min_contrast`,
//!
//! and whose unblurred value passes the same test (so the blur spreads
//! isolated bright pixels, such as salt noise, into fewer marks),
//!
//! where `b` is the grey-level opening (erosion, then dilation) of the
//! blurred channel with a `ksize x ksize` square. The opening removes every
//! bright structure narrower than the square (a line, a dash, a stop line
//! seen across) and keeps larger ones and step edges, so a shadow's border
//! has `v ≈ b` and is not marked, whatever its orientation; that is why the
//! background is an opening and not a local mean or minimum.
//!
//! Outside the camera's view the bird's-eye image is black, and the blur
//! mixes that black into the pixels next to it. Pixels whose *unblurred*
//! channel is 0, and those within `blur_ksize / 2` of one, are therefore not
//! background: they enter the opening as 255 (ignored by the erosion).
//!
//! Every step is an OpenCV operation on 8-bit images (`cv2.dilate`,
//! `cv2.morphologyEx(MORPH_OPEN)` with a rectangle of ones, comparisons in
//! `float64`); the Python tests check the mask against that chain.

use image::GrayImage;

use crate::filter::{dilate_into, open_into, FilterScratch};
use crate::LaneError;

/// The local-contrast (white top-hat) test, OR-ed with the global threshold
/// of [`crate::filter::ThresholdConfig`] (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LocalContrast {
    /// Side of the square of the background opening, pixels (odd, ≥ 3):
    /// wider than the widest marking to keep, as seen in the image.
    pub ksize: usize,
    /// Marked when the blurred value is at least `ratio` times the
    /// background (≥ 1, finite).
    pub ratio: f64,
    /// ... and at least `min_contrast` grey levels above it.
    pub min_contrast: u8,
}

impl Default for LocalContrast {
    /// A 15 px square, ratio 2, 20 grey levels: the synthetic presets'
    /// setting (markings 3.5-11 px wide at 1:10's 100 px/m, 4-9 px at full
    /// size's 40 px/m). Ratio 2 is the global threshold 140 over the
    /// opening of grey-80 asphalt (about 70: the opening follows the lower
    /// envelope of its texture), so in full light the test adds nothing to
    /// the threshold (identical masks on clean 1:10 frames of a straight
    /// road and R = 2 and 4 m bends; at ratio 1.5 it widened the lines by
    /// their blurred shoulders and cost a barely visible line its status),
    /// while under a shadow of factor 0.4 white paint stands at about 3
    /// times its background and yellow at about 2.5.
    fn default() -> Self {
        Self {
            ksize: 15,
            ratio: 2.0,
            min_contrast: 20,
        }
    }
}

impl LocalContrast {
    /// Checks `ksize` (odd, 3..=[`crate::filter::MAX_KSIZE`]) and `ratio`
    /// (finite, ≥ 1).
    ///
    /// Errors: [`LaneError::InvalidConfig`] naming the field.
    pub fn validate(&self) -> Result<(), LaneError> {
        if self.ksize < 3 || self.ksize % 2 != 1 || self.ksize > crate::filter::MAX_KSIZE {
            return Err(LaneError::InvalidConfig(format!(
                "LocalContrast.ksize must be odd and within 3..={}, got {}",
                crate::filter::MAX_KSIZE,
                self.ksize
            )));
        }
        if !(self.ratio.is_finite() && self.ratio >= 1.0) {
            return Err(LaneError::InvalidConfig(format!(
                "LocalContrast.ratio must be finite and >= 1, got {}",
                self.ratio
            )));
        }
        Ok(())
    }

    /// Whether a pixel passes against its background `b`: both its
    /// blurred value `v` and its unblurred one `raw` stand out (see the
    /// [module docs](self)). The unblurred test keeps the blur from
    /// spreading isolated bright pixels (salt noise) around them.
    #[inline]
    pub fn passes(&self, v: u8, raw: u8, b: u8) -> bool {
        self.stands_out(v, b) && self.stands_out(raw, b)
    }

    #[inline]
    fn stands_out(&self, v: u8, b: u8) -> bool {
        let (v16, b16) = (u16::from(v), u16::from(b));
        v16 > b16
            && v16 >= b16 + u16::from(self.min_contrast)
            && f64::from(v) >= self.ratio * f64::from(b)
    }

    /// [`LocalContrast::passes`] as a table: `t[b]` is the least value
    /// (0..=256; 256 = none) that stands out from the background `b`, so a
    /// pixel passes iff `v >= t[b]` and `raw >= t[b]`. The per-frame loops
    /// use it in place of the float test (the same answers, tested for
    /// every `(v, b)`). Each of the three conditions of the test is a least
    /// value, `b + 1`, `b + min_contrast` and `⌈ratio · b⌉` (an integer `v`
    /// is `>= x` iff it is `>= ⌈x⌉`), so an entry is their maximum.
    pub fn table(&self) -> [u16; 256] {
        std::array::from_fn(|b| {
            let b16 = b as u16;
            let x = (self.ratio * b as f64).ceil();
            // `!(x <= 255)` also catches a NaN ratio, which passes nothing.
            let by_ratio = if x <= 255.0 { x as u16 } else { 256 };
            (b16 + 1)
                .max(b16 + u16::from(self.min_contrast))
                .max(by_ratio)
                .min(256)
        })
    }
}

/// A pixel passes the table `t` of [`LocalContrast::table`]: blurred `v`,
/// unblurred `raw`, background `b`.
#[inline]
pub(crate) fn passes_table(t: &[u16; 256], v: u8, raw: u8, b: u8) -> bool {
    let m = t[usize::from(b)];
    u16::from(v) >= m && u16::from(raw) >= m
}

/// The background of the test into `out` (see the [module docs](self)):
/// the `ksize x ksize` opening of `blurred`, where the pixels within
/// `blur_ksize / 2` of a 0 in `raw` (the unblurred channel) count as 255.
/// No allocation once `scratch` has grown.
///
/// Errors: images of different sizes → [`LaneError::BadImage`]; bad kernel
/// sizes → [`LaneError::InvalidConfig`].
pub fn local_background_into(
    raw: &GrayImage,
    blurred: &GrayImage,
    blur_ksize: usize,
    ksize: usize,
    scratch: &mut FilterScratch,
    out: &mut GrayImage,
) -> Result<(), LaneError> {
    let dims = raw.dimensions();
    if blurred.dimensions() != dims || out.dimensions() != dims {
        return Err(LaneError::BadImage(format!(
            "local_background_into: raw {dims:?}, blurred {:?}, out {:?} differ",
            blurred.dimensions(),
            out.dimensions()
        )));
    }
    let mut tmp = std::mem::take(&mut scratch.local);
    if tmp.dimensions() != dims {
        tmp = GrayImage::new(dims.0, dims.1);
    }
    let res = background_steps(raw, blurred, blur_ksize, ksize, scratch, &mut tmp, out);
    scratch.local = tmp;
    res
}

fn background_steps(
    raw: &GrayImage,
    blurred: &GrayImage,
    blur_ksize: usize,
    ksize: usize,
    scratch: &mut FilterScratch,
    tmp: &mut GrayImage,
    out: &mut GrayImage,
) -> Result<(), LaneError> {
    {
        let o: &mut [u8] = out;
        for (o, &r) in o.iter_mut().zip(raw.as_raw()) {
            *o = if r == 0 { 255 } else { 0 };
        }
    }
    dilate_into(out, blur_ksize, scratch, tmp)?;
    {
        let t: &mut [u8] = tmp;
        for (t, &b) in t.iter_mut().zip(blurred.as_raw()) {
            *t = if *t != 0 { 255 } else { b };
        }
    }
    open_into(tmp, ksize, scratch, out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_test_needs_both_the_ratio_and_the_margin() {
        let lc = LocalContrast::default();
        assert!(lc.passes(100, 100, 40));
        assert!(!lc.passes(79, 100, 40)); // ratio 1.975
        assert!(!lc.passes(100, 79, 40)); // the unblurred value too
        assert!(!lc.passes(30, 30, 12)); // ratio 2.5, 18 levels
        assert!(lc.passes(32, 32, 12));
        assert!(!lc.passes(0, 0, 0));
        assert!(!lc.passes(255, 255, 255));
    }

    #[test]
    fn the_table_gives_the_same_answers_for_every_value_and_background() {
        for lc in [
            LocalContrast::default(),
            LocalContrast {
                ratio: 1.0,
                min_contrast: 0,
                ..LocalContrast::default()
            },
            LocalContrast {
                ratio: 1.37,
                min_contrast: 3,
                ..LocalContrast::default()
            },
            LocalContrast {
                ratio: 7.5,
                min_contrast: 255,
                ..LocalContrast::default()
            },
            // Not a valid setting (passes nothing), but the table agrees.
            LocalContrast {
                ratio: f64::NAN,
                ..LocalContrast::default()
            },
        ] {
            let t = lc.table();
            for b in 0..=255u8 {
                for v in 0..=255u8 {
                    for raw in [0, v / 2, v, 255] {
                        assert_eq!(
                            passes_table(&t, v, raw, b),
                            lc.passes(v, raw, b),
                            "{lc:?} {v} {raw} {b}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn validate_names_the_field() {
        for bad in [
            LocalContrast {
                ksize: 4,
                ..LocalContrast::default()
            },
            LocalContrast {
                ksize: 1,
                ..LocalContrast::default()
            },
            LocalContrast {
                ratio: 0.9,
                ..LocalContrast::default()
            },
            LocalContrast {
                ratio: f64::NAN,
                ..LocalContrast::default()
            },
        ] {
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.contains("LocalContrast."), "{e}");
        }
        LocalContrast::default().validate().unwrap();
    }
}
