//! Packing instances for the kernel: the per-instance [`GpuInstance`], the initial state and the
//! clearances, laid out instance-fastest in the kernel's roller and thread strides.

use super::layout::{profile_code, scenario_code, GpuInstance, NO_PROBE, PAD_CLEARANCE};
use super::shader::KernelFeatures;
use crate::error::Result;
use crate::model::layout::ClearanceIndex;
use crate::model::{Layout, Plant};
use crate::observe::{Channel, ProbeSchedule};
use crate::scenario::{Grid, Profile, Scenario};
use crate::simulate::Instance;

/// An instance prepared for the kernel.
pub(super) struct Prepared {
    /// Its kernel constants (`probe_offset` is set per sub-batch).
    pub gpu: GpuInstance,
    /// The f32 plant (the CPU forms E(0) and E(T) with it, as `run_rk4::<f32>` does).
    pub plant: Plant<f32>,
    /// Initial state, instance layout.
    pub y0: Vec<f32>,
    /// The step grid.
    pub grid: Grid,
    /// f32 values of this instance's probe block.
    pub probe_floats: u64,
    /// Harmonic runs: the settings of the controller its period records go to.
    pub steady: Option<crate::observe::steady::SteadyConfig>,
    /// The steps it is expected to take (`Instance::expected_steps`), for the longest-first
    /// order.
    pub expected_steps: u64,
}

impl Prepared {
    /// f32 values of this instance's ring of period records (harmonic runs), after every
    /// probe block of its sub-batch.
    pub fn ring_floats(&self) -> u64 {
        if self.steady.is_some() {
            (super::layout::PERIOD_RING * super::layout::PERIOD_FIELDS) as u64
        } else {
            0
        }
    }

    /// The instance's state layout.
    pub fn layout(&self) -> Layout {
        self.plant.layout
    }
    /// Threads per roller and interface.
    pub fn threads(&self) -> usize {
        self.plant.threads
    }
    /// True when a clearance is negative (interference): the kernel then needs its loops over
    /// the opposite flanks.
    pub fn interferes(&self) -> bool {
        self.plant.clearances.iter().any(|&c| c < 0.0)
    }
    /// Step of the first probe sample, or [`NO_PROBE`] when nothing is sampled.
    pub fn first_probe_step(&self) -> u32 {
        if self.gpu.probe_mask == 0 {
            NO_PROBE
        } else {
            0
        }
    }
}

/// The kernel features the instances `preps` need (see [`KernelFeatures`]).
pub(super) fn features<'a>(preps: impl IntoIterator<Item = &'a Prepared>) -> KernelFeatures {
    let energy = channel_bit(Channel::EnergyResidual);
    let mut f = KernelFeatures {
        interference: false,
        probes: false,
        energy_probe: false,
    };
    for p in preps {
        f.interference |= p.interferes();
        f.probes |= p.gpu.probe_mask != 0;
        f.energy_probe |= p.gpu.probe_mask & energy != 0;
    }
    f
}

/// Bit of channel `c` in `probe_mask`: its position in [`Channel::ALL`].
pub(super) fn channel_bit(c: Channel) -> u32 {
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
    let (scenario, profile, omega0, ramp_time, load) = match &inst.scenario {
        Scenario::Speed(s) => (
            scenario_code::SPEED,
            match s.profile {
                Profile::Step => profile_code::STEP,
                Profile::Ramp => profile_code::RAMP,
            },
            s.omega as f32,
            s.ramp_time as f32,
            s.load as f32,
        ),
        Scenario::Harmonic(h) => (
            scenario_code::HARMONIC,
            profile_code::STEP,
            0.0,
            0.0,
            h.load_amplitude as f32,
        ),
    };
    let s1 = (sched.samples - 1) as u64;
    GpuInstance {
        plant: plant.constants,
        dt: grid.dt as f32,
        omega0,
        ramp_time,
        load,
        rollers: plant.layout.rollers as u32,
        threads: plant.threads as u32,
        scenario,
        profile,
        steps: grid.steps as u32,
        window_start: grid.window_start as u32,
        _pad0: 0,
        period_steps: grid.period_steps as u32,
        probe_samples: sched.samples,
        probe_q: (grid.steps / s1) as u32,
        probe_r: (grid.steps % s1) as u32,
        probe_mask: mask,
        probe_offset: 0,
        probe_channels: mask.count_ones(),
        ring_offset: 0,
        _pad1: 0,
    }
}

/// Prepares one instance: grid, f32 plant, probe mask and initial state.
pub(super) fn prepare(inst: &Instance) -> Result<Prepared> {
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
        plant,
        gpu,
        y0,
        grid,
        expected_steps: inst.expected_steps(),
        steady: match &inst.scenario {
            Scenario::Harmonic(h) => Some(crate::observe::steady::SteadyConfig::of(h)),
            Scenario::Speed(_) => None,
        },
    })
}

/// Writes `y` (instance `n` of `count`, layout `from`) into the instance-fastest kernel buffer
/// `out` of layout `kernel`.
pub(super) fn place_state(
    kernel: Layout,
    from: Layout,
    y: impl IntoIterator<Item = f32>,
    count: usize,
    n: usize,
    out: &mut [f32],
) {
    for (k, v) in y.into_iter().enumerate() {
        out[kernel.remap(from, k) * count + n] = v;
    }
}

/// The clearances of a sub-batch, instance-fastest in strides (r, t):
/// `ClearanceIndex::new(r, t).entry(iface, i, j) * count + n`; padding threads and rollers get
/// [`PAD_CLEARANCE`].
pub(super) fn pack_clearances(preps: &[&Prepared], r: usize, t: usize) -> Vec<f32> {
    let count = preps.len();
    let into = ClearanceIndex::new(r, t);
    let mut clear = vec![PAD_CLEARANCE; into.len() * count];
    for (n, p) in preps.iter().enumerate() {
        let from = p.plant.clearance_index();
        for iface in 0..ClearanceIndex::INTERFACES {
            for i in 0..from.rollers {
                for j in 0..from.threads {
                    clear[into.entry(iface, i, j) * count + n] =
                        p.plant.clearances[from.entry(iface, i, j)];
                }
            }
        }
    }
    clear
}
