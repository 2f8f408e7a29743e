//! Synthetic camera: renders what a camera on a car sees of a flat road.
//!
//! It is the ground truth of the lane-detection tests and the camera of the
//! closed-loop testbed, so it uses exactly the crate's camera model
//! ([`CameraModel`], distortion included) and mounting ([`CameraMount`]), and
//! it is built for speed:
//!
//! - [`SynthCamera::new`] precomputes, once per camera, a **ray-to-ground
//!   table**: for every pixel the point where its ray (through the pixel
//!   centre, recovered with [`CameraModel::unproject`], so with distortion)
//!   meets the ground `z = 0` in the **vehicle frame** (ISO: x forward, y
//!   left, metres, origin = rear axle centre on the ground), the pixel's
//!   ground footprint (the Jacobian of the ground point with respect to the
//!   pixel coordinates, from the pixel's four corners) or "sky" when the ray
//!   does not go down;
//! - per frame, [`SynthCamera::render_into`] only transforms each table entry
//!   by the vehicle pose `[x, y, yaw]` in the world (metres, radians, yaw
//!   counter-clockwise from the world x axis) and shades it; it allocates
//!   nothing.
//!
//! Cost (`benches/benches/synth.rs`, 640 × 480, one thread, measured on a
//! shared 2-core machine under load, so upper bounds): about 10 ms per frame
//! for a flat curved F1TENTH road, 20 ms with the asphalt noise texture,
//! 23 ms adding sensor noise, 26 ms with a dashed centre line and a shadow,
//! 10–16 ms for the monosim texture; building the table takes about 30 ms.
//! With the `rayon` feature rows are rendered in parallel.
//!
//! Worlds ([`Ground`]):
//! - [`Ground::Procedural`]: asphalt of a base grey with a two-octave value
//!   noise texture, lane markings as world polylines with a width ([`Marking`]:
//!   solid or dashed, white or yellow), optional shadows / bright patches
//!   ([`Shadow`]). Marking edges are **anti-aliased** by coverage: the pixel's
//!   ground footprint, projected on the marking's normal and tangent, is
//!   intersected with the marking as a box filter, so a marking that moves by a
//!   tenth of a pixel changes the intensities measurably and the coverage
//!   centroid of a line lies where the projection says. Markings are found per
//!   pixel through a uniform grid over the marking segments built once per
//!   world (no search over all segments).
//! - [`Ground::Texture`]: a top-down image of the ground with its scale and
//!   origin (for example the original authors' simulated track,
//!   [`monosim_texture`]), sampled bilinearly from a mip-map level chosen per
//!   pixel from its footprint.
//!
//! Above the horizon the image shows the sky colour. Output channel order is
//! [`SynthConfig::order`] (BGR by default, as OpenCV). Everything random
//! (asphalt noise, sensor noise) is a hash of [`SynthConfig::seed`], so a
//! given seed, pose sequence and configuration always give the same bytes.
//!
//! World-building helpers: [`Road`] (a centre polyline with its two lines
//! offset by ± half the lane width and an optional centre line, plus the
//! ground-truth lane errors of a pose, [`Road::lane_truth`]),
//! [`straight_road`], [`curved_road`], [`lane_world`],
//! [`lane_markings_for_path`], [`offset_polyline`], and the monosim track
//! ([`monosim_texture`], [`monosim_centerline`], [`MONOSIM_START_POSE`]).
//!
//! ```
//! use lanekit::synth::{straight_road, RoadStyle, SynthCamera, SynthConfig};
//! let road = straight_road(-2.0, 30.0, &RoadStyle::f1tenth()).unwrap();
//! let mut cam = SynthCamera::new(SynthConfig::f1tenth_default(), road.ground().unwrap()).unwrap();
//! let img = cam.render([0.0, 0.0, 0.0]).unwrap();
//! assert_eq!(img.dimensions(), (640, 480));
//! ```

use crate::camera::{CameraIntrinsics, CameraModel, Distortion};
use crate::geometry::CameraMount;
use crate::{ChannelOrder, LaneError};
use image::RgbImage;
use nalgebra::Vector3;

/// Ground points farther than this (horizontal distance from the camera,
/// metres) are shaded as featureless average ground ("far ground").
pub const MAX_RANGE_M: f64 = 1000.0;

/// Largest footprint extent (metres) used by the marking anti-aliasing (0.2 m:
/// reached across a line only near the horizon, along a line beyond ~3.4 m for
/// the F1TENTH camera and ~8 m for monosim); pixels
/// whose ground footprint is wider (near the horizon) are treated as if it were
/// this wide. It also bounds how far from a marking the spatial grid looks.
const FOOTPRINT_CAP_M: f64 = 0.2;
/// Smallest footprint extent (metres), to avoid dividing by zero.
const FOOTPRINT_MIN_M: f64 = 1e-6;
/// Cell sizes (metres) of the two octaves of the asphalt value noise and their weights.
const NOISE_CELLS_M: [f64; 2] = [0.04, 0.3];
const NOISE_WEIGHTS: [f32; 2] = [0.6, 0.4];
/// Largest accepted world coordinate (metres).
const MAX_COORD_M: f64 = 1e6;

/// Colour of a lane marking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum MarkingColor {
    /// White paint, RGB (235, 235, 235).
    #[default]
    White,
    /// Yellow paint, RGB (230, 190, 40).
    Yellow,
}

