//! [`GpuEngine`]: the batch engine on the GPU. Per batch: group the instances by shape, split
//! each group into sub-batches that fit the adapter's limits, write the buffers, run many short
//! dispatches of a chunk of steps each (state stays in storage buffers), copy to reusable
//! staging buffers, map, read, and turn the kernel's trackers into the same metrics as the CPU.

use super::context::{Entry, GpuContext, GpuError, UNROLL_ROLLERS_MAX, UNROLL_THREADS_MAX};
use super::layout::{status, GpuDispatch, GpuInstance, GpuTracker, KernelLayout};
use crate::batch::{failed, Engine, Progress};
use crate::error::Result;
use crate::model::{energy, Aux, Drive, Layout, Plant};
use crate::observe::{
    Channel, Metrics, Observer, ProbeSchedule, ProbeSeries, RawTrackers, RunEnd, Status,
};
use crate::scenario::{Grid, Profile, Scenario};
use crate::simulate::{running_residual, Instance, Outcome};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// Tuning of the GPU engine. Every field has a working default.
#[derive(Debug, Clone, PartialEq)]
pub struct GpuConfig {
    /// Steps per dispatch; 0 picks about [`GpuConfig::TARGET_WORK`] instance-steps per
    /// dispatch, clamped to 16..=4096. Default 0.
    pub chunk_steps: u32,
    /// Most instances in one sub-batch on top of the adapter's limits (a test knob to force
    /// splitting). Default `None`.
    pub max_batch: Option<usize>,
    /// Invocations per workgroup. Default 64.
    pub workgroup: u32,
    /// Run each (rollers, threads) shape with its own exact strides (default true); false pads
    /// every instance to the batch's largest shape in one set of dispatches.
    pub group_by_shape: bool,
    /// Dispatches recorded per submission before waiting. Default 16.
    pub dispatches_per_submit: u32,
    /// Loop iterations one invocation may run per dispatch. Mesa's llvmpipe/lavapipe (gallivm)
    /// end every loop of a shader invocation once all loops together have iterated
    /// `LP_MAX_TGSI_LOOP_ITERATIONS` = 65535 times, silently; the chunk is sized so that a
    /// dispatch stays below this by construction. `None`: 65535 minus a margin on CPU-type
    /// adapters (the Mesa software rasterisers), unlimited elsewhere. Default `None`.
    pub loop_budget: Option<u64>,
}

impl GpuConfig {
    /// Instance-steps one automatic chunk aims at.
    pub const TARGET_WORK: u64 = 1 << 19;
}

impl Default for GpuConfig {
    fn default() -> Self {
        GpuConfig {
            chunk_steps: 0,
            max_batch: None,
            workgroup: 64,
            group_by_shape: true,
            dispatches_per_submit: 16,
            loop_budget: None,
        }
    }
}

/// One debug evaluation of the right-hand side on the GPU (entry point `eval_rhs`).
#[derive(Debug, Clone, PartialEq)]
pub struct RhsEval {
    /// dy in the instance's layout (f32 widened).
    pub dy: Vec<f64>,
    /// The auxiliary outputs.
    pub aux: Aux<f64>,
    /// Stored energy E, J.
    pub energy: f64,
}

/// The GPU batch engine.
#[derive(Debug)]
pub struct GpuEngine {
    ctx: Arc<GpuContext>,
    /// Tuning.
    pub config: GpuConfig,
    buffers: Mutex<Option<BufferSet>>,
}

/// Buffers of one sub-batch, reused while large enough.
#[derive(Debug)]
struct BufferSet {
    uniform: wgpu::Buffer,
    instances: wgpu::Buffer,
    clearances: wgpu::Buffer,
    state: wgpu::Buffer,
    trackers: wgpu::Buffer,
    probes: wgpu::Buffer,
    read_state: wgpu::Buffer,
    read_trackers: wgpu::Buffer,
    read_probes: wgpu::Buffer,
    bind: wgpu::BindGroup,
    /// Capacity of (instances, clearances, state, trackers, probes), bytes.
    caps: [u64; 5],
}

