//! Bindings of lanekit's camera model, mounting, ROS `camera_info` YAML I/O,
//! synthetic camera and calibration; see the module docs in
//! `lanempc/_lane_camera.py`.
//!
//! Frames: pixels `u` right, `v` down, centres at integer coordinates (OpenCV);
//! camera optical frame z forward, x right, y down (m); vehicle frame ISO x
//! forward, y left, z up (m, origin on the ground); angles in radians.

use image::{GrayImage, RgbImage};
use lanekit::calib::chessboard::{self, ChessboardConfig};
use lanekit::calib::extrinsics;
use lanekit::calib::intrinsics::{self, CalibrationConfig, CalibrationFlags};
use lanekit::camera::{CameraInfo, CameraIntrinsics, CameraModel, Distortion};
use lanekit::geometry::{self, CameraMount};
use lanekit::synth::{self, LineStyle, MarkingColor, Road, RoadStyle};
use lanekit::{ChannelOrder, LaneError};
use numpy::{
    PyArray1, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{detach, guard, input_err, solver_err, Fail, LanempcError};
use crate::lane::{read_img, Img};

// ---------------------------------------------------------------------------
// Input conversion helpers.

fn lerr(msg: impl Into<String>) -> PyErr {
    LanempcError::new_err(msg.into())
}

/// `obj` as a float64 numpy array (any real array-like), with a clear error.
fn f64_array<'py>(obj: &Bound<'py, PyAny>, what: &str) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let py = obj.py();
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        let kind = a.dtype().kind();
        if !matches!(kind, b'b' | b'i' | b'u' | b'f') {
            return Err(lerr(format!(
                "{what} must be a real numeric array, got dtype {}",
                a.dtype()
            )));
        }
    }
    let np = py.import("numpy")?;
    let arr = np
        .getattr("asarray")?
        .call1((obj, "float64"))
        .map_err(|e| lerr(format!("{what} must be a real numeric array-like: {e}")))?;
    arr.cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| lerr(format!("{what} could not be converted to a float64 array")))
}

/// Shape and row-major values of a float array-like.
fn f64_values(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<usize>, Vec<f64>)> {
    let a = f64_array(obj, what)?;
    let ro = a.readonly();
    let shape = ro.shape().to_vec();
    let data: Vec<f64> = ro.as_array().iter().copied().collect();
    Ok((shape, data))
}

