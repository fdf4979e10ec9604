//! Two frames in flight on lavapipe, under the validation layer with synchronization
//! validation: every frame drawn while the one before is still on the device (`draw`, its image
//! read back by a copy submitted behind it) equals that view drawn alone (`render`, waited for),
//! in every drawing; a re-plan, a TF change or a dropped renderer while a frame is in flight
//! leaves the ledger honest (queued bytes stay charged, nothing passes the budget) and the
//! images right.

mod common;

use common::{view_from, with_gpu};
use image::RgbImage;
use volslice::config::*;
use volslice::render::{SliceRenderer, FRAMES_IN_FLIGHT};
use volslice::scene::{Blend, Mode, View};
use volslice::transfer::TransferFunction;
use volslice::vk::Gpu;
use volslice::volume::synthetic;

/// Frame `k` of `n` on an orbit about the view's up axis.
fn orbit(view: &View, k: usize, n: usize) -> View {
    let mut v = view.clone();
    let up = view.camera.basis().up;
    v.camera = view.camera.orbited(up, k as f64 * 360.0 / n as f64);
    v
}

/// The ledger after a frame: within the budget, and in agreement with what gpu-allocator holds
/// (queued bytes included: they are still allocated).
fn check_ledger(gpu: &Gpu, label: &str) {
    let m = gpu.memory_stats();
    assert!(
        m.held <= m.budget,
        "{label}: {} held over {}",
        m.held,
        m.budget
    );
    assert_eq!(
        m.held, m.allocator_allocated,
        "{label}: ledger against allocator"
    );
    assert_eq!(
        m.held, m.allocator_reserved,
        "{label}: ledger against reserved"
    );
    assert!(m.queued_bytes <= m.held, "{label}");
}

/// `n` frames of an orbit drawn two in flight, each read back behind it: their images, and
/// after each `draw` the ledger's check and the frames in flight bounded.
fn drawn_in_flight(
    gpu: &Gpu,
    renderer: &mut SliceRenderer,
    view: &View,
    n: usize,
    label: &str,
) -> Vec<RgbImage> {
    let mut pending = Vec::new();
    let mut seen = Vec::new();
    for k in 0..n {
        seen.extend(renderer.draw(&orbit(view, k, n)).unwrap());
        assert!(renderer.frames_in_flight() <= FRAMES_IN_FLIGHT, "{label}");
        pending.push(renderer.read_back_later().unwrap());
        check_ledger(gpu, label);
    }
    seen.extend(renderer.finish().unwrap());
    assert_eq!(renderer.frames_in_flight(), 0);
    let numbers: Vec<u64> = seen.iter().map(|s| s.number).collect();
    let first = numbers[0];
    assert_eq!(
        numbers,
        (first..first + n as u64).collect::<Vec<_>>(),
        "{label}: frames in order"
    );
    assert!(
        seen.iter().all(|s| s.gpu_ms.is_some()),
        "{label}: every frame timed"
    );
    pending
        .into_iter()
        .map(|p| p.image(view.background).unwrap())
        .collect()
}

/// What each view looks like drawn alone.
fn drawn_alone(renderer: &mut SliceRenderer, view: &View, n: usize) -> Vec<RgbImage> {
    (0..n)
        .map(|k| {
            renderer.render(&orbit(view, k, n)).unwrap();
            renderer.read_back(view.background).unwrap()
        })
        .collect()
}

struct Case {
    label: &'static str,
    config: RenderConfig,
    shaded: bool,
    blend: Blend,
    outlines: bool,
}

fn cases() -> Vec<Case> {
    let base = RenderConfig::default();
    let case = |label, config| Case {
        label,
        config,
        shaded: false,
        blend: Blend::Composite,
        outlines: false,
    };
    vec![
        case(
            "marched, front to back, culled in waves",
            RenderConfig {
                compositing: Compositing::early(0.95, true),
                sampling: Sampling::PerBlock,
                ..base
            },
        ),
        case(
            "slices through a vertex ring a third of a frame",
            RenderConfig {
                drawing: Drawing::Slices,
                max_geometry_bytes: 48 << 10,
                ..base
            },
        ),
        case(
            "slices, early termination in slabs",
            RenderConfig {
                drawing: Drawing::Slices,
                compositing: Compositing::early(0.95, false),
                ..base
            },
        ),
        case(
            "object-aligned marched, back to front",
            RenderConfig {
                mode: Mode::ObjectAligned,
                ..base
            },
        ),
        Case {
            shaded: true,
            outlines: true,
            ..case("shaded, with outlines", base)
        },
        Case {
            blend: Blend::Max,
            ..case(
                "maximum intensity, resolved",
                RenderConfig {
                    blend: Blend::Max,
                    ..base
                },
            )
        },
        case(
            "2^{2N} tiles",
            RenderConfig {
                mode: Mode::ObjectAligned,
                drawing: Drawing::Slices,
                units: Units::Tiles2n {
                    log2: 4,
                    decimate: true,
                },
                ..base
            },
        ),
    ]
}

