//! The WGSL and the Rust structs that cross to the GPU agree, and every shader validates:
//! naga parses the concatenated source (as the loader builds it: generated header, then the
//! files) for several batch shapes and validates it; naga's layout of each generated struct
//! (WGSL alignment rules included) must equal Rust's repr(C) sizes and offsets; the generated
//! constants must read back as Rust's values; and every resource binding of the shader must
//! match the `BINDINGS` table by name. The same holds for the peak kernel (shaders/peak.wgsl).
//! No adapter needed.

use prsm::gpu::layout::{
    Access, EvalInput, EvalOutput, Member, BIND_GROUP, MIRRORED_STRUCTS, NEG_BIG, NO_PROBE,
    PAD_CLEARANCE, SHARED_CODES, TWO_PI,
};
use prsm::gpu::peak::{
    peak_source, PeakParams, PARAMS_BINDING, PEAK_FILE, SUMS_BINDING, UNROLL, WORKGROUP,
};
use prsm::gpu::shader::{
    channel_const, channel_fn, SCALAR_SLOTS, UNROLL_LIMITS, UNROLL_THREADS_MAX,
};
use prsm::gpu::{
    kernel_source, shader_source, ClearanceLayout, GpuDispatch, GpuInstance, GpuTracker,
    KernelFeatures, ShaderShape, BINDINGS, SHADER_FILES,
};
use prsm::model::layout::ClearanceIndex;
use prsm::model::{Layout, Value, MAX_ROLLERS, MAX_THREADS};
use prsm::observe::Channel;
use prsm::simulate::ENERGY_FLOOR;

fn module(r: u32, t: u32, wg: u32) -> naga::Module {
    parse(&shader_source(r, t, wg), &format!("R={r}, T={t}"))
}

fn parse(src: &str, what: &str) -> naga::Module {
    naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("WGSL ({what}) does not parse:\n{}", e.emit_to_string(src)))
}

fn variant(r: u32, t: u32, clearances: ClearanceLayout) -> naga::Module {
    with_features(r, t, clearances, KernelFeatures::ALL)
}

fn with_features(
    r: u32,
    t: u32,
    clearances: ClearanceLayout,
    features: KernelFeatures,
) -> naga::Module {
    let shape = ShaderShape {
        rollers: r,
        threads: t,
        workgroup: 64,
        clearances,
        features,
    };
    parse(
        &kernel_source(shape),
        &format!("R={r}, T={t}, {clearances}"),
    )
}

fn validate(m: &naga::Module, what: &str) -> naga::valid::ModuleInfo {
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::default(),
    )
    .validate(m)
    .unwrap_or_else(|e| panic!("{what} fails naga validation: {e:?}"))
}

#[test]
fn every_shader_validates_for_every_stride_extreme() {
    for (r, t) in [
        (1, 1),
        (5, 20),
        (MAX_ROLLERS, MAX_THREADS),
        (16, 1),
        (1, 64),
    ] {
        for layout in ClearanceLayout::ALL {
            let m = variant(r, t, layout);
            validate(&m, &format!("R={r} T={t} {layout}"));
            for entry in ["step_chunk", "eval_rhs"] {
                assert!(
                    m.entry_points.iter().any(|e| e.name == entry),
                    "entry point {entry} missing"
                );
            }
        }
    }
    // Each file is non-empty and names where its shared declarations come from.
    for (name, text) in SHADER_FILES {
        assert!(!text.trim().is_empty(), "{name} is empty");
    }
    assert!(
        SHADER_FILES[0].1.contains("src/gpu/layout.rs"),
        "model.wgsl names its Rust twin"
    );
}