/// An instance prepared for the kernel.
struct Prepared {
    gpu: GpuInstance,
    /// The f32 plant (the CPU forms E(0) and E(T) with it, as `run_rk4::<f32>` does).
    plant: Plant<f32>,
    /// Sorted clearances, [interface][roller][thread].
    clearances: Vec<f32>,
    /// Initial state, instance layout.
    y0: Vec<f32>,
    grid: Grid,
    layout: Layout,
    threads: usize,
    /// f32 values of this instance's probe block.
    probe_floats: u64,
}

/// What the kernel leaves for one instance: its tracker, final kernel state and probe block.
type RawResult = (GpuTracker, Vec<f32>, Vec<f32>);

/// Clearance of padding threads and rollers: no flank ever touches (WGSL `PAD_CLEARANCE`), m.
pub const PAD_CLEARANCE: f32 = 3.0e38;

/// gallivm's `LP_MAX_TGSI_LOOP_ITERATIONS`: iterations of all loops of one invocation together.
const LLVMPIPE_LOOP_LIMIT: u64 = 65_535;
/// Kept free of the budget (loops the bound does not count: the probe channel switch and the like).
const LOOP_MARGIN: u64 = 512;
const INSTANCE_BYTES: u64 = std::mem::size_of::<GpuInstance>() as u64;
const TRACKER_BYTES: u64 = std::mem::size_of::<GpuTracker>() as u64;
/// Extra entries the debug entry point reads (drive) and writes (aux + energy) per instance.
const EVAL_IN: usize = 3;
const EVAL_OUT: usize = 8;

fn channel_bit(c: Channel) -> u32 {
    Channel::ALL
        .iter()
        .position(|&a| a == c)
        .map_or(0, |i| 1 << i)
}

fn gpu_instance(
    plant: &Plant<f32>,
    inst: &Instance,
    grid: &Grid,
    sched: &ProbeSchedule,
    mask: u32,
) -> GpuInstance {
    let p = plant;
    let (scenario, profile, omega0, ramp_time, load) = match &inst.scenario {
        Scenario::Speed(s) => (
            0,
            u32::from(s.profile == Profile::Ramp),
            s.omega as f32,
            s.ramp_time as f32,
            s.load as f32,
        ),
        Scenario::Harmonic(h) => (1, 0, 0.0, 0.0, h.load_amplitude as f32),
    };
    let s1 = (sched.samples - 1) as u64;
    GpuInstance {
        a: p.a,
        k1: p.k1,
        c1: p.c1,
        k2: p.k2,
        c2: p.c2,
        inv_j_eq: p.inv_j_eq,
        inv_m_s: p.inv_m_s,
        inv_m_r: p.inv_m_r,
        inv_m_n: p.inv_m_n,
        k_sr: p.k_sr,
        k_rn: p.k_rn,
        c_sr: p.c_sr,
        c_rn: p.c_rn,
        inv_cos_sr: p.inv_cos_sr,
        inv_cos_rn: p.inv_cos_rn,
        slide_lever: p.slide_lever,
        mu_c: p.mu_c,
        mu_s: p.mu_s,
        v_s: p.v_s,
        k0: p.k0,
        k1_lugre: p.k1_lugre,
        k2_lugre: p.k2_lugre,
        fn_min: p.fn_min,
        mu_r: p.mu_r,
        rho_roll: p.rho_roll,
        omega_eps: p.omega_eps,
        j_eq: p.j_eq,
        m_s: p.m_s,
        m_r: p.m_r,
        m_n: p.m_n,
        dt: grid.dt as f32,
        omega0,
        ramp_time,
        load,
        rollers: p.layout.rollers as u32,
        threads: p.threads as u32,
        scenario,
        profile,
        steps: grid.steps as u32,
        window_start: grid.window_start as u32,
        window_end: grid.window_end as u32,
        period_steps: grid.period_steps as u32,
        probe_samples: sched.samples,
        probe_q: (grid.steps / s1) as u32,
        probe_r: (grid.steps % s1) as u32,
        probe_mask: mask,
        probe_offset: 0,
        probe_channels: mask.count_ones(),
        _pad0: 0,
        _pad1: 0,
    }
}