impl MarkingColor {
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

/// What the ground looks like.
#[derive(Clone, PartialEq)]
pub enum Ground {
    /// Procedural asphalt with markings and shadows.
    Procedural {
        /// Mean asphalt grey level (0..255, all three channels).
        asphalt_gray: u8,
        /// Peak deviation of the asphalt value noise (grey levels); 0 = flat.
        /// The noise has cells of 0.04 m and 0.3 m and is averaged down where
        /// a pixel's footprint is larger than a cell.
        noise_amplitude: u8,
        /// Lane markings.
        markings: Vec<Marking>,
        /// Shadows and bright patches.
        shadows: Vec<Shadow>,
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
            } => f
                .debug_struct("Procedural")
                .field("asphalt_gray", asphalt_gray)
                .field("noise_amplitude", noise_amplitude)
                .field("markings", &markings.len())
                .field("shadows", &shadows.len())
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
    /// Checks every marking and shadow, or the texture (non-empty, scale
    /// finite > 0, origin finite).
    pub fn validate(&self) -> Result<(), LaneError> {
        match self {
            Ground::Procedural {
                markings, shadows, ..
            } => {
                markings.iter().try_for_each(Marking::validate)?;
                shadows.iter().try_for_each(Shadow::validate)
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

// ---------------------------------------------------------------------------
// Ray-to-ground table.

const KIND_GROUND: u8 = 0;
const KIND_FAR: u8 = 1;
const KIND_SKY: u8 = 2;
const KIND_VOID: u8 = 3;

/// One pixel of the precomputed table (vehicle frame).
#[derive(Clone, Copy, Debug)]
struct Ray {
    /// Ground point of the pixel centre (m).
    g: [f32; 2],
    /// d(ground)/du (x, y) then d(ground)/dv (x, y), metres per pixel.
    j: [f32; 4],
    /// sqrt(|det J|): the side of a square with the footprint's area (m).
    fp: f32,
    /// KIND_*.
    kind: u8,
    /// Mip level for texture grounds.
    lod: u8,
}

enum Hit {
    Ground([f64; 2], f64),
    Sky,
    Void,
}

fn build_table(cam: &CameraModel, mount: &CameraMount) -> Vec<Ray> {
    let (r, t) = mount.camera_to_vehicle();
    let hit = |u: f64, v: f64| -> Hit {
        let Ok(ray) = cam.unproject([u, v]) else {
            return Hit::Void;
        };
        let d = r * Vector3::new(ray[0], ray[1], ray[2]);
        if !(d.x.is_finite() && d.y.is_finite() && d.z.is_finite()) {
            return Hit::Void;
        }
        if d.z >= -1e-12 {
            return Hit::Sky;
        }
        let lam = -t.z / d.z;
        let gx = t.x + lam * d.x;
        let gy = t.y + lam * d.y;
        Hit::Ground([gx, gy], lam * (d.x * d.x + d.y * d.y).sqrt())
    };
    let w = cam.intrinsics.width as usize;
    let h = cam.intrinsics.height as usize;
    // Pixel corners (u - 0.5, v - 0.5), (w + 1) x (h + 1).
    let mut corners: Vec<Option<[f64; 2]>> = Vec::with_capacity((w + 1) * (h + 1));
    for cv in 0..=h {
        for cu in 0..=w {
            corners.push(match hit(cu as f64 - 0.5, cv as f64 - 0.5) {
                Hit::Ground(g, range) if range <= MAX_RANGE_M * 4.0 => Some(g),
                _ => None,
            });
        }
    }
    let big = FOOTPRINT_CAP_M * 4.0;
    let mut table = Vec::with_capacity(w * h);
    for v in 0..h {
        for u in 0..w {
            let (g, kind) = match hit(u as f64, v as f64) {
                Hit::Ground(g, range) if range <= MAX_RANGE_M => (g, KIND_GROUND),
                Hit::Ground(g, _) => (g, KIND_FAR),
                Hit::Sky => ([0.0, 0.0], KIND_SKY),
                Hit::Void => ([0.0, 0.0], KIND_VOID),
            };
            let c00 = corners[v * (w + 1) + u];
            let c10 = corners[v * (w + 1) + u + 1];
            let c01 = corners[(v + 1) * (w + 1) + u];
            let c11 = corners[(v + 1) * (w + 1) + u + 1];
            let (j, fp) = match (c00, c10, c01, c11) {
                (Some(a), Some(b), Some(c), Some(d)) if kind == KIND_GROUND => {
                    let ju = [
                        (b[0] + d[0] - a[0] - c[0]) / 2.0,
                        (b[1] + d[1] - a[1] - c[1]) / 2.0,
                    ];
                    let jv = [
                        (c[0] + d[0] - a[0] - b[0]) / 2.0,
                        (c[1] + d[1] - a[1] - b[1]) / 2.0,
                    ];
                    let det = (ju[0] * jv[1] - ju[1] * jv[0]).abs().sqrt();
                    ([ju[0], ju[1], jv[0], jv[1]], det)
                }
                _ => ([big, 0.0, 0.0, big], big),
            };
            table.push(Ray {
                g: [g[0] as f32, g[1] as f32],
                j: [j[0] as f32, j[1] as f32, j[2] as f32, j[3] as f32],
                fp: fp as f32,
                kind,
                lod: 0,
            });
        }
    }
    table
}

// ---------------------------------------------------------------------------
// Procedural world: marking segments and their grid.

#[derive(Clone, Copy, Debug)]
struct Seg {
    a: [f64; 2],
    dir: [f64; 2],
    len: f64,
    /// Arc length of `a` along its polyline.
    s0: f64,
    /// Total length of the polyline.
    total: f64,
    half_w: f64,
    /// (on, period) of the dashes, or None for solid.
    dash: Option<(f64, f64)>,
    /// Index into the colour table.
    color: u8,
    /// Curvature the segment bends with (1/m, left +; 0 for straight).
    kappa: f64,
}

impl Seg {
    #[inline]
    fn bend(&self, a: f64) -> f64 {
        bend(self.kappa, self.len, a)
    }
}

/// Left offset (m) from its chord, at along-coordinate `a`, of a segment of
/// length `len` bent with curvature `kappa`: the parabola `−κ a (L − a) / 2`
/// on the chord, continued along its end tangents beyond the ends.
#[inline]
fn bend(kappa: f64, len: f64, a: f64) -> f64 {
    if kappa == 0.0 {
        0.0
    } else if a < 0.0 {
        -0.5 * kappa * len * a
    } else if a > len {
        0.5 * kappa * len * (a - len)
    } else {
        -0.5 * kappa * a * (len - a)
    }
}

/// Heading (rad) of the bent segment's tangent relative to its chord at `a`.
#[inline]
fn bend_slope(kappa: f64, len: f64, a: f64) -> f64 {
    let a = a.clamp(0.0, len);
    (-0.5 * kappa * (len - 2.0 * a)).atan()
}

/// Turn angle (rad) under which a polyline vertex is treated as a sample of a
/// smooth curve (its segments bend with the local curvature) rather than a corner.
pub const SMOOTH_TURN_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// Curvature at each vertex of a polyline without repeated points: the circle
/// through the vertex and its neighbours where the turn there is under
/// [`SMOOTH_TURN_RAD`], else 0 (a corner); end vertices copy their neighbour.
fn vertex_curvatures(p: &[[f64; 2]]) -> Vec<f64> {
    let n = p.len();
    let mut k = vec![0.0; n];
    for i in 1..n.saturating_sub(1) {
        let (a, b, c) = (p[i - 1], p[i], p[i + 1]);
        let d0 = [b[0] - a[0], b[1] - a[1]];
        let d1 = [c[0] - b[0], c[1] - b[1]];
        let cross = d0[0] * d1[1] - d0[1] * d1[0];
        let dot = d0[0] * d1[0] + d0[1] * d1[1];
        let turn = cross.atan2(dot);
        let denom = dist(a, b) * dist(b, c) * dist(a, c);
        if turn.abs() < SMOOTH_TURN_RAD && denom > 0.0 {
            k[i] = 2.0 * cross / denom;
        }
    }
    if n >= 3 {
        k[0] = k[1];
        k[n - 1] = k[n - 2];
    }
    k
}

struct Grid {
    x0: f64,
    y0: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    fn empty() -> Self {
        Self {
            x0: 0.0,
            y0: 0.0,
            inv_cell: 1.0,
            nx: 0,
            ny: 0,
            start: vec![0],
            items: Vec::new(),
        }
    }

    fn build(segs: &[Seg]) -> Self {
        if segs.is_empty() {
            return Self::empty();
        }
        let reach = |s: &Seg| s.half_w + FOOTPRINT_CAP_M + sagitta(s);
        let bbox = |s: &Seg| {
            let b = [s.a[0] + s.dir[0] * s.len, s.a[1] + s.dir[1] * s.len];
            let e = reach(s) + s.half_w + FOOTPRINT_CAP_M; // along-extension + lateral reach
            [
                s.a[0].min(b[0]) - e,
                s.a[1].min(b[1]) - e,
                s.a[0].max(b[0]) + e,
                s.a[1].max(b[1]) + e,
            ]
        };
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for s in segs {
            let b = bbox(s);
            lo = [lo[0].min(b[0]), lo[1].min(b[1])];
            hi = [hi[0].max(b[2]), hi[1].max(b[3])];
        }
        let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        let cell = 0.25f64.max((area / 4.0e6).sqrt());
        let nx = (((hi[0] - lo[0]) / cell).ceil() as usize).max(1);
        let ny = (((hi[1] - lo[1]) / cell).ceil() as usize).max(1);
        let inv = 1.0 / cell;
        let cell_range = |b: [f64; 4]| {
            let cx0 = (((b[0] - lo[0]) * inv).floor().max(0.0) as usize).min(nx - 1);
            let cy0 = (((b[1] - lo[1]) * inv).floor().max(0.0) as usize).min(ny - 1);
            let cx1 = (((b[2] - lo[0]) * inv).floor().max(0.0) as usize).min(nx - 1);
            let cy1 = (((b[3] - lo[1]) * inv).floor().max(0.0) as usize).min(ny - 1);
            (cx0, cy0, cx1, cy1)
        };
        // Counting pass, then fill (CSR layout).
        let mut count = vec![0u32; nx * ny + 1];
        for s in segs {
            let (cx0, cy0, cx1, cy1) = cell_range(bbox(s));
            for cy in cy0..=cy1 {
                for cx in cx0..=cx1 {
                    if seg_near_cell(s, lo, cell, cx, cy) {
                        count[cy * nx + cx + 1] += 1;
                    }
                }
            }
        }
        for i in 1..count.len() {
            count[i] += count[i - 1];
        }
        let start = count.clone();
        let mut fill = count;
        let mut items = vec![0u32; start[nx * ny] as usize];
        for (si, s) in segs.iter().enumerate() {
            let (cx0, cy0, cx1, cy1) = cell_range(bbox(s));
            for cy in cy0..=cy1 {
                for cx in cx0..=cx1 {
                    if seg_near_cell(s, lo, cell, cx, cy) {
                        let k = cy * nx + cx;
                        items[fill[k] as usize] = si as u32;
                        fill[k] += 1;
                    }
                }
            }
        }
        Self {
            x0: lo[0],
            y0: lo[1],
            inv_cell: inv,
            nx,
            ny,
            start,
            items,
        }
    }

    #[inline]
    fn cell_items(&self, x: f64, y: f64) -> &[u32] {
        let fx = (x - self.x0) * self.inv_cell;
        let fy = (y - self.y0) * self.inv_cell;
        if !(fx >= 0.0 && fy >= 0.0) {
            return &[];
        }
        let (cx, cy) = (fx as usize, fy as usize);
        if cx >= self.nx || cy >= self.ny {
            return &[];
        }
        let k = cy * self.nx + cx;
        &self.items[self.start[k] as usize..self.start[k + 1] as usize]
    }
}

/// Largest bend of a segment off its chord, plus its end-tangent drift over
/// the along-extension (m).
fn sagitta(s: &Seg) -> f64 {
    s.kappa.abs() * s.len * (s.len / 8.0 + 0.5 * (s.half_w + FOOTPRINT_CAP_M))
}

/// Conservative test: can a point of the cell be within the segment's reach?
fn seg_near_cell(s: &Seg, lo: [f64; 2], cell: f64, cx: usize, cy: usize) -> bool {
    let centre = [
        lo[0] + (cx as f64 + 0.5) * cell,
        lo[1] + (cy as f64 + 0.5) * cell,
    ];
    let half_diag = cell * std::f64::consts::FRAC_1_SQRT_2;
    let reach = s.half_w + FOOTPRINT_CAP_M + sagitta(s) * 2.0;
    let ext = s.half_w + FOOTPRINT_CAP_M; // along-extension beyond the segment ends
    let d = [centre[0] - s.a[0], centre[1] - s.a[1]];
    let a = d[0] * s.dir[0] + d[1] * s.dir[1];
    let lat = (s.dir[0] * d[1] - s.dir[1] * d[0]).abs();
    let along_out = if a < -ext {
        -ext - a
    } else if a > s.len + ext {
        a - s.len - ext
    } else {
        0.0
    };
    let lat_out = (lat - reach).max(0.0);
    (along_out * along_out + lat_out * lat_out).sqrt() <= half_diag + 1e-9
}

struct ShadowPoly {
    pts: Vec<[f64; 2]>,
    bbox: [f64; 4],
    factor: f32,
}

impl ShadowPoly {
    #[inline]
    fn contains(&self, x: f64, y: f64) -> bool {
        if x < self.bbox[0] || x > self.bbox[2] || y < self.bbox[1] || y > self.bbox[3] {
            return false;
        }
        let n = self.pts.len();
        let mut inside = false;
        let mut j = n - 1;
        for i in 0..n {
            let (pi, pj) = (self.pts[i], self.pts[j]);
            if (pi[1] > y) != (pj[1] > y) {
                let xc = pi[0] + (y - pi[1]) / (pj[1] - pi[1]) * (pj[0] - pi[0]);
                if x < xc {
                    inside = !inside;
                }
            }
            j = i;
        }
        inside
    }
}

struct ProcWorld {
    asphalt: f32,
    noise_amp: f32,
    segs: Vec<Seg>,
    grid: Grid,
    colors: Vec<[f32; 3]>,
    shadows: Vec<ShadowPoly>,
    lattice: Vec<f32>,
}

impl ProcWorld {
    fn new(
        asphalt_gray: u8,
        noise_amplitude: u8,
        markings: &[Marking],
        shadows: &[Shadow],
        seed: u64,
    ) -> Self {
        let mut colors: Vec<[f32; 3]> = Vec::new();
        let mut segs = Vec::new();
        for m in markings {
            let rgb = m.color.rgb().map(f32::from);
            let ci = match colors.iter().position(|c| *c == rgb) {
                Some(i) => i,
                None => {
                    colors.push(rgb);
                    colors.len() - 1
                }
            };
            let total: f64 = m.polyline.windows(2).map(|w| dist(w[0], w[1])).sum();
            let dash = m.dashed.and_then(|(on, off)| {
                if off > 0.0 {
                    Some((on, on + off))
                } else {
                    None
                }
            });
            let mut pts: Vec<[f64; 2]> = Vec::with_capacity(m.polyline.len());
            for &q in &m.polyline {
                if pts.last().is_none_or(|l| dist(*l, q) > 1e-12) {
                    pts.push(q);
                }
            }
            let kv = vertex_curvatures(&pts);
            let mut s0 = 0.0;
            for (i, w) in pts.windows(2).enumerate() {
                let len = dist(w[0], w[1]);
                segs.push(Seg {
                    kappa: 0.5 * (kv[i] + kv[i + 1]),
                    a: w[0],
                    dir: [(w[1][0] - w[0][0]) / len, (w[1][1] - w[0][1]) / len],
                    len,
                    s0,
                    total,
                    half_w: m.width / 2.0,
                    dash,
                    color: ci as u8,
                });
                s0 += len;
            }
        }
        let grid = Grid::build(&segs);
        let shadows = shadows
            .iter()
            .map(|s| {
                let mut bbox = [
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                ];
                for p in &s.polygon {
                    bbox = [
                        bbox[0].min(p[0]),
                        bbox[1].min(p[1]),
                        bbox[2].max(p[0]),
                        bbox[3].max(p[1]),
                    ];
                }
                ShadowPoly {
                    pts: s.polygon.clone(),
                    bbox,
                    factor: s.factor as f32,
                }
            })
            .collect();
        Self {
            asphalt: f32::from(asphalt_gray),
            noise_amp: f32::from(noise_amplitude),
            segs,
            grid,
            colors,
            shadows,
            lattice: build_lattice(seed),
        }
    }

    /// Marking coverage (0..1) of the pixel footprint at world point p with
    /// world Jacobian columns ju, jv, and the colour index of the best marking.
    #[inline]
    fn coverage(&self, p: [f64; 2], ju: [f64; 2], jv: [f64; 2]) -> (f64, usize) {
        let mut best = 0.0;
        let mut best_c = 0usize;
        for &si in self.grid.cell_items(p[0], p[1]) {
            let s = &self.segs[si as usize];
            let d = [p[0] - s.a[0], p[1] - s.a[1]];
            let a = d[0] * s.dir[0] + d[1] * s.dir[1];
            let lat = s.dir[0] * d[1] - s.dir[1] * d[0] - s.bend(a);
            let hw = s.half_w;
            if lat.abs() >= hw + FOOTPRINT_CAP_M * 0.5 {
                continue;
            }
            let n = [-s.dir[1], s.dir[0]];
            // The pixel footprint projected on the normal: the sum of two
            // uniform widths (a trapezoid), exact for an affine footprint.
            let na = (n[0] * ju[0] + n[1] * ju[1]).abs();
            let nb = (n[0] * jv[0] + n[1] * jv[1]).abs();
            let en = (na + nb).clamp(FOOTPRINT_MIN_M, FOOTPRINT_CAP_M);
            if lat.abs() >= hw + en * 0.5 {
                continue;
            }
            let et = ((s.dir[0] * ju[0] + s.dir[1] * ju[1]).abs()
                + (s.dir[0] * jv[0] + s.dir[1] * jv[1]).abs())
            .clamp(FOOTPRINT_MIN_M, FOOTPRINT_CAP_M);
            let ext = hw + et * 0.5;
            if a < -ext || a > s.len + ext {
                continue;
            }
            let scale = en / (na + nb).max(FOOTPRINT_MIN_M);
            let (wa, wb) = (na * scale, nb * scale);
            let lat_cov = trapezoid_cdf(hw - lat, wa, wb) - trapezoid_cdf(-hw - lat, wa, wb);
            let sc = s.s0 + a;
            let along = dash_overlap(sc - et * 0.5, sc + et * 0.5, s.total, s.dash) / et;
            let c = lat_cov * along;
            if c > best {
                best = c;
                best_c = s.color as usize;
            }
        }
        (best.min(1.0), best_c)
    }
}

/// CDF at `x` of the sum of two centred uniform variables of widths `a` and
/// `b` (a trapezoid density; a box when one width is zero).
#[inline]
fn trapezoid_cdf(x: f64, a: f64, b: f64) -> f64 {
    let (a, b) = if a >= b { (a, b) } else { (b, a) };
    if a <= 0.0 {
        return if x >= 0.0 { 1.0 } else { 0.0 };
    }
    let ax = -x.abs();
    let lo = if ax <= -(a + b) * 0.5 {
        0.0
    } else if ax < -(a - b) * 0.5 {
        let t = ax + (a + b) * 0.5;
        t * t / (2.0 * a * b)
    } else {
        0.5 + ax / a
    };
    if x < 0.0 {
        lo
    } else {
        1.0 - lo
    }
}

/// Measure of the painted part of [lo, hi] on a polyline of length `total`.
#[inline]
fn dash_overlap(lo: f64, hi: f64, total: f64, dash: Option<(f64, f64)>) -> f64 {
    let lo = lo.max(0.0);
    let hi = hi.min(total);
    if hi <= lo {
        return 0.0;
    }
    match dash {
        None => hi - lo,
        Some((on, period)) => {
            let f = |x: f64| {
                let k = (x / period).floor();
                k * on + (x - k * period).min(on)
            };
            (f(hi) - f(lo)).max(0.0)
        }
    }
}

// ---------------------------------------------------------------------------
// Texture world.

struct Mip {
    w: usize,
    h: usize,
    data: Vec<u8>,
}

impl Mip {
    fn half(&self) -> Mip {
        let w = self.w.div_ceil(2);
        let h = self.h.div_ceil(2);
        let mut data = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            let y0 = 2 * y;
            let y1 = (2 * y + 1).min(self.h - 1);
            for x in 0..w {
                let x0 = 2 * x;
                let x1 = (2 * x + 1).min(self.w - 1);
                for c in 0..3 {
                    let s = u32::from(self.data[(y0 * self.w + x0) * 3 + c])
                        + u32::from(self.data[(y0 * self.w + x1) * 3 + c])
                        + u32::from(self.data[(y1 * self.w + x0) * 3 + c])
                        + u32::from(self.data[(y1 * self.w + x1) * 3 + c]);
                    data.push(((s + 2) / 4) as u8);
                }
            }
        }
        Mip { w, h, data }
    }

    /// Bilinear sample at (col, row) in this level's pixel coordinates (centres
    /// at integers), clamped to the edge.
    #[inline]
    fn sample(&self, col: f64, row: f64) -> [f32; 3] {
        let c = col.clamp(0.0, (self.w - 1) as f64);
        let r = row.clamp(0.0, (self.h - 1) as f64);
        let c0 = c as usize;
        let r0 = r as usize;
        let c1 = (c0 + 1).min(self.w - 1);
        let r1 = (r0 + 1).min(self.h - 1);
        let tc = (c - c0 as f64) as f32;
        let tr = (r - r0 as f64) as f32;
        let i00 = (r0 * self.w + c0) * 3;
        let i10 = (r0 * self.w + c1) * 3;
        let i01 = (r1 * self.w + c0) * 3;
        let i11 = (r1 * self.w + c1) * 3;
        let mut out = [0.0f32; 3];
        for (k, o) in out.iter_mut().enumerate() {
            let a = f32::from(self.data[i00 + k]) * (1.0 - tc) + f32::from(self.data[i10 + k]) * tc;
            let b = f32::from(self.data[i01 + k]) * (1.0 - tc) + f32::from(self.data[i11 + k]) * tc;
            *o = a * (1.0 - tr) + b * tr;
        }
        out
    }
}

struct TexWorld {
    mips: Vec<Mip>,
    px_per_m: f64,
    origin: [f64; 2],
    y_sign: f64,
    mean: [f32; 3],
    size: [f64; 2],
}

impl TexWorld {
    fn new(image: RgbImage, px_per_m: f64, origin: [f64; 2], y_down: bool) -> Self {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let mut mips = vec![Mip {
            w,
            h,
            data: image.into_raw(),
        }];
        while let Some(last) = mips.last() {
            if last.w == 1 && last.h == 1 {
                break;
            }
            let next = last.half();
            mips.push(next);
        }
        let top = mips.last().map(|m| m.sample(0.0, 0.0)).unwrap_or([0.0; 3]);
        Self {
            mips,
            px_per_m,
            origin,
            y_sign: if y_down { 1.0 } else { -1.0 },
            mean: top,
            size: [w as f64, h as f64],
        }
    }

    fn lod(&self, footprint_m: f32) -> u8 {
        let texels = f64::from(footprint_m) * self.px_per_m;
        if texels.is_nan() || texels <= 1.0 {
            return 0;
        }
        (texels.log2().floor() as usize).min(self.mips.len() - 1) as u8
    }

    #[inline]
    fn shade(&self, p: [f64; 2], lod: u8) -> [f32; 3] {
        let col = self.origin[0] + p[0] * self.px_per_m;
        let row = self.origin[1] + self.y_sign * p[1] * self.px_per_m;
        if !(col >= -0.5 && row >= -0.5 && col <= self.size[0] - 0.5 && row <= self.size[1] - 0.5) {
            return self.mean;
        }
        let m = &self.mips[lod as usize];
        let scale = 0.5f64.powi(i32::from(lod));
        m.sample((col + 0.5) * scale - 0.5, (row + 0.5) * scale - 0.5)
    }
}

enum World {
    Procedural(ProcWorld),
    Texture(TexWorld),
}

// ---------------------------------------------------------------------------
// Hashing / noise.

#[inline]
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// `x.floor()` without a libm call (the baseline x86-64 target has no
/// rounding instruction); exact for |x| < 2^52.
#[inline]
fn fast_floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// Side of the periodic lattice of the asphalt value noise (cells).
const LATTICE_N: usize = 256;

/// The seed's lattice of values in [-1, 1] (LATTICE_N² entries).
fn build_lattice(seed: u64) -> Vec<f32> {
    (0..LATTICE_N * LATTICE_N)
        .map(|i| ((mix64(seed ^ mix64(i as u64)) >> 40) as f32) * (2.0 / 16_777_216.0) - 1.0)
        .collect()
}

/// Value noise in [-1, 1] with cells of 1/inv_cell metres (smoothstep
/// bilinear over the periodic lattice; `shift` decorrelates octaves).
#[inline]
fn value_noise(lat: &[f32], x: f64, y: f64, inv_cell: f64, shift: usize) -> f32 {
    let fx = x * inv_cell;
    let fy = y * inv_cell;
    let ix = fast_floor(fx);
    let iy = fast_floor(fy);
    let tx = (fx - ix) as f32;
    let ty = (fy - iy) as f32;
    let sx = tx * tx * (3.0 - 2.0 * tx);
    let sy = ty * ty * (3.0 - 2.0 * ty);
    let m = LATTICE_N - 1;
    let x0 = ((ix as i64) as usize).wrapping_add(shift) & m;
    let y0 = ((iy as i64) as usize).wrapping_add(shift.wrapping_mul(7)) & m;
    let x1 = (x0 + 1) & m;
    let y1 = (y0 + 1) & m;
    let a = lat[y0 * LATTICE_N + x0];
    let b = lat[y0 * LATTICE_N + x1];
    let c = lat[y1 * LATTICE_N + x0];
    let d = lat[y1 * LATTICE_N + x1];
    let top = a + (b - a) * sx;
    let bot = c + (d - c) * sx;
    top + (bot - top) * sy
}

// ---------------------------------------------------------------------------
// The camera.

/// A synthetic camera over a fixed world: the ray-to-ground table of its
/// camera, the world's spatial index and the frame counter of the sensor
/// noise. Build once ([`SynthCamera::new`]), render many poses
/// ([`SynthCamera::render_into`], no allocation).
pub struct SynthCamera {
    cfg: SynthConfig,
    table: Vec<Ray>,
    world: World,
    frame: u64,
    width: u32,
    height: u32,
}

impl std::fmt::Debug for SynthCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SynthCamera")
            .field("cfg", &self.cfg)
            .field("frame", &self.frame)
            .finish_non_exhaustive()
    }
}

/// Per-frame constants.
#[derive(Clone, Copy)]
struct FrameCtx {
    x: f64,
    y: f64,
    c: f64,
    s: f64,
    brightness: f32,
    noise_std: f32,
    seed: u64,
    frame: u64,
    sky: [f32; 3],
    bgr: bool,
}

impl SynthCamera {
    /// Validates the configuration and the world, precomputes the
    /// ray-to-ground table (one [`CameraModel::unproject`] per pixel centre and
    /// per pixel corner) and the world's index (marking grid or texture
    /// mip-maps). Pixels whose ray cannot be recovered (the distortion cannot
    /// be inverted there) render black.
    pub fn new(cfg: SynthConfig, ground: Ground) -> Result<Self, LaneError> {
        cfg.validate()?;
        ground.validate()?;
        let mut table = build_table(&cfg.camera, &cfg.mount);
        let world = match ground {
            Ground::Procedural {
                asphalt_gray,
                noise_amplitude,
                markings,
                shadows,
            } => World::Procedural(ProcWorld::new(
                asphalt_gray,
                noise_amplitude,
                &markings,
                &shadows,
                cfg.seed,
            )),
            Ground::Texture {
                image,
                px_per_m,
                origin_px,
                y_down,
            } => {
                let tw = TexWorld::new(image, px_per_m, origin_px, y_down);
                for r in table.iter_mut() {
                    r.lod = tw.lod(r.fp);
                }
                World::Texture(tw)
            }
        };
        Ok(Self {
            width: cfg.camera.intrinsics.width,
            height: cfg.camera.intrinsics.height,
            cfg,
            table,
            world,
            frame: 0,
        })
    }

