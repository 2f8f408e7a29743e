//! Bindings of the lane pipeline and its stage functions (`lanekit`): see the
//! module docs in `lanempc/lane.py`.
//!
//! Images cross the boundary as numpy `uint8` arrays, `(H, W)` grey or
//! `(H, W, C)` colour (BGR by default, as `cv2` gives them). Inputs of the
//! stage functions are copied once into a contiguous buffer (the functions
//! allocate their output anyway); [`PyLanePipeline::process`] reads a
//! C-contiguous `(H, W, 3)` frame in place (no copy) and copies only other
//! layouts. Every heavy call releases the GIL.

use lanekit::camera::{CameraIntrinsics, CameraModel, Distortion};
use lanekit::color::{self, ColorChannel};
use lanekit::contrast::LocalContrast;
use lanekit::filter::{self, Combine, SecondChannel};
use lanekit::geometry::{perspective_transform, BirdsEyeGrid};
use lanekit::pipeline::{self, PipelineConfig};
use lanekit::search::{
    self, LaneEstimate, LaneModel, LaneStatus, Poly, SearchMethod, Side, WindowConfig,
};
use lanekit::warp::HomographyMatrix as Matrix3;
use lanekit::warp::{self, BirdsEye, GrayImage, ImageBuffer, Rgb, RgbImage};
use lanekit::{ChannelOrder, LaneError};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{
    dtype, IntoPyArray, PyArray3, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::camera::{PyCamera, PyCameraMount};
use crate::errors::{detach, guard, input_err, Fail, LanempcError};

// ---------------------------------------------------------------------------
// Conversions

fn err(msg: impl Into<String>) -> PyErr {
    LanempcError::new_err(msg.into())
}

/// A library error on bad input as `LanempcError`.
/// A bird's-eye grid as Python sees it: `(x_near, x_far, y_left, y_right, px_per_m)`.
type GridTuple = (f64, f64, f64, f64, f64);

fn lane_err(e: LaneError) -> PyErr {
    input_err(e)
}

fn fail(e: LaneError) -> Fail {
    Fail::Input(e.to_string())
}

/// Any array-like as a numpy array (`numpy.asarray`), with a clear error.
fn ndarray<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyUntypedArray>> {
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        return Ok(a.clone());
    }
    let np = obj.py().import("numpy")?;
    let a = np.call_method1("asarray", (obj,)).map_err(|e| {
        err(format!(
            "{what}: cannot be converted to a numpy array ({e})"
        ))
    })?;
    a.cast_into::<PyUntypedArray>()
        .map_err(|_| err(format!("{what}: cannot be converted to a numpy array")))
}

/// An 8-bit image copied out of numpy: `h x w x c`, interleaved, row-major.
#[derive(Debug, Clone)]
pub(crate) struct Img {
    pub(crate) h: u32,
    pub(crate) w: u32,
    pub(crate) c: usize,
    /// Whether the input was 3-D (so the output is too, even with one channel).
    pub(crate) three_d: bool,
    pub(crate) data: Vec<u8>,
}

fn shape_text(shape: &[usize]) -> String {
    let s: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    format!("({})", s.join(", "))
}

/// Reads a `uint8` image `(H, W)` or `(H, W, C)`; any layout (copied to C order).
pub(crate) fn read_img(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Img> {
    let py = obj.py();
    let a = ndarray(obj, what)?;
    let dt = a.dtype();
    if !dt.is_equiv_to(&dtype::<u8>(py)) {
        return Err(err(format!(
            "{what} must be a uint8 image (H, W) or (H, W, C), got dtype {}",
            dt.str()
                .map(|s| s.to_string())
                .unwrap_or_else(|_| "?".into())
        )));
    }
    let shape = a.shape().to_vec();
    let (h, w, c, three_d) = match shape.as_slice() {
        [h, w] => (*h, *w, 1, false),
        [h, w, c] => (*h, *w, *c, true),
        _ => {
            return Err(err(format!(
                "{what} must be (H, W) or (H, W, C), got shape {}",
                shape_text(&shape)
            )))
        }
    };
    if h == 0 || w == 0 || c == 0 {
        return Err(err(format!(
            "{what} is empty (shape {})",
            shape_text(&shape)
        )));
    }
    let max = warp::MAX_SIDE as usize;
    if h > max || w > max || c > 64 {
        return Err(err(format!(
            "{what} is too large (shape {}; at most {max} per side, 64 channels)",
            shape_text(&shape)
        )));
    }
    let arr = a.cast::<PyArrayDyn<u8>>()?;
    let ro = arr
        .try_readonly()
        .map_err(|e| err(format!("{what}: cannot be read ({e})")))?;
    // `as_slice` also accepts Fortran order: only a C-contiguous buffer is copied as is.
    let data = match ro.as_slice() {
        Ok(s) if arr.is_c_contiguous() => s.to_vec(),
        _ => ro.as_array().iter().copied().collect(),
    };
    Ok(Img {
        h: h as u32,
        w: w as u32,
        c,
        three_d,
        data,
    })
}

impl Img {
    fn gray(&self) -> Option<GrayImage> {
        (self.c == 1).then(|| GrayImage::from_raw(self.w, self.h, self.data.clone()))?
    }

    fn rgb(&self) -> Option<RgbImage> {
        (self.c == 3).then(|| RgbImage::from_raw(self.w, self.h, self.data.clone()))?
    }

    fn require_color(&self, what: &str) -> PyResult<RgbImage> {
        if !self.three_d || self.c != 3 {
            return Err(err(format!(
                "{what} must be a colour image (H, W, 3) uint8, got {} channel(s)",
                if self.three_d { self.c } else { 1 }
            )));
        }
        self.rgb().ok_or_else(|| err(format!("{what}: bad buffer")))
    }

    fn require_gray(&self, what: &str) -> PyResult<GrayImage> {
        if self.c != 1 {
            return Err(err(format!(
                "{what} must be a single-channel image (H, W) uint8, got {} channels",
                self.c
            )));
        }
        self.gray()
            .ok_or_else(|| err(format!("{what}: bad buffer")))
    }

    /// The channel planes.
    fn planes(&self) -> Vec<GrayImage> {
        let n = self.w as usize * self.h as usize;
        (0..self.c)
            .map(|k| {
                let mut v = Vec::with_capacity(n);
                v.extend(self.data.iter().skip(k).step_by(self.c));
                GrayImage::from_raw(self.w, self.h, v).unwrap_or_default()
            })
            .collect()
    }

    /// Interleaves planes of one size into an image (the layout of `self`).
    fn interleave(&self, planes: &[GrayImage]) -> Img {
        let (w, h) = planes.first().map(|p| p.dimensions()).unwrap_or((0, 0));
        let c = planes.len();
        let mut data = vec![0u8; w as usize * h as usize * c];
        for (k, p) in planes.iter().enumerate() {
            for (d, s) in data.iter_mut().skip(k).step_by(c).zip(p.as_raw()) {
                *d = *s;
            }
        }
        Img {
            h,
            w,
            c,
            three_d: self.three_d,
            data,
        }
    }

    /// Applies a single-channel operation to every channel.
    fn per_channel(
        &self,
        f: impl Fn(&GrayImage) -> Result<GrayImage, LaneError>,
    ) -> Result<Img, Fail> {
        if self.c == 1 {
            let g = self
                .gray()
                .ok_or_else(|| Fail::Input("bad buffer".into()))?;
            let o = f(&g).map_err(fail)?;
            let (w, h) = o.dimensions();
            return Ok(Img {
                h,
                w,
                c: 1,
                three_d: self.three_d,
                data: o.into_raw(),
            });
        }
        let planes = self
            .planes()
            .iter()
            .map(&f)
            .collect::<Result<Vec<_>, _>>()
            .map_err(fail)?;
        Ok(self.interleave(&planes))
    }

    /// A geometric stage: the colour version for 3 channels, the grey one per channel otherwise.
    fn geometric(
        &self,
        f3: impl Fn(&RgbImage) -> Result<RgbImage, LaneError>,
        f1: impl Fn(&GrayImage) -> Result<GrayImage, LaneError>,
    ) -> Result<Img, Fail> {
        if self.c == 3 {
            let img = self.rgb().ok_or_else(|| Fail::Input("bad buffer".into()))?;
            let o = f3(&img).map_err(fail)?;
            let (w, h) = o.dimensions();
            return Ok(Img {
                h,
                w,
                c: 3,
                three_d: true,
                data: o.into_raw(),
            });
        }
        self.per_channel(f1)
    }

    fn into_py(self, py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
        let (h, w) = (self.h as usize, self.w as usize);
        if self.three_d {
            let a = Array3::from_shape_vec((h, w, self.c), self.data)
                .map_err(|e| err(format!("internal shape error: {e}")))?;
            Ok(a.into_pyarray(py).into_any())
        } else {
            let a = Array2::from_shape_vec((h, w), self.data)
                .map_err(|e| err(format!("internal shape error: {e}")))?;
            Ok(a.into_pyarray(py).into_any())
        }
    }
}

fn gray_to_py<'py>(py: Python<'py>, g: &GrayImage) -> PyResult<Bound<'py, PyAny>> {
    let (w, h) = g.dimensions();
    let a = Array2::from_shape_vec((h as usize, w as usize), g.as_raw().clone())
        .map_err(|e| err(format!("internal shape error: {e}")))?;
    Ok(a.into_pyarray(py).into_any())
}

fn rgb_to_py<'py>(py: Python<'py>, g: &RgbImage) -> PyResult<Bound<'py, PyAny>> {
    let (w, h) = g.dimensions();
    let a = Array3::from_shape_vec((h as usize, w as usize, 3), g.as_raw().clone())
        .map_err(|e| err(format!("internal shape error: {e}")))?;
    Ok(a.into_pyarray(py).into_any())
}

/// A float64 array of the given shape (any array-like), every entry finite.
fn read_f64(obj: &Bound<'_, PyAny>, what: &str, shapes: &[&[usize]]) -> PyResult<Vec<f64>> {
    let np = obj.py().import("numpy")?;
    let a = np.call_method1("asarray", (obj, "float64")).map_err(|e| {
        err(format!(
            "{what}: cannot be converted to a float64 array ({e})"
        ))
    })?;
    let a = a
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| err(format!("{what}: cannot be converted to a float64 array")))?;
    let shape = a.shape().to_vec();
    if !shapes.contains(&shape.as_slice()) {
        let want: Vec<String> = shapes.iter().map(|s| shape_text(s)).collect();
        return Err(err(format!(
            "{what} must have shape {}, got {}",
            want.join(" or "),
            shape_text(&shape)
        )));
    }
    let ro = a
        .try_readonly()
        .map_err(|e| err(format!("{what}: cannot be read ({e})")))?;
    let v: Vec<f64> = ro.as_array().iter().copied().collect();
    if v.iter().any(|x| !x.is_finite()) {
        return Err(err(format!("{what} must be finite (contains NaN or inf)")));
    }
    Ok(v)
}

