//! The per-frame lane-detection chain and its per-dataset presets.
//!
//! One pass per frame, no allocation once built:
//! 1. **gather**: one precomputed [`RemapTable`] (built once per configuration
//!    by [`GeometryChain::build_table`]: resize → rotate → undistort →
//!    bird's-eye, composed) turns the camera frame into the bird's-eye RGB
//!    image, row by row, extracting the threshold channel(s) of each row
//!    while it is in cache;
//! 2. **binarize**: the channel is blurred once (the result is also the
//!    intensity image that weights the arc fit), thresholded (with the
//!    optional second channel) and opened, and line runs cut by the edge of
//!    the camera's view are cleared ([`LanePipeline::valid_mask`]), all on
//!    the bird's-eye image only;
//! 3. **search**: the [`LaneTracker`](crate::search::LaneTracker) searches around the previous fit or with
//!    sliding windows inside the speed-adaptive region of interest
//!    ([`RoiConfig`]), fits, checks, smooths and converts to the vehicle frame.
//!
//! Steps 1–2 are the arithmetic of the stage functions ([`RemapTable::remap_into`],
//! [`ThresholdConfig::apply_into`], [`crate::color::channel_into`],
//! [`gaussian_blur_into`]) fused, so their outputs are identical to
//! [`LanePipeline::process_staged`], which runs those functions one after
//! the other (the reference, tested bit for bit on the committed photos and
//! synthetic frames).
//!
//! Every stage buffer is reachable for notebooks ([`LanePipeline::birds_eye`],
//! [`LanePipeline::binary`], [`LanePipeline::windows`], [`LanePipeline::tracker`], ...),
//! and [`draw_overlay`] renders them for inspection and golden images.
//!
//! Metric scale: with a metric bird's-eye grid ([`BirdsEye::Mount`]) the
//! pixel-to-metre map is exact ([`BirdsEyeGrid::pixel_to_ground`]: row → x
//! ahead, column → y left). A homography bird's-eye ([`BirdsEye::Homography`])
//! has no metric grid, so [`PipelineConfig::pixel_scale`] gives metres per
//! pixel (Udacity's convention: 30 m per 720 rows, 3.7 m per 700 columns at
//! 1280x720).

use std::ops::Deref;

use image::{GrayImage, ImageBuffer, Rgb, RgbImage};

use crate::color::{channel_into, ColorChannel};
use crate::contrast::LocalContrast;
use crate::filter::{gaussian_blur_into, FilterScratch, ThresholdConfig};
use crate::fused::{suppress_border_runs, Fused};
use crate::geometry::{perspective_transform, BirdsEyeGrid};
use crate::search::{
    LaneEstimate, LaneModel, MetricMap, RoiConfig, Side, TrackerConfig, Window, WindowConfig,
};
use crate::synth::SynthConfig;
use crate::tracker::{FilterConfig, Motion, Tracker};
use crate::warp::{BirdsEye, GeometryChain, RemapTable};
use crate::{ChannelOrder, LaneError};

/// Metres per pixel of a homography bird's-eye image (ignored with a metric
/// grid). The bottom row is `x_near` metres ahead of the vehicle origin, rows
/// up add `m_per_row`; column `center_col` is the car's centre line (`y = 0`),
/// columns to the right subtract `m_per_col`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PixelScale {
    /// Distance ahead of the bottom row (m).
    pub x_near: f64,
    /// Metres per bird's-eye row (> 0).
    pub m_per_row: f64,
    /// Metres per bird's-eye column (> 0).
    pub m_per_col: f64,
    /// Column of the car's centre line (px); `None` = the image's centre column.
    pub center_col: Option<f64>,
}

impl Default for PixelScale {
    /// Udacity's convention at 1280x720 (30 m / 720 rows, 3.7 m / 700
    /// columns), bottom row 5 m ahead, centred camera.
    fn default() -> Self {
        Self {
            x_near: 5.0,
            m_per_row: 30.0 / 720.0,
            m_per_col: 3.7 / 700.0,
            center_col: None,
        }
    }
}

