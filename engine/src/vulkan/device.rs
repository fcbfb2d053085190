//! Instance, validation messenger, device selection, queue and allocator.

use crate::error::{vk_call, EngineError};
use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use std::ffi::{c_void, CStr, CString};
use std::sync::{Arc, Mutex};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// Whether to run under the Khronos validation layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Validation {
    /// No layer.
    #[default]
    Off,
    /// Enable the layer; fail to create the device if it is missing.
    Required,
}

/// The device limits that shape batches, and identification.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceInfo {
    /// `deviceName`.
    pub name: String,
    /// Device type (`CPU` for lavapipe).
    pub device_type: String,
    /// Whether the device is a CPU implementation (lavapipe, SwiftShader):
    /// it computes on the cores the CPU route uses.
    pub is_cpu: bool,
    /// Vulkan API version as `major.minor.patch`.
    pub api_version: String,
    /// Driver version as the driver reports it.
    pub driver_version: u32,
    /// `maxStorageBufferRange` in bytes.
    pub max_storage_buffer_range: u64,
    /// `maxComputeWorkGroupCount[0]`.
    pub max_workgroup_count_x: u32,
    /// `minStorageBufferOffsetAlignment` in bytes.
    pub storage_offset_alignment: u64,
    /// `maxPushConstantsSize` in bytes.
    pub max_push_constants: u32,
    /// Nanoseconds per timestamp tick, when the queue supports timestamps.
    pub timestamp_period_ns: Option<f32>,
    /// Whether one memory type is both device-local and host-visible, so
    /// mapped buffers are read by the kernels with no staging copy.
    pub unified_memory: bool,
    /// Whether the validation layer is on.
    pub validation: bool,
    /// Whether `scalarBlockLayout` is enabled (when the device has it):
    /// shaders built with the scalar block layout run only then.
    pub scalar_block_layout: bool,
    /// `vendorID`, `deviceID` and `pipelineCacheUUID`: which saved
    /// pipeline caches this device can read.
    pub cache_identity: CacheIdentity,
}

/// What a Vulkan pipeline cache blob must match to be read back
/// (`VkPipelineCacheHeaderVersionOne`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CacheIdentity {
    /// `vendorID`.
    pub vendor_id: u32,
    /// `deviceID`.
    pub device_id: u32,
    /// `pipelineCacheUUID`.
    pub uuid: [u8; 16],
}

/// Validation messages collected by the debug messenger.
pub(crate) type MessageLog = Arc<Mutex<Vec<String>>>;

/// An open Vulkan device with one compute queue. Owns everything below it.
pub(crate) struct Device {
    pub(crate) entry: ash::Entry,
    pub(crate) instance: ash::Instance,
    pub(crate) raw: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) queue_family: u32,
    pub(crate) allocator: Mutex<Option<Allocator>>,
    pub(crate) debug: Option<DebugUtils>,
    pub(crate) info: DeviceInfo,
    messages: MessageLog,
}

pub(crate) struct DebugUtils {
    instance: ash::ext::debug_utils::Instance,
    messenger: vk::DebugUtilsMessengerEXT,
    pub(crate) device: ash::ext::debug_utils::Device,
}

unsafe extern "system" fn on_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    // SAFETY: `user` is the `Mutex` owned by the `Device` that outlives the
    // messenger; `data` is valid for the duration of the callback.
    let (log, data) = unsafe { (&*(user as *const Mutex<Vec<String>>), &*data) };
    let text = if data.p_message.is_null() {
        String::from("(no message)")
    } else {
        // SAFETY: the layer passes a NUL-terminated string.
        unsafe { CStr::from_ptr(data.p_message) }
            .to_string_lossy()
            .into_owned()
    };
    if let Ok(mut log) = log.lock() {
        log.push(format!("{severity:?}: {text}"));
    }
    vk::FALSE
}