fn prepare(inst: &Instance) -> Result<Prepared> {
    let grid = inst.grid()?;
    let plant = inst.plant::<f32>()?;
    let sched = ProbeSchedule::new(inst.probe_samples, grid.steps)?;
    let mut mask = inst.probes.iter().fold(0, |m, &c| m | channel_bit(c));
    if matches!(inst.scenario, Scenario::Speed(_)) {
        // Speed runs always sample the friction: observe::response_time needs the series.
        mask |= channel_bit(Channel::FrictionForce);
    }
    let gpu = gpu_instance(&plant, inst, &grid, &sched, mask);
    let y0 = inst
        .initial_state()?
        .into_iter()
        .map(|v| v as f32)
        .collect();
    Ok(Prepared {
        probe_floats: if mask == 0 {
            0
        } else {
            sched.samples as u64 * mask.count_ones() as u64
        },
        clearances: plant.clearances.clone(),
        layout: plant.layout,
        threads: plant.threads,
        plant,
        gpu,
        y0,
        grid,
    })
}

fn io_err(e: GpuError) -> crate::PrsmError {
    e.into()
}

impl GpuEngine {
    /// An engine on a new context (adapter by `name`, else `WGPU_ADAPTER_NAME`, else default).
    pub fn new(name: Option<&str>) -> std::result::Result<Self, GpuError> {
        Ok(Self::with_context(
            Arc::new(GpuContext::new(name)?),
            GpuConfig::default(),
        ))
    }

    /// An engine on an existing context.
    pub fn with_context(ctx: Arc<GpuContext>, config: GpuConfig) -> Self {
        GpuEngine {
            ctx,
            config,
            buffers: Mutex::new(None),
        }
    }

    /// The context.
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    fn max_binding(&self) -> u64 {
        self.ctx
            .limits
            .max_storage_buffer_binding_size
            .min(self.ctx.limits.max_buffer_size)
    }

    /// Most instances of stride (r, t) in one sub-batch, ignoring probes.
    fn max_count(&self, r: usize, t: usize, wg: u32) -> usize {
        let kl = KernelLayout { r };
        let per = [
            INSTANCE_BYTES,
            (2 * r * t * 4) as u64,
            ((kl.len() + EVAL_IN) * 4) as u64,
            TRACKER_BYTES,
        ];
        let lim = self.max_binding();
        let by_buffers = per.iter().map(|&b| lim / b).min().unwrap_or(0) as usize;
        let by_groups = self
            .ctx
            .limits
            .max_compute_workgroups_per_dimension
            .min(65_535) as usize
            * wg as usize;
        let mut n = by_buffers.min(by_groups);
        if let Some(m) = self.config.max_batch {
            n = n.min(m.max(1));
        }
        n.max(1)
    }

    /// The loop-iteration budget per invocation and dispatch (see [`GpuConfig::loop_budget`]).
    pub fn loop_budget(&self) -> Option<u64> {
        self.config
            .loop_budget
            .or((self.ctx.info.device_type == wgpu::DeviceType::Cpu)
                .then_some(LLVMPIPE_LOOP_LIMIT - LOOP_MARGIN))
    }