/// An `(N, 2)` (or OpenCV's `(N, 1, 2)`) point array.
fn points2(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<[f64; 2]>> {
    let (shape, d) = f64_values(obj, what)?;
    let ok =
        (shape.len() == 2 && shape[1] == 2) || (shape.len() == 3 && shape[1] == 1 && shape[2] == 2);
    if !ok {
        return Err(lerr(format!(
            "{what} must have shape (N, 2) (or (N, 1, 2)), got {shape:?}"
        )));
    }
    Ok(d.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// An `(N, 3)` point array.
fn points3(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<[f64; 3]>> {
    let (shape, d) = f64_values(obj, what)?;
    let ok =
        (shape.len() == 2 && shape[1] == 3) || (shape.len() == 3 && shape[1] == 1 && shape[2] == 3);
    if !ok {
        return Err(lerr(format!(
            "{what} must have shape (N, 3) (or (N, 1, 3)), got {shape:?}"
        )));
    }
    Ok(d.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// `(N, k)` float64 numpy array from row-major values.
fn rows_to_py<'py>(py: Python<'py>, data: Vec<f64>, k: usize) -> PyResult<Bound<'py, PyAny>> {
    let n = data.len() / k;
    Ok(PyArray1::from_vec(py, data).reshape([n, k])?.into_any())
}

/// Applies `f` to every row of `rows` and returns the `(N, O)` array; rows
/// where `f` gives `None` are NaN.
fn map_rows<'py, const I: usize, const O: usize>(
    py: Python<'py>,
    rows: &[[f64; I]],
    f: impl Fn(&[f64; I]) -> Option<[f64; O]>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut out = Vec::with_capacity(rows.len() * O);
    for r in rows {
        out.extend_from_slice(&f(r).unwrap_or([f64::NAN; O]));
    }
    rows_to_py(py, out, O)
}

fn mat3_to_py<'py, M>(py: Python<'py>, m: &M) -> PyResult<Bound<'py, PyAny>>
where
    M: std::ops::Index<(usize, usize), Output = f64>,
{
    let mut v = Vec::with_capacity(9);
    for r in 0..3 {
        for c in 0..3 {
            v.push(m[(r, c)]);
        }
    }
    rows_to_py(py, v, 3)
}

fn parse_order(order: &str) -> PyResult<ChannelOrder> {
    match order.to_ascii_lowercase().as_str() {
        "bgr" => Ok(ChannelOrder::Bgr),
        "rgb" => Ok(ChannelOrder::Rgb),
        _ => Err(lerr(format!(
            "order must be \"bgr\" or \"rgb\", got {order:?}"
        ))),
    }
}

/// An 8-bit image from Python, `(H, W)` grey or `(H, W, 3)` colour, read
/// (and copied to C order) by the lane area's `read_img`.
fn image_arg(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Img> {
    let im = read_img(obj, what)?;
    if im.three_d && im.c != 3 {
        return Err(lerr(format!(
            "{what} must have shape (H, W) or (H, W, 3), got (H, W, {})",
            im.c
        )));
    }
    Ok(im)
}

/// Grey image (OpenCV's `COLOR_BGR2GRAY` / `RGB2GRAY` weights for colour input).
fn to_gray(img: Img, order: ChannelOrder) -> Result<GrayImage, Fail> {
    let bad = || Fail::Input("image buffer size does not match its shape".into());
    if img.c == 1 {
        GrayImage::from_raw(img.w, img.h, img.data).ok_or_else(bad)
    } else {
        let rgb = RgbImage::from_raw(img.w, img.h, img.data).ok_or_else(bad)?;
        Ok(lanekit::color::to_gray(&rgb, order))
    }
}

/// A lanekit error computed without the GIL: a numerical routine that did not
/// converge on valid input is a `SolverError`, everything else bad input.
fn fail_in(e: LaneError) -> Fail {
    match e {
        LaneError::Numerical(_) => Fail::Solver(e.to_string()),
        _ => Fail::Input(e.to_string()),
    }
}

/// A lanekit error as a Python exception (see [`fail_in`]).
fn lane_err(e: LaneError) -> PyErr {
    match e {
        LaneError::Numerical(_) => solver_err(e),
        _ => input_err(e),
    }
}

fn check_pattern(pattern: (i64, i64)) -> PyResult<(usize, usize)> {
    let (c, r) = pattern;
    let max = chessboard::MAX_PATTERN_SIDE as i64;
    if !(2..=max).contains(&c) || !(2..=max).contains(&r) {
        return Err(lerr(format!(
            "pattern must be (columns, rows) of inner corners, each in [2, {max}], got {pattern:?}"
        )));
    }
    Ok((c as usize, r as usize))
}

// ---------------------------------------------------------------------------
// Camera.

/// A calibrated pinhole camera with OpenCV ``plumb_bob`` distortion.
///
/// ``Camera(K, dist=None, width=640, height=480)``: ``K`` is the 3x3 camera
/// matrix ``[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]`` (px), ``dist`` the
/// distortion coefficients ``[k1, k2, p1, p2, k3]`` (4 or 5 values, or None
/// for none; dimensionless, on normalised image coordinates), ``width`` and
/// ``height`` the image size (px). Pixels: ``u`` right, ``v`` down, pixel
/// centres at integer coordinates (OpenCV). Camera optical frame: z forward,
/// x right, y down (m). Immutable; compare with ``==``.
#[pyclass(name = "Camera", module = "lanempc._lanempc", frozen, eq)]
#[derive(Clone, Copy, PartialEq)]
pub struct PyCamera {
    pub(crate) inner: CameraModel,
}

fn camera_from_parts(
    k: &Bound<'_, PyAny>,
    dist: Option<&Bound<'_, PyAny>>,
    width: i64,
    height: i64,
) -> PyResult<CameraModel> {
    let (shape, kd) = f64_values(k, "K")?;
    if shape != [3, 3] {
        return Err(lerr(format!("K must have shape (3, 3), got {shape:?}")));
    }
    if !kd.iter().all(|v| v.is_finite()) {
        return Err(lerr("K must be finite (no NaN or inf)"));
    }
    if kd[3] != 0.0 || kd[6] != 0.0 || kd[7] != 0.0 || kd[8] != 1.0 {
        return Err(lerr(format!(
            "K must be of the form [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], got {kd:?}"
        )));
    }
    let mut d5 = [0.0; 5];
    if let Some(d) = dist {
        if !d.is_none() {
            let (shape, dv) = f64_values(d, "dist")?;
            let n = dv.len();
            let flat = shape.len() == 1 || (shape.len() == 2 && (shape[0] == 1 || shape[1] == 1));
            if !flat || !(n == 4 || n == 5 || (n > 5 && dv[5..].iter().all(|&c| c == 0.0))) {
                return Err(lerr(format!(
                    "dist must be [k1, k2, p1, p2(, k3)] (4 or 5 plumb_bob coefficients), got shape {shape:?}"
                )));
            }
            let m = n.min(5);
            d5[..m].copy_from_slice(&dv[..m]);
        }
    }
    if !(1..=i64::from(u32::MAX)).contains(&width) || !(1..=i64::from(u32::MAX)).contains(&height) {
        return Err(lerr(format!(
            "width and height must be positive pixel counts, got {width}x{height}"
        )));
    }
    CameraModel::new(
        CameraIntrinsics {
            fx: kd[0],
            fy: kd[4],
            cx: kd[2],
            cy: kd[5],
            skew: kd[1],
            width: width as u32,
            height: height as u32,
        },
        Distortion::from_array(d5),
    )
    .map_err(lane_err)
}

#[pymethods]
impl PyCamera {
    #[new]
    #[pyo3(signature = (K, dist=None, width=640, height=480))]
    #[allow(non_snake_case)]
    fn new(
        K: &Bound<'_, PyAny>,
        dist: Option<&Bound<'_, PyAny>>,
        width: i64,
        height: i64,
    ) -> PyResult<Self> {
        Ok(Self {
            inner: camera_from_parts(K, dist, width, height)?,
        })
    }

    /// An ideal pinhole camera (no skew, no distortion): image size (px),
    /// focal lengths ``fx``, ``fy`` and principal point ``cx``, ``cy`` (px).
    #[staticmethod]
    fn pinhole(width: i64, height: i64, fx: f64, fy: f64, cx: f64, cy: f64) -> PyResult<Self> {
        if !(1..=i64::from(u32::MAX)).contains(&width)
            || !(1..=i64::from(u32::MAX)).contains(&height)
        {
            return Err(lerr(format!(
                "width and height must be positive pixel counts, got {width}x{height}"
            )));
        }
        Ok(Self {
            inner: CameraModel::pinhole(width as u32, height as u32, fx, fy, cx, cy)
                .map_err(lane_err)?,
        })
    }

    /// Parses a ROS ``camera_info`` YAML text (as written by the ROS
    /// ``camera_calibration`` package; plumb_bob distortion).
    #[staticmethod]
    fn from_camera_info(text: &str) -> PyResult<Self> {
        guard(|| {
            Ok(Self {
                inner: CameraModel::from_camera_info_yaml(text).map_err(lane_err)?,
            })
        })
    }

    /// Reads a ROS ``camera_info`` YAML file (``path``: str or path-like).
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        guard(|| {
            Ok(Self {
                inner: CameraModel::load_camera_info(&path).map_err(lane_err)?,
            })
        })
    }

    /// The ROS ``camera_info`` YAML text of this camera (identity
    /// rectification, projection ``[K | 0]``), with ``camera_name: name``.
    #[pyo3(signature = (name="camera"))]
    // `&self`: pyo3 methods take the object by reference.
    #[allow(clippy::wrong_self_convention)]
    fn to_camera_info(&self, name: &str) -> String {
        self.inner.to_camera_info_yaml(name)
    }

    /// Writes the ROS ``camera_info`` YAML file (see ``to_camera_info``).
    #[pyo3(signature = (path, name="camera"))]
    fn save(&self, path: std::path::PathBuf, name: &str) -> PyResult<()> {
        self.inner.save_camera_info(&path, name).map_err(lane_err)
    }

    /// The 3x3 camera matrix ``K`` (px), a new array.
    #[getter(K)]
    #[allow(non_snake_case)]
    fn K<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        mat3_to_py(py, &self.inner.intrinsics.matrix())
    }

    /// Distortion coefficients ``[k1, k2, p1, p2, k3]`` (OpenCV order), a new array.
    #[getter]
    fn dist<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.distortion.to_array())
    }

    /// Image width, px.
    #[getter]
    fn width(&self) -> u32 {
        self.inner.intrinsics.width
    }

    /// Image height, px.
    #[getter]
    fn height(&self) -> u32 {
        self.inner.intrinsics.height
    }

    /// Focal length along ``u``, px.
    #[getter]
    fn fx(&self) -> f64 {
        self.inner.intrinsics.fx
    }

    /// Focal length along ``v``, px.
    #[getter]
    fn fy(&self) -> f64 {
        self.inner.intrinsics.fy
    }

    /// Principal point ``u``, px.
    #[getter]
    fn cx(&self) -> f64 {
        self.inner.intrinsics.cx
    }

    /// Principal point ``v``, px.
    #[getter]
    fn cy(&self) -> f64 {
        self.inner.intrinsics.cy
    }

    /// Skew ``K[0, 1]``, px (0 for real cameras).
    #[getter]
    fn skew(&self) -> f64 {
        self.inner.intrinsics.skew
    }

    /// Projects points of the optical frame (``(N, 3)``, m) to distorted
    /// pixels ``(N, 2)`` (= ``cv2.projectPoints`` with zero rotation and
    /// translation). Rows of points behind the camera (``z <= 0``) or not
    /// finite are NaN.
    fn project<'py>(&self, points_cam: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let pts = points3(points_cam, "points_cam")?;
        map_rows(points_cam.py(), &pts, |p| self.inner.project(*p))
    }

    /// Back-projects distorted pixels ``(N, 2)`` to unit rays ``(N, 3)`` in
    /// the optical frame (``z > 0``), inverting the distortion iteratively.
    /// Rows where the distortion cannot be inverted (or non-finite input) are NaN.
    fn unproject<'py>(&self, pixels: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let pts = points2(pixels, "pixels")?;
        map_rows(pixels.py(), &pts, |p| self.inner.unproject(*p).ok())
    }

    /// Distorted pixels ``(N, 2)`` to ideal (undistorted) pixels with the same
    /// ``K`` (= ``cv2.undistortPoints(pts, K, dist, P=K)`` run to
    /// convergence). Rows that cannot be undistorted are NaN.
    fn undistort_points<'py>(&self, pixels: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let pts = points2(pixels, "pixels")?;
        map_rows(pixels.py(), &pts, |p| self.inner.undistort_pixel(*p).ok())
    }

    /// Ideal (undistorted) pixels ``(N, 2)`` to distorted pixels with the same
    /// ``K`` (the inverse of ``undistort_points``). Non-finite rows stay NaN.
    fn distort_points<'py>(&self, pixels: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let pts = points2(pixels, "pixels")?;
        map_rows(pixels.py(), &pts, |p| {
            let q = self.inner.distort_pixel(*p);
            (q[0].is_finite() && q[1].is_finite()).then_some(q)
        })
    }

    /// The camera for the image resized to ``width x height`` px (half-pixel
    /// convention of ``cv2.resize``; distortion unchanged).
    fn scaled(&self, width: i64, height: i64) -> PyResult<Self> {
        if !(1..=i64::from(u32::MAX)).contains(&width)
            || !(1..=i64::from(u32::MAX)).contains(&height)
        {
            return Err(lerr(format!(
                "width and height must be positive pixel counts, got {width}x{height}"
            )));
        }
        Ok(Self {
            inner: self
                .inner
                .scaled(width as u32, height as u32)
                .map_err(lane_err)?,
        })
    }

    /// Raises ``LanempcError`` unless the camera is valid (size >= 1x1,
    /// focal lengths finite > 0, everything finite).
    fn validate(&self) -> PyResult<()> {
        self.inner.validate().map_err(lane_err)
    }

    /// Pickle support: the constructor's arguments ``(K, dist, width, height)``.
    #[allow(clippy::type_complexity)]
    fn __getnewargs__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Vec<f64>, u32, u32)> {
        let k = &self.inner.intrinsics;
        Ok((
            self.K(py)?,
            self.inner.distortion.to_array().to_vec(),
            k.width,
            k.height,
        ))
    }

    fn __repr__(&self) -> String {
        let k = &self.inner.intrinsics;
        let d = self.inner.distortion.to_array();
        format!(
            "Camera(width={}, height={}, fx={}, fy={}, cx={}, cy={}, skew={}, dist=[{}, {}, {}, {}, {}])",
            k.width, k.height, k.fx, k.fy, k.cx, k.cy, k.skew, d[0], d[1], d[2], d[3], d[4]
        )
    }
}

