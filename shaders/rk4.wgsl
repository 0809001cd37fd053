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

// Writes probe sample s of the step point held in ys (only the channels in the mask).
fn write_probe(p: Instance, s: u32, x_n: f32, aux: Aux, inst: u32) {
    var slot = p.probe_offset + s * p.probe_channels;
    for (var c = 0u; c < N_CHANNELS; c++) {
        if (p.probe_mask & (1u << c)) == 0u {
            continue;
        }
        var v = 0.0;
        switch c {
            case CH_NUT_DISPLACEMENT: { v = x_n; }
            case CH_NUT_VELOCITY: { v = ys[I_VN]; }
            case CH_FRICTION: { v = aux.friction; }
            case CH_SCREW_SPEED: { v = ys[1]; }
            case CH_INPUT_TORQUE: { v = aux.input_torque; }
            case CH_FORCE_SR: { v = aux.force_sr; }
            case CH_FORCE_RN: { v = aux.force_rn; }
            default: { v = (energy(p, inst) - tr.e0 - ys[I_W]) / max(ys[I_A], ENERGY_FLOOR); }
        }
        probes[slot] = v;
        slot += 1u;
    }
}

// Observer::observe at step point k (state in ys, its stage-1 aux in `aux`).
fn observe_point(p: Instance, k: u32, aux: Aux, inst: u32) {
    tr.pen_sr_all = max(tr.pen_sr_all, aux.penetration_sr);
    tr.pen_rn_all = max(tr.pen_rn_all, aux.penetration_rn);
    tr.friction_max = max(tr.friction_max, aux.friction);
    let x_n = nut_displacement(p, theta_in(p, k));
    if k >= p.window_start && k <= p.window_end {
        tr.x_min = min(tr.x_min, x_n);
        tr.x_max = max(tr.x_max, x_n);
        tr.pen_sr_window = max(tr.pen_sr_window, aux.penetration_sr);
        tr.pen_rn_window = max(tr.pen_rn_window, aux.penetration_rn);
    }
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

@compute @workgroup_size(WG)
fn step_chunk(@builtin(global_invocation_id) gid: vec3<u32>) {
    let inst = gid.x;
    let count = dispatch.count;
    if inst >= count {
        return;
    }
    tr = trackers[inst];
    if tr.status != STATUS_RUNNING {
        return;
    }
    let p = instances[inst];
    for (var s = 0u; s < NS; s++) {
        y[s] = state[s * count + inst];
    }
    if tr.step == 0u {
        ys = y;
        tr.e0 = energy(p, inst);
    }
    let dt = p.dt;
    let half = 0.5 * dt;
    let sixth = dt / 6.0;
    for (var n = 0u; n < dispatch.chunk; n++) {
        let k = tr.step;
        if k >= p.steps {
            break;
        }
        // Stage 1 at the step point, which it also reports.
        ys = y;
        let aux = rhs(p, drive_at(p, k, 0.0), inst);
        observe_point(p, k, aux, inst);
        for (var s = 0u; s < NS; s++) {
            k1[s] = dy[s];
            ys[s] = y[s] + half * dy[s];
        }
        let mid = drive_at(p, k, 0.5);
        _ = rhs(p, mid, inst);
        for (var s = 0u; s < NS; s++) {
            k23[s] = dy[s];
            ys[s] = y[s] + half * dy[s];
        }
        _ = rhs(p, mid, inst);
        for (var s = 0u; s < NS; s++) {
            k23[s] = k23[s] + dy[s];
            ys[s] = y[s] + dt * dy[s];
        }
        _ = rhs(p, drive_at(p, k, 1.0), inst);
        var bad = false;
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
    if tr.status == STATUS_RUNNING && tr.step >= p.steps {
        // The last point has no following step whose first stage would report it.
        ys = y;
        let aux = rhs(p, drive_at(p, p.steps - 1u, 1.0), inst);
        observe_point(p, p.steps, aux, inst);
        tr.e_end = energy(p, inst);
        tr.steps_done = p.steps;
        tr.status = STATUS_DONE;
    }
    for (var s = 0u; s < NS; s++) {
        state[s * count + inst] = y[s];
    }
    trackers[inst] = tr;
}

// Evaluates the right-hand side once per instance: input state[s * count + inst] for s < NS,
// then ω_in, F_a and the window weight; output probes[s * count + inst]: dy (NS values), the
// seven Aux fields in declaration order, then the stored energy.
@compute @workgroup_size(WG)
fn eval_rhs(@builtin(global_invocation_id) gid: vec3<u32>) {
    let inst = gid.x;
    let count = dispatch.count;
    if inst >= count {
        return;
    }
    let p = instances[inst];
    for (var s = 0u; s < NS; s++) {
        ys[s] = state[s * count + inst];
    }
    let d = Drive(state[NS * count + inst], state[(NS + 1u) * count + inst], state[(NS + 2u) * count + inst]);
    let aux = rhs(p, d, inst);
    let e = energy(p, inst);
    for (var s = 0u; s < NS; s++) {
        probes[s * count + inst] = dy[s];
    }
    probes[NS * count + inst] = aux.friction;
    probes[(NS + 1u) * count + inst] = aux.input_torque;
    probes[(NS + 2u) * count + inst] = aux.force_sr;
    probes[(NS + 3u) * count + inst] = aux.force_rn;
    probes[(NS + 4u) * count + inst] = aux.penetration_sr;
    probes[(NS + 5u) * count + inst] = aux.penetration_rn;
    probes[(NS + 6u) * count + inst] = aux.power_in;
    probes[(NS + 7u) * count + inst] = e;
}