/// The files declare none of what the header generates (a second copy could drift).
#[test]
fn shader_files_do_not_restate_generated_declarations() {
    for (name, text) in SHADER_FILES {
        for decl in [
            "struct Dispatch",
            "struct Instance",
            "struct Tracker",
            "const NS:",
            "const NP:",
            "const PAD_CLEARANCE",
            "const ENERGY_FLOOR",
            "const STATUS_",
            "const CH_",
            "const SCENARIO_",
            "const PROFILE_",
            "const NO_PROBE",
            "const MAX_ROLLERS",
            "fn i_zsr",
            "struct Drive",
            "struct Aux",
            "struct FlankSum",
            "const NEG_BIG",
            "const TWO_PI",
            "6.283",
            "fn cl_base",
            "case CH_",
        ] {
            assert!(!text.contains(decl), "{name} declares `{decl}` itself");
        }
    }
    for decl in [
        "struct PeakParams",
        "@binding",
        "const WG",
        "const UNROLL",
        "@workgroup_size(6",
    ] {
        assert!(
            !PEAK_FILE.contains(decl),
            "peak.wgsl declares `{decl}` itself"
        );
    }
}

/// Every `// #unroll` limit in the files names a Rust constant, never a number that could
/// drift from it.
#[test]
fn unroll_limits_name_their_rust_constants() {
    let mut named = 0;
    for (name, text) in SHADER_FILES
        .into_iter()
        .chain([("shaders/peak.wgsl", PEAK_FILE)])
    {
        for line in text.lines() {
            let Some(limit) = line.trim().strip_prefix("// #unroll") else {
                continue;
            };
            let limit = limit.trim();
            assert!(
                limit.is_empty() || UNROLL_LIMITS.iter().any(|(n, _)| *n == limit),
                "{name}: `{}` is not one of {UNROLL_LIMITS:?}",
                line.trim()
            );
            named += usize::from(!limit.is_empty());
        }
    }
    assert!(named > 0, "model.wgsl bounds its thread and roller loops");
    // The limits act: thread loops unroll up to UNROLL_THREADS_MAX and stay loops beyond it.
    let thread_loop = "for (var j = 0u; j < T; j++) {";
    assert!(!shader_source(2, UNROLL_THREADS_MAX, 64).contains(thread_loop));
    assert!(shader_source(2, UNROLL_THREADS_MAX + 1, 64).contains(thread_loop));
}

fn check_struct(m: &naga::Module, wgsl: &str, size: usize, members: &[Member]) {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(m.to_ctx()).expect("layout");
    let (handle, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(wgsl))
        .unwrap_or_else(|| panic!("struct {wgsl} not in the WGSL"));
    let naga::TypeInner::Struct { members: wm, span } = &ty.inner else {
        panic!("{wgsl} is not a struct")
    };
    assert_eq!(
        *span as usize, size,
        "{wgsl}: WGSL size {span} vs Rust {size}"
    );
    assert_eq!(
        layouter[handle].size as usize, size,
        "{wgsl}: laid-out size"
    );
    let names: Vec<_> = wm
        .iter()
        .map(|x| x.name.clone().unwrap_or_default())
        .collect();
    let rust: Vec<_> = members.iter().map(|m| m.name.to_string()).collect();
    assert_eq!(names, rust, "{wgsl}: member names and order");
    for (w, r) in wm.iter().zip(members) {
        assert_eq!(
            w.offset as usize, r.offset,
            "{wgsl}.{}: WGSL offset {} vs Rust {}",
            r.name, w.offset, r.offset
        );
        let scalar = match m.types[w.ty].inner {
            naga::TypeInner::Scalar(s) => s,
            ref t => panic!("{wgsl}.{}: not a scalar: {t:?}", r.name),
        };
        let want = match r.wgsl_type {
            "f32" => naga::Scalar::F32,
            "u32" => naga::Scalar::U32,
            t => panic!("{wgsl}.{}: unexpected type {t}", r.name),
        };
        assert_eq!(scalar, want, "{wgsl}.{}: type", r.name);
    }
}