    /// Image width (px).
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height (px).
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The configuration (brightness and sensor noise as last set).
    pub fn config(&self) -> &SynthConfig {
        &self.cfg
    }

    /// Number of frames rendered so far (it selects the sensor noise).
    pub fn frame_index(&self) -> u64 {
        self.frame
    }

    /// Sets the frame counter (to replay a noise sequence).
    pub fn set_frame_index(&mut self, frame: u64) {
        self.frame = frame;
    }

    /// Changes the global brightness (finite in [0, 10]) for the next frames.
    pub fn set_brightness(&mut self, brightness: f64) -> Result<(), LaneError> {
        if !(brightness.is_finite() && (0.0..=10.0).contains(&brightness)) {
            return Err(LaneError::InvalidConfig(format!(
                "brightness must be in [0, 10], got {brightness}"
            )));
        }
        self.cfg.brightness = brightness;
        Ok(())
    }

    /// Changes the sensor noise standard deviation (grey levels, finite in [0, 100]).
    pub fn set_sensor_noise_std(&mut self, std: f64) -> Result<(), LaneError> {
        if !(std.is_finite() && (0.0..=100.0).contains(&std)) {
            return Err(LaneError::InvalidConfig(format!(
                "sensor_noise_std must be in [0, 100], got {std}"
            )));
        }
        self.cfg.sensor_noise_std = std;
        Ok(())
    }

