//! State layout (docs/model.md §3), extended by the integrated bookkeeping quantities.
//!
//! Physical states first (5 + 4N), in the order of docs/model.md §3, then W (net work in), A (∫|P_in|) and
//! three window quadratures used by the speed metrics: ∫v_N, ∫F_L and ∫T_S over the last 20 %
//! of the run (their integrand is multiplied by the window weight, 0 or 1).
//! Kept in sync with the index helpers in `shaders/model.wgsl`.

/// Index map of the state vector of a mechanism with `rollers` rollers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Rollers N.
    pub rollers: usize,
}

impl Layout {
    /// φ = θ_in − θ_S, rad.
    pub const PHI: usize = 0;
    /// ω_S, rad/s.
    pub const OMEGA: usize = 1;
    /// x_S, axial deflection of the screw, m.
    pub const XS: usize = 2;
    /// v_S, axial velocity of the screw, m/s.
    pub const VS: usize = 3;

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
        5 + 4 * self.rollers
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
        self.physical() + 5
    }
    /// Always false: a mechanism has at least the shaft states.
    pub const fn is_empty(&self) -> bool {
        false
    }
    /// Human-readable name of state `k`, for tolerance tables and debugging.
    pub fn name(&self, k: usize) -> String {
        let n = self.rollers;
        match k {
            0 => "phi".into(),
            1 => "omega_s".into(),
            2 => "x_s".into(),
            3 => "v_s".into(),
            k if k < 4 + n => format!("z_sr[{}]", k - 4),
            k if k < 4 + 2 * n => format!("z_rn[{}]", k - 4 - n),
            k if k < 4 + 3 * n => format!("v_r[{}]", k - 4 - 2 * n),
            k if k == 4 + 3 * n => "v_n".into(),
            k if k < 5 + 4 * n => format!("beta[{}]", k - 5 - 3 * n),
            k if k == self.work() => "W".into(),
            k if k == self.abs_work() => "A".into(),
            k if k == self.q_velocity() => "q_velocity".into(),
            k if k == self.q_friction() => "q_friction".into(),
            k if k == self.q_torque() => "q_torque".into(),
            _ => format!("?{k}"),
        }
    }
}
