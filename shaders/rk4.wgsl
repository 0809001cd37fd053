// Fixed-step RK4 over a chunk of steps per dispatch, and a debug entry point that evaluates
// the right-hand side once. Twin of `run_rk4` in src/simulate.rs and src/solver/rk4.rs: the
// same stage order, stage 1 reporting the step point, window membership and probes by step
// index, the last point observed after the last step, and a non-finite state stopping the
// instance. Concatenated after model.wgsl.

var<private> y: array<f32, NS>;
var<private> k1: array<f32, NS>;
var<private> k23: array<f32, NS>;
var<private> tr: Tracker;

// ProbeSchedule::step_of: sample s sits at s q + (s r) / (samples − 1).
fn probe_step(p: Instance, s: u32) -> u32 {
    return s * p.probe_q + (s * p.probe_r) / (p.probe_samples - 1u);
}

// The probe channels at the step point held in ys (x_n its nut displacement, aux its stage-1
// outputs): the header's `probe_value` switches over Channel::ALL and calls probe_<channel>, so
// a channel added in Rust without its function here fails to compile.
fn probe_nut_displacement(p: Instance, x_n: f32, aux: Aux) -> f32 { return x_n; }
fn probe_nut_velocity(p: Instance, x_n: f32, aux: Aux) -> f32 { return ys[I_VN]; }
fn probe_friction_force(p: Instance, x_n: f32, aux: Aux) -> f32 { return aux.friction; }
fn probe_screw_speed(p: Instance, x_n: f32, aux: Aux) -> f32 { return ys[I_OMEGA]; }
fn probe_input_torque(p: Instance, x_n: f32, aux: Aux) -> f32 { return aux.input_torque; }
fn probe_contact_force_sr(p: Instance, x_n: f32, aux: Aux) -> f32 { return aux.force_sr; }
fn probe_contact_force_rn(p: Instance, x_n: f32, aux: Aux) -> f32 { return aux.force_rn; }
fn probe_energy_residual(p: Instance, x_n: f32, aux: Aux) -> f32 {
    // Only a kernel for a batch that samples the energy residual contains the energy
    // (llvmpipe/lavapipe would evaluate it, masked, at every step).
    var v = 0.0;
    if ENERGY_PROBE {
        v = (energy(p) - tr.e0 - ys[I_W]) / max(ys[I_A], ENERGY_FLOOR);
    }
    return v;
}

// Writes probe sample s of the step point held in ys (only the channels in the mask).
fn write_probe(p: Instance, s: u32, x_n: f32, aux: Aux, inst: u32) {
    var slot = p.probe_offset + s * p.probe_channels;
    for (var c = 0u; c < N_CHANNELS; c++) {
        if (p.probe_mask & (1u << c)) == 0u {
            continue;
        }
        probes[slot] = probe_value(c, p, x_n, aux);
        slot += 1u;
    }
}

// Kahan (compensated) summation: (sum, compensation) after adding v; the true sum is
// sum − compensation. A window of ~10^5 steps would otherwise lose f32 digits to rounding.
// (s − acc.x) − d is zero in exact arithmetic, and drivers simplify float expressions that are
// not marked exact (WGSL has no `precise`; Mesa folds this one to 0): `one`, a 1.0 read from the
// tracker buffer, hides the identity without changing a bit (s · 1 is exact).
fn kahan_add(acc: vec2<f32>, v: f32, one: f32) -> vec2<f32> {
    let d = v - acc.y;
    let s = acc.x + d;
    return vec2<f32>(s, (s * one - acc.x) - d);
}

// Starts a load period at the step point held in ys (x_n its nut displacement): the CPU's
// `start_period` (src/observe.rs).
fn start_period(x_n: f32, aux: Aux) {
    tr.x_start = x_n;
    tr.v_start = ys[I_VN];
    tr.x_min = x_n;
    tr.x_max = x_n;
    tr.pen_sr_period = aux.penetration_sr;
    tr.pen_rn_period = aux.penetration_rn;
    tr.h1_cos = 0.0;
    tr.h1_cos_err = 0.0;
    tr.h1_sin = 0.0;
    tr.h1_sin_err = 0.0;
}