/// A 1-D float64 array of any length (finite).
fn read_f64_1d(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let np = obj.py().import("numpy")?;
    let a = np.call_method1("asarray", (obj, "float64")).map_err(|e| {
        err(format!(
            "{what}: cannot be converted to a float64 array ({e})"
        ))
    })?;
    let a = a
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| err(format!("{what}: cannot be converted to a float64 array")))?;
    if a.ndim() != 1 {
        return Err(err(format!(
            "{what} must be 1-D, got shape {}",
            shape_text(a.shape())
        )));
    }
    let ro = a
        .try_readonly()
        .map_err(|e| err(format!("{what}: cannot be read ({e})")))?;
    Ok(ro.as_array().iter().copied().collect())
}

fn mat3(v: &[f64]) -> Matrix3<f64> {
    Matrix3::from_row_slice(v)
}

fn mat3_to_py<'py>(py: Python<'py>, m: &Matrix3<f64>) -> PyResult<Bound<'py, PyAny>> {
    let a = Array2::from_shape_fn((3, 3), |(i, j)| m[(i, j)]);
    Ok(a.into_pyarray(py).into_any())
}

fn parse_order(s: &str) -> PyResult<ChannelOrder> {
    match s.to_ascii_lowercase().as_str() {
        "bgr" => Ok(ChannelOrder::Bgr),
        "rgb" => Ok(ChannelOrder::Rgb),
        _ => Err(err(format!("order must be \"bgr\" or \"rgb\", got {s:?}"))),
    }
}

fn order_name(o: ChannelOrder) -> &'static str {
    match o {
        ChannelOrder::Bgr => "bgr",
        ChannelOrder::Rgb => "rgb",
    }
}

const CHANNELS: [(&str, ColorChannel); 10] = [
    ("hsv_h", ColorChannel::HsvH),
    ("hsv_s", ColorChannel::HsvS),
    ("hsv_v", ColorChannel::HsvV),
    ("hls_h", ColorChannel::HlsH),
    ("hls_l", ColorChannel::HlsL),
    ("hls_s", ColorChannel::HlsS),
    ("gray", ColorChannel::Gray),
    ("red", ColorChannel::Red),
    ("green", ColorChannel::Green),
    ("blue", ColorChannel::Blue),
];

fn parse_channel(s: &str) -> PyResult<ColorChannel> {
    let l = s.to_ascii_lowercase();
    CHANNELS
        .iter()
        .find(|(n, _)| *n == l)
        .map(|(_, c)| *c)
        .ok_or_else(|| {
            let names: Vec<&str> = CHANNELS.iter().map(|(n, _)| *n).collect();
            err(format!(
                "channel must be one of {}, got {s:?}",
                names.join(", ")
            ))
        })
}

fn channel_name(c: ColorChannel) -> &'static str {
    CHANNELS
        .iter()
        .find(|(_, k)| *k == c)
        .map(|(n, _)| *n)
        .unwrap_or("?")
}

/// An odd kernel size from an int or an `(k, k)` pair.
fn parse_ksize(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<usize> {
    let k = if let Ok(k) = obj.extract::<i64>() {
        k
    } else if let Ok((a, b)) = obj.extract::<(i64, i64)>() {
        if a != b {
            return Err(err(format!(
                "{what}: only square kernels are supported, got ({a}, {b})"
            )));
        }
        a
    } else {
        return Err(err(format!(
            "{what} must be an odd int or an (k, k) pair, got {}",
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        )));
    };
    if k < 1 || k % 2 == 0 || k > filter::MAX_KSIZE as i64 {
        return Err(err(format!(
            "{what} must be odd and within 1..={}, got {k}",
            filter::MAX_KSIZE
        )));
    }
    Ok(k as usize)
}

/// An output size `(width, height)` in px.
fn parse_dsize(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(u32, u32)> {
    let (w, h) = obj.extract::<(i64, i64)>().map_err(|_| {
        err(format!(
            "{what} must be a (width, height) pair of ints, got {}",
            obj.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    })?;
    let max = i64::from(warp::MAX_SIDE);
    if !(1..=max).contains(&w) || !(1..=max).contains(&h) {
        return Err(err(format!(
            "{what} must be within 1..={max} per side, got ({w}, {h})"
        )));
    }
    Ok((w as u32, h as u32))
}

fn ext<'py, T: FromPyObjectOwned<'py>>(
    v: &Bound<'py, PyAny>,
    name: &str,
    expect: &str,
) -> PyResult<T> {
    v.extract::<T>().map_err(|_| {
        err(format!(
            "{name} must be {expect}, got {}",
            v.repr().map(|r| r.to_string()).unwrap_or_default()
        ))
    })
}

/// A non-negative int up to `max`, else a `LanempcError` naming it.
fn nonneg(v: i64, name: &str, max: i64) -> PyResult<u64> {
    if v < 0 || v > max {
        return Err(err(format!("{name} must be within 0..={max}, got {v}")));
    }
    Ok(v as u64)
}

fn ext_f64(v: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    let x: f64 = ext(v, name, "a finite float")?;
    if !x.is_finite() {
        return Err(err(format!("{name} must be finite, got {x}")));
    }
    Ok(x)
}

fn ext_uint<T: TryFrom<i64>>(v: &Bound<'_, PyAny>, name: &str, max: i64) -> PyResult<T> {
    let x: i64 = ext(v, name, "an int")?;
    if x < 0 || x > max {
        return Err(err(format!("{name} must be within 0..={max}, got {x}")));
    }
    T::try_from(x).map_err(|_| err(format!("{name} out of range: {x}")))
}

/// Camera model from a 3x3 `K` and 4 or 5 plumb_bob coefficients, for `w x h` images.
fn camera_from(
    k: &Bound<'_, PyAny>,
    dist: &Bound<'_, PyAny>,
    w: u32,
    h: u32,
) -> PyResult<CameraModel> {
    let kv = read_f64(k, "K", &[&[3, 3]])?;
    let d = read_f64(
        dist,
        "dist",
        &[&[4], &[5], &[1, 4], &[1, 5], &[4, 1], &[5, 1]],
    )?;
    if kv[3] != 0.0 || kv[6] != 0.0 || kv[7] != 0.0 || kv[8] != 1.0 {
        return Err(err(format!(
            "K must be [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], got bottom rows {:?}",
            &kv[3..]
        )));
    }
    let mut d5 = [0.0; 5];
    d5[..d.len()].copy_from_slice(&d);
    CameraModel::new(
        CameraIntrinsics {
            fx: kv[0],
            fy: kv[4],
            cx: kv[2],
            cy: kv[5],
            skew: kv[1],
            width: w,
            height: h,
        },
        Distortion::from_array(d5),
    )
    .map_err(lane_err)
}

// ---------------------------------------------------------------------------
// Stage functions

/// Bilinear resize to `dsize = (width, height)` px, `cv2.resize(img, dsize)`
/// (INTER_LINEAR, half-pixel centres, edge replicated; within 1 level of
/// OpenCV, which uses coarser fixed-point weights). `img`: uint8 `(H, W)` or
/// `(H, W, C)`, at least 2x2. Returns a new image of the same kind.
#[pyfunction]
#[pyo3(signature = (img, dsize))]
fn resize<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    dsize: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let im = read_img(img, "img")?;
    let (w, h) = parse_dsize(dsize, "dsize")?;
    detach(py, || {
        im.geometric(|i| warp::resize(i, w, h), |i| warp::resize_gray(i, w, h))
    })?
    .into_py(py)
}

/// Rotation by `angle_deg` degrees counter-clockwise (as displayed) about the
/// image centre `((W-1)/2, (H-1)/2)`, same size, bilinear, black border:
/// `cv2.warpAffine(img, cv2.getRotationMatrix2D(c, angle_deg, 1), (W, H))`.
#[pyfunction]
#[pyo3(signature = (img, angle_deg))]
fn rotate<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    angle_deg: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let im = read_img(img, "img")?;
    detach(py, || {
        im.geometric(
            |i| warp::rotate(i, angle_deg),
            |i| warp::rotate_gray(i, angle_deg),
        )
    })?
    .into_py(py)
}

/// Lens undistortion keeping the camera matrix, `cv2.undistort(img, K, dist)`:
/// `K` the 3x3 camera matrix (px) of the image's size, `dist` the plumb_bob
/// coefficients `(k1, k2, p1, p2[, k3])` (OpenCV order). Output pixel `p`
/// samples the input at `distort(p)` (bilinear, black outside).
#[pyfunction]
#[pyo3(signature = (img, K, dist))]
#[allow(non_snake_case)]
fn undistort<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    K: &Bound<'py, PyAny>,
    dist: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let im = read_img(img, "img")?;
    let cam = camera_from(K, dist, im.w, im.h)?;
    detach(py, || {
        im.geometric(
            |i| warp::undistort(i, &cam),
            |i| warp::undistort_gray(i, &cam),
        )
    })?
    .into_py(py)
}

/// Perspective warp with the forward homography `H` (3x3, source pixel →
/// output pixel) into `dsize = (width, height)` px, bilinear, black border:
/// `cv2.warpPerspective(img, H, dsize)`.
#[pyfunction]
#[pyo3(signature = (img, H, dsize))]
#[allow(non_snake_case)]
fn warp_perspective<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    H: &Bound<'py, PyAny>,
    dsize: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let im = read_img(img, "img")?;
    let hm = mat3(&read_f64(H, "H", &[&[3, 3]])?);
    let (w, h) = parse_dsize(dsize, "dsize")?;
    detach(py, || {
        im.geometric(
            |i| warp::warp_perspective(i, &hm, w, h),
            |i| warp::warp_perspective_gray(i, &hm, w, h),
        )
    })?
    .into_py(py)
}

/// The homography mapping the 4 points `src` onto `dst` (both `(4, 2)`, px),
/// `cv2.getPerspectiveTransform(src, dst)`; `(3, 3)` float64 with `H[2, 2] = 1`.
/// Three collinear points in either set are a `LanempcError`.
#[pyfunction]
#[pyo3(signature = (src, dst))]
fn get_perspective_transform<'py>(
    py: Python<'py>,
    src: &Bound<'py, PyAny>,
    dst: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    mat3_to_py(py, &homography_from_points(src, dst)?)
}

/// The homography of two `(4, 2)` point arrays (`src` → `dst`, px), as
/// [`perspective_transform`]; shapes and collinear points are `LanempcError`s.
fn homography_from_points(
    src: &Bound<'_, PyAny>,
    dst: &Bound<'_, PyAny>,
) -> PyResult<Matrix3<f64>> {
    let s = read_f64(src, "src", &[&[4, 2]])?;
    let d = read_f64(dst, "dst", &[&[4, 2]])?;
    let p = |v: &[f64]| [[v[0], v[1]], [v[2], v[3]], [v[4], v[5]], [v[6], v[7]]];
    perspective_transform(&p(&s), &p(&d)).map_err(lane_err)
}

/// `(H, W, 3)` image → HSV with OpenCV's 8-bit semantics
/// (`cv2.cvtColor(img, cv2.COLOR_BGR2HSV)` for `order="bgr"`, `COLOR_RGB2HSV`
/// for `"rgb"`): H in 0..=179 (2 degrees per level), S and V in 0..=255.
#[pyfunction]
#[pyo3(signature = (img, order="bgr"))]
fn to_hsv<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    order: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let o = parse_order(order)?;
    let im = read_img(img, "img")?.require_color("img")?;
    let out = detach(py, || Ok(color::to_hsv(&im, o)))?;
    rgb_to_py(py, &out)
}

