//! The model's flanks against docs/model.md: the §4 contact law, and the §10 machining-error
//! draws and clearance files. The parameters (§1, §2) are in tests/model.rs.

use prsm::model::clearance::xi_stream;
use prsm::model::contact::{flank_energy, flank_force, interface_energy, interface_sum};
use prsm::model::series;
use prsm::model::{Clearances, Engaged, Every, FlankSums, Interface, Params, Value};
use prsm::simd::{F32s, F64s, Lanes};
use prsm::PrsmError;

fn assert_rel(name: &str, got: f64, want: f64, rtol: f64) {
    let rel = ((got - want) / want).abs();
    assert!(
        rel <= rtol,
        "{name}: got {got:e}, want {want:e} (relative error {rel:e} > {rtol:e})"
    );
}

// ---------------------------------------------------------------------------------------------
// docs/model.md §4 contact law
// ---------------------------------------------------------------------------------------------

const K: f64 = 3.854e9;
const C: f64 = 10.0;
/// Closed-form expressions evaluated two ways: only rounding differs.
const LAW_RTOL: f64 = 1e-12;

#[test]
fn flank_force_is_zero_inside_the_clearance() {
    let b = 20e-6;
    for z in [-19.999e-6, -10e-6, 0.0, 5e-6, 19.999e-6, 20e-6, -20e-6] {
        for zd in [-1.0, 0.0, 1.0] {
            let s = interface_sum(K, C, z, zd, &[b; 4]);
            assert_eq!(
                (s.force, s.magnitude, s.elastic),
                (0.0, 0.0, 0.0),
                "z = {z:e}, zdot = {zd}"
            );
        }
        assert_eq!(interface_energy(K, z, &[b; 4]), 0.0);
    }
    assert_eq!(flank_force(K, C, 0.0, 5.0), 0.0);
    assert_eq!(flank_force(K, C, -1e-6, 5.0), 0.0);
}

#[test]
fn flank_force_is_hertz_outside_the_clearance() {
    let b = 20e-6;
    let n = 5;
    for d0 in [1e-9f64, 1e-7, 3e-6, 2e-5] {
        // The law sees δ = z − c, which rounds differently from d0 when z = b + d0: use it.
        let d = (b + d0) - b;
        let want = K * d.powf(1.5);
        // + flank, approach not moving: pure elastic, n identical threads.
        let s = interface_sum(K, C, b + d, 0.0, &vec![b; n]);
        assert_rel("F+ elastic", s.force, n as f64 * want, LAW_RTOL);
        assert_rel("|F+|", s.magnitude, n as f64 * want, LAW_RTOL);
        assert_rel("F+ elastic part", s.elastic, n as f64 * want, LAW_RTOL);
        // − flank pushes the other way with the same magnitude.
        let s = interface_sum(K, C, -b - d, 0.0, &vec![b; n]);
        assert_rel("F- elastic", -s.force, n as f64 * want, LAW_RTOL);
        assert_rel("|F-|", s.magnitude, n as f64 * want, LAW_RTOL);
        // With damping: K δ^{3/2} + c ż on the closing flank.
        let zd = 1e-3;
        assert_rel(
            "F+ damped",
            flank_force(K, C, d, zd),
            want + C * zd,
            LAW_RTOL,
        );
        let s = interface_sum(K, C, b + d, zd, &[b]);
        assert_rel("F+ damped (interface)", s.force, want + C * zd, LAW_RTOL);
        assert_rel("F+ elastic part (damped)", s.elastic, want, LAW_RTOL);
        // On the − flank, z falling (ż < 0) closes it: K δ^{3/2} − c ż.
        let s = interface_sum(K, C, -b - d, -zd, &[b]);
        assert_rel("F- damped (interface)", -s.force, want + C * zd, LAW_RTOL);
    }
}