// Writes the record of the load period the trackers hold into slot `periods mod PERIOD_RING`
// of the instance's ring, in the field order of `PeriodRecord` (src/observe/steady.rs), which
// src/gpu/readback.rs decodes.
fn write_period(p: Instance) {
    let o = p.ring_offset + (tr.periods % PERIOD_RING) * PERIOD_FIELDS;
    probes[o] = tr.x_start;
    probes[o + 1u] = tr.v_start;
    probes[o + 2u] = tr.h1_cos - tr.h1_cos_err;
    probes[o + 3u] = tr.h1_sin - tr.h1_sin_err;
    probes[o + 4u] = tr.x_min;
    probes[o + 5u] = tr.x_max;
    probes[o + 6u] = tr.pen_sr_period;
    probes[o + 7u] = tr.pen_rn_period;
    tr.periods += 1u;
}

// Adds w · (cos θ, sin θ) to the period's first-harmonic sums.
fn add_harmonic(wc: f32, ws: f32) {
    let c = kahan_add(vec2<f32>(tr.h1_cos, tr.h1_cos_err), wc, tr.one);
    let s = kahan_add(vec2<f32>(tr.h1_sin, tr.h1_sin_err), ws, tr.one);
    tr.h1_cos = c.x;
    tr.h1_cos_err = c.y;
    tr.h1_sin = s.x;
    tr.h1_sin_err = s.y;
}

// Observer::observe at step point k (state in ys, its stage-1 aux in `aux`). `once` is false on
// the extra pass that ends a chunk short of the run's end: the next dispatch observes the same
// point again, which the extrema and the probe schedule absorb but a period's sums and records
// would count twice.
fn observe_point(p: Instance, k: u32, aux: Aux, inst: u32, once: bool) {
    tr.pen_sr_all = max(tr.pen_sr_all, aux.penetration_sr);
    tr.pen_rn_all = max(tr.pen_rn_all, aux.penetration_rn);
    tr.friction_max = max(tr.friction_max, aux.friction);
    let x_n = nut_displacement(p, theta_in(p, k));
    if p.scenario == SCENARIO_HARMONIC && once {
        // The load period's record (observe::steady::PeriodRecord): the trapezoid rule over its
        // uniform step points, the phase from the integer step as drive_at's; the point between
        // two periods ends one, with half its weight, and starts the next with the other half.
        let m = p.period_steps;
        let pos = k % m;
        let theta = TWO_PI * f32(pos) / f32(m);
        let edge = pos == 0u;
        let wx = select(p.dt, 0.5 * p.dt, edge) * x_n;
        let wc = wx * cos(theta);
        let ws = wx * sin(theta);
        if k == 0u {
            start_period(x_n, aux);
        }
        tr.x_min = min(tr.x_min, x_n);
        tr.x_max = max(tr.x_max, x_n);
        tr.pen_sr_period = max(tr.pen_sr_period, aux.penetration_sr);
        tr.pen_rn_period = max(tr.pen_rn_period, aux.penetration_rn);
        if k > 0u {
            add_harmonic(wc, ws);
        }
        if edge && k > 0u {
            write_period(p);
            start_period(x_n, aux);
        }
        if edge {
            add_harmonic(wc, ws);
        }
    }
    // A kernel for a batch without probes has no probe loop (on llvmpipe/lavapipe its body, the
    // probe writes, would run masked at every step).
    if PROBES {
        loop {
            if tr.next_probe_step != k {
                break;
            }
            write_probe(p, tr.next_probe, x_n, aux, inst);
            tr.next_probe += 1u;
            if tr.next_probe < p.probe_samples {
                tr.next_probe_step = probe_step(p, tr.next_probe);
            } else {
                tr.next_probe_step = NO_PROBE;
            }
        }
    }
}

