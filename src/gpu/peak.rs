//! The adapter's measured f32 FMA peak: shaders/peak.wgsl on the context's device, with its own
//! bind group layout and pipeline (the model's are untouched).
//!
//! The kernel is timed over several dispatches after a warm-up that also calibrates the work per
//! invocation; its per-invocation sums are read back and checked exactly (see the shader).

use super::context::{GpuContext, GpuError};
use crate::peak::Check;
use std::time::Instant;

/// The shader's source.
pub const PEAK_SHADER: &str = include_str!("../../shaders/peak.wgsl");
/// Workgroup size of the shader (`@workgroup_size(64)`).
const WORKGROUP: u32 = 64;
/// Scalar chains per invocation (four vec4).
const CHAINS: u64 = 16;
/// Updates per chain per loop iteration (written out in the shader).
const UNROLL: u64 = 8;
/// Flops of one update (an FMA counts 2).
const FLOPS_PER_UPDATE: u64 = 2;
/// Most loop iterations per invocation: 8 × 4096 = 32768 updates keep every chain exact in f32
/// (see the shader) and the loop far below gallivm's 65535-iteration limit.
pub const MAX_ITERS: u32 = 4096;
/// Fewest loop iterations per invocation (the calibration's start).
const MIN_ITERS: u32 = 16;
/// Workgroups per dispatch on a GPU: 2²⁰ invocations, about four waves on the largest GPUs (an
/// H100 holds about 2.7 × 10⁵ resident invocations), so the last wave's tail is a small part.
const WORKGROUPS: u32 = 16_384;
/// Workgroups per dispatch on a CPU-type adapter (llvmpipe, lavapipe): 2¹⁴ invocations, still
/// many per core, so that the calibration reaches a few hundred iterations per invocation (with
/// 2¹⁸ it stopped at 16 on lavapipe; 27–44 GFLOP/s then against 39–50 now, back to back on a
/// loaded machine).
const WORKGROUPS_CPU: u32 = 256;
/// Shortest calibration dispatch, s: long enough to time against the submission overhead.
const CALIBRATION_SECONDS: f64 = 0.02;
/// Most dispatches in the timed run.
const MAX_DISPATCHES: u64 = 10_000;
/// Recurrence multiplier (the shader's `a`).
const A: f32 = 1.0;
/// Recurrence addend, 2⁻¹² (the shader's `b`).
const B: f32 = 1.0 / 4096.0;
/// Spacing of the chains' starting values (the shader's `spacing`).
const SPACING: f32 = 1.0 / 16.0;
/// Relative tolerance of the check: the sums are exact in f32 (see the shader); this only admits
/// an adapter whose FMA is not correctly rounded by a unit in the last place.
const CHECK_TOL: f64 = 1e-6;

/// Uniform of the shader (`PeakParams`).
#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct PeakParams {
    a: f32,
    b: f32,
    spacing: f32,
    iters: u32,
    row: u32,
    count: u32,
    _pad: [u32; 2],
}

/// The measured peak of one adapter.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GpuPeak {
    /// The adapter ([`GpuContext::describe`]).
    pub adapter: String,
    /// Invocations per dispatch.
    pub invocations: u64,
    /// Loop iterations per invocation.
    pub iterations: u32,
    /// Dispatches timed.
    pub dispatches: u64,
    /// Wall time of the timed dispatches, submission to completion, s.
    pub seconds: f64,
    /// Achieved f32 throughput, GFLOP/s (an FMA counts 2).
    pub gflops: f64,
    /// The check of the last dispatch's sums (all of them, the worst one reported).
    pub check: Check,
}

/// What each invocation must write after `iters` iterations: Σₖ (k/16 + 8 iters b), k < 16.
fn expected_sum(iters: u32) -> f64 {
    let n = UNROLL as f64 * f64::from(iters);
    (0..CHAINS)
        .map(|k| k as f64 * f64::from(SPACING) + n * f64::from(B))
        .sum()
}

/// The pipeline, buffers and bind group of the peak kernel on one device.
struct PeakKernel<'a> {
    ctx: &'a GpuContext,
    pipeline: wgpu::ComputePipeline,
    bind: wgpu::BindGroup,
    uniform: wgpu::Buffer,
    sums: wgpu::Buffer,
    staging: wgpu::Buffer,
    count: u32,
    groups: (u32, u32),
}