#[test]
fn flank_never_pulls() {
    let b = 20e-6;
    let d = 1e-8; // K δ^{3/2} ≈ 3.9e-3 N, so c ż = -10 N would make it pull without the max.
    assert_eq!(flank_force(K, C, d, -1.0), 0.0);
    let s = interface_sum(K, C, b + d, -1.0, &[b; 3]);
    assert_eq!(s.force, 0.0, "opening + flank must not pull");
    assert_eq!(s.magnitude, 0.0);
    let s = interface_sum(K, C, -b - d, 1.0, &[b; 3]);
    assert_eq!(s.force, 0.0, "opening − flank must not pull");
    assert_eq!(s.magnitude, 0.0);
    // The elastic part is still reported, so the dissipated power (F − Kδ^{3/2}) δ̇ stays ≥ 0.
    assert!(s.elastic < 0.0);
    // And for every combination the magnitude is the sum of non-negative flank forces.
    for z in [-30e-6, -20.5e-6, 0.0, 20.5e-6, 30e-6] {
        for zd in [-10.0, -0.01, 0.0, 0.01, 10.0] {
            let s = interface_sum(K, C, z, zd, &[b, b + 1e-6, b - 1e-6]);
            assert!(
                s.magnitude >= 0.0 && s.magnitude >= s.force.abs(),
                "z {z:e} zd {zd}: {s:?}"
            );
        }
    }
}

#[test]
fn interference_loads_both_flanks_at_zero_approach() {
    // c < 0: errors larger than the clearance, both flanks already penetrated by |c| at z = 0.
    let c = -2e-6;
    let s = interface_sum(K, C, 0.0, 0.0, &[c]);
    let each = K * 2e-6f64.powf(1.5);
    assert_eq!(s.force, 0.0, "the two flanks balance at z = 0");
    assert_rel("both flanks loaded", s.magnitude, 2.0 * each, LAW_RTOL);
    // Moving off centre: + flank at δ = z − c, − flank at δ = −z − c.
    let z = 0.5e-6;
    let s = interface_sum(K, C, z, 0.0, &[c]);
    let want = K * ((z - c).powf(1.5) - (-z - c).powf(1.5));
    assert_rel("net interference force", s.force, want, LAW_RTOL);
    // Beyond |c| the − flank opens.
    let z = 3e-6;
    let s = interface_sum(K, C, z, 0.0, &[c]);
    assert_rel(
        "− flank open beyond |c|",
        s.force,
        K * (z - c).powf(1.5),
        LAW_RTOL,
    );
    // Mixed clearances, unsorted input to the energy (which does not need sorting).
    let e = interface_energy(K, 0.0, &[c, 5e-6]);
    assert_rel(
        "interference energy",
        e,
        2.0 * 0.4 * K * 2e-6f64.powf(2.5),
        LAW_RTOL,
    );
}

#[test]
fn elastic_force_is_the_derivative_of_the_flank_energy() {
    /// Central difference with step h has truncation error ~ h² F''' / 6; with h = 1e-3 δ
    /// that is ~1e-7 relative, and the rounding error ε E / h stays below 1e-8.
    const FD_RTOL: f64 = 1e-6;
    let mut clearances = vec![20e-6, 19e-6, 21.5e-6, -1e-6, 25e-6, 20e-6];
    clearances.sort_by(f64::total_cmp);
    for z in [-27e-6, -22e-6, -3e-6, 0.4e-6, 21e-6, 26e-6, 32e-6] {
        let h = 1e-9;
        let de = (interface_energy(K, z + h, &clearances)
            - interface_energy(K, z - h, &clearances))
            / (2.0 * h);
        let s = interface_sum(K, C, z, 0.0, &clearances);
        assert!(s.force != 0.0);
        assert_rel(&format!("dE/dz at z = {z:e}"), de, s.force, FD_RTOL);
        assert_rel("elastic part", s.elastic, s.force, LAW_RTOL);
    }
    // Single flank too.
    for d in [1e-7f64, 5e-6, 3e-5] {
        let h = 1e-3 * d;
        let de = (flank_energy(K, d + h) - flank_energy(K, d - h)) / (2.0 * h);
        assert_rel("dE/dδ", de, flank_force(K, 0.0, d, 0.0), FD_RTOL);
    }
}

