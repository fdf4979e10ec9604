//! Shared test fixtures: a validation-enforcing GPU, scenes, and image outputs for inspection.
#![allow(dead_code)]

pub mod channel_scenes;
pub mod edges;
pub mod served;
pub mod xvfb;

use std::path::PathBuf;
use std::sync::Arc;
use volslice::camera::Camera;
use volslice::scene::{Scene, View};
use volslice::transfer::TransferFunction;
use volslice::vk::{Gpu, GpuDesc};
use volslice::volume::Volume;

/// Held by every GPU test of a test binary for as long as its device lives: a plain
/// `cargo test` runs a binary's tests on parallel threads, and the validation layer of Debian 12
/// (1.3.239) once crashed inside itself with two devices side by side. One device at a time
/// makes a plain `cargo test --release` as safe as scripts/test.sh's `RUST_TEST_THREADS=1`.
static DEVICE_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `body` on a GPU with the validation layer on, then checks that nothing still holds the
/// GPU, that every object was freed (the layer reports leaks at vkDestroyDevice), and that the
/// layer said nothing: any warning or error fails the test.
pub fn with_gpu<R>(budget: u64, body: impl FnOnce(&Arc<Gpu>) -> R) -> R {
    with_gpu_desc(
        GpuDesc {
            validation: true,
            device: None,
            budget,
            allocation_limit: None,
            window: None,
            faults: Default::default(),
        },
        body,
    )
}

/// `with_gpu` for a device described in full (validation is forced on).
pub fn with_gpu_desc<R>(desc: GpuDesc, body: impl FnOnce(&Arc<Gpu>) -> R) -> R {
    // A test that failed while holding the lock poisons it; the device it held is gone.
    let _one_device = DEVICE_LOCK
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let gpu = Gpu::new(&GpuDesc {
        validation: true,
        ..desc
    })
    .expect("a Vulkan device with VK_LAYER_KHRONOS_validation (run the README's test command)");
    let sink = gpu.validation_sink();
    let result = body(&gpu);
    assert_eq!(
        Arc::strong_count(&gpu),
        1,
        "a resource outlived the test body"
    );
    // What the last frames used waits on the deletion queue until the device is done with it:
    // once it is, nothing may be left.
    gpu.wait_idle().expect("the device finishes its work");
    let stats = gpu.memory_stats();
    assert_eq!(
        (stats.held, stats.queued_objects),
        (0, 0),
        "the ledger (or the deletion queue) still holds bytes after every resource was dropped"
    );
    drop(gpu);
    let messages = sink.messages();
    assert!(
        messages.is_empty(),
        "validation messages:\n{}",
        messages
            .iter()
            .map(|m| m.to_string())
            .collect::<Vec<_>>()
            .join("\n")
    );
    result
}

/// A view of `volume` from `eye_direction` at the framing distance, `size`² pixels.
pub fn view_from(
    volume: &Volume,
    tf: &str,
    eye_direction: [f64; 3],
    up: [f64; 3],
    size: u32,
    step: f64,
) -> View {
    let scene = Scene {
        tf: TransferFunction::preset(tf).expect("preset"),
        image: [size, size],
        step_voxels: step,
        ..Scene::default()
    };
    let mut view = scene.view(volume);
    let framing = Camera::framing(volume.extent(), size, size);
    let distance = framing.eye.length();
    view.camera = Camera {
        eye: glam::DVec3::from(eye_direction).normalize() * distance,
        target: glam::DVec3::ZERO,
        up: up.into(),
        fov_y_deg: framing.fov_y_deg,
        width: size,
        height: size,
        shift_px: [0.0; 2],
    };
    view
}

/// Where tests write images for a person to look at (ignored by git).
pub fn output_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/output");
    std::fs::create_dir_all(&dir).expect("tests/output is writable");
    dir
}

/// `../shared/data` beside the repository, if it is there (CI has it).
pub fn shared_data() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
    dir.join("manifest.json").exists().then_some(dir)
}

/// A u16 volume (unit spacing) whose voxel (i, j, k) is `f(i, j, k)`, x fastest.
pub fn u16_volume(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> u16) -> Volume {
    let mut data = Vec::with_capacity(dims.iter().product());
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                data.push(f(i, j, k));
            }
        }
    }
    Volume::new(
        "test field",
        dims,
        [1.0; 3],
        volslice::volume::VoxelData::U16(data.into()),
        volslice::volume::ScalarType::U16,
    )
    .expect("dims match the data")
}

/// An image of `like`'s size filled with its mean colour: the best a render that shows nothing
/// of the volume's structure could score.
pub fn flat_like(like: &image::RgbImage) -> image::RgbImage {
    let n = (like.width() * like.height()) as u64;
    let mut sum = [0u64; 3];
    for p in like.pixels() {
        for (total, c) in sum.iter_mut().zip(p.0) {
            *total += c as u64;
        }
    }
    image::RgbImage::from_pixel(
        like.width(),
        like.height(),
        image::Rgb(sum.map(|s| (s / n.max(1)) as u8)),
    )
}

/// Asserts that `image` scores at least `floor_db` against `truth`, and that the floor means
/// something: a blank (background) image and the flat image of the truth's mean colour must
/// both score at least 1 dB under it. Returns the PSNR.
pub fn assert_psnr_floor(
    label: &str,
    image: &image::RgbImage,
    truth: &image::RgbImage,
    background: [u8; 3],
    floor_db: f64,
) -> f64 {
    use volslice::metrics::psnr;
    let blank = image::RgbImage::from_pixel(truth.width(), truth.height(), image::Rgb(background));
    let blank_db = psnr(&blank, truth);
    let flat_db = psnr(&flat_like(truth), truth);
    assert!(
        floor_db > blank_db.max(flat_db) + 1.0,
        "{label}: the floor {floor_db} dB would pass a blank ({blank_db:.2} dB) or flat ({flat_db:.2} dB) image"
    );
    let db = psnr(image, truth);
    assert!(db >= floor_db, "{label}: PSNR {db:.2} dB < {floor_db}");
    db
}

/// A NIfTI-1 header (u8, unit spacing, no orientation) with `dim` as its dim[0..8] (dim[0] the
/// rank, then x, y, z, t and the components), as nibabel writes one: the 348-byte header and 4
/// bytes of extension flag; the voxels follow, x fastest.
pub fn nifti_u8_header(dim: [usize; 8]) -> Vec<u8> {
    let mut header = vec![0u8; 352];
    let put_i16 = |h: &mut [u8], at: usize, v: i16| h[at..at + 2].copy_from_slice(&v.to_le_bytes());
    let put_f32 = |h: &mut [u8], at: usize, v: f32| h[at..at + 4].copy_from_slice(&v.to_le_bytes());
    header[0..4].copy_from_slice(&348i32.to_le_bytes());
    for (i, d) in dim.into_iter().enumerate() {
        put_i16(&mut header, 40 + 2 * i, d as i16);
    }
    put_i16(&mut header, 70, 2); // DT_UNSIGNED_CHAR
    put_i16(&mut header, 72, 8);
    for i in 0..8 {
        put_f32(&mut header, 76 + 4 * i, 1.0);
    }
    put_f32(&mut header, 108, 352.0);
    put_f32(&mut header, 112, 1.0);
    header[344..348].copy_from_slice(b"n+1\0");
    header
}
