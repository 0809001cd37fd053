//! The WGSL and the Rust structs that cross to the GPU agree, and every shader validates:
//! naga parses the concatenated source (as the loader builds it) for several batch shapes,
//! validates it, and lays out each shared struct; sizes and member offsets must equal Rust's.
//! No adapter needed.

use prsm::gpu::{shader_source, GpuDispatch, GpuInstance, GpuTracker, KernelLayout, SHADER_FILES};
use prsm::model::{Layout, MAX_ROLLERS, MAX_THREADS};

fn module(r: u32, t: u32, wg: u32) -> naga::Module {
    let src = shader_source(r, t, wg);
    naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| {
        panic!(
            "WGSL (R={r}, T={t}) does not parse:\n{}",
            e.emit_to_string(&src)
        )
    })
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
        let m = module(r, t, 64);
        validate(&m, &format!("R={r} T={t}"));
        for entry in ["step_chunk", "eval_rhs"] {
            assert!(
                m.entry_points.iter().any(|e| e.name == entry),
                "entry point {entry} missing"
            );
        }
    }
    // Each file is non-empty and names the Rust twin it is kept in sync with.
    for (name, text) in SHADER_FILES {
        assert!(!text.trim().is_empty(), "{name} is empty");
    }
    assert!(
        SHADER_FILES[0].1.contains("src/gpu/layout.rs"),
        "model.wgsl names its Rust twin"
    );
}

fn check_struct(m: &naga::Module, wgsl: &str, size: usize, members: &[(&str, usize)]) {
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
    let rust: Vec<_> = members.iter().map(|(n, _)| n.to_string()).collect();
    assert_eq!(names, rust, "{wgsl}: member names and order");
    for (w, (n, off)) in wm.iter().zip(members) {
        assert_eq!(
            w.offset as usize, *off,
            "{wgsl}.{n}: WGSL offset {} vs Rust {off}",
            w.offset
        );
    }
}

#[test]
fn shared_structs_match_rust() {
    let m = module(5, 20, 64);
    check_struct(
        &m,
        GpuDispatch::WGSL_NAME,
        std::mem::size_of::<GpuDispatch>(),
        GpuDispatch::MEMBERS,
    );
    check_struct(
        &m,
        GpuInstance::WGSL_NAME,
        std::mem::size_of::<GpuInstance>(),
        GpuInstance::MEMBERS,
    );
    check_struct(
        &m,
        GpuTracker::WGSL_NAME,
        std::mem::size_of::<GpuTracker>(),
        GpuTracker::MEMBERS,
    );
}

fn const_u32(m: &naga::Module, name: &str) -> u32 {
    let c = m
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("const {name}"))
        .1;
    match m.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => v,
        ref e => panic!("const {name} is not a u32 literal after evaluation: {e:?}"),
    }
}

#[test]
fn state_layout_and_maxima_match_rust() {
    for r in [1u32, 5, 16] {
        let m = module(r, 20, 64);
        let kl = KernelLayout { r: r as usize };
        assert_eq!(const_u32(&m, "NS") as usize, kl.len(), "NS for R={r}");
        assert_eq!(
            const_u32(&m, "I_VN") as usize,
            kl.index_of(Layout::new(r as usize), Layout::new(r as usize).v_n())
        );
        assert_eq!(
            const_u32(&m, "I_W") as usize,
            kl.index_of(Layout::new(r as usize), Layout::new(r as usize).work())
        );
        assert_eq!(const_u32(&m, "MAX_ROLLERS"), MAX_ROLLERS);
        assert_eq!(const_u32(&m, "MAX_THREADS"), MAX_THREADS);
    }
    // A 3-roller instance in a 5-wide kernel layout: every entry maps to a distinct slot.
    let kl = KernelLayout { r: 5 };
    let l = Layout::new(3);
    let mut seen: Vec<usize> = (0..l.len()).map(|k| kl.index_of(l, k)).collect();
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), l.len());
    assert!(seen.iter().all(|&i| i < kl.len()));
}
