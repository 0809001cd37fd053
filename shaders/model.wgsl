// The planetary roller screw model (docs/model.md) in f32: the kernel's resources, the flank
// law (§4), LuGre and rolling friction (§5), the right-hand side (§6) and the stored energy (§7).
// It follows src/model/{contact,friction,rhs}.rs operation for operation, with one deliberate
// exception: `interface_sum` and `interface_energy` evaluate z's side of every thread and, in a
// kernel built for interference, the opposite side of every thread, branch-free (described at
// `interface_sum`), where the scalar CPU paths (contact.rs `Leading`) give both sides only to
// the leading threads with negative clearance, z's side to the rest, and stop at the first
// thread that cannot touch; the CPU lane engines use this kernel's algorithm (contact.rs
// `Every`, with a fused multiply-add for the damped force). Both give
// the same sums up to rounding; `rhs_parity_random_states` in tests/gpu.rs checks the GPU's
// right-hand side against the CPU's over open, closed and interfering contacts.
//
// A loop preceded by the line `// #unroll` (or `// #unroll M`: only when the trip count is at
// most M, which bounds the code size and the driver's compile time; M names a Rust constant,
// UNROLL_THREADS_MAX or UNROLL_ROLLERS_MAX of src/gpu/shader.rs) has a constant trip count;
// the loader replaces it by that many copies of its body (`let` binding the index), so indices
// into the private arrays are constants and the arrays live in registers: Mesa's
// llvmpipe/lavapipe otherwise index them per lane through memory and count every iteration
// against a per-invocation loop limit.
//
// The loader (src/gpu/shader.rs) prepends a header generated from Rust that declares, for one
// batch, everything this file shares with Rust: the strides R, T, WG, the clearance variant
// CL_PRIVATE, the feature switches INTERFERENCE, PROBES and ENERGY_PROBE (KernelFeatures: code
// no instance of the batch needs is left out), MAX_ROLLERS and MAX_THREADS, the state layout
// (NP, NS, I_PHI … I_QT, i_zsr, i_zrn, i_vr, i_beta), the clearance blocks (cl_base, CL, NB),
// the STATUS_*, SCENARIO_*, PROFILE_* and CH_* codes, NO_PROBE, the probe channel switch
// `probe_value`, the EVAL_IN_* / EVAL_OUT_* positions, PAD_CLEARANCE, ENERGY_FLOOR, TWO_PI,
// NEG_BIG, the structs Dispatch, Instance and Tracker (from `gpu_struct!` in
// src/gpu/layout.rs), and Drive, Aux and FlankSum (the model's, from `wgsl_mirror!` there).
// Every private array thus has a compile-time size and the roller loops unroll.

// tanh saturates to 1 in f32 beyond |x| = 9.1; clamping keeps drivers that compute tanh from
// exponentials away from inf/inf.
const TANH_CLAMP: f32 = 20.0;

// Bindings: BINDINGS in src/gpu/layout.rs builds the bind group layout and every bind group;
// tests/gpu_layout.rs checks these declarations against it by name.
@group(0) @binding(0) var<uniform> dispatch: Dispatch;
@group(0) @binding(1) var<storage, read> instances: array<Instance>;
// Sorted clearances, m, instance-fastest (coalesced): ((iface * R + i) * T + j) * count + inst.
@group(0) @binding(2) var<storage, read> clearances: array<f32>;
// State, instance-fastest: state[s * count + inst] (debug entry: NS states then the drive).
@group(0) @binding(3) var<storage, read_write> state: array<f32>;
@group(0) @binding(4) var<storage, read_write> trackers: array<Tracker>;
// Probe samples (step entry) or derivative + aux + energy (debug entry).
@group(0) @binding(5) var<storage, read_write> probes: array<f32>;

// The stage state the right-hand side reads and the derivative it writes.
var<private> ys: array<f32, NS>;
var<private> dy: array<f32, NS>;
// This instance's sorted clearances, [interface][roller][thread] with strides R and T, when
// CL_PRIVATE (else a dummy entry).
var<private> cl: array<f32, CL>;
var<private> inst_id: u32;

