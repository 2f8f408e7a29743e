//! Bounded input files: every file lanekit (and the `testbed` crate, which
//! reuses these helpers for scenario files) reads goes through here.
//!
//! A path given by a user can name anything: a symlink to `/dev/zero` or
//! `/dev/urandom` (endless), a FIFO (an open for reading blocks until a
//! writer appears, possibly forever), a directory, or a 20000 x 20000 PNG of
//! a few kilobytes that decodes to 1.2 GB. So:
//!
//! - files are opened with `O_NONBLOCK` (Unix), which makes opening a FIFO
//!   return at once, and the *opened* file is checked to be a regular file
//!   (`fstat`, so a file swapped after a check cannot slip through); anything
//!   else is an [`std::io::ErrorKind::InvalidInput`] error naming what it is;
//! - reads stop at a byte limit given by the caller (the text formats'
//!   limits are constants next to their readers: `camera::MAX_CAMERA_INFO_BYTES`,
//!   and `testbed::scenario::MAX_SCENARIO_FILE_BYTES` in the testbed), a longer
//!   file is an [`std::io::ErrorKind::FileTooLarge`] error naming the limit;
//! - images are decoded only after their header's size has been checked
//!   against [`ImageLimits`] (default: sides up to [`MAX_IMAGE_SIDE`] px and
//!   at most [`MAX_IMAGE_PIXELS`] pixels, files up to
//!   [`MAX_IMAGE_FILE_BYTES`]), with the `image` crate's decoder limits set
//!   to the same size, so a hostile header costs nothing.
//!
//! ```
//! use std::io::ErrorKind;
//! let dir = std::env::temp_dir().join(format!("lanekit-io-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! let p = dir.join("a.txt");
//! std::fs::write(&p, "hello").unwrap();
//! assert_eq!(lanekit::io::read_text(&p, 5).unwrap(), "hello");
//! assert_eq!(lanekit::io::read_text(&p, 4).unwrap_err().kind(), ErrorKind::FileTooLarge);
//! // A directory is not a regular file.
//! assert_eq!(lanekit::io::read_text(&dir, 5).unwrap_err().kind(), ErrorKind::InvalidInput);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

use std::fs::File;
use std::io::{self, BufReader, Read};
use std::path::Path;

use image::{DynamicImage, ImageDecoder, ImageReader, RgbImage};

use crate::{ChannelOrder, LaneError};

/// Largest side of an image [`read_image`] decodes by default, px (the
/// remap tables' limit, `warp::MAX_SIDE`).
pub const MAX_IMAGE_SIDE: u32 = crate::warp::MAX_SIDE;
/// Most pixels of an image [`read_image`] decodes by default (50 MP: a
/// 8160 x 6120 phone photo fits; decoded as RGB it takes 150 MB).
pub const MAX_IMAGE_PIXELS: u64 = 50_000_000;
/// Largest image file [`read_image`] reads by default, bytes (256 MiB).
pub const MAX_IMAGE_FILE_BYTES: u64 = 256 << 20;

/// Size limits of a decoded image ([`read_image_limited`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImageLimits {
    /// Largest width or height, px (≥ 1).
    pub max_side: u32,
    /// Most pixels, width × height (≥ 1).
    pub max_pixels: u64,
    /// Largest file, bytes (≥ 1).
    pub max_file_bytes: u64,
}

impl Default for ImageLimits {
    /// [`MAX_IMAGE_SIDE`], [`MAX_IMAGE_PIXELS`], [`MAX_IMAGE_FILE_BYTES`].
    fn default() -> Self {
        Self {
            max_side: MAX_IMAGE_SIDE,
            max_pixels: MAX_IMAGE_PIXELS,
            max_file_bytes: MAX_IMAGE_FILE_BYTES,
        }
    }
}

impl ImageLimits {
    /// `Err` naming the limit when a `width x height` image exceeds it.
    pub fn check(&self, width: u32, height: u32) -> Result<(), String> {
        let pixels = u64::from(width) * u64::from(height);
        if width > self.max_side || height > self.max_side {
            Err(format!(
                "{width}x{height} px: a side is larger than the limit of {} px",
                self.max_side
            ))
        } else if pixels > self.max_pixels {
            Err(format!(
                "{width}x{height} px = {pixels} pixels, more than the limit of {}",
                self.max_pixels
            ))
        } else {
            Ok(())
        }
    }
}

/// What a non-regular file is, for the error message.
fn kind_name(ft: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO";
        }
        if ft.is_char_device() {
            return "a character device";
        }
        if ft.is_block_device() {
            return "a block device";
        }
        if ft.is_socket() {
            return "a socket";
        }
    }
    if ft.is_dir() {
        "a directory"
    } else {
        "something else"
    }
}

/// Opens `path` for reading without blocking (`O_NONBLOCK` on Unix: a FIFO
/// opens at once) and checks that what was opened is a regular file
/// (symlinks are followed). Errors: the open's own error, or
/// [`io::ErrorKind::InvalidInput`] for a FIFO, device, socket or directory.
/// Messages do not repeat the path (callers name it).
pub fn open_regular(path: &Path) -> io::Result<File> {
    let mut opts = std::fs::OpenOptions::new();
    opts.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        opts.custom_flags(libc::O_NONBLOCK);
    }
    let f = opts.open(path)?;
    let ft = f.metadata()?.file_type();
    if !ft.is_file() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{}, not a regular file", kind_name(&ft)),
        ));
    }
    Ok(f)
}

