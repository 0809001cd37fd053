//! The GPU context, created once: adapter choice (`WGPU_BACKEND`, `WGPU_ADAPTER_NAME`, or an
//! explicit index or name), a device with the adapter's own limits, the bind group layout, and
//! compiled pipelines cached per batch shape.
//!
//! Adapters are numbered in one stable order (see [`ordered_adapters`]), the order
//! `prsm info --adapters` prints: identical cards have identical names, so only the index tells
//! them apart.

use super::layout::BINDINGS;
use super::shader::{kernel_source, ShaderShape};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Errors of the GPU path.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter was found at all.
    #[error("no GPU adapter found (backends {backends}): {reason}")]
    NoAdapter {
        /// Backends searched.
        backends: String,
        /// What wgpu said.
        reason: String,
    },
    /// An adapter was asked for by name and none matches.
    #[error("no GPU adapter matches `{name}`; available: {available}")]
    AdapterNotFound {
        /// The name asked for.
        name: String,
        /// The adapters found.
        available: String,
    },
    /// The device could not be created.
    #[error("requesting a device from `{adapter}` failed: {reason}")]
    Device {
        /// Adapter name.
        adapter: String,
        /// What wgpu said.
        reason: String,
    },
    /// Shader or pipeline creation failed.
    #[error("building the {what} pipeline failed: {reason}")]
    Pipeline {
        /// Which pipeline.
        what: String,
        /// The validation message.
        reason: String,
    },
    /// A buffer could not be read back or the device was lost.
    #[error("GPU readback failed: {0}")]
    Readback(String),
    /// One instance alone exceeds what a buffer may hold on this adapter.
    #[error("instance {index} needs {bytes} bytes in one buffer; the adapter allows {limit}")]
    TooLarge {
        /// Instance index in the batch.
        index: usize,
        /// Bytes needed.
        bytes: u64,
        /// The adapter's limit.
        limit: u64,
    },
}

// `error` and `peak` sit below `gpu` and hold the cause boxed: the conversions live here, on
// the side that knows both types.
impl From<GpuError> for crate::error::PrsmError {
    fn from(e: GpuError) -> Self {
        crate::error::PrsmError::Gpu(Box::new(e))
    }
}

impl From<GpuError> for crate::peak::PeakError {
    fn from(e: GpuError) -> Self {
        crate::peak::PeakError::Gpu(Box::new(e))
    }
}

/// What `prsm info` prints about one adapter.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AdapterSummary {
    /// Position in [`ordered_adapters`]: what `--adapter N` takes.
    pub index: usize,
    /// PCI bus id as the driver reports it (empty for software adapters and most GL drivers).
    pub pci_bus_id: String,
    /// Adapter name.
    pub name: String,
    /// Backend (vulkan, gl, …).
    pub backend: String,
    /// Device type (DiscreteGpu, Cpu, …).
    pub device_type: String,
    /// Driver and driver info.
    pub driver: String,
    /// max_storage_buffer_binding_size, bytes.
    pub max_storage_buffer_binding_size: u64,
    /// max_buffer_size, bytes.
    pub max_buffer_size: u64,
    /// max_compute_workgroups_per_dimension.
    pub max_workgroups_per_dimension: u32,
    /// max_compute_invocations_per_workgroup.
    pub max_invocations_per_workgroup: u32,
    /// max_storage_buffers_per_shader_stage.
    pub max_storage_buffers_per_stage: u32,
}

impl AdapterSummary {
    fn of(index: usize, a: &wgpu::Adapter) -> Self {
        let info = a.get_info();
        let l = a.limits();
        AdapterSummary {
            index,
            pci_bus_id: info.device_pci_bus_id.clone(),
            name: info.name.clone(),
            backend: format!("{:?}", info.backend).to_lowercase(),
            device_type: format!("{:?}", info.device_type),
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_string(),
            max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
            max_buffer_size: l.max_buffer_size,
            max_workgroups_per_dimension: l.max_compute_workgroups_per_dimension,
            max_invocations_per_workgroup: l.max_compute_invocations_per_workgroup,
            max_storage_buffers_per_stage: l.max_storage_buffers_per_shader_stage,
        }
    }
}

/// Backends to search: `WGPU_BACKEND` when set, else all.
fn backends() -> wgpu::Backends {
    wgpu::Backends::from_env().unwrap_or(wgpu::Backends::all())
}

