#!/usr/bin/env bash
# One run on a machine with a GPU (docs/performance.md, "Running benches/device.sh"): build, list
# the adapters, `prsm bench --json` on every backend, then the GPU validation (the GPU test suite
# with PRSM_REQUIRE_GPU=1, `prsm validate` and a quick `prsm reproduce` case on the gpu backend).
#
#   benches/device.sh [OUT_DIR]          # OUT_DIR: default $OUT, else ./device-out
#   benches/device.sh --prepare DIR      # here, online: build and copy the binaries it needs to DIR
#
# The GPU machine reaches nothing (no crates download), so the build is one of:
#   PRSM_BIN=path/prsm [PRSM_GPU_TEST_BIN=path/gpu-tests]   binaries built elsewhere (--prepare);
#   cargo build --offline                                     when ~/.cargo (registry) travels along.
# Knobs: DEVICE_QUICK=1 (small sizes: a software adapter such as lavapipe in minutes),
# DEVICE_STEPS, DEVICE_INSTANCES (the one bench run of every backend), DEVICE_GPU_INSTANCES (the
# bench run that fills the GPU), DEVICE_STEP_TIMEOUT (s per step), DEVICE_PERF_EVENTS (the
# counters `perf stat` reads), WGPU_ADAPTER_NAME.
#
# Writes at most 10 files to OUT_DIR (device.log, info.txt, bench.json, bench-gpu.json,
# peak.json, counters.txt, width.txt, gpu-tests.log, validate.json, summary.txt); exit code 1 when a
# validation step (or any other step) failed, 2 on bad usage.
set -uo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