impl Device {
    /// Opens the first Vulkan 1.2+ device with a compute queue, or the one
    /// whose name contains `filter` (e.g. from `CROQUIS_DEVICE`).
    pub(crate) fn open(validation: Validation, filter: Option<&str>) -> Result<Self, EngineError> {
        // SAFETY: loading the system Vulkan loader.
        let entry =
            unsafe { ash::Entry::load() }.map_err(|e| EngineError::Loader(e.to_string()))?;
        let messages: MessageLog = Arc::default();
        let validate = validation == Validation::Required;
        // SAFETY: plain queries on a loaded entry.
        let layers = vk_call("vkEnumerateInstanceLayerProperties", unsafe {
            entry.enumerate_instance_layer_properties()
        })?;
        let has_layer = layers
            .iter()
            .any(|l| l.layer_name_as_c_str() == Ok(VALIDATION_LAYER));
        if validate && !has_layer {
            return Err(EngineError::NoValidationLayer);
        }
        let exts = vk_call("vkEnumerateInstanceExtensionProperties", unsafe {
            entry.enumerate_instance_extension_properties(None)
        })?;
        let has_debug = exts
            .iter()
            .any(|e| e.extension_name_as_c_str() == Ok(ash::ext::debug_utils::NAME));
        let layer_ptrs = if validate {
            vec![VALIDATION_LAYER.as_ptr()]
        } else {
            vec![]
        };
        let ext_ptrs = if has_debug {
            vec![ash::ext::debug_utils::NAME.as_ptr()]
        } else {
            vec![]
        };
        let app = vk::ApplicationInfo::default()
            .application_name(c"croquis")
            .api_version(vk::API_VERSION_1_2);
        let create = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layer_ptrs)
            .enabled_extension_names(&ext_ptrs);
        // SAFETY: the create info points at live locals.
        let instance = vk_call("vkCreateInstance", unsafe {
            entry.create_instance(&create, None)
        })?;
        // A clone: on failure the loader must stay loaded (`entry` here)
        // until the instance is destroyed, or the destroy call jumps into
        // an unloaded library.
        match Self::open_device(
            entry.clone(),
            instance,
            validate,
            has_debug,
            messages,
            filter,
        ) {
            Ok(d) => Ok(d),
            Err(failed) => {
                let (instance, e) = *failed;
                // SAFETY: nothing was created from the instance that
                // survives, and `entry` still holds the loader.
                unsafe { instance.destroy_instance(None) };
                drop(entry);
                Err(e)
            }
        }
    }

    fn open_device(
        entry: ash::Entry,
        instance: ash::Instance,
        validate: bool,
        has_debug: bool,
        messages: MessageLog,
        filter: Option<&str>,
    ) -> Result<Self, Box<(ash::Instance, EngineError)>> {
        let messenger = if has_debug {
            let dbg = ash::ext::debug_utils::Instance::new(&entry, &instance);
            let info = vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(
                    vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                        | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
                )
                .message_type(
                    vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                        | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE
                        | vk::DebugUtilsMessageTypeFlagsEXT::GENERAL,
                )
                .pfn_user_callback(Some(on_message))
                .user_data(Arc::as_ptr(&messages) as *mut c_void);
            // SAFETY: `messages` lives in the Device, destroyed after the messenger.
            match unsafe { dbg.create_debug_utils_messenger(&info, None) } {
                Ok(m) => Some((dbg, m)),
                Err(result) => {
                    return Err(Box::new((
                        instance,
                        EngineError::Vulkan {
                            call: "vkCreateDebugUtilsMessengerEXT",
                            result,
                        },
                    )))
                }
            }
        } else {
            None
        };
        let destroy_messenger =
            |m: &Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>| {
                if let Some((dbg, m)) = m {
                    // SAFETY: created above, not used after this.
                    unsafe { dbg.destroy_debug_utils_messenger(*m, None) };
                }
            };
        let picked = match pick_physical(&instance, filter) {
            Ok(p) => p,
            Err(e) => {
                destroy_messenger(&messenger);
                return Err(Box::new((instance, e)));
            }
        };
        let (physical, queue_family) = picked;
        let priorities = [1.0f32];
        let queue_info = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        // The scalar block layout lets the FABRIK variants read a row's
        // position as one vec3 (lavapipe: a tenth of the kernel's time);
        // enabled whenever the device has it.
        let mut has12 = vk::PhysicalDeviceVulkan12Features::default();
        let mut has = vk::PhysicalDeviceFeatures2::default().push_next(&mut has12);
        // SAFETY: a plain query on a live physical device of a 1.2+ instance.
        unsafe { instance.get_physical_device_features2(physical, &mut has) };
        let scalar = has12.scalar_block_layout == vk::TRUE;
        let mut enable12 =
            vk::PhysicalDeviceVulkan12Features::default().scalar_block_layout(scalar);
        let create = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queue_info)
            .push_next(&mut enable12);
        // SAFETY: physical device and create info are valid.
        let raw = match unsafe { instance.create_device(physical, &create, None) } {
            Ok(d) => d,
            Err(result) => {
                destroy_messenger(&messenger);
                return Err(Box::new((
                    instance,
                    EngineError::Vulkan {
                        call: "vkCreateDevice",
                        result,
                    },
                )));
            }
        };
        // SAFETY: family and index 0 exist by construction.
        let queue = unsafe { raw.get_device_queue(queue_family, 0) };
        let info = describe(&instance, physical, queue_family, validate, scalar);
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: raw.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        });
        let allocator = match allocator {
            Ok(a) => a,
            Err(source) => {
                // SAFETY: nothing was created from the device yet.
                unsafe { raw.destroy_device(None) };
                destroy_messenger(&messenger);
                return Err(Box::new((
                    instance,
                    EngineError::Allocation {
                        name: "allocator".into(),
                        source,
                    },
                )));
            }
        };
        let debug = messenger.map(|(dbg, messenger)| DebugUtils {
            device: ash::ext::debug_utils::Device::new(&instance, &raw),
            instance: dbg,
            messenger,
        });
        Ok(Self {
            entry,
            instance,
            raw,
            queue,
            queue_family,
            allocator: Mutex::new(Some(allocator)),
            debug,
            info,
            messages,
        })
    }

    /// Limits and identification of the open device.
    pub(crate) fn info(&self) -> &DeviceInfo {
        &self.info
    }

    /// Lowers the storage range batches are split against (never below 256
    /// bytes, never above the device limit).
    pub(crate) fn cap_storage_range(&mut self, cap: u64) {
        let limit = &mut self.info.max_storage_buffer_range;
        *limit = (*limit).min(cap.max(256));
    }

    /// Takes the validation messages reported so far.
    pub(crate) fn take_messages(&self) -> Vec<String> {
        self.messages
            .lock()
            .map(|mut m| std::mem::take(&mut *m))
            .unwrap_or_default()
    }

    /// Names a Vulkan object for validation messages and debuggers.
    pub(crate) fn name<H: vk::Handle>(&self, handle: H, name: &str) {
        let (Some(debug), Ok(name)) = (&self.debug, CString::new(name)) else {
            return;
        };
        let info = vk::DebugUtilsObjectNameInfoEXT::default()
            .object_handle(handle)
            .object_name(&name);
        // SAFETY: the handle belongs to this device. Naming is best effort.
        let _ = unsafe { debug.device.set_debug_utils_object_name(&info) };
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: owners of buffers and pipelines are dropped before the
        // device (they hold an `Arc<Device>`); wait, then destroy in reverse.
        unsafe {
            let _ = self.raw.device_wait_idle();
            if let Ok(mut a) = self.allocator.lock() {
                a.take();
            }
            self.raw.destroy_device(None);
            if let Some(d) = &self.debug {
                d.instance.destroy_debug_utils_messenger(d.messenger, None);
            }
            self.instance.destroy_instance(None);
        }
        let _ = &self.entry;
    }
}

