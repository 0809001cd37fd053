//! The GPU batch engine: the model in WGSL (`shaders/`), fixed-step f32 RK4 through wgpu.
//!
//! [`GpuContext`] is created once (adapter, device, pipelines); [`GpuEngine`] runs batches as
//! many short dispatches of a chunk of steps each, with the state kept in storage buffers
//! between dispatches.

pub mod context;
pub mod layout;
pub mod runner;

pub use context::{
    list_adapters, shader_source, AdapterSummary, GpuContext, GpuError, SHADER_FILES,
};
pub use layout::{GpuDispatch, GpuInstance, GpuTracker, KernelLayout};
pub use runner::{GpuConfig, GpuEngine, RhsEval};