/// Everything the pipeline needs, built once: geometry, binarization, search,
/// region of interest and tracking.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineConfig {
    /// Width of the input frames (px).
    pub input_width: u32,
    /// Height of the input frames (px).
    pub input_height: u32,
    /// The composed geometric chain from the input frame to the bird's-eye image.
    pub geometry: GeometryChain,
    /// Channel order of the input frames.
    pub order: ChannelOrder,
    /// Channel, blur, threshold and opening (on the bird's-eye image).
    pub threshold: ThresholdConfig,
    /// Sliding windows (bird's-eye pixels).
    pub windows: WindowConfig,
    /// Speed-adaptive region of interest (m).
    pub roi: RoiConfig,
    /// Tracking, sanity checks and smoothing.
    pub tracker: TrackerConfig,
    /// Degree of the lane-line polynomials (1..=3).
    pub poly_degree: usize,
    /// Metres per pixel for a homography bird's-eye (ignored with a metric grid).
    pub pixel_scale: PixelScale,
}

impl Default for PipelineConfig {
    /// [`PipelineConfig::synthetic_f1tenth`].
    fn default() -> Self {
        Self::synthetic_f1tenth()
    }
}

impl PipelineConfig {
    /// The 1:10 synthetic car of [`crate::synth::SynthConfig::f1tenth_default`]:
    /// 640x480 pinhole, fx = fy = 380, cx = 320, cy = 240, camera 0.15 m high,
    /// 0.10 m ahead of the rear axle, pitched 20° down; lane 0.8 m between line
    /// centres, 0.05 m white lines on grey asphalt
    /// ([`crate::synth::RoadStyle::f1tenth`]).
    ///
    /// Bird's-eye grid 0.4..2.6 m ahead, ±1.0 m, 100 px/m (200x220). Where
    /// the camera sees the ground: its bottom row looks 52.3° down (20° pitch plus
    /// atan(240/380)), i.e. 0.12 m ahead of the lens, x = 0.22 m; its
    /// half-width on the ground is 0.842 × the optical depth
    /// (`320/380`), ±0.28 m at x = 0.4 m, ±0.44 m at 0.6 m, ±0.75 m at 1.0 m.
    /// So both lines of a centred car (±0.4 m) are in view from x ≈ 0.56 m,
    /// the nearer line of a car 0.16 m off centre from x ≈ 0.4 m and the
    /// farther one from ≈ 0.75 m; the grid starts where the first line
    /// appears, because the arc model ([`LaneModel::Arc`]) uses each line
    /// over whatever stretch it is seen (data near the car pin the heading
    /// at the rear axle). ROI far edge `clamp(2.0 + 0.4 v, 1.8, 2.6)` m: at
    /// 2 m a bird's-eye pixel is still about two camera pixels wide
    /// laterally, and 1.6 m of seen lane fixes the curvature four times
    /// better than the 0.8 m of a 0.8..1.6 m region. 12 windows (13 rows
    /// each) with slope prediction
    /// ([`TrackerConfig::window_slope_prediction`]) follow the inner line of
    /// an R = 2 m bend (1.6 m radius, up to ~1.3 px sideways per row).
    /// Binarization: grey > 140 (white paint on grey-80 asphalt) OR the
    /// local-contrast test ([`crate::contrast::LocalContrast::default`]:
    /// paint at least twice as bright as the 15x15 opening around it, for
    /// markings in shadow), 5x5 blur, 3x3 opening. Lines are fitted with degree 2 (the polynomial fields);
    /// the scalars come from the concentric arc fit, weighted by the blurred
    /// grey level above 140; tracker widths 0.5..1.2 m.
    pub fn synthetic_f1tenth() -> Self {
        let grid = BirdsEyeGrid {
            x_near: 0.4,
            x_far: 2.6,
            y_left: 1.0,
            y_right: -1.0,
            px_per_m: 100.0,
        };
        let synth = SynthConfig::f1tenth_default();
        Self {
            input_width: 640,
            input_height: 480,
            geometry: GeometryChain {
                resize: None,
                rotate_deg: 0.0,
                undistort: None,
                // The camera the synthetic f1tenth frames are rendered with.
                birds_eye: BirdsEye::Mount {
                    camera: synth.camera,
                    mount: synth.mount,
                    grid,
                },
            },
            order: ChannelOrder::Bgr,
            threshold: ThresholdConfig {
                channel: ColorChannel::Gray,
                blur_ksize: 5,
                blur_sigma: 0.0,
                threshold: 140,
                open_ksize: 3,
                second: None,
                // Markings in shadow: a white top-hat, ratio 2 (crate::contrast).
                local: Some(LocalContrast::default()),
            },
            windows: WindowConfig {
                n_windows: 12,
                margin_px: 12,
                min_pixels: 15,
                lane_width_px_prior: 80.0,
                min_separation_px: 40,
                histogram_fraction: 0.4,
                min_base_count: 5,
            },
            roi: RoiConfig {
                d0: 2.0,
                t_preview: 0.4,
                d_min: 1.8,
                d_max: 2.6,
            },
            tracker: TrackerConfig {
                search_margin_px: 10,
                min_line_pixels: 40,
                full_confidence_pixels: 400,
                lane_width_nominal: 0.8,
                lane_width_min: 0.5,
                lane_width_max: 1.2,
                max_width_variation: 0.25,
                max_curvature: 2.0,
                max_line_width_px: 20.0,
                filter: FilterConfig::for_lane_width(0.8),
                ..TrackerConfig::default()
            },
            poly_degree: 2,
            pixel_scale: PixelScale::default(),
        }
    }

