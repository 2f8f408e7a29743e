//! Configuring the pipeline for any camera: bird's-eye geometry from four
//! point pairs or from a camera and its mounting, pixel parameters derived
//! from the lane width, and [`birds_eye_from_straight_road`], which finds
//! the geometry in one frame of a straight road.
//!
//! The vehicle frame of every configuration made here is ISO (x forward, y
//! left, metres) with its origin on the ground under the REAR AXLE centre
//! when the mount's `x` is the camera's distance ahead of the rear axle
//! (under the camera when it is 0, the default of
//! [`birds_eye_from_straight_road`]).

use image::{GrayImage, RgbImage};

use crate::camera::{CameraModel, Distortion};
use crate::filter::{FilterScratch, ThresholdConfig};
use crate::geometry::{perspective_transform, BirdsEyeGrid, CameraMount};
use crate::pipeline::{PipelineConfig, PixelScale};
use crate::search::{RoiConfig, TrackerConfig};
use crate::tracker::FilterConfig;
use crate::warp::{BirdsEye, GeometryChain};
use crate::{ChannelOrder, LaneError};

/// Width of a painted lane line assumed when deriving pixel parameters, as
/// a fraction of the lane width (0.15 m on a 3.7 m lane, 0.05 m on 0.8 m).
const LINE_FRACTION: f64 = 0.045;

impl PipelineConfig {
    /// Sets the pixel parameters that depend on the bird's-eye resolution
    /// from metric values: the lane is `lane_width` m wide and a bird's-eye
    /// column is `m_per_col` m. Window half width and search margin 12 %
    /// of the lane, bases at least half a lane apart, a painted line up to
    /// 14 % of the lane wide, line widths 65–135 % of `lane_width`,
    /// curvature at most `0.37 / lane_width` (R ≥ 2.7 lane widths), and the
    /// filter scaled to the lane ([`FilterConfig::for_lane_width`]). The
    /// pixel counts scale with the line's width in pixels.
    pub fn set_lane_metrics(&mut self, lane_width: f64, m_per_col: f64) -> Result<(), LaneError> {
        if !(lane_width.is_finite() && lane_width > 0.0 && m_per_col.is_finite() && m_per_col > 0.0)
        {
            return Err(LaneError::InvalidConfig(format!(
                "set_lane_metrics: lane_width {lane_width} m and m_per_col {m_per_col} m must be finite and > 0"
            )));
        }
        let lane_px = lane_width / m_per_col;
        let line_px = (LINE_FRACTION * lane_px).max(1.0);
        let margin = (0.12 * lane_px).round().clamp(3.0, 1000.0) as u32;
        self.windows.margin_px = margin;
        self.windows.lane_width_px_prior = lane_px;
        self.windows.min_separation_px = (0.5 * lane_px).round().max(2.0) as u32;
        self.windows.min_pixels = (3.0 * line_px).round().max(5.0) as usize;
        self.windows.min_base_count = 5;
        let t = &mut self.tracker;
        t.search_margin_px = margin;
        t.min_line_pixels = (12.0 * line_px).round().max(20.0) as usize;
        t.full_confidence_pixels = (100.0 * line_px).round().max(200.0) as usize;
        t.max_line_width_px = (0.14 * lane_px).max(4.0);
        t.parallel_max_rms_px = (0.8 * line_px).max(3.0);
        t.lane_width_nominal = lane_width;
        t.lane_width_min = 0.65 * lane_width;
        t.lane_width_max = 1.35 * lane_width;
        t.max_width_variation = 0.25 * lane_width;
        t.max_curvature = 0.37 / lane_width;
        t.filter = FilterConfig {
            enabled: t.filter.enabled,
            ..FilterConfig::for_lane_width(lane_width)
        };
        Ok(())
    }

