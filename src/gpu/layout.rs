//! Everything that crosses to the GPU, written once in Rust: the `#[repr(C)]` Pod structs (from
//! which `src/gpu/shader.rs` generates the WGSL `Dispatch`, `Instance` and `Tracker`), the
//! kernel's status, scenario and profile codes, the debug entry point's input and output order,
//! and the resource bindings. `tests/gpu_layout.rs` checks the generated WGSL against Rust's
//! layout with naga (sizes, offsets, WGSL alignment rules) and the bindings against naga's
//! reflection of the shader.

use crate::model::contact::FlankSum;
use crate::model::{Aux, Drive, PlantConstants};
use crate::observe::Trackers;
use bytemuck::{Pod, Zeroable};

/// One scalar member of a GPU struct as the WGSL declares it (nested structs flattened).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Member {
    /// Member name (the Rust field's, or the nested struct's field's).
    pub name: &'static str,
    /// Byte offset in the Rust struct.
    pub offset: usize,
    /// WGSL type (`f32`, `u32`).
    pub wgsl_type: &'static str,
}

/// A field type of a GPU struct: a 4-byte scalar with its WGSL name, or a `#[repr(C)]` struct of
/// such scalars whose members are spliced into the parent (same layout, since every member is
/// 4 bytes wide and 4-aligned in both languages).
pub trait WgslField {
    /// Appends the members of a field `name` at byte `offset`.
    fn flatten(name: &'static str, offset: usize, out: &mut Vec<Member>);
}

macro_rules! wgsl_scalar {
    ($t:ty, $w:literal) => {
        impl WgslField for $t {
            fn flatten(name: &'static str, offset: usize, out: &mut Vec<Member>) {
                out.push(Member {
                    name,
                    offset,
                    wgsl_type: $w,
                });
            }
        }
    };
}
wgsl_scalar!(f32, "f32");
wgsl_scalar!(u32, "u32");

/// Splices a struct whose `MEMBERS` are all f32.
fn splice_f32(members: &[(&'static str, usize)], offset: usize, out: &mut Vec<Member>) {
    out.extend(members.iter().map(|&(name, o)| Member {
        name,
        offset: offset + o,
        wgsl_type: "f32",
    }));
}

impl WgslField for PlantConstants<f32> {
    fn flatten(_: &'static str, offset: usize, out: &mut Vec<Member>) {
        splice_f32(PlantConstants::<f32>::MEMBERS, offset, out);
    }
}

impl WgslField for Trackers<f32> {
    fn flatten(_: &'static str, offset: usize, out: &mut Vec<Member>) {
        splice_f32(Trackers::<f32>::MEMBERS, offset, out);
    }
}

// SAFETY: both are `#[repr(C)]` with only f32 members (4-byte size and alignment), so they have
// no padding, every bit pattern is valid, and all-zero is a valid value.
unsafe impl Zeroable for PlantConstants<f32> {}
unsafe impl Pod for PlantConstants<f32> {}
unsafe impl Zeroable for Trackers<f32> {}
unsafe impl Pod for Trackers<f32> {}

macro_rules! gpu_struct {
    ($(#[doc = $sd:literal])* $name:ident = $wgsl:literal { $( $(#[doc = $d:literal])* $f:ident : $t:ty ),* $(,)? }) => {
        $(#[doc = $sd])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name {
            $( $(#[doc = $d])* pub $f: $t, )*
        }
        impl $name {
            /// Name of the generated WGSL struct.
            pub const WGSL_NAME: &'static str = $wgsl;
            /// Every scalar member as the WGSL declares it, in order (nested structs flattened).
            pub fn members() -> Vec<$crate::gpu::layout::Member> {
                let mut out = Vec::new();
                $( <$t as $crate::gpu::layout::WgslField>::flatten(stringify!($f), std::mem::offset_of!($name, $f), &mut out); )*
                out
            }
            /// The WGSL declaration of the struct.
            pub fn wgsl_decl() -> String {
                let mut s = format!("struct {} {{\n", $wgsl);
                for m in Self::members() {
                    s.push_str(&format!("    {}: {},\n", m.name, m.wgsl_type));
                }
                s.push_str("}\n");
                s
            }
        }
    };
}

// The peak kernel's uniform (src/gpu/peak.rs) is declared by the same macro.
pub(crate) use gpu_struct;

gpu_struct! {
    /// One dispatch's constants (WGSL `Dispatch`, a uniform).
    GpuDispatch = "Dispatch" {
        /// Instances in the batch.
        count: u32,
        /// Steps each live instance advances in this dispatch.
        chunk: u32,
        /// Padding.
        _pad0: u32,
        /// Padding.
        _pad1: u32,
    }
}

gpu_struct! {
    /// Per-instance constants (WGSL `Instance`): the f32 plant constants, then scenario, grid
    /// and probe schedule.
    GpuInstance = "Instance" {
        /// The right-hand side's constants (flattened into the WGSL struct).
        plant: PlantConstants<f32>,
        /// Step dt, s.
        dt: f32,
        /// Speed: ω_0, rad/s.
        omega0: f32,
        /// Speed: ramp duration, s.
        ramp_time: f32,
        /// Speed: constant load; harmonic: amplitude F_0, N.
        load: f32,
        /// Rollers N.
        rollers: u32,
        /// Threads n.
        threads: u32,
        /// [`scenario_code`].
        scenario: u32,
        /// [`profile_code`].
        profile: u32,
        /// Steps of the run.
        steps: u32,
        /// First step of the metric window (speed runs: the window weight of the drive).
        window_start: u32,
        /// Padding.
        _pad0: u32,
        /// Steps per load period (harmonic).
        period_steps: u32,
        /// Probe samples S.
        probe_samples: u32,
        /// steps / (S − 1) (steps = probe_q (S − 1) + probe_r, `ProbeSchedule::step_of`).
        probe_q: u32,
        /// steps mod (S − 1).
        probe_r: u32,
        /// Bit c set: channel `Channel::ALL[c]` is written.
        probe_mask: u32,
        /// First f32 of the instance's probe block; sample s, slot c at offset + s · channels + c.
        probe_offset: u32,
        /// Channels written per sample (popcount of the mask).
        probe_channels: u32,
        /// Harmonic runs: first f32 of the instance's ring of [`PERIOD_RING`] period records
        /// in the probe buffer.
        ring_offset: u32,
        /// Padding.
        _pad1: u32,
    }
}

gpu_struct! {
    /// Per-instance running trackers (WGSL `Tracker`), the kernel's `Observer`.
    GpuTracker = "Tracker" {
        /// Next step index to take.
        step: u32,
        /// A [`status`] code.
        status: u32,
        /// Next probe sample index.
        next_probe: u32,
        /// Step of the next probe sample ([`NO_PROBE`]: none).
        next_probe_step: u32,
        /// Steps taken when the run ended.
        steps_done: u32,
        /// Harmonic runs: load periods completed (records written to the ring).
        periods: u32,
        /// Padding.
        _pad1: u32,
        /// Padding.
        _pad2: u32,
        /// The running extrema (flattened into the WGSL struct).
        extrema: Trackers<f32>,
        /// E(0), J (set by the CPU; the energy-residual probe channel uses it).
        e0: f32,
        /// 1.0, set by the CPU: the kernel's Kahan sums multiply by it so that the driver cannot
        /// fold their compensation to zero (shaders/rk4.wgsl `kahan_add`).
        one: f32,
        /// Padding.
        _pad3: f32,
    }
}

impl GpuTracker {
    /// A tracker at step 0 with the Observer's initial values (±inf, sums at 0) and E(0) = `e0`.
    pub fn start(next_probe_step: u32, e0: f32) -> Self {
        GpuTracker {
            next_probe_step,
            e0,
            one: 1.0,
            extrema: Trackers::START.map(|v| v as f32),
            ..Default::default()
        }
    }
}

/// A struct the WGSL uses internally (never in a buffer) with the members of a Rust struct of
/// the model: the header declares it from [`WgslStruct::members`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WgslStruct {
    /// Name of the WGSL struct (and of its Rust twin).
    pub name: &'static str,
    /// Member names, every one an f32, in the order the WGSL declares them. The WGSL sets and
    /// reads them by name only, so the order changes no result.
    pub members: &'static [&'static str],
}

impl WgslStruct {
    /// The WGSL declaration of the struct.
    pub fn wgsl_decl(&self) -> String {
        let mut s = format!("struct {} {{\n", self.name);
        for m in self.members {
            s.push_str(&format!("    {m}: f32,\n"));
        }
        s.push_str("}\n");
        s
    }
}

/// Declares a [`WgslStruct`] for the Rust struct `$rust<f32>` with the listed fields, and a
/// pattern that names exactly those fields without `..`: a field added to or removed from the
/// Rust struct fails the build here until the list (and so the WGSL) follows.
macro_rules! wgsl_mirror {
    ($(#[doc = $sd:literal])* $konst:ident = $rust:ident { $($f:ident),* $(,)? }) => {
        $(#[doc = $sd])*
        pub const $konst: WgslStruct = WgslStruct {
            name: stringify!($rust),
            members: &[$(stringify!($f)),*],
        };
        const _: () = {
            #[allow(dead_code)]
            fn names_every_field(v: $rust<f32>) {
                let $rust { $($f: _),* } = v;
            }
        };
    };
}

wgsl_mirror! {
    /// WGSL `Drive`: [`Drive`] in f32 (the drive of one right-hand side evaluation).
    DRIVE = Drive { omega_in, load, window }
}

wgsl_mirror! {
    /// WGSL `Aux`: [`Aux`] in f32 (what the right-hand side reports for observation).
    AUX = Aux {
        friction,
        input_torque,
        force_sr,
        force_rn,
        penetration_sr,
        penetration_rn,
        power_in,
    }
}

wgsl_mirror! {
    /// WGSL `FlankSum`: [`FlankSum`] in f32 (one interface's flank sums).
    FLANK_SUM = FlankSum { force, magnitude, elastic }
}

/// The structs the WGSL mirrors from the model, in the order the header declares them.
pub const MIRRORED_STRUCTS: [WgslStruct; 3] = [DRIVE, AUX, FLANK_SUM];

/// 2π in f32 as `Scenario::drive_at` computes it (`T::c(2.0 * PI)`, rounded once): the WGSL
/// `TWO_PI` of the harmonic drive's phase and of the first harmonic's.
pub const TWO_PI: f32 = (2.0 * std::f64::consts::PI) as f32;

/// The most negative finite f32 (WGSL `NEG_BIG`): the kernel's −∞ where the CPU starts a running
/// maximum at −∞ (WGSL has no infinite literals).
pub const NEG_BIG: f32 = f32::MIN;

/// Tracker status codes (WGSL `STATUS_*`).
pub mod status {
    /// Still stepping.
    pub const RUNNING: u32 = 0;
    /// Finished, last point observed.
    pub const DONE: u32 = 1;
    /// Stopped on a non-finite state.
    pub const NONFINITE: u32 = 2;
    /// A dispatch was cut short by the driver's loop limit (the engine retries shorter).
    pub const LOOP_LIMIT: u32 = 3;
}

/// `GpuInstance::scenario` codes (WGSL `SCENARIO_*`).
pub mod scenario_code {
    /// Speed input against a constant load.
    pub const SPEED: u32 = 0;
    /// Harmonic load, screw held.
    pub const HARMONIC: u32 = 1;
}

/// `GpuInstance::profile` codes of speed runs (WGSL `PROFILE_*`).
pub mod profile_code {
    /// ω_in = ω_0 from t = 0.
    pub const STEP: u32 = 0;
    /// The smooth ramp.
    pub const RAMP: u32 = 1;
}

/// `GpuTracker::next_probe_step` when no probe sample is left (WGSL `NO_PROBE`).
pub const NO_PROBE: u32 = u32::MAX;

/// Clearance of padding threads and rollers: no flank ever touches (WGSL `PAD_CLEARANCE`), m.
pub const PAD_CLEARANCE: f32 = 3.0e38;

/// Where the kernel reads an instance's sorted clearances from during the run. The buffer is
/// the same for both (instance-minor: clearance k of instance n at k · count + n, so that
/// neighbouring invocations read neighbouring words); the kernels do the same arithmetic in the
/// same order, so they give bit-identical results (tests/gpu_clearances.rs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ClearanceLayout {
    /// Copied once per dispatch into a private array (registers on Mesa's llvmpipe/lavapipe,
    /// where that is much faster; a discrete GPU spills 2·R·T private words to memory).
    Private,
    /// Read from the storage buffer at every use: a warp's loads of one clearance coalesce
    /// into one transaction, and nothing spills.
    Coalesced,
}

impl ClearanceLayout {
    /// Both, in the order tests and tables list them.
    pub const ALL: [ClearanceLayout; 2] = [ClearanceLayout::Private, ClearanceLayout::Coalesced];

    /// The environment variable that overrides the adapter's default when
    /// `GpuConfig::clearances` is `None`: `private` or `coalesced`.
    pub const ENV: &'static str = "PRSM_GPU_CLEARANCES";

    /// Its name (what [`ClearanceLayout::ENV`] takes and `describe()` prints).
    pub fn name(self) -> &'static str {
        match self {
            ClearanceLayout::Private => "private",
            ClearanceLayout::Coalesced => "coalesced",
        }
    }

    /// The layout named `s` (case-insensitive, surrounding blanks ignored).
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|l| l.name().eq_ignore_ascii_case(s.trim()))
    }

    /// The default of an adapter type: the private copy on CPU-type adapters (the Mesa software
    /// rasterisers), coalesced reads on every GPU (discrete, integrated, virtual, other).
    pub fn for_device(device_type: wgpu::DeviceType) -> Self {
        if device_type == wgpu::DeviceType::Cpu {
            ClearanceLayout::Private
        } else {
            ClearanceLayout::Coalesced
        }
    }
}

impl std::fmt::Display for ClearanceLayout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Period records one instance's ring holds (WGSL `PERIOD_RING`): the host reads the rings
/// after every submission, and a submission is kept short enough that no instance completes
/// more periods than this in one (src/gpu/dispatch.rs).
pub const PERIOD_RING: u32 = 128;
/// f32 per period record (WGSL `PERIOD_FIELDS`), the fields of
/// `crate::observe::steady::PeriodRecord` in declaration order but its energy residual: the
/// kernel does not evaluate the energy (llvmpipe/lavapipe would evaluate it, masked, at every
/// step, which halved the engine's rate), so a GPU run's residual is its final state's.
pub const PERIOD_FIELDS: u32 = 8;

/// Every named u32 code the WGSL shares with Rust, with its WGSL name.
pub const SHARED_CODES: [(&str, u32); 11] = [
    ("STATUS_RUNNING", status::RUNNING),
    ("STATUS_DONE", status::DONE),
    ("STATUS_NONFINITE", status::NONFINITE),
    ("STATUS_LOOP_LIMIT", status::LOOP_LIMIT),
    ("SCENARIO_SPEED", scenario_code::SPEED),
    ("SCENARIO_HARMONIC", scenario_code::HARMONIC),
    ("PROFILE_STEP", profile_code::STEP),
    ("PROFILE_RAMP", profile_code::RAMP),
    ("NO_PROBE", NO_PROBE),
    ("PERIOD_RING", PERIOD_RING),
    ("PERIOD_FIELDS", PERIOD_FIELDS),
];

/// What the debug entry point `eval_rhs` reads per instance after the NS state entries, in
/// order (WGSL `EVAL_IN_*` give the positions).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvalInput {
    /// ω_in, rad/s.
    OmegaIn,
    /// F_a, N.
    Load,
    /// Window weight.
    Window,
}

impl EvalInput {
    /// The order in the buffer.
    pub const ALL: [EvalInput; 3] = [EvalInput::OmegaIn, EvalInput::Load, EvalInput::Window];