// ---------------------------------------------------------------------------
// CameraMount.

/// Where the camera sits on the car and how it is turned.
///
/// Position of the camera centre in the vehicle frame (ISO: x forward, y
/// left, z up, m; origin on the ground, by default under the rear axle
/// centre): ``x`` ahead, ``y`` left, ``height`` above the ground (> 0).
/// Orientation (rad): starting from a camera looking straight ahead with
/// horizontal image rows, ``R_body = Rz(yaw) Ry(pitch) Rx(roll)``; ``pitch``
/// positive looks down towards the road, ``yaw`` positive looks left,
/// ``roll`` positive lowers the camera's right side. Defaults: a 1:10 car
/// camera 0.25 m ahead, 0.15 m high, pitched 15 degrees down.
#[pyclass(name = "CameraMount", module = "lanempc._lanempc", eq)]
#[derive(Clone, Copy, PartialEq)]
pub struct PyCameraMount {
    pub(crate) inner: CameraMount,
}

#[pymethods]
impl PyCameraMount {
    #[new]
    #[pyo3(signature = (x=0.25, y=0.0, height=0.15, roll=0.0, pitch=0.2617993877991494, yaw=0.0))]
    fn new(x: f64, y: f64, height: f64, roll: f64, pitch: f64, yaw: f64) -> Self {
        Self {
            inner: CameraMount {
                x,
                y,
                height,
                roll,
                pitch,
                yaw,
            },
        }
    }

    /// Camera centre ahead of the vehicle origin, m.
    #[getter]
    fn get_x(&self) -> f64 {
        self.inner.x
    }
    #[setter]
    fn set_x(&mut self, v: f64) {
        self.inner.x = v;
    }
    /// Camera centre left of the vehicle origin, m.
    #[getter]
    fn get_y(&self) -> f64 {
        self.inner.y
    }
    #[setter]
    fn set_y(&mut self, v: f64) {
        self.inner.y = v;
    }
    /// Camera centre above the ground, m (> 0).
    #[getter]
    fn get_height(&self) -> f64 {
        self.inner.height
    }
    #[setter]
    fn set_height(&mut self, v: f64) {
        self.inner.height = v;
    }
    /// Roll about the forward axis, rad (positive: right side down).
    #[getter]
    fn get_roll(&self) -> f64 {
        self.inner.roll
    }
    #[setter]
    fn set_roll(&mut self, v: f64) {
        self.inner.roll = v;
    }
    /// Pitch, rad (positive: looking down).
    #[getter]
    fn get_pitch(&self) -> f64 {
        self.inner.pitch
    }
    #[setter]
    fn set_pitch(&mut self, v: f64) {
        self.inner.pitch = v;
    }
    /// Yaw, rad (positive: looking left).
    #[getter]
    fn get_yaw(&self) -> f64 {
        self.inner.yaw
    }
    #[setter]
    fn set_yaw(&mut self, v: f64) {
        self.inner.yaw = v;
    }

    /// Raises ``LanempcError`` unless all fields are finite, ``height > 0``,
    /// ``|roll|, |pitch| < pi/2`` and ``|yaw| <= pi``.
    fn validate(&self) -> PyResult<()> {
        self.inner.validate().map_err(lane_err)
    }

    /// ``(R, t)``: rotation ``R`` (3x3) taking optical-frame vectors to the
    /// vehicle frame and the camera centre ``t`` (3,) in the vehicle frame
    /// (m): ``p_vehicle = R p_optical + t``.
    fn camera_to_vehicle<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyArray1<f64>>)> {
        self.inner.validate().map_err(lane_err)?;
        let (r, t) = self.inner.camera_to_vehicle();
        Ok((
            mat3_to_py(py, &r)?,
            PyArray1::from_slice(py, &[t.x, t.y, t.z]),
        ))
    }

    /// Ground points ``(N, 2)`` (x, y on z = 0, m, vehicle frame) to distorted
    /// pixels ``(N, 2)`` of ``camera`` on this mount; NaN rows behind the
    /// camera (pixels outside the image are not clipped).
    fn ground_to_pixel<'py>(
        &self,
        camera: PyRef<'_, PyCamera>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.inner.validate().map_err(lane_err)?;
        let pts = points2(points, "points")?;
        map_rows(points.py(), &pts, |p| {
            self.inner.ground_to_pixel(&camera.inner, p[0], p[1])
        })
    }

    /// Distorted pixels ``(N, 2)`` to the ground points ``(N, 2)`` (m, vehicle
    /// frame) where their rays meet z = 0; NaN rows at or above the horizon,
    /// beyond 10 km, or where the pixel cannot be undistorted.
    fn pixel_to_ground<'py>(
        &self,
        camera: PyRef<'_, PyCamera>,
        pixels: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.inner.validate().map_err(lane_err)?;
        let pts = points2(pixels, "pixels")?;
        map_rows(pixels.py(), &pts, |p| {
            self.inner.pixel_to_ground(&camera.inner, *p)
        })
    }

    /// The 3x3 homography taking an ideal (undistorted) pixel of ``camera``
    /// to the ground point: ``[x, y, 1] ~ H [u, v, 1]`` (m, vehicle frame),
    /// the map lanekit's bird's-eye view uses.
    fn ground_homography<'py>(
        &self,
        py: Python<'py>,
        camera: PyRef<'_, PyCamera>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let h = geometry::ground_homography(&camera.inner, &self.inner).map_err(lane_err)?;
        mat3_to_py(py, &h)
    }

    /// Pickle support: the constructor's keyword arguments.
    fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> PyResult<((), Bound<'py, PyDict>)> {
        let m = &self.inner;
        let d = PyDict::new(py);
        for (k, v) in [
            ("x", m.x),
            ("y", m.y),
            ("height", m.height),
            ("roll", m.roll),
            ("pitch", m.pitch),
            ("yaw", m.yaw),
        ] {
            d.set_item(k, v)?;
        }
        Ok(((), d))
    }

    fn __repr__(&self) -> String {
        let m = &self.inner;
        format!(
            "CameraMount(x={}, y={}, height={}, roll={}, pitch={}, yaw={})",
            m.x, m.y, m.height, m.roll, m.pitch, m.yaw
        )
    }
}

// ---------------------------------------------------------------------------
// Synthetic camera.

#[derive(Clone, PartialEq)]
enum RoadKind {
    Straight,
    Curve,
    Monosim,
    Path(Vec<[f64; 2]>),
}

/// Configuration of the synthetic camera and the road it sees.
///
/// Camera: ``camera`` (``Camera``), ``mount`` (``CameraMount``), ``sky``
/// colour (RGB), ``brightness`` (exposure multiplier in [0, 10]),
/// ``sensor_noise_std`` (grey levels in [0, 100], new every frame), ``seed``
/// (asphalt texture and noise). Road (world frame, m): ``road`` is
/// ``"straight"`` (centre line y = 0 from x = ``road_start`` to ``road_end``),
/// ``"curve"`` (constant curvature through the origin heading along +x,
/// signed ``radius`` m, positive turning left, arc length ``road_start`` to
/// ``road_end``), ``"monosim"`` (the original authors' closed track) or
/// ``"path"`` (the centre polyline ``path``, (N, 2) m). Painting:
/// ``lane_width`` (m between line centres), ``marking_width`` (m),
/// ``edge_color`` (``"white"``/``"yellow"``), ``edge_dashed`` (``None`` or
/// ``(on, off)`` m), ``center_color`` (``None`` for no centre line),
/// ``center_dashed``, ``asphalt_gray`` and ``noise_amplitude`` (grey levels).
/// Properties return copies (assign a changed ``camera``/``mount`` back).
#[pyclass(name = "SynthConfig", module = "lanempc._lanempc")]
#[derive(Clone)]
pub struct PySynthConfig {
    cfg: synth::SynthConfig,
    style: RoadStyle,
    road: RoadKind,
    radius: f64,
    road_start: f64,
    road_end: f64,
}