    /// Bird's-eye geometry from a camera, its mounting and a metric grid
    /// (the [`BirdsEye::Mount`] stage; exact metres, origin where the mount
    /// puts it): sets the input size to the camera's, no resize, rotation or
    /// separate undistortion (the camera's distortion is applied in the
    /// remap), and the pixel parameters for a lane of `lane_width` m
    /// ([`Self::set_lane_metrics`]); the region of interest spans the grid.
    /// Errors on an invalid camera, mount, grid or lane width.
    pub fn set_birds_eye_mount(
        &mut self,
        camera: CameraModel,
        mount: CameraMount,
        grid: BirdsEyeGrid,
        lane_width: f64,
    ) -> Result<(), LaneError> {
        camera.validate()?;
        mount.validate()?;
        grid.validate()?;
        self.input_width = camera.intrinsics.width;
        self.input_height = camera.intrinsics.height;
        self.geometry = GeometryChain {
            resize: None,
            rotate_deg: 0.0,
            undistort: None,
            birds_eye: BirdsEye::Mount {
                camera,
                mount,
                grid,
            },
        };
        self.roi = RoiConfig {
            d0: grid.x_far,
            t_preview: 0.0,
            d_min: grid.x_far,
            d_max: grid.x_far,
        };
        self.set_lane_metrics(lane_width, 1.0 / grid.px_per_m)
    }

    /// Bird's-eye geometry from four point pairs (`src` in the input frame
    /// after the optional resize, `dst` in the `birds_size` bird's-eye image,
    /// px; as `cv2.getPerspectiveTransform`) and its metric scale
    /// `pixel_scale` (the homography itself has none): sets the input size,
    /// the resize, the homography stage and the pixel parameters for a lane
    /// of `lane_width` m ([`Self::set_lane_metrics`], with
    /// `pixel_scale.m_per_col`); the region of interest spans the image.
    /// Errors on degenerate points (three collinear), sizes or scales.
    #[allow(clippy::too_many_arguments)]
    pub fn set_birds_eye_points(
        &mut self,
        input_size: (u32, u32),
        resize: Option<(u32, u32)>,
        src: &[[f64; 2]; 4],
        dst: &[[f64; 2]; 4],
        birds_size: (u32, u32),
        pixel_scale: PixelScale,
        lane_width: f64,
    ) -> Result<(), LaneError> {
        let h = perspective_transform(src, dst)?;
        let geometry = GeometryChain {
            resize,
            rotate_deg: 0.0,
            undistort: None,
            birds_eye: BirdsEye::Homography {
                h,
                width: birds_size.0,
                height: birds_size.1,
            },
        };
        geometry.validate()?;
        self.input_width = input_size.0;
        self.input_height = input_size.1;
        self.geometry = geometry;
        self.pixel_scale = pixel_scale;
        let far = pixel_scale.x_near + pixel_scale.m_per_row * f64::from(birds_size.1);
        if !far.is_finite() || far <= 0.0 {
            return Err(LaneError::InvalidConfig(format!(
                "set_birds_eye_points: pixel_scale {pixel_scale:?} puts the far edge at {far} m"
            )));
        }
        self.roi = RoiConfig {
            d0: far,
            t_preview: 0.0,
            d_min: far,
            d_max: far,
        };
        self.set_lane_metrics(lane_width, pixel_scale.m_per_col)?;
        self.validate()
    }

    /// A configuration for any camera: [`PipelineConfig::udacity_advanced`]'s
    /// binarization (HLS S > 120 or L > 200: daylight paint) with
    /// [`Self::set_birds_eye_mount`]'s geometry and pixel parameters.
    pub fn for_camera(
        camera: CameraModel,
        mount: CameraMount,
        grid: BirdsEyeGrid,
        lane_width: f64,
    ) -> Result<Self, LaneError> {
        let mut c = Self::udacity_advanced();
        c.tracker = TrackerConfig {
            window_slope_prediction: true,
            ..c.tracker
        };
        c.poly_degree = 2;
        c.set_birds_eye_mount(camera, mount, grid, lane_width)?;
        c.validate()?;
        Ok(c)
    }
}