    /// Entry after the state.
    pub fn slot(self) -> usize {
        Self::ALL.iter().position(|&e| e == self).expect("listed")
    }
    /// WGSL constant holding [`EvalInput::slot`].
    pub fn wgsl_name(self) -> &'static str {
        match self {
            EvalInput::OmegaIn => "EVAL_IN_OMEGA_IN",
            EvalInput::Load => "EVAL_IN_LOAD",
            EvalInput::Window => "EVAL_IN_WINDOW",
        }
    }
}

/// What `eval_rhs` writes per instance after the NS derivatives, in order (WGSL `EVAL_OUT_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvalOutput {
    /// `Aux::friction`.
    Friction,
    /// `Aux::input_torque`.
    InputTorque,
    /// `Aux::force_sr`.
    ForceSr,
    /// `Aux::force_rn`.
    ForceRn,
    /// `Aux::penetration_sr`.
    PenetrationSr,
    /// `Aux::penetration_rn`.
    PenetrationRn,
    /// `Aux::power_in`.
    PowerIn,
    /// Stored energy E.
    Energy,
}

impl EvalOutput {
    /// The order in the buffer.
    pub const ALL: [EvalOutput; 8] = [
        EvalOutput::Friction,
        EvalOutput::InputTorque,
        EvalOutput::ForceSr,
        EvalOutput::ForceRn,
        EvalOutput::PenetrationSr,
        EvalOutput::PenetrationRn,
        EvalOutput::PowerIn,
        EvalOutput::Energy,
    ];