fn new_instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = backends();
    desc.flags = wgpu::InstanceFlags::default().with_env();
    wgpu::Instance::new(desc)
}

/// Rank of a backend in the adapter order: the native APIs first, GL last.
fn backend_rank(b: wgpu::Backend) -> u8 {
    match b {
        wgpu::Backend::Vulkan => 0,
        wgpu::Backend::Metal => 1,
        wgpu::Backend::Dx12 => 2,
        wgpu::Backend::Gl => 3,
        _ => 4,
    }
}

/// The usable adapters on the backends `WGPU_BACKEND` allows, in the order that numbers them:
/// by backend (Vulkan, Metal, DX12, GL), then by PCI bus id (the order of `nvidia-smi` and of
/// `CUDA_DEVICE_ORDER=PCI_BUS_ID`), ties in the driver's enumeration order. The driver's own
/// order is not used alone because it may change between boots; the bus id does not.
pub fn ordered_adapters() -> Vec<wgpu::Adapter> {
    let inst = new_instance();
    let mut all: Vec<wgpu::Adapter> = pollster::block_on(inst.enumerate_adapters(backends()))
        .into_iter()
        .filter(usable)
        .collect();
    all.sort_by_cached_key(|a| {
        let i = a.get_info();
        (backend_rank(i.backend), i.device_pci_bus_id)
    });
    all
}

/// Every usable adapter wgpu finds on the backends `WGPU_BACKEND` allows, indexed as
/// [`ordered_adapters`].
pub fn list_adapters() -> Vec<AdapterSummary> {
    ordered_adapters()
        .iter()
        .enumerate()
        .map(|(i, a)| AdapterSummary::of(i, a))
        .collect()
}

/// One line per adapter, `[index] name (backend)`: what an error lists as available.
fn available(all: &[wgpu::Adapter]) -> String {
    if all.is_empty() {
        return "none".into();
    }
    all.iter()
        .enumerate()
        .map(|(k, a)| format!("[{k}] {} ({:?})", a.get_info().name, a.get_info().backend))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Compute needs a few storage buffers per stage; GL ES adapters without them are useless here.
fn usable(a: &wgpu::Adapter) -> bool {
    a.limits().max_storage_buffers_per_shader_stage >= 6
        && a.get_downlevel_capabilities()
            .flags
            .contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
}

/// wgpu's own choice on the allowed backends (`WGPU_POWER_PREF`, default high performance),
/// or the first usable adapter when that one lacks compute.
fn default_adapter() -> Result<wgpu::Adapter, GpuError> {
    let instance = new_instance();
    let opts = wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::from_env()
            .unwrap_or(wgpu::PowerPreference::HighPerformance),
        force_fallback_adapter: false,
        compatible_surface: None,
        apply_limit_buckets: false,
    };
    match pollster::block_on(instance.request_adapter(&opts)) {
        Ok(a) if usable(&a) => Ok(a),
        other => {
            // request_adapter may hand out an adapter without compute; take any usable one.
            let all = pollster::block_on(instance.enumerate_adapters(backends()));
            all.into_iter()
                .find(usable)
                .ok_or_else(|| GpuError::NoAdapter {
                    backends: format!("{:?}", backends()),
                    reason: match other {
                        Ok(a) => format!(
                            "`{}` has no compute shaders / storage buffers",
                            a.get_info().name
                        ),
                        Err(e) => e.to_string(),
                    },
                })
        }
    }
}

/// Compiled pipelines by kernel variant (R, T, workgroup size, clearance layout) and entry point.
type PipelineCache = HashMap<(ShaderShape, Entry), Arc<wgpu::ComputePipeline>>;

/// Entry points of the kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Entry {
    /// The chunked RK4 `step_chunk`.
    Step,
    /// The debug evaluation `eval_rhs`.
    Eval,
}

impl Entry {
    fn name(self) -> &'static str {
        match self {
            Entry::Step => "step_chunk",
            Entry::Eval => "eval_rhs",
        }
    }
}

