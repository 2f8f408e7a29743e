//! [`SynthCamera`]: the tables built once per camera and world, and the
//! frame loops.

use image::RgbImage;

use super::analytic::{ProcWorld, TexWorld, World};
use super::fast::FastProc;
use super::raster::texel_for_footprint;
use super::render::{
    add_noise, fast_table, fill_noise, reference_noise_seed, reference_row, texture_row,
    texture_table, FastRay, FrameCtx,
};
use super::table::{build_table, Ray, KIND_GROUND};
use super::{Ground, SynthConfig, MAX_COORD_M};
use crate::{ChannelOrder, LaneError};

/// A synthetic camera over a fixed world.
///
/// [`SynthCamera::new`] builds, once: the ray-to-ground table of the camera
/// (every pixel's ground point in the vehicle frame and its footprint), the
/// exact analytic world (the reference) and, for procedural grounds, the
/// world raster of the fast renderer (paint and shadows rasterised once in
/// world coordinates, see the module docs). Then
/// [`SynthCamera::render_into`] renders any pose with the exact per-pixel
/// renderer (the default) and [`SynthCamera::render_fast_into`] with the
/// fast one (opt-in); neither allocates.
pub struct SynthCamera {
    cfg: SynthConfig,
    table: Vec<Ray>,
    fast_table: Vec<FastRay>,
    world: World,
    fast: Option<FastProc>,
    noise: Vec<i16>,
    frame: u64,
    width: u32,
    height: u32,
}

impl std::fmt::Debug for SynthCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SynthCamera")
            .field("cfg", &self.cfg)
            .field("frame", &self.frame)
            .field("raster_texel_m", &self.raster_texel())
            .finish_non_exhaustive()
    }
}

/// The 5th percentile of the smallest footprint extent of the ground pixels (m).
fn small_footprint(table: &[Ray]) -> f64 {
    let mut v: Vec<f32> = table
        .iter()
        .filter(|r| r.kind == KIND_GROUND)
        .map(|r| r.sv[0])
        .filter(|s| s.is_finite() && *s > 0.0)
        .collect();
    if v.is_empty() {
        return 0.01;
    }
    let k = v.len() / 20;
    let (_, x, _) = v.select_nth_unstable_by(k, f32::total_cmp);
    f64::from(*x)
}