    /// Most steps per dispatch such that no invocation exceeds the loop budget: an upper bound
    /// of the kernel's loop iterations (every thread loop running to the end, no unrolling).
    fn budget_chunk(&self, preps: &[&mut Prepared], r: usize) -> u32 {
        let Some(budget) = self.loop_budget() else {
            return u32::MAX;
        };
        // Loops left after `// #unroll` expansion: the chunk loop and the 4-stage loop per step
        // (plus the probe check), per right-hand side and energy one loop over the negative
        // clearances of each of the 2R blocks (counted with one extra pass), and per probe
        // sample its while-loop, the 8-channel loop and possibly an energy.
        let neg = preps
            .iter()
            .map(|p| p.clearances.iter().filter(|&&c| c < 0.0).count())
            .max()
            .unwrap_or(0) as u64;
        // Thread loops longer than the unroll limit stay loops: 2R of them per evaluation.
        let t = preps.first().map_or(0, |p| p.gpu.threads.max(1)) as u64;
        let rolled = if t > UNROLL_THREADS_MAX as u64 {
            2 * r as u64 * (t + 1)
        } else {
            0
        } + if r > UNROLL_ROLLERS_MAX as usize {
            r as u64 + 1
        } else {
            0
        };
        // gallivm charges a loop with a data-dependent trip count a few iterations even when it
        // runs none (measured: ~116 per step for 5 x 20); count 3 per such loop.
        let per_eval = 3 * 2 * r as u64 + neg + rolled;
        let per_step = 1 + 4 + 1 + 4 * per_eval;
        let per_probe = 1 + 8 + per_eval;
        let rate = preps
            .iter()
            .map(|p| {
                if p.probe_floats == 0 {
                    0.0
                } else {
                    (p.gpu.probe_samples - 1) as f64 / p.gpu.steps as f64
                }
            })
            .fold(0.0, f64::max);
        let fixed = 2 * per_step + 2 * per_probe + rolled + 2;
        let room = budget.saturating_sub(fixed) as f64;
        ((room / (per_step as f64 + rate * per_probe as f64)).floor() as u32).max(1)
    }

    fn chunk(&self, count: usize) -> u32 {
        if self.config.chunk_steps > 0 {
            self.config.chunk_steps
        } else {
            (GpuConfig::TARGET_WORK / count.max(1) as u64).clamp(16, 4096) as u32
        }
    }

