//! Proves the validation layer and the debug messenger are live on this machine: one deliberate
//! invalid call must reach the sink. Every other GPU test fails on any message.

use volslice::vk::{Gpu, GpuDesc};

#[test]
fn canary_reaches_the_sink() {
    let gpu = Gpu::new(&GpuDesc {
        validation: true,
        device: None,
        budget: 1 << 20,
        allocation_limit: None,
        window: None,
    })
    .expect("validation layer installed (vulkan-validationlayers)");
    assert!(gpu.validation_enabled());
    let sink = gpu.validation_sink();
    assert!(sink.messages().is_empty());
    let counted = volslice::vk::validation_message_count();
    gpu.provoke_validation_canary();
    // The process-wide count the binary exits non-zero on sees it too.
    assert!(volslice::vk::validation_message_count() > counted);
    let caught = sink.take();
    assert!(
        !caught.is_empty(),
        "the validation layer did not report the canary: is it live?"
    );
    assert!(
        caught
            .iter()
            .any(|m| m.id_name.contains("VUID") || m.text.contains("VUID")),
        "unexpected messages: {caught:?}"
    );
    drop(gpu);
    assert!(
        sink.messages().is_empty(),
        "teardown produced messages: {:?}",
        sink.messages()
    );
}
