//! The plant of a lane vector: lane `l` of every constant and clearance is that of the instance
//! in lane `l`.

use super::lanes::Lanes;
use crate::model::{Layout, Plant, PlantConstants};

/// Writes `src` into lane `lane` of `dst`. The exhaustive pattern makes a new constant of
/// [`PlantConstants`] a compile error here instead of a lane left stale.
macro_rules! set_constants {
    ($dst:expr, $lane:expr, $src:expr, $($f:ident),* $(,)?) => {{
        let PlantConstants { $($f),* } = *$src;
        $( $dst.$f.set_lane($lane, $f); )*
    }};
}

/// A plant of lane vectors for instances of `layout` with `threads` threads per roller and
/// interface; every lane starts as a copy of `first`.
pub fn lanes_of<V: Lanes>(first: &Plant<V::Scalar>) -> Plant<V> {
    let mut p = Plant {
        layout: first.layout,
        threads: first.threads,
        constants: PlantConstants::<V>::default_lanes(),
        clearances: vec![V::zero(); first.clearances.len()],
        series: vec![V::zero(); first.series.len()],
    };
    for lane in 0..V::LANES {
        set_lane(&mut p, lane, first);
    }
    p
}

/// Puts `src` (of the same layout and thread count) into lane `lane` of `dst`.
pub fn set_lane<V: Lanes>(dst: &mut Plant<V>, lane: usize, src: &Plant<V::Scalar>) {
    debug_assert!(same_shape(dst.layout, dst.threads, src));
    set_constants!(
        dst.constants,
        lane,
        &src.constants,
        a,
        k1,
        c1,
        k2,
        c2,
        inv_j_eq,
        inv_m_s,
        inv_m_r,
        inv_m_n,
        k_sr,
        k_rn,
        c_sr,
        c_rn,
        inv_cos_sr,
        inv_cos_rn,
        slide_lever,
        mu_c,
        mu_s,
        v_s,
        k0,
        k1_lugre,
        k2_lugre,
        fn_min,
        mu_r,
        rho_roll,
        omega_eps,
        j_eq,
        m_s,
        m_r,
        m_n,
    );
    for (d, &s) in dst.clearances.iter_mut().zip(&src.clearances) {
        d.set_lane(lane, s);
    }
    for (d, &s) in dst.series.iter_mut().zip(&src.series) {
        d.set_lane(lane, s);
    }
}

/// Whether `p` has `layout` and `threads` (so it may share a lane vector of that shape).
pub fn same_shape<T>(layout: Layout, threads: usize, p: &Plant<T>) -> bool {
    p.layout == layout && p.threads == threads
}

/// Zero lane vectors, before any lane is set.
trait DefaultLanes {
    fn default_lanes() -> Self;
}

impl<V: Lanes> DefaultLanes for PlantConstants<V> {
    fn default_lanes() -> Self {
        let z = V::zero();
        PlantConstants {
            a: z,
            k1: z,
            c1: z,
            k2: z,
            c2: z,
            inv_j_eq: z,
            inv_m_s: z,
            inv_m_r: z,
            inv_m_n: z,
            k_sr: z,
            k_rn: z,
            c_sr: z,
            c_rn: z,
            inv_cos_sr: z,
            inv_cos_rn: z,
            slide_lever: z,
            mu_c: z,
            mu_s: z,
            v_s: z,
            k0: z,
            k1_lugre: z,
            k2_lugre: z,
            fn_min: z,
            mu_r: z,
            rho_roll: z,
            omega_eps: z,
            j_eq: z,
            m_s: z,
            m_r: z,
            m_n: z,
        }
    }
}