    /// Ground point `[x, y]` (vehicle frame, metres) seen by the centre of
    /// pixel (u, v) according to the precomputed table; `None` for sky, pixels
    /// beyond [`MAX_RANGE_M`], pixels without a ray, or outside the image.
    pub fn ground_point(&self, u: u32, v: u32) -> Option<[f64; 2]> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let r = &self.table[v as usize * self.width as usize + u as usize];
        (r.kind == KIND_GROUND).then(|| [f64::from(r.g[0]), f64::from(r.g[1])])
    }

    /// Renders the view from vehicle pose `[x, y, yaw]` (world metres, radians)
    /// into `out`, which must be `width × height`; channel order per
    /// [`SynthConfig::order`]. Advances the frame counter. No allocation.
    ///
    /// Errors: [`LaneError::BadImage`] when `out` has the wrong size,
    /// [`LaneError::Geometry`] for a non-finite pose or coordinates beyond ±1e6 m.
    pub fn render_into(&mut self, pose: [f64; 3], out: &mut RgbImage) -> Result<(), LaneError> {
        if out.dimensions() != (self.width, self.height) {
            return Err(LaneError::BadImage(format!(
                "render_into: output is {}x{}, the camera is {}x{}",
                out.width(),
                out.height(),
                self.width,
                self.height
            )));
        }
        if !(pose.iter().all(|v| v.is_finite())
            && pose[0].abs() <= MAX_COORD_M
            && pose[1].abs() <= MAX_COORD_M)
        {
            return Err(LaneError::Geometry(format!(
                "render_into: pose must be finite with |x|, |y| <= 1e6 m, got {pose:?}"
            )));
        }
        let ctx = FrameCtx {
            x: pose[0],
            y: pose[1],
            c: pose[2].cos(),
            s: pose[2].sin(),
            brightness: self.cfg.brightness as f32,
            noise_std: self.cfg.sensor_noise_std as f32,
            seed: self.cfg.seed,
            frame: self.frame,
            sky: self.cfg.sky.map(f32::from),
            bgr: self.cfg.order == ChannelOrder::Bgr,
        };
        let w = self.width as usize;
        let buf: &mut [u8] = out;
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            buf.par_chunks_mut(w * 3)
                .enumerate()
                .for_each(|(v, row)| self.render_row(&ctx, v, row));
        }
        #[cfg(not(feature = "rayon"))]
        for (v, row) in buf.chunks_mut(w * 3).enumerate() {
            self.render_row(&ctx, v, row);
        }
        self.frame = self.frame.wrapping_add(1);
        Ok(())
    }

