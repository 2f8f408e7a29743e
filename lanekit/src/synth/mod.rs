//! Synthetic camera: renders what a camera on a car sees of a flat road.
//!
//! It is the ground truth of the lane-detection tests and the camera of the
//! closed-loop testbed, so it uses exactly the crate's camera model
//! ([`CameraModel`], distortion included) and mounting ([`CameraMount`]).
//!
//! # How a frame is made
//!
//! On flat ground the ray of every pixel is fixed for a camera mount, so
//! [`SynthCamera::new`] precomputes, once per camera, a **ray-to-ground
//! table**: for every pixel the point where its ray (through the pixel
//! centre, recovered with [`CameraModel::unproject`], so with distortion)
//! meets the ground `z = 0` in the **vehicle frame** (ISO: x forward, y left,
//! metres, origin = rear axle centre on the ground), the pixel's ground
//! footprint (the Jacobian of the ground point with respect to the pixel
//! coordinates, from the pixel's four corners) or "sky" when the ray does not
//! go down. A frame then moves each ground point by the vehicle pose
//! `[x, y, yaw]` in the world (metres, radians, yaw counter-clockwise from the
//! world x axis: a 2-D rigid transform) and shades it. Two shaders:
//!
//! - **Reference** ([`SynthCamera::render_into`], the default everywhere,
//!   also [`SynthCamera::render_reference_into`]): the exact analytic world
//!   at every pixel, byte for byte the renderer the tests, golden images and
//!   testbed runs were made with. Marking edges are **anti-aliased** by
//!   coverage: the pixel's ground footprint, projected on the marking's
//!   normal and tangent, is intersected with the marking as a box filter, so
//!   a marking that moves by a tenth of a pixel changes the intensities
//!   measurably and the coverage centroid of a line lies where the projection
//!   says. Markings are found per pixel through a uniform grid over the
//!   marking segments. Shadows and wear are evaluated at the pixel centre.
//! - **Fast** ([`SynthCamera::render_fast_into`], opt-in): the world's paint
//!   (markings with their wear) and light (shadows) are rasterised ONCE in
//!   world coordinates into a sparse, tiled mip pyramid whose finest texel
//!   comes from the camera's smallest ground footprint (two pixels' worth:
//!   1.25 mm for the 1:10 camera, 10 mm full size), doubled while a long
//!   road would exceed a memory budget of 65 536 level-0 tiles of 16 × 16
//!   texels. Each level-0 texel holds the exact box-filtered coverage of the
//!   analytic stripe model, coarser levels are box averages. A pixel reads
//!   the level whose texel matches its footprint (its smallest extent, or
//!   its largest over 4, whichever is larger) with one bilinear lookup per
//!   paint colour present in its tile, plus the asphalt noise from one small
//!   periodic raster shared by all cameras. The per-frame work is a few
//!   integer operations per pixel; it allocates nothing.
//!
//! The two agree to within the raster's resolution at marking edges (the
//! fast one is slightly softer where the camera magnifies the raster, at the
//! bottom of the image, and averages where the reference point-samples
//! shadows and wear); their asphalt texture and sensor noise are different
//! draws of the same statistics, so the bytes differ. The fast renderer is
//! not the default because of those differences: every camera-in-the-loop
//! test was tuned on the reference's bytes.
//! Cost (`cargo bench -p benches --bench synth`, 640 × 480, one core): see
//! the crate README; with the `rayon` feature rows are rendered in parallel.
//!
//! # Worlds ([`Ground`])
//!
//! - [`Ground::Procedural`]: asphalt of a base grey with a two-octave value
//!   noise texture (drawn from the seed), lane
//!   markings as world polylines with a width ([`Marking`]: solid or dashed,
//!   white or yellow), shadows / bright patches ([`Shadow`]) and worn paint
//!   ([`Wear`]).
//! - [`Ground::Texture`]: a top-down image of the ground with its scale and
//!   origin (for example the original authors' simulated track,
//!   [`monosim_texture`]), sampled bilinearly from a mip-map level chosen per
//!   pixel from its footprint (both renderers).
//!
//! Above the horizon the image shows the sky colour. Output channel order is
//! [`SynthConfig::order`] (BGR by default, as OpenCV). Everything random
//! (asphalt pattern, wear patches, sensor noise) is a hash of
//! [`SynthConfig::seed`], so a given seed, pose sequence and configuration
//! always give the same bytes.
//!
//! # Roads
//!
//! [`Road`] is a centre polyline with its two lines offset by ± half the lane
//! width and an optional centre line, each with its own colour, dashes and
//! width ([`RoadStyle`], [`LineStyle`]), plus its appearance along the road
//! ([`RoadAppearance`]: worn or missing paint, shadows and brightness
//! changes, stop lines, road and zebra crossings, all placed by arc length),
//! and the ground-truth lane errors of a pose ([`Road::lane_truth`], exact
//! against the drawn curve). Builders: [`straight_road`], [`curved_road`],
//! [`lane_world`], [`lane_markings_for_path`], [`offset_polyline`], and the
//! monosim track ([`monosim_texture`], [`monosim_centerline`],
//! [`MONOSIM_START_POSE`]).
//!
//! ```
//! use lanekit::synth::{straight_road, RoadStyle, SynthCamera, SynthConfig};
//! let road = straight_road(-2.0, 30.0, &RoadStyle::f1tenth()).unwrap();
//! let mut cam = SynthCamera::new(SynthConfig::f1tenth_default(), road.ground().unwrap()).unwrap();
//! let img = cam.render([0.0, 0.0, 0.0]).unwrap();
//! assert_eq!(img.dimensions(), (640, 480));
//! ```