// Drive at time (k + c) dt as Scenario::drive_at: time from the integer step, sine phase from
// k mod period_steps.
fn drive_at(p: Instance, k: u32, c: f32) -> Drive {
    var d: Drive;
    d.window = select(0.0, 1.0, k >= p.window_start);
    if p.scenario == SCENARIO_SPEED {
        let t = (f32(k) + c) * p.dt;
        if p.profile == PROFILE_STEP {
            d.omega_in = p.omega0;
        } else {
            let x = max(min(t / p.ramp_time, 1.0), 0.0);
            d.omega_in = p.omega0 * x * x * (3.0 - 2.0 * x);
        }
        d.load = p.load;
    } else {
        let m = p.period_steps;
        let phase = TWO_PI * (f32(k % m) + c) / f32(m);
        d.omega_in = 0.0;
        d.load = p.load * sin(phase);
    }
    return d;
}

// Closed-form θ_in at step k, rad (Scenario::theta_in, in f32).
fn theta_in(p: Instance, k: u32) -> f32 {
    if p.scenario != SCENARIO_SPEED {
        return 0.0;
    }
    let t = f32(k) * p.dt;
    if p.profile == PROFILE_STEP {
        return p.omega0 * max(t, 0.0);
    }
    if t >= p.ramp_time {
        return p.omega0 * (t - 0.5 * p.ramp_time);
    }
    let x = max(t / p.ramp_time, 0.0);
    return p.omega0 * p.ramp_time * (x * x * x - 0.5 * x * x * x * x);
}

// Flank sums of one interface at approach z (the same sums as contact.rs interface_sum, by a
// different algorithm) over the clearances
// cl[base .. base + T], ascending, of one (interface, roller) block.
//
// Deliberately not the scalar CPU's algorithm (tests/gpu.rs rhs_parity_random_states proves they
// agree; contact.rs `Every` is this one for the CPU lanes, except that it takes the other flank
// only over the leading threads with a negative clearance in some lane: the same sums, bit for
// bit, as the paragraph below explains; the f32 lanes take a fully engaged interface from its
// series instead, series.rs `Engaged`, which this kernel does not: docs/model.md §13). The scalar CPU gives both flanks to the leading threads
// with c_j < 0 only, z's side to the rest, and stops at the first c_j >= |z|. Here, for SIMD lanes that all run to the end anyway: with
// δa = |z| − c_j (the flank on z's side) and δb = −|z| − c_j (the other one, which can touch only
// where c_j < 0, i.e. interference), every thread's z-side flank is evaluated branch-free with one
// square root (open flanks add exactly +0: with d⁺ = max(δa, 0) the elastic term is k d⁺ √d⁺ = +0,
// only the force needs the select, since ż may push). A kernel built for interference
// (INTERFERENCE) evaluates the other flank of every thread the same way: where c_j >= 0, δb <= 0
// and it adds +0, so the sums are those of the interfering threads alone, bit for bit. (A loop
// over only the leading threads with negative clearance was 1.6× slower on lavapipe: its trip
// count differs per lane, so it indexes the private clearances per lane through memory; a kernel
// without interference has neither loop.) σ = sign z maps them back to F⁺ and F⁻:
// f = σ (Σ F_a − Σ F_b), |f| sum = Σ F_a + Σ F_b, elastic = σ (Σ E_a − Σ E_b). Padding threads
// (j >= n) carry PAD_CLEARANCE and never touch.
fn interface_sum(k: f32, c: f32, z: f32, z_dot: f32, base: u32) -> FlankSum {
    let az = abs(z);
    let sg = select(-1.0, 1.0, z >= 0.0);
    // The z-side flank closes at +σ ż, the other one at −σ ż.
    let cz = sg * c * z_dot;
    var fa = 0.0;
    var ea = 0.0;
    var fb = 0.0;
    var eb = 0.0;
    // #unroll UNROLL_THREADS_MAX
    for (var j = 0u; j < T; j++) {
        let cj = clr(base + j);
        let d = az - cj;
        let dp = max(d, 0.0);
        let e = k * dp * sqrt(dp);
        fa += select(0.0, max(e + cz, 0.0), d > 0.0);
        ea += e;
        // The opposite flank, in the same pass (one clearance read); its own sums keep their
        // order, so the bits are those of a separate loop.
        if INTERFERENCE {
            let db = -az - cj;
            let dbp = max(db, 0.0);
            let eo = k * dbp * sqrt(dbp);
            fb += select(0.0, max(eo - cz, 0.0), db > 0.0);
            eb += eo;
        }
    }
    var r: FlankSum;
    r.force = sg * (fa - fb);
    r.magnitude = fa + fb;
    r.elastic = sg * (ea - eb);
    return r;
}