    /// [`SynthCamera::render_into`] into a new image.
    pub fn render(&mut self, pose: [f64; 3]) -> Result<RgbImage, LaneError> {
        let mut out = RgbImage::new(self.width, self.height);
        self.render_into(pose, &mut out)?;
        Ok(out)
    }

    fn render_row(&self, ctx: &FrameCtx, v: usize, row: &mut [u8]) {
        let w = self.width as usize;
        let rays = &self.table[v * w..(v + 1) * w];
        let noise_seed = mix64(ctx.seed ^ 0x5EED_0F5E_4501_u64).wrapping_add(mix64(ctx.frame));
        for (u, (ray, px)) in rays.iter().zip(row.chunks_exact_mut(3)).enumerate() {
            let rgb = self.shade(ctx, ray);
            let mut val = [
                rgb[0] * ctx.brightness,
                rgb[1] * ctx.brightness,
                rgb[2] * ctx.brightness,
            ];
            if ctx.noise_std > 0.0 {
                let idx = (v * w + u) as u64;
                let h1 = mix64(noise_seed ^ idx.wrapping_mul(0xD6E8_FEB8_6659_FD93));
                let h2 = mix64(h1 ^ 0xA076_1D64_78BD_642F);
                let bits = [h1, h1 >> 32, h2];
                for (k, vk) in val.iter_mut().enumerate() {
                    let b = bits[k];
                    let sum =
                        (b & 0xFF) + ((b >> 8) & 0xFF) + ((b >> 16) & 0xFF) + ((b >> 24) & 0xFF);
                    // Irwin–Hall(4) of U{0..255}: mean 510, std 147.8.
                    *vk += (sum as f32 - 510.0) * (ctx.noise_std / 147.80)
                }
            }
            // Round half up after clamping (no libm call; NaN cannot occur).
            let q = val.map(|x| (x.clamp(0.0, 255.0) + 0.5) as u8);
            if ctx.bgr {
                px.copy_from_slice(&[q[2], q[1], q[0]]);
            } else {
                px.copy_from_slice(&q);
            }
        }
    }