    /// The lane detector for [`SynthConfig::full_size_default`] frames of a
    /// 3.6 m lane: [`PipelineConfig::synthetic_f1tenth`] with a bird's-eye
    /// grid 5–27 m ahead and ±5 m wide at 40 px/m (the camera, 1.3 m high
    /// and pitched 8°, sees the ground from 3.5 m and both lines of the lane
    /// from about 4.2 m ahead of the rear axle), windows for a 144 px
    /// (3.6 m) lane, the ROI far edge `clamp(15 + 1.0 v, 15, 27)` m, and
    /// lane widths 2.5–5 m. The pixel sizes are the 1:10 preset's in lane
    /// widths, and a 0.10 m line is 4 px wide as a 1:10 line is (at 20 px/m
    /// it was 2 px, and the 5x5 blur and 3x3 opening erased thin yellow
    /// lines); the pixel counts, bands and gates are scaled to match.
    pub fn synthetic_full_size() -> Self {
        let synth = SynthConfig::full_size_default();
        let mut p = Self::synthetic_f1tenth();
        p.geometry.birds_eye = BirdsEye::Mount {
            camera: synth.camera,
            mount: synth.mount,
            grid: BirdsEyeGrid {
                x_near: 5.0,
                x_far: 27.0,
                y_left: 5.0,
                y_right: -5.0,
                px_per_m: 40.0,
            },
        };
        p.windows = WindowConfig {
            margin_px: 24,
            min_pixels: 60,
            lane_width_px_prior: 144.0,
            min_separation_px: 72,
            min_base_count: 10,
            ..p.windows
        };
        p.roi = RoiConfig {
            d0: 15.0,
            t_preview: 1.0,
            d_min: 15.0,
            d_max: 27.0,
        };
        p.tracker = TrackerConfig {
            search_margin_px: 20,
            min_line_pixels: 160,
            full_confidence_pixels: 2400,
            lane_width_nominal: 3.6,
            lane_width_min: 2.5,
            lane_width_max: 5.0,
            max_width_variation: 0.8,
            max_curvature: 0.2,
            max_line_width_px: 40.0,
            filter: FilterConfig {
                gate_floor_px: 8.0,
                gate_max_px: 80.0,
                min_rows: 16,
                ..FilterConfig::for_lane_width(3.6)
            },
            ..p.tracker
        };
        p
    }