mod analytic;
mod appearance;
mod camera;
#[doc(hidden)]
pub mod fast;
mod raster;
mod render;
mod road;
mod table;

pub use analytic::SMOOTH_TURN_RAD;
pub use appearance::{
    Crossing, CrossingKind, LineSel, LineWear, RoadAppearance, RoadShadow, StopLine,
};
pub use camera::SynthCamera;
pub use road::{
    curved_road, lane_markings_for_path, lane_world, offset_polyline, straight_road, LaneTruth,
    LineStyle, Road, RoadStyle,
};

use crate::camera::{CameraIntrinsics, CameraModel, Distortion};
use crate::geometry::CameraMount;
use crate::ChannelOrder;
use crate::LaneError;
use image::RgbImage;

/// Ground points farther than this (horizontal distance from the camera,
/// metres) are shaded as featureless average ground ("far ground").
pub const MAX_RANGE_M: f64 = 1000.0;

/// Largest accepted world coordinate (metres).
const MAX_COORD_M: f64 = 1e6;

#[inline]
fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

#[inline]
fn finite_coord(p: [f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite() && p[0].abs() <= MAX_COORD_M && p[1].abs() <= MAX_COORD_M
}

/// Colour of a lane marking (`"white"` / `"yellow"` in files; the
/// capitalised names are read too).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MarkingColor {
    /// White paint, RGB (235, 235, 235).
    #[default]
    #[serde(alias = "White")]
    White,
    /// Yellow paint, RGB (230, 190, 40).
    #[serde(alias = "Yellow")]
    Yellow,
}

impl MarkingColor {
    /// Number of colours.
    pub const COUNT: usize = 2;
    /// Every colour, in [`MarkingColor::index`] order.
    pub const ALL: [MarkingColor; Self::COUNT] = [MarkingColor::White, MarkingColor::Yellow];

    /// Position in [`MarkingColor::ALL`].
    pub fn index(self) -> usize {
        match self {
            MarkingColor::White => 0,
            MarkingColor::Yellow => 1,
        }
    }

    /// The paint colour in RGB order (before brightness, shadows and noise).
    pub fn rgb(self) -> [u8; 3] {
        match self {
            MarkingColor::White => [235, 235, 235],
            MarkingColor::Yellow => [230, 190, 40],
        }
    }
}