fn color_name(c: MarkingColor) -> &'static str {
    match c {
        MarkingColor::White => "white",
        MarkingColor::Yellow => "yellow",
    }
}

fn parse_color(s: &str) -> PyResult<MarkingColor> {
    match s.to_ascii_lowercase().as_str() {
        "white" => Ok(MarkingColor::White),
        "yellow" => Ok(MarkingColor::Yellow),
        _ => Err(lerr(format!(
            "marking colour must be \"white\" or \"yellow\", got {s:?}"
        ))),
    }
}

fn parse_dashes(d: Option<(f64, f64)>, what: &str) -> PyResult<Option<(f64, f64)>> {
    if let Some((on, off)) = d {
        if !(on.is_finite() && on > 0.0 && off.is_finite() && off >= 0.0) {
            return Err(lerr(format!(
                "{what} must be None or (on > 0, off >= 0) metres, got ({on}, {off})"
            )));
        }
    }
    Ok(d)
}

impl PySynthConfig {
    fn preset(cfg: synth::SynthConfig, style: RoadStyle, road: RoadKind) -> Self {
        Self {
            cfg,
            style,
            road,
            radius: 20.0,
            road_start: -5.0,
            road_end: 100.0,
        }
    }

    fn build_road(&self) -> Result<Road, LaneError> {
        match &self.road {
            RoadKind::Straight => synth::straight_road(self.road_start, self.road_end, &self.style),
            RoadKind::Curve => {
                synth::curved_road(self.radius, self.road_start, self.road_end, &self.style)
            }
            RoadKind::Monosim => Road::from_path(&synth::monosim_centerline(720), &self.style),
            RoadKind::Path(p) => Road::from_path(p, &self.style),
        }
    }
}