#[test]
fn frames_in_flight_draw_what_frames_drawn_alone_draw() {
    let volume = synthetic::from_spec("marschner-lobb:48").unwrap();
    for case in cases() {
        let mut view = view_from(&volume, "band", [0.4, -0.7, 0.5], [0.0, 0.0, 1.0], 96, 1.0);
        view.shading.enabled = case.shaded;
        view.blend = case.blend;
        with_gpu(256 << 20, |gpu| {
            let mut renderer = SliceRenderer::new(gpu, &volume, &view, case.config).unwrap();
            renderer.set_outlines(case.outlines).unwrap();
            let n = 6;
            let pipelined = drawn_in_flight(gpu, &mut renderer, &view, n, case.label);
            let alone = drawn_alone(&mut renderer, &view, n);
            for (k, (a, b)) in pipelined.iter().zip(&alone).enumerate() {
                let background = image::Rgb(view.background.map(|c| (c * 255.0).round() as u8));
                assert!(
                    a.pixels().any(|p| *p != background),
                    "{}: frame {k} is blank",
                    case.label
                );
                assert!(
                    a == b,
                    "{}: frame {k} differs from the view drawn alone",
                    case.label
                );
            }
        });
    }
}

/// A lower budget, then a new TF, while a frame is in flight: the re-plan frees blocks that
/// frame still samples (they wait on the deletion queue, charged) and makes the new plan's,
/// waiting for room rather than passing the budget. The frames after draw what a renderer made
/// for the new state draws, and the ledger's peak stays within the first budget.
#[test]
fn a_replan_while_a_frame_is_in_flight_waits_for_room() {
    let volume = synthetic::from_spec("marschner-lobb:64").unwrap();
    let view = view_from(&volume, "band", [0.3, 0.8, 0.5], [0.0, 0.0, 1.0], 96, 1.0);
    let config = RenderConfig {
        units: Units::blocks(4),
        sampling: Sampling::PerBlock,
        ..RenderConfig::default()
    };
    let (high, low) = (4 << 20, 600 << 10);
    let mut ramp = view.clone();
    ramp.tf = TransferFunction::preset("ramp").unwrap();
    let (after_budget, after_tf) = with_gpu(high, |gpu| {
        let mut renderer = SliceRenderer::new(gpu, &volume, &view, config).unwrap();
        renderer.draw(&view).unwrap();
        let before = gpu.memory_stats();
        renderer.set_budget(&volume, &view, low).unwrap();
        check_ledger(gpu, "after the re-plan");
        renderer.draw(&orbit(&view, 1, 6)).unwrap();
        // A pending image holds its readback buffer, the plan's one transient: it is taken
        // before the TF's staging needs the room.
        let first = renderer.read_back_later().unwrap();
        let first = first.image(view.background).unwrap();
        renderer.draw(&orbit(&view, 2, 6)).unwrap();
        renderer.set_transfer_function(&volume, &ramp).unwrap();
        renderer.draw(&orbit(&ramp, 3, 6)).unwrap();
        let second = renderer.read_back_later().unwrap();
        renderer.finish().unwrap();
        let stats = gpu.memory_stats();
        assert!(stats.peak <= high, "peak {} over {high}", stats.peak);
        assert!(stats.allocator_reserved_peak <= high);
        assert!(stats.budget == low && stats.held <= low);
        assert!(
            before.held > low,
            "the first plan ({} B) must not fit the second budget for this to test anything",
            before.held
        );
        (first, second.image(view.background).unwrap())
    });
    let fresh = |view: &View, k: usize| {
        with_gpu(low, |gpu| {
            let mut renderer = SliceRenderer::new(gpu, &volume, view, config).unwrap();
            renderer.render(&orbit(view, k, 6)).unwrap();
            renderer.read_back(view.background).unwrap()
        })
    };
    assert!(after_budget == fresh(&view, 1), "the re-planned frame");
    assert!(after_tf == fresh(&ramp, 3), "the frame after the TF change");
}

/// A renderer dropped with its frame in flight waits for nothing: everything it held is either
/// freed or queued, still charged, until the device is done; then the ledger is empty.
#[test]
fn a_renderer_dropped_in_flight_leaves_its_bytes_queued_and_charged() {
    let volume = synthetic::from_spec("marschner-lobb:48").unwrap();
    let view = view_from(&volume, "band", [0.3, 0.8, 0.5], [0.0, 0.0, 1.0], 128, 0.5);
    with_gpu(256 << 20, |gpu| {
        let mut renderer =
            SliceRenderer::new(gpu, &volume, &view, RenderConfig::default()).unwrap();
        let resident = gpu.memory_stats().held;
        renderer.draw(&view).unwrap();
        drop(renderer);
        let m = gpu.memory_stats();
        assert_eq!(
            m.held, m.queued_bytes,
            "what a dropped renderer held is queued (and still charged) or freed"
        );
        assert!(m.held <= resident);
        gpu.wait_idle().unwrap();
        let m = gpu.memory_stats();
        assert_eq!((m.held, m.queued_objects), (0, 0));
    });
}