    /// Buffers with at least `caps` bytes each (reused when the cached set is large enough).
    fn buffers<'a>(&self, guard: &'a mut Option<BufferSet>, caps: [u64; 5]) -> &'a BufferSet {
        let fits = guard
            .as_ref()
            .is_some_and(|b| b.caps.iter().zip(&caps).all(|(have, need)| have >= need));
        if !fits {
            let old = guard.as_ref().map_or([0; 5], |b| b.caps);
            // Grow to the larger of what is there and what is needed, rounded up.
            let caps: Vec<u64> = caps
                .iter()
                .zip(&old)
                .map(|(&n, &o)| {
                    n.max(o)
                        .max(16)
                        .next_multiple_of(256)
                        .min(self.max_binding())
                })
                .collect();
            let d = &self.ctx.device;
            let storage = |label: &str, size: u64| {
                d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size,
                    usage: wgpu::BufferUsages::STORAGE
                        | wgpu::BufferUsages::COPY_DST
                        | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                })
            };
            let staging = |label: &str, size: u64| {
                d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size,
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            };
            let uniform = d.create_buffer(&wgpu::BufferDescriptor {
                label: Some("dispatch"),
                size: std::mem::size_of::<GpuDispatch>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let instances = storage("instances", caps[0]);
            let clearances = storage("clearances", caps[1]);
            let state = storage("state", caps[2]);
            let trackers = storage("trackers", caps[3]);
            let probes = storage("probes", caps[4]);
            let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("prsm rk4"),
                layout: &self.ctx.bind_layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: uniform.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: instances.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: clearances.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: state.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 4,
                        resource: trackers.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 5,
                        resource: probes.as_entire_binding(),
                    },
                ],
            });
            *guard = Some(BufferSet {
                read_state: staging("read state", caps[2]),
                read_trackers: staging("read trackers", caps[3]),
                read_probes: staging("read probes", caps[4]),
                uniform,
                instances,
                clearances,
                state,
                trackers,
                probes,
                bind,
                caps: [caps[0], caps[1], caps[2], caps[3], caps[4]],
            });
        }
        guard.as_ref().expect("buffers were just created")
    }

    /// Writes the instance table, clearances and initial state of one sub-batch.
    fn upload(&self, b: &BufferSet, preps: &[&Prepared], r: usize, t: usize, state: &[f32]) {
        let q = &self.ctx.queue;
        let count = preps.len();
        let insts: Vec<GpuInstance> = preps.iter().map(|p| p.gpu).collect();
        let mut clear = vec![PAD_CLEARANCE; 2 * r * t * count];
        for (n, p) in preps.iter().enumerate() {
            let (pr, pt) = (p.layout.rollers, p.threads);
            for iface in 0..2 {
                for i in 0..pr {
                    for j in 0..pt {
                        clear[((iface * r + i) * t + j) * count + n] =
                            p.clearances[(iface * pr + i) * pt + j];
                    }
                }
            }
        }
        q.write_buffer(&b.instances, 0, bytemuck::cast_slice(&insts));
        q.write_buffer(&b.clearances, 0, bytemuck::cast_slice(&clear));
        q.write_buffer(&b.state, 0, bytemuck::cast_slice(state));
    }

    fn read_back(&self, b: &BufferSet, sizes: [u64; 3]) -> Result<[Vec<u8>; 3]> {
        let d = &self.ctx.device;
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
        let pairs = [
            (&b.state, &b.read_state),
            (&b.trackers, &b.read_trackers),
            (&b.probes, &b.read_probes),
        ];
        for ((src, dst), &size) in pairs.iter().zip(&sizes) {
            if size > 0 {
                enc.copy_buffer_to_buffer(src, 0, dst, 0, size);
            }
        }
        self.ctx.queue.submit([enc.finish()]);
        let mut out: [Vec<u8>; 3] = Default::default();
        let (tx, rx) = std::sync::mpsc::channel();
        for (k, ((_, dst), &size)) in pairs.iter().zip(&sizes).enumerate() {
            if size > 0 {
                let tx = tx.clone();
                dst.map_async(wgpu::MapMode::Read, 0..size, move |r| {
                    let _ = tx.send((k, r));
                });
            }
        }
        drop(tx);
        d.poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| io_err(GpuError::Readback(e.to_string())))?;
        for (k, r) in rx.iter() {
            r.map_err(|e| io_err(GpuError::Readback(e.to_string())))?;
            let (_, dst) = pairs[k];
            {
                let view = dst
                    .get_mapped_range(0..sizes[k])
                    .map_err(|e| io_err(GpuError::Readback(e.to_string())))?;
                out[k] = view.to_vec();
            }
            dst.unmap();
        }
        Ok(out)
    }

    fn wait(&self) -> Result<()> {
        self.ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| io_err(GpuError::Readback(e.to_string())))?;
        Ok(())
    }

    /// Runs one sub-batch of prepared instances with strides (r, t) to completion.
    fn run_sub(
        &self,
        pipe: &wgpu::ComputePipeline,
        preps: &mut [&mut Prepared],
        r: usize,
        t: usize,
        chunk: u32,
    ) -> Result<Vec<RawResult>> {
        let count = preps.len();
        let kl = KernelLayout { r };
        let ns = kl.len();
        let mut offset = 0u64;
        for p in preps.iter_mut() {
            p.gpu.probe_offset = offset as u32;
            offset += p.probe_floats;
        }
        let probe_bytes = offset * 4;
        let mut state = vec![0f32; ns * count];
        let mut trackers = Vec::with_capacity(count);
        for (n, p) in preps.iter().enumerate() {
            for (k, &v) in p.y0.iter().enumerate() {
                state[kl.index_of(p.layout, k) * count + n] = v;
            }
            let e0 = energy(&p.plant, &p.y0);
            let first_probe = if p.gpu.probe_mask == 0 { u32::MAX } else { 0 };
            trackers.push(GpuTracker::start(first_probe, e0));
        }
        let caps = [
            INSTANCE_BYTES * count as u64,
            (2 * r * t * 4 * count) as u64,
            (ns * 4 * count) as u64,
            TRACKER_BYTES * count as u64,
            probe_bytes.max(4),
        ];
        let mut guard = self
            .buffers
            .lock()
            .map_err(|e| io_err(GpuError::Readback(e.to_string())))?;
        let b = self.buffers(&mut guard, caps);
        let refs: Vec<&Prepared> = preps.iter().map(|p| &**p).collect();
        self.upload(b, &refs, r, t, &state);
        let q = &self.ctx.queue;
        q.write_buffer(&b.trackers, 0, bytemuck::cast_slice(&trackers));
        q.write_buffer(
            &b.uniform,
            0,
            bytemuck::bytes_of(&GpuDispatch {
                count: count as u32,
                chunk,
                _pad0: 0,
                _pad1: 0,
            }),
        );
        let max_steps = preps.iter().map(|p| p.grid.steps).max().unwrap_or(0);
        let dispatches = max_steps.div_ceil(chunk as u64).max(1);
        let groups = (count as u32).div_ceil(self.config.workgroup);
        let per_submit = self.config.dispatches_per_submit.max(1) as u64;
        let mut done = 0u64;
        while done < dispatches {
            let n = per_submit.min(dispatches - done);
            let mut enc = self
                .ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("rk4 chunks"),
                });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("rk4"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(pipe);
                pass.set_bind_group(0, &b.bind, &[]);
                for _ in 0..n {
                    pass.dispatch_workgroups(groups, 1, 1);
                }
            }
            q.submit([enc.finish()]);
            self.wait()?;
            done += n;
        }
        let [st, tr, pr] = self.read_back(b, [caps[2], caps[3], probe_bytes])?;
        drop(guard);
        let st: &[f32] = bytemuck::cast_slice(&st);
        let tr: &[GpuTracker] = bytemuck::cast_slice(&tr);
        let pr: &[f32] = if probe_bytes > 0 {
            bytemuck::cast_slice(&pr)
        } else {
            &[]
        };
        Ok((0..count)
            .map(|n| {
                let y: Vec<f32> = (0..ns).map(|k| st[k * count + n]).collect();
                let p = &preps[n];
                let o = p.gpu.probe_offset as usize;
                (tr[n], y, pr[o..o + p.probe_floats as usize].to_vec())
            })
            .collect())
    }

    /// Evaluates the right-hand side once per item on the GPU (debug entry point `eval_rhs`):
    /// state `y` (instance layout) under drive `d`. All items run padded to the largest shape.
    pub fn eval_rhs(&self, items: &[(&Instance, Vec<f64>, Drive<f64>)]) -> Result<Vec<RhsEval>> {
        let mut preps = Vec::with_capacity(items.len());
        for (inst, _, _) in items {
            preps.push(prepare(inst)?);
        }
        let r = preps.iter().map(|p| p.layout.rollers).max().unwrap_or(1);
        let t = preps.iter().map(|p| p.threads).max().unwrap_or(1);
        let pipe = self
            .ctx
            .pipeline(Entry::Eval, r as u32, t as u32, self.config.workgroup)
            .map_err(io_err)?;
        let kl = KernelLayout { r };
        let ns = kl.len();
        let count = items.len();
        let mut input = vec![0f32; (ns + EVAL_IN) * count];
        for (n, ((_, y, d), p)) in items.iter().zip(&preps).enumerate() {
            for (k, &v) in y.iter().enumerate() {
                input[kl.index_of(p.layout, k) * count + n] = v as f32;
            }
            input[ns * count + n] = d.omega_in as f32;
            input[(ns + 1) * count + n] = d.load as f32;
            input[(ns + 2) * count + n] = d.window as f32;
        }
        let out_bytes = ((ns + EVAL_OUT) * count * 4) as u64;
        let caps = [
            INSTANCE_BYTES * count as u64,
            (2 * r * t * 4 * count) as u64,
            (input.len() * 4) as u64,
            TRACKER_BYTES * count as u64,
            out_bytes,
        ];
        let mut guard = self
            .buffers
            .lock()
            .map_err(|e| io_err(GpuError::Readback(e.to_string())))?;
        let b = self.buffers(&mut guard, caps);
        let refs: Vec<&Prepared> = preps.iter().collect();
        self.upload(b, &refs, r, t, &input);
        let q = &self.ctx.queue;
        q.write_buffer(
            &b.uniform,
            0,
            bytemuck::bytes_of(&GpuDispatch {
                count: count as u32,
                chunk: 0,
                _pad0: 0,
                _pad1: 0,
            }),
        );
        let mut enc = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("eval"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("eval"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipe);
            pass.set_bind_group(0, &b.bind, &[]);
            pass.dispatch_workgroups((count as u32).div_ceil(self.config.workgroup), 1, 1);
        }
        q.submit([enc.finish()]);
        let [_, _, out] = self.read_back(b, [0, 0, out_bytes])?;
        drop(guard);
        let out: &[f32] = bytemuck::cast_slice(&out);
        let at = |k: usize, n: usize| out[k * count + n] as f64;
        Ok(preps
            .iter()
            .enumerate()
            .map(|(n, p)| {
                let l = p.layout;
                RhsEval {
                    dy: (0..l.len()).map(|k| at(kl.index_of(l, k), n)).collect(),
                    aux: Aux {
                        friction: at(ns, n),
                        input_torque: at(ns + 1, n),
                        force_sr: at(ns + 2, n),
                        force_rn: at(ns + 3, n),
                        penetration_sr: at(ns + 4, n),
                        penetration_rn: at(ns + 5, n),
                        power_in: at(ns + 6, n),
                    },
                    energy: at(ns + 7, n),
                }
            })
            .collect())
    }

    /// Splits `idx` (instances of one stride) into sub-batches within the adapter's limits.
    fn sub_batches(
        &self,
        preps: &[Option<Prepared>],
        idx: &[usize],
        r: usize,
        t: usize,
    ) -> Result<Vec<Vec<usize>>> {
        let max_count = self.max_count(r, t, self.config.workgroup);
        let lim = self.max_binding();
        let mut out: Vec<Vec<usize>> = vec![];
        let mut cur: Vec<usize> = vec![];
        let mut probe_bytes = 0u64;
        for &i in idx {
            let pb = preps[i].as_ref().map_or(0, |p| p.probe_floats * 4);
            if pb > lim {
                return Err(io_err(GpuError::TooLarge {
                    index: i,
                    bytes: pb,
                    limit: lim,
                }));
            }
            if !cur.is_empty() && (cur.len() >= max_count || probe_bytes + pb > lim) {
                out.push(std::mem::take(&mut cur));
                probe_bytes = 0;
            }
            cur.push(i);
            probe_bytes += pb;
        }
        if !cur.is_empty() {
            out.push(cur);
        }
        Ok(out)
    }
}