/// `(H, W, 3)` image → HLS with OpenCV's 8-bit semantics
/// (`cv2.COLOR_BGR2HLS` / `COLOR_RGB2HLS`): H in 0..=180, L and S in 0..=255.
#[pyfunction]
#[pyo3(signature = (img, order="bgr"))]
fn to_hls<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    order: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let o = parse_order(order)?;
    let im = read_img(img, "img")?.require_color("img")?;
    let out = detach(py, || Ok(color::to_hls(&im, o)))?;
    rgb_to_py(py, &out)
}

/// `(H, W, 3)` image → `(H, W)` grey level with OpenCV's fixed-point weights
/// (`cv2.COLOR_BGR2GRAY` / `COLOR_RGB2GRAY`).
#[pyfunction]
#[pyo3(signature = (img, order="bgr"))]
fn to_gray<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    order: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let o = parse_order(order)?;
    let im = read_img(img, "img")?.require_color("img")?;
    let out = detach(py, || Ok(color::to_gray(&im, o)))?;
    gray_to_py(py, &out)
}

/// One scalar channel of a `(H, W, 3)` image as `(H, W)`: `channel` is one of
/// "hsv_h", "hsv_s", "hsv_v", "hls_h", "hls_l", "hls_s", "gray", "red",
/// "green", "blue" (the same values as the corresponding `cv2.cvtColor` plane).
#[pyfunction]
#[pyo3(signature = (img, channel, order="bgr"))]
fn color_channel<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    channel: &str,
    order: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let o = parse_order(order)?;
    let ch = parse_channel(channel)?;
    let im = read_img(img, "img")?.require_color("img")?;
    let out = detach(py, || Ok(color::channel(&im, o, ch)))?;
    gray_to_py(py, &out)
}

/// Gaussian blur, `cv2.GaussianBlur(img, (ksize, ksize), sigma)` bit-exactly
/// (OpenCV's 8-bit fixed-point kernel, `BORDER_REFLECT_101`): `ksize` odd (an
/// int or a square `(k, k)` pair), `sigma` in px (`<= 0`: derived from `ksize`
/// as OpenCV does). Each channel is blurred independently.
#[pyfunction]
#[pyo3(signature = (img, ksize, sigma=0.0))]
fn gaussian_blur<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    ksize: &Bound<'py, PyAny>,
    sigma: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let im = read_img(img, "img")?;
    let k = parse_ksize(ksize, "ksize")?;
    if !sigma.is_finite() {
        return Err(err(format!("sigma must be finite, got {sigma}")));
    }
    detach(py, || {
        im.per_channel(|g| filter::gaussian_blur(g, k, sigma))
    })?
    .into_py(py)
}

/// Binary threshold, `cv2.threshold(img, thresh, maxval, cv2.THRESH_BINARY)[1]`
/// (the image only, not the `(retval, image)` pair): a pixel becomes `maxval`
/// when it is `> floor(thresh)`, else 0 (so `thresh < 0` marks everything and
/// `thresh >= 255` nothing). `maxval` is rounded and clamped to 0..=255.
#[pyfunction]
#[pyo3(signature = (img, thresh, maxval=255.0))]
fn threshold<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    thresh: f64,
    maxval: f64,
) -> PyResult<Bound<'py, PyAny>> {
    if !thresh.is_finite() || !maxval.is_finite() {
        return Err(err(format!(
            "thresh and maxval must be finite, got {thresh}, {maxval}"
        )));
    }
    let mut im = read_img(img, "img")?;
    let t = thresh.floor();
    let m = maxval.round_ties_even().clamp(0.0, 255.0) as u8;
    im = detach(py, move || {
        for p in im.data.iter_mut() {
            *p = if f64::from(*p) > t { m } else { 0 };
        }
        Ok(im)
    })?;
    im.into_py(py)
}

macro_rules! morph_fn {
    ($name:ident, $lk:path, $doc:literal) => {
        #[doc = $doc]
        #[pyfunction]
        #[pyo3(signature = (img, ksize))]
        fn $name<'py>(
            py: Python<'py>,
            img: &Bound<'py, PyAny>,
            ksize: &Bound<'py, PyAny>,
        ) -> PyResult<Bound<'py, PyAny>> {
            let im = read_img(img, "img")?;
            let k = parse_ksize(ksize, "ksize")?;
            detach(py, || im.per_channel(|g| $lk(g, k)))?.into_py(py)
        }
    };
}

morph_fn!(
    erode,
    filter::erode,
    "Erosion with a `ksize x ksize` rectangle (odd `ksize`), `cv2.erode(img, np.ones((k, k)))`: the minimum over the window, pixels outside the image ignored. Per channel."
);
morph_fn!(
    dilate,
    filter::dilate,
    "Dilation with a `ksize x ksize` rectangle, `cv2.dilate(img, np.ones((k, k)))`: the maximum over the window, pixels outside the image ignored. Per channel."
);
morph_fn!(
    morph_open,
    filter::open,
    "Opening (erosion then dilation) with a `ksize x ksize` rectangle, `cv2.morphologyEx(img, cv2.MORPH_OPEN, np.ones((k, k)))`: removes bright blobs that do not contain a k x k square. Per channel."
);
morph_fn!(
    morph_close,
    filter::close,
    "Closing (dilation then erosion) with a `ksize x ksize` rectangle, `cv2.morphologyEx(img, cv2.MORPH_CLOSE, np.ones((k, k)))`. Per channel."
);

/// Column histogram of a binary `(H, W)` image: the number of non-zero pixels
/// per column over rows `row_from..H` (`row_from >= H`: all zeros).
/// Returns `(W,)` uint32.
#[pyfunction]
#[pyo3(signature = (binary, row_from=0))]
fn histogram<'py>(
    py: Python<'py>,
    binary: &Bound<'py, PyAny>,
    row_from: i64,
) -> PyResult<Bound<'py, PyAny>> {
    let g = read_img(binary, "binary")?.require_gray("binary")?;
    let row_from = nonneg(row_from, "row_from", U32MAX)? as u32;
    let h = search::histogram(&g, row_from);
    Ok(Array1::from_vec(h).into_pyarray(py).into_any())
}

fn pixels_to_py<'py>(py: Python<'py>, px: &[[u32; 2]]) -> PyResult<Bound<'py, PyAny>> {
    let a = Array2::from_shape_fn((px.len(), 2), |(i, j)| i64::from(px[i][j]));
    Ok(a.into_pyarray(py).into_any())
}

fn windows_to_py<'py>(py: Python<'py>, w: &[search::Window]) -> PyResult<Bound<'py, PyAny>> {
    let a = Array2::from_shape_fn((w.len(), 4), |(i, j)| {
        let x = &w[i];
        i64::from([x.u_lo, x.v_lo, x.u_hi, x.v_hi][j])
    });
    Ok(a.into_pyarray(py).into_any())
}

fn side_name(s: Side) -> &'static str {
    match s {
        Side::Left => "left",
        Side::Right => "right",
    }
}

fn sliding_to_dict<'py>(
    py: Python<'py>,
    r: &search::SlidingResult,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("left_pixels", pixels_to_py(py, &r.left_pixels)?)?;
    d.set_item("right_pixels", pixels_to_py(py, &r.right_pixels)?)?;
    d.set_item("windows", windows_to_py(py, &r.windows)?)?;
    let sides: Vec<&str> = r.windows.iter().map(|w| side_name(w.side)).collect();
    d.set_item("window_sides", PyList::new(py, sides)?)?;
    let counts: Vec<i64> = r.windows.iter().map(|w| w.pixels as i64).collect();
    d.set_item("window_pixels", Array1::from_vec(counts).into_pyarray(py))?;
    d.set_item("left_base", r.left_base)?;
    d.set_item("right_base", r.right_base)?;
    d.set_item(
        "histogram",
        Array1::from_vec(r.histogram.clone()).into_pyarray(py),
    )?;
    Ok(d)
}

/// Sliding-window lane-line search over rows `row_top..H` of a binary
/// bird's-eye `(H, W)` image (`lanekit::search::sliding_windows`): the
/// histogram of the lowest `histogram_fraction` of the region gives the two
/// bases (`lane_width_px_prior` > 0 favours a pair that far apart), then
/// `n_windows` windows of half width `margin` px are stacked upwards, each
/// recentred on its pixels' mean column when it holds `min_pixels`
/// (`predict=True`: extrapolated from the last two means); `n_windows` at
/// most the image height. Returns a dict:
/// `left_pixels`/`right_pixels` `(N, 2)` int64 `[u, v]` (column, row),
/// `windows` `(K, 4)` int64 `[u_lo, v_lo, u_hi, v_hi]` (half-open),
/// `window_sides` (list of "left"/"right"), `window_pixels` `(K,)`,
/// `left_base`/`right_base` (column or None), `histogram` `(W,)`.
#[pyfunction]
#[pyo3(signature = (binary, row_top=0, n_windows=9, margin=50, min_pixels=30, lane_width_px_prior=0.0, min_separation=50, histogram_fraction=0.5, min_base_count=5, predict=false))]
#[allow(clippy::too_many_arguments)]
fn sliding_windows<'py>(
    py: Python<'py>,
    binary: &Bound<'py, PyAny>,
    row_top: i64,
    n_windows: i64,
    margin: i64,
    min_pixels: i64,
    lane_width_px_prior: f64,
    min_separation: i64,
    histogram_fraction: f64,
    min_base_count: i64,
    predict: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let g = read_img(binary, "binary")?.require_gray("binary")?;
    let row_top = nonneg(row_top, "row_top", U32MAX)? as u32;
    let n_windows = nonneg(n_windows, "n_windows", U32MAX)? as usize;
    let margin = nonneg(margin, "margin", U32MAX)? as u32;
    let min_pixels = nonneg(min_pixels, "min_pixels", SIZE_MAX)? as usize;
    let min_separation = nonneg(min_separation, "min_separation", U32MAX)? as u32;
    let min_base_count = nonneg(min_base_count, "min_base_count", U32MAX)? as u32;
    if n_windows > g.height() as usize {
        return Err(err(format!(
            "n_windows ({n_windows}) must not exceed the image height ({})",
            g.height()
        )));
    }
    let cfg = WindowConfig {
        n_windows,
        margin_px: margin,
        min_pixels,
        lane_width_px_prior,
        min_separation_px: min_separation,
        histogram_fraction,
        min_base_count,
    };
    let r = detach(py, || {
        let mut out = search::SlidingResult::default();
        search::sliding_windows_predict_into(&g, &cfg, row_top, predict, &mut out).map_err(fail)?;
        Ok(out)
    })?;
    guard(|| sliding_to_dict(py, &r))
}

