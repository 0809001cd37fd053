//! State layout (docs/model.md §3), extended by the integrated bookkeeping quantities.
//!
//! Physical states first (5 + 4N), in the order of docs/model.md §3, then W (net work in), A
//! (∫|P_in|) and three window quadratures used by the speed metrics: ∫v_N, ∫F_L and ∫T_S over
//! the last 20 % of the run (their integrand is multiplied by the window weight, 0 or 1).
//!
//! This is the one definition of the layout: [`Layout::slot`] decodes an index, [`Layout::index`]
//! encodes one. The GPU kernel's layout for a roller stride R is `Layout::new(R)` (narrower
//! instances leave rollers n..R as padding), and the WGSL index helpers and sizes (`NP`, `NS`,
//! `I_VN`, `i_zsr`, …) are generated from it by `src/gpu/shader.rs`.

use std::fmt;

/// Index map of the state vector of a mechanism with `rollers` rollers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Rollers N.
    pub rollers: usize,
}

/// What one entry of the state vector is (docs/model.md §3 order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Slot {
    /// φ = θ_in − θ_S, rad.
    Phi,
    /// ω_S, rad/s.
    Omega,
    /// x_S, axial deflection of the screw, m.
    Xs,
    /// v_S, axial velocity of the screw, m/s.
    Vs,
    /// z_SR,i, screw–roller approach of roller i, m.
    ZSr(usize),
    /// z_RN,i, roller–nut approach of roller i, m.
    ZRn(usize),
    /// v_R,i, axial velocity of roller i, m/s.
    VR(usize),
    /// v_N, nut velocity, m/s.
    VN,
    /// β_i, LuGre bristle deflection of roller i, m.
    Beta(usize),
    /// W, net work done on the mechanism, J.
    Work,
    /// A = ∫|P_in| dt, J.
    AbsWork,
    /// ∫ v_N dt over the metric window, m.
    QVelocity,
    /// ∫ F_L dt over the metric window, N·s.
    QFriction,
    /// ∫ T_S dt over the metric window, N·m·s.
    QTorque,
}

impl Slot {
    /// Number of distinct kinds (see [`Slot::kind`]).
    pub const KINDS: usize = 14;

    /// Dense index of the slot's kind, roller index dropped (0 = φ … 13 = ∫T_S), in layout order.
    pub fn kind(self) -> usize {
        match self {
            Slot::Phi => 0,
            Slot::Omega => 1,
            Slot::Xs => 2,
            Slot::Vs => 3,
            Slot::ZSr(_) => 4,
            Slot::ZRn(_) => 5,
            Slot::VR(_) => 6,
            Slot::VN => 7,
            Slot::Beta(_) => 8,
            Slot::Work => 9,
            Slot::AbsWork => 10,
            Slot::QVelocity => 11,
            Slot::QFriction => 12,
            Slot::QTorque => 13,
        }
    }
}

/// Human-readable name, for tolerance tables and debugging (`z_sr[2]`, `W`, …).
impl fmt::Display for Slot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Slot::Phi => f.write_str("phi"),
            Slot::Omega => f.write_str("omega_s"),
            Slot::Xs => f.write_str("x_s"),
            Slot::Vs => f.write_str("v_s"),
            Slot::ZSr(i) => write!(f, "z_sr[{i}]"),
            Slot::ZRn(i) => write!(f, "z_rn[{i}]"),
            Slot::VR(i) => write!(f, "v_r[{i}]"),
            Slot::VN => f.write_str("v_n"),
            Slot::Beta(i) => write!(f, "beta[{i}]"),
            Slot::Work => f.write_str("W"),
            Slot::AbsWork => f.write_str("A"),
            Slot::QVelocity => f.write_str("q_velocity"),
            Slot::QFriction => f.write_str("q_friction"),
            Slot::QTorque => f.write_str("q_torque"),
        }
    }
}

impl Layout {
    /// Physical entries that do not depend on the roller count (φ, ω_S, x_S, v_S, v_N).
    const SHAFT: usize = 5;
    /// Physical entries per roller (z_SR, z_RN, v_R, β).
    const PER_ROLLER: usize = 4;
    /// Integrated bookkeeping entries after the physical ones (W, A, three quadratures).
    pub const BOOKKEEPING: usize = 5;

