//! Image decoding (`lanekit::io::decode_image`, the decoder of every image
//! file lanekit reads) plus the lane pipeline on what it decodes, on noise
//! frames and on synthetic road frames.

use std::cell::RefCell;
use std::io::Cursor;

use image::{ImageFormat, RgbImage};
use lanekit::io::{decode_image, ImageLimits};
use lanekit::pipeline::{LanePipeline, PipelineConfig};
use lanekit::search::LaneStatus;
use lanekit::synth::{Road, RoadStyle, SynthCamera, SynthConfig};
use lanekit::warp::BirdsEye;
use lanekit::ChannelOrder;
use proptest::collection::vec;
use proptest::prelude::*;

use crate::gen::{apply, edits, float_in, Edit};
use crate::{check, run_target, Outcome, Report};

/// Side of the frames the pipeline runs on (the 1:10 synthetic camera
/// scaled down, so a case costs a few hundred microseconds).
pub const FRAME: (u32, u32) = (96, 72);

/// What to feed the pipeline.
#[derive(Debug, Clone)]
pub enum Frame {
    /// Uniform random bytes.
    Noise(u64),
    /// One grey level everywhere.
    Constant(u8),
    /// The synthetic 1:10 road seen from `(x, y, yaw)` with sensor noise.
    Road([f64; 3], u64),
}

/// One input of the target.
#[derive(Debug, Clone)]
pub enum Input {
    /// Any bytes given to the decoder.
    Raw(Vec<u8>),
    /// A small image (width, height, pixel seed), encoded as PNG or JPEG,
    /// then edited.
    Encoded(u32, u32, u64, bool, Vec<Edit>),
    /// A PNG whose header claims `w x h` with almost no pixel data.
    HeaderLie(u32, u32),
    /// A frame straight to the pipeline, with the speed it is told.
    Frame(Frame, f64),
}

/// The strategy of the target's inputs.
pub fn input() -> impl Strategy<Value = Input> {
    let frame = prop_oneof![
        2 => any::<u64>().prop_map(Frame::Noise),
        1 => any::<u8>().prop_map(Frame::Constant),
        3 => ([float_in(-2.0, 30.0), float_in(-0.6, 0.6), float_in(-0.5, 0.5)], any::<u64>())
            .prop_map(|(p, s)| Frame::Road(p, s)),
    ];
    prop_oneof![
        1 => vec(any::<u8>(), 0..300).prop_map(Input::Raw),
        3 => (1u32..120, 1u32..90, any::<u64>(), any::<bool>(), edits(4))
            .prop_map(|(w, h, s, png, e)| Input::Encoded(w, h, s, png, e)),
        1 => (any::<u32>(), any::<u32>()).prop_map(|(w, h)| Input::HeaderLie(w, h)),
        4 => (frame, float_in(0.0, 30.0)).prop_map(|(f, v)| Input::Frame(f, v)),
    ]
}

/// A deterministic pixel pattern (xorshift) of `w x h`.
fn pattern(w: u32, h: u32, seed: u64) -> RgbImage {
    let mut x = seed | 1;
    RgbImage::from_fn(w, h, |_, _| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        image::Rgb([x as u8, (x >> 8) as u8, (x >> 16) as u8])
    })
}

fn encode(img: &RgbImage, png: bool) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    let fmt = if png {
        ImageFormat::Png
    } else {
        ImageFormat::Jpeg
    };
    match img.write_to(&mut out, fmt) {
        Ok(()) => out.into_inner(),
        Err(_) => Vec::new(),
    }
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn header_lie(w: u32, h: u32) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8; 4], data: &[u8]| {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend_from_slice(&body);
        out.extend_from_slice(&crc32(&body).to_be_bytes());
    };
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &[0x78, 0x9c, 0x63, 0x00, 0x00]);
    chunk(b"IEND", &[]);
    out
}

/// The pipeline, the synthetic camera and the frame buffer, per thread.
struct Rig {
    pipe: LanePipeline,
    cam: SynthCamera,
    frame: RgbImage,
    centre: Vec<[f64; 4]>,
}