/// Least-squares polynomial `y = c0 + c1 x + ... + c_d x^d` through the
/// samples (`x`, `y` 1-D, same length, finite; `degree` 0..=3), by QR on the
/// centred and scaled abscissa. Returns the coefficients in INCREASING power
/// (as `numpy.polynomial.polynomial.polyfit(x, y, degree)`; reverse them for
/// `numpy.polyfit` / `numpy.polyval`). In the lane search `x` is the
/// bird's-eye row `v` and `y` the column `u`.
#[pyfunction]
#[pyo3(signature = (x, y, degree=2))]
fn fit_poly<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    degree: i64,
) -> PyResult<Bound<'py, PyAny>> {
    let degree = nonneg(degree, "degree", 1 << 20)? as usize;
    let xs = read_f64_1d(x, "x")?;
    let ys = read_f64_1d(y, "y")?;
    if degree > search::MAX_DEGREE {
        return Err(err(format!(
            "degree must be within 0..={}, got {degree}",
            search::MAX_DEGREE
        )));
    }
    let p = detach(py, || search::polyfit(&xs, &ys, degree).map_err(fail))?;
    Ok(poly_to_py(py, &p).into_any())
}

fn poly_to_py<'py>(py: Python<'py>, p: &Poly) -> Bound<'py, numpy::PyArray1<f64>> {
    Array1::from_vec(p.coeffs[..=p.degree.min(3)].to_vec()).into_pyarray(py)
}

/// The overlay of a pipeline's last frame on its bird's-eye image
/// (`lanekit::pipeline::draw_overlay`): the bird's-eye colour image dimmed,
/// binary pixels light grey, left/right line pixels red/blue, sliding windows
/// green, the top of the search region cyan, the fitted lines yellow and the
/// centre line magenta. `(H, W, 3)` uint8 in `order` ("bgr" for `cv2.imshow`,
/// "rgb" for matplotlib).
#[pyfunction]
#[pyo3(signature = (pipeline, order="bgr"))]
fn draw_overlay<'py>(
    py: Python<'py>,
    pipeline: PyRef<'py, PyLanePipeline>,
    order: &str,
) -> PyResult<Bound<'py, PyAny>> {
    pipeline.draw_overlay(py, order)
}

/// The metric bird's-eye configuration of a camera from ONE frame of a
/// straight road driven along (`lanekit::setup::birds_eye_from_straight_road`):
/// the two lane lines are found in the lower image (HLS S > 120 or L > 200
/// paint mask, a Hough vote per side refined by least squares), their
/// vanishing point gives the camera's pitch and yaw (roll 0), and the lane
/// width `lane_width` (m, between the line centres) the camera height (or
/// `camera_height`, m, checked against it within 25 %). `frame`: uint8
/// `(H, W, 3)` in `order`; `camera`: its intrinsics and distortion (None: a
/// pinhole with `assumed_hfov_deg` of horizontal field of view, centred;
/// lateral distances stay metric, distances ahead scale with the true focal
/// length over the assumed one); `camera_ahead`: the camera's distance
/// ahead of the rear axle (m), the vehicle origin (0: under the camera).
/// Returns a "mount" `PipelineConfig` (x forward, y left, metres; grid from
/// where both lines are seen to 8 lane widths ahead at most, +-1.25 lane
/// widths). No two converging lines (blank, noise, a curve, unmarked road),
/// an implausible pose or bad arguments raise `LanempcError`.
#[pyfunction]
#[pyo3(signature = (frame, lane_width, camera_height=None, camera=None, *, order="bgr", assumed_hfov_deg=60.0, camera_ahead=0.0))]
#[allow(clippy::too_many_arguments)]
fn birds_eye_from_straight_road(
    py: Python<'_>,
    frame: &Bound<'_, PyAny>,
    lane_width: f64,
    camera_height: Option<f64>,
    camera: Option<PyRef<'_, PyCamera>>,
    order: &str,
    assumed_hfov_deg: f64,
    camera_ahead: f64,
) -> PyResult<PyPipelineConfig> {
    let img = read_img(frame, "frame")?.require_color("frame")?;
    let opts = lanekit::setup::StraightRoadOptions {
        lane_width,
        camera_height,
        camera: camera.map(|c| c.inner),
        assumed_hfov_deg,
        camera_ahead,
        order: parse_order(order)?,
        ..lanekit::setup::StraightRoadOptions::default()
    };
    let fit = detach(py, move || {
        lanekit::setup::birds_eye_from_straight_road(&img, &opts).map_err(fail)
    })?;
    Ok(PyPipelineConfig { inner: fit.config })
}

// ---------------------------------------------------------------------------
// PipelineConfig

/// Configuration of the lane pipeline (`lanekit::pipeline::PipelineConfig`):
/// geometry (resize, rotation, undistortion, bird's-eye view), binarization,
/// sliding windows, the speed-adaptive region of interest and tracking.
///
/// `PipelineConfig(preset="synthetic_f1tenth", **fields)` starts from a preset
/// ("synthetic_f1tenth" (the default), "synthetic_full_size", "monosim",
/// "udacity_advanced", "udacity_p1") and sets any property given as a keyword.
/// Units: pixels for image quantities, metres, seconds and radians otherwise.
#[pyclass(module = "lanempc._lanempc", name = "PipelineConfig", from_py_object)]
#[derive(Debug, Clone)]
pub struct PyPipelineConfig {
    pub(crate) inner: PipelineConfig,
}

fn preset(name: &str) -> PyResult<PipelineConfig> {
    Ok(match name.to_ascii_lowercase().as_str() {
        "synthetic_f1tenth" => PipelineConfig::synthetic_f1tenth(),
        "synthetic_full_size" => PipelineConfig::synthetic_full_size(),
        "monosim" => PipelineConfig::monosim(),
        "udacity_advanced" => PipelineConfig::udacity_advanced(),
        "udacity_p1" => PipelineConfig::udacity_p1(),
        _ => {
            return Err(err(format!(
                "unknown preset {name:?}; one of synthetic_f1tenth, synthetic_full_size, monosim, udacity_advanced, udacity_p1"
            )))
        }
    })
}

impl PyPipelineConfig {
    fn with_order(inner: PipelineConfig, order: &str) -> PyResult<Self> {
        let mut c = Self { inner };
        c.inner.order = parse_order(order)?;
        Ok(c)
    }

    fn apply(&mut self, key: &str, v: &Bound<'_, PyAny>) -> PyResult<()> {
        match key {
            "input_width" => self.set_input_width(v),
            "input_height" => self.set_input_height(v),
            "order" => self.set_order(v),
            "resize" => self.set_resize(v),
            "rotate_deg" => self.set_rotate_deg(v),
            "channel" => self.set_channel(v),
            "second_channel" => self.set_second_channel(v),
            "local_contrast" => self.set_local_contrast(v),
            "blur_ksize" => self.set_blur_ksize(v),
            "blur_sigma" => self.set_blur_sigma(v),
            "threshold" => self.set_threshold(v),
            "open_ksize" => self.set_open_ksize(v),
            "n_windows" => self.set_n_windows(v),
            "margin_px" => self.set_margin_px(v),
            "min_pixels" => self.set_min_pixels(v),
            "lane_width_px_prior" => self.set_lane_width_px_prior(v),
            "min_separation_px" => self.set_min_separation_px(v),
            "histogram_fraction" => self.set_histogram_fraction(v),
            "min_base_count" => self.set_min_base_count(v),
            "roi_d0" => self.set_roi_d0(v),
            "roi_t_preview" => self.set_roi_t_preview(v),
            "roi_d_min" => self.set_roi_d_min(v),
            "roi_d_max" => self.set_roi_d_max(v),
            "poly_degree" => self.set_poly_degree(v),
            "lane_model" => self.set_lane_model(v),
            "lane_width_nominal" => self.set_lane_width_nominal(v),
            "lane_width_min" => self.set_lane_width_min(v),
            "lane_width_max" => self.set_lane_width_max(v),
            "max_width_variation" => self.set_max_width_variation(v),
            "max_curvature" => self.set_max_curvature(v),
            "smoothing" => self.set_smoothing(v),
            "search_margin_px" => self.set_search_margin_px(v),
            "min_line_pixels" => self.set_min_line_pixels(v),
            "reference_x" => self.set_reference_x(v),
            "filter" => self.set_filter(v),
            _ => Err(err(format!("PipelineConfig has no field {key:?}"))),
        }
    }
}

const U32MAX: i64 = u32::MAX as i64;
const SIZE_MAX: i64 = 1 << 31;

#[pymethods]
impl PyPipelineConfig {
    #[new]
    #[pyo3(signature = (preset="synthetic_f1tenth", **fields))]
    fn py_new(preset: &str, fields: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut c = Self {
            inner: self::preset(preset)?,
        };
        if let Some(f) = fields {
            for (k, v) in f.iter() {
                let key: String = k.extract()?;
                c.apply(&key, &v)?;
            }
        }
        Ok(c)
    }

    /// The 1:10 synthetic car (640x480 pinhole camera 0.15 m high pitched 20°
    /// down; 0.8 m lane; metric bird's-eye 0.4..2.6 m ahead, ±1 m, 100 px/m).
    #[staticmethod]
    #[pyo3(signature = (order="bgr"))]
    fn synthetic_f1tenth(order: &str) -> PyResult<Self> {
        Self::with_order(PipelineConfig::synthetic_f1tenth(), order)
    }

    /// The full-size synthetic car (3.6 m lane; bird's-eye 5..27 m ahead, ±5 m, 40 px/m).
    #[staticmethod]
    #[pyo3(signature = (order="bgr"))]
    fn synthetic_full_size(order: &str) -> PyResult<Self> {
        Self::with_order(PipelineConfig::synthetic_full_size(), order)
    }

    /// The original authors' simulator camera (640x480, 0.83 m high, 30° down;
    /// 1 m lane; HSV V > 30).
    #[staticmethod]
    #[pyo3(signature = (order="bgr"))]
    fn monosim(order: &str) -> PyResult<Self> {
        Self::with_order(PipelineConfig::monosim(), order)
    }

    /// Udacity CarND-Advanced-Lane-Lines dashcam: 1280x720 resized to 640x360,
    /// trapezoid homography to a 640x360 bird's-eye (30 m / 360 rows, 3.7 m /
    /// 350 columns), HLS S > 120 or L > 200.
    #[staticmethod]
    #[pyo3(signature = (order="bgr"))]
    fn udacity_advanced(order: &str) -> PyResult<Self> {
        Self::with_order(PipelineConfig::udacity_advanced(), order)
    }

    /// Udacity CarND-LaneLines-P1 photos: 960x540 resized to 640x360, trapezoid
    /// homography (3.7 m per 320 columns, 30 m / 360 rows).
    #[staticmethod]
    #[pyo3(signature = (order="bgr"))]
    fn udacity_p1(order: &str) -> PyResult<Self> {
        Self::with_order(PipelineConfig::udacity_p1(), order)
    }

    /// Checks every part; raises `LanempcError` saying what is wrong.
    fn validate(&self) -> PyResult<()> {
        self.inner.validate().map_err(lane_err)
    }