#[test]
fn shared_structs_match_rust() {
    let m = module(5, 20, 64);
    for s in MIRRORED_STRUCTS {
        let members: Vec<Member> = s
            .members
            .iter()
            .enumerate()
            .map(|(k, &name)| Member {
                name,
                offset: 4 * k,
                wgsl_type: "f32",
            })
            .collect();
        check_struct(&m, s.name, 4 * s.members.len(), &members);
    }
    check_struct(
        &m,
        GpuDispatch::WGSL_NAME,
        std::mem::size_of::<GpuDispatch>(),
        &GpuDispatch::members(),
    );
    check_struct(
        &m,
        GpuInstance::WGSL_NAME,
        std::mem::size_of::<GpuInstance>(),
        &GpuInstance::members(),
    );
    check_struct(
        &m,
        GpuTracker::WGSL_NAME,
        std::mem::size_of::<GpuTracker>(),
        &GpuTracker::members(),
    );
}

/// The value of WGSL constant `name` after naga's constant evaluation.
fn literal(m: &naga::Module, name: &str) -> naga::Literal {
    let c = m
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("const {name}"))
        .1;
    match m.global_expressions[c.init] {
        naga::Expression::Literal(l) => l,
        ref e => panic!("const {name} is not a literal after evaluation: {e:?}"),
    }
}

fn const_u32(m: &naga::Module, name: &str) -> u32 {
    match literal(m, name) {
        naga::Literal::U32(v) => v,
        l => panic!("const {name} is not a u32: {l:?}"),
    }
}

fn const_f32(m: &naga::Module, name: &str) -> f32 {
    match literal(m, name) {
        naga::Literal::F32(v) => v,
        l => panic!("const {name} is not an f32: {l:?}"),
    }
}

#[test]
fn state_layout_and_maxima_match_rust() {
    for r in [1u32, 5, 16] {
        let m = module(r, 20, 64);
        let kl = Layout::new(r as usize);
        assert_eq!(const_u32(&m, "NS") as usize, kl.len(), "NS for R={r}");
        assert_eq!(const_u32(&m, "NP") as usize, kl.physical(), "NP for R={r}");
        for (name, slot) in SCALAR_SLOTS {
            assert_eq!(
                const_u32(&m, name) as usize,
                kl.index(slot),
                "{name} for R={r}"
            );
        }
        assert_eq!(const_u32(&m, "MAX_ROLLERS"), MAX_ROLLERS);
        assert_eq!(const_u32(&m, "MAX_THREADS"), MAX_THREADS);
    }
    // A 3-roller instance in a 5-wide kernel layout: every entry maps to a distinct slot.
    let kl = Layout::new(5);
    let l = Layout::new(3);
    let mut seen: Vec<usize> = (0..l.len()).map(|k| kl.remap(l, k)).collect();
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), l.len());
    assert!(seen.iter().all(|&i| i < kl.len()));
}

#[test]
fn generated_constants_read_back_as_rust_values() {
    let m = module(5, 20, 64);
    for (name, v) in SHARED_CODES {
        assert_eq!(const_u32(&m, name), v, "{name}");
    }
    assert_eq!(const_u32(&m, "NO_PROBE"), NO_PROBE);
    for (bit, c) in Channel::ALL.into_iter().enumerate() {
        assert_eq!(const_u32(&m, &channel_const(c)) as usize, bit, "{c:?}");
    }
    assert_eq!(const_u32(&m, "N_CHANNELS") as usize, Channel::ALL.len());
    for e in EvalInput::ALL {
        assert_eq!(const_u32(&m, e.wgsl_name()) as usize, e.slot());
    }
    for e in EvalOutput::ALL {
        assert_eq!(const_u32(&m, e.wgsl_name()) as usize, e.slot());
    }
    // Bit for bit: the header writes each f32 so that WGSL reads exactly Rust's value.
    assert_eq!(
        const_f32(&m, "PAD_CLEARANCE").to_bits(),
        PAD_CLEARANCE.to_bits()
    );
    assert_eq!(
        const_f32(&m, "ENERGY_FLOOR").to_bits(),
        (ENERGY_FLOOR as f32).to_bits()
    );
    // 2π as Scenario::drive_at computes it in f32.
    let two_pi = <f32 as Value>::c(2.0 * std::f64::consts::PI);
    assert_eq!(TWO_PI.to_bits(), two_pi.to_bits());
    assert_eq!(const_f32(&m, "TWO_PI").to_bits(), two_pi.to_bits());
    assert_eq!(NEG_BIG, f32::MIN);
    assert_eq!(const_f32(&m, "NEG_BIG").to_bits(), f32::MIN.to_bits());
}

