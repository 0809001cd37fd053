//! Running sub-batches: splitting a group of one stride into sub-batches within the adapter's
//! limits, and running one to completion as many short dispatches of a chunk of steps each
//! (the state stays in the storage buffers between dispatches).

use super::buffers::{BufferSet, BufferSizes, ReadSizes, INSTANCE_BYTES, TRACKER_BYTES};
use super::context::GpuError;
use super::engine::{GpuConfig, GpuEngine, Watch};
use super::layout::{
    status, EvalInput, GpuDispatch, GpuTracker, BIND_GROUP, PERIOD_FIELDS, PERIOD_RING,
};
use super::pack::{place_state, Prepared};
use super::readback::KernelResult;
use crate::error::Result;
use crate::model::{energy, Layout};
use crate::observe::steady::{PeriodRecord, Steady};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// Wall time one submission may take before the next ones record fewer dispatches: the
/// granularity of progress and of cancellation within a sub-batch.
const SUBMIT_TIME: Duration = Duration::from_millis(250);

impl GpuEngine {
    /// The adapter's largest storage binding, bytes.
    pub(super) fn max_binding(&self) -> u64 {
        self.ctx
            .limits
            .max_storage_buffer_binding_size
            .min(self.ctx.limits.max_buffer_size)
    }

    /// Most instances of stride (r, t) in one sub-batch, ignoring probes.
    fn max_count(&self, r: usize, t: usize, wg: u32) -> usize {
        let kl = Layout::new(r);
        let per = [
            INSTANCE_BYTES,
            (2 * r * t * 4) as u64,
            ((kl.len() + EvalInput::ALL.len()) * 4) as u64,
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

    /// Steps per dispatch for a sub-batch of `count` instances, before the loop budget.
    pub(super) fn chunk(&self, count: usize) -> u32 {
        if self.config.chunk_steps > 0 {
            self.config.chunk_steps
        } else {
            (GpuConfig::TARGET_WORK / count.max(1) as u64).clamp(16, 4096) as u32
        }
    }

    /// Waits for the queue.
    fn wait(&self) -> Result<()> {
        self.ctx
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        Ok(())
    }

    /// Runs one sub-batch of prepared instances with strides (r, t) to completion, or `None`
    /// when `watch.cancel` was set between two submissions.
    ///
    /// Dispatch `j` covers only the instances up to the last one that still needs it: with the
    /// longest first, the dispatches shrink as the short ones finish. A finished instance would
    /// take no step and write nothing anyway, so this changes no result. Harmonic instances end
    /// when their controller (`observe::steady`) has its window: after every submission the
    /// host reads their period records, feeds them to the controllers, and marks the instances
    /// whose window is complete as done (they ran on to the end of the submission, which changes
    /// no metric: the window is made of the records the controller took).
    pub(super) fn run_sub(
        &self,
        pipe: &wgpu::ComputePipeline,
        preps: &mut [&mut Prepared],
        r: usize,
        t: usize,
        chunk: u32,
        watch: &mut Watch<'_>,
    ) -> Result<Option<Vec<KernelResult>>> {
        let count = preps.len();
        let kl = Layout::new(r);
        let ns = kl.len();
        let mut offset = 0u64;
        for p in preps.iter_mut() {
            p.gpu.probe_offset = offset as u32;
            offset += p.probe_floats;
        }
        // The rings after every probe block: one contiguous range to read per submission.
        let ring_base = offset;
        for p in preps.iter_mut() {
            p.gpu.ring_offset = offset as u32;
            offset += p.ring_floats();
        }
        let ring_bytes = (offset - ring_base) * 4;
        let probe_bytes = offset * 4;
        let mut steady: Vec<Option<Steady>> =
            preps.iter().map(|p| p.steady.map(Steady::new)).collect();
        let harmonic = steady.iter().any(Option::is_some);
        // No instance may complete more periods in one submission than its ring holds.
        let m_min = preps
            .iter()
            .filter(|p| p.steady.is_some())
            .map(|p| p.grid.period_steps)
            .min()
            .unwrap_or(u64::MAX);
        let ring_steps = (PERIOD_RING as u64 - 2).saturating_mul(m_min);
        let chunk = (chunk as u64).min(ring_steps).max(1) as u32;
        let submit_max = (ring_steps / chunk as u64).max(1);
        let mut state = vec![0f32; ns * count];
        let mut trackers = Vec::with_capacity(count);
        for (n, p) in preps.iter().enumerate() {
            place_state(kl, p.layout(), p.y0.iter().copied(), count, n, &mut state);
            let e0 = energy(&p.plant, &p.y0);
            trackers.push(GpuTracker::start(p.first_probe_step(), e0));
        }
        let sizes = BufferSizes::new(count, r, t, ns * count, probe_bytes.max(4));
        let mut pool = self
            .buffers
            .lock()
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        let b = BufferSet::ensure(&self.ctx, &mut pool, sizes, self.max_binding());
        let refs: Vec<&Prepared> = preps.iter().map(|p| &**p).collect();
        b.upload(&self.ctx, &refs, r, t, &state);
        b.write_trackers(&self.ctx, &trackers);
        b.write_dispatch(
            &self.ctx,
            &GpuDispatch {
                count: count as u32,
                chunk,
                _pad0: 0,
                _pad1: 0,
            },
        );
        let need: Vec<u64> = preps
            .iter()
            .map(|p| p.grid.steps.div_ceil(chunk as u64).max(1))
            .collect();
        let dispatches = need.iter().copied().max().unwrap_or(1);
        // Largest need from each instance on (non-increasing): dispatch j covers the
        // instances before the first whose suffix needs no more than j dispatches.
        let mut suffix = need.clone();
        for n in (0..count.saturating_sub(1)).rev() {
            suffix[n] = suffix[n].max(suffix[n + 1]);
        }
        let mut sorted = need.clone();
        sorted.sort_unstable();
        let wg = self.workgroup();
        // Instances before this one may still run (harmonic runs: from the trackers).
        let mut live = count;
        // A harmonic sub-batch's slots are compacted as instances finish (below): its live
        // prefix is what runs. Otherwise the needs decide.
        let groups_at = |j: u64, live: usize| {
            if harmonic {
                live.max(1) as u32
            } else {
                suffix.partition_point(|&x| x > j).max(1) as u32
            }
        };
        let mut per_submit = self.config.dispatches_per_submit.max(1) as u64;
        let mut done = 0u64;
        let mut seen = vec![0u32; count];
        // slot_to[slot]: the instance (index into `preps`) in buffer slot `slot`.
        let mut slot_to: Vec<usize> = (0..count).collect();
        while done < dispatches && live > 0 {
            if watch.cancel.load(Ordering::Relaxed) {
                return Ok(None);
            }
            let mut n = per_submit.min(dispatches - done);
            if harmonic {
                n = n.min(submit_max);
            }
            let t0 = Instant::now();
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
                pass.set_bind_group(BIND_GROUP, &b.bind, &[]);
                for j in done..done + n {
                    pass.dispatch_workgroups(groups_at(j, live).div_ceil(wg), 1, 1);
                }
            }
            self.ctx.queue.submit([enc.finish()]);
            self.wait()?;
            done += n;
            if t0.elapsed() > SUBMIT_TIME {
                per_submit = (per_submit / 2).max(1);
            }
            let finished = if harmonic {
                let back = b.read_back(
                    &self.ctx,
                    ReadSizes {
                        state: 0,
                        trackers: sizes.trackers,
                        probes: ring_bytes,
                        probes_from: ring_base * 4,
                    },
                )?;
                let mut tr: Vec<GpuTracker> = bytemuck::cast_slice(&back.trackers).to_vec();
                let rings: &[f32] = bytemuck::cast_slice(&back.probes);
                let slots = Slots {
                    to: &slot_to,
                    ring_base,
                };
                let stopped = feed(preps, &mut steady, &mut seen, &mut tr, rings, slots)?;
                if stopped {
                    b.write_trackers(&self.ctx, &tr);
                }
                live = tr
                    .iter()
                    .rposition(|t| t.status == status::RUNNING)
                    .map_or(0, |i| i + 1);
                let running = tr.iter().filter(|t| t.status == status::RUNNING).count();
                if running > 0 && running * COMPACT_BELOW < live && live > wg as usize {
                    // Move the running instances to the front so that whole workgroups run: a
                    // workgroup costs as much with one live lane as with all.
                    let back = b.read_back(
                        &self.ctx,
                        ReadSizes {
                            state: sizes.state,
                            trackers: 0,
                            probes: 0,
                            probes_from: 0,
                        },
                    )?;
                    let st: &[f32] = bytemuck::cast_slice(&back.state);
                    let order: Vec<usize> = (0..count)
                        .filter(|&k| tr[k].status == status::RUNNING)
                        .chain((0..count).filter(|&k| tr[k].status != status::RUNNING))
                        .collect();
                    let mut moved = vec![0f32; st.len()];
                    for s in 0..ns {
                        for (new, &old) in order.iter().enumerate() {
                            moved[s * count + new] = st[s * count + old];
                        }
                    }
                    tr = order.iter().map(|&k| tr[k]).collect();
                    slot_to = order.iter().map(|&k| slot_to[k]).collect();
                    let refs: Vec<&Prepared> = slot_to.iter().map(|&n| &*preps[n]).collect();
                    b.upload(&self.ctx, &refs, r, t, &moved);
                    b.write_trackers(&self.ctx, &tr);
                    live = running;
                }
                tr.iter().filter(|t| t.status != status::RUNNING).count() as u64
            } else {
                // Instances whose last dispatch ran are finished (or stopped early).
                sorted.partition_point(|&x| x <= done) as u64
            };
            if finished > watch.reported {
                (watch.progress)(finished - watch.reported);
                watch.reported = finished;
            }
        }
        let back = b.read_back(
            &self.ctx,
            ReadSizes {
                state: sizes.state,
                trackers: sizes.trackers,
                probes: probe_bytes,
                probes_from: 0,
            },
        )?;
        drop(pool);
        let st: &[f32] = bytemuck::cast_slice(&back.state);
        let tr: &[GpuTracker] = bytemuck::cast_slice(&back.trackers);
        let mut slot_of = vec![0usize; count];
        for (slot, &n) in slot_to.iter().enumerate() {
            slot_of[n] = slot;
        }
        let pr: &[f32] = if probe_bytes > 0 {
            bytemuck::cast_slice(&back.probes)
        } else {
            &[]
        };
        Ok(Some(
            steady
                .into_iter()
                .enumerate()
                .map(|(n, steady)| {
                    let p = &preps[n];
                    let o = p.gpu.probe_offset as usize;
                    let slot = slot_of[n];
                    KernelResult {
                        tracker: tr[slot],
                        state: (0..ns).map(|k| st[k * count + slot]).collect(),
                        probes: pr[o..o + p.probe_floats as usize].to_vec(),
                        steady,
                    }
                })
                .collect(),
        ))
    }

    /// Splits `idx` (instances of one stride) into sub-batches within the adapter's limits.
    pub(super) fn sub_batches(
        &self,
        preps: &[Option<Prepared>],
        idx: &[usize],
        r: usize,
        t: usize,
    ) -> Result<Vec<Vec<usize>>> {
        let max_count = self.max_count(r, t, self.workgroup());
        let lim = self.max_binding();
        let mut out: Vec<Vec<usize>> = vec![];
        let mut cur: Vec<usize> = vec![];
        let mut probe_bytes = 0u64;
        for &i in idx {
            let pb = preps[i]
                .as_ref()
                .map_or(0, |p| (p.probe_floats + p.ring_floats()) * 4);
            if pb > lim {
                return Err(GpuError::TooLarge {
                    index: i,
                    bytes: pb,
                    limit: lim,
                }
                .into());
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

/// A harmonic sub-batch's running instances are moved to the front of the buffers when fewer
/// than 1 in this many of the dispatched slots still runs.
const COMPACT_BELOW: usize = 2;

/// Where the instances sit: `to[slot]` is the instance in buffer slot `slot`, and the rings
/// start at float `ring_base` of the probe buffer.
struct Slots<'a> {
    to: &'a [usize],
    ring_base: u64,
}

/// Feeds the period records the kernel wrote since the last call (`seen` per instance) to the
/// instances' controllers, and marks the running instances whose window is complete as done in
/// `tr` (per slot); true when it marked any. `rings` is the probe buffer from the rings on.
fn feed(
    preps: &[&mut Prepared],
    steady: &mut [Option<Steady>],
    seen: &mut [u32],
    tr: &mut [GpuTracker],
    rings: &[f32],
    slots: Slots<'_>,
) -> Result<bool> {
    let ring_base = slots.ring_base;
    let mut stopped = false;
    for (slot, &n) in slots.to.iter().enumerate() {
        let Some(s) = &mut steady[n] else { continue };
        let t = &mut tr[slot];
        if t.periods - seen[n] > PERIOD_RING {
            return Err(GpuError::Readback(format!(
                "instance {n} completed {} load periods in one submission, more than its ring \
                 of {PERIOD_RING} holds",
                t.periods - seen[n]
            ))
            .into());
        }
        let base = (preps[n].gpu.ring_offset as u64 - ring_base) as usize;
        for j in seen[n]..t.periods {
            let o = base + ((j % PERIOD_RING) * PERIOD_FIELDS) as usize;
            let f = |i: usize| rings[o + i] as f64;
            s.push(PeriodRecord {
                x_start: f(0),
                v_start: f(1),
                cos: f(2),
                sin: f(3),
                x_min: f(4),
                x_max: f(5),
                pen_sr: f(6),
                pen_rn: f(7),
                // The kernel leaves the energy out (`PERIOD_FIELDS`): the residual is the final
                // state's (src/gpu/readback.rs).
                residual: f64::NAN,
            });
        }
        seen[n] = t.periods;
        if s.done() && t.status != status::NONFINITE {
            // The steps to the window's end, as the CPU paths count them (the step whose first
            // stage observed its last point), not how far the submission carried the instance,
            // which depends on the batch: no output depends on the submission's length.
            let m = preps[n].grid.period_steps as u32;
            let end = (s.periods() * m + 1).min(preps[n].gpu.steps);
            if t.status == status::RUNNING || t.steps_done != end {
                t.status = status::DONE;
                t.steps_done = end;
                stopped = true;
            }
        }
    }
    Ok(stopped)
}