    /// Sets (or with `K=None` removes) the undistortion stage of the geometric
    /// chain: `K` (3x3, px) and `dist` (`k1, k2, p1, p2[, k3]`) describe the
    /// camera at the WORKING size, i.e. after `resize` (scale K for a resized
    /// image: `fx, fy` by the factor, `cx` as `(cx + 0.5) s - 0.5`).
    #[pyo3(signature = (K=None, dist=None))]
    #[allow(non_snake_case)]
    fn set_undistort(
        &mut self,
        K: Option<&Bound<'_, PyAny>>,
        dist: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let Some(k) = K else {
            self.inner.geometry.undistort = None;
            return Ok(());
        };
        let (w, h) = self
            .inner
            .geometry
            .working_size(self.inner.input_width, self.inner.input_height);
        let cam = match dist {
            Some(d) => camera_from(k, d, w, h)?,
            None => camera_from(
                k,
                &pyo3::types::PyTuple::new(k.py(), [0.0f64; 5])?.into_any(),
                w,
                h,
            )?,
        };
        self.inner.geometry.undistort = Some(cam);
        Ok(())
    }

    /// Whether the geometric chain undistorts the (resized) frame.
    #[getter]
    fn has_undistort(&self) -> bool {
        self.inner.geometry.undistort.is_some()
    }

    /// Width of the input frames, px.
    #[getter]
    fn input_width(&self) -> u32 {
        self.inner.input_width
    }
    #[setter]
    fn set_input_width(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.input_width = ext_uint(v, "input_width", i64::from(warp::MAX_SIDE))?;
        Ok(())
    }

    /// Height of the input frames, px.
    #[getter]
    fn input_height(&self) -> u32 {
        self.inner.input_height
    }
    #[setter]
    fn set_input_height(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.input_height = ext_uint(v, "input_height", i64::from(warp::MAX_SIDE))?;
        Ok(())
    }

