//! The kernel's WGSL source: a header generated from Rust for one batch shape, then the files
//! in `shaders/`, with every `// #unroll` loop expanded.
//!
//! The header carries every fact Rust and WGSL share, so the WGSL never restates one: the
//! strides, the compiled maxima, the state layout (from [`Layout`]), the clearance block index
//! (from [`ClearanceIndex`]), the structs that cross to the GPU (from `gpu_struct!` in
//! src/gpu/layout.rs) and those that mirror the model's `Drive`, `Aux` and `FlankSum` (from
//! `wgsl_mirror!`), the status / scenario / profile codes, the probe channel bits and the
//! channel switch (from [`Channel::ALL`]), the debug entry point's input and output order, and
//! the numeric constants `PAD_CLEARANCE`, `ENERGY_FLOOR`, `TWO_PI` and `NEG_BIG`. The `// #unroll`
//! limits of the files name [`UNROLL_THREADS_MAX`] and [`UNROLL_ROLLERS_MAX`], which the loader
//! reads from here.

use super::layout::{
    ClearanceLayout, EvalInput, EvalOutput, GpuDispatch, GpuInstance, GpuTracker, MIRRORED_STRUCTS,
    NEG_BIG, PAD_CLEARANCE, SHARED_CODES, TWO_PI,
};
use crate::model::layout::ClearanceIndex;
use crate::model::{Layout, Slot, MAX_ROLLERS, MAX_THREADS};
use crate::observe::Channel;
use crate::simulate::ENERGY_FLOOR;
use std::fmt::Write;

/// The header's names of the state's single entries (`const I_PHI: u32 = 0u;` …); the per-roller
/// blocks get index functions instead (`i_zsr(i)` …).
pub const SCALAR_SLOTS: [(&str, Slot); 10] = [
    ("I_PHI", Slot::Phi),
    ("I_OMEGA", Slot::Omega),
    ("I_XS", Slot::Xs),
    ("I_VS", Slot::Vs),
    ("I_VN", Slot::VN),
    ("I_W", Slot::Work),
    ("I_A", Slot::AbsWork),
    ("I_QV", Slot::QVelocity),
    ("I_QF", Slot::QFriction),
    ("I_QT", Slot::QTorque),
];

/// The WGSL files, concatenated in this order after the generated header (vello-style).
pub const SHADER_FILES: [(&str, &str); 2] = [
    (
        "shaders/model.wgsl",
        include_str!("../../shaders/model.wgsl"),
    ),
    ("shaders/rk4.wgsl", include_str!("../../shaders/rk4.wgsl")),
];

/// One kernel variant: the batch shape (the strides every private array and unrolled loop is
/// sized by) and where the clearances are read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ShaderShape {
    /// Roller stride R (the batch's largest roller count).
    pub rollers: u32,
    /// Thread stride T (the batch's largest thread count).
    pub threads: u32,
    /// Workgroup size.
    pub workgroup: u32,
    /// Private copy or coalesced reads of the clearances.
    pub clearances: ClearanceLayout,
    /// The code the batch needs beyond the strides.
    pub features: KernelFeatures,
}

/// What a batch needs of the kernel beyond its strides. Code that only some batches run is left
/// out of the kernels of the others: on llvmpipe/lavapipe, whose invocations are SIMD lanes, a
/// branch no lane takes still runs (masked), and a loop body runs at least once. Leaving code
/// out changes no arithmetic of the code that stays, so no result changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct KernelFeatures {
    /// Some instance has a negative clearance (interference): the loops over the opposite
    /// flanks (docs/model.md §4) exist.
    pub interference: bool,
    /// Some instance samples probes: the probe loop exists.
    pub probes: bool,
    /// Some instance samples the energy residual: the stored energy is evaluated.
    pub energy_probe: bool,
}

impl KernelFeatures {
    /// Every feature: a kernel that runs any batch.
    pub const ALL: KernelFeatures = KernelFeatures {
        interference: true,
        probes: true,
        energy_probe: true,
    };
}