/// The header's clearance strides are ClearanceIndex's for every shape (its `cl_base` is the
/// affine map they define: src/model/layout.rs checks that the index is that map).
#[test]
fn clearance_strides_match_rust() {
    for (r, t) in [(1u32, 1u32), (5, 20), (2, 33), (MAX_ROLLERS, MAX_THREADS)] {
        let m = module(r, t, 64);
        let c = ClearanceIndex::new(r as usize, t as usize);
        let what = format!("R={r} T={t}");
        assert_eq!(
            const_u32(&m, "CL_STRIDE_INTERFACE") as usize,
            c.interface_stride(),
            "{what}"
        );
        assert_eq!(
            const_u32(&m, "CL_STRIDE_ROLLER") as usize,
            c.roller_stride(),
            "{what}"
        );
        assert_eq!(const_u32(&m, "NB") as usize, c.blocks(), "{what}");
    }
}

/// The generated `probe_value` switches over every channel of Channel::ALL, once each, and
/// every channel has its WGSL function.
#[test]
fn the_probe_switch_covers_every_channel() {
    let m = module(5, 20, 64);
    for c in Channel::ALL {
        assert!(
            m.functions
                .iter()
                .any(|(_, f)| f.name.as_deref() == Some(channel_fn(c).as_str())),
            "no WGSL function {} for {c:?}",
            channel_fn(c)
        );
    }
    let (_, f) = m
        .functions
        .iter()
        .find(|(_, f)| f.name.as_deref() == Some("probe_value"))
        .expect("fn probe_value");
    let cases = f
        .body
        .iter()
        .find_map(|st| match st {
            naga::Statement::Switch { cases, .. } => Some(cases),
            _ => None,
        })
        .expect("a switch in probe_value");
    let mut values: Vec<u32> = cases
        .iter()
        .filter_map(|c| match c.value {
            naga::SwitchValue::U32(v) => Some(v),
            naga::SwitchValue::Default => None,
            ref v => panic!("case {v:?}"),
        })
        .collect();
    values.sort();
    let bits: Vec<u32> = (0..Channel::ALL.len() as u32).collect();
    assert_eq!(values, bits, "one case per channel bit");
}

/// The peak kernel: its generated header and file validate, and its struct, constants, entry
/// point and bindings are Rust's.
#[test]
fn peak_shader_matches_rust() {
    let src = peak_source();
    let m = parse(&src, "peak");
    validate(&m, "peak");
    check_struct(
        &m,
        PeakParams::WGSL_NAME,
        std::mem::size_of::<PeakParams>(),
        &PeakParams::members(),
    );
    assert_eq!(const_u32(&m, "WG"), WORKGROUP);
    assert_eq!(const_u32(&m, "UNROLL"), UNROLL);
    let entry = m
        .entry_points
        .iter()
        .find(|e| e.name == "peak")
        .expect("entry point peak");
    assert_eq!(entry.workgroup_size, [WORKGROUP, 1, 1]);
    // The UNROLL updates of each chain are written out: no loop but the one over `iters`.
    assert_eq!(src.matches("for (").count(), 1, "{src}");
    assert_eq!(src.matches("x0 = fma(").count(), UNROLL as usize);
    let mut bound: Vec<(u32, String)> = m
        .global_variables
        .iter()
        .filter_map(|(_, g)| Some((g.binding.as_ref()?.binding, g.name.clone()?)))
        .collect();
    bound.sort();
    assert_eq!(
        bound,
        [
            (PARAMS_BINDING, "params".into()),
            (SUMS_BINDING, "sums".into())
        ]
    );
}

