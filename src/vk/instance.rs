//! The Vulkan loader and instance, the validation layer, and the debug messenger whose
//! `ValidationSink` collects every warning and error so that a test can fail on any.

use super::error::GpuError;
use ash::vk;
use std::ffi::{c_void, CStr};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Validation warnings and errors this process has seen, over every device it opened.
static SERIOUS_MESSAGES: AtomicU64 = AtomicU64::new(0);

/// How many validation warnings and errors this process has seen: the binary exits non-zero
/// when there were any, whatever `RUST_LOG` says.
pub fn validation_message_count() -> u64 {
    SERIOUS_MESSAGES.load(Ordering::Relaxed)
}

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// One message from the validation layer or the driver, copied out of the callback.
#[derive(Clone, Debug)]
pub struct ValidationMessage {
    pub severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    pub kind: vk::DebugUtilsMessageTypeFlagsEXT,
    pub id_name: String,
    pub text: String,
}

impl std::fmt::Display for ValidationMessage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "[{:?} {:?}] {}: {}",
            self.severity, self.kind, self.id_name, self.text
        )
    }
}

/// Collects WARNING and ERROR messages. Shared as an `Arc`; the instance keeps one clone until
/// after `vkDestroyInstance`, so messages from teardown (leaked objects) are caught too.
#[derive(Debug, Default)]
pub struct ValidationSink {
    messages: Mutex<Vec<ValidationMessage>>,
}

impl ValidationSink {
    fn record(&self, message: ValidationMessage) {
        if let Ok(mut messages) = self.messages.lock() {
            messages.push(message);
        }
    }

    /// Every warning and error so far.
    pub fn messages(&self) -> Vec<ValidationMessage> {
        self.messages.lock().map(|m| m.clone()).unwrap_or_default()
    }

    /// Removes and returns every message so far.
    pub fn take(&self) -> Vec<ValidationMessage> {
        self.messages
            .lock()
            .map(|mut m| std::mem::take(&mut *m))
            .unwrap_or_default()
    }
}

unsafe extern "system" fn on_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    kind: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    if std::thread::panicking() || data.is_null() || user.is_null() {
        return vk::FALSE;
    }
    // SAFETY: `user` is `Arc::as_ptr` of the sink that `Instance` holds until after
    // vkDestroyInstance returns, so it outlives every callback.
    let sink = unsafe { &*user.cast::<ValidationSink>() };
    // SAFETY: the loader guarantees `data` is valid for the duration of the callback.
    let data = unsafe { &*data };
    let text = |ptr: *const std::ffi::c_char| {
        if ptr.is_null() {
            String::new()
        } else {
            // SAFETY: non-null strings in the callback data are NUL-terminated and live for the call.
            unsafe { CStr::from_ptr(ptr) }
                .to_string_lossy()
                .into_owned()
        }
    };
    let message = ValidationMessage {
        severity,
        kind,
        id_name: text(data.p_message_id_name),
        text: text(data.p_message),
    };
    let serious = severity.intersects(
        vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
            | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
    );
    if serious {
        // Printed whatever the log level, so that no setting hides a validation message.
        eprintln!("vulkan: {message}");
        SERIOUS_MESSAGES.fetch_add(1, Ordering::Relaxed);
        sink.record(message);
    } else {
        log::debug!("vulkan: {message}");
    }
    vk::FALSE
}

/// The loader, the instance, and (with validation) the messenger. Dropped last of all Vulkan
/// objects: `Gpu` owns it and destroys its device first.
pub struct Instance {
    // The loaded libvulkan: it must outlive every handle made through it.
    pub(crate) entry: ash::Entry,
    pub(crate) raw: ash::Instance,
    pub(crate) debug_utils: Option<ash::ext::debug_utils::Instance>,
    messenger: vk::DebugUtilsMessengerEXT,
    sink: Arc<ValidationSink>,
    pub(crate) validation: bool,
}