    /// The original authors' simulator camera (monosim,
    /// [`crate::synth::SynthConfig::monosim`]): 640x480, fx = fy = 400,
    /// cx = 320, cy = 240, no distortion, mounted 0.83 m high, 2.0 m ahead of
    /// the rear axle, pitched 30° down; lane = two white lines at ±0.5 m,
    /// 0.113 m wide on black. Thresholds HSV V > 30, 5x5 blur, 5x5 opening
    /// ([`ThresholdConfig::monosim`]). Grid 2.6..6.6 m ahead, ±1.5 m, 80 px/m
    /// (240x320): the bottom image row looks 61° down (30° + atan(240/400)),
    /// x = 2.46 m, and the ground half-width there is ±0.75 m, so both lines
    /// (±0.5 m) are in view from the grid's near edge for a centred car. ROI
    /// `clamp(5 + 1.0 v, 5, 6.6)` m: the 2.4 m of lane seen at standstill
    /// pin the curvature, hence the heading 2.6 m back at the rear axle
    /// (at R = 20 m a 2.6..4 m region gave 0.8° heading errors), and let
    /// a line that leaves the view near the car (car 0.2 m off centre) be
    /// found further ahead.
    pub fn monosim() -> Self {
        let grid = BirdsEyeGrid {
            x_near: 2.6,
            x_far: 6.6,
            y_left: 1.5,
            y_right: -1.5,
            px_per_m: 80.0,
        };
        let synth = SynthConfig::monosim();
        Self {
            input_width: 640,
            input_height: 480,
            geometry: GeometryChain {
                resize: None,
                rotate_deg: 0.0,
                undistort: None,
                // The monosim camera (data/monosim/README.md), as lanekit::synth renders it.
                birds_eye: BirdsEye::Mount {
                    camera: synth.camera,
                    mount: synth.mount,
                    grid,
                },
            },
            order: ChannelOrder::Bgr,
            threshold: ThresholdConfig::monosim(),
            windows: WindowConfig {
                n_windows: 9,
                margin_px: 14,
                min_pixels: 20,
                lane_width_px_prior: 80.0,
                min_separation_px: 40,
                histogram_fraction: 0.4,
                min_base_count: 5,
            },
            roi: RoiConfig {
                d0: 5.0,
                t_preview: 1.0,
                d_min: 5.0,
                d_max: 6.6,
            },
            tracker: TrackerConfig {
                search_margin_px: 12,
                min_line_pixels: 60,
                full_confidence_pixels: 1000,
                lane_width_nominal: 1.0,
                lane_width_min: 0.6,
                lane_width_max: 1.5,
                max_width_variation: 0.3,
                max_curvature: 2.0,
                filter: FilterConfig::for_lane_width(1.0),
                ..TrackerConfig::default()
            },
            poly_degree: 2,
            pixel_scale: PixelScale::default(),
        }
    }

    /// Udacity `CarND-Advanced-Lane-Lines` dashcam (1280x720, distortion not
    /// corrected: the calibration is not part of the data). Resized to
    /// 640x360, then the Udacity trapezoid homography (src
    /// `[[585,460],[203,720],[1127,720],[695,460]]`, dst
    /// `[[320,0],[320,720],[960,720],[960,0]]`, both halved) to a 640x360
    /// bird's-eye. Scale: 30 m / 360 rows, 3.7 m / 350 columns (Udacity's
    /// 30 m / 720 px and 3.7 m / 700 px at half size), bottom row 5 m ahead.
    /// Binarization [`ThresholdConfig::udacity_daylight`] (HLS S > 120 OR
    /// L > 200). Widths 2.5..5 m.
    pub fn udacity_advanced() -> Self {
        let s = 0.5;
        let src = [
            [585.0, 460.0],
            [203.0, 720.0],
            [1127.0, 720.0],
            [695.0, 460.0],
        ]
        .map(|p| [p[0] * s, p[1] * s]);
        let dst = [[320.0, 0.0], [320.0, 720.0], [960.0, 720.0], [960.0, 0.0]]
            .map(|p| [p[0] * s, p[1] * s]);
        Self::homography_preset(
            1280,
            720,
            Some((640, 360)),
            &src,
            &dst,
            (640, 360),
            30.0 / 360.0,
            3.7 / 350.0,
        )
    }

    /// Udacity `CarND-LaneLines-P1` photos (960x540, solid white and yellow
    /// lines). Resized to 640x360; trapezoid src (in 960x540 pixels)
    /// `[[440,330],[150,540],[870,540],[530,330]]` to dst
    /// `[[160,0],[160,360],[480,360],[480,0]]` in a 640x360 bird's-eye; scale
    /// 3.7 m per 320 columns (the lane), 30 m / 360 rows, bottom row 5 m ahead.
    pub fn udacity_p1() -> Self {
        let s = 640.0 / 960.0;
        let src = [
            [440.0, 330.0],
            [150.0, 540.0],
            [870.0, 540.0],
            [530.0, 330.0],
        ]
        .map(|p| [p[0] * s, p[1] * s]);
        let dst = [[160.0, 0.0], [160.0, 360.0], [480.0, 360.0], [480.0, 0.0]];
        Self::homography_preset(
            960,
            540,
            Some((640, 360)),
            &src,
            &dst,
            (640, 360),
            30.0 / 360.0,
            3.7 / 320.0,
        )
    }