fn rig() -> Result<Rig, String> {
    let (w, h) = FRAME;
    let mut synth = SynthConfig::f1tenth_default();
    synth.camera = synth.camera.scaled(w, h).map_err(|e| e.to_string())?;
    let mut cfg = PipelineConfig::synthetic_f1tenth();
    cfg.input_width = w;
    cfg.input_height = h;
    if let BirdsEye::Mount { camera, .. } = &mut cfg.geometry.birds_eye {
        *camera = synth.camera;
    }
    let pipe = LanePipeline::new(cfg).map_err(|e| e.to_string())?;
    let road = Road::from_path(&[[-5.0, 0.0], [40.0, 0.0]], &RoadStyle::f1tenth())
        .map_err(|e| e.to_string())?;
    let cam = SynthCamera::new(synth, road.ground().map_err(|e| e.to_string())?)
        .map_err(|e| e.to_string())?;
    Ok(Rig {
        pipe,
        cam,
        frame: RgbImage::new(w, h),
        centre: vec![[0.0; 4]; 16],
    })
}

thread_local! {
    static RIG: RefCell<Option<Rig>> = const { RefCell::new(None) };
}

/// Runs the pipeline on `rig.frame` and checks the estimate.
fn detect(rig: &mut Rig, speed: f64) -> Result<(), String> {
    let Ok(est) = rig.pipe.process(&rig.frame, speed) else {
        return Ok(());
    };
    check(
        est.confidence.is_finite() && (0.0..=1.0).contains(&est.confidence),
        || format!("confidence {}", est.confidence),
    )?;
    if est.status != LaneStatus::Lost {
        check(
            est.lateral_offset.is_finite() && est.heading_error.is_finite(),
            || {
                format!(
                    "{:?} with offset {} heading {}",
                    est.status, est.lateral_offset, est.heading_error
                )
            },
        )?;
    }
    let est = est.clone();
    let n = est.sample_center(0.2, 0.1, &mut rig.centre);
    check(n == 0 || n == rig.centre.len(), || {
        format!("{n} centre samples")
    })?;
    Ok(())
}

/// Copies the overlapping part of `img` into the frame (the rest black).
fn fit(frame: &mut RgbImage, img: &RgbImage) {
    for p in frame.pixels_mut() {
        p.0 = [0, 0, 0];
    }
    for y in 0..frame.height().min(img.height()) {
        for x in 0..frame.width().min(img.width()) {
            frame.put_pixel(x, y, *img.get_pixel(x, y));
        }
    }
}

fn decoded(rig: &mut Rig, bytes: &[u8]) -> Result<Outcome, String> {
    let limits = ImageLimits::default();
    match decode_image(bytes, ChannelOrder::Bgr, &limits) {
        Ok(img) => {
            check(limits.check(img.width(), img.height()).is_ok(), || {
                format!("decoded {}x{} beyond the limits", img.width(), img.height())
            })?;
            fit(&mut rig.frame, &img);
            detect(rig, 1.5)?;
            Ok(Outcome::Accepted)
        }
        Err(_) => Ok(Outcome::Rejected),
    }
}

fn case_with(rig: &mut Rig, input: Input) -> Result<Outcome, String> {
    match input {
        Input::Raw(b) => decoded(rig, &b),
        Input::Encoded(w, h, seed, png, e) => {
            let bytes = apply(&encode(&pattern(w, h, seed), png), &e);
            decoded(rig, &bytes)
        }
        Input::HeaderLie(w, h) => {
            let r = decoded(rig, &header_lie(w, h))?;
            let small = u64::from(w) * u64::from(h) <= 1 << 20;
            check(r == Outcome::Rejected || small, || {
                format!("a {w}x{h} header decoded")
            })?;
            Ok(r)
        }
        Input::Frame(f, speed) => {
            match f {
                Frame::Noise(seed) => {
                    let (w, h) = FRAME;
                    rig.frame = pattern(w, h, seed);
                }
                Frame::Constant(v) => {
                    for p in rig.frame.pixels_mut() {
                        p.0 = [v, v, v];
                    }
                }
                Frame::Road(pose, _) => {
                    if rig.cam.render_into(pose, &mut rig.frame).is_err() {
                        return Ok(Outcome::Rejected);
                    }
                }
            }
            detect(rig, speed)?;
            Ok(Outcome::Accepted)
        }
    }
}

fn case(input: Input) -> Result<Outcome, String> {
    RIG.with(|cell| {
        let mut slot = cell.borrow_mut();
        if slot.is_none() {
            *slot = Some(rig()?);
        }
        match slot.as_mut() {
            Some(r) => case_with(r, input),
            None => Err("no rig".into()),
        }
    })
}

/// Runs the target.
pub fn run(cases: u32, seed: u64) -> Report {
    run_target("image", input(), cases, seed, case)
}