    /// Entry after the derivatives.
    pub fn slot(self) -> usize {
        Self::ALL.iter().position(|&e| e == self).expect("listed")
    }
    /// WGSL constant holding [`EvalOutput::slot`].
    pub fn wgsl_name(self) -> &'static str {
        match self {
            EvalOutput::Friction => "EVAL_OUT_FRICTION",
            EvalOutput::InputTorque => "EVAL_OUT_INPUT_TORQUE",
            EvalOutput::ForceSr => "EVAL_OUT_FORCE_SR",
            EvalOutput::ForceRn => "EVAL_OUT_FORCE_RN",
            EvalOutput::PenetrationSr => "EVAL_OUT_PENETRATION_SR",
            EvalOutput::PenetrationRn => "EVAL_OUT_PENETRATION_RN",
            EvalOutput::PowerIn => "EVAL_OUT_POWER_IN",
            EvalOutput::Energy => "EVAL_OUT_ENERGY",
        }
    }
}

/// How the kernel accesses a bound buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    StorageRead,
    /// `var<storage, read_write>`.
    StorageReadWrite,
}

/// The buffers of a sub-batch, one per binding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resource {
    /// [`GpuDispatch`].
    Dispatch,
    /// [`GpuInstance`] per instance.
    Instances,
    /// Sorted clearances, instance-fastest.
    Clearances,
    /// Kernel state, instance-fastest (debug entry: states then the drive).
    State,
    /// [`GpuTracker`] per instance.
    Trackers,
    /// Probe samples (debug entry: derivatives, aux and energy).
    Probes,
}