    /// Channel order of the input frames: "bgr" (as `cv2` reads them) or "rgb".
    #[getter]
    fn order(&self) -> &'static str {
        order_name(self.inner.order)
    }
    #[setter]
    fn set_order(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        let s: String = ext(v, "order", "\"bgr\" or \"rgb\"")?;
        self.inner.order = parse_order(&s)?;
        Ok(())
    }

    /// Resize of the input frame before the other stages, `(width, height)` px, or None.
    #[getter]
    fn resize(&self) -> Option<(u32, u32)> {
        self.inner.geometry.resize
    }
    #[setter]
    fn set_resize(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.geometry.resize = if v.is_none() {
            None
        } else {
            Some(parse_dsize(v, "resize")?)
        };
        Ok(())
    }

    /// Rotation of the (resized) frame, degrees counter-clockwise (the seed used 10).
    #[getter]
    fn rotate_deg(&self) -> f64 {
        self.inner.geometry.rotate_deg
    }
    #[setter]
    fn set_rotate_deg(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.geometry.rotate_deg = ext_f64(v, "rotate_deg")?;
        Ok(())
    }

    /// Size `(width, height)` of the bird's-eye image, px (read-only; set by the preset's geometry).
    #[getter]
    fn birds_eye_size(&self) -> (u32, u32) {
        self.inner.geometry.birds_eye.size()
    }

    /// Kind of bird's-eye view: "homography" (pixel homography, metric scale
    /// from the preset's metres per pixel) or "mount" (metric grid from the
    /// camera mounting). Read-only.
    #[getter]
    fn birds_eye_kind(&self) -> &'static str {
        match self.inner.geometry.birds_eye {
            BirdsEye::Homography { .. } => "homography",
            BirdsEye::Mount { .. } => "mount",
        }
    }

    /// The forward homography (working image px → bird's-eye px, 3x3) of a
    /// "homography" bird's-eye view, None for a "mount" one. Read-only.
    #[getter]
    fn homography<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        match &self.inner.geometry.birds_eye {
            BirdsEye::Homography { h, .. } => Ok(Some(mat3_to_py(py, h)?)),
            BirdsEye::Mount { .. } => Ok(None),
        }
    }

    /// Makes the bird's-eye view metric from the camera and its pose on the
    /// car ("mount" kind): each bird's-eye pixel is a point of the ground grid
    /// `grid = (x_near, x_far, y_left, y_right, px_per_m)` (m ahead of the rear
    /// axle, m left, px/m), projected through `mount` and `camera`. `camera`
    /// describes the WORKING image (after `resize`; use `Camera.scaled`), with
    /// its distortion. `grid=None` keeps the current grid of a "mount" view
    /// (so the window search's pixel sizes stay right); a "homography" view
    /// needs one. Raises `LanempcError` naming what is wrong.
    #[pyo3(signature = (camera, mount, grid=None))]
    fn set_birds_eye_mount(
        &mut self,
        camera: PyRef<'_, PyCamera>,
        mount: PyRef<'_, PyCameraMount>,
        grid: Option<GridTuple>,
    ) -> PyResult<()> {
        let grid = match (grid, &self.inner.geometry.birds_eye) {
            (Some((x_near, x_far, y_left, y_right, px_per_m)), _) => BirdsEyeGrid {
                x_near,
                x_far,
                y_left,
                y_right,
                px_per_m,
            },
            (None, BirdsEye::Mount { grid, .. }) => *grid,
            (None, BirdsEye::Homography { .. }) => {
                return Err(input_err(
                    "set_birds_eye_mount: this pipeline's bird's-eye view is a homography; \
                     pass grid=(x_near, x_far, y_left, y_right, px_per_m)",
                ))
            }
        };
        grid.validate().map_err(lane_err)?;
        let cam = camera.inner;
        cam.validate().map_err(lane_err)?;
        let (w, h) = self
            .inner
            .geometry
            .working_size(self.inner.input_width, self.inner.input_height);
        if (cam.intrinsics.width, cam.intrinsics.height) != (w, h) {
            return Err(input_err(format!(
                "set_birds_eye_mount: the camera is {}x{} px but the working image is {w}x{h} \
                 (scale it with Camera.scaled)",
                cam.intrinsics.width, cam.intrinsics.height
            )));
        }
        self.inner.geometry.birds_eye = BirdsEye::Mount {
            camera: cam,
            mount: mount.inner,
            grid,
        };
        Ok(())
    }

    /// Makes the bird's-eye view the homography taking the 4 points `src`
    /// (WORKING image px, after `resize`; `(4, 2)`) to the 4 points `dst`
    /// (bird's-eye px), on a `size = (width, height)` px bird's-eye image
    /// ("homography" kind), as `cv2.getPerspectiveTransform` and
    /// `cv2.warpPerspective` would. Its metric scale: the bottom row is
    /// `x_near` m ahead of the rear axle, each row up adds `m_per_row` m,
    /// each column right subtracts `m_per_col` m from `y`, and the car's
    /// centre line is column `center_col` (None: the middle column). The
    /// window search works in bird's-eye pixels: set `lane_width_px_prior`
    /// (and the margins) for the new scale. Collinear points, a bad size or
    /// scale are a `LanempcError`.
    #[pyo3(signature = (src, dst, size, x_near, m_per_row, m_per_col, center_col=None))]
    #[allow(clippy::too_many_arguments)]
    fn set_birds_eye_points(
        &mut self,
        src: &Bound<'_, PyAny>,
        dst: &Bound<'_, PyAny>,
        size: &Bound<'_, PyAny>,
        x_near: f64,
        m_per_row: f64,
        m_per_col: f64,
        center_col: Option<f64>,
    ) -> PyResult<()> {
        let h = homography_from_points(src, dst)?;
        let (width, height) = parse_dsize(size, "size")?;
        let scale = pipeline::PixelScale {
            x_near,
            m_per_row,
            m_per_col,
            center_col,
        };
        let mut next = self.inner.clone();
        next.geometry.birds_eye = BirdsEye::Homography { h, width, height };
        next.pixel_scale = scale;
        next.validate().map_err(lane_err)?;
        self.inner = next;
        Ok(())
    }

    /// The camera, mount and grid `(x_near, x_far, y_left, y_right, px_per_m)`
    /// of a "mount" bird's-eye view; None for a "homography" one. Read-only.
    #[getter]
    fn birds_eye_mount(&self) -> Option<(PyCamera, PyCameraMount, GridTuple)> {
        match &self.inner.geometry.birds_eye {
            BirdsEye::Mount {
                camera,
                mount,
                grid,
            } => Some((
                PyCamera { inner: *camera },
                PyCameraMount { inner: *mount },
                (
                    grid.x_near,
                    grid.x_far,
                    grid.y_left,
                    grid.y_right,
                    grid.px_per_m,
                ),
            )),
            BirdsEye::Homography { .. } => None,
        }
    }

    /// Channel thresholded on the bird's-eye image: "hsv_h", "hsv_s", "hsv_v",
    /// "hls_h", "hls_l", "hls_s", "gray", "red", "green" or "blue".
    #[getter]
    fn channel(&self) -> &'static str {
        channel_name(self.inner.threshold.channel)
    }
    #[setter]
    fn set_channel(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        let s: String = ext(v, "channel", "a channel name")?;
        self.inner.threshold.channel = parse_channel(&s)?;
        Ok(())
    }

    /// Optional second channel test `(channel, threshold, "or" | "and")`
    /// merged with the first before the opening, or None.
    #[getter]
    fn second_channel(&self) -> Option<(&'static str, u8, &'static str)> {
        self.inner.threshold.second.map(|s| {
            (
                channel_name(s.channel),
                s.threshold,
                match s.combine {
                    Combine::Or => "or",
                    Combine::And => "and",
                },
            )
        })
    }
    #[setter]
    fn set_second_channel(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        if v.is_none() {
            self.inner.threshold.second = None;
            return Ok(());
        }
        let (c, t, m): (String, i64, String) = ext(
            v,
            "second_channel",
            "None or a (channel, threshold, \"or\"|\"and\") tuple",
        )?;
        if !(0..=255).contains(&t) {
            return Err(err(format!(
                "second_channel threshold must be within 0..=255, got {t}"
            )));
        }
        let combine = match m.to_ascii_lowercase().as_str() {
            "or" => Combine::Or,
            "and" => Combine::And,
            _ => return Err(err(format!("combine must be \"or\" or \"and\", got {m:?}"))),
        };
        self.inner.threshold.second = Some(SecondChannel {
            channel: parse_channel(&c)?,
            threshold: t as u8,
            combine,
        });
        Ok(())
    }

    /// Optional local-contrast test `(ksize, ratio, min_contrast)`, OR-ed
    /// with the threshold, or None: a pixel is also marked when its blurred
    /// and unblurred values are at least `ratio` times, and `min_contrast`
    /// grey levels above, the `ksize` x `ksize` opening of the blurred
    /// channel (a white top-hat: markings in shadow; lanekit::contrast).
    /// The synthetic presets use (15, 2.0, 20).
    #[getter]
    fn local_contrast(&self) -> Option<(usize, f64, u8)> {
        self.inner
            .threshold
            .local
            .map(|l| (l.ksize, l.ratio, l.min_contrast))
    }
    #[setter]
    fn set_local_contrast(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        if v.is_none() {
            self.inner.threshold.local = None;
            return Ok(());
        }
        let (k, ratio, c): (i64, f64, i64) = ext(
            v,
            "local_contrast",
            "None or a (ksize, ratio, min_contrast) tuple",
        )?;
        if !(0..=255).contains(&c) {
            return Err(err(format!(
                "local_contrast min_contrast must be within 0..=255, got {c}"
            )));
        }
        let lc = LocalContrast {
            ksize: usize::try_from(k).unwrap_or(0),
            ratio,
            min_contrast: c as u8,
        };
        lc.validate().map_err(lane_err)?;
        self.inner.threshold.local = Some(lc);
        Ok(())
    }

    /// Gaussian blur kernel size (odd, 1 = none), px.
    #[getter]
    fn blur_ksize(&self) -> usize {
        self.inner.threshold.blur_ksize
    }
    #[setter]
    fn set_blur_ksize(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.threshold.blur_ksize = parse_ksize(v, "blur_ksize")?;
        Ok(())
    }

    /// Gaussian sigma, px (<= 0: OpenCV's default for the kernel size).
    #[getter]
    fn blur_sigma(&self) -> f64 {
        self.inner.threshold.blur_sigma
    }
    #[setter]
    fn set_blur_sigma(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.threshold.blur_sigma = ext_f64(v, "blur_sigma")?;
        Ok(())
    }

    /// A pixel is marked when its blurred channel value is > threshold (0..=255).
    #[getter]
    fn threshold(&self) -> u8 {
        self.inner.threshold.threshold
    }
    #[setter]
    fn set_threshold(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.threshold.threshold = ext_uint(v, "threshold", 255)?;
        Ok(())
    }

    /// Opening kernel size (odd, 1 = none), px.
    #[getter]
    fn open_ksize(&self) -> usize {
        self.inner.threshold.open_ksize
    }
    #[setter]
    fn set_open_ksize(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.threshold.open_ksize = parse_ksize(v, "open_ksize")?;
        Ok(())
    }

    /// Number of sliding windows stacked over the search region (>= 1).
    #[getter]
    fn n_windows(&self) -> usize {
        self.inner.windows.n_windows
    }
    #[setter]
    fn set_n_windows(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.windows.n_windows = ext_uint(v, "n_windows", 4096)?;
        Ok(())
    }

    /// Half width of a sliding window, bird's-eye px.
    #[getter]
    fn margin_px(&self) -> u32 {
        self.inner.windows.margin_px
    }
    #[setter]
    fn set_margin_px(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.windows.margin_px = ext_uint(v, "margin_px", i64::from(warp::MAX_SIDE))?;
        Ok(())
    }

    /// Pixels a window needs to recentre the next one on their mean column.
    #[getter]
    fn min_pixels(&self) -> usize {
        self.inner.windows.min_pixels
    }
    #[setter]
    fn set_min_pixels(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.windows.min_pixels = ext_uint(v, "min_pixels", SIZE_MAX)?;
        Ok(())
    }

    /// Expected distance between the two lane bases, bird's-eye px (0 = no prior).
    #[getter]
    fn lane_width_px_prior(&self) -> f64 {
        self.inner.windows.lane_width_px_prior
    }
    #[setter]
    fn set_lane_width_px_prior(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.windows.lane_width_px_prior = ext_f64(v, "lane_width_px_prior")?;
        Ok(())
    }

    /// Minimum distance between the two bases, px.
    #[getter]
    fn min_separation_px(&self) -> u32 {
        self.inner.windows.min_separation_px
    }
    #[setter]
    fn set_min_separation_px(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.windows.min_separation_px = ext_uint(v, "min_separation_px", U32MAX)?;
        Ok(())
    }

    /// Fraction (0, 1] of the search region, from its near edge, summed by the histogram.
    #[getter]
    fn histogram_fraction(&self) -> f64 {
        self.inner.windows.histogram_fraction
    }
    #[setter]
    fn set_histogram_fraction(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.windows.histogram_fraction = ext_f64(v, "histogram_fraction")?;
        Ok(())
    }

    /// Minimum histogram count for a base to exist.
    #[getter]
    fn min_base_count(&self) -> u32 {
        self.inner.windows.min_base_count
    }
    #[setter]
    fn set_min_base_count(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.windows.min_base_count = ext_uint(v, "min_base_count", U32MAX)?;
        Ok(())
    }

    /// Far edge of the search region at standstill, m ahead (the far edge is
    /// `clamp(roi_d0 + |v| roi_t_preview, roi_d_min, roi_d_max)`).
    #[getter]
    fn roi_d0(&self) -> f64 {
        self.inner.roi.d0
    }
    #[setter]
    fn set_roi_d0(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.roi.d0 = ext_f64(v, "roi_d0")?;
        Ok(())
    }

    /// Preview time of the region of interest, s.
    #[getter]
    fn roi_t_preview(&self) -> f64 {
        self.inner.roi.t_preview
    }
    #[setter]
    fn set_roi_t_preview(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.roi.t_preview = ext_f64(v, "roi_t_preview")?;
        Ok(())
    }

    /// Lower clamp of the far edge, m.
    #[getter]
    fn roi_d_min(&self) -> f64 {
        self.inner.roi.d_min
    }
    #[setter]
    fn set_roi_d_min(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.roi.d_min = ext_f64(v, "roi_d_min")?;
        Ok(())
    }

    /// Upper clamp of the far edge, m.
    #[getter]
    fn roi_d_max(&self) -> f64 {
        self.inner.roi.d_max
    }
    #[setter]
    fn set_roi_d_max(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.roi.d_max = ext_f64(v, "roi_d_max")?;
        Ok(())
    }

    /// Degree of the lane-line polynomials (1..=3).
    #[getter]
    fn poly_degree(&self) -> usize {
        self.inner.poly_degree
    }
    #[setter]
    fn set_poly_degree(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.poly_degree = ext_uint(v, "poly_degree", 3)?;
        Ok(())
    }

    /// Where the scalars come from: "arc" (concentric circular arcs fitted to
    /// both lines, the default) or "polynomial" (the polynomial centre line).
    #[getter]
    fn lane_model(&self) -> &'static str {
        match self.inner.tracker.lane_model {
            LaneModel::Arc => "arc",
            LaneModel::Polynomial => "polynomial",
        }
    }
    #[setter]
    fn set_lane_model(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        let s: String = ext(v, "lane_model", "\"arc\" or \"polynomial\"")?;
        self.inner.tracker.lane_model = match s.to_ascii_lowercase().as_str() {
            "arc" => LaneModel::Arc,
            "polynomial" => LaneModel::Polynomial,
            _ => {
                return Err(err(format!(
                    "lane_model must be \"arc\" or \"polynomial\", got {s:?}"
                )))
            }
        };
        Ok(())
    }

    /// Nominal lane width (m), used to infer a lost side.
    #[getter]
    fn lane_width_nominal(&self) -> f64 {
        self.inner.tracker.lane_width_nominal
    }
    #[setter]
    fn set_lane_width_nominal(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.tracker.lane_width_nominal = ext_f64(v, "lane_width_nominal")?;
        Ok(())
    }

    /// Smallest plausible lane width, m.
    #[getter]
    fn lane_width_min(&self) -> f64 {
        self.inner.tracker.lane_width_min
    }
    #[setter]
    fn set_lane_width_min(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.tracker.lane_width_min = ext_f64(v, "lane_width_min")?;
        Ok(())
    }

    /// Largest plausible lane width, m.
    #[getter]
    fn lane_width_max(&self) -> f64 {
        self.inner.tracker.lane_width_max
    }
    #[setter]
    fn set_lane_width_max(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.tracker.lane_width_max = ext_f64(v, "lane_width_max")?;
        Ok(())
    }

    /// Largest accepted variation of the width between the near and far edges, m.
    #[getter]
    fn max_width_variation(&self) -> f64 {
        self.inner.tracker.max_width_variation
    }
    #[setter]
    fn set_max_width_variation(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.tracker.max_width_variation = ext_f64(v, "max_width_variation")?;
        Ok(())
    }

    /// Largest plausible curvature, 1/m.
    #[getter]
    fn max_curvature(&self) -> f64 {
        self.inner.tracker.max_curvature
    }
    #[setter]
    fn set_max_curvature(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.tracker.max_curvature = ext_f64(v, "max_curvature")?;
        Ok(())
    }

    /// Weight of the new fit in the frame-to-frame smoothing (0..=1; 1 = no smoothing).
    #[getter]
    fn smoothing(&self) -> f64 {
        self.inner.tracker.smoothing
    }
    #[setter]
    fn set_smoothing(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.tracker.smoothing = ext_f64(v, "smoothing")?;
        Ok(())
    }

    /// Half width of the search band around the previous fit, bird's-eye px.
    #[getter]
    fn search_margin_px(&self) -> u32 {
        self.inner.tracker.search_margin_px
    }
    #[setter]
    fn set_search_margin_px(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.tracker.search_margin_px =
            ext_uint(v, "search_margin_px", i64::from(warp::MAX_SIDE))?;
        Ok(())
    }

    /// Pixels a line needs to be measured.
    #[getter]
    fn min_line_pixels(&self) -> usize {
        self.inner.tracker.min_line_pixels
    }
    #[setter]
    fn set_min_line_pixels(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.tracker.min_line_pixels = ext_uint(v, "min_line_pixels", SIZE_MAX)?;
        Ok(())
    }

    /// Distance ahead of the vehicle origin at which the scalars are evaluated, m.
    #[getter]
    fn reference_x(&self) -> f64 {
        self.inner.tracker.reference_x
    }
    #[setter]
    fn set_reference_x(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        self.inner.tracker.reference_x = ext_f64(v, "reference_x")?;
        Ok(())
    }

    /// The lane filter's parameters (`lanekit::tracker::FilterConfig`) as a
    /// new dict: `enabled` (the filter on, or the per-frame detector with
    /// smoothing), its random-walk noise densities, odometry noise, priors,
    /// gates and the lost bounds (units in the Rust docs; "per metre" is per
    /// metre travelled). Assigning a dict changes the fields it names:
    /// `cfg.filter = {"enabled": False}`; an unknown name, a wrong type or a
    /// value the filter rejects raises `LanempcError` and changes nothing.
    #[getter]
    fn filter<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in filter_fields(&self.inner.tracker.filter)? {
            match v {
                serde_json::Value::Bool(b) => d.set_item(k, b)?,
                serde_json::Value::Number(n) if n.is_u64() => d.set_item(k, n.as_u64())?,
                serde_json::Value::Number(n) => d.set_item(k, n.as_f64())?,
                other => return Err(err(format!("filter field {k}: unexpected {other}"))),
            }
        }
        Ok(d)
    }
    #[setter]
    fn set_filter(&mut self, v: &Bound<'_, PyAny>) -> PyResult<()> {
        let given: Bound<'_, PyDict> = ext(v, "filter", "a dict of filter fields")?;
        let mut fields = filter_fields(&self.inner.tracker.filter)?;
        for (k, val) in given.iter() {
            let key: String = ext(&k, "a filter field name", "a str")?;
            let name = format!("filter[{key:?}]");
            let new = match fields.get(&key) {
                Some(serde_json::Value::Bool(_)) => {
                    serde_json::Value::from(ext::<bool>(&val, &name, "a bool")?)
                }
                Some(serde_json::Value::Number(n)) if n.is_u64() => {
                    serde_json::Value::from(ext_uint::<u64>(&val, &name, SIZE_MAX)?)
                }
                Some(_) => serde_json::Value::from(ext_f64(&val, &name)?),
                None => {
                    let known: Vec<&String> = fields.keys().collect();
                    return Err(err(format!(
                        "the filter has no field {key:?}; its fields: {known:?}"
                    )));
                }
            };
            fields.insert(key, new);
        }
        let f: lanekit::tracker::FilterConfig =
            serde_json::from_value(serde_json::Value::Object(fields))
                .map_err(|e| err(e.to_string()))?;
        f.validate().map_err(lane_err)?;
        self.inner.tracker.filter = f;
        Ok(())
    }

    /// The settable fields as a dict (keyword arguments of the constructor).
    fn to_dict<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(slf.py());
        for k in FIELDS.iter().chain(&["filter"]) {
            d.set_item(*k, slf.getattr(*k)?)?;
        }
        Ok(d)
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        let mut parts = Vec::with_capacity(FIELDS.len());
        for k in FIELDS {
            parts.push(format!("{k}={}", slf.getattr(*k)?.repr()?));
        }
        Ok(format!("PipelineConfig({})", parts.join(", ")))
    }
}