    #[allow(clippy::too_many_arguments)]
    fn homography_preset(
        in_w: u32,
        in_h: u32,
        resize: Option<(u32, u32)>,
        src: &[[f64; 2]; 4],
        dst: &[[f64; 2]; 4],
        (bw, bh): (u32, u32),
        m_per_row: f64,
        m_per_col: f64,
    ) -> Self {
        // A degenerate trapezoid cannot happen with these constants; fall back to identity.
        let h = perspective_transform(src, dst).unwrap_or_else(|_| nalgebra::Matrix3::identity());
        let lane_px = 3.7 / m_per_col;
        Self {
            input_width: in_w,
            input_height: in_h,
            geometry: GeometryChain {
                resize,
                rotate_deg: 0.0,
                undistort: None,
                birds_eye: BirdsEye::Homography {
                    h,
                    width: bw,
                    height: bh,
                },
            },
            order: ChannelOrder::Bgr,
            threshold: ThresholdConfig::udacity_daylight(),
            windows: WindowConfig {
                n_windows: 9,
                margin_px: 40,
                min_pixels: 40,
                lane_width_px_prior: lane_px,
                min_separation_px: (0.5 * lane_px) as u32,
                histogram_fraction: 0.5,
                min_base_count: 5,
            },
            // The bird's-eye covers only 30 m (5..35 m ahead), so the far edge
            // saturates at d_max = 35 m from 10 m/s up; below that the window
            // stack shortens (25 m ahead at standstill).
            roi: RoiConfig {
                d0: 25.0,
                t_preview: 1.0,
                d_min: 20.0,
                d_max: 35.0,
            },
            tracker: TrackerConfig {
                search_margin_px: 30,
                min_line_pixels: 60,
                full_confidence_pixels: 2000,
                lane_width_nominal: 3.7,
                lane_width_min: 2.5,
                lane_width_max: 5.0,
                max_width_variation: 1.0,
                max_curvature: 0.1,
                // Painted lines are 10-15 bird's-eye px wide (RMS 3-4 px alone).
                parallel_max_rms_px: 10.0,
                // Highway curves (R > 100 m) move a line under one pixel per
                // row here: the slope prediction would only add jitter.
                window_slope_prediction: false,
                ..TrackerConfig::default()
            },
            poly_degree: 2,
            pixel_scale: PixelScale {
                x_near: 5.0,
                m_per_row,
                m_per_col,
                center_col: None,
            },
        }
    }

    /// Checks every part; the geometry is validated by [`GeometryChain::validate`].
    pub fn validate(&self) -> Result<(), LaneError> {
        if self.input_width == 0 || self.input_height == 0 {
            return Err(LaneError::InvalidConfig(format!(
                "PipelineConfig: input size must be non-zero, got {}x{}",
                self.input_width, self.input_height
            )));
        }
        self.geometry.validate()?;
        self.threshold.validate()?;
        self.windows.validate()?;
        self.roi.validate()?;
        self.tracker.validate()?;
        if !(1..=3).contains(&self.poly_degree) {
            return Err(LaneError::InvalidConfig(format!(
                "PipelineConfig.poly_degree must be 1..=3, got {}",
                self.poly_degree
            )));
        }
        if let BirdsEye::Homography { .. } = self.geometry.birds_eye {
            let p = &self.pixel_scale;
            let ok = p.x_near.is_finite()
                && p.m_per_row.is_finite()
                && p.m_per_row > 0.0
                && p.m_per_col.is_finite()
                && p.m_per_col > 0.0
                && p.center_col.is_none_or(f64::is_finite);
            if !ok {
                return Err(LaneError::InvalidConfig(format!(
                    "PipelineConfig.pixel_scale: {p:?}"
                )));
            }
        }
        Ok(())
    }

    /// The pixel-to-metre map of the bird's-eye image this configuration produces.
    pub fn metric_map(&self, birds_w: u32, birds_h: u32) -> Result<MetricMap, LaneError> {
        match &self.geometry.birds_eye {
            BirdsEye::Mount { grid, .. } => MetricMap::from_fn(|u, v| grid.pixel_to_ground(u, v)),
            BirdsEye::Homography { .. } => {
                let p = &self.pixel_scale;
                let c = p.center_col.unwrap_or(0.5 * (birds_w as f64 - 1.0));
                MetricMap::from_meters_per_pixel(birds_h, p.x_near, p.m_per_row, c, p.m_per_col)
            }
        }
    }
}

