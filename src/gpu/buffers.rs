//! The buffers of one sub-batch, pooled: created from the [`BINDINGS`] table, grown when a
//! sub-batch needs more, written before the first dispatch and read back through staging
//! buffers after the last.

use super::context::{GpuContext, GpuError};
use super::layout::{GpuDispatch, GpuInstance, GpuTracker, Resource, BINDINGS};
use super::pack::{pack_clearances, Prepared};
use crate::error::Result;

/// Bytes per [`GpuInstance`].
pub(super) const INSTANCE_BYTES: u64 = std::mem::size_of::<GpuInstance>() as u64;
/// Bytes per [`GpuTracker`].
pub(super) const TRACKER_BYTES: u64 = std::mem::size_of::<GpuTracker>() as u64;
/// Bytes per f32.
const F32_BYTES: u64 = 4;

/// Byte sizes of the storage buffers of a sub-batch.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct BufferSizes {
    /// [`GpuInstance`] table.
    pub instances: u64,
    /// Clearances.
    pub clearances: u64,
    /// State (debug entry: state and drive in, derivatives out through `probes`).
    pub state: u64,
    /// [`GpuTracker`] table.
    pub trackers: u64,
    /// Probe samples (debug entry: derivatives, aux and energy).
    pub probes: u64,
}

impl BufferSizes {
    /// Sizes for `count` instances of strides (r, t) with `state_floats` f32 of state and
    /// `probe_bytes` of probes.
    pub fn new(count: usize, r: usize, t: usize, state_floats: usize, probe_bytes: u64) -> Self {
        let count = count as u64;
        BufferSizes {
            instances: INSTANCE_BYTES * count,
            clearances: (2 * r * t) as u64 * F32_BYTES * count,
            state: state_floats as u64 * F32_BYTES,
            trackers: TRACKER_BYTES * count,
            probes: probe_bytes,
        }
    }

    fn fields(&self) -> [u64; 5] {
        [
            self.instances,
            self.clearances,
            self.state,
            self.trackers,
            self.probes,
        ]
    }

    /// True when every buffer of `self` holds at least `need`.
    fn holds(&self, need: &BufferSizes) -> bool {
        self.fields()
            .iter()
            .zip(need.fields())
            .all(|(&have, need)| have >= need)
    }

    /// The larger of `self` and `old` per buffer, rounded up to 256 bytes, at most `max`.
    fn grown(&self, old: &BufferSizes, max: u64) -> BufferSizes {
        let g = |n: u64, o: u64| n.max(o).max(16).next_multiple_of(256).min(max);
        BufferSizes {
            instances: g(self.instances, old.instances),
            clearances: g(self.clearances, old.clearances),
            state: g(self.state, old.state),
            trackers: g(self.trackers, old.trackers),
            probes: g(self.probes, old.probes),
        }
    }
}

/// Bytes to copy back from the read-write buffers after a run (0: skip).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct ReadSizes {
    /// From the state buffer.
    pub state: u64,
    /// From the tracker buffer.
    pub trackers: u64,
    /// From the probe buffer.
    pub probes: u64,
    /// Byte offset in the probe buffer the copy starts at.
    pub probes_from: u64,
}

/// What [`BufferSet::read_back`] copied back, as bytes.
#[derive(Debug, Default)]
pub(super) struct ReadBack {
    /// State buffer.
    pub state: Vec<u8>,
    /// Tracker buffer.
    pub trackers: Vec<u8>,
    /// Probe buffer.
    pub probes: Vec<u8>,
}

/// Buffers of one sub-batch, reused while large enough.
#[derive(Debug)]
pub(super) struct BufferSet {
    uniform: wgpu::Buffer,
    instances: wgpu::Buffer,
    clearances: wgpu::Buffer,
    state: wgpu::Buffer,
    trackers: wgpu::Buffer,
    probes: wgpu::Buffer,
    read_state: wgpu::Buffer,
    read_trackers: wgpu::Buffer,
    read_probes: wgpu::Buffer,
    /// The bind group over the buffers above.
    pub bind: wgpu::BindGroup,
    sizes: BufferSizes,
}