/// One resource binding of the kernel (group 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Binding {
    /// `@binding(n)`.
    pub binding: u32,
    /// Name of the WGSL global.
    pub name: &'static str,
    /// Its address space and access.
    pub access: Access,
    /// The buffer bound to it.
    pub resource: Resource,
}

/// Bind group of both entry points.
pub const BIND_GROUP: u32 = 0;

/// The kernel's bindings: the bind group layout and every bind group are built from this table,
/// and `tests/gpu_layout.rs` checks it against naga's reflection of the shader.
pub const BINDINGS: [Binding; 6] = [
    Binding {
        binding: 0,
        name: "dispatch",
        access: Access::Uniform,
        resource: Resource::Dispatch,
    },
    Binding {
        binding: 1,
        name: "instances",
        access: Access::StorageRead,
        resource: Resource::Instances,
    },
    Binding {
        binding: 2,
        name: "clearances",
        access: Access::StorageRead,
        resource: Resource::Clearances,
    },
    Binding {
        binding: 3,
        name: "state",
        access: Access::StorageReadWrite,
        resource: Resource::State,
    },
    Binding {
        binding: 4,
        name: "trackers",
        access: Access::StorageReadWrite,
        resource: Resource::Trackers,
    },
    Binding {
        binding: 5,
        name: "probes",
        access: Access::StorageReadWrite,
        resource: Resource::Probes,
    },
];

impl Access {
    /// The wgpu binding type.
    pub fn binding_type(self) -> wgpu::BindingType {
        let ty = match self {
            Access::Uniform => wgpu::BufferBindingType::Uniform,
            Access::StorageRead => wgpu::BufferBindingType::Storage { read_only: true },
            Access::StorageReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
        };
        wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        }
    }
}
