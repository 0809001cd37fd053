//! The GPU boundary: the WGSL kernel through wgpu on a real or software adapter (lavapipe, llvmpipe), its layouts, devices, interrupts and the measured peak.
//!
//! One test binary per boundary, not one per file: each links the whole library, and 40 of
//! them made the first `cargo test --release` mostly linking (README, "Building"). The files
//! stay in tests/ and are modules here; `cargo test --release --test gpu FILE::` runs one.

#[path = "../common/mod.rs"]
mod common;
#[path = "../gpu_support/mod.rs"]
mod gpu_support;

#[path = "../gpu.rs"]
mod gpu;
#[path = "../gpu_clearances.rs"]
mod gpu_clearances;
#[path = "../gpu_devices.rs"]
mod gpu_devices;
#[path = "../gpu_interrupt.rs"]
mod gpu_interrupt;
#[path = "../gpu_layout.rs"]
mod gpu_layout;
#[path = "../gpu_multi.rs"]
mod gpu_multi;
#[path = "../peak.rs"]
mod peak;