/// The filter's fields by name, as serde writes them.
fn filter_fields(
    f: &lanekit::tracker::FilterConfig,
) -> PyResult<serde_json::Map<String, serde_json::Value>> {
    match serde_json::to_value(f).map_err(|e| err(e.to_string()))? {
        serde_json::Value::Object(m) => Ok(m),
        other => Err(err(format!("filter config serialised as {other}"))),
    }
}

/// The scalar fields (the repr's; `to_dict` adds the `filter` dict).
const FIELDS: &[&str] = &[
    "input_width",
    "input_height",
    "order",
    "resize",
    "rotate_deg",
    "channel",
    "second_channel",
    "local_contrast",
    "blur_ksize",
    "blur_sigma",
    "threshold",
    "open_ksize",
    "n_windows",
    "margin_px",
    "min_pixels",
    "lane_width_px_prior",
    "min_separation_px",
    "histogram_fraction",
    "min_base_count",
    "roi_d0",
    "roi_t_preview",
    "roi_d_min",
    "roi_d_max",
    "poly_degree",
    "lane_model",
    "lane_width_nominal",
    "lane_width_min",
    "lane_width_max",
    "max_width_variation",
    "max_curvature",
    "smoothing",
    "search_margin_px",
    "min_line_pixels",
    "reference_x",
];

// ---------------------------------------------------------------------------
// LaneEstimate

/// The lane in the vehicle frame (ISO: x forward, y left, metres, origin at
/// the rear-axle centre on the ground), as `lanekit::search::LaneEstimate`.
///
/// `status` "ok" (both lines), "one_side" (one line, the other inferred) or
/// "lost" (then the polynomials are None and the scalars 0). Scalars at
/// `x = reference_x`: `offset` (m, e_y, positive when the car is LEFT of the
/// centre line), `heading` (rad, car heading minus lane heading, positive when
/// the car points left of the lane), `curvature` (1/m, positive = bends left),
/// `lane_width` (m). Lines `left`, `right`, `center` are polynomial
/// coefficients of `y(x)` (m) in increasing power, or None.
///
/// The origin is the REAR AXLE; the controllers (`mpc.Mpc`, `Pid`,
/// `Stanley`, `PurePursuit`, `Lqr`) take the car's state at its CoG, `l_r`
/// ahead. `lane.center_path(estimate, x, y, yaw)` gives the centre line as
/// a world-frame `vehicle.Path` for them.
#[pyclass(module = "lanempc._lanempc", name = "LaneEstimate", frozen)]
#[derive(Debug, Clone)]
pub struct PyLaneEstimate {
    inner: LaneEstimate,
}

fn status_name(s: LaneStatus) -> &'static str {
    match s {
        LaneStatus::Ok => "ok",
        LaneStatus::OneSide => "one_side",
        LaneStatus::Predicted => "predicted",
        LaneStatus::Lost => "lost",
    }
}

#[pymethods]
impl PyLaneEstimate {
    /// Detection status: "ok", "one_side", "predicted" (carried by the
    /// tracker's motion model alone) or "lost".
    #[getter]
    fn status(&self) -> &'static str {
        status_name(self.inner.status)
    }

    /// Confidence in [0, 1] (pixel support, coverage and sanity).
    #[getter]
    fn confidence(&self) -> f64 {
        self.inner.confidence
    }

    /// Lateral offset e_y of the car from the lane centre line, m (positive = car left of the centre).
    #[getter]
    fn offset(&self) -> f64 {
        self.inner.lateral_offset
    }

    /// Heading error, rad: car heading minus lane heading (positive = car points left of the lane).
    #[getter]
    fn heading(&self) -> f64 {
        self.inner.heading_error
    }

    /// Curvature of the centre line, 1/m (positive = bends left).
    #[getter]
    fn curvature(&self) -> f64 {
        self.inner.curvature
    }

    /// Lane width, m.
    #[getter]
    fn lane_width(&self) -> f64 {
        self.inner.lane_width
    }

    /// Left line `y(x)` coefficients (m; increasing power of x in m), or None.
    #[getter]
    fn left<'py>(&self, py: Python<'py>) -> Option<Bound<'py, numpy::PyArray1<f64>>> {
        self.inner.left.map(|p| poly_to_py(py, &p))
    }

    /// Right line `y(x)` coefficients (m; increasing power), or None.
    #[getter]
    fn right<'py>(&self, py: Python<'py>) -> Option<Bound<'py, numpy::PyArray1<f64>>> {
        self.inner.right.map(|p| poly_to_py(py, &p))
    }

    /// Centre line `y(x)` coefficients (m; increasing power): the mean of left and right, or None.
    #[getter]
    fn center<'py>(&self, py: Python<'py>) -> Option<Bound<'py, numpy::PyArray1<f64>>> {
        self.inner.center.map(|p| poly_to_py(py, &p))
    }

    /// Pixels supporting the left line (0 when inferred).
    #[getter]
    fn left_pixels(&self) -> usize {
        self.inner.left_pixels
    }

    /// Pixels supporting the right line (0 when inferred).
    #[getter]
    fn right_pixels(&self) -> usize {
        self.inner.right_pixels
    }

    /// Distance ahead at which the scalars are evaluated, m.
    #[getter]
    fn reference_x(&self) -> f64 {
        self.inner.reference_x
    }

    /// The centre line as a circular arc relative to the vehicle origin:
    /// dict with `offset` (m, origin left of the arc +), `heading` (rad, the
    /// direction of the arc's tangent at the foot of the perpendicular from
    /// the origin, in the vehicle frame, left +: the LANE's heading seen from
    /// the car, so about `-LaneEstimate.heading`, which is the car's heading
    /// relative to the lane) and
    /// `curvature` (1/m, left +); None when the lane model is "polynomial",
    /// the arc fit failed its checks, or the lane is lost.
    #[getter]
    fn center_arc<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(a) = self.inner.center_arc else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("offset", a.offset)?;
        d.set_item("heading", a.heading)?;
        d.set_item("curvature", a.curvature)?;
        Ok(Some(d))
    }

    /// Samples the centre line at `x = x0 + i ds` for `i = 0..=floor(s_max / ds)`
    /// (m ahead of the vehicle origin): `(N, 2)` vehicle-frame points `[x, y]`
    /// (m), or `(N, 4)` `[x, y, heading (rad), curvature (1/m)]` with
    /// `full=True`. On an arc centre line the points lie exactly on the arc
    /// (past a bend's extreme in x they continue along it, so x is then the
    /// sample's true x). `(0, 2|4)` when there is no centre line (lost).
    /// `s_max` is the span sampled from `x0` (not an end point); the Rust
    /// `LaneEstimate::sample_center(x0, ds, out)` takes `x0` first and fills
    /// a buffer instead.
    #[pyo3(signature = (s_max, ds, x0=0.0, full=false))]
    fn sample_center<'py>(
        &self,
        py: Python<'py>,
        s_max: f64,
        ds: f64,
        x0: f64,
        full: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        if !(s_max.is_finite() && s_max >= 0.0 && ds.is_finite() && ds > 0.0 && x0.is_finite()) {
            return Err(err(format!(
                "sample_center needs finite s_max >= 0, ds > 0 and x0, got {s_max}, {ds}, {x0}"
            )));
        }
        let n = (s_max / ds + 1e-9).floor() + 1.0;
        if n > 1e7 {
            return Err(err(format!(
                "sample_center: {n} samples requested (s_max / ds too large; at most 1e7)"
            )));
        }
        let mut out = vec![[0.0; 4]; n as usize];
        let got = self.inner.sample_center(x0, ds, &mut out);
        out.truncate(got);
        let cols = if full { 4 } else { 2 };
        let a = Array2::from_shape_fn((out.len(), cols), |(i, j)| out[i][j]);
        Ok(a.into_pyarray(py).into_any())
    }

    /// The estimate as a dict (polynomials as lists, `center_arc` as a dict or None).
    fn to_dict<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(slf.py());
        for k in [
            "status",
            "confidence",
            "offset",
            "heading",
            "curvature",
            "lane_width",
            "left",
            "right",
            "center",
            "left_pixels",
            "right_pixels",
            "reference_x",
            "center_arc",
        ] {
            let v = slf.getattr(k)?;
            let v = if v.hasattr("tolist")? {
                v.call_method0("tolist")?
            } else {
                v
            };
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let e = &self.inner;
        format!(
            "LaneEstimate(status='{}', offset={:.4}, heading={:.5}, curvature={:.6}, lane_width={:.3}, confidence={:.2})",
            status_name(e.status),
            e.lateral_offset,
            e.heading_error,
            e.curvature,
            e.lane_width,
            e.confidence
        )
    }
}

// ---------------------------------------------------------------------------
// LanePipeline

/// The per-frame lane detector (`lanekit::pipeline::LanePipeline`): one
/// precomputed remap (resize → rotate → undistort → bird's-eye), binarization,
/// sliding-window / around-previous search with tracking, output in the
/// vehicle frame. Built once per configuration; `process` allocates nothing
/// in Rust and releases the GIL. Stage buffers of the last frame are
/// available as numpy arrays (copies).
#[pyclass(module = "lanempc._lanempc", name = "LanePipeline")]
#[derive(Debug)]
pub struct PyLanePipeline {
    inner: pipeline::LanePipeline,
    copied: bool,
}

impl PyLanePipeline {
    fn draw_overlay<'py>(&self, py: Python<'py>, order: &str) -> PyResult<Bound<'py, PyAny>> {
        let o = parse_order(order)?;
        let mut img = pipeline::draw_overlay(&self.inner);
        if o == ChannelOrder::Bgr {
            warp::swap_red_blue_mut(&mut img);
        }
        guard(|| rgb_to_py(py, &img))
    }
}

#[pymethods]
impl PyLanePipeline {
    /// Validates `config` (default: `PipelineConfig()`) and builds the remap table and buffers.
    #[new]
    #[pyo3(signature = (config=None))]
    fn py_new(py: Python<'_>, config: Option<PyPipelineConfig>) -> PyResult<Self> {
        let cfg = config.map(|c| c.inner).unwrap_or_default();
        let inner = detach(py, || pipeline::LanePipeline::new(cfg).map_err(fail))?;
        Ok(Self {
            inner,
            copied: false,
        })
    }