/// A painted lane marking: a stripe of `width` centred on a world polyline.
///
/// The polyline is drawn as a smooth curve where it turns by less than
/// [`SMOOTH_TURN_RAD`] (10°) at a vertex: each segment bends as a parabola
/// with the mean curvature of the circles through its end vertices and their
/// neighbours, so a sampled curve renders as the curve, not as chords. Sharper
/// vertices stay corners.
#[derive(Debug, Clone, PartialEq)]
pub struct Marking {
    /// Centre of the stripe, world coordinates (metres), at least two points.
    pub polyline: Vec<[f64; 2]>,
    /// Full width of the stripe (metres, > 0).
    pub width: f64,
    /// `None`: solid. `Some((on, off))`: dashes of length `on` metres separated
    /// by gaps of `off` metres, measured along the polyline from its first
    /// point (which starts a dash).
    pub dashed: Option<(f64, f64)>,
    /// Paint colour.
    pub color: MarkingColor,
}

impl Marking {
    /// A solid marking of `width` metres along `polyline` (world metres).
    pub fn solid(polyline: Vec<[f64; 2]>, width: f64, color: MarkingColor) -> Self {
        Self {
            polyline,
            width,
            dashed: None,
            color,
        }
    }

    /// Checks: at least two finite points within ±1e6 m, width finite in
    /// (0, 100] m, dashes finite with `on > 0` and `off >= 0`.
    pub fn validate(&self) -> Result<(), LaneError> {
        if self.polyline.len() < 2 {
            return Err(LaneError::InvalidConfig(
                "Marking::polyline needs at least 2 points".into(),
            ));
        }
        if !self.polyline.iter().all(|p| finite_coord(*p)) {
            return Err(LaneError::InvalidConfig(
                "Marking::polyline points must be finite and within ±1e6 m".into(),
            ));
        }
        if !(self.width.is_finite() && self.width > 0.0 && self.width <= 100.0) {
            return Err(LaneError::InvalidConfig(format!(
                "Marking::width must be in (0, 100] m, got {}",
                self.width
            )));
        }
        if let Some((on, off)) = self.dashed {
            if !(on.is_finite() && off.is_finite() && on > 0.0 && off >= 0.0 && on + off < 1e6) {
                return Err(LaneError::InvalidConfig(format!(
                    "Marking::dashed needs finite on > 0 and off >= 0 m, got ({on}, {off})"
                )));
            }
        }
        Ok(())
    }
}

/// A region of the ground whose brightness is multiplied by `factor`: a
/// shadow (`factor < 1`) or a bright patch such as glare (`factor > 1`).
#[derive(Debug, Clone, PartialEq)]
pub struct Shadow {
    /// Simple polygon in world coordinates (metres), at least three points
    /// (even-odd rule; the closing edge is implied).
    pub polygon: Vec<[f64; 2]>,
    /// Brightness multiplier inside the polygon, finite in [0, 4].
    pub factor: f64,
}

impl Shadow {
    /// Checks: at least three finite points within ±1e6 m, factor in [0, 4].
    pub fn validate(&self) -> Result<(), LaneError> {
        if self.polygon.len() < 3 || !self.polygon.iter().all(|p| finite_coord(*p)) {
            return Err(LaneError::InvalidConfig(
                "Shadow::polygon needs at least 3 finite points within ±1e6 m".into(),
            ));
        }
        if !(self.factor.is_finite() && (0.0..=4.0).contains(&self.factor)) {
            return Err(LaneError::InvalidConfig(format!(
                "Shadow::factor must be in [0, 4], got {}",
                self.factor
            )));
        }
        Ok(())
    }
}

/// A region where the paint is worn: inside the polygon the paint's
/// coverage is multiplied by a patchy mask (a value noise of cells
/// `patch_m` thresholded by `amount`), so `amount` 0 leaves the paint
/// intact, 1 removes it, and in between roughly that fraction of it is gone
/// in patches. Asphalt and shadows are unchanged.
#[derive(Debug, Clone, PartialEq)]
pub struct Wear {
    /// Simple polygon in world coordinates (metres), at least three points.
    pub polygon: Vec<[f64; 2]>,
    /// How much paint is gone, in [0, 1].
    pub amount: f64,
    /// Size of the worn patches (metres, finite in (0, 100]).
    pub patch_m: f64,
}