/// Options of [`birds_eye_from_straight_road`].
#[derive(Debug, Clone, PartialEq)]
pub struct StraightRoadOptions {
    /// Width of the lane the car drives in, between the line centres (m, > 0).
    pub lane_width: f64,
    /// Camera height above the road (m). `None`: found from the lane width.
    /// Given: it sets the metric scale, and the lane width measured with it
    /// must agree with `lane_width` within 25 % (else an error).
    pub camera_height: Option<f64>,
    /// The camera's intrinsics (and distortion), e.g. from
    /// [`crate::calib`]. `None`: a pinhole with the principal point at the
    /// image centre and a horizontal field of view of
    /// [`StraightRoadOptions::assumed_hfov_deg`]; distances AHEAD (and so
    /// curvature and heading) then scale with the true focal length over
    /// the assumed one, while lateral distances stay metric.
    pub camera: Option<CameraModel>,
    /// Field of view assumed without `camera`, degrees (default 60).
    pub assumed_hfov_deg: f64,
    /// Distance of the camera ahead of the rear axle (m): the vehicle origin
    /// of the configuration (default 0: under the camera).
    pub camera_ahead: f64,
    /// Channel order of the frame.
    pub order: ChannelOrder,
    /// Binarization used to find the painted lines (default HLS S > 120 or
    /// L > 200, [`ThresholdConfig::udacity_daylight`]); also the
    /// configuration's.
    pub threshold: ThresholdConfig,
}

impl Default for StraightRoadOptions {
    fn default() -> Self {
        Self {
            lane_width: 3.7,
            camera_height: None,
            camera: None,
            assumed_hfov_deg: 60.0,
            camera_ahead: 0.0,
            order: ChannelOrder::Bgr,
            threshold: ThresholdConfig::udacity_daylight(),
        }
    }
}

/// A line in the image, `u = a + b (v − v_ref)` (px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageLine {
    /// Column at `v_ref`.
    pub a: f64,
    /// Columns per row.
    pub b: f64,
    /// Reference row.
    pub v_ref: f64,
    /// Rows supporting it (one run of marked pixels each).
    pub support: usize,
    /// Lowest supporting row (px): below it the line is not seen (the hood).
    pub v_low: f64,
}

impl ImageLine {
    /// Column at row `v`.
    pub fn u_at(&self, v: f64) -> f64 {
        self.a + self.b * (v - self.v_ref)
    }
}

/// What [`birds_eye_from_straight_road`] found, besides the configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct StraightRoadFit {
    /// The configuration: metric bird's-eye ([`BirdsEye::Mount`]).
    pub config: PipelineConfig,
    /// The left and right lane lines in the (undistorted) image.
    pub lines: [ImageLine; 2],
    /// Their vanishing point `[u, v]` (px).
    pub vanishing_point: [f64; 2],
    /// The camera model used (given or assumed).
    pub camera: CameraModel,
    /// The mount found: pitch and yaw from the vanishing point, roll 0,
    /// height from the lane width (or as given).
    pub mount: CameraMount,
    /// The lane width measured with the mount (m).
    pub lane_width: f64,
}