/// The per-frame lane detector: owns the remap table, every stage buffer and
/// the tracker, so [`LanePipeline::process`] allocates nothing.
#[derive(Debug)]
pub struct LanePipeline {
    cfg: PipelineConfig,
    table: RemapTable,
    map: MetricMap,
    birds: RgbImage,
    binary: GrayImage,
    valid: GrayImage,
    scratch: FilterScratch,
    /// Blurred threshold channel (intensity weights of the arc fit).
    intensity: GrayImage,
    /// The unblurred channel, scratch for `intensity`.
    channel: GrayImage,
    /// Buffers of the fused per-frame image stage.
    fused: Fused,
    tracker: Tracker,
    row_top: u32,
    speed: f64,
}

impl LanePipeline {
    /// Validates the configuration and builds the remap table and buffers.
    pub fn new(cfg: PipelineConfig) -> Result<Self, LaneError> {
        cfg.validate()?;
        let table = cfg
            .geometry
            .build_table(cfg.input_width, cfg.input_height)?;
        let (w, h) = (table.width(), table.height());
        if w == 0 || h == 0 {
            return Err(LaneError::InvalidConfig("bird's-eye image is empty".into()));
        }
        let map = cfg.metric_map(w, h)?;
        let mut tracker = Tracker::new(cfg.tracker, cfg.windows, cfg.poly_degree)?;
        // Where the bird's-eye image sees the camera frame, shrunk by the
        // blur and opening radii plus one pixel (see `suppress_border_runs`).
        let white = RgbImage::from_pixel(cfg.input_width, cfg.input_height, Rgb([255, 255, 255]));
        let mut seen = RgbImage::new(w, h);
        table.remap_into(&white, &mut seen)?;
        let seen_mask = GrayImage::from_fn(w, h, |u, v| {
            image::Luma([if seen.get_pixel(u, v).0[0] == 255 {
                255
            } else {
                0
            }])
        });
        let k = 2 * (cfg.threshold.blur_ksize / 2 + cfg.threshold.open_ksize / 2 + 1) + 1;
        let valid = crate::filter::erode(&seen_mask, k)?;
        tracker.set_valid_mask(valid.clone());
        let fused = Fused::new(w, h, &valid);
        let mut p = Self {
            cfg,
            table,
            map,
            birds: RgbImage::new(w, h),
            binary: GrayImage::new(w, h),
            valid,
            scratch: FilterScratch::new(),
            intensity: GrayImage::new(w, h),
            channel: GrayImage::new(w, h),
            fused,
            tracker,
            row_top: 0,
            speed: 0.0,
        };
        // Grow the filter scratch once (both paths, on a black frame) so that
        // the first frame does not allocate.
        let black = RgbImage::new(p.cfg.input_width, p.cfg.input_height);
        let weighted = p.intensity_weighted();
        p.fused.run(
            &p.table,
            &black,
            p.cfg.order,
            &p.cfg.threshold,
            &mut p.scratch,
            weighted,
            &mut p.birds,
            &mut p.intensity,
            &mut p.binary,
        )?;
        let (birds, binary) = (&p.birds, &mut p.binary);
        p.cfg
            .threshold
            .apply_into(birds, p.cfg.order, &mut p.scratch, binary)?;
        p.row_top = p.cfg.roi.top_row(0.0, &p.map, h)?;
        p.update_intensity()?;
        Ok(p)
    }

    /// Processes one frame. `motion` is how the car moved since the previous
    /// frame: a longitudinal speed alone (`f64`, m/s) or measured
    /// [`crate::tracker::Odometry`] of the rear axle (speed, yaw rate, dt),
    /// which the tracker's motion model uses to predict the lane
    /// ([`crate::tracker`]); its speed sets the region of interest. The
    /// estimate refers to the rear axle (the vehicle origin). Errors: a
    /// frame of another size than configured → `BadImage`; a non-finite
    /// speed or invalid odometry → `InvalidConfig`. A lane that cannot be
    /// found is reported in the estimate's status, not as an error.
    ///
    /// The frame may own its pixels ([`RgbImage`]) or borrow them
    /// (`ImageBuffer<Rgb<u8>, &[u8]>` over a foreign buffer, e.g. a numpy
    /// array, without a copy).
    pub fn process<C>(
        &mut self,
        frame: &ImageBuffer<Rgb<u8>, C>,
        motion: impl Into<Motion>,
    ) -> Result<&LaneEstimate, LaneError>
    where
        C: Deref<Target = [u8]>,
    {
        let motion: Motion = motion.into();
        self.check_frame(frame.dimensions(), &motion)?;
        let weighted = self.intensity_weighted();
        self.fused.run(
            &self.table,
            frame,
            self.cfg.order,
            &self.cfg.threshold,
            &mut self.scratch,
            weighted,
            &mut self.birds,
            &mut self.intensity,
            &mut self.binary,
        )?;
        self.track(motion)
    }