/// Metrics of one instance from the kernel's trackers and final state, as `run_rk4` forms them.
fn outcome(inst: &Instance, p: &Prepared, tr: &GpuTracker, y: &[f32], probes: &[f32]) -> Outcome {
    let grid = &p.grid;
    let kl = KernelLayout {
        r: (y.len() - 10) / 4,
    };
    let l = p.layout;
    let yk = |k: usize| y[kl.index_of(l, k)] as f64;
    let mut status = match tr.status {
        status::DONE => Status::Ok,
        status::NONFINITE => Status::Nonfinite,
        _ => Status::Diverged,
    };
    let sched = ProbeSchedule {
        samples: p.gpu.probe_samples,
        steps: grid.steps,
    };
    let written = if p.gpu.probe_mask == 0 {
        0
    } else {
        tr.next_probe as usize
    };
    let slots: Vec<usize> = Channel::ALL
        .iter()
        .enumerate()
        .filter(|(i, _)| p.gpu.probe_mask & (1 << i) != 0)
        .map(|(i, _)| i)
        .collect();
    let slot_of = |c: Channel| {
        let bit = Channel::ALL.iter().position(|&a| a == c).unwrap_or(0);
        slots.iter().position(|&s| s == bit).unwrap_or(0)
    };
    let nch = p.gpu.probe_channels as usize;
    let times: Vec<f64> = (0..written as u32)
        .map(|s| grid.time(sched.step_of(s)))
        .collect();
    let series = ProbeSeries {
        channels: inst.probes.clone(),
        times: if inst.probes.is_empty() {
            vec![]
        } else {
            times.clone()
        },
        values: inst
            .probes
            .iter()
            .map(|&c| {
                (0..written)
                    .map(|s| probes[s * nch + slot_of(c)] as f64)
                    .collect()
            })
            .collect(),
    };
    let friction_series = if matches!(inst.scenario, Scenario::Speed(_)) {
        let f = slot_of(Channel::FrictionForce);
        times
            .iter()
            .enumerate()
            .map(|(s, &t)| (t, probes[s * nch + f] as f64))
            .collect()
    } else {
        vec![]
    };
    let raw = RawTrackers {
        x_min: tr.x_min as f64,
        x_max: tr.x_max as f64,
        pen_sr_window: tr.pen_sr_window as f64,
        pen_rn_window: tr.pen_rn_window as f64,
        pen_sr_all: tr.pen_sr_all as f64,
        pen_rn_all: tr.pen_rn_all as f64,
        friction_max: tr.friction_max as f64,
    };
    let obs = Observer::from_raw(&inst.scenario, raw, series, friction_series);
    let residual = if status == Status::Ok {
        let yl: Vec<f32> = (0..l.len()).map(|k| y[kl.index_of(l, k)]).collect();
        running_residual(&p.plant, &yl, tr.e0 as f64).abs()
    } else {
        f64::NAN
    };
    if status == Status::Ok && obs.step_limited(grid) {
        status = Status::StepLimited;
    }
    let steps_done = tr.steps_done as u64;
    let q = [yk(l.q_velocity()), yk(l.q_friction()), yk(l.q_torque())];
    let end = RunEnd {
        window_integrals: q,
        residual,
        status,
        steps: steps_done,
    };
    let mut metrics: Metrics = obs.finish(&inst.scenario, grid, inst.derived.a, end);
    metrics.evaluations = end.rk4_evaluations();
    Outcome {
        metrics,
        probes: obs.probes,
    }
}