/// The metric bird's-eye configuration of a camera from ONE frame of a
/// straight road, driving along it (the car's heading along the road).
///
/// 1. The frame is binarized with `opts.threshold` (undistorted first when
///    `opts.camera` has distortion); in the lower half of the image a Hough
///    vote over `u = a + b (v − v_bottom)` finds the strongest line leaning
///    right (`b < 0`: the left lane line) and left (`b > 0`: the right one),
///    each refined by least squares on the pixels within a few pixels of it;
/// 2. their intersection is the road's vanishing point; with the camera
///    (given, or a pinhole with the assumed field of view) its ray is the
///    road direction, which gives the camera's pitch and yaw relative to the
///    car (roll is assumed 0: the horizon level);
/// 3. the two lines, intersected with the ground for a unit camera height,
///    are a lateral distance `W₁` apart: the height is `lane_width / W₁`
///    (or `opts.camera_height`, checked against the lane width);
/// 4. the grid spans from where both lines enter the image to where a line
///    of 4.5 % of the lane width covers about two camera pixels (at most 8
///    lane widths ahead of the camera), ±1.25 lane widths, at 7.5 px per
///    painted line (4.5 % of the lane: 45 px/m on a 3.7 m lane); pixel
///    parameters from
///    [`PipelineConfig::set_lane_metrics`], `opts.threshold` with its blur
///    at most 3x3.
///
/// Fails with [`LaneError::Geometry`] (the message says which) when no
/// line, or no second line leaning towards the first, is found in the lower
/// half of the frame (a blank or noisy frame, an unmarked or wet road, a
/// curve, lines the threshold does not mark, only one line in view), when
/// the two lines do not meet above the lowest tenth of the image, when the
/// vanishing point puts the camera's yaw beyond 60° or its pitch beyond
/// 80°, when the lines do not meet the ground below the horizon, when the
/// lane is narrower than 8 % of the image at the lowest row where a line is
/// seen, when the view would not reach a lane width beyond its near edge,
/// or when `opts.camera_height` disagrees with `lane_width` by more than
/// 25 %; with [`LaneError::InvalidConfig`] on invalid options; with
/// [`LaneError::BadImage`] on a frame smaller than 32x32 or larger than
/// 16384 px on a side, or of another size than `opts.camera`. It never
/// panics.
///
/// Limits: the road must be straight and flat and the car driving along it
/// (a curve or a heading off the road's direction tilts the recovered yaw,
/// a slope changes the pitch); roll is not recovered. The view is metric
/// for the pose of this frame: on other frames a pitch change of the car
/// or a change of the road's slope scales the far part of the view (the
/// lines diverge or converge), so the measured lane width varies by a few
/// per cent from frame to frame.
pub fn birds_eye_from_straight_road(
    frame: &RgbImage,
    opts: &StraightRoadOptions,
) -> Result<StraightRoadFit, LaneError> {
    check_options(opts)?;
    let (w, h) = frame.dimensions();
    if w < 32 || h < 32 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(LaneError::BadImage(format!(
            "birds_eye_from_straight_road: frame is {w}x{h}, need 32 to {MAX_SIDE} px on each side"
        )));
    }
    let camera = match &opts.camera {
        Some(c) => {
            if (c.intrinsics.width, c.intrinsics.height) != (w, h) {
                return Err(LaneError::BadImage(format!(
                    "birds_eye_from_straight_road: frame is {w}x{h}, the camera {}x{}",
                    c.intrinsics.width, c.intrinsics.height
                )));
            }
            *c
        }
        None => {
            let f = 0.5 * f64::from(w) / (0.5 * opts.assumed_hfov_deg.to_radians()).tan();
            CameraModel::pinhole(
                w,
                h,
                f,
                f,
                0.5 * (f64::from(w) - 1.0),
                0.5 * (f64::from(h) - 1.0),
            )?
        }
    };
    let ideal = if camera.distortion.is_zero() {
        frame.clone()
    } else {
        crate::warp::undistort(frame, &camera)?
    };
    let mut binary = GrayImage::new(w, h);
    opts.threshold
        .apply_into(&ideal, opts.order, &mut FilterScratch::new(), &mut binary)?;
    let lines = find_lines(&binary, None)?;
    let vp = vanishing_point(&lines, h)?;
    // Second pass: the region from just below the vanishing point.
    let lines = find_lines(&binary, Some(vp[1])).unwrap_or(lines);
    let vp = vanishing_point(&lines, h)?;
    let pinhole = CameraModel {
        distortion: Distortion::default(),
        ..camera
    };
    let (pitch, yaw) = mount_angles(&pinhole, vp)?;
    let unit = CameraMount {
        x: opts.camera_ahead,
        y: 0.0,
        height: 1.0,
        roll: 0.0,
        pitch,
        yaw,
    };
    let w1 = lane_width_at_unit_height(&pinhole, &unit, &lines, vp, h)?;
    let height = match opts.camera_height {
        None => opts.lane_width / w1,
        Some(hc) => {
            let measured = hc * w1;
            if (measured / opts.lane_width - 1.0).abs() > 0.25 {
                return Err(LaneError::Geometry(format!(
                    "birds_eye_from_straight_road: with the camera {hc} m high the lane is {measured:.2} m wide, not {} m (more than 25 % off: check the height, the lane width or the intrinsics)",
                    opts.lane_width
                )));
            }
            hc
        }
    };
    let mount = CameraMount { height, ..unit };
    let grid = grid_for(&pinhole, &mount, &lines, h, opts.lane_width)?;
    let mut config = PipelineConfig::for_camera(camera, mount, grid, opts.lane_width)?;
    config.order = opts.order;
    // The bird's-eye lines are ~7.5 px wide: a 3x3 blur keeps thin far dashes above the threshold.
    config.threshold = ThresholdConfig {
        blur_ksize: opts.threshold.blur_ksize.min(3),
        ..opts.threshold
    };
    // With distortion the remap applies it itself (BirdsEye::Mount without
    // an undistort stage uses the camera's distortion).
    config.validate()?;
    Ok(StraightRoadFit {
        config,
        lines,
        vanishing_point: vp,
        camera,
        mount,
        lane_width: height * w1,
    })
}