/// Device, queue and pipelines, created once and shared.
#[derive(Debug)]
pub struct GpuContext {
    /// The adapter in use.
    pub adapter: wgpu::Adapter,
    /// Its device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What the adapter says about itself.
    pub info: wgpu::AdapterInfo,
    /// The limits requested (the adapter's own).
    pub limits: wgpu::Limits,
    /// Bind group layout shared by both entry points (group [`BIND_GROUP`](super::layout::BIND_GROUP), from [`BINDINGS`]).
    pub bind_layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    pipelines: Mutex<PipelineCache>,
}

impl GpuContext {
    /// Picks an adapter and creates the device. `name` overrides `WGPU_ADAPTER_NAME`: an index
    /// of [`ordered_adapters`] (digits only), else a case-insensitive part of the name (the
    /// lowest index that matches); without either, wgpu's default choice on the allowed
    /// backends.
    pub fn new(name: Option<&str>) -> Result<Self, GpuError> {
        let env_name = std::env::var("WGPU_ADAPTER_NAME")
            .ok()
            .filter(|s| !s.is_empty());
        let wanted = name.map(str::to_string).or(env_name);
        let adapter = match wanted {
            Some(w) => {
                let all = ordered_adapters();
                let names = available(&all);
                let found = match w.trim().parse::<usize>() {
                    Ok(k) => all.into_iter().nth(k),
                    Err(_) => {
                        let lw = w.to_lowercase();
                        all.into_iter()
                            .find(|a| a.get_info().name.to_lowercase().contains(&lw))
                    }
                };
                found.ok_or_else(|| GpuError::AdapterNotFound {
                    name: w.clone(),
                    available: names,
                })?
            }
            None => default_adapter()?,
        };
        Self::on(adapter)
    }

    /// A context on every adapter of [`ordered_adapters`], in that order (`--adapter all`).
    pub fn all() -> Result<Vec<Self>, GpuError> {
        let all = ordered_adapters();
        if all.is_empty() {
            return Err(GpuError::NoAdapter {
                backends: format!("{:?}", backends()),
                reason: "no adapter with compute shaders and storage buffers".into(),
            });
        }
        all.into_iter().map(Self::on).collect()
    }

    /// Creates the device, layouts and pipeline cache on `adapter`.
    pub fn on(adapter: wgpu::Adapter) -> Result<Self, GpuError> {
        let info = adapter.get_info();
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("prsm"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::Device {
            adapter: info.name.clone(),
            reason: e.to_string(),
        })?;
        let entries: Vec<wgpu::BindGroupLayoutEntry> = BINDINGS
            .iter()
            .map(|b| wgpu::BindGroupLayoutEntry {
                binding: b.binding,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: b.access.binding_type(),
                count: None,
            })
            .collect();
        let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("prsm rk4"),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("prsm rk4"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        Ok(GpuContext {
            adapter,
            device,
            queue,
            info,
            limits,
            bind_layout,
            pipeline_layout,
            pipelines: Mutex::new(HashMap::new()),
        })
    }

    /// One line naming the adapter.
    pub fn describe(&self) -> String {
        let i = &self.info;
        format!(
            "{} ({:?}, {:?}, {} {})",
            i.name, i.backend, i.device_type, i.driver, i.driver_info
        )
        .replace("  ", " ")
    }

    /// The pipeline of `entry` for the kernel variant `shape` (strides, workgroup size,
    /// clearance layout), compiled on first use (software adapters take seconds for a large
    /// unrolled kernel).
    pub fn pipeline(
        &self,
        entry: Entry,
        shape: ShaderShape,
    ) -> Result<Arc<wgpu::ComputePipeline>, GpuError> {
        let key = (shape, entry);
        if let Some(p) = self
            .pipelines
            .lock()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .get(&key)
        {
            return Ok(p.clone());
        }
        let what = format!(
            "{} R={} T={} WG={} ({} clearances)",
            entry.name(),
            shape.rollers,
            shape.threads,
            shape.workgroup,
            shape.clearances
        );
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("prsm model+rk4"),
                source: wgpu::ShaderSource::Wgsl(kernel_source(shape).into()),
            });
        let pipe = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry.name()),
                layout: Some(&self.pipeline_layout),
                module: &module,
                entry_point: Some(entry.name()),
                compilation_options: Default::default(),
                cache: None,
            });
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Pipeline {
                what,
                reason: err.to_string(),
            });
        }
        let p = Arc::new(pipe);
        self.pipelines
            .lock()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .insert(key, p.clone());
        Ok(p)
    }
}