    /// Layout for `rollers` rollers.
    pub const fn new(rollers: usize) -> Self {
        Layout { rollers }
    }
    /// z_SR,i, screw–roller approach of roller i, m.
    #[inline(always)]
    pub const fn z_sr(&self, i: usize) -> usize {
        4 + i
    }
    /// z_RN,i, roller–nut approach of roller i, m.
    #[inline(always)]
    pub const fn z_rn(&self, i: usize) -> usize {
        4 + self.rollers + i
    }
    /// v_R,i, axial velocity of roller i, m/s.
    #[inline(always)]
    pub const fn v_r(&self, i: usize) -> usize {
        4 + 2 * self.rollers + i
    }
    /// v_N, nut velocity, m/s.
    #[inline(always)]
    pub const fn v_n(&self) -> usize {
        4 + 3 * self.rollers
    }
    /// β_i, LuGre bristle deflection of roller i, m.
    #[inline(always)]
    pub const fn beta(&self, i: usize) -> usize {
        5 + 3 * self.rollers + i
    }
    /// Number of physical states, 5 + 4N.
    pub const fn physical(&self) -> usize {
        Self::SHAFT + Self::PER_ROLLER * self.rollers
    }
    /// W, net work done on the mechanism, J.
    pub const fn work(&self) -> usize {
        self.physical()
    }
    /// A = ∫|P_in| dt, J.
    pub const fn abs_work(&self) -> usize {
        self.physical() + 1
    }
    /// ∫ v_N dt over the metric window, m.
    pub const fn q_velocity(&self) -> usize {
        self.physical() + 2
    }
    /// ∫ F_L dt over the metric window, N·s.
    pub const fn q_friction(&self) -> usize {
        self.physical() + 3
    }
    /// ∫ T_S dt over the metric window, N·m·s.
    pub const fn q_torque(&self) -> usize {
        self.physical() + 4
    }
    /// Total length of the integrated vector.
    pub const fn len(&self) -> usize {
        self.physical() + Self::BOOKKEEPING
    }
    /// Always false: a mechanism has at least the shaft states.
    pub const fn is_empty(&self) -> bool {
        false
    }

    /// Index of `slot` (its roller index must be below `rollers`).
    pub const fn index(&self, slot: Slot) -> usize {
        match slot {
            Slot::Phi => 0,
            Slot::Omega => 1,
            Slot::Xs => 2,
            Slot::Vs => 3,
            Slot::ZSr(i) => self.z_sr(i),
            Slot::ZRn(i) => self.z_rn(i),
            Slot::VR(i) => self.v_r(i),
            Slot::VN => self.v_n(),
            Slot::Beta(i) => self.beta(i),
            Slot::Work => self.work(),
            Slot::AbsWork => self.abs_work(),
            Slot::QVelocity => self.q_velocity(),
            Slot::QFriction => self.q_friction(),
            Slot::QTorque => self.q_torque(),
        }
    }

    /// What entry `k` is; `None` past the end.
    pub fn slot(&self, k: usize) -> Option<Slot> {
        let p = self.physical();
        Some(match k {
            0 => Slot::Phi,
            1 => Slot::Omega,
            2 => Slot::Xs,
            3 => Slot::Vs,
            k if k < self.z_rn(0) => Slot::ZSr(k - self.z_sr(0)),
            k if k < self.v_r(0) => Slot::ZRn(k - self.z_rn(0)),
            k if k < self.v_n() => Slot::VR(k - self.v_r(0)),
            k if k == self.v_n() => Slot::VN,
            k if k < p => Slot::Beta(k - self.beta(0)),
            k if k == p => Slot::Work,
            k if k == p + 1 => Slot::AbsWork,
            k if k == p + 2 => Slot::QVelocity,
            k if k == p + 3 => Slot::QFriction,
            k if k == p + 4 => Slot::QTorque,
            _ => return None,
        })
    }

    /// Index in `self` of entry `k` of a state laid out as `from` (`from.rollers` ≤
    /// `self.rollers`): how a narrower instance sits in a kernel of wider roller stride.
    pub fn remap(&self, from: Layout, k: usize) -> usize {
        let slot = from
            .slot(k)
            .unwrap_or_else(|| panic!("state index {k} past the end of {from:?}"));
        self.index(slot)
    }