fn check_options(o: &StraightRoadOptions) -> Result<(), LaneError> {
    let ok = o.lane_width.is_finite()
        && o.lane_width > 0.0
        && o.camera_height.is_none_or(|h| h.is_finite() && h > 0.0)
        && o.assumed_hfov_deg.is_finite()
        && (10.0..=170.0).contains(&o.assumed_hfov_deg)
        && o.camera_ahead.is_finite();
    if !ok {
        return Err(LaneError::InvalidConfig(format!(
            "StraightRoadOptions: need lane_width > 0, camera_height > 0, assumed_hfov_deg in [10, 170] and a finite camera_ahead, got lane_width {}, camera_height {:?}, assumed_hfov_deg {}, camera_ahead {}",
            o.lane_width, o.camera_height, o.assumed_hfov_deg, o.camera_ahead
        )));
    }
    if let Some(c) = &o.camera {
        c.validate()?;
    }
    o.threshold.validate()
}

/// Largest frame side (px): bounds the vote's memory (about 50 MB).
const MAX_SIDE: u32 = 16384;
/// Farthest distance of the grid ahead of the camera, in lane widths (8:
/// 30 m on a 3.7 m lane, the range of the hand-made Udacity preset).
/// Farther, the flat-ground model is too sensitive to the car's pitch and
/// the road's slope: a 0.2° change moves a point 30 m ahead by 8 %, and the
/// lines seem to converge or diverge.
const FAR_LANES: f64 = 8.0;
/// Half the lateral span of the grid, in lane widths (the lane and a quarter
/// of each neighbour: a lane line is found with the car up to 0.75 lane
/// widths off centre, and the clutter beyond a neighbouring line, such as
/// verges, barriers and shadows, stays out of the view).
const HALF_SPAN_LANES: f64 = 1.25;
/// Bird's-eye pixels across a painted line (of [`LINE_FRACTION`] of the
/// lane): 7.5, i.e. 45 px/m on a 3.7 m lane, enough for a 3x3 opening to
/// keep thin far dashes.
const LINE_PX: f64 = 7.5;

/// Slopes voted per side.
const N_SLOPES: usize = 240;
/// Column bin of the vote (px); each vote also counts in the two
/// neighbouring bins (dashes of one line, slightly bent by the lens, still
/// add up).
const A_BIN: f64 = 3.0;

/// Centres `(u, v)` of the runs of marked pixels (at most `max_run` long,
/// not touching the image border) in rows `v0..` of the mask, bottom 3 %
/// excluded (a car's hood).
fn run_centres(binary: &GrayImage, v0: u32, max_run: usize) -> Vec<(f64, f64)> {
    let (w, h) = binary.dimensions();
    let v1 = (f64::from(h) * 0.97) as u32;
    let raw = binary.as_raw();
    let mut out = Vec::new();
    for v in v0..v1.min(h) {
        let row = &raw[(v * w) as usize..((v + 1) * w) as usize];
        let mut u = 0usize;
        while u < row.len() {
            if row[u] == 0 {
                u += 1;
                continue;
            }
            let start = u;
            while u < row.len() && row[u] != 0 {
                u += 1;
            }
            // A run cut by the image border has a biased centre.
            if u - start <= max_run && start > 0 && u < row.len() {
                out.push((0.5 * (start + u - 1) as f64, f64::from(v)));
            }
        }
    }
    out
}