impl Wear {
    /// Checks: at least three finite points within ±1e6 m, amount in [0, 1],
    /// patch size in (0, 100] m.
    pub fn validate(&self) -> Result<(), LaneError> {
        if self.polygon.len() < 3 || !self.polygon.iter().all(|p| finite_coord(*p)) {
            return Err(LaneError::InvalidConfig(
                "Wear::polygon needs at least 3 finite points within ±1e6 m".into(),
            ));
        }
        if !((0.0..=1.0).contains(&self.amount)
            && self.patch_m.is_finite()
            && self.patch_m > 0.0
            && self.patch_m <= 100.0)
        {
            return Err(LaneError::InvalidConfig(format!(
                "Wear needs amount in [0, 1] and patch_m in (0, 100] m, got {} and {}",
                self.amount, self.patch_m
            )));
        }
        Ok(())
    }
}

/// What the ground looks like.
#[derive(Clone, PartialEq)]
pub enum Ground {
    /// Procedural asphalt with markings, shadows and worn paint.
    Procedural {
        /// Mean asphalt grey level (0..255, all three channels).
        asphalt_gray: u8,
        /// Peak deviation of the asphalt value noise (grey levels); 0 = flat.
        /// The noise has cells of 0.04 m and 0.3 m, repeats every 10.24 m in x
        /// and y (shifted by the seed) and is averaged down where a pixel's
        /// footprint is larger than a cell.
        noise_amplitude: u8,
        /// Lane markings.
        markings: Vec<Marking>,
        /// Shadows and bright patches.
        shadows: Vec<Shadow>,
        /// Worn paint.
        wear: Vec<Wear>,
    },
    /// A top-down image of the ground (RGB order).
    Texture {
        /// The texture, RGB order, pixel centres at integer coordinates.
        image: RgbImage,
        /// Texture pixels per metre (> 0).
        px_per_m: f64,
        /// Texture pixel `[column, row]` of the world origin.
        origin_px: [f64; 2],
        /// Row axis: `true` when image rows increase with world y
        /// (`row = origin_px[1] + y px_per_m`), `false` for the usual map
        /// picture with world y up (`row = origin_px[1] - y px_per_m`).
        /// Columns always increase with world x (`col = origin_px[0] + x px_per_m`).
        /// Outside the image the ground has the texture's mean colour.
        y_down: bool,
    },
}

impl std::fmt::Debug for Ground {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Ground::Procedural {
                asphalt_gray,
                noise_amplitude,
                markings,
                shadows,
                wear,
            } => f
                .debug_struct("Procedural")
                .field("asphalt_gray", asphalt_gray)
                .field("noise_amplitude", noise_amplitude)
                .field("markings", &markings.len())
                .field("shadows", &shadows.len())
                .field("wear", &wear.len())
                .finish(),
            Ground::Texture {
                image,
                px_per_m,
                origin_px,
                y_down,
            } => f
                .debug_struct("Texture")
                .field("size", &image.dimensions())
                .field("px_per_m", px_per_m)
                .field("origin_px", origin_px)
                .field("y_down", y_down)
                .finish(),
        }
    }
}

impl Ground {
    /// Checks every marking, shadow and wear region, or the texture (non-empty, scale
    /// finite > 0, origin finite).
    pub fn validate(&self) -> Result<(), LaneError> {
        match self {
            Ground::Procedural {
                markings,
                shadows,
                wear,
                ..
            } => {
                markings.iter().try_for_each(Marking::validate)?;
                shadows.iter().try_for_each(Shadow::validate)?;
                wear.iter().try_for_each(Wear::validate)
            }
            Ground::Texture {
                image,
                px_per_m,
                origin_px,
                ..
            } => {
                if image.width() == 0 || image.height() == 0 {
                    return Err(LaneError::BadImage("ground texture is empty".into()));
                }
                if !(px_per_m.is_finite() && *px_per_m > 0.0) {
                    return Err(LaneError::InvalidConfig(format!(
                        "Ground::Texture::px_per_m must be finite > 0, got {px_per_m}"
                    )));
                }
                if !(origin_px[0].is_finite() && origin_px[1].is_finite()) {
                    return Err(LaneError::InvalidConfig(
                        "Ground::Texture::origin_px must be finite".into(),
                    ));
                }
                Ok(())
            }
        }
    }
}

