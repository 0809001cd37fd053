//! From what the kernel leaves for an instance to its [`Outcome`]: the probe block unpacked into
//! series, the trackers widened into an [`Observer`], and the run ended by the same
//! [`finish_rk4`] as the CPU's `run_rk4`.

use super::layout::{status, GpuTracker};
use super::pack::{channel_bit, Prepared};
use crate::model::Layout;
use crate::observe::{Channel, Observer, ProbeSchedule, ProbeSeries, Status};
use crate::scenario::Scenario;
use crate::simulate::{finish_rk4, Instance, Outcome, Rk4End};

/// What the kernel leaves for one instance.
#[derive(Debug, Clone)]
pub(super) struct KernelResult {
    /// Its tracker.
    pub tracker: GpuTracker,
    /// Final state, kernel layout.
    pub state: Vec<f32>,
    /// Its probe block: sample s, slot c at s · channels + c.
    pub probes: Vec<f32>,
    /// Harmonic runs: the controller its period records went to.
    pub steady: Option<crate::observe::steady::Steady>,
}

/// Status of a run from its tracker: finished, non-finite, or not finished (a dispatch the
/// loop-limit retry could not save), reported as diverged.
fn run_status(code: u32) -> Status {
    match code {
        status::DONE => Status::Ok,
        status::NONFINITE => Status::Nonfinite,
        _ => Status::Diverged,
    }
}

/// Metrics of one instance from the kernel's result (`kernel`: the kernel's state layout).
pub(super) fn outcome(
    inst: &Instance,
    p: &Prepared,
    kernel: Layout,
    res: &KernelResult,
) -> Outcome {
    let grid = &p.grid;
    let tr = &res.tracker;
    let probes = &res.probes;
    let sched = ProbeSchedule {
        samples: p.gpu.probe_samples,
        steps: grid.steps,
    };
    let written = if p.gpu.probe_mask == 0 {
        0
    } else {
        tr.next_probe as usize
    };
    // Slot of channel c within a sample: the number of lower mask bits set.
    let slot_of =
        |c: Channel| (p.gpu.probe_mask & (channel_bit(c).wrapping_sub(1))).count_ones() as usize;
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
    let obs = Observer::from_raw(
        &inst.scenario,
        tr.extrema.map(f64::from),
        series,
        friction_series,
        res.steady.clone(),
    );
    let l = p.layout();
    let y: Vec<f32> = (0..l.len())
        .map(|k| res.state[kernel.remap(l, k)])
        .collect();
    finish_rk4(
        inst,
        grid,
        &p.plant,
        obs,
        Rk4End {
            y: &y,
            e0: tr.e0 as f64,
            status: run_status(tr.status),
            steps: tr.steps_done as u64,
            final_point: tr.status == status::DONE && tr.steps_done as u64 == grid.steps,
        },
    )
}