/// The lane lines in the lower part of the mask (below `v_top` + 5 % of
/// the image when given, else the lower half): a Hough vote over
/// `u = a + b (v − v_bottom)` of the runs' centres (one vote per run and
/// row, so long lines beat thick blobs), the strongest line of either side
/// first, then the strongest of the other side among those meeting it
/// above the bottom fifth of the voted rows (a vanishing point).
fn find_lines(binary: &GrayImage, v_top: Option<f64>) -> Result<[ImageLine; 2], LaneError> {
    let (w, h) = binary.dimensions();
    let (fw, fh) = (f64::from(w), f64::from(h));
    let v0 = match v_top {
        Some(t) => (t + 0.05 * fh).clamp(0.0, fh - 8.0),
        None => 0.5 * fh,
    } as u32;
    let v_ref = fh - 1.0;
    // Slopes: angles from the vertical in (8°, 75°) each side.
    let slope = |i: usize, side: f64| {
        let ang = (8.0 + 67.0 * (i as f64 + 0.5) / N_SLOPES as f64).to_radians();
        side * ang.tan()
    };
    let a_lo = -2.0 * fw;
    let n_a = ((5.0 * fw) / A_BIN).ceil() as usize;
    let mut acc = vec![0u32; 2 * N_SLOPES * n_a];
    let max_run = (fw / 25.0).max(4.0) as usize;
    let pts = run_centres(binary, v0, max_run);
    for &(u, v) in &pts {
        let dv = v - v_ref;
        for (k, side) in [-1.0, 1.0].iter().enumerate() {
            for i in 0..N_SLOPES {
                let a = u - slope(i, *side) * dv;
                let j = ((a - a_lo) / A_BIN) as isize;
                for jj in [j - 1, j, j + 1] {
                    if jj >= 0 && (jj as usize) < n_a {
                        acc[(k * N_SLOPES + i) * n_a + jj as usize] += 1;
                    }
                }
            }
        }
    }
    let min_votes = ((fh - f64::from(v0)) * 0.08).max(12.0) as u32;
    let names = ["left", "right"];
    let line_of = |k: usize, cell: usize| {
        let (i, j) = (cell / n_a, cell % n_a);
        ImageLine {
            a: a_lo + (j as f64 + 0.5) * A_BIN,
            b: slope(i, [-1.0, 1.0][k]),
            v_ref,
            support: 0,
            v_low: v_ref,
        }
    };
    let best_of = |k: usize, ok: &dyn Fn(&ImageLine) -> bool| -> Option<(usize, u32)> {
        let block = &acc[k * N_SLOPES * n_a..(k + 1) * N_SLOPES * n_a];
        let mut best: Option<(usize, u32)> = None;
        for (cell, &votes) in block.iter().enumerate() {
            if votes >= min_votes && best.is_none_or(|b| votes > b.1) && ok(&line_of(k, cell)) {
                best = Some((cell, votes));
            }
        }
        best
    };
    let any = |_: &ImageLine| true;
    let (l0, r0) = (best_of(0, &any), best_of(1, &any));
    let anchor = match (l0, r0) {
        (Some(l), Some(r)) => {
            if l.1 >= r.1 {
                0
            } else {
                1
            }
        }
        (Some(_), None) => 0,
        (None, Some(_)) => 1,
        (None, None) => {
            return Err(LaneError::Geometry(format!(
                "birds_eye_from_straight_road: no lane line found (fewer than {min_votes} rows on any line in the lower image): is the road straight and are its lines marked by the threshold?"
            )))
        }
    };
    let first = refine_line(
        binary,
        line_of(anchor, [l0, r0][anchor].map_or(0, |c| c.0)),
        v0,
        max_run,
    );
    let other = 1 - anchor;
    // The vanishing point lies above the bottom fifth of the voted rows.
    let v_lim = v_ref - 0.2 * (v_ref - f64::from(v0));
    let meets_above = |l: &ImageLine| {
        let db = first.b - l.b;
        if db.abs() < 1e-9 {
            return false;
        }
        let t = (l.a - first.a) / db;
        let v = v_ref + t;
        v < v_lim && v > -fh
    };
    let Some((cell, _)) = best_of(other, &meets_above) else {
        return Err(LaneError::Geometry(format!(
            "birds_eye_from_straight_road: no {} lane line found meeting the {} one above the road (fewer than {min_votes} rows): is the road straight and are both its lines marked by the threshold?",
            names[other], names[anchor]
        )));
    };
    let second = refine_line(binary, line_of(other, cell), v0, max_run);
    let mut out = [first, second];
    if anchor == 1 {
        out.swap(0, 1);
    }
    if out[0].u_at(v_ref) >= out[1].u_at(v_ref) {
        return Err(LaneError::Geometry(
            "birds_eye_from_straight_road: the left line is not left of the right one at the bottom of the image".into(),
        ));
    }
    Ok(out)
}

