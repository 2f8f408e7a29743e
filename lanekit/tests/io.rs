//! Bounded input files (`lanekit::io`): devices, FIFOs, directories and
//! oversized files are clean errors, and an image is refused on its header
//! size before a pixel is decoded.
//!
//! The reads that once ran until the kernel killed the process (a symlink
//! to `/dev/zero`) or blocked forever (a FIFO) run in a child process of
//! this test binary under `ulimit -v` and a timeout, so a regression fails
//! this test instead of exhausting the machine.
#![allow(clippy::unwrap_used)]
#![cfg(unix)]

use std::io::ErrorKind;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use lanekit::camera::{CameraInfo, CameraModel, MAX_CAMERA_INFO_BYTES};
use lanekit::io::{read_image, read_image_limited, read_text, ImageLimits, MAX_IMAGE_SIDE};
use lanekit::{ChannelOrder, LaneError};

const CHILD_ENV: &str = "LANEKIT_IO_TEST_CHILD";

/// Runs the ignored test `name` of this binary in a child process with at
/// most 2 GB of address space and `timeout` of wall time; panics with the
/// child's output unless it passed.
fn in_child(name: &str, timeout: Duration) {
    let exe = std::env::current_exe().unwrap();
    let mut child = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 2000000; exec \"$0\" \"$1\" --exact --ignored --test-threads 1")
        .arg(&exe)
        .arg(name)
        .env(CHILD_ENV, "1")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let out = child.wait_with_output().unwrap();
            assert!(
                status.success(),
                "{name} failed in the child ({status}):\n{}\n{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
            return;
        }
        if t0.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{name} did not finish within {timeout:?} (a blocking or endless read)");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn is_child() -> bool {
    std::env::var_os(CHILD_ENV).is_some()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lanekit-io-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn endless_devices_are_refused_at_once() {
    in_child("child_endless_devices", Duration::from_secs(20));
}