#[pymethods]
impl PySynthConfig {
    #[new]
    #[pyo3(signature = (*, camera=None, mount=None, sky=(150, 190, 235), brightness=1.0,
        sensor_noise_std=0.0, seed=0, road="straight", radius=20.0, road_start=-5.0,
        road_end=100.0, path=None, lane_width=0.8, marking_width=0.05, edge_color="white",
        edge_dashed=None, center_color=None, center_dashed=None, asphalt_gray=80,
        noise_amplitude=12))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        camera: Option<PyRef<'_, PyCamera>>,
        mount: Option<PyRef<'_, PyCameraMount>>,
        sky: (u8, u8, u8),
        brightness: f64,
        sensor_noise_std: f64,
        seed: u64,
        road: &str,
        radius: f64,
        road_start: f64,
        road_end: f64,
        path: Option<&Bound<'_, PyAny>>,
        lane_width: f64,
        marking_width: f64,
        edge_color: &str,
        edge_dashed: Option<(f64, f64)>,
        center_color: Option<&str>,
        center_dashed: Option<(f64, f64)>,
        asphalt_gray: u8,
        noise_amplitude: u8,
    ) -> PyResult<Self> {
        let mut s = Self::preset(
            synth::SynthConfig::f1tenth_default(),
            RoadStyle::f1tenth(),
            RoadKind::Straight,
        );
        if let Some(c) = camera {
            s.cfg.camera = c.inner;
        }
        if let Some(m) = mount {
            s.cfg.mount = m.inner;
        }
        s.cfg.sky = [sky.0, sky.1, sky.2];
        s.cfg.brightness = brightness;
        s.cfg.sensor_noise_std = sensor_noise_std;
        s.cfg.seed = seed;
        s.radius = radius;
        s.road_start = road_start;
        s.road_end = road_end;
        s.set_road(road)?;
        s.set_path(path)?;
        s.style.lane_width = lane_width;
        s.style.marking_width = marking_width;
        s.style.edge = LineStyle {
            color: parse_color(edge_color)?,
            dashed: parse_dashes(edge_dashed, "edge_dashed")?,
            width: None,
        };
        s.style.center = match center_color {
            None => None,
            Some(c) => Some(LineStyle {
                color: parse_color(c)?,
                dashed: parse_dashes(center_dashed, "center_dashed")?,
                width: None,
            }),
        };
        s.style.asphalt_gray = asphalt_gray;
        s.style.noise_amplitude = noise_amplitude;
        Ok(s)
    }

    /// A 1:10 car (F1TENTH): 640x480 pinhole camera (fx = fy = 380 px), 0.15 m
    /// high, 0.10 m ahead of the rear axle, pitched 20 degrees down; a straight
    /// 0.8 m lane with 0.05 m white lines on grey asphalt.
    #[staticmethod]
    fn f1tenth_default() -> Self {
        Self::preset(
            synth::SynthConfig::f1tenth_default(),
            RoadStyle::f1tenth(),
            RoadKind::Straight,
        )
    }

    /// A full-size car: 640x480 pinhole (fx = fy = 500 px), 1.3 m high, 1.5 m
    /// ahead of the rear axle, pitched 8 degrees down; a straight 3.6 m lane
    /// with 0.15 m white lines.
    #[staticmethod]
    fn full_size_default() -> Self {
        let style = RoadStyle {
            lane_width: 3.6,
            marking_width: 0.15,
            ..RoadStyle::f1tenth()
        };
        Self::preset(
            synth::SynthConfig::full_size_default(),
            style,
            RoadKind::Straight,
        )
    }

    /// The original authors' simulated camera (640x480, fx = fy = 400 px,
    /// 0.83 m high, 2.0 m ahead, pitched 30 degrees down) on their closed
    /// track's centre line (``road="monosim"``; lines +-0.5 m, 0.113 m wide,
    /// white on black). Start pose: ``MONOSIM_START_POSE``.
    #[staticmethod]
    fn monosim() -> Self {
        Self::preset(
            synth::SynthConfig::monosim(),
            RoadStyle::monosim(),
            RoadKind::Monosim,
        )
    }

    /// The camera (a copy).
    #[getter]
    fn get_camera(&self) -> PyCamera {
        PyCamera {
            inner: self.cfg.camera,
        }
    }
    #[setter]
    fn set_camera(&mut self, c: PyRef<'_, PyCamera>) {
        self.cfg.camera = c.inner;
    }
    /// The camera mount (a copy; assign a changed one back).
    #[getter]
    fn get_mount(&self) -> PyCameraMount {
        PyCameraMount {
            inner: self.cfg.mount,
        }
    }
    #[setter]
    fn set_mount(&mut self, m: PyRef<'_, PyCameraMount>) {
        self.cfg.mount = m.inner;
    }
    /// Sky colour, RGB (0..255 each).
    #[getter]
    fn get_sky(&self) -> (u8, u8, u8) {
        (self.cfg.sky[0], self.cfg.sky[1], self.cfg.sky[2])
    }
    #[setter]
    fn set_sky(&mut self, v: (u8, u8, u8)) {
        self.cfg.sky = [v.0, v.1, v.2];
    }
    /// Global brightness multiplier (exposure), in [0, 10].
    #[getter]
    fn get_brightness(&self) -> f64 {
        self.cfg.brightness
    }
    #[setter]
    fn set_brightness(&mut self, v: f64) {
        self.cfg.brightness = v;
    }
    /// Per-pixel sensor noise standard deviation, grey levels in [0, 100].
    #[getter]
    fn get_sensor_noise_std(&self) -> f64 {
        self.cfg.sensor_noise_std
    }
    #[setter]
    fn set_sensor_noise_std(&mut self, v: f64) {
        self.cfg.sensor_noise_std = v;
    }
    /// Seed of the asphalt texture and the sensor noise.
    #[getter]
    fn get_seed(&self) -> u64 {
        self.cfg.seed
    }
    #[setter]
    fn set_seed(&mut self, v: u64) {
        self.cfg.seed = v;
    }
    /// Road shape: ``"straight"``, ``"curve"``, ``"monosim"`` or ``"path"``.
    #[getter]
    fn get_road(&self) -> &'static str {
        match self.road {
            RoadKind::Straight => "straight",
            RoadKind::Curve => "curve",
            RoadKind::Monosim => "monosim",
            RoadKind::Path(_) => "path",
        }
    }
    #[setter]
    fn set_road(&mut self, v: &str) -> PyResult<()> {
        self.road = match v.to_ascii_lowercase().as_str() {
            "straight" => RoadKind::Straight,
            "curve" | "curved" => RoadKind::Curve,
            "monosim" => RoadKind::Monosim,
            "path" => match &self.road {
                RoadKind::Path(p) => RoadKind::Path(p.clone()),
                _ => {
                    return Err(lerr(
                        "road=\"path\" needs a centre line: set path=(N, 2) array",
                    ))
                }
            },
            _ => {
                return Err(lerr(format!(
                    "road must be \"straight\", \"curve\", \"monosim\" or \"path\", got {v:?}"
                )))
            }
        };
        Ok(())
    }
    /// Signed radius of ``road="curve"``, m (positive: turning left).
    #[getter]
    fn get_radius(&self) -> f64 {
        self.radius
    }
    #[setter]
    fn set_radius(&mut self, v: f64) {
        self.radius = v;
    }
    /// Start of the road: x (straight) or arc length (curve), m.
    #[getter]
    fn get_road_start(&self) -> f64 {
        self.road_start
    }
    #[setter]
    fn set_road_start(&mut self, v: f64) {
        self.road_start = v;
    }
    /// End of the road: x (straight) or arc length (curve), m.
    #[getter]
    fn get_road_end(&self) -> f64 {
        self.road_end
    }
    #[setter]
    fn set_road_end(&mut self, v: f64) {
        self.road_end = v;
    }
    /// Centre polyline of ``road="path"`` ((N, 2), world m), else None.
    /// Setting an array selects ``road="path"``; setting None a straight road.
    #[getter]
    fn get_path<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        match &self.road {
            RoadKind::Path(p) => Ok(Some(rows_to_py(
                py,
                p.iter().flat_map(|q| q.iter().copied()).collect(),
                2,
            )?)),
            _ => Ok(None),
        }
    }
    #[setter]
    fn set_path(&mut self, v: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        match v {
            Some(p) if !p.is_none() => {
                let pts = points2(p, "path")?;
                if pts.len() < 2 {
                    return Err(lerr(format!(
                        "path needs at least 2 points, got {}",
                        pts.len()
                    )));
                }
                self.road = RoadKind::Path(pts);
            }
            _ => {
                if matches!(self.road, RoadKind::Path(_)) {
                    self.road = RoadKind::Straight;
                }
            }
        }
        Ok(())
    }
    /// Distance between the centres of the left and right lines, m.
    #[getter]
    fn get_lane_width(&self) -> f64 {
        self.style.lane_width
    }
    #[setter]
    fn set_lane_width(&mut self, v: f64) {
        self.style.lane_width = v;
    }
    /// Width of each painted line, m.
    #[getter]
    fn get_marking_width(&self) -> f64 {
        self.style.marking_width
    }
    #[setter]
    fn set_marking_width(&mut self, v: f64) {
        self.style.marking_width = v;
    }
    /// Colour of the left and right lines: ``"white"`` or ``"yellow"``.
    #[getter]
    fn get_edge_color(&self) -> &'static str {
        color_name(self.style.edge.color)
    }
    #[setter]
    fn set_edge_color(&mut self, v: &str) -> PyResult<()> {
        self.style.edge.color = parse_color(v)?;
        Ok(())
    }
    /// Dashes of the left and right lines: None (solid) or ``(on, off)`` m.
    #[getter]
    fn get_edge_dashed(&self) -> Option<(f64, f64)> {
        self.style.edge.dashed
    }
    #[setter]
    fn set_edge_dashed(&mut self, v: Option<(f64, f64)>) -> PyResult<()> {
        self.style.edge.dashed = parse_dashes(v, "edge_dashed")?;
        Ok(())
    }
    /// Colour of the centre line, or None for no centre line.
    #[getter]
    fn get_center_color(&self) -> Option<&'static str> {
        self.style.center.map(|c| color_name(c.color))
    }
    #[setter]
    fn set_center_color(&mut self, v: Option<&str>) -> PyResult<()> {
        self.style.center = match v {
            None => None,
            Some(c) => Some(LineStyle {
                color: parse_color(c)?,
                dashed: self.style.center.and_then(|s| s.dashed),
                width: None,
            }),
        };
        Ok(())
    }
    /// Dashes of the centre line: None (solid) or ``(on, off)`` m (only with a centre line).
    #[getter]
    fn get_center_dashed(&self) -> Option<(f64, f64)> {
        self.style.center.and_then(|c| c.dashed)
    }
    #[setter]
    fn set_center_dashed(&mut self, v: Option<(f64, f64)>) -> PyResult<()> {
        let d = parse_dashes(v, "center_dashed")?;
        match &mut self.style.center {
            Some(c) => c.dashed = d,
            None if d.is_some() => {
                return Err(lerr(
                    "center_dashed needs a centre line: set center_color first",
                ))
            }
            None => {}
        }
        Ok(())
    }
    /// Asphalt grey level, 0..255.
    #[getter]
    fn get_asphalt_gray(&self) -> u8 {
        self.style.asphalt_gray
    }
    #[setter]
    fn set_asphalt_gray(&mut self, v: u8) {
        self.style.asphalt_gray = v;
    }
    /// Asphalt noise amplitude, grey levels (0 = flat).
    #[getter]
    fn get_noise_amplitude(&self) -> u8 {
        self.style.noise_amplitude
    }
    #[setter]
    fn set_noise_amplitude(&mut self, v: u8) {
        self.style.noise_amplitude = v;
    }

    /// Raises ``LanempcError`` unless the camera, mount, brightness, noise and
    /// the road (shape and painting) are valid.
    fn validate(&self) -> PyResult<()> {
        self.cfg.validate().map_err(lane_err)?;
        self.build_road().map_err(lane_err)?;
        Ok(())
    }

    fn __repr__(&self) -> String {
        let k = &self.cfg.camera.intrinsics;
        let m = &self.cfg.mount;
        let st = &self.style;
        format!(
            "SynthConfig(camera={}x{} fx={} fy={}, mount=(x={}, y={}, height={}, pitch={}), \
             brightness={}, sensor_noise_std={}, seed={}, road={:?}, radius={}, road_start={}, \
             road_end={}, lane_width={}, marking_width={}, edge_color={:?}, edge_dashed={:?}, \
             center_color={:?}, asphalt_gray={}, noise_amplitude={})",
            k.width,
            k.height,
            k.fx,
            k.fy,
            m.x,
            m.y,
            m.height,
            m.pitch,
            self.cfg.brightness,
            self.cfg.sensor_noise_std,
            self.cfg.seed,
            self.get_road(),
            self.radius,
            self.road_start,
            self.road_end,
            st.lane_width,
            st.marking_width,
            color_name(st.edge.color),
            st.edge.dashed,
            self.get_center_color(),
            st.asphalt_gray,
            st.noise_amplitude
        )
    }
}

/// A synthetic camera over the road of a ``SynthConfig``: renders what the
/// camera on a car at a world pose sees of the flat road, and gives the
/// ground truth (lane offset, heading error, curvature) at that pose.
///
/// Built once (precomputes the ray-to-ground table), renders many poses.
/// World frame: x, y in m, yaw in rad counter-clockwise from the world x axis;
/// the pose is the vehicle origin's (rear axle centre on the ground).
#[pyclass(name = "SynthCamera", module = "lanempc._lanempc")]
pub struct PySynthCamera {
    cam: synth::SynthCamera,
    road: Road,
    buf: RgbImage,
    config: PySynthConfig,
}