/// Pose of the monosim car at the start of their run: `[x, y, yaw]` =
/// (0, −46) m, 135° (world frame of [`monosim_texture`]).
pub const MONOSIM_START_POSE: [f64; 3] = [0.0, -46.0, 135.0 * std::f64::consts::PI / 180.0];

/// Loads the original authors' track texture (`data/monosim/track00.png`,
/// 8192 × 8192 px) with its documented mapping: 64 px/m, world origin at the
/// pixel corner (4096, 4096), `x = (col − 4096)/64`, `y = (row − 4096)/64`
/// with `col`, `row` measured from the image's top-left *corner*. In this
/// crate's convention (pixel centres at integer coordinates) that is
/// `origin_px = [4095.5, 4095.5]`: fitting the centre-line formula ± 0.5 m to
/// the drawn lines over the whole lap gives a residual shift of 0.002 px and
/// 0.005 px with this origin (−0.50 px in both axes with 4096), and a normal
/// residual of 3.7 mm RMS (1.0 cm max) from the drawing itself.
pub fn monosim_texture(path: impl AsRef<std::path::Path>) -> Result<Ground, LaneError> {
    let path = path.as_ref();
    let img = image::open(path)
        .map_err(|e| LaneError::Io(format!("{}: {e}", path.display())))?
        .to_rgb8();
    Ok(Ground::Texture {
        image: img,
        px_per_m: 64.0,
        origin_px: [4095.5, 4095.5],
        y_down: true,
    })
}

/// The monosim centre line, `x = r cos t`, `y = −r sin t`,
/// `r(t) = 50 + 10 sin 2t + 4 sin 3t + 6 cos 5t` (metres), sampled at
/// `samples` equally spaced `t` in [0, 2π) in the driving direction
/// (increasing `t`), starting at `t = π/2`, the start pose; the polyline is
/// closed (the first point is repeated at the end). `samples` is raised to 8.
pub fn monosim_centerline(samples: usize) -> Vec<[f64; 2]> {
    let n = samples.max(8);
    (0..=n)
        .map(|i| {
            let t = std::f64::consts::FRAC_PI_2 + std::f64::consts::TAU * i as f64 / n as f64;
            let r = 50.0 + 10.0 * (2.0 * t).sin() + 4.0 * (3.0 * t).sin() + 6.0 * (5.0 * t).cos();
            [r * t.cos(), -r * t.sin()]
        })
        .collect()
}

/// Configuration of a [`SynthCamera`].
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    /// Camera model (image size, intrinsics in px, distortion).
    pub camera: CameraModel,
    /// Camera mounting in the vehicle frame.
    pub mount: CameraMount,
    /// Sky colour, RGB order (written in [`SynthConfig::order`]).
    pub sky: [u8; 3],
    /// Global brightness multiplier (exposure), finite in [0, 10]; 1 = as is.
    pub brightness: f64,
    /// Standard deviation of the per-pixel, per-channel sensor noise (grey
    /// levels, finite in [0, 100]); new noise every frame (Irwin–Hall(4)
    /// approximation of a Gaussian, bounded at ±3.46 σ).
    pub sensor_noise_std: f64,
    /// Seed of the asphalt texture and the sensor noise.
    pub seed: u64,
    /// Channel order of the rendered image.
    pub order: ChannelOrder,
}

impl Default for SynthConfig {
    /// [`SynthConfig::f1tenth_default`].
    fn default() -> Self {
        Self::f1tenth_default()
    }
}

fn pinhole_model(width: u32, height: u32, f: f64) -> CameraModel {
    CameraModel {
        intrinsics: CameraIntrinsics {
            fx: f,
            fy: f,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
            skew: 0.0,
            width,
            height,
        },
        distortion: Distortion::default(),
    }
}