@compute @workgroup_size(WG)
fn step_chunk(@builtin(global_invocation_id) gid: vec3<u32>) {
    let count = dispatch.count;
    // Lanes past the end and finished instances do not return early: they mirror a valid
    // instance and take no step (on llvmpipe/lavapipe, lanes that returned early with
    // uninitialised private data can keep data-dependent loops alive and exhaust the
    // invocation's loop limit), and write nothing back.
    let live = gid.x < count;
    let inst = min(gid.x, count - 1u);
    tr = trackers[inst];
    let alive = live && tr.status == STATUS_RUNNING;
    let p = instances[inst];
    load_clearances(inst);
    // #unroll
    for (var s = 0u; s < NS; s++) {
        y[s] = state[s * count + inst];
    }
    let k0 = tr.step;
    let dt = p.dt;
    let half = 0.5 * dt;
    let sixth = dt / 6.0;
    // chunk steps, plus one pass for the last point when the run ends in this dispatch.
    for (var n = 0u; n <= dispatch.chunk; n++) {
        if !alive {
            break;
        }
        let k = tr.step;
        // The last point has no following step whose first stage would report it: it is
        // evaluated like a stage 4 of step k − 1 (time and phase as the CPU's).
        let last = k >= p.steps;
        ys = y;
        // One right-hand side in the code, four stages (solver/rk4.rs Rk4::step).
        for (var stage = 0u; stage < 4u; stage++) {
            var kd = k;
            var c = select(select(0.5, 1.0, stage == 3u), 0.0, stage == 0u);
            if last {
                kd = p.steps - 1u;
                c = 1.0;
            }
            let aux = rhs(p, drive_at(p, kd, c));
            if stage == 0u {
                // Stage 1 at the step point, which it also reports.
                observe_point(p, k, aux, inst, last || n < dispatch.chunk);
                if last {
                    break;
                }
            }
            // k1; k2 + k3 summed as the CPU does; the next stage's input.
            let h = select(half, dt, stage == 2u);
            // #unroll
            for (var s = 0u; s < NS; s++) {
                let d = dy[s];
                k1[s] = select(k1[s], d, stage == 0u);
                k23[s] = select(select(k23[s], k23[s] + d, stage == 2u), d, stage == 1u);
                ys[s] = y[s] + h * d;
            }
        }
        if last {
            tr.steps_done = p.steps;
            tr.status = STATUS_DONE;
            break;
        }
        if n == dispatch.chunk {
            // The extra pass is only for the last point.
            break;
        }
        // y += dt/6 (k1 + 2 (k2 + k3) + k4), k4 = dy.
        var bad = false;
        // #unroll
        for (var s = 0u; s < NS; s++) {
            y[s] = y[s] + sixth * (k1[s] + 2.0 * k23[s] + dy[s]);
            bad = bad | nonfinite(y[s]);
        }
        tr.step = k + 1u;
        if bad {
            tr.status = STATUS_NONFINITE;
            tr.steps_done = k + 1u;
            break;
        }
    }
    // A dispatch that stopped short without finishing was cut by the driver's loop limit: say
    // so, and let the runner repeat the batch with a shorter chunk.
    if alive && tr.status == STATUS_RUNNING && tr.step - k0 < min(dispatch.chunk, p.steps - k0) {
        tr.status = STATUS_LOOP_LIMIT;
    }
    if alive {
        // #unroll
        for (var s = 0u; s < NS; s++) {
            state[s * count + inst] = y[s];
        }
        trackers[inst] = tr;
    }
}

// Evaluates the right-hand side once per instance: input state[s * count + inst] for s < NS,
// then the drive at the EVAL_IN_* positions; output probes[s * count + inst]: dy (NS values),
// then the Aux fields and the stored energy at the EVAL_OUT_* positions (both orders are the
// EvalInput / EvalOutput tables of src/gpu/layout.rs, which the readback uses too).
@compute @workgroup_size(WG)
fn eval_rhs(@builtin(global_invocation_id) gid: vec3<u32>) {
    let count = dispatch.count;
    if gid.x >= count {
        return;
    }
    let inst = gid.x;
    let p = instances[inst];
    load_clearances(inst);
    // #unroll
    for (var s = 0u; s < NS; s++) {
        ys[s] = state[s * count + inst];
    }
    var d: Drive;
    d.omega_in = state[(NS + EVAL_IN_OMEGA_IN) * count + inst];
    d.load = state[(NS + EVAL_IN_LOAD) * count + inst];
    d.window = state[(NS + EVAL_IN_WINDOW) * count + inst];
    let aux = rhs(p, d);
    let e = energy(p);
    // #unroll
    for (var s = 0u; s < NS; s++) {
        probes[s * count + inst] = dy[s];
    }
    probes[(NS + EVAL_OUT_FRICTION) * count + inst] = aux.friction;
    probes[(NS + EVAL_OUT_INPUT_TORQUE) * count + inst] = aux.input_torque;
    probes[(NS + EVAL_OUT_FORCE_SR) * count + inst] = aux.force_sr;
    probes[(NS + EVAL_OUT_FORCE_RN) * count + inst] = aux.force_rn;
    probes[(NS + EVAL_OUT_PENETRATION_SR) * count + inst] = aux.penetration_sr;
    probes[(NS + EVAL_OUT_PENETRATION_RN) * count + inst] = aux.penetration_rn;
    probes[(NS + EVAL_OUT_POWER_IN) * count + inst] = aux.power_in;
    probes[(NS + EVAL_OUT_ENERGY) * count + inst] = e;
}