#[test]
fn interface_sum_does_not_depend_on_clearance_order_beyond_sorting() {
    // interface_sum needs sorted clearances (it stops at the first c ≥ |z|); a sorted table
    // must give the same sum as summing every flank one by one.
    let mut c = vec![21e-6, 18e-6, 25e-6, 19.5e-6, 30e-6, -0.5e-6];
    c.sort_by(f64::total_cmp);
    for z in [-26e-6, 22e-6, 0.2e-6] {
        let zd = 2e-3;
        let s = interface_sum(K, C, z, zd, &c);
        let brute: f64 = c
            .iter()
            .map(|&cj| flank_force(K, C, z - cj, zd) - flank_force(K, C, -z - cj, -zd))
            .sum();
        assert_rel("sum over flanks", s.force, brute, LAW_RTOL);
    }
}

#[test]
fn the_lane_sums_take_the_far_flank_of_every_thread_that_can_touch() {
    // Lane l has l negative clearances among its six (sorted per lane), so the lanes disagree
    // on how many threads can touch on the far side; each lane's sums must be those of both
    // flanks of every thread, as docs/model.md §4 writes them.
    let threads = 6;
    let lanes = F64s::LANES;
    let table: Vec<Vec<f64>> = (0..lanes)
        .map(|l| {
            let mut c: Vec<f64> = (0..threads)
                .map(|j| {
                    if j < l {
                        -0.4e-6 * (1 + j) as f64
                    } else {
                        2e-6 + 0.3e-6 * j as f64
                    }
                })
                .collect();
            c.sort_by(f64::total_cmp);
            c
        })
        .collect();
    let clearances: Vec<F64s> = (0..threads)
        .map(|j| F64s::from_fn(|l| table[l][j]))
        .collect();
    let elastic = |d: f64| if d > 0.0 { K * d.powf(1.5) } else { 0.0 };
    for z in [-2.6e-6, -0.3e-6, 0.0, 0.5e-6, 1.1e-6, 3.2e-6] {
        let zd = 4e-3;
        let s = Every::<true>::sum(
            F64s::c(K),
            F64s::c(C),
            F64s::c(z),
            F64s::c(zd),
            &clearances,
            &[],
        );
        for (l, c) in table.iter().enumerate() {
            let plus: Vec<f64> = c.iter().map(|&cj| flank_force(K, C, z - cj, zd)).collect();
            let minus: Vec<f64> = c
                .iter()
                .map(|&cj| flank_force(K, C, -z - cj, -zd))
                .collect();
            let force: f64 = plus.iter().sum::<f64>() - minus.iter().sum::<f64>();
            let magnitude: f64 = plus.iter().sum::<f64>() + minus.iter().sum::<f64>();
            let el: f64 = c.iter().map(|&cj| elastic(z - cj) - elastic(-z - cj)).sum();
            let at = format!("lane {l}, z = {z:e}");
            for (name, got, want) in [
                ("force", s.force.lane(l), force),
                ("magnitude", s.magnitude.lane(l), magnitude),
                ("elastic", s.elastic.lane(l), el),
            ] {
                if want == 0.0 {
                    assert_eq!(got, 0.0, "{name}, {at}");
                } else {
                    assert_rel(&format!("{name}, {at}"), got, want, LAW_RTOL);
                }
            }
        }
    }
}

/// The f32 series of an engaged interface against the f64 sum over its threads: the series'
/// truncation (`series::TRUNCATION`, 2e-7) plus the f32 rounding of its twenty-odd operations
/// (at most 2.4e-7 seen here); two terms fewer would leave 1.1e-6 out in the worst-case lane,
/// and a midrange rounded to f32 without its residual 5.9e-7 in lane 3 (25 µm, u = 2 µm).
const ENGAGED_RTOL: f64 = 5e-7;

/// One lane of [`the_engaged_series_is_the_thread_sum_and_the_loop_elsewhere`]: sorted
/// clearances, z, ż, and whether the series must give its sums.
struct Case {
    clearances: Vec<f64>,
    z: f64,
    zd: f64,
    series: bool,
}