fn pick_physical(
    instance: &ash::Instance,
    filter: Option<&str>,
) -> Result<(vk::PhysicalDevice, u32), EngineError> {
    // SAFETY: plain queries on a live instance.
    let devices = vk_call("vkEnumeratePhysicalDevices", unsafe {
        instance.enumerate_physical_devices()
    })?;
    let mut seen = Vec::new();
    for pd in devices {
        // SAFETY: as above.
        let props = unsafe { instance.get_physical_device_properties(pd) };
        let name = props
            .device_name_as_c_str()
            .map(|c| c.to_string_lossy().into_owned())
            .unwrap_or_default();
        seen.push(name.clone());
        if vk::api_version_major(props.api_version) == 1
            && vk::api_version_minor(props.api_version) < 2
        {
            continue;
        }
        if filter.is_some_and(|f| !name.to_lowercase().contains(&f.to_lowercase())) {
            continue;
        }
        // SAFETY: as above.
        let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
        if let Some(i) = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE))
        {
            return Ok((pd, i as u32));
        }
    }
    Err(EngineError::NoDevice(match filter {
        Some(f) => format!(
            "none of {seen:?} matches CROQUIS_DEVICE={f:?} with Vulkan 1.2 and a compute queue"
        ),
        None if seen.is_empty() => {
            "the loader found no device (is mesa-vulkan-drivers installed?)".into()
        }
        None => format!("none of {seen:?} has Vulkan 1.2 and a compute queue"),
    }))
}

fn describe(
    instance: &ash::Instance,
    pd: vk::PhysicalDevice,
    family: u32,
    validation: bool,
    scalar_block_layout: bool,
) -> DeviceInfo {
    // SAFETY: plain queries on a live instance.
    let (props, mem, families) = unsafe {
        (
            instance.get_physical_device_properties(pd),
            instance.get_physical_device_memory_properties(pd),
            instance.get_physical_device_queue_family_properties(pd),
        )
    };
    let l = &props.limits;
    let ts_bits = families
        .get(family as usize)
        .map_or(0, |f| f.timestamp_valid_bits);
    let unified = mem.memory_types_as_slice().iter().any(|t| {
        t.property_flags
            .contains(vk::MemoryPropertyFlags::DEVICE_LOCAL | vk::MemoryPropertyFlags::HOST_VISIBLE)
    });
    let v = props.api_version;
    DeviceInfo {
        name: props
            .device_name_as_c_str()
            .map(|c| c.to_string_lossy().into_owned())
            .unwrap_or_default(),
        device_type: format!("{:?}", props.device_type),
        is_cpu: props.device_type == vk::PhysicalDeviceType::CPU,
        api_version: format!(
            "{}.{}.{}",
            vk::api_version_major(v),
            vk::api_version_minor(v),
            vk::api_version_patch(v)
        ),
        driver_version: props.driver_version,
        max_storage_buffer_range: u64::from(l.max_storage_buffer_range),
        max_workgroup_count_x: l.max_compute_work_group_count[0],
        storage_offset_alignment: l.min_storage_buffer_offset_alignment.max(4),
        max_push_constants: l.max_push_constants_size,
        timestamp_period_ns: (ts_bits > 0 && l.timestamp_compute_and_graphics == vk::TRUE)
            .then_some(l.timestamp_period),
        unified_memory: unified,
        validation,
        scalar_block_layout,
        cache_identity: CacheIdentity {
            vendor_id: props.vendor_id,
            device_id: props.device_id,
            uuid: props.pipeline_cache_uuid,
        },
    }
}