    #[inline]
    fn shade(&self, ctx: &FrameCtx, ray: &Ray) -> [f32; 3] {
        match ray.kind {
            KIND_SKY => return ctx.sky,
            KIND_VOID => return [0.0; 3],
            _ => {}
        }
        let gx = f64::from(ray.g[0]);
        let gy = f64::from(ray.g[1]);
        let p = [
            ctx.x + ctx.c * gx - ctx.s * gy,
            ctx.y + ctx.s * gx + ctx.c * gy,
        ];
        match &self.world {
            World::Texture(t) => {
                if ray.kind == KIND_FAR {
                    t.mean
                } else {
                    t.shade(p, ray.lod)
                }
            }
            World::Procedural(pw) => {
                if ray.kind == KIND_FAR {
                    return [pw.asphalt; 3];
                }
                let mut base = pw.asphalt;
                if pw.noise_amp > 0.0 {
                    let mut n = 0.0f32;
                    for k in 0..2 {
                        let att = (NOISE_CELLS_M[k] as f32 / ray.fp.max(1e-6)).min(1.0);
                        if att > 0.02 {
                            n += NOISE_WEIGHTS[k]
                                * att
                                * value_noise(
                                    &pw.lattice,
                                    p[0],
                                    p[1],
                                    1.0 / NOISE_CELLS_M[k],
                                    k * 101,
                                );
                        }
                    }
                    base += pw.noise_amp * n;
                }
                let j = ray.j.map(f64::from);
                let ju = [ctx.c * j[0] - ctx.s * j[1], ctx.s * j[0] + ctx.c * j[1]];
                let jv = [ctx.c * j[2] - ctx.s * j[3], ctx.s * j[2] + ctx.c * j[3]];
                let (cov, ci) = pw.coverage(p, ju, jv);
                let mut rgb = [base; 3];
                if cov > 0.0 {
                    let c = cov as f32;
                    let col = pw.colors[ci];
                    for k in 0..3 {
                        rgb[k] = base * (1.0 - c) + col[k] * c;
                    }
                }
                for sh in &pw.shadows {
                    if sh.contains(p[0], p[1]) {
                        for v in rgb.iter_mut() {
                            *v *= sh.factor;
                        }
                    }
                }
                rgb
            }
        }
    }
}

// ---------------------------------------------------------------------------
// World-building helpers.

/// Style of one painted line of a [`Road`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LineStyle {
    /// Paint colour.
    pub color: MarkingColor,
    /// `None`: solid; `Some((on, off))`: dashes, metres.
    pub dashed: Option<(f64, f64)>,
}

/// How a [`Road`] is painted and surfaced.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoadStyle {
    /// Distance between the centres of the left and right lines (metres, > 0);
    /// each is offset by `lane_width / 2` from the centre polyline.
    pub lane_width: f64,
    /// Width of each painted line (metres, > 0, < lane_width).
    pub marking_width: f64,
    /// Left and right lines.
    pub edge: LineStyle,
    /// Optional line on the centre polyline itself.
    pub center: Option<LineStyle>,
    /// Asphalt grey level.
    pub asphalt_gray: u8,
    /// Asphalt noise amplitude (grey levels).
    pub noise_amplitude: u8,
}

