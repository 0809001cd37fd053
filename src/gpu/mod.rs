//! The GPU batch engine: the model in WGSL (`shaders/`), fixed-step f32 RK4 through wgpu.
//!
//! [`GpuContext`] is created once (adapter, device, pipelines); [`GpuEngine`] runs batches as
//! many short dispatches of a chunk of steps each, with the state kept in storage buffers
//! between dispatches. One job per file: the shared structs, codes and bindings (`layout`), the
//! generated WGSL header (`shader`), adapter and pipelines (`context`), packing (`pack`), the
//! buffer pool (`buffers`), the llvmpipe loop budget (`budget`), sub-batches and dispatches
//! (`dispatch`), results to outcomes (`readback`), the debug entry point (`eval`), the
//! [`crate::batch::Engine`] itself (`engine`) and its spread over several adapters (`multi`).

mod budget;
mod buffers;
pub mod context;
mod dispatch;
mod engine;
mod eval;
pub mod layout;
mod multi;
mod pack;
pub mod peak;
mod readback;
pub mod shader;

pub use context::{list_adapters, ordered_adapters, AdapterSummary, GpuContext, GpuError};
pub use engine::{GpuConfig, GpuEngine};
pub use eval::RhsEval;
pub use layout::{ClearanceLayout, GpuDispatch, GpuInstance, GpuTracker, BINDINGS};
pub use multi::{adapter_of, MultiGpuEngine};
pub use shader::{kernel_source, shader_source, KernelFeatures, ShaderShape, SHADER_FILES};