#[test]
fn bindings_match_the_shader_by_name() {
    for (r, t, layout) in [
        (5, 20, ClearanceLayout::Private),
        (5, 20, ClearanceLayout::Coalesced),
        (2, 40, ClearanceLayout::Private),
    ] {
        let m = variant(r, t, layout);
        let mut seen = vec![];
        for (_, g) in m.global_variables.iter() {
            let Some(rb) = &g.binding else { continue };
            let name = g.name.clone().unwrap_or_default();
            let b = BINDINGS
                .iter()
                .find(|b| b.name == name)
                .unwrap_or_else(|| panic!("WGSL global `{name}` is not in BINDINGS"));
            assert_eq!(rb.group, BIND_GROUP, "{name}: group");
            assert_eq!(rb.binding, b.binding, "{name}: binding");
            let space = match b.access {
                Access::Uniform => naga::AddressSpace::Uniform,
                Access::StorageRead => naga::AddressSpace::Storage {
                    access: naga::StorageAccess::LOAD,
                },
                Access::StorageReadWrite => naga::AddressSpace::Storage {
                    access: naga::StorageAccess::LOAD | naga::StorageAccess::STORE,
                },
            };
            assert_eq!(g.space, space, "{name}: address space");
            seen.push(name);
        }
        for b in BINDINGS {
            assert!(
                seen.iter().any(|s| s == b.name),
                "BINDINGS names `{}`, which the shader does not bind",
                b.name
            );
        }
        assert_eq!(seen.len(), BINDINGS.len(), "one global per binding");
    }
}

fn const_bool(m: &naga::Module, name: &str) -> bool {
    match literal(m, name) {
        naga::Literal::Bool(v) => v,
        l => panic!("const {name} is not a bool: {l:?}"),
    }
}

/// The private copy exists only in the private variant with unrolled thread loops; otherwise
/// the kernel reads storage and declares a one-entry dummy.
#[test]
fn the_private_copy_exists_only_where_it_should() {
    for (r, t, layout, private) in [
        (5, 20, ClearanceLayout::Private, true),
        (5, 20, ClearanceLayout::Coalesced, false),
        (2, 33, ClearanceLayout::Private, false),
        (2, 33, ClearanceLayout::Coalesced, false),
    ] {
        let m = variant(r, t, layout);
        assert_eq!(
            const_bool(&m, "CL_PRIVATE"),
            private,
            "R={r} T={t} {layout}"
        );
        let cl = if private { 2 * r * t } else { 1 };
        assert_eq!(const_u32(&m, "CL"), cl, "R={r} T={t} {layout}");
    }
    // The default source is the private variant.
    assert!(const_bool(&module(5, 20, 64), "CL_PRIVATE"));
}

/// Every combination of the feature switches validates, and the header says which it is.
#[test]
fn every_feature_combination_validates() {
    for bits in 0..8u32 {
        let f = KernelFeatures {
            interference: bits & 1 != 0,
            probes: bits & 2 != 0,
            energy_probe: bits & 4 != 0,
        };
        for layout in ClearanceLayout::ALL {
            let m = with_features(5, 20, layout, f);
            validate(&m, &format!("{f:?} {layout}"));
            assert_eq!(const_bool(&m, "INTERFERENCE"), f.interference, "{f:?}");
            assert_eq!(const_bool(&m, "PROBES"), f.probes, "{f:?}");
            assert_eq!(const_bool(&m, "ENERGY_PROBE"), f.energy_probe, "{f:?}");
        }
    }
}