impl ShaderShape {
    /// The kernel's state layout: an R-roller layout (narrower instances pad rollers n..R).
    pub fn layout(&self) -> Layout {
        Layout::new(self.rollers as usize)
    }
    /// True when the thread loops are too long to unroll.
    pub fn rolled(&self) -> bool {
        self.threads > UNROLL_THREADS_MAX
    }
    /// True when the kernel copies the clearances into a private array: the
    /// [`ClearanceLayout::Private`] variant, and only while the thread loops unroll (a rolled
    /// loop would index the copy per lane through memory, so a rolled kernel reads storage).
    pub fn private_copy(&self) -> bool {
        self.clearances == ClearanceLayout::Private && !self.rolled()
    }
    /// Where the clearances of each (interface, roller) block sit, in strides R and T.
    pub fn clearance_index(&self) -> ClearanceIndex {
        ClearanceIndex::new(self.rollers as usize, self.threads as usize)
    }
    /// Entries of the private clearance copy (a single dummy entry without one).
    pub fn private_clearances(&self) -> u32 {
        if self.private_copy() {
            to_u32(self.clearance_index().len())
        } else {
            1
        }
    }
    /// (interface, roller) clearance blocks.
    pub fn blocks(&self) -> u32 {
        to_u32(self.clearance_index().blocks())
    }
    /// The named trip counts and unroll limits `// #unroll` loops may use.
    fn trip_counts(&self) -> [(&'static str, u32); 7] {
        [
            ("R", self.rollers),
            ("T", self.threads),
            ("NS", to_u32(self.layout().len())),
            ("CL", self.private_clearances()),
            ("NB", self.blocks()),
            UNROLL_LIMITS[0],
            UNROLL_LIMITS[1],
        ]
    }
}

/// The generated header followed by the WGSL files with every `// #unroll` loop expanded
/// (see [`expand_unroll`]), for the [`ClearanceLayout::Private`] variant.
pub fn shader_source(rollers: u32, threads: u32, workgroup: u32) -> String {
    kernel_source(ShaderShape {
        rollers,
        threads,
        workgroup,
        clearances: ClearanceLayout::Private,
        features: KernelFeatures::ALL,
    })
}

/// The kernel of one variant: the generated header followed by the WGSL files with every
/// `// #unroll` loop expanded (see [`expand_unroll`]).
pub fn kernel_source(shape: ShaderShape) -> String {
    expand_unroll(&raw_kernel_source(shape), &shape.trip_counts())
}

/// Thread loops are unrolled up to this trip count (`// #unroll UNROLL_THREADS_MAX` in the
/// WGSL), roller loops up to [`UNROLL_ROLLERS_MAX`] (`// #unroll UNROLL_ROLLERS_MAX`); the loop
/// budget of the runner (src/gpu/budget.rs) reads the same constants.
pub const UNROLL_THREADS_MAX: u32 = 32;
/// See [`UNROLL_THREADS_MAX`].
pub const UNROLL_ROLLERS_MAX: u32 = 8;
/// The limits a `// #unroll` marker of the shader files names, by the names the markers use.
pub const UNROLL_LIMITS: [(&str, u32); 2] = [
    ("UNROLL_THREADS_MAX", UNROLL_THREADS_MAX),
    ("UNROLL_ROLLERS_MAX", UNROLL_ROLLERS_MAX),
];

fn to_u32(v: usize) -> u32 {
    u32::try_from(v).expect("fits u32")
}

/// Expands each loop preceded by a line `// #unroll` (or `// #unroll M`, only when the trip
/// count is at most M, a literal or one of `consts`): the loop must read
/// `for (var X = 0u; X < N; X++) {` with N a literal (`4u`) or one of `consts`, and is replaced
/// by N blocks `{ let X = ku; body }`. Nested marked loops expand too. Unmarked loops stay.
pub fn expand_unroll(src: &str, consts: &[(&str, u32)]) -> String {
    let lines: Vec<&str> = src.lines().collect();
    let mut out = String::with_capacity(src.len() * 4);
    expand_lines(&lines, consts, &mut out);
    out
}

fn expand_lines(lines: &[&str], consts: &[(&str, u32)], out: &mut String) {
    let mut i = 0;
    while i < lines.len() {
        let marker = lines[i]
            .trim()
            .strip_prefix("// #unroll")
            .filter(|r| r.is_empty() || r.starts_with(' '));
        if let (Some(limit), true) = (marker, i + 1 < lines.len()) {
            let limit = match limit.trim() {
                "" => u32::MAX,
                l => {
                    lookup(consts, l).unwrap_or_else(|| panic!("unknown `// #unroll` limit `{l}`"))
                }
            };
            let head = lines[i + 1].trim();
            let parsed = head
                .strip_prefix("for (var ")
                .and_then(|r| r.split_once(" = 0u; "))
                .and_then(|(var, r)| r.strip_prefix(&format!("{var} < ")).map(|r| (var, r)))
                .and_then(|(var, r)| r.strip_suffix(&format!("; {var}++) {{")).map(|n| (var, n)));
            let (var, n) = parsed.unwrap_or_else(|| {
                panic!(
                    "`// #unroll` must precede `for (var X = 0u; X < N; X++) {{`, found `{head}`"
                )
            });
            let count =
                lookup(consts, n).unwrap_or_else(|| panic!("unknown trip count `{n}` in `{head}`"));
            // The body runs to the brace that closes the loop.
            let mut depth = 1i32;
            let mut end = i + 2;
            while end < lines.len() {
                depth +=
                    lines[end].matches('{').count() as i32 - lines[end].matches('}').count() as i32;
                if depth == 0 {
                    break;
                }
                end += 1;
            }
            let body = &lines[i + 2..end];
            if count > limit {
                // Too long to unroll here: keep the loop (its inner marked loops may expand).
                out.push_str(lines[i + 1]);
                out.push('\n');
                expand_lines(body, consts, out);
                out.push_str(lines[end]);
                out.push('\n');
                i = end + 1;
                continue;
            }
            for k in 0..count {
                out.push_str(&format!("{{ let {var} = {k}u;\n"));
                expand_lines(body, consts, out);
                out.push_str("}\n");
            }
            i = end + 1;
        } else {
            out.push_str(lines[i]);
            out.push('\n');
            i += 1;
        }
    }
}

/// The value of `n`: one of `consts`, else a u32 literal (`4u` or `4`).
fn lookup(consts: &[(&str, u32)], n: &str) -> Option<u32> {
    consts
        .iter()
        .find(|(name, _)| *name == n)
        .map(|c| c.1)
        .or_else(|| n.trim_end_matches('u').parse().ok())
}

/// The header and the WGSL files as written (loops not expanded; valid WGSL too), for the
/// [`ClearanceLayout::Private`] variant.
pub fn raw_shader_source(rollers: u32, threads: u32, workgroup: u32) -> String {
    raw_kernel_source(ShaderShape {
        rollers,
        threads,
        workgroup,
        clearances: ClearanceLayout::Private,
        features: KernelFeatures::ALL,
    })
}

/// The header of `shape` and the WGSL files as written (loops not expanded; valid WGSL too).
pub fn raw_kernel_source(shape: ShaderShape) -> String {
    let mut s = header(shape);
    for (name, text) in SHADER_FILES {
        s.push_str(&format!("\n// ---- {name} ----\n"));
        s.push_str(text);
    }
    s
}

/// An f32 as a WGSL literal that denotes exactly it: its exact value written as the shortest
/// f64 decimal (WGSL reads the literal as an abstract float, exact here, then converts to f32
/// without rounding).
pub fn wgsl_f32(x: f32) -> String {
    format!("{:?}", x as f64)
}

/// WGSL name of a probe channel's bit constant (`CH_FRICTION_FORCE`).
pub fn channel_const(c: Channel) -> String {
    format!("CH_{}", c.name().to_uppercase())
}

/// WGSL function that gives a probe channel's value at the step point (`probe_friction_force`):
/// shaders/rk4.wgsl defines one per channel, and the header's `probe_value` calls them.
pub fn channel_fn(c: Channel) -> String {
    format!("probe_{}", c.name())
}

/// The generated header of one batch shape.
pub fn header(shape: ShaderShape) -> String {
    let l = shape.layout();
    let u = |s: &mut String, name: &str, v: usize| {
        let v = u32::try_from(v).expect("fits u32");
        writeln!(s, "const {name}: u32 = {v}u;").expect("write to String");
    };
    let mut s = format!(
        "// Generated by src/gpu/shader.rs for R = {}, T = {}, WG = {}, {} clearances, {:?}:\n\
         // every constant, struct and function below is written from its Rust definition; the\n\
         // WGSL files only use them.\n",
        shape.rollers, shape.threads, shape.workgroup, shape.clearances, shape.features
    );
    s.push_str("\n// Batch shape and compiled maxima (src/model/params.rs).\n");
    u(&mut s, "R", shape.rollers as usize);
    u(&mut s, "T", shape.threads as usize);
    u(&mut s, "WG", shape.workgroup as usize);
    u(&mut s, "MAX_ROLLERS", MAX_ROLLERS as usize);
    u(&mut s, "MAX_THREADS", MAX_THREADS as usize);

    s.push_str(
        "\n// State layout (src/model/layout.rs, R rollers): NP physical entries, NS in all.\n",
    );
    u(&mut s, "NP", l.physical());
    u(&mut s, "NS", l.len());
    for (name, slot) in SCALAR_SLOTS {
        u(&mut s, name, l.index(slot));
    }
    for (name, slot) in [
        ("i_zsr", Slot::ZSr(0)),
        ("i_zrn", Slot::ZRn(0)),
        ("i_vr", Slot::VR(0)),
        ("i_beta", Slot::Beta(0)),
    ] {
        writeln!(
            s,
            "fn {name}(i: u32) -> u32 {{ return {}u + i; }}",
            l.index(slot)
        )
        .expect("write to String");
    }
    let ci = shape.clearance_index();
    s.push_str(
        "// Clearance blocks [interface][roller][thread] (ClearanceIndex in src/model/layout.rs,\n\
         // affine in (interface, roller)).\n",
    );
    u(&mut s, "CL_STRIDE_INTERFACE", ci.interface_stride());
    u(&mut s, "CL_STRIDE_ROLLER", ci.roller_stride());
    s.push_str(
        "fn cl_base(iface: u32, i: u32) -> u32 { \
         return iface * CL_STRIDE_INTERFACE + i * CL_STRIDE_ROLLER; }\n",
    );
    s.push_str(
        "// Clearances from a private copy of CL entries (CL_PRIVATE), else from storage at every\n\
         // use (CL = 1, a dummy); clearance blocks.\n",
    );
    writeln!(s, "const CL_PRIVATE: bool = {};", shape.private_copy()).expect("write to String");
    let f = shape.features;
    s.push_str(
        "// Code this batch needs: opposite-flank loops, probes, the energy residual probe.\n",
    );
    writeln!(s, "const INTERFERENCE: bool = {};", f.interference).expect("write to String");
    writeln!(s, "const PROBES: bool = {};", f.probes).expect("write to String");
    writeln!(s, "const ENERGY_PROBE: bool = {};", f.energy_probe).expect("write to String");
    u(&mut s, "CL", shape.private_clearances() as usize);
    u(&mut s, "NB", shape.blocks() as usize);

    s.push_str("\n// Codes (src/gpu/layout.rs).\n");
    for (name, v) in SHARED_CODES {
        u(&mut s, name, v as usize);
    }
    s.push_str(
        "// Probe channel bits of `probe_mask`, in the order of `Channel::ALL` (src/observe.rs).\n",
    );
    for (bit, c) in Channel::ALL.into_iter().enumerate() {
        u(&mut s, &channel_const(c), bit);
    }
    u(&mut s, "N_CHANNELS", Channel::ALL.len());
    s.push_str(
        "// Channel c of the step point held in ys: probe_<channel> (shaders/rk4.wgsl) for each.\n\
         fn probe_value(c: u32, p: Instance, x_n: f32, aux: Aux) -> f32 {\n    \
         var v = 0.0;\n    switch c {\n",
    );
    for c in Channel::ALL {
        writeln!(
            s,
            "        case {}: {{ v = {}(p, x_n, aux); }}",
            channel_const(c),
            channel_fn(c)
        )
        .expect("write to String");
    }
    s.push_str("        default: {}\n    }\n    return v;\n}\n");
    s.push_str("// eval_rhs: inputs after the NS states, outputs after the NS derivatives.\n");
    for e in EvalInput::ALL {
        u(&mut s, e.wgsl_name(), e.slot());
    }
    u(&mut s, "EVAL_IN", EvalInput::ALL.len());
    for e in EvalOutput::ALL {
        u(&mut s, e.wgsl_name(), e.slot());
    }
    u(&mut s, "EVAL_OUT", EvalOutput::ALL.len());

    s.push_str("\n// Clearance of padding threads and rollers, m (src/gpu/layout.rs).\n");
    writeln!(s, "const PAD_CLEARANCE: f32 = {};", wgsl_f32(PAD_CLEARANCE))
        .expect("write to String");
    s.push_str("// Floor of A in the energy residual, J (src/simulate.rs, in f32).\n");
    writeln!(
        s,
        "const ENERGY_FLOOR: f32 = {};",
        wgsl_f32(ENERGY_FLOOR as f32)
    )
    .expect("write to String");
    s.push_str("// 2π as the CPU's drive computes it in f32 (src/gpu/layout.rs TWO_PI).\n");
    writeln!(s, "const TWO_PI: f32 = {};", wgsl_f32(TWO_PI)).expect("write to String");
    s.push_str("// Most negative f32: stands for -inf in running maxima (no infinite literals).\n");
    writeln!(s, "const NEG_BIG: f32 = {};", wgsl_f32(NEG_BIG)).expect("write to String");

    s.push_str("\n// Structs that cross to the GPU (src/gpu/layout.rs).\n");
    for decl in [
        GpuDispatch::wgsl_decl(),
        GpuInstance::wgsl_decl(),
        GpuTracker::wgsl_decl(),
    ] {
        s.push_str(&decl);
    }
    s.push_str(
        "// The model's Drive, Aux and FlankSum in f32 (src/model/rhs.rs, src/model/contact.rs).\n",
    );
    for m in MIRRORED_STRUCTS {
        s.push_str(&m.wgsl_decl());
    }
    s
}