#[test]
#[ignore = "run by endless_devices_are_refused_at_once under a memory limit"]
fn child_endless_devices() {
    if !is_child() {
        return;
    }
    let d = tmp("dev");
    for dev in ["/dev/zero", "/dev/urandom"] {
        let yaml = d.join("camera.yaml");
        let png = d.join("frame.png");
        for l in [&yaml, &png] {
            let _ = std::fs::remove_file(l);
            std::os::unix::fs::symlink(dev, l).unwrap();
        }
        let e = CameraModel::load_camera_info(&yaml).unwrap_err();
        assert!(
            matches!(&e, LaneError::Io(m) if m.contains("character device")),
            "{dev}: {e}"
        );
        let e = read_image(&png, ChannelOrder::Bgr).unwrap_err();
        assert!(
            matches!(&e, LaneError::Io(m) if m.contains("character device")),
            "{dev}: {e}"
        );
        assert_eq!(
            read_text(&yaml, 100).unwrap_err().kind(),
            ErrorKind::InvalidInput
        );
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_fifo_does_not_block() {
    in_child("child_fifo", Duration::from_secs(20));
}

#[test]
#[ignore = "run by a_fifo_does_not_block under a timeout"]
fn child_fifo() {
    if !is_child() {
        return;
    }
    let d = tmp("fifo");
    let fifo = d.join("camera.yaml");
    let st = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(st.success());
    // No writer ever opens it: a blocking open would wait forever.
    let e = CameraModel::load_camera_info(&fifo).unwrap_err();
    assert!(matches!(&e, LaneError::Io(m) if m.contains("FIFO")), "{e}");
    let e = read_image(&fifo, ChannelOrder::Rgb).unwrap_err();
    assert!(matches!(&e, LaneError::Io(m) if m.contains("FIFO")), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn directories_and_oversized_files_are_errors_naming_the_limit() {
    let d = tmp("big");
    let e = CameraModel::load_camera_info(&d).unwrap_err();
    assert!(
        matches!(&e, LaneError::Io(m) if m.contains("directory")),
        "{e}"
    );
    // One byte over the camera_info limit (a valid YAML padded with a comment).
    let cam = CameraModel::pinhole(640, 480, 400.0, 400.0, 320.0, 240.0).unwrap();
    let mut text = cam.to_camera_info_yaml("c");
    let p = d.join("camera.yaml");
    std::fs::write(&p, &text).unwrap();
    assert_eq!(CameraModel::load_camera_info(&p).unwrap(), cam);
    text.push('#');
    let pad = MAX_CAMERA_INFO_BYTES as usize + 1 - text.len();
    text.push_str(&" ".repeat(pad));
    std::fs::write(&p, &text).unwrap();
    let e = CameraModel::load_camera_info(&p).unwrap_err();
    assert!(
        matches!(&e, LaneError::Io(m) if m.contains(&MAX_CAMERA_INFO_BYTES.to_string())),
        "{e}"
    );
    assert_eq!(
        read_text(&p, MAX_CAMERA_INFO_BYTES).unwrap_err().kind(),
        ErrorKind::FileTooLarge
    );
    assert_eq!(
        read_text(&p, MAX_CAMERA_INFO_BYTES + 1).unwrap().len() as u64,
        MAX_CAMERA_INFO_BYTES + 1
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// CRC-32 (IEEE) of PNG chunks.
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

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let mut body = kind.to_vec();
    body.extend_from_slice(data);
    out.extend_from_slice(&body);
    out.extend_from_slice(&crc32(&body).to_be_bytes());
}

/// A PNG whose header claims `w x h` RGB pixels, with a tiny (truncated)
/// pixel stream: decoding it for real would need `3 w h` bytes.
fn png_claiming(w: u32, h: u32) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &[0x78, 0x9c, 0x63, 0x00, 0x00]);
    chunk(&mut out, b"IEND", &[]);
    out
}

#[test]
fn an_image_too_large_is_refused_on_its_header() {
    let d = tmp("png");
    let p = d.join("huge.png");
    // The 20000 x 20000 photo: 1.2 GB of RGB once decoded.
    std::fs::write(&p, png_claiming(20_000, 20_000)).unwrap();
    let t0 = Instant::now();
    let e = read_image(&p, ChannelOrder::Rgb).unwrap_err();
    assert!(
        matches!(&e, LaneError::BadImage(m) if m.contains(&MAX_IMAGE_SIDE.to_string())),
        "{e}"
    );
    assert!(t0.elapsed() < Duration::from_secs(5));
    // Within the side limit but more pixels than the limit.
    std::fs::write(&p, png_claiming(16_000, 16_000)).unwrap();
    let e = read_image(&p, ChannelOrder::Rgb).unwrap_err();
    assert!(
        matches!(&e, LaneError::BadImage(m) if m.contains("pixels")),
        "{e}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

fn photo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data/udacity/CarND-Advanced-Lane-Lines/camera_cal/calibration2.jpg")
}

#[test]
fn images_within_the_limits_decode_as_the_image_crate_does() {
    let ours = read_image(photo(), ChannelOrder::Rgb).unwrap();
    let theirs = image::open(photo()).unwrap().to_rgb8();
    assert_eq!(ours, theirs);
    let bgr = read_image(photo(), ChannelOrder::Bgr).unwrap();
    assert_eq!(bgr.get_pixel(10, 20).0, {
        let [r, g, b] = theirs.get_pixel(10, 20).0;
        [b, g, r]
    });
    // Tighter limits refuse the same photo, naming the limit.
    let (w, h) = theirs.dimensions();
    let tight = ImageLimits {
        max_pixels: u64::from(w) * u64::from(h) - 1,
        ..ImageLimits::default()
    };
    let e = read_image_limited(&photo(), ChannelOrder::Rgb, &tight).unwrap_err();
    assert!(matches!(&e, LaneError::BadImage(_)), "{e}");
    let small_file = ImageLimits {
        max_file_bytes: 1000,
        ..ImageLimits::default()
    };
    let e = read_image_limited(&photo(), ChannelOrder::Rgb, &small_file).unwrap_err();
    assert!(
        matches!(&e, LaneError::Io(m) if m.contains("1000 bytes")),
        "{e}"
    );
}

#[test]
fn camera_sizes_are_bounded() {
    let cam = CameraModel::pinhole(640, 480, 400.0, 400.0, 320.0, 240.0).unwrap();
    let yaml = cam
        .to_camera_info_yaml("c")
        .replace("image_width: 640", "image_width: 4000000000");
    assert_ne!(yaml, cam.to_camera_info_yaml("c"));
    let e = CameraInfo::from_yaml(&yaml).unwrap_err();
    assert!(
        matches!(&e, LaneError::InvalidConfig(m) if m.contains(&MAX_IMAGE_SIDE.to_string())),
        "{e}"
    );
    assert!(CameraModel::pinhole(MAX_IMAGE_SIDE + 1, 10, 400.0, 400.0, 5.0, 5.0).is_err());
    assert!(CameraModel::pinhole(MAX_IMAGE_SIDE, 10, 400.0, 400.0, 5.0, 5.0).is_ok());
}
