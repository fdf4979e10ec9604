//! Device faults (issue 14), simulated in the vk layer where a driver would report them: the
//! driver refusing memory the ledger allowed, and the device lost. Each is an error that says
//! what happened (naming the allocation and the budget for memory), nothing stays allocated
//! after it, and the validation layer sees every object freed.

mod common;

use common::{view_from, with_gpu_desc};
use volslice::config::*;
use volslice::render::SliceRenderer;
use volslice::vk::{Faults, GpuDesc};
use volslice::volume::synthetic;

fn desc(faults: Faults) -> GpuDesc {
    GpuDesc {
        validation: true,
        device: None,
        budget: 256 << 20,
        allocation_limit: None,
        window: None,
        faults,
    }
}

#[test]
fn the_driver_refusing_memory_is_named_and_leaks_nothing() {
    let volume = synthetic::from_spec("marschner-lobb:48").unwrap();
    let view = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 64, 1.0);
    let mut refused = 0;
    // Fail the first allocation, a few in, and late among the blocks.
    for after in [0, 3, 6, 12, 40] {
        let faults = Faults {
            out_of_memory_after: Some(after),
            ..Faults::default()
        };
        with_gpu_desc(desc(faults), |gpu| {
            let made = SliceRenderer::new(gpu, &volume, &view, RenderConfig::default())
                .and_then(|mut r| r.render(&view).map(|_| ()));
            if let Err(e) = made {
                let text = e.to_string();
                println!("after {after} allocations: {text}");
                assert!(
                    text.contains("ran out of device memory making")
                        && text.contains("budget of 268435456 bytes"),
                    "{text}"
                );
                refused += 1;
            }
            // What the failed renderer submitted stays charged on the deletion queue until the
            // device is done with it (two frames in flight): nothing may be left once it is.
            gpu.wait_idle().expect("the device finishes its work");
            let m = gpu.memory_stats();
            assert_eq!(
                (m.held, m.allocator_reserved),
                (0, 0),
                "after {after}: left allocated"
            );
        });
    }
    assert!(refused >= 4, "only {refused} of 5 runs met the fault");
}

#[test]
fn a_lost_device_ends_with_a_clear_error() {
    let volume = synthetic::from_spec("marschner-lobb:32").unwrap();
    let view = view_from(&volume, "ramp", [0.6, -0.7, 0.4], [0.0, 0.0, 1.0], 64, 1.0);
    for after in [0, 2, 20] {
        let faults = Faults {
            device_lost_after: Some(after),
            ..Faults::default()
        };
        with_gpu_desc(desc(faults), |gpu| {
            let lost = SliceRenderer::new(gpu, &volume, &view, RenderConfig::default())
                .and_then(|mut r| {
                    for _ in 0..40 {
                        r.render(&view)?;
                    }
                    Ok(())
                })
                .expect_err("a lost device must surface");
            let text = lost.to_string();
            println!("after {after} submissions: {text}");
            assert!(text.contains("the device was lost"), "{text}");
            assert_eq!(gpu.memory_stats().held, 0);
        });
    }
}
