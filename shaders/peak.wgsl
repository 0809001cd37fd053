// The adapter's peak f32 FMA throughput (src/gpu/peak.rs), on its own bindings (not the model's).
// The loader (src/gpu/peak.rs) prepends a header generated from Rust: the workgroup size WG, the
// updates per chain per iteration UNROLL, the uniform's type PeakParams (from `gpu_struct!`) and
// the two bindings `params` and `sums`; the `// #unroll` loop is expanded as in the model's files.
//
// Every invocation runs 16 independent chains (four vec4) of x <- fma(x, a, b), UNROLL = 8 updates
// per chain written out per iteration of its one loop, `iters` iterations: 256 flop per
// iteration (an FMA counts 2). Independent chains hide the FMA latency within an invocation; the
// host fills the device with enough workgroups for the rest. The loop runs `iters` <= 4096 times,
// far below the 65535 iterations after which Mesa's gallivm (llvmpipe, lavapipe) ends every loop
// of an invocation (src/gpu/budget.rs).
//
// The host passes a = 1 and b = 2^-12 through the uniform (unknown to the compiler, which can
// therefore neither fold nor merge the chains): chain k starts at k / 16 and, after n updates,
// holds k / 16 + n 2^-12 exactly in f32 (at most 16 + 12 significant bits for the n <= 32768
// updates allowed), so the sum each invocation writes is exact and tells whether every
// iteration ran.

@compute @workgroup_size(WG)
fn peak(@builtin(global_invocation_id) gid: vec3<u32>) {
    let a = vec4<f32>(params.a);
    let b = vec4<f32>(params.b);
    let s = params.spacing;
    var x0 = vec4<f32>(0.0, 1.0, 2.0, 3.0) * s;
    var x1 = vec4<f32>(4.0, 5.0, 6.0, 7.0) * s;
    var x2 = vec4<f32>(8.0, 9.0, 10.0, 11.0) * s;
    var x3 = vec4<f32>(12.0, 13.0, 14.0, 15.0) * s;
    for (var i = 0u; i < params.iters; i++) {
        // #unroll
        for (var u = 0u; u < UNROLL; u++) {
            x0 = fma(x0, a, b); x1 = fma(x1, a, b); x2 = fma(x2, a, b); x3 = fma(x3, a, b);
        }
    }
    let idx = gid.y * params.row + gid.x;
    if idx < params.count {
        let t = (x0 + x1) + (x2 + x3);
        sums[idx] = (t.x + t.y) + (t.z + t.w);
    }
}