#[pymethods]
impl PySynthCamera {
    #[new]
    #[pyo3(signature = (config=None))]
    fn new(py: Python<'_>, config: Option<PyRef<'_, PySynthConfig>>) -> PyResult<Self> {
        let config = config
            .map(|c| c.clone())
            .unwrap_or_else(PySynthConfig::f1tenth_default);
        let cfg = config.clone();
        let (cam, road) = detach(py, move || {
            let mut sc = cfg.cfg.clone();
            sc.order = ChannelOrder::Bgr;
            sc.validate().map_err(fail_in)?;
            let road = cfg.build_road().map_err(fail_in)?;
            let ground = road.ground().map_err(fail_in)?;
            let cam = synth::SynthCamera::new(sc, ground).map_err(fail_in)?;
            Ok((cam, road))
        })?;
        let buf = RgbImage::new(cam.width(), cam.height());
        Ok(Self {
            cam,
            road,
            buf,
            config,
        })
    }

    /// Image width, px.
    #[getter]
    fn width(&self) -> u32 {
        self.cam.width()
    }

    /// Image height, px.
    #[getter]
    fn height(&self) -> u32 {
        self.cam.height()
    }

    /// The configuration it was built with (a copy).
    #[getter]
    fn config(&self) -> PySynthConfig {
        self.config.clone()
    }

    /// Frames rendered so far (selects the sensor noise); settable to replay noise.
    #[getter]
    fn get_frame_index(&self) -> u64 {
        self.cam.frame_index()
    }
    #[setter]
    fn set_frame_index(&mut self, v: u64) {
        self.cam.set_frame_index(v);
    }

    /// Changes the brightness (in [0, 10]) for the next frames.
    fn set_brightness(&mut self, brightness: f64) -> PyResult<()> {
        self.cam.set_brightness(brightness).map_err(lane_err)
    }

    /// Changes the sensor noise standard deviation (grey levels, [0, 100]).
    fn set_sensor_noise_std(&mut self, std: f64) -> PyResult<()> {
        self.cam.set_sensor_noise_std(std).map_err(lane_err)
    }

    /// Renders the view from the vehicle pose ``(x, y, yaw)`` (world m, rad)
    /// as a new ``(H, W, 3)`` uint8 array, channels in ``order`` (``"bgr"``
    /// as OpenCV, or ``"rgb"``). Advances the frame counter. The GIL is
    /// released while rendering.
    #[pyo3(signature = (x, y, yaw, order="bgr"))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        x: f64,
        y: f64,
        yaw: f64,
        order: &str,
    ) -> PyResult<Bound<'py, PyAny>> {
        let rgb = parse_order(order)? == ChannelOrder::Rgb;
        let (cam, buf) = (&mut self.cam, &mut self.buf);
        detach(py, move || {
            cam.render_into([x, y, yaw], buf).map_err(fail_in)?;
            if rgb {
                for px in buf.chunks_exact_mut(3) {
                    px.swap(0, 2);
                }
            }
            Ok(())
        })?;
        let (w, h) = (self.buf.width() as usize, self.buf.height() as usize);
        Ok(PyArray1::from_slice(py, self.buf.as_raw())
            .reshape([h, w, 3])?
            .into_any())
    }

    /// Ground truth at the vehicle pose ``(x, y, yaw)`` against the road's
    /// centre line, with the sign conventions of the lane estimate: a dict
    /// with ``s`` (arc length, m), ``lateral_offset`` (m, positive when the
    /// car is LEFT of the centre line), ``heading_error`` (rad, car yaw minus
    /// lane heading, positive pointing left) and ``curvature`` (1/m, positive
    /// turning left).
    fn lane_truth<'py>(
        &self,
        py: Python<'py>,
        x: f64,
        y: f64,
        yaw: f64,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let t = self
            .road
            .lane_truth([x, y, yaw])
            .ok_or_else(|| lerr(format!("pose ({x}, {y}, {yaw}) must be finite")))?;
        let d = pyo3::types::PyDict::new(py);
        d.set_item("s", t.s)?;
        d.set_item("lateral_offset", t.lateral_offset)?;
        d.set_item("heading_error", t.heading_error)?;
        d.set_item("curvature", t.curvature)?;
        Ok(d)
    }

    /// Ground point ``(x, y)`` (vehicle frame, m) seen by the centre of pixel
    /// ``(u, v)``; None for sky, beyond 1 km, or outside the image.
    fn ground_point(&self, u: i64, v: i64) -> Option<(f64, f64)> {
        if u < 0 || v < 0 || u > i64::from(u32::MAX) || v > i64::from(u32::MAX) {
            return None;
        }
        self.cam
            .ground_point(u as u32, v as u32)
            .map(|g| (g[0], g[1]))
    }

    /// The road's centre polyline, (N, 2) world m.
    #[getter]
    fn center_line<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        poly_py(py, self.road.center())
    }

    /// The left line's centre polyline, (N, 2) world m.
    #[getter]
    fn left_line<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        poly_py(py, self.road.left_line())
    }

    /// The right line's centre polyline, (N, 2) world m.
    #[getter]
    fn right_line<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        poly_py(py, self.road.right_line())
    }

    fn __repr__(&self) -> String {
        format!(
            "SynthCamera({}x{}, frame_index={}, road={:?})",
            self.cam.width(),
            self.cam.height(),
            self.cam.frame_index(),
            self.config.get_road()
        )
    }
}

fn poly_py<'py>(py: Python<'py>, p: &[[f64; 2]]) -> PyResult<Bound<'py, PyAny>> {
    rows_to_py(py, p.iter().flat_map(|q| q.iter().copied()).collect(), 2)
}

// ---------------------------------------------------------------------------
// Calibration.

/// Finds the inner corners of a ``pattern = (columns, rows)`` chessboard.
///
/// ``img``: ``(H, W)`` grey or ``(H, W, 3)`` colour uint8 (channel ``order``
/// ``"bgr"`` or ``"rgb"``; converted with OpenCV's grey weights). Returns the
/// ``columns * rows`` corners as an ``(N, 2)`` array of pixels (``u`` right,
/// ``v`` down, centres at integers), row-major as
/// ``cv2.findChessboardCorners``, refined to sub-pixel accuracy as
/// ``cv2.cornerSubPix`` with a ``(2 subpix_window + 1)`` px window; or None
/// when no complete board is visible (none, or cut off by the border). A
/// complete board of another size raises ``LanempcError`` naming both sizes.
/// The GIL is released.
#[pyfunction]
#[pyo3(signature = (img, pattern=(9, 6), order="bgr", subpix_window=5, max_iter=30, eps=1e-3))]
fn find_chessboard_corners<'py>(
    py: Python<'py>,
    img: &Bound<'py, PyAny>,
    pattern: (i64, i64),
    order: &str,
    subpix_window: u32,
    max_iter: usize,
    eps: f64,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    let pattern = check_pattern(pattern)?;
    let order = parse_order(order)?;
    let im = image_arg(img, "img")?;
    let cfg = ChessboardConfig {
        pattern,
        subpix_window,
        max_iter,
        eps,
        ..ChessboardConfig::default()
    };
    cfg.validate().map_err(lane_err)?;
    let found = detach(py, move || {
        let gray = to_gray(im, order)?;
        chessboard::find_chessboard_corners(&gray, &cfg).map_err(fail_in)
    })?;
    match found {
        None => Ok(None),
        Some(c) => Ok(Some(rows_to_py(
            py,
            c.iter().flat_map(|q| q.iter().copied()).collect(),
            2,
        )?)),
    }
}

/// Inner-corner positions of a ``pattern = (columns, rows)`` board with
/// squares of ``square`` (any length unit, e.g. m): ``(N, 3)`` array,
/// row-major (x along the columns fastest), z = 0, the order of
/// ``find_chessboard_corners``.
#[pyfunction]
#[pyo3(signature = (pattern=(9, 6), square=1.0))]
fn board_points<'py>(
    py: Python<'py>,
    pattern: (i64, i64),
    square: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let pattern = check_pattern(pattern)?;
    if !(square.is_finite() && square > 0.0) {
        return Err(lerr(format!("square must be finite and > 0, got {square}")));
    }
    let p = intrinsics::board_points(pattern, square);
    rows_to_py(py, p.iter().flat_map(|q| q.iter().copied()).collect(), 3)
}