// Elastic energy of one interface's flanks (contact.rs interface_energy), split and branch-free
// as in interface_sum.
fn interface_energy(k: f32, z: f32, base: u32) -> f32 {
    let az = abs(z);
    var e = 0.0;
    // #unroll UNROLL_THREADS_MAX
    for (var j = 0u; j < T; j++) {
        let d = az - clr(base + j);
        e += select(0.0, 0.4 * k * d * d * sqrt(max(d, 0.0)), d > 0.0);
    }
    if INTERFERENCE {
        // #unroll UNROLL_THREADS_MAX
        for (var j = 0u; j < T; j++) {
            let d = -az - clr(base + j);
            e += select(0.0, 0.4 * k * d * d * sqrt(max(d, 0.0)), d > 0.0);
        }
    }
    return e;
}

// Copies the instance's clearances into `cl` (CL_PRIVATE; once per dispatch).
fn load_clearances(inst: u32) {
    inst_id = inst;
    if !CL_PRIVATE {
        return;
    }
    // #unroll
    for (var b = 0u; b < NB; b++) {
        // #unroll UNROLL_THREADS_MAX
        for (var j = 0u; j < T; j++) {
            // min: a no-op here (the index is < CL), but it keeps the unrolled constant indices
            // inside the coalesced variant's one-entry dummy, which the GL backend's GLSL
            // compiler rejects even in code never run.
            cl[min(b * T + j, CL - 1u)] = clearances[(b * T + j) * dispatch.count + inst];
        }
    }
}

// Clearance q of this instance: from the private copy (CL_PRIVATE: registers on llvmpipe /
// lavapipe), or straight from the instance-fastest storage buffer, where the invocations of a
// workgroup read neighbouring words (the coalesced variant for GPUs, and any kernel whose thread
// loops are too long to unroll). Both read the same f32, so the results are the same bits.
fn clr(q: u32) -> f32 {
    if CL_PRIVATE {
        return cl[min(q, CL - 1u)];
    }
    return clearances[q * dispatch.count + inst_id];
}

// friction.rs stribeck.
fn stribeck(mu_c: f32, mu_s: f32, v_s: f32, v: f32) -> f32 {
    let r = v / v_s;
    return mu_c + (mu_s - mu_c) * exp(-(r * r));
}

// friction.rs rolling_torque.
fn rolling_torque(mu_r: f32, rho_roll: f32, omega_eps: f32, fn_total: f32, omega: f32) -> f32 {
    return mu_r * fn_total * rho_roll * tanh(clamp(omega / omega_eps, -TANH_CLAMP, TANH_CLAMP));
}