if [ "${1:-}" = "--prepare" ]; then
  dir=${2:?usage: benches/device.sh --prepare DIR}
  set -e
  mkdir -p "$dir"
  cargo build --release
  cp target/release/prsm "$dir/prsm"
  # The GPU tests' executables (test targets only: the prsm binary is listed too).
  exe=$(cargo test --release --test gpu --no-run --message-format=json 2>/dev/null |
    grep '"kind":\["test"\]' | sed -n 's/.*"executable":"\([^"]*\)".*/\1/p')
  for e in $exe; do
    cp "$e" "$dir/$(basename "$e" | sed 's/-[0-9a-f]*$//')-tests"
  done
  # Debug info makes the binaries large; the tree that travels is limited (64 MiB).
  strip "$dir"/* 2>/dev/null || true
  ls -la "$dir"
  exit 0
fi

out=${1:-${OUT:-./device-out}}
mkdir -p "$out" || exit 2
out=$(cd "$out" && pwd)
exec > >(tee "$out/device.log") 2>&1

quick=${DEVICE_QUICK:-0}
if [ "$quick" = 1 ]; then
  steps=${DEVICE_STEPS:-2000}
  instances=${DEVICE_INSTANCES:-64}
  gpu_instances=${DEVICE_GPU_INSTANCES:-256}
  sample=4
else
  steps=${DEVICE_STEPS:-10000}
  instances=${DEVICE_INSTANCES:-4096}
  gpu_instances=${DEVICE_GPU_INSTANCES:-65536}
  sample=8
fi
step_timeout=${DEVICE_STEP_TIMEOUT:-300}
failed=()
summary=()

# step NAME COMMAND...: runs it under the step timeout, records pass/fail with its time. Its
# own lines go to stderr, so that `step ... >file` captures the command's output alone.
step() {
  local name=$1
  shift
  echo >&2
  echo "=== $name: $*" >&2
  local t0=$SECONDS
  timeout "$step_timeout" "$@"
  local rc=$?
  local line
  line=$(printf '%-14s rc %3d  %4d s  %s' "$name" "$rc" $((SECONDS - t0)) "$*")
  summary+=("$line")
  if [ "$rc" -ne 0 ]; then
    failed+=("$name")
    echo "=== $name FAILED (exit code $rc)" >&2
  fi
  return "$rc"
}

echo "benches/device.sh $(date -u +%FT%TZ) in $root, output in $out"
echo "commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
uname -a
echo "cores: $(nproc); $(grep -m1 'model name' /proc/cpuinfo 2>/dev/null)"
command -v nvidia-smi >/dev/null && nvidia-smi -L
if ! ldconfig -p 2>/dev/null | grep -q libvulkan; then
  echo "note: no libvulkan in ldconfig: wgpu finds no Vulkan adapter (docs/performance.md: bring the loader)"
fi
# The NVIDIA driver's Vulkan ICD where the loader does not find it by itself.
nv_icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$nv_icd" ]; then
  export VK_DRIVER_FILES=$nv_icd
fi

# --- Build ------------------------------------------------------------------------------------
prsm=${PRSM_BIN:-}
if [ -z "$prsm" ]; then
  if step build cargo build --release --offline; then
    prsm=$root/target/release/prsm
  else
    echo "no build: set PRSM_BIN to a prebuilt prsm (benches/device.sh --prepare DIR) or carry ~/.cargo"
    printf '%s\n' "${summary[@]}" >"$out/summary.txt"
    exit 1
  fi
fi
prsm=$(cd "$(dirname "$prsm")" && pwd)/$(basename "$prsm")
echo "prsm: $prsm"

# --- Adapters ---------------------------------------------------------------------------------
step info "$prsm" info --adapters >"$out/info.txt"
cat "$out/info.txt"

# --- Bench ------------------------------------------------------------------------------------
backends=(--backend gpu --backend cpu)
# The help read once: under pipefail, `prsm bench --help | grep -q` fails whenever grep exits
# before prsm has written the rest (SIGPIPE), which left a backend out at random.
bench_help=$("$prsm" bench --help)
for b in cpu-simd cpu-simd-f32; do
  if grep -q -- "- $b:" <<<"$bench_help"; then
    backends+=(--backend "$b")
  fi
done
# Every backend in one run (same-run ratios), at a size the CPU backends finish in seconds.
step bench "$prsm" bench "${backends[@]}" --instances "$instances" --steps "$steps" --json \
  >"$out/bench.json"
# The GPU alone at a size that fills a large GPU (the rows of the run above underfill it).
step bench-gpu "$prsm" bench --backend gpu --instances "$gpu_instances" --steps "$steps" --json \
  >"$out/bench-gpu.json"
# The peaks once more, longer, for the record.
step peak "$prsm" bench --backend gpu --instances 1 --steps 200 --peak-seconds 1 --json \
  >"$out/peak.json"

# The CPU's hardware counters over the f32 lane engine's heterogeneous workload, where the machine
# exposes them (a KVM guest often does not): what its thread loop waits on (docs/performance.md).
events=${DEVICE_PERF_EVENTS:-instructions,cycles,branches,branch-misses}
if command -v perf >/dev/null && perf stat -x, -e "$events" true 2>&1 | grep -q '^[0-9][0-9.]*,'; then
  step counters perf stat -e "$events" -o "$out/counters.txt" -- "$prsm" bench \
    --backend cpu-simd-f32 --workload heterogeneous --instances "$instances" --no-peak
else
  echo "no hardware counters (perf missing, or the events not supported)" | tee "$out/counters.txt"
fi

# The lane engines' width where the CPU has AVX-512: the AVX2 and the AVX-512 registers in turns
# (PRSM_SIMD_ISA caps them; same bits), since the 512-bit lanes were measured on a Zen 5 only.
if grep -qw avx512f /proc/cpuinfo 2>/dev/null; then
  for isa in avx2 avx512 avx2 avx512; do
    step "width-$isa" env PRSM_SIMD_ISA="$isa" "$prsm" bench --backend cpu-simd-f32 \
      --backend cpu-simd --instances "$instances" --steps "$steps" --no-peak
  done > >(tee "$out/width.txt") 2>&1
else
  echo "no AVX-512: the lane engines run AVX2 or narrower" | tee "$out/width.txt"
fi

# --- GPU validation ---------------------------------------------------------------------------
export PRSM_REQUIRE_GPU=1
{
  if [ -n "${PRSM_GPU_TEST_BIN:-}" ]; then
    for t in $PRSM_GPU_TEST_BIN; do
      step "test-$(basename "$t")" "$t"
    done
  elif [ -z "${PRSM_BIN:-}" ]; then
    step gpu-tests cargo test --release --offline --test gpu
  else
    echo "no GPU tests: PRSM_BIN without PRSM_GPU_TEST_BIN (benches/device.sh --prepare builds both)"
    failed+=(gpu-tests)
  fi
} > >(tee "$out/gpu-tests.log") 2>&1

# One harmonic point against the RKF45 reference (sweeps/montecarlo.toml is no check of the GPU:
# with --sample 4 its instance 1333 has delta_max_sr 1.4 % off the reference on gpu and 2.0 % on
# cpu (f64), the fixed step's error, above the 1 % tolerance).
step validate "$prsm" validate sweeps/harmonic.toml --backend gpu --sample "$sample" \
  --json "$out/validate.json"
repro=$(mktemp -d)
step reproduce "$prsm" reproduce fig9 --quick --backend gpu --quiet --out "$repro"
rm -rf "$repro"

# --- Summary ----------------------------------------------------------------------------------
{
  echo "benches/device.sh on $(hostname) $(date -u +%FT%TZ)"
  head -n 12 "$out/info.txt" 2>/dev/null
  printf '%s\n' "${summary[@]}"
  if grep -q '^ *[0-9]' "$out/counters.txt" 2>/dev/null; then
    sed -n 's/^ *\([0-9][0-9,.]* \)/counters: \1/p' "$out/counters.txt"
  else
    echo "counters: none ($(head -n 1 "$out/counters.txt" 2>/dev/null))"
  fi
  # The width runs' rows, in the order they ran (avx2, avx512, avx2, avx512).
  grep '^cpu-simd' "$out/width.txt" 2>/dev/null | sed 's/^/width: /'
  if command -v python3 >/dev/null; then
    python3 - "$out/bench.json" "$out/bench-gpu.json" <<'PY'
import json, sys
for path in sys.argv[1:]:
    try:
        doc = json.load(open(path))
    except Exception as e:
        print(f"{path}: {e}")
        continue
    for r in doc.get("results", []):
        pct = r.get("percent_of_peak")
        pct = "-" if pct is None else f"{pct:.1f} %"
        print(f"{path.split('/')[-1]:<15} {r['backend']:<9} {r['instances']:>6} x {r['steps_per_instance']} steps: "
              f"{r['instance_steps_per_s']:.3e} inst-steps/s, {r['gflops']:.1f} GFLOP/s, {pct} of {r['peak']}")
    p = doc.get("peaks", {})
    for k in ("cpu_f32", "cpu_f64"):
        if p.get(k):
            print(f"peak {k}: {p[k]['gflops']:.1f} GFLOP/s ({p[k]['isa']}, {p[k]['threads']} threads)")
    if p.get("gpu"):
        print(f"peak gpu: {p['gpu']['gflops']:.1f} GFLOP/s")
PY
  fi
  if [ ${#failed[@]} -eq 0 ]; then
    echo "result: pass"
  else
    echo "result: FAIL (${failed[*]})"
  fi
} | tee "$out/summary.txt"

[ ${#failed[@]} -eq 0 ]