/// Least-squares refit of `u = a + b (v − v_ref)` on the centres of the
/// runs nearest to the line in each row within a band (three passes, the
/// band shrinking from 8 to 3 px plus 1 % of the distance to the bottom).
fn refine_line(binary: &GrayImage, mut line: ImageLine, v0: u32, max_run: usize) -> ImageLine {
    let (w, h) = binary.dimensions();
    let raw = binary.as_raw();
    let v1 = (f64::from(h) * 0.97) as u32;
    for band in [8.0, 5.0, 3.0] {
        let (mut s1, mut sv, mut su, mut svv, mut suv) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let mut n = 0usize;
        let mut v_low = 0u32;
        for v in v0..v1.min(h) {
            let c = line.u_at(f64::from(v));
            let half = band + 0.01 * (f64::from(h) - f64::from(v));
            let row = &raw[(v * w) as usize..((v + 1) * w) as usize];
            // The run nearest to the line within the band.
            let (lo, hi) = ((c - half).floor(), (c + half).ceil());
            if hi < 0.0 || lo >= f64::from(w) {
                continue;
            }
            let (lo, hi) = (lo.max(0.0) as usize, (hi as usize).min(w as usize - 1));
            let mut best: Option<(f64, f64)> = None;
            let mut u = lo;
            while u <= hi {
                if row[u] == 0 {
                    u += 1;
                    continue;
                }
                let mut a0 = u;
                while a0 > 0 && row[a0 - 1] != 0 {
                    a0 -= 1;
                }
                let mut b0 = u;
                while b0 < row.len() && row[b0] != 0 {
                    b0 += 1;
                }
                if b0 - a0 <= max_run && a0 > 0 && b0 < row.len() {
                    let centre = 0.5 * (a0 + b0 - 1) as f64;
                    let d = (centre - c).abs();
                    if best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, centre));
                    }
                }
                u = b0.max(u + 1);
            }
            let Some((_, uc)) = best else { continue };
            let dv = f64::from(v) - line.v_ref;
            s1 += 1.0;
            sv += dv;
            su += uc;
            svv += dv * dv;
            suv += dv * uc;
            n += 1;
            v_low = v;
        }
        let det = s1 * svv - sv * sv;
        if n < 6 || det.abs() < 1e-9 {
            break;
        }
        line.b = (s1 * suv - sv * su) / det;
        line.a = (su - line.b * sv) / s1;
        line.support = n;
        line.v_low = f64::from(v_low);
    }
    line
}

/// Intersection of the two lines; must lie above the image bottom.
fn vanishing_point(lines: &[ImageLine; 2], h: u32) -> Result<[f64; 2], LaneError> {
    let (l, r) = (&lines[0], &lines[1]);
    let db = l.b - r.b;
    if db.is_nan() || db >= -1e-6 {
        return Err(LaneError::Geometry(
            "birds_eye_from_straight_road: the two lines do not converge upwards (parallel or diverging in the image)".into(),
        ));
    }
    let t = (r.a - l.a) / db;
    let v = l.v_ref + t;
    let u = l.u_at(v);
    if !(u.is_finite() && v.is_finite()) || v >= f64::from(h) - 1.0 - 0.1 * f64::from(h) {
        return Err(LaneError::Geometry(format!(
            "birds_eye_from_straight_road: the lines meet at row {v:.1}, not above the lower part of the {h}-row image"
        )));
    }
    Ok([u, v])
}

/// Pitch (down +) and yaw (left +) of a camera whose vanishing point of the
/// road is `vp` (car heading along the road, roll 0; see
/// [`CameraMount`] for the convention).
fn mount_angles(cam: &CameraModel, vp: [f64; 2]) -> Result<(f64, f64), LaneError> {
    let n = cam.intrinsics.pixel_to_normalized(vp);
    // Optical (x right, y down, z forward) → neutral vehicle axes (fwd, left, up).
    let g = [1.0, -n[0], -n[1]];
    let len = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    let g = [g[0] / len, g[1] / len, g[2] / len];
    let yaw = -g[1].asin();
    let pitch = g[2].atan2(g[0]);
    if yaw.abs() > 60f64.to_radians() || pitch.abs() > 80f64.to_radians() {
        return Err(LaneError::Geometry(format!(
            "birds_eye_from_straight_road: the vanishing point gives a camera yaw of {:.1}° and pitch of {:.1}° (more than 60° / 80°)",
            yaw.to_degrees(),
            pitch.to_degrees()
        )));
    }
    Ok((pitch, yaw))
}