/// Whether the validation layer is there when asked for; whether VK_EXT_debug_utils is.
fn probe(entry: &ash::Entry, validation: bool) -> Result<bool, GpuError> {
    // SAFETY: `entry` holds a loaded library.
    let layers = unsafe { entry.enumerate_instance_layer_properties() }
        .map_err(GpuError::vk("vkEnumerateInstanceLayerProperties"))?;
    let has_layer = layers
        .iter()
        .any(|l| l.layer_name_as_c_str().ok() == Some(VALIDATION_LAYER));
    if validation && !has_layer {
        return Err(GpuError::NoValidationLayer);
    }
    // SAFETY: as above; no layer name is passed.
    let extensions = unsafe { entry.enumerate_instance_extension_properties(None) }
        .map_err(GpuError::vk("vkEnumerateInstanceExtensionProperties"))?;
    let has_debug_utils = extensions
        .iter()
        .any(|e| e.extension_name_as_c_str().ok() == Some(ash::ext::debug_utils::NAME));
    Ok(has_debug_utils)
}

/// Warnings, errors and infos of every type, to `sink`.
fn messenger_info(sink: &Arc<ValidationSink>) -> vk::DebugUtilsMessengerCreateInfoEXT<'static> {
    vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(
            vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                | vk::DebugUtilsMessageSeverityFlagsEXT::INFO,
        )
        .message_type(
            vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
        )
        .pfn_user_callback(Some(on_message))
        .user_data(Arc::as_ptr(sink).cast_mut().cast())
}

impl Instance {
    /// `extensions`: further instance extensions (those a window surface needs).
    pub fn new(
        validation: bool,
        extra_extensions: &[*const std::ffi::c_char],
    ) -> Result<Instance, GpuError> {
        // SAFETY: loading the system's libvulkan runs its initialisers; nothing else is loaded
        // under the same name by this process.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| GpuError::NoLoader(e.to_string()))?;

        let has_debug_utils = probe(&entry, validation)?;
        let app = vk::ApplicationInfo::default()
            .application_name(c"volslice")
            .application_version(1)
            .engine_name(c"volslice")
            .api_version(vk::API_VERSION_1_2);
        let layer_names = if validation {
            vec![VALIDATION_LAYER.as_ptr()]
        } else {
            vec![]
        };
        let mut extension_names: Vec<*const std::ffi::c_char> = extra_extensions.to_vec();
        if has_debug_utils || validation {
            extension_names.push(ash::ext::debug_utils::NAME.as_ptr());
        }
        let sink = Arc::new(ValidationSink::default());
        let mut messenger_info = messenger_info(&sink);
        let enabled_features = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
        let mut features =
            vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled_features);
        let mut info = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layer_names)
            .enabled_extension_names(&extension_names);
        if validation {
            // Chained so that messages from vkCreateInstance / vkDestroyInstance are caught too.
            info = info.push_next(&mut messenger_info).push_next(&mut features);
        }
        // SAFETY: every pointer in `info` borrows locals that outlive the call.
        let raw = unsafe { entry.create_instance(&info, None) }.map_err(|result| {
            if result == vk::Result::ERROR_INCOMPATIBLE_DRIVER {
                GpuError::NoDevice
            } else {
                GpuError::Vulkan {
                    call: "vkCreateInstance",
                    result,
                }
            }
        })?;
        let debug_utils = (has_debug_utils || validation)
            .then(|| ash::ext::debug_utils::Instance::new(&entry, &raw));
        let mut messenger = vk::DebugUtilsMessengerEXT::null();
        if let (true, Some(du)) = (validation, &debug_utils) {
            let info = vk::DebugUtilsMessengerCreateInfoEXT {
                p_next: std::ptr::null(),
                ..messenger_info
            };
            // SAFETY: the instance is alive and the sink behind `user_data` outlives the messenger.
            match unsafe { du.create_debug_utils_messenger(&info, None) } {
                Ok(m) => messenger = m,
                Err(result) => {
                    // SAFETY: nothing was created from `raw` yet.
                    unsafe { raw.destroy_instance(None) };
                    return Err(GpuError::Vulkan {
                        call: "vkCreateDebugUtilsMessengerEXT",
                        result,
                    });
                }
            }
        }
        Ok(Instance {
            entry,
            raw,
            debug_utils,
            messenger,
            sink,
            validation,
        })
    }

    pub fn sink(&self) -> Arc<ValidationSink> {
        self.sink.clone()
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if let Some(du) = &self.debug_utils {
            if self.messenger != vk::DebugUtilsMessengerEXT::null() {
                // SAFETY: the messenger was made from this instance and is destroyed once.
                unsafe { du.destroy_debug_utils_messenger(self.messenger, None) };
            }
        }
        // SAFETY: every child object (the device) was destroyed by `Gpu::drop` before this.
        unsafe { self.raw.destroy_instance(None) };
    }
}