impl Default for RoadStyle {
    /// [`RoadStyle::f1tenth`].
    fn default() -> Self {
        Self::f1tenth()
    }
}

impl RoadStyle {
    /// A 1:10 car lane: 0.8 m between line centres, 0.05 m solid white lines,
    /// no centre line, asphalt grey 80 with noise amplitude 12.
    pub fn f1tenth() -> Self {
        Self {
            lane_width: 0.8,
            marking_width: 0.05,
            edge: LineStyle {
                color: MarkingColor::White,
                dashed: None,
            },
            center: None,
            asphalt_gray: 80,
            noise_amplitude: 12,
        }
    }

    /// The monosim track's painting: lines ±0.5 m from the centre, 0.113 m
    /// wide, solid white, black flat ground.
    pub fn monosim() -> Self {
        Self {
            lane_width: 1.0,
            marking_width: 0.113,
            edge: LineStyle {
                color: MarkingColor::White,
                dashed: None,
            },
            center: None,
            asphalt_gray: 0,
            noise_amplitude: 0,
        }
    }

    /// Checks lane_width finite > 0, marking_width in (0, lane_width), dashes valid.
    pub fn validate(&self) -> Result<(), LaneError> {
        if !(self.lane_width.is_finite() && self.lane_width > 0.0 && self.lane_width <= 100.0) {
            return Err(LaneError::InvalidConfig(format!(
                "RoadStyle::lane_width must be in (0, 100] m, got {}",
                self.lane_width
            )));
        }
        if !(self.marking_width.is_finite()
            && self.marking_width > 0.0
            && self.marking_width < self.lane_width)
        {
            return Err(LaneError::InvalidConfig(format!(
                "RoadStyle::marking_width must be in (0, lane_width), got {}",
                self.marking_width
            )));
        }
        for ls in std::iter::once(&self.edge).chain(self.center.iter()) {
            Marking {
                polyline: vec![[0.0, 0.0], [1.0, 0.0]],
                width: 1.0,
                dashed: ls.dashed,
                color: ls.color,
            }
            .validate()?;
        }
        Ok(())
    }
}

/// Ground-truth lane errors of a pose relative to a [`Road`]'s centre line,
/// with the sign conventions of `search::LaneEstimate`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneTruth {
    /// Arc length of the closest centre point (metres from the first point).
    pub s: f64,
    /// Lateral offset of the vehicle origin from the centre line (metres,
    /// positive when the car is LEFT of the centre line).
    pub lateral_offset: f64,
    /// Car yaw minus lane heading, wrapped to (−π, π] (rad, positive = the car
    /// points left of the lane direction).
    pub heading_error: f64,
    /// Signed curvature of the centre line there (1/m, positive = turning left).
    pub curvature: f64,
}

/// A road: a centre polyline (world metres), its left and right line
/// polylines and its painting.
#[derive(Debug, Clone, PartialEq)]
pub struct Road {
    center: Vec<[f64; 2]>,
    curvature: Vec<f64>,
    left: Vec<[f64; 2]>,
    right: Vec<[f64; 2]>,
    style: RoadStyle,
}

impl Road {
    /// A road along a centre polyline (world metres, at least two distinct
    /// points); the lines are [`offset_polyline`]s at ± lane_width / 2 and the
    /// curvature is estimated from the vertices (circle through three points).
    pub fn from_path(path: &[[f64; 2]], style: &RoadStyle) -> Result<Self, LaneError> {
        style.validate()?;
        let center = clean_path(path)?;
        let left = offset_polyline(&center, style.lane_width / 2.0)?;
        let right = offset_polyline(&center, -style.lane_width / 2.0)?;
        let curvature = vertex_curvatures(&center);
        Ok(Self {
            center,
            curvature,
            left,
            right,
            style: *style,
        })
    }

    /// The centre polyline (world metres).
    pub fn center(&self) -> &[[f64; 2]] {
        &self.center
    }

    /// The left line's centre polyline (world metres).
    pub fn left_line(&self) -> &[[f64; 2]] {
        &self.left
    }

    /// The right line's centre polyline (world metres).
    pub fn right_line(&self) -> &[[f64; 2]] {
        &self.right
    }

    /// The painting style.
    pub fn style(&self) -> &RoadStyle {
        &self.style
    }

    /// The markings: left line, right line, then the centre line if styled.
    pub fn markings(&self) -> Vec<Marking> {
        let st = &self.style;
        let mut m = vec![
            Marking {
                polyline: self.left.clone(),
                width: st.marking_width,
                dashed: st.edge.dashed,
                color: st.edge.color,
            },
            Marking {
                polyline: self.right.clone(),
                width: st.marking_width,
                dashed: st.edge.dashed,
                color: st.edge.color,
            },
        ];
        if let Some(c) = st.center {
            m.push(Marking {
                polyline: self.center.clone(),
                width: st.marking_width,
                dashed: c.dashed,
                color: c.color,
            });
        }
        m
    }

    /// A procedural ground with this road's markings and asphalt, no shadows.
    pub fn ground(&self) -> Result<Ground, LaneError> {
        let g = Ground::Procedural {
            asphalt_gray: self.style.asphalt_gray,
            noise_amplitude: self.style.noise_amplitude,
            markings: self.markings(),
            shadows: Vec::new(),
        };
        g.validate()?;
        Ok(g)
    }

    /// Lane errors of the vehicle origin at `pose = [x, y, yaw]` (world metres,
    /// radians) against the closest point of the centre polyline; `None` for a
    /// non-finite pose.
    pub fn lane_truth(&self, pose: [f64; 3]) -> Option<LaneTruth> {
        if !pose.iter().all(|v| v.is_finite()) {
            return None;
        }
        let p = [pose[0], pose[1]];
        let mut best: Option<(f64, LaneTruth)> = None;
        let mut s0 = 0.0;
        for (i, w) in self.center.windows(2).enumerate() {
            let len = dist(w[0], w[1]);
            let dir = [(w[1][0] - w[0][0]) / len, (w[1][1] - w[0][1]) / len];
            let kappa = 0.5 * (self.curvature[i] + self.curvature[i + 1]);
            let d = [p[0] - w[0][0], p[1] - w[0][1]];
            let mut t = (d[0] * dir[0] + d[1] * dir[1]).clamp(0.0, len);
            // Closest point on the bent segment (the curve the renderer draws):
            // Newton steps on the foot of the perpendicular from p.
            let point = |t: f64| {
                let b = bend(kappa, len, t);
                [
                    w[0][0] + t * dir[0] - b * dir[1],
                    w[0][1] + t * dir[1] + b * dir[0],
                ]
            };
            for _ in 0..3 {
                let q = point(t);
                let slope = -0.5 * kappa * (len - 2.0 * t);
                let tan = [dir[0] - slope * dir[1], dir[1] + slope * dir[0]];
                let step =
                    ((p[0] - q[0]) * tan[0] + (p[1] - q[1]) * tan[1]) / (1.0 + slope * slope);
                t = (t + step).clamp(0.0, len);
            }
            let q = point(t);
            let e = dist(p, q);
            if best.as_ref().is_none_or(|(be, _)| e < *be) {
                let slope = -0.5 * kappa * (len - 2.0 * t);
                let tan = [dir[0] - slope * dir[1], dir[1] + slope * dir[0]];
                let e_vec = [p[0] - q[0], p[1] - q[1]];
                let lat = (tan[0] * e_vec[1] - tan[1] * e_vec[0]) / (1.0 + slope * slope).sqrt();
                let f = t / len;
                let k = self.curvature[i] * (1.0 - f) + self.curvature[i + 1] * f;
                let heading = dir[1].atan2(dir[0]) + bend_slope(kappa, len, t);
                best = Some((
                    e,
                    LaneTruth {
                        s: s0 + t,
                        lateral_offset: lat,
                        heading_error: wrap_angle(pose[2] - heading),
                        curvature: k,
                    },
                ));
            }
            s0 += len;
        }
        best.map(|(_, t)| t)
    }
}