/// Result of ``calibrate`` / ``calibrate_corners``.
///
/// Every per-view list is indexed by the input view: ``found[i]`` whether a
/// board was found in image ``i`` (always True for ``calibrate_corners``),
/// ``corners[i]`` its ``(N, 2)`` corners (px) or None, ``poses[i]`` the
/// board pose ``(rvec, tvec)`` in the optical frame (Rodrigues vector, rad;
/// translation in the unit of ``square``), None for views without a board
/// or rejected as outliers, ``view_rms_px[i]`` the view's RMS reprojection
/// error (px; NaN without a board). ``rejected``: indices of the views
/// rejected as outliers; ``rms_px``: RMS over the accepted views' corners;
/// ``iterations``/``converged``: of the final Levenberg-Marquardt fit.
#[pyclass(name = "Calibration", module = "lanempc._lanempc", frozen)]
pub struct PyCalibration {
    cal: intrinsics::Calibration,
    /// Input-view index of each view passed to the solver.
    view_index: Vec<usize>,
    n_inputs: usize,
    corners: Vec<Option<Vec<[f64; 2]>>>,
}

/// A view's pose as numpy arrays: (Rodrigues vector, translation).
type PosePair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

#[pymethods]
impl PyCalibration {
    /// The calibrated camera (skew 0).
    #[getter]
    fn camera(&self) -> PyCamera {
        PyCamera {
            inner: self.cal.camera,
        }
    }

    /// RMS reprojection error over all accepted views' corners, px.
    #[getter]
    fn rms_px(&self) -> f64 {
        self.cal.rms_px
    }

    /// Per-view RMS reprojection error, px, (n_inputs,) array; NaN where no board was found.
    #[getter]
    fn view_rms_px<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut v = vec![f64::NAN; self.n_inputs];
        for (k, &i) in self.view_index.iter().enumerate() {
            if let Some(r) = self.cal.view_rms_px.get(k) {
                v[i] = *r;
            }
        }
        PyArray1::from_vec(py, v)
    }

    /// Indices (into the inputs) of the views rejected as outliers, ascending.
    #[getter]
    fn rejected(&self) -> Vec<usize> {
        self.cal
            .rejected
            .iter()
            .filter_map(|&k| self.view_index.get(k).copied())
            .collect()
    }

    /// Per input: whether a board was found.
    #[getter]
    fn found(&self) -> Vec<bool> {
        self.corners.iter().map(Option::is_some).collect()
    }

    /// Per input: the ``(N, 2)`` corners (px), or None.
    #[getter]
    fn corners<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let items: Vec<Option<Bound<'py, PyAny>>> = self
            .corners
            .iter()
            .map(|c| c.as_ref().map(|c| poly_py(py, c)).transpose())
            .collect::<PyResult<_>>()?;
        PyList::new(py, items)
    }

    /// Per input: the board pose ``(rvec (3,), tvec (3,))`` (p_cam = R(rvec)
    /// p_board + tvec), or None (no board, or rejected).
    #[getter]
    fn poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let mut out: Vec<Option<PosePair<'py>>> = (0..self.n_inputs).map(|_| None).collect();
        for (k, &i) in self.view_index.iter().enumerate() {
            if let Some(Some(p)) = self.cal.poses.get(k) {
                out[i] = Some((
                    PyArray1::from_slice(py, &p.rotation),
                    PyArray1::from_slice(py, &p.translation),
                ));
            }
        }
        PyList::new(py, out)
    }

    /// Levenberg-Marquardt iterations of the final fit.
    #[getter]
    fn iterations(&self) -> usize {
        self.cal.iterations
    }

    /// Whether the final fit met the tolerance within ``max_iter``.
    #[getter]
    fn converged(&self) -> bool {
        self.cal.converged
    }

    /// The ROS ``camera_info`` YAML of the calibrated camera.
    #[pyo3(signature = (name="camera"))]
    fn to_camera_info(&self, name: &str) -> String {
        self.cal.camera_info(name).to_yaml()
    }

    fn __repr__(&self) -> String {
        let k = &self.cal.camera.intrinsics;
        format!(
            "Calibration(fx={:.3}, fy={:.3}, cx={:.3}, cy={:.3}, rms_px={:.4}, views={}, found={}, rejected={:?}, converged={})",
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            self.cal.rms_px,
            self.n_inputs,
            self.view_index.len(),
            self.rejected(),
            self.cal.converged
        )
    }
}

#[allow(clippy::too_many_arguments)]
fn calib_config(
    fix_k3: bool,
    fix_tangential: bool,
    fix_aspect: bool,
    max_iter: usize,
    tol: f64,
    outlier_rms_factor: f64,
    min_views: usize,
) -> PyResult<CalibrationConfig> {
    let cfg = CalibrationConfig {
        flags: CalibrationFlags {
            fix_k3,
            fix_tangential,
            fix_aspect,
        },
        max_iter,
        tol,
        outlier_rms_factor,
        min_views,
    };
    cfg.validate().map_err(lane_err)?;
    Ok(cfg)
}

fn run_calibration(
    py: Python<'_>,
    corners: Vec<Option<Vec<[f64; 2]>>>,
    pattern: (usize, usize),
    square: f64,
    size: (u32, u32),
    cfg: CalibrationConfig,
) -> PyResult<PyCalibration> {
    if !(square.is_finite() && square > 0.0) {
        return Err(lerr(format!("square must be finite and > 0, got {square}")));
    }
    let view_index: Vec<usize> = corners
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.as_ref().map(|_| i))
        .collect();
    let views: Vec<Vec<[f64; 2]>> = corners.iter().flatten().cloned().collect();
    let n_inputs = corners.len();
    let cal = detach(py, move || {
        if views.len() < cfg.min_views {
            return Err(Fail::Input(format!(
                "calibration: too few views with a {}x{} board: {} of {} images, at least {} needed",
                pattern.0,
                pattern.1,
                views.len(),
                n_inputs,
                cfg.min_views
            )));
        }
        intrinsics::calibrate(
            &views,
            &intrinsics::board_points(pattern, square),
            size,
            &cfg,
        )
        .map_err(fail_in)
    })?;
    Ok(PyCalibration {
        cal,
        view_index,
        n_inputs,
        corners,
    })
}

/// Calibrates a camera from chessboard photos.
///
/// ``images``: a list of ``(H, W, 3)`` (channel ``order``) or ``(H, W)``
/// uint8 arrays of the same size (within 1 %: the first image's size is the
/// camera's); ``pattern``: inner corners
/// ``(columns, rows)``; ``square``: the square size (the unit of the poses,
/// e.g. m). Corners are found with ``find_chessboard_corners`` (images
/// without a complete board are skipped, see ``Calibration.found``), then
/// Zhang's closed form and Levenberg-Marquardt refine fx, fy, cx, cy (skew
/// 0), k1, k2, p1, p2, k3 and every pose. ``fix_k3`` / ``fix_tangential`` hold
/// k3 / p1, p2 at 0, ``fix_aspect`` holds fy = fx; views whose RMS exceeds
/// ``outlier_rms_factor`` times the median (and 0.5 px) are rejected and the
/// fit repeated; at least ``min_views`` views must remain. Errors
/// (``LanempcError``): no images, images whose sizes differ by more than 1 % or bad
/// dtype/shape, too few views with a board, a board of another size, a
/// degenerate set of views. The GIL is released.
#[pyfunction]
#[pyo3(signature = (images, pattern=(9, 6), square=1.0, order="bgr", *, fix_k3=false,
    fix_tangential=false, fix_aspect=false, max_iter=100, tol=1e-12, outlier_rms_factor=3.0,
    min_views=3))]