impl SynthCamera {
    /// Validates the configuration and the world and builds the tables: the
    /// ray-to-ground table (one [`crate::camera::CameraModel::unproject`] per
    /// pixel centre and per pixel corner), the analytic world's index
    /// (marking grid or texture mip-maps) and the fast renderer's world
    /// raster. Pixels whose ray cannot be recovered (the distortion cannot be
    /// inverted there) render black.
    pub fn new(cfg: SynthConfig, ground: Ground) -> Result<Self, LaneError> {
        cfg.validate()?;
        ground.validate()?;
        let mut table = build_table(&cfg.camera, &cfg.mount);
        let (world, fast, fast_table) = match ground {
            Ground::Procedural {
                asphalt_gray,
                noise_amplitude,
                markings,
                shadows,
                wear,
            } => {
                let pw = ProcWorld::new(
                    asphalt_gray,
                    noise_amplitude,
                    &markings,
                    &shadows,
                    &wear,
                    cfg.seed,
                );
                let mut fast = FastProc::new(&pw, texel_for_footprint(small_footprint(&table)));
                let ft = fast_table(&table, fast.raster.t0, fast.raster.level_count());
                fast.plan(&table, &ft, cfg.camera.intrinsics.width as usize);
                (World::Procedural(pw), Some(fast), ft)
            }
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
                let ft = texture_table(&table);
                (World::Texture(tw), None, ft)
            }
        };
        let mut noise = Vec::new();
        let len = table.len() * 3;
        if cfg.sensor_noise_std > 0.0 {
            fill_noise(&mut noise, len, cfg.seed, cfg.sensor_noise_std);
        }
        Ok(Self {
            width: cfg.camera.intrinsics.width,
            height: cfg.camera.intrinsics.height,
            cfg,
            table,
            fast_table,
            world,
            fast,
            noise,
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

    /// Side of the fast renderer's finest world-raster texel (metres), or
    /// `None` for a texture ground (drawn from its own texture).
    pub fn raster_texel(&self) -> Option<f64> {
        self.fast.as_ref().map(|f| f.raster.t0)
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

    /// Changes the sensor noise standard deviation (grey levels, finite in
    /// [0, 100]); refills the noise table (no allocation after the first
    /// non-zero value).
    pub fn set_sensor_noise_std(&mut self, std: f64) -> Result<(), LaneError> {
        if !(std.is_finite() && (0.0..=100.0).contains(&std)) {
            return Err(LaneError::InvalidConfig(format!(
                "sensor_noise_std must be in [0, 100], got {std}"
            )));
        }
        if std != self.cfg.sensor_noise_std && std > 0.0 {
            fill_noise(&mut self.noise, self.table.len() * 3, self.cfg.seed, std);
        }
        self.cfg.sensor_noise_std = std;
        Ok(())
    }

    /// Ground point `[x, y]` (vehicle frame, metres) seen by the centre of
    /// pixel (u, v) according to the precomputed table; `None` for sky, pixels
    /// beyond [`super::MAX_RANGE_M`], pixels without a ray, or outside the image.
    pub fn ground_point(&self, u: u32, v: u32) -> Option<[f64; 2]> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let r = &self.table[v as usize * self.width as usize + u as usize];
        (r.kind == KIND_GROUND).then(|| [f64::from(r.g[0]), f64::from(r.g[1])])
    }

    fn frame_ctx(&self, pose: [f64; 3], out: &RgbImage) -> Result<FrameCtx, LaneError> {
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
        Ok(FrameCtx {
            x: pose[0],
            y: pose[1],
            c: pose[2].cos(),
            s: pose[2].sin(),
            brightness: self.cfg.brightness as f32,
            sky: self.cfg.sky.map(f32::from),
            bgr: self.cfg.order == ChannelOrder::Bgr,
            lut: self
                .fast
                .as_ref()
                .map_or([0; 256], |f| f.asphalt_lut(self.cfg.brightness as f32)),
            noise_std: self.cfg.sensor_noise_std as f32,
            noise_seed: reference_noise_seed(self.cfg.seed, self.frame),
        })
    }

    /// Runs `row(v, rays of row v, output row)` over the image (in parallel
    /// with the `rayon` feature), adds the fast renderer's sensor noise when
    /// `table_noise` (the reference rows add their own) and advances the frame.
    fn frame<T: Sync>(
        &mut self,
        out: &mut RgbImage,
        table_noise: bool,
        rays: impl Fn(&Self) -> &[T],
        row: impl Fn(&Self, usize, &[T], &mut [u8]) + Sync,
    ) {
        let w = self.width as usize;
        let buf: &mut [u8] = out;
        let this = &*self;
        let all = rays(this);
        #[cfg(feature = "rayon")]
        {
            use rayon::prelude::*;
            buf.par_chunks_mut(w * 3)
                .zip(all.par_chunks(w))
                .enumerate()
                .for_each(|(v, (o, r))| row(this, v, r, o));
        }
        #[cfg(not(feature = "rayon"))]
        for (v, (o, r)) in buf.chunks_mut(w * 3).zip(all.chunks(w)).enumerate() {
            row(this, v, r, o);
        }
        if table_noise && self.cfg.sensor_noise_std > 0.0 {
            add_noise(buf, &self.noise, self.cfg.seed, self.frame);
        }
        self.frame = self.frame.wrapping_add(1);
    }

    /// Renders the view from vehicle pose `[x, y, yaw]` (world metres, radians)
    /// into `out`, which must be `width × height`; channel order per
    /// [`SynthConfig::order`]. Advances the frame counter. No allocation.
    ///
    /// The default, exact renderer: every pixel shaded from the analytic
    /// world (marking coverage of its exact ground footprint, shadows and
    /// wear at its centre, the asphalt noise attenuated by its footprint),
    /// byte for byte the renderer every test, golden image and testbed run
    /// was made with. [`SynthCamera::render_fast_into`] is the faster
    /// approximation (opt-in).
    ///
    /// Errors: [`LaneError::BadImage`] when `out` has the wrong size,
    /// [`LaneError::Geometry`] for a non-finite pose or coordinates beyond ±1e6 m.
    pub fn render_into(&mut self, pose: [f64; 3], out: &mut RgbImage) -> Result<(), LaneError> {
        let ctx = self.frame_ctx(pose, out)?;
        self.frame(
            out,
            false,
            |s| &s.table,
            move |s, v, rays, o| reference_row(&s.world, &ctx, v, rays, o),
        );
        Ok(())
    }

    /// The same as [`SynthCamera::render_into`] (the exact renderer; the
    /// name the fast renderer's checks compare against).
    pub fn render_reference_into(
        &mut self,
        pose: [f64; 3],
        out: &mut RgbImage,
    ) -> Result<(), LaneError> {
        self.render_into(pose, out)
    }

    /// The fast renderer (opt-in): each pixel's ground point is moved by the
    /// pose and shaded from the world raster (paint, shadows and asphalt
    /// rasterised once, anti-aliased by mip-mapping). It agrees with
    /// [`SynthCamera::render_into`] to within the raster's resolution at
    /// marking edges, but its asphalt pattern and sensor noise are other
    /// draws of the same statistics, so its bytes differ. Same errors and
    /// frame counter. No allocation.
    pub fn render_fast_into(
        &mut self,
        pose: [f64; 3],
        out: &mut RgbImage,
    ) -> Result<(), LaneError> {
        let ctx = self.frame_ctx(pose, out)?;
        self.frame(
            out,
            true,
            |s| &s.fast_table,
            move |s, v, rays, o| match (&s.fast, &s.world) {
                (Some(f), _) => f.row(&ctx, v, rays, o),
                (None, World::Texture(t)) => texture_row(t, &ctx, rays, o),
                (None, World::Procedural(_)) => {}
            },
        );
        Ok(())
    }

    /// [`SynthCamera::render_fast_into`] into a new image.
    pub fn render_fast(&mut self, pose: [f64; 3]) -> Result<RgbImage, LaneError> {
        let mut out = RgbImage::new(self.width, self.height);
        self.render_fast_into(pose, &mut out)?;
        Ok(out)
    }

    /// [`SynthCamera::render_into`] into a new image.
    pub fn render(&mut self, pose: [f64; 3]) -> Result<RgbImage, LaneError> {
        let mut out = RgbImage::new(self.width, self.height);
        self.render_into(pose, &mut out)?;
        Ok(out)
    }

    /// [`SynthCamera::render_reference_into`] into a new image.
    pub fn render_reference(&mut self, pose: [f64; 3]) -> Result<RgbImage, LaneError> {
        let mut out = RgbImage::new(self.width, self.height);
        self.render_reference_into(pose, &mut out)?;
        Ok(out)
    }
}