    /// Human-readable name of state `k`, for tolerance tables and debugging.
    pub fn name(&self, k: usize) -> String {
        self.slot(k)
            .map_or_else(|| format!("?{k}"), |s| s.to_string())
    }
}

/// Where each (interface, roller) block of sorted clearances sits in a flat array laid out
/// `[interface][roller][thread]`, interface 0 = SR, 1 = RN. The one definition of that index:
/// `Clearances`, `Plant`, the right-hand side and the GPU packing use it, and the WGSL header
/// gets its strides (`CL_STRIDE_INTERFACE`, `CL_STRIDE_ROLLER`, from which its `cl_base` is
/// built) from it, which is exact because the index is affine in (interface, roller).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClearanceIndex {
    /// Rollers N (the roller stride of a GPU batch).
    pub rollers: usize,
    /// Threads per roller and interface n (the thread stride of a GPU batch).
    pub threads: usize,
}

impl ClearanceIndex {
    /// Interfaces per roller: screw–roller and roller–nut.
    pub const INTERFACES: usize = 2;

    /// The index of `rollers` rollers with `threads` threads each.
    pub const fn new(rollers: usize, threads: usize) -> Self {
        ClearanceIndex { rollers, threads }
    }
    /// Start of the block of roller `i` at interface `k`.
    #[inline(always)]
    pub const fn block(&self, k: usize, i: usize) -> usize {
        (k * self.rollers + i) * self.threads
    }
    /// Index of thread `j` of roller `i` at interface `k`.
    #[inline(always)]
    pub const fn entry(&self, k: usize, i: usize, j: usize) -> usize {
        self.block(k, i) + j
    }
    /// (interface, roller) blocks in all.
    pub const fn blocks(&self) -> usize {
        Self::INTERFACES * self.rollers
    }
    /// Entries in all.
    pub const fn len(&self) -> usize {
        self.blocks() * self.threads
    }
    /// True when there is no clearance (no roller or no thread).
    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Distance between the blocks of one roller at consecutive interfaces.
    pub const fn interface_stride(&self) -> usize {
        self.block(1, 0) - self.block(0, 0)
    }
    /// Distance between the blocks of consecutive rollers at one interface.
    pub const fn roller_stride(&self) -> usize {
        self.block(0, 1) - self.block(0, 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slot_and_index_are_inverse_and_cover_the_state() {
        for n in [1, 3, 16] {
            let l = Layout::new(n);
            for k in 0..l.len() {
                let s = l.slot(k).expect("inside the state");
                assert_eq!(l.index(s), k, "{s} of {n} rollers");
            }
            assert_eq!(l.slot(l.len()), None);
            assert_eq!(l.name(l.v_n()), "v_n");
            assert_eq!(l.name(l.beta(n - 1)), format!("beta[{}]", n - 1));
            assert_eq!(l.slot(l.q_torque()).map(Slot::kind), Some(Slot::KINDS - 1));
        }
        // A 3-roller state in a 5-wide kernel: every entry lands on a distinct kernel slot.
        let (kl, l) = (Layout::new(5), Layout::new(3));
        let mut seen: Vec<usize> = (0..l.len()).map(|k| kl.remap(l, k)).collect();
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), l.len());
        assert!(seen.iter().all(|&i| i < kl.len()));
    }

    /// The WGSL's `cl_base` is `iface * CL_STRIDE_INTERFACE + i * CL_STRIDE_ROLLER`: that is the
    /// block index only while the index is affine in (interface, roller) with those strides, and
    /// the blocks tile the array without gaps.
    #[test]
    fn clearance_blocks_are_affine_and_tile_the_array() {
        for (r, t) in [(1, 1), (5, 20), (16, 64), (3, 7)] {
            let c = ClearanceIndex::new(r, t);
            let mut seen = vec![];
            for k in 0..ClearanceIndex::INTERFACES {
                for i in 0..r {
                    assert_eq!(
                        c.block(k, i),
                        c.block(0, 0) + k * c.interface_stride() + i * c.roller_stride(),
                        "block ({k}, {i}) of {c:?}"
                    );
                    seen.extend((0..t).map(|j| c.entry(k, i, j)));
                }
            }
            seen.sort();
            assert_eq!(seen, (0..c.len()).collect::<Vec<_>>(), "{c:?}");
            assert_eq!(c.blocks() * t, c.len());
        }
    }
}