impl SynthConfig {
    /// A 1:10 car (F1TENTH class): 640 × 480 pinhole camera, fx = fy = 380 px,
    /// cx = 320, cy = 240, no distortion, mounted 0.15 m above the ground,
    /// 0.10 m ahead of the rear axle, centred, pitched 20° down. The horizon is
    /// at row 240 − 380 tan 20° ≈ 101.7; the bottom row sees the ground
    /// 0.12 m ahead of the camera; a 0.8 m lane fills the image width at about
    /// 0.5 m ahead and 3 m ahead is at row ≈ 123. Sky RGB (150, 190, 235),
    /// brightness 1, no sensor noise, seed 0, BGR.
    pub fn f1tenth_default() -> Self {
        Self {
            camera: pinhole_model(640, 480, 380.0),
            mount: CameraMount {
                x: 0.10,
                y: 0.0,
                height: 0.15,
                roll: 0.0,
                pitch: 20f64.to_radians(),
                yaw: 0.0,
            },
            sky: [150, 190, 235],
            brightness: 1.0,
            sensor_noise_std: 0.0,
            seed: 0,
            order: ChannelOrder::Bgr,
        }
    }

    /// A full-size car's camera: 640 × 480 pinhole (fx = fy = 500, cx = 320,
    /// cy = 240, no distortion), 1.3 m above the ground, 1.5 m ahead of the
    /// rear axle, pitched 8° down; otherwise as [`SynthConfig::f1tenth_default`].
    pub fn full_size_default() -> Self {
        Self {
            camera: pinhole_model(640, 480, 500.0),
            mount: CameraMount {
                x: 1.5,
                y: 0.0,
                height: 1.3,
                roll: 0.0,
                pitch: 8f64.to_radians(),
                yaw: 0.0,
            },
            ..Self::f1tenth_default()
        }
    }

    /// The original authors' simulated camera (monosim): 640 × 480,
    /// fx = fy = 400, cx = 320, cy = 240, no distortion, mounted 0.83 m above
    /// the ground, 2.0 m ahead of the rear axle, pitched 30° down (horizon at
    /// row 240 − 400 tan 30° ≈ 9.1). Sky RGB (150, 190, 235), no noise, BGR.
    pub fn monosim() -> Self {
        Self {
            camera: pinhole_model(640, 480, 400.0),
            mount: CameraMount {
                x: 2.0,
                y: 0.0,
                height: 0.83,
                roll: 0.0,
                pitch: 30f64.to_radians(),
                yaw: 0.0,
            },
            ..Self::f1tenth_default()
        }
    }

    /// Checks the camera and mount, a camera above the ground (height finite,
    /// positive), at most 2^26 pixels, brightness in [0, 10] and sensor noise in
    /// [0, 100].
    pub fn validate(&self) -> Result<(), LaneError> {
        self.camera.validate()?;
        self.mount.validate()?;
        let m = &self.mount;
        if !(m.height.is_finite() && m.height > 0.0) {
            return Err(LaneError::InvalidConfig(format!(
                "SynthConfig::mount.height must be finite > 0 m, got {}",
                m.height
            )));
        }
        if ![m.x, m.y, m.roll, m.pitch, m.yaw]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(LaneError::InvalidConfig(
                "SynthConfig::mount must be finite".into(),
            ));
        }
        let (w, h) = (
            self.camera.intrinsics.width as u64,
            self.camera.intrinsics.height as u64,
        );
        if w == 0 || h == 0 || w * h > 1 << 26 {
            return Err(LaneError::InvalidConfig(format!(
                "SynthConfig::camera size {w}x{h} must be non-empty and at most 2^26 pixels"
            )));
        }
        if !(self.brightness.is_finite() && (0.0..=10.0).contains(&self.brightness)) {
            return Err(LaneError::InvalidConfig(format!(
                "SynthConfig::brightness must be in [0, 10], got {}",
                self.brightness
            )));
        }
        if !(self.sensor_noise_std.is_finite() && (0.0..=100.0).contains(&self.sensor_noise_std)) {
            return Err(LaneError::InvalidConfig(format!(
                "SynthConfig::sensor_noise_std must be in [0, 100], got {}",
                self.sensor_noise_std
            )));
        }
        Ok(())
    }
}