    /// [`Self::process`] stage by stage with the public stage functions
    /// (remap, [`ThresholdConfig::apply_into`], then the intensity channel and
    /// blur again): the reference the fused per-frame path is tested against
    /// (same errors, same outputs). Slower; for tests and notebooks.
    pub fn process_staged<C>(
        &mut self,
        frame: &ImageBuffer<Rgb<u8>, C>,
        motion: impl Into<Motion>,
    ) -> Result<&LaneEstimate, LaneError>
    where
        C: Deref<Target = [u8]>,
    {
        let motion: Motion = motion.into();
        self.check_frame(frame.dimensions(), &motion)?;
        self.table.remap_into(frame, &mut self.birds)?;
        self.cfg.threshold.apply_into(
            &self.birds,
            self.cfg.order,
            &mut self.scratch,
            &mut self.binary,
        )?;
        suppress_border_runs(&mut self.binary, &self.valid);
        self.update_intensity()?;
        self.track(motion)
    }

    /// The errors of [`Self::process`]: invalid motion (a non-finite speed),
    /// a frame of another size.
    fn check_frame(&self, dims: (u32, u32), motion: &Motion) -> Result<(), LaneError> {
        motion.validate()?;
        let expect = (self.cfg.input_width, self.cfg.input_height);
        if dims != expect {
            return Err(LaneError::BadImage(format!(
                "frame is {dims:?}, the pipeline is configured for {expect:?}"
            )));
        }
        Ok(())
    }

    /// Everything after the binary mask and the intensity image: region of
    /// interest, tracking.
    fn track(&mut self, motion: Motion) -> Result<&LaneEstimate, LaneError> {
        let speed_mps = motion.speed();
        self.speed = speed_mps;
        self.row_top = self
            .cfg
            .roi
            .top_row(speed_mps, &self.map, self.binary.height())?;
        let weighted = self.intensity_weighted();
        let intensity = weighted.then_some((&self.intensity, self.cfg.threshold.threshold));
        self.tracker
            .update(&self.binary, intensity, &self.map, self.row_top, motion)
    }

    /// Whether the arc fit is weighted by intensity: the tracker asks for it,
    /// the lane model is the arc, and the threshold has a single channel.
    fn intensity_weighted(&self) -> bool {
        let t = &self.cfg.tracker;
        t.intensity_weights && t.lane_model == LaneModel::Arc && self.cfg.threshold.second.is_none()
    }

    /// Computes the blurred threshold channel of the bird's-eye image into
    /// `intensity` when [`Self::intensity_weighted`]; returns whether it did.
    fn update_intensity(&mut self) -> Result<bool, LaneError> {
        if !self.intensity_weighted() {
            return Ok(false);
        }
        let th = &self.cfg.threshold;
        channel_into(&self.birds, self.cfg.order, th.channel, &mut self.channel)?;
        gaussian_blur_into(
            &self.channel,
            th.blur_ksize,
            th.blur_sigma,
            &mut self.scratch,
            &mut self.intensity,
        )?;
        Ok(true)
    }

    /// Forgets the tracking history (e.g. after a jump in the scene).
    pub fn reset(&mut self) {
        self.tracker.reset();
    }

    /// The configuration.
    pub fn config(&self) -> &PipelineConfig {
        &self.cfg
    }

    /// The last estimate.
    pub fn estimate(&self) -> &LaneEstimate {
        self.tracker.estimate()
    }

    /// The composed remap table (input frame → bird's-eye).
    pub fn table(&self) -> &RemapTable {
        &self.table
    }

    /// The bird's-eye pixel-to-metre map.
    pub fn metric_map(&self) -> &MetricMap {
        &self.map
    }

    /// The last bird's-eye colour image (input channel order).
    pub fn birds_eye(&self) -> &RgbImage {
        &self.birds
    }

    /// The last binary bird's-eye mask (0/255).
    pub fn binary(&self) -> &GrayImage {
        &self.binary
    }

    /// The last blurred threshold channel of the bird's-eye image, whose
    /// excess over the threshold weights the arc fit's pixels (all zero when
    /// intensity weighting is off, see [`TrackerConfig::intensity_weights`]).
    pub fn intensity(&self) -> &GrayImage {
        &self.intensity
    }

