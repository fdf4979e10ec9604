//! Proves the validation layer and the debug messenger are live on this machine: a deliberate
//! invalid call (an error), a warning and a synchronization hazard must each reach the sink and
//! the process-wide count the binary exits non-zero on. Every other GPU test fails on any
//! message.

use volslice::residency::Category;
use volslice::vk::{
    BufferDesc, BufferLocation, BufferUsageFlags, Frame, Gpu, GpuDesc, ValidationMessage,
};

fn gpu() -> std::sync::Arc<Gpu> {
    let gpu = Gpu::new(&GpuDesc {
        validation: true,
        device: None,
        budget: 1 << 20,
        allocation_limit: None,
        window: None,
        faults: Default::default(),
    })
    .expect("validation layer installed (vulkan-validationlayers)");
    assert!(gpu.validation_enabled());
    gpu
}

/// Runs `provoke` and returns what reached the sink, checking the process-wide count rose.
fn caught(gpu: &Gpu, provoke: impl FnOnce()) -> Vec<ValidationMessage> {
    let sink = gpu.validation_sink();
    assert!(sink.messages().is_empty());
    let counted = volslice::vk::validation_message_count();
    provoke();
    assert!(
        volslice::vk::validation_message_count() > counted,
        "the process-wide count missed it"
    );
    sink.take()
}

fn has(messages: &[ValidationMessage], needle: &str) -> bool {
    messages
        .iter()
        .any(|m| m.id_name.contains(needle) || m.text.contains(needle))
}

#[test]
fn an_error_a_warning_and_a_sync_hazard_all_reach_the_sink() {
    let gpu = gpu();
    let sink = gpu.validation_sink();

    let errors = caught(&gpu, || gpu.provoke_validation_canary());
    assert!(has(&errors, "VUID"), "the canary error: {errors:?}");

    let warnings = caught(&gpu, || gpu.provoke_validation_warning());
    assert!(
        has(&warnings, "volslice-canary-warning"),
        "the canary warning: {warnings:?}"
    );

    let buffer = gpu
        .create_buffer(BufferDesc {
            size: 256,
            usage: BufferUsageFlags::TRANSFER_DST,
            location: BufferLocation::Upload,
            category: Category::Staging,
            name: "sync canary".into(),
        })
        .unwrap();
    let mut frame = Frame::new(&gpu).unwrap();
    let hazards = caught(&gpu, || {
        frame.begin().unwrap();
        frame.provoke_sync_hazard(&buffer);
        frame.submit_and_wait().unwrap();
    });
    assert!(
        has(&hazards, "SYNC-HAZARD-WRITE-AFTER-WRITE"),
        "the canary hazard: {hazards:?}"
    );
    drop(frame);
    drop(buffer);
    drop(gpu);
    assert!(
        sink.messages().is_empty(),
        "teardown produced messages: {:?}",
        sink.messages()
    );
}