fn case(c0: f64, spread: f64, w: f64, sign: f64, zd: f64, series: bool) -> Case {
    let threads = 20;
    // A deterministic spread over [c0, c0 + 2 spread], both ends included.
    let mut clearances: Vec<f64> = (0..threads)
        .map(|j| c0 + 2.0 * spread * ((j * 7) % threads) as f64 / (threads - 1) as f64)
        .collect();
    clearances.sort_by(f64::total_cmp);
    let (m, h) = (c0 + spread, spread);
    // u = h / w, so |z| = m + h / w; w = 0 means h = 0 (every clearance equal) at u = 2e-6.
    let az = if h > 0.0 { m + h / w } else { m + 2e-6 };
    Case {
        clearances,
        z: sign * az,
        zd,
        series,
    }
}

#[test]
fn the_engaged_series_is_the_thread_sum_and_the_loop_elsewhere() {
    let k = 3.854e9_f64;
    let c = 180.0_f64;
    // Eight lanes at once, in two vectors: every lane engaged (the thread loop never runs),
    // and engaged lanes beside lanes that need the loop (partly engaged, clamped, open).
    let all_engaged = [
        case(10e-6, 1.5e-6, 0.499, 1.0, 2e-3, true),
        case(10e-6, 1.5e-6, 0.499, -1.0, -2e-3, true),
        case(0.0, 1.0e-6, 0.25, 1.0, 0.0, true),
        case(25e-6, 0.0, 0.0, -1.0, 5e-3, true),
        case(3e-6, 0.5e-6, 0.05, 1.0, -1e-4, true),
        case(18e-6, 2.0e-6, 0.4, -1.0, 1e-2, true),
        // The series' worst case (tests in src/model/series.rs): every clearance but one at
        // the top of the spread (x_j = 1), at the largest w.
        Case {
            clearances: std::iter::once(0.0)
                .chain(std::iter::repeat_n(2e-6, 19))
                .collect(),
            z: 1e-6 + 1e-6 / 0.499,
            zd: 1e-4,
            series: true,
        },
        case(12e-6, 0.2e-6, 0.45, -1.0, -3e-3, true),
    ];
    let mixed = [
        case(10e-6, 1.5e-6, 0.499, 1.0, 2e-3, true),
        // w > W_MAX: engaged too little for the series.
        case(10e-6, 1.5e-6, 0.8, 1.0, 2e-3, false),
        // |z| inside the spread: some threads touch.
        case(10e-6, 1.5e-6, 2.0, -1.0, 1e-3, false),
        // Separating so fast that the weakest flank's force is cut at zero.
        case(10e-6, 1.5e-6, 0.3, 1.0, -2.0, false),
        // Every flank open.
        Case {
            clearances: vec![20e-6; 20],
            z: 5e-6,
            zd: 1.0,
            series: false,
        },
        case(0.0, 1.0e-6, 0.25, -1.0, 0.0, true),
        case(25e-6, 0.0, 0.0, 1.0, -5e-3, true),
        case(18e-6, 2.0e-6, 0.4, 1.0, 1e-2, true),
    ];
    for (name, cases) in [("all engaged", &all_engaged), ("mixed", &mixed)] {
        let lanes = |f: &dyn Fn(&Case) -> f64| F32s::from_fn(|l| f(&cases[l]) as f32);
        let clearances: Vec<F32s> = (0..20).map(|j| lanes(&|c| c.clearances[j])).collect();
        let blocks: Vec<[f64; series::BLOCK]> = cases
            .iter()
            .map(|c| series::block(&c.clearances, |v| v as f32 as f64))
            .collect();
        let data: Vec<F32s> = (0..series::BLOCK)
            .map(|i| F32s::from_fn(|l| blocks[l][i] as f32))
            .collect();
        let (kv, cv) = (F32s::c(k), F32s::c(c));
        let (z, zd) = (lanes(&|c| c.z), lanes(&|c| c.zd));
        let got = Engaged::<false>::sum(kv, cv, z, zd, &clearances, &data);
        let thread_loop = Every::<false>::sum(kv, cv, z, zd, &clearances, &[]);
        for (l, cs) in cases.iter().enumerate() {
            let at = format!("{name}, lane {l}");
            if !cs.series {
                // The loop's own bits, whatever the other lanes do.
                for (what, g, w) in [
                    ("force", got.force, thread_loop.force),
                    ("magnitude", got.magnitude, thread_loop.magnitude),
                    ("elastic", got.elastic, thread_loop.elastic),
                ] {
                    assert_eq!(g.lane(l).to_bits(), w.lane(l).to_bits(), "{what}, {at}");
                }
                continue;
            }
            // The exact sums in f64, of the clearances as the model has them (the series holds
            // their midrange to f64 through its rounding residual) at z and ż as f32 holds them.
            let cl = &cs.clearances;
            let (z, zd) = (cs.z as f32 as f64, cs.zd as f32 as f64);
            let want = interface_sum(k, c, z, zd, cl);
            let elastic: f64 = cl
                .iter()
                .map(|&cj| z.abs() - cj)
                .filter(|&d| d > 0.0)
                .map(|d| k * d.powf(1.5))
                .sum::<f64>()
                * z.signum();
            for (what, g, w) in [
                ("force", got.force, want.force),
                ("magnitude", got.magnitude, want.magnitude),
                ("elastic", got.elastic, elastic),
            ] {
                assert_rel(&format!("{what}, {at}"), g.lane(l) as f64, w, ENGAGED_RTOL);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// docs/model.md §10 machining errors: common random numbers; clearance files
// ---------------------------------------------------------------------------------------------

fn params(rollers: u32, threads: u32, b: f64, sd: f64) -> Params {
    Params {
        rollers,
        threads,
        clearance: b,
        error_sd: sd,
        ..Params::default()
    }
}

#[test]
fn xi_of_a_thread_does_not_depend_on_thread_or_roller_count() {
    let small = Clearances::drawn(&params(3, 8, 20e-6, 0.44e-6), 7, 2);
    let large = Clearances::drawn(&params(5, 20, 20e-6, 0.44e-6), 7, 2);
    for k in Interface::ALL {
        for i in 0..3 {
            for j in 0..8 {
                assert_eq!(
                    small.get(k, i, j),
                    large.get(k, i, j),
                    "({k:?}, {i}, {j}) changed with the model's size"
                );
            }
        }
    }
}

#[test]
fn draw_k_is_the_same_pattern_at_every_clearance_and_error_size() {
    let a = Clearances::drawn(&params(5, 20, 10e-6, 0.44e-6), 1, 3);
    let b = Clearances::drawn(&params(5, 20, 30e-6, 1.1e-6), 1, 3);
    /// ξ recovered as (c − b)/S_d: rounding of b + S_d ξ at 30 µm is ~1e-21 m, i.e. 1e-15 in ξ.
    const XI_ATOL: f64 = 1e-8;
    for (ca, cb) in a.values.iter().zip(&b.values) {
        let xa = (ca - 10e-6) / 0.44e-6;
        let xb = (cb - 30e-6) / 1.1e-6;
        assert!((xa - xb).abs() < XI_ATOL, "xi differs: {xa} vs {xb}");
    }
    // And it matches the stream the GPU is handed.
    let xi: Vec<f64> = xi_stream(1, 3, Interface::Rn, 4).take(20).collect();
    for (j, x) in xi.iter().enumerate() {
        assert!(((a.get(Interface::Rn, 4, j) - 10e-6) / 0.44e-6 - x).abs() < XI_ATOL);
    }
}

#[test]
fn draws_differ_across_draw_index_seed_interface_and_roller() {
    let p = params(5, 20, 20e-6, 1e-6);
    let base = Clearances::drawn(&p, 1, 0);
    assert_ne!(
        base,
        Clearances::drawn(&p, 1, 1),
        "draw index must change the pattern"
    );
    assert_ne!(
        base,
        Clearances::drawn(&p, 2, 0),
        "seed must change the pattern"
    );
    let sr: Vec<f64> = xi_stream(1, 0, Interface::Sr, 0).take(20).collect();
    let rn: Vec<f64> = xi_stream(1, 0, Interface::Rn, 0).take(20).collect();
    let r1: Vec<f64> = xi_stream(1, 0, Interface::Sr, 1).take(20).collect();
    assert_ne!(sr, rn);
    assert_ne!(sr, r1);
    // Reproducible.
    assert_eq!(base, Clearances::drawn(&p, 1, 0));
}

#[test]
fn xi_is_standard_normal() {
    // 20 000 variates: the sample mean has sd 0.007 and the sample variance sd 0.01; 5 sd bounds
    // fail by chance with probability ~1e-6, while a wrong scale (e.g. uniform) fails for sure.
    const N: usize = 20_000;
    let xs: Vec<f64> = (0..100)
        .flat_map(|r| xi_stream(11, 0, Interface::Sr, r).take(N / 100))
        .collect();
    let mean = xs.iter().sum::<f64>() / N as f64;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (N - 1) as f64;
    assert!(mean.abs() < 5.0 * (1.0 / N as f64).sqrt(), "mean {mean}");
    assert!(
        (var - 1.0).abs() < 5.0 * (2.0 / N as f64).sqrt(),
        "variance {var}"
    );
    let tail = xs.iter().filter(|x| x.abs() > 1.96).count() as f64 / N as f64;
    assert!(
        (tail - 0.05).abs() < 0.01,
        "two-sided 5 % tail holds {tail}"
    );
}

#[test]
fn zero_error_sd_gives_the_uniform_clearance() {
    let p = params(5, 20, 20e-6, 0.0);
    assert_eq!(
        Clearances::drawn(&p, 1, 9),
        Clearances::uniform(5, 20, 20e-6)
    );
}

#[test]
fn clearances_csv_roundtrips_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.csv");
    let c = Clearances::drawn(&params(3, 7, 20e-6, 0.73e-6), 5, 1);
    c.write_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.starts_with("interface,roller,thread,clearance"),
        "{text}"
    );
    assert_eq!(text.lines().count(), 1 + 2 * 3 * 7);
    let back = Clearances::read_csv(&path, 3, 7).unwrap();
    assert_eq!(back, c, "a written draw must read back bit for bit");
}

#[test]
fn clearances_csv_shape_mismatch_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.csv");
    Clearances::drawn(&params(3, 7, 20e-6, 0.73e-6), 5, 1)
        .write_csv(&path)
        .unwrap();
    let expect = |r: prsm::Result<Clearances>, what: &str| {
        let err = r.expect_err("shape mismatch accepted");
        assert!(matches!(err, PrsmError::Clearances { .. }), "{err:?}");
        assert!(err.is_user_error());
        let msg = err.to_string();
        assert!(msg.contains(what), "`{msg}` should mention `{what}`");
        assert!(msg.contains("c.csv"), "`{msg}` should name the file");
    };
    // Fewer rollers / threads in the model than in the file: out of range rows.
    expect(Clearances::read_csv(&path, 2, 7), "roller");
    expect(Clearances::read_csv(&path, 3, 6), "thread");
    // More in the model: rows missing.
    expect(Clearances::read_csv(&path, 4, 7), "missing");
    expect(Clearances::read_csv(&path, 3, 8), "missing");
    // A duplicated row.
    let mut text = std::fs::read_to_string(&path).unwrap();
    let second = text.lines().nth(1).unwrap().to_string();
    text.push_str(&second);
    text.push('\n');
    std::fs::write(&path, &text).unwrap();
    expect(Clearances::read_csv(&path, 3, 7), "twice");
    // A wrong header.
    std::fs::write(&path, "iface,roller,thread,clearance\nsr,0,0,1e-5\n").unwrap();
    expect(Clearances::read_csv(&path, 1, 1), "header");
    // A table handed to an instance must match the model's shape too.
    let c = Clearances::uniform(2, 20, 20e-6);
    let err = prsm::simulate::Instance::new(
        Params::default(),
        c,
        prsm::scenario::Scenario::Harmonic(Default::default()),
        prsm::scenario::StepChoice::AUTO,
        1e-8,
    )
    .expect_err("a 2-roller table for a 5-roller model");
    assert!(matches!(err, PrsmError::Clearances { .. }), "{err:?}");
}