    /// Processes one frame: `(H, W, 3)` uint8 in the configured channel order
    /// and size (`config.input_height`, `config.input_width`), at the
    /// longitudinal speed `speed` (m/s; sets the region of interest). A
    /// C-contiguous frame is read in place; any other layout is copied first.
    /// A lane that is not found is a status ("lost"), not an error.
    #[pyo3(signature = (frame, speed=0.0))]
    fn process(
        &mut self,
        py: Python<'_>,
        frame: &Bound<'_, PyAny>,
        speed: f64,
    ) -> PyResult<PyLaneEstimate> {
        if !speed.is_finite() {
            return Err(err(format!("speed must be finite, got {speed}")));
        }
        let a = ndarray(frame, "frame")?;
        let dt = a.dtype();
        if !dt.is_equiv_to(&dtype::<u8>(py)) {
            return Err(err(format!(
                "frame must be an (H, W, 3) uint8 image, got dtype {}",
                dt.str()
                    .map(|s| s.to_string())
                    .unwrap_or_else(|_| "?".into())
            )));
        }
        let cfg = self.inner.config();
        let (w, h) = (cfg.input_width as usize, cfg.input_height as usize);
        if a.shape() != [h, w, 3] {
            return Err(err(format!(
                "frame has shape {}; the pipeline is configured for ({h}, {w}, 3) (H, W, 3) uint8 frames",
                shape_text(a.shape())
            )));
        }
        let arr = a.cast::<PyArray3<u8>>()?;
        let ro = arr
            .try_readonly()
            .map_err(|e| err(format!("frame: cannot be read ({e})")))?;
        let inner = &mut self.inner;
        let (wu, hu) = (w as u32, h as u32);
        // `as_slice` also accepts Fortran order: only C order is read in place.
        let (est, copied) = match ro.as_slice() {
            Ok(s) if arr.is_c_contiguous() => detach(py, move || {
                let img = ImageBuffer::<Rgb<u8>, &[u8]>::from_raw(wu, hu, s)
                    .ok_or_else(|| Fail::Input("frame buffer too small".into()))?;
                let e = inner.process(&img, speed).map_err(fail)?.clone();
                Ok((e, false))
            })?,
            _ => {
                let v: Vec<u8> = ro.as_array().iter().copied().collect();
                detach(py, move || {
                    let img = RgbImage::from_raw(wu, hu, v)
                        .ok_or_else(|| Fail::Input("frame buffer too small".into()))?;
                    let e = inner.process(&img, speed).map_err(fail)?.clone();
                    Ok((e, true))
                })?
            }
        };
        self.copied = copied;
        Ok(PyLaneEstimate { inner: est })
    }

    /// Whether the last `process` had to copy the frame (not C-contiguous).
    #[getter]
    fn last_frame_copied(&self) -> bool {
        self.copied
    }

    /// Forgets the tracking history (the next frame starts with sliding windows).
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The configuration (a copy).
    #[getter]
    fn config(&self) -> PyPipelineConfig {
        PyPipelineConfig {
            inner: self.inner.config().clone(),
        }
    }

    /// The last estimate.
    #[getter]
    fn estimate(&self) -> PyLaneEstimate {
        PyLaneEstimate {
            inner: self.inner.estimate().clone(),
        }
    }

    /// Input frame size `(width, height)`, px.
    #[getter]
    fn input_size(&self) -> (u32, u32) {
        let c = self.inner.config();
        (c.input_width, c.input_height)
    }

    /// Bird's-eye image size `(width, height)`, px.
    #[getter]
    fn birds_eye_size(&self) -> (u32, u32) {
        self.inner.birds_eye().dimensions()
    }

    /// The last bird's-eye colour image `(h, w, 3)` uint8 (input channel order).
    #[getter]
    fn birds_eye<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        rgb_to_py(py, self.inner.birds_eye())
    }

    /// The last binary bird's-eye mask `(h, w)` uint8 (0/255), after the
    /// opening and the removal of runs touching the edge of the camera's view.
    #[getter]
    fn binary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        gray_to_py(py, self.inner.binary())
    }

    /// The last blurred threshold channel `(h, w)` uint8 (weights of the arc
    /// fit; zeros when intensity weighting is off).
    #[getter]
    fn intensity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        gray_to_py(py, self.inner.intensity())
    }

    /// Where the bird's-eye image sees the camera frame (255), shrunk by the
    /// blur and opening radii plus one pixel, `(h, w)` uint8.
    #[getter]
    fn valid_mask<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        gray_to_py(py, self.inner.valid_mask())
    }

    /// The last sliding windows `(K, 4)` int64 `[u_lo, v_lo, u_hi, v_hi]`
    /// (bird's-eye px, half-open); stale/empty when the frame was tracked
    /// around the previous fit (see `method`).
    #[getter]
    fn windows<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        windows_to_py(py, self.inner.windows())
    }

    /// Side ("left"/"right") of each window of `windows`.
    #[getter]
    fn window_sides(&self) -> Vec<&'static str> {
        self.inner
            .windows()
            .iter()
            .map(|w| side_name(w.side))
            .collect()
    }

    /// Column histogram used for the last sliding-window bases, `(w,)` uint32.
    #[getter]
    fn histogram<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        Array1::from_vec(self.inner.tracker().sliding().histogram.clone())
            .into_pyarray(py)
            .into_any()
    }

    /// Pixels `[u, v]` attributed to the left and right lines in the last
    /// frame, two `(N, 2)` int64 arrays.
    #[getter]
    fn line_pixels<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let (l, r) = self.inner.tracker().line_pixels();
        Ok((pixels_to_py(py, l)?, pixels_to_py(py, r)?))
    }

    /// How the last frame was searched: "sliding_windows" or "around_previous".
    #[getter]
    fn method(&self) -> &'static str {
        match self.inner.tracker().method() {
            SearchMethod::SlidingWindows => "sliding_windows",
            SearchMethod::AroundPrevious => "around_previous",
        }
    }

    /// First (top) row of the last search region, bird's-eye px.
    #[getter]
    fn roi_top_row(&self) -> u32 {
        self.inner.roi_top_row()
    }

    /// Speed of the last frame, m/s.
    #[getter]
    fn last_speed(&self) -> f64 {
        self.inner.last_speed()
    }

    /// Bird's-eye pixels `(N, 2)` `[u, v]` → vehicle-frame ground points
    /// `(N, 2)` `[x ahead, y left]` (m), by the pipeline's metric map.
    fn pixel_to_vehicle<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let v = read_points(points, "points")?;
        let m = self.inner.metric_map();
        let a = Array2::from_shape_fn((v.len(), 2), |(i, j)| {
            if j == 0 {
                m.row_to_x(v[i][1])
            } else {
                m.col_to_y(v[i][0])
            }
        });
        Ok(a.into_pyarray(py).into_any())
    }

    /// Vehicle-frame ground points `(N, 2)` `[x, y]` (m) → bird's-eye pixels
    /// `(N, 2)` `[u, v]` (real-valued).
    fn vehicle_to_pixel<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let v = read_points(points, "points")?;
        let m = self.inner.metric_map();
        let a = Array2::from_shape_fn((v.len(), 2), |(i, j)| {
            if j == 0 {
                m.y_to_col(v[i][1])
            } else {
                m.x_to_row(v[i][0])
            }
        });
        Ok(a.into_pyarray(py).into_any())
    }

    /// Runs the configured binarization alone on a bird's-eye `(h, w, 3)`
    /// uint8 image (configured channel order) → `(h, w)` 0/255 mask.
    fn binarize<'py>(
        &self,
        py: Python<'py>,
        birds_eye: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let im = read_img(birds_eye, "birds_eye")?.require_color("birds_eye")?;
        let inner = &self.inner;
        let out = detach(py, || inner.binarize(&im).map_err(fail))?;
        gray_to_py(py, &out)
    }

    /// See the module function `draw_overlay(pipeline, order)`.
    #[pyo3(name = "draw_overlay", signature = (order="bgr"))]
    fn py_draw_overlay<'py>(&self, py: Python<'py>, order: &str) -> PyResult<Bound<'py, PyAny>> {
        self.draw_overlay(py, order)
    }

    fn __repr__(&self) -> String {
        let c = self.inner.config();
        let (bw, bh) = self.inner.birds_eye().dimensions();
        format!(
            "LanePipeline(input={}x{}, order='{}', birds_eye={bw}x{bh}, status='{}')",
            c.input_width,
            c.input_height,
            order_name(c.order),
            status_name(self.inner.estimate().status)
        )
    }
}

/// `(N, 2)` float64 points (finite).
fn read_points(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<[f64; 2]>> {
    let np = obj.py().import("numpy")?;
    let a = np.call_method1("asarray", (obj, "float64")).map_err(|e| {
        err(format!(
            "{what}: cannot be converted to a float64 array ({e})"
        ))
    })?;
    let a = a
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| err(format!("{what}: cannot be converted to a float64 array")))?;
    let shape = a.shape().to_vec();
    if shape.len() != 2 || shape[1] != 2 {
        return Err(err(format!(
            "{what} must have shape (N, 2), got {}",
            shape_text(&shape)
        )));
    }
    let ro = a
        .try_readonly()
        .map_err(|e| err(format!("{what}: cannot be read ({e})")))?;
    let v: Vec<f64> = ro.as_array().iter().copied().collect();
    if v.iter().any(|x| !x.is_finite()) {
        return Err(err(format!("{what} must be finite (contains NaN or inf)")));
    }
    Ok(v.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// Adds this area's classes and functions to the flat `_lanempc` module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPipelineConfig>()?;
    m.add_class::<PyLaneEstimate>()?;
    m.add_class::<PyLanePipeline>()?;
    m.add_function(wrap_pyfunction!(resize, m)?)?;
    m.add_function(wrap_pyfunction!(rotate, m)?)?;
    m.add_function(wrap_pyfunction!(undistort, m)?)?;
    m.add_function(wrap_pyfunction!(warp_perspective, m)?)?;
    m.add_function(wrap_pyfunction!(get_perspective_transform, m)?)?;
    m.add_function(wrap_pyfunction!(to_hsv, m)?)?;
    m.add_function(wrap_pyfunction!(to_hls, m)?)?;
    m.add_function(wrap_pyfunction!(to_gray, m)?)?;
    m.add_function(wrap_pyfunction!(color_channel, m)?)?;
    m.add_function(wrap_pyfunction!(gaussian_blur, m)?)?;
    m.add_function(wrap_pyfunction!(threshold, m)?)?;
    m.add_function(wrap_pyfunction!(erode, m)?)?;
    m.add_function(wrap_pyfunction!(dilate, m)?)?;
    m.add_function(wrap_pyfunction!(morph_open, m)?)?;
    m.add_function(wrap_pyfunction!(morph_close, m)?)?;
    m.add_function(wrap_pyfunction!(histogram, m)?)?;
    m.add_function(wrap_pyfunction!(sliding_windows, m)?)?;
    m.add_function(wrap_pyfunction!(fit_poly, m)?)?;
    m.add_function(wrap_pyfunction!(draw_overlay, m)?)?;
    m.add_function(wrap_pyfunction!(birds_eye_from_straight_road, m)?)?;
    Ok(())
}