/// Lateral distance (m) between the two lines on the ground for a camera
/// 1 m high, averaged over rows between the bottom and the vanishing point.
fn lane_width_at_unit_height(
    cam: &CameraModel,
    mount: &CameraMount,
    lines: &[ImageLine; 2],
    vp: [f64; 2],
    h: u32,
) -> Result<f64, LaneError> {
    let (mut sum, mut n) = (0.0, 0);
    let bottom = f64::from(h) - 1.0;
    for k in 0..8 {
        let v = bottom - (bottom - vp[1]) * (0.05 + 0.5 * k as f64 / 8.0);
        let (Some(l), Some(r)) = (
            mount.ideal_pixel_to_ground(cam, [lines[0].u_at(v), v]),
            mount.ideal_pixel_to_ground(cam, [lines[1].u_at(v), v]),
        ) else {
            continue;
        };
        sum += l[1] - r[1];
        n += 1;
    }
    let w1 = sum / f64::from(n.max(1));
    if n == 0 || !(w1.is_finite() && w1 > 1e-6) {
        return Err(LaneError::Geometry(
            "birds_eye_from_straight_road: the lines do not meet the ground below the horizon"
                .into(),
        ));
    }
    Ok(w1)
}

/// The metric grid (see [`birds_eye_from_straight_road`] step 4).
fn grid_for(
    cam: &CameraModel,
    mount: &CameraMount,
    lines: &[ImageLine; 2],
    h: u32,
    lane_width: f64,
) -> Result<BirdsEyeGrid, LaneError> {
    let w = f64::from(cam.intrinsics.width);
    // The lowest row where a line is seen: below it lies the car's hood (or
    // the bottom 3 % of the image, which the line search skips).
    let bottom = lines[0].v_low.max(lines[1].v_low).min(f64::from(h) - 1.0);
    // Where both lines are inside the image (8 px margin) and seen: the
    // farther of the two lines' lowest visible points.
    let mut x_near = f64::NEG_INFINITY;
    for line in lines {
        let u = line.u_at(bottom);
        let v = if u < 8.0 || u > w - 9.0 {
            // The row where the line enters the image from the side.
            let edge = if u < 8.0 { 8.0 } else { w - 9.0 };
            line.v_ref + (edge - line.a) / line.b
        } else {
            bottom
        };
        let g = mount
            .ideal_pixel_to_ground(cam, [line.u_at(v), v])
            .ok_or_else(|| {
                LaneError::Geometry(
                    "birds_eye_from_straight_road: a line's lowest visible point is above the horizon"
                        .into(),
                )
            })?;
        x_near = x_near.max(g[0]);
    }
    let lane_px_bottom = lines[1].u_at(bottom) - lines[0].u_at(bottom);
    if lane_px_bottom.is_nan() || lane_px_bottom <= 0.08 * w {
        return Err(LaneError::Geometry(format!(
            "birds_eye_from_straight_road: the lane is {lane_px_bottom:.0} px wide at the bottom of a {w:.0} px image (need 8 %)"
        )));
    }
    let f = cam.intrinsics.fx;
    let depth_far = (LINE_FRACTION * lane_width * f / 2.0).min(FAR_LANES * lane_width);
    let x_far = mount.x + depth_far;
    let x_near = x_near.max(mount.x + 0.5 * lane_width);
    if x_far.is_nan() || x_far <= x_near + lane_width {
        return Err(LaneError::Geometry(format!(
            "birds_eye_from_straight_road: the lines are seen from {x_near:.1} m but resolved only up to {x_far:.1} m"
        )));
    }
    let px_per_m = LINE_PX / (LINE_FRACTION * lane_width);
    Ok(BirdsEyeGrid {
        x_near,
        x_far,
        y_left: HALF_SPAN_LANES * lane_width,
        y_right: -HALF_SPAN_LANES * lane_width,
        px_per_m,
    })
}