// dy = f(ys) for the drive d (rhs.rs rhs); returns the auxiliary outputs.
fn rhs(p: Instance, d: Drive) -> Aux {
    let phi = ys[I_PHI];
    let omega = ys[I_OMEGA];
    let x_s = ys[I_XS];
    let v_s = ys[I_VS];
    let v_n = ys[I_VN];

    let slip = d.omega_in - omega;
    let torque_in = p.k1 * phi + p.c1 * slip;
    let v_r = p.slide_lever * omega;
    let mu = stribeck(p.mu_c, p.mu_s, p.v_s, v_r);

    var sum_f_sr = 0.0;
    var sum_f_rn = 0.0;
    var sum_fl = 0.0;
    var sum_fn = 0.0;
    var pen_sr = NEG_BIG;
    var pen_rn = NEG_BIG;
    var p_flank = 0.0;
    var p_lugre = 0.0;
    // #unroll UNROLL_ROLLERS_MAX
    for (var i = 0u; i < R; i++) {
        if i < p.rollers {
            let z_sr = ys[i_zsr(i)];
            let z_rn = ys[i_zrn(i)];
            let v_ri = ys[i_vr(i)];
            let zd_sr = v_ri - v_s - p.a * omega;
            let zd_rn = v_n - v_ri;
            let sr = interface_sum(p.k_sr, p.c_sr, z_sr, zd_sr, cl_base(0u, i));
            let rn = interface_sum(p.k_rn, p.c_rn, z_rn, zd_rn, cl_base(1u, i));
            pen_sr = max(pen_sr, abs(z_sr) - clr(cl_base(0u, i)));
            pen_rn = max(pen_rn, abs(z_rn) - clr(cl_base(1u, i)));

            let fn_sr = sr.magnitude * p.inv_cos_sr;
            let fn_rn = rn.magnitude * p.inv_cos_rn;
            let beta = ys[i_beta(i)];
            let g = max(fn_sr, p.fn_min) * mu;
            // friction.rs lugre
            let beta_dot = v_r - p.k0 * abs(v_r) * beta / g;
            let f_l = p.k0 * beta + p.k1_lugre * beta_dot + p.k2_lugre * v_r;

            dy[i_zsr(i)] = zd_sr;
            dy[i_zrn(i)] = zd_rn;
            dy[i_vr(i)] = (rn.force - sr.force) * p.inv_m_r;
            dy[i_beta(i)] = beta_dot;

            sum_f_sr += sr.force;
            sum_f_rn += rn.force;
            sum_fl += f_l;
            sum_fn += fn_sr + fn_rn;
            p_flank += zd_sr * (sr.force - sr.elastic) + zd_rn * (rn.force - rn.elastic);
            p_lugre += f_l * v_r - p.k0 * beta * beta_dot;
        } else {
            // Padding roller of a narrower instance: frozen at zero.
            dy[i_zsr(i)] = 0.0;
            dy[i_zrn(i)] = 0.0;
            dy[i_vr(i)] = 0.0;
            dy[i_beta(i)] = 0.0;
        }
    }
    let t_rr = rolling_torque(p.mu_r, p.rho_roll, p.omega_eps, sum_fn, omega);

    dy[I_PHI] = slip;
    dy[I_OMEGA] = (torque_in + p.a * sum_f_sr - p.slide_lever * sum_fl - t_rr) * p.inv_j_eq;
    dy[I_XS] = v_s;
    dy[I_VS] = (sum_f_sr - p.k2 * x_s - p.c2 * v_s) * p.inv_m_s;
    dy[I_VN] = (-sum_f_rn - d.load) * p.inv_m_n;

    let power_in = torque_in * d.omega_in - d.load * v_n;
    let power_diss = p.c1 * slip * slip + p.c2 * v_s * v_s + p_flank + p_lugre + t_rr * omega;
    dy[I_W] = power_in - power_diss;
    dy[I_A] = abs(power_in);
    dy[I_QV] = d.window * v_n;
    dy[I_QF] = d.window * sum_fl;
    dy[I_QT] = d.window * torque_in;

    var aux: Aux;
    aux.friction = sum_fl;
    aux.input_torque = torque_in;
    aux.force_sr = sum_f_sr;
    aux.force_rn = sum_f_rn;
    aux.penetration_sr = pen_sr;
    aux.penetration_rn = pen_rn;
    aux.power_in = power_in;
    return aux;
}

// Stored energy E of ys (rhs.rs energy), J.
fn energy(p: Instance) -> f32 {
    var e = 0.5 * p.j_eq * ys[I_OMEGA] * ys[I_OMEGA]
        + 0.5 * p.m_s * ys[I_VS] * ys[I_VS]
        + 0.5 * p.m_n * ys[I_VN] * ys[I_VN]
        + 0.5 * p.k1 * ys[I_PHI] * ys[I_PHI]
        + 0.5 * p.k2 * ys[I_XS] * ys[I_XS];
    // #unroll UNROLL_ROLLERS_MAX
    for (var i = 0u; i < R; i++) {
        if i < p.rollers {
            let v = ys[i_vr(i)];
            let b = ys[i_beta(i)];
            e += 0.5 * p.m_r * v * v + 0.5 * p.k0 * b * b;
            e += interface_energy(p.k_sr, ys[i_zsr(i)], cl_base(0u, i));
            e += interface_energy(p.k_rn, ys[i_zrn(i)], cl_base(1u, i));
        }
    }
    return e;
}

// x_N = x_S + z_SR,1 + z_RN,1 + a (θ_in − φ) of ys (rhs.rs nut_displacement), m.
fn nut_displacement(p: Instance, theta: f32) -> f32 {
    return ys[I_XS] + ys[i_zsr(0u)] + ys[i_zrn(0u)] + p.a * (theta - ys[I_PHI]);
}

// True when x is NaN or ±inf (all exponent bits set); immune to fast-math folding.
fn nonfinite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) == 0x7f800000u;
}