#[allow(clippy::too_many_arguments)]
fn calibrate(
    py: Python<'_>,
    images: &Bound<'_, PyAny>,
    pattern: (i64, i64),
    square: f64,
    order: &str,
    fix_k3: bool,
    fix_tangential: bool,
    fix_aspect: bool,
    max_iter: usize,
    tol: f64,
    outlier_rms_factor: f64,
    min_views: usize,
) -> PyResult<PyCalibration> {
    let pattern = check_pattern(pattern)?;
    let order = parse_order(order)?;
    if !(square.is_finite() && square > 0.0) {
        return Err(lerr(format!("square must be finite and > 0, got {square}")));
    }
    let cfg = calib_config(
        fix_k3,
        fix_tangential,
        fix_aspect,
        max_iter,
        tol,
        outlier_rms_factor,
        min_views,
    )?;
    if images.is_instance_of::<pyo3::types::PyString>() || images.cast::<PyUntypedArray>().is_ok() {
        return Err(lerr(
            "images must be a list of uint8 image arrays (not a single array or a string)",
        ));
    }
    let mut imgs = Vec::new();
    for (i, it) in images
        .try_iter()
        .map_err(|_| lerr("images must be a list of uint8 image arrays"))?
        .enumerate()
    {
        imgs.push(image_arg(&it?, &format!("images[{i}]"))?);
    }
    if imgs.is_empty() {
        return Err(lerr("images is empty: calibration needs chessboard photos"));
    }
    // Photos within 1 % of the first one's size are used as they are, the
    // same rule as `testbed calibrate` (lanekit::calib::check_photo_size).
    let size = (imgs[0].w, imgs[0].h);
    for (i, im) in imgs.iter().enumerate() {
        lanekit::calib::check_photo_size("images[0]", size, &format!("images[{i}]"), (im.w, im.h))
            .map_err(|e| lerr(format!("{e}, or use calibrate_corners")))?;
    }
    let board = ChessboardConfig {
        pattern,
        ..ChessboardConfig::default()
    };
    board.validate().map_err(lane_err)?;
    let corners = detach(py, move || {
        let mut out = Vec::with_capacity(imgs.len());
        for (i, im) in imgs.into_iter().enumerate() {
            let gray = to_gray(im, order)?;
            out.push(
                chessboard::find_chessboard_corners(&gray, &board)
                    .map_err(|e| Fail::Input(format!("images[{i}]: {e}")))?,
            );
        }
        Ok(out)
    })?;
    run_calibration(py, corners, pattern, square, size, cfg)
}

/// Calibrates a camera from corners already found (e.g. with OpenCV).
///
/// ``corners``: a list of ``(N, 2)`` (or ``(N, 1, 2)``) arrays of distorted
/// pixels, one per view, each with ``columns * rows`` corners in the row-major
/// order of ``board_points(pattern, square)``; ``image_size``: ``(width,
/// height)`` px. Other arguments and the result as ``calibrate``.
#[pyfunction]
#[pyo3(signature = (corners, image_size, pattern=(9, 6), square=1.0, *, fix_k3=false,
    fix_tangential=false, fix_aspect=false, max_iter=100, tol=1e-12, outlier_rms_factor=3.0,
    min_views=3))]
#[allow(clippy::too_many_arguments)]
fn calibrate_corners(
    py: Python<'_>,
    corners: &Bound<'_, PyAny>,
    image_size: (i64, i64),
    pattern: (i64, i64),
    square: f64,
    fix_k3: bool,
    fix_tangential: bool,
    fix_aspect: bool,
    max_iter: usize,
    tol: f64,
    outlier_rms_factor: f64,
    min_views: usize,
) -> PyResult<PyCalibration> {
    let pattern = check_pattern(pattern)?;
    let cfg = calib_config(
        fix_k3,
        fix_tangential,
        fix_aspect,
        max_iter,
        tol,
        outlier_rms_factor,
        min_views,
    )?;
    let (w, h) = image_size;
    if !(1..=i64::from(u32::MAX)).contains(&w) || !(1..=i64::from(u32::MAX)).contains(&h) {
        return Err(lerr(format!(
            "image_size must be (width, height) positive px, got {image_size:?}"
        )));
    }
    if corners.is_instance_of::<pyo3::types::PyString>() {
        return Err(lerr("corners must be a list of (N, 2) arrays"));
    }
    let mut views = Vec::new();
    for (i, it) in corners
        .try_iter()
        .map_err(|_| lerr("corners must be a list of (N, 2) arrays"))?
        .enumerate()
    {
        let v = points2(&it?, &format!("corners[{i}]"))?;
        if v.len() != pattern.0 * pattern.1 {
            return Err(lerr(format!(
                "corners[{i}] has {} points, a {}x{} pattern has {}",
                v.len(),
                pattern.0,
                pattern.1,
                pattern.0 * pattern.1
            )));
        }
        views.push(Some(v));
    }
    if views.is_empty() {
        return Err(lerr("corners is empty: calibration needs views"));
    }
    run_calibration(py, views, pattern, square, (w as u32, h as u32), cfg)
}

/// Recovers the camera's mount on the car from one view of a board lying
/// flat on the ground at a known position.
///
/// ``camera``: the calibrated ``Camera``; ``image_points``: the corners'
/// distorted pixels ``(N, 2)`` (e.g. from ``find_chessboard_corners``);
/// ``board_on_ground``: the same corners' ground positions ``(N, 2)`` (x, y
/// on z = 0, m, vehicle frame). Returns ``(CameraMount, rms_px)``.
#[pyfunction]
fn mount_from_ground_board(
    py: Python<'_>,
    camera: PyRef<'_, PyCamera>,
    image_points: &Bound<'_, PyAny>,
    board_on_ground: &Bound<'_, PyAny>,
) -> PyResult<(PyCameraMount, f64)> {
    let cam = camera.inner;
    let ip = points2(image_points, "image_points")?;
    let gp = points2(board_on_ground, "board_on_ground")?;
    let (m, rms) = detach(py, move || {
        extrinsics::mount_from_ground_board(&cam, &ip, &gp).map_err(fail_in)
    })?;
    Ok((PyCameraMount { inner: m }, rms))
}

/// ``mount_from_ground_board`` followed by the ground homography: returns
/// ``(CameraMount, H, rms_px)`` with ``H`` (3, 3) taking an ideal
/// (undistorted) pixel to the ground ``[x, y, 1] ~ H [u, v, 1]`` (m, vehicle
/// frame), the map lanekit's bird's-eye warp uses.
#[pyfunction]
fn ground_homography_from_board<'py>(
    py: Python<'py>,
    camera: PyRef<'_, PyCamera>,
    image_points: &Bound<'py, PyAny>,
    board_on_ground: &Bound<'py, PyAny>,
) -> PyResult<(PyCameraMount, Bound<'py, PyAny>, f64)> {
    let cam = camera.inner;
    let ip = points2(image_points, "image_points")?;
    let gp = points2(board_on_ground, "board_on_ground")?;
    let (m, h, rms) = detach(py, move || {
        extrinsics::ground_homography_from_board(&cam, &ip, &gp).map_err(fail_in)
    })?;
    Ok((PyCameraMount { inner: m }, mat3_to_py(py, &h)?, rms))
}

/// The ROS ``camera_info`` YAML parsed into a dict: ``camera`` (Camera),
/// ``camera_name``, ``distortion_model``, ``rectification_matrix`` (3, 3)
/// and ``projection_matrix`` (3, 4).
#[pyfunction]
fn read_camera_info<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let info = guard(|| CameraInfo::from_yaml(text).map_err(lane_err))?;
    let d = pyo3::types::PyDict::new(py);
    d.set_item("camera", PyCamera { inner: info.camera })?;
    d.set_item("camera_name", info.camera_name)?;
    d.set_item("distortion_model", info.distortion_model)?;
    d.set_item(
        "rectification_matrix",
        rows_to_py(py, info.rectification.to_vec(), 3)?,
    )?;
    d.set_item(
        "projection_matrix",
        rows_to_py(py, info.projection.to_vec(), 4)?,
    )?;
    Ok(d)
}

/// Adds this area's classes and functions to the flat `_lanempc` module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCamera>()?;
    m.add_class::<PyCameraMount>()?;
    m.add_class::<PySynthConfig>()?;
    m.add_class::<PySynthCamera>()?;
    m.add_class::<PyCalibration>()?;
    m.add_function(wrap_pyfunction!(find_chessboard_corners, m)?)?;
    m.add_function(wrap_pyfunction!(board_points, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate_corners, m)?)?;
    m.add_function(wrap_pyfunction!(mount_from_ground_board, m)?)?;
    m.add_function(wrap_pyfunction!(ground_homography_from_board, m)?)?;
    m.add_function(wrap_pyfunction!(read_camera_info, m)?)?;
    let p = synth::MONOSIM_START_POSE;
    m.add("MONOSIM_START_POSE", (p[0], p[1], p[2]))?;
    Ok(())
}