    /// Where the bird's-eye image sees the camera frame, shrunk by the blur
    /// and opening radii plus one pixel (255 = valid). Runs of the binary
    /// mask touching its border are cleared before the search.
    pub fn valid_mask(&self) -> &GrayImage {
        &self.valid
    }

    /// The last sliding windows (empty or stale when the frame was tracked
    /// around the previous fit, see [`LaneTracker::method`](crate::search::LaneTracker::method)).
    pub fn windows(&self) -> &[Window] {
        &self.tracker.sliding().windows
    }

    /// The tracker (pixels used, method, sliding-window result, filter).
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// First row of the last search region.
    pub fn roi_top_row(&self) -> u32 {
        self.row_top
    }

    /// Speed of the last frame (m/s).
    pub fn last_speed(&self) -> f64 {
        self.speed
    }

    /// Runs the binarization of [`PipelineConfig::threshold`] alone on any
    /// bird's-eye image (allocates; for notebooks).
    pub fn binarize(&self, birds_eye: &RgbImage) -> Result<GrayImage, LaneError> {
        let mut out = GrayImage::new(birds_eye.width(), birds_eye.height());
        self.cfg.threshold.apply_into(
            birds_eye,
            self.cfg.order,
            &mut FilterScratch::new(),
            &mut out,
        )?;
        Ok(out)
    }
}

fn put(img: &mut RgbImage, u: i64, v: i64, c: [u8; 3]) {
    if u >= 0 && v >= 0 && (u as u32) < img.width() && (v as u32) < img.height() {
        img.put_pixel(u as u32, v as u32, Rgb(c));
    }
}

/// Renders the last frame's stages on the bird's-eye image (RGB order,
/// allocates): the bird's-eye colour image dimmed to 40 %, binary pixels light
/// grey, left-line pixels red, right-line pixels blue, search windows green,
/// the top of the search region cyan, the fitted left/right lines yellow and
/// the centre line magenta.
pub fn draw_overlay(p: &LanePipeline) -> RgbImage {
    let birds = p.birds_eye();
    let (w, h) = birds.dimensions();
    let mut out = RgbImage::new(w, h);
    let rgb_order = p.config().order == ChannelOrder::Rgb;
    for (o, (s, b)) in out
        .pixels_mut()
        .zip(birds.pixels().zip(p.binary().pixels()))
    {
        let c = if rgb_order {
            s.0
        } else {
            [s.0[2], s.0[1], s.0[0]]
        };
        *o = if b.0[0] != 0 {
            Rgb([200, 200, 200])
        } else {
            Rgb(c.map(|x| (u16::from(x) * 2 / 5) as u8))
        };
    }
    let (lp, rp) = p.tracker().line_pixels();
    for px in lp {
        put(&mut out, px[0] as i64, px[1] as i64, [255, 40, 40]);
    }
    for px in rp {
        put(&mut out, px[0] as i64, px[1] as i64, [40, 80, 255]);
    }
    if p.tracker().method() == crate::search::SearchMethod::SlidingWindows {
        for wd in p.windows() {
            let c = if wd.side == Side::Left {
                [0, 255, 0]
            } else {
                [0, 200, 80]
            };
            let (u0, u1, v0, v1) = (
                wd.u_lo as i64,
                wd.u_hi as i64 - 1,
                wd.v_lo as i64,
                wd.v_hi as i64 - 1,
            );
            for u in u0..=u1 {
                put(&mut out, u, v0, c);
                put(&mut out, u, v1, c);
            }
            for v in v0..=v1 {
                put(&mut out, u0, v, c);
                put(&mut out, u1, v, c);
            }
        }
    }
    let top = p.roi_top_row() as i64;
    for u in 0..w as i64 {
        put(&mut out, u, top, [0, 255, 255]);
    }
    let est = p.estimate();
    let map = p.metric_map();
    for (poly, c) in [
        (est.left, [255, 255, 0]),
        (est.right, [255, 255, 0]),
        (est.center, [255, 0, 255]),
    ] {
        let Some(q) = poly else { continue };
        let pix = map.poly_to_pixels(&q);
        for v in top..h as i64 {
            let u = pix.eval(v as f64).round();
            if u.is_finite() && u.abs() < 1e6 {
                put(&mut out, u as i64, v, c);
                put(&mut out, u as i64 + 1, v, c);
            }
        }
    }
    out
}