impl BufferSet {
    /// The set in `pool` if it holds `need`, else a new one grown to cover both (`max`: the
    /// adapter's largest binding).
    pub fn ensure<'a>(
        ctx: &GpuContext,
        pool: &'a mut Option<BufferSet>,
        need: BufferSizes,
        max: u64,
    ) -> &'a BufferSet {
        if !pool.as_ref().is_some_and(|b| b.sizes.holds(&need)) {
            let old = pool.as_ref().map_or(BufferSizes::default(), |b| b.sizes);
            *pool = Some(BufferSet::create(ctx, need.grown(&old, max)));
        }
        pool.as_ref().expect("buffers were just created")
    }

    fn create(ctx: &GpuContext, sizes: BufferSizes) -> BufferSet {
        let d = &ctx.device;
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
        let instances = storage("instances", sizes.instances);
        let clearances = storage("clearances", sizes.clearances);
        let state = storage("state", sizes.state);
        let trackers = storage("trackers", sizes.trackers);
        let probes = storage("probes", sizes.probes);
        let of = |r: Resource| match r {
            Resource::Dispatch => &uniform,
            Resource::Instances => &instances,
            Resource::Clearances => &clearances,
            Resource::State => &state,
            Resource::Trackers => &trackers,
            Resource::Probes => &probes,
        };
        let entries: Vec<wgpu::BindGroupEntry> = BINDINGS
            .iter()
            .map(|b| wgpu::BindGroupEntry {
                binding: b.binding,
                resource: of(b.resource).as_entire_binding(),
            })
            .collect();
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("prsm rk4"),
            layout: &ctx.bind_layout,
            entries: &entries,
        });
        BufferSet {
            read_state: staging("read state", sizes.state),
            read_trackers: staging("read trackers", sizes.trackers),
            read_probes: staging("read probes", sizes.probes),
            uniform,
            instances,
            clearances,
            state,
            trackers,
            probes,
            bind,
            sizes,
        }
    }

    /// Writes the instance table, clearances (strides r, t) and initial state of a sub-batch.
    pub fn upload(&self, ctx: &GpuContext, preps: &[&Prepared], r: usize, t: usize, state: &[f32]) {
        let q = &ctx.queue;
        let insts: Vec<GpuInstance> = preps.iter().map(|p| p.gpu).collect();
        let clear = pack_clearances(preps, r, t);
        q.write_buffer(&self.instances, 0, bytemuck::cast_slice(&insts));
        q.write_buffer(&self.clearances, 0, bytemuck::cast_slice(&clear));
        q.write_buffer(&self.state, 0, bytemuck::cast_slice(state));
    }

    /// Writes the tracker table.
    pub fn write_trackers(&self, ctx: &GpuContext, trackers: &[GpuTracker]) {
        ctx.queue
            .write_buffer(&self.trackers, 0, bytemuck::cast_slice(trackers));
    }

    /// Writes the dispatch constants.
    pub fn write_dispatch(&self, ctx: &GpuContext, dispatch: &GpuDispatch) {
        ctx.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(dispatch));
    }

    /// Copies the first `sizes` bytes of the read-write buffers to the staging buffers, maps
    /// them and returns their contents.
    pub fn read_back(&self, ctx: &GpuContext, sizes: ReadSizes) -> Result<ReadBack> {
        let d = &ctx.device;
        let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("readback"),
        });
        let pairs = [
            (&self.state, &self.read_state, sizes.state),
            (&self.trackers, &self.read_trackers, sizes.trackers),
            (&self.probes, &self.read_probes, sizes.probes),
        ];
        for (k, &(src, dst, size)) in pairs.iter().enumerate() {
            let from = if k == 2 { sizes.probes_from } else { 0 };
            if size > 0 {
                enc.copy_buffer_to_buffer(src, from, dst, 0, size);
            }
        }
        ctx.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        for (k, &(_, dst, size)) in pairs.iter().enumerate() {
            if size > 0 {
                let tx = tx.clone();
                dst.map_async(wgpu::MapMode::Read, 0..size, move |r| {
                    let _ = tx.send((k, r));
                });
            }
        }
        drop(tx);
        d.poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let mut out: [Vec<u8>; 3] = Default::default();
        for (k, r) in rx.iter() {
            r.map_err(|e| GpuError::Readback(e.to_string()))?;
            let (_, dst, size) = pairs[k];
            {
                let view = dst
                    .get_mapped_range(0..size)
                    .map_err(|e| GpuError::Readback(e.to_string()))?;
                out[k] = view.to_vec();
            }
            dst.unmap();
        }
        let [state, trackers, probes] = out;
        Ok(ReadBack {
            state,
            trackers,
            probes,
        })
    }
}