impl<'a> PeakKernel<'a> {
    /// The kernel on `workgroups` workgroups per dispatch (in rows of at most the adapter's
    /// limit per dimension).
    fn new(ctx: &'a GpuContext, workgroups: u32) -> Result<Self, GpuError> {
        let d = &ctx.device;
        let max_dim = ctx.limits.max_compute_workgroups_per_dimension.max(1);
        let workgroups = workgroups.max(1);
        let groups = if workgroups <= max_dim {
            (workgroups, 1)
        } else {
            (max_dim, workgroups.div_ceil(max_dim))
        };
        let count = groups.0 * groups.1 * WORKGROUP;
        let bytes = u64::from(count) * 4;
        let scope = d.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("prsm peak"),
            source: wgpu::ShaderSource::Wgsl(PEAK_SHADER.into()),
        });
        let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("peak"),
            layout: None,
            module: &module,
            entry_point: Some("peak"),
            compilation_options: Default::default(),
            cache: None,
        });
        let uniform = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("peak params"),
            size: std::mem::size_of::<PeakParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let sums = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("peak sums"),
            size: bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let staging = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("peak readback"),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("peak"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: sums.as_entire_binding(),
                },
            ],
        });
        if let Some(err) = pollster::block_on(scope.pop()) {
            return Err(GpuError::Pipeline {
                what: "peak".into(),
                reason: err.to_string(),
            });
        }
        Ok(PeakKernel {
            ctx,
            pipeline,
            bind,
            uniform,
            sums,
            staging,
            count,
            groups,
        })
    }

    /// Runs `dispatches` dispatches of `iters` iterations each and waits for them; returns the
    /// wall time from submission to completion, s.
    fn run(&self, iters: u32, dispatches: u64) -> Result<f64, GpuError> {
        let params = PeakParams {
            a: A,
            b: B,
            spacing: SPACING,
            iters,
            row: self.groups.0 * WORKGROUP,
            count: self.count,
            _pad: [0; 2],
        };
        self.ctx
            .queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&params));
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("peak"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("peak"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.bind, &[]);
            for _ in 0..dispatches {
                pass.dispatch_workgroups(self.groups.0, self.groups.1, 1);
            }
        }
        let t0 = Instant::now();
        self.ctx.queue.submit([enc.finish()]);
        self.wait()?;
        Ok(t0.elapsed().as_secs_f64())
    }

    fn wait(&self) -> Result<(), GpuError> {
        self.ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        Ok(())
    }

    /// The sums the last dispatch wrote, one per invocation.
    fn read(&self) -> Result<Vec<f32>, GpuError> {
        let bytes = u64::from(self.count) * 4;
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("peak readback"),
            });
        enc.copy_buffer_to_buffer(&self.sums, 0, &self.staging, 0, bytes);
        self.ctx.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        self.staging
            .map_async(wgpu::MapMode::Read, 0..bytes, move |r| {
                let _ = tx.send(r);
            });
        self.wait()?;
        rx.recv()
            .map_err(|e| GpuError::Readback(e.to_string()))?
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let out = {
            let view = self
                .staging
                .get_mapped_range(0..bytes)
                .map_err(|e| GpuError::Readback(e.to_string()))?;
            bytemuck::cast_slice::<u8, f32>(&view).to_vec()
        };
        self.staging.unmap();
        Ok(out)
    }
}

/// The check of every invocation's sum after `iters` iterations: the one farthest from the
/// expected value is reported.
fn check(sums: &[f32], iters: u32) -> Check {
    let expected = expected_sum(iters);
    // NaN is the worst of all.
    let err = |s: f64| {
        let e = (s - expected).abs();
        if e.is_nan() {
            f64::INFINITY
        } else {
            e
        }
    };
    let worst = sums
        .iter()
        .map(|&s| f64::from(s))
        .fold(None, |w: Option<f64>, s| match w {
            Some(w) if err(w) >= err(s) => Some(w),
            _ => Some(s),
        })
        .unwrap_or(f64::NAN);
    Check::new(worst, expected, CHECK_TOL)
}

/// Runs the kernel once with `iters` iterations per invocation on `workgroups` workgroups of 64
/// and checks every sum (no timing): what a test of the kernel's arithmetic calls.
pub fn run_checked(ctx: &GpuContext, iters: u32, workgroups: u32) -> Result<Check, GpuError> {
    let k = PeakKernel::new(ctx, workgroups)?;
    let iters = iters.clamp(1, MAX_ITERS);
    k.run(iters, 1)?;
    Ok(check(&k.read()?, iters))
}

/// Measures the adapter's f32 FMA peak: calibrates the iterations per invocation on single
/// dispatches (which also warm the device up), then times about `seconds` of dispatches. The
/// returned [`GpuPeak::check`] says whether the sums were right; the caller decides what a
/// failed check means.
pub fn measure(ctx: &GpuContext, seconds: f64) -> Result<GpuPeak, GpuError> {
    let groups = if ctx.info.device_type == wgpu::DeviceType::Cpu {
        WORKGROUPS_CPU
    } else {
        WORKGROUPS
    };
    let k = PeakKernel::new(ctx, groups)?;
    // Warm-up: the first dispatch pays for the driver's compilation.
    k.run(MIN_ITERS, 1)?;
    let mut iters = MIN_ITERS;
    let mut dt = k.run(iters, 1)?;
    while dt < CALIBRATION_SECONDS.min(seconds) && iters < MAX_ITERS {
        iters = (iters * 2).min(MAX_ITERS);
        dt = k.run(iters, 1)?;
    }
    let dispatches = ((seconds / dt.max(1e-9)).ceil() as u64).clamp(1, MAX_DISPATCHES);
    let wall = k.run(iters, dispatches)?;
    let check = check(&k.read()?, iters);
    let flops =
        (u64::from(k.count) * u64::from(iters) * UNROLL * CHAINS * FLOPS_PER_UPDATE * dispatches)
            as f64;
    Ok(GpuPeak {
        adapter: ctx.describe(),
        invocations: u64::from(k.count),
        iterations: iters,
        dispatches,
        seconds: wall,
        gflops: flops / wall / 1e9,
        check,
    })
}