/// A straight road along the world x axis, centre line `y = 0` from `x_from`
/// to `x_to` (metres, `x_from < x_to`).
pub fn straight_road(x_from: f64, x_to: f64, style: &RoadStyle) -> Result<Road, LaneError> {
    if !(x_from.is_finite()
        && x_to.is_finite()
        && x_from < x_to
        && x_to - x_from <= 2.0 * MAX_COORD_M)
    {
        return Err(LaneError::InvalidConfig(format!(
            "straight_road: need finite x_from < x_to, got {x_from}, {x_to}"
        )));
    }
    Road::from_path(&[[x_from, 0.0], [x_to, 0.0]], style)
}

/// A constant-curvature road: the centre line passes through the world
/// origin heading along +x at arc length 0 and turns with signed `radius`
/// (metres; positive = turning left, centre of the circle at (0, radius)),
/// from arc length `s_from` to `s_to` (metres, `s_from < s_to`; a full circle
/// is 2π|radius|). The lines are offset arcs (radius ∓ lane_width/2) sampled
/// every (|radius| − lane_width/2)/10 (at most 0.25 m) exactly on the arcs;
/// the renderer bends each segment with the curvature of its circle, so the
/// drawn lines are the arcs to within 0.1 mm. The curvature is exactly
/// `1/radius`.
pub fn curved_road(
    radius: f64,
    s_from: f64,
    s_to: f64,
    style: &RoadStyle,
) -> Result<Road, LaneError> {
    style.validate()?;
    if !(radius.is_finite()
        && radius.abs() > style.lane_width / 2.0 + style.marking_width
        && radius.abs() <= 1e5)
    {
        return Err(LaneError::InvalidConfig(format!(
            "curved_road: |radius| must exceed lane_width/2 + marking_width and be <= 1e5 m, got {radius}"
        )));
    }
    if !(s_from.is_finite() && s_to.is_finite() && s_from < s_to && s_to - s_from <= 1e5) {
        return Err(LaneError::InvalidConfig(format!(
            "curved_road: need finite s_from < s_to (span <= 1e5 m), got {s_from}, {s_to}"
        )));
    }
    // Segments bend with the exact curvature of their circle, so a coarse step
    // is exact to O(L^4 / R^3) (under 0.1 mm with L = R/10, L <= 0.25 m).
    let step = (0.1 * (radius.abs() - style.lane_width / 2.0)).clamp(0.005, 0.25);
    let n = (((s_to - s_from) / step).ceil() as usize).max(1);
    let hw = style.lane_width / 2.0;
    let mut center = Vec::with_capacity(n + 1);
    let mut left = Vec::with_capacity(n + 1);
    let mut right = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let s = s_from + (s_to - s_from) * i as f64 / n as f64;
        let th = s / radius;
        let c = [radius * th.sin(), radius * (1.0 - th.cos())];
        let nrm = [-th.sin(), th.cos()];
        center.push(c);
        left.push([c[0] + hw * nrm[0], c[1] + hw * nrm[1]]);
        right.push([c[0] - hw * nrm[0], c[1] - hw * nrm[1]]);
    }
    let curvature = vec![1.0 / radius; center.len()];
    Ok(Road {
        center,
        curvature,
        left,
        right,
        style: *style,
    })
}

/// Markings of a lane along a centre polyline (see [`Road::from_path`]).
pub fn lane_markings_for_path(
    path: &[[f64; 2]],
    style: &RoadStyle,
) -> Result<Vec<Marking>, LaneError> {
    Ok(Road::from_path(path, style)?.markings())
}

/// A procedural ground with a lane along a centre polyline (see [`Road::from_path`]).
pub fn lane_world(path: &[[f64; 2]], style: &RoadStyle) -> Result<Ground, LaneError> {
    Road::from_path(path, style)?.ground()
}

/// Offsets a polyline (world metres) by `offset` metres to its left
/// (negative = right): each vertex moves along the bisector of the adjacent
/// segment normals by `offset / cos(half turn angle)` (a miter join), so every
/// offset segment is parallel to its original at exactly `|offset|`.
/// Repeated points are dropped; errors for fewer than two distinct points,
/// non-finite input, or a turn sharper than 150° at a vertex.
pub fn offset_polyline(path: &[[f64; 2]], offset: f64) -> Result<Vec<[f64; 2]>, LaneError> {
    if !offset.is_finite() {
        return Err(LaneError::InvalidConfig(
            "offset_polyline: offset must be finite".into(),
        ));
    }
    let p = clean_path(path)?;
    let n = p.len();
    let normal = |a: [f64; 2], b: [f64; 2]| {
        let l = dist(a, b);
        [-(b[1] - a[1]) / l, (b[0] - a[0]) / l]
    };
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let nrm = if i == 0 {
            normal(p[0], p[1])
        } else if i + 1 == n {
            normal(p[n - 2], p[n - 1])
        } else {
            let n0 = normal(p[i - 1], p[i]);
            let n1 = normal(p[i], p[i + 1]);
            let b = [n0[0] + n1[0], n0[1] + n1[1]];
            let bl = (b[0] * b[0] + b[1] * b[1]).sqrt();
            let cos_half = bl / 2.0;
            if cos_half < (75f64).to_radians().cos() {
                return Err(LaneError::Geometry(format!(
                    "offset_polyline: turn sharper than 150 degrees at vertex {i}"
                )));
            }
            [b[0] / bl / cos_half, b[1] / bl / cos_half]
        };
        out.push([p[i][0] + offset * nrm[0], p[i][1] + offset * nrm[1]]);
    }
    Ok(out)
}

fn clean_path(path: &[[f64; 2]]) -> Result<Vec<[f64; 2]>, LaneError> {
    if !path.iter().all(|p| finite_coord(*p)) {
        return Err(LaneError::InvalidConfig(
            "path points must be finite and within ±1e6 m".into(),
        ));
    }
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(path.len());
    for &q in path {
        if out.last().is_none_or(|l| dist(*l, q) > 1e-9) {
            out.push(q);
        }
    }
    if out.len() < 2 {
        return Err(LaneError::InvalidConfig(
            "path needs at least 2 distinct points".into(),
        ));
    }
    Ok(out)
}

#[inline]
fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

#[inline]
fn finite_coord(p: [f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite() && p[0].abs() <= MAX_COORD_M && p[1].abs() <= MAX_COORD_M
}

fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r - t
    } else {
        r
    }
}