impl Engine for GpuEngine {
    fn name(&self) -> &'static str {
        "gpu"
    }
    fn describe(&self) -> String {
        format!("GPU RK4 (f32) on {}", self.ctx.describe())
    }
    fn run_batch(&self, batch: &[Instance], progress: Progress<'_>) -> Result<Vec<Outcome>> {
        let mut outs: Vec<Option<Outcome>> = vec![None; batch.len()];
        let mut preps: Vec<Option<Prepared>> = Vec::with_capacity(batch.len());
        for (i, inst) in batch.iter().enumerate() {
            match prepare(inst) {
                Ok(p) => preps.push(Some(p)),
                Err(e) => {
                    outs[i] = Some(failed(inst, &e));
                    progress(1);
                    preps.push(None);
                }
            }
        }
        // Group by stride: exact shapes, or everything padded to the largest.
        let mut groups: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
        let pad = (
            preps
                .iter()
                .flatten()
                .map(|p| p.layout.rollers)
                .max()
                .unwrap_or(1),
            preps.iter().flatten().map(|p| p.threads).max().unwrap_or(1),
        );
        for (i, p) in preps.iter().enumerate() {
            if let Some(p) = p {
                let key = if self.config.group_by_shape {
                    (p.layout.rollers, p.threads)
                } else {
                    pad
                };
                groups.entry(key).or_default().push(i);
            }
        }
        for ((r, t), idx) in groups {
            let pipe = self
                .ctx
                .pipeline(Entry::Step, r as u32, t as u32, self.config.workgroup)
                .map_err(io_err)?;
            for sub in self.sub_batches(&preps, &idx, r, t)? {
                let mut taken: Vec<Prepared> = sub
                    .iter()
                    .map(|&i| preps[i].take().expect("prepared once"))
                    .collect();
                let mut refs: Vec<&mut Prepared> = taken.iter_mut().collect();
                let mut chunk = self.chunk(refs.len()).min(self.budget_chunk(&refs, r));
                let res = loop {
                    let res = self.run_sub(&pipe, &mut refs, r, t, chunk)?;
                    if chunk == 1 || !res.iter().any(|x| x.0.status == status::LOOP_LIMIT) {
                        break res;
                    }
                    // The driver's loop limit cut a dispatch: repeat with half the chunk.
                    chunk /= 2;
                };
                for ((&i, p), (tr, y, pr)) in sub.iter().zip(&taken).zip(res) {
                    outs[i] = Some(outcome(&batch[i], p, &tr, &y, &pr));
                }
                progress(sub.len() as u64);
            }
        }
        Ok(outs
            .into_iter()
            .map(|o| o.expect("every instance has an outcome"))
            .collect())
    }
}