/// Reads a regular file ([`open_regular`]) of at most `max_bytes` bytes.
/// Errors: as [`open_regular`], a read error, or
/// [`io::ErrorKind::FileTooLarge`] naming the limit when the file holds more
/// (reading stops after `max_bytes + 1` bytes, whatever the file claims).
pub fn read_bytes(path: &Path, max_bytes: u64) -> io::Result<Vec<u8>> {
    let f = open_regular(path)?;
    let hint = f.metadata().map_or(0, |m| m.len()).min(max_bytes);
    let mut buf = Vec::with_capacity(usize::try_from(hint).unwrap_or(0).saturating_add(1));
    f.take(max_bytes.saturating_add(1)).read_to_end(&mut buf)?;
    if buf.len() as u64 > max_bytes {
        return Err(too_large(max_bytes));
    }
    Ok(buf)
}

fn too_large(max_bytes: u64) -> io::Error {
    io::Error::new(
        io::ErrorKind::FileTooLarge,
        format!("the file is larger than the limit of {max_bytes} bytes"),
    )
}

/// [`read_bytes`] as UTF-8 text ([`io::ErrorKind::InvalidData`] otherwise).
pub fn read_text(path: &Path, max_bytes: u64) -> io::Result<String> {
    let bytes = read_bytes(path, max_bytes)?;
    String::from_utf8(bytes)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("not UTF-8 text: {e}")))
}

/// Decodes an image file (PNG or JPEG, by content) into 8-bit 3-channel
/// pixels in the requested channel order, within the default
/// [`ImageLimits`]; see [`read_image_limited`].
pub fn read_image(path: impl AsRef<Path>, order: ChannelOrder) -> Result<RgbImage, LaneError> {
    read_image_limited(path.as_ref(), order, &ImageLimits::default())
}

/// Decodes an image file within `limits`: the file is opened as
/// [`open_regular`] does, its size checked, the header read and its width
/// and height checked against `limits` *before* any pixel is decoded (the
/// decoder's allocation limit is set to the same size).
/// [`ChannelOrder::Bgr`] gives what `cv2.imread` returns (up to JPEG decoder
/// differences of a few levels), [`ChannelOrder::Rgb`] what
/// `image::open(path)?.to_rgb8()` gives.
///
/// Errors: [`LaneError::Io`] when the file cannot be opened, is not a
/// regular file, is larger than `limits.max_file_bytes`, or cannot be
/// decoded; [`LaneError::BadImage`] for an empty image or one larger than
/// `limits` (the message names the limit).
pub fn read_image_limited(
    path: &Path,
    order: ChannelOrder,
    limits: &ImageLimits,
) -> Result<RgbImage, LaneError> {
    let label = path.display().to_string();
    let io_err = |e: &dyn std::fmt::Display| LaneError::Io(format!("reading {label}: {e}"));
    let f = open_regular(path).map_err(|e| io_err(&e))?;
    let len = f.metadata().map_err(|e| io_err(&e))?.len();
    if len > limits.max_file_bytes {
        return Err(io_err(&too_large(limits.max_file_bytes)));
    }
    decode_limited(BufReader::new(f), &label, order, limits)
}

/// Decodes an encoded image held in memory (PNG or JPEG, by content) within
/// `limits`, exactly as [`read_image_limited`] decodes a file (the same
/// header check before any pixel is decoded).
///
/// Errors: [`LaneError::Io`] when `bytes` is longer than
/// `limits.max_file_bytes` or cannot be decoded, [`LaneError::BadImage`] for
/// an empty image or one larger than `limits`.
pub fn decode_image(
    bytes: &[u8],
    order: ChannelOrder,
    limits: &ImageLimits,
) -> Result<RgbImage, LaneError> {
    const LABEL: &str = "<memory>";
    if bytes.len() as u64 > limits.max_file_bytes {
        return Err(LaneError::Io(format!(
            "reading {LABEL}: {}",
            too_large(limits.max_file_bytes)
        )));
    }
    decode_limited(std::io::Cursor::new(bytes), LABEL, order, limits)
}

/// The shared decoder of [`read_image_limited`] and [`decode_image`].
fn decode_limited<R: std::io::BufRead + std::io::Seek>(
    input: R,
    label: &str,
    order: ChannelOrder,
    limits: &ImageLimits,
) -> Result<RgbImage, LaneError> {
    let io_err = |e: &dyn std::fmt::Display| LaneError::Io(format!("reading {label}: {e}"));
    let reader = ImageReader::new(input)
        .with_guessed_format()
        .map_err(|e| io_err(&e))?;
    let mut decoder = reader.into_decoder().map_err(|e| io_err(&e))?;
    let (w, h) = decoder.dimensions();
    if w == 0 || h == 0 {
        return Err(LaneError::BadImage(format!("{label} is empty")));
    }
    limits
        .check(w, h)
        .map_err(|m| LaneError::BadImage(format!("{label}: {m}")))?;
    let mut dl = image::Limits::default();
    dl.max_image_width = Some(limits.max_side);
    dl.max_image_height = Some(limits.max_side);
    // Room for the decoder's own buffer at up to 16-bit RGBA.
    dl.max_alloc = Some(limits.max_pixels.saturating_mul(8));
    decoder.set_limits(dl).map_err(|e| io_err(&e))?;
    let mut img = DynamicImage::from_decoder(decoder)
        .map_err(|e| io_err(&e))?
        .to_rgb8();
    if order == ChannelOrder::Bgr {
        crate::warp::swap_red_blue_mut(&mut img);
    }
    Ok(img)
}
