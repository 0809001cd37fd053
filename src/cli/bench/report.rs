//! What `prsm bench` prints: the text table, or `--json`, with the ratios between backends and
//! between workloads.

use super::peaks::Peaks;
use super::workloads::Workload;
use super::Row;

/// Per backend, instance-steps/s of every other workload over the first's (`heterogeneous/
/// uniform`: what a real sweep keeps of the ideal batch's throughput).
fn workload_ratios(rows: &[Row]) -> serde_json::Map<String, serde_json::Value> {
    let mut out = serde_json::Map::new();
    let Some(first) = rows.first().map(|r| r.workload) else {
        return out;
    };
    for base in rows.iter().filter(|r| r.workload == first) {
        let mut per = serde_json::Map::new();
        for r in rows
            .iter()
            .filter(|r| r.workload != first && r.backend == base.backend)
        {
            per.insert(
                format!("{}/{}", r.workload, first),
                (r.instance_steps_per_s / base.instance_steps_per_s).into(),
            );
        }
        if !per.is_empty() {
            out.insert(base.backend.clone(), per.into());
        }
    }
    out
}

/// Ratios of instance-steps/s between the backends of one workload, `x/y` keys.
fn ratios(rows: &[&Row]) -> serde_json::Map<String, serde_json::Value> {
    let mut out = serde_json::Map::new();
    for x in rows {
        for y in rows {
            if x.backend != y.backend {
                out.insert(
                    format!("{}/{}", x.backend, y.backend),
                    (x.instance_steps_per_s / y.instance_steps_per_s).into(),
                );
            }
        }
    }
    out
}

pub(super) fn print_json(
    workloads: &[Workload],
    workload_json: serde_json::Value,
    rows: &[Row],
    peaks: &Peaks,
) -> anyhow::Result<()> {
    let rows_json: Vec<_> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "workload": r.workload,
                "backend": r.backend, "hardware": r.hardware, "instances": r.m.instances,
                "steps_per_instance": r.m.steps_per_instance, "wall_s": r.m.wall_s,
                "instance_steps": r.m.instance_steps,
                "instance_steps_per_s": r.instance_steps_per_s,
                "flank_evaluations_per_s": r.flank_evaluations_per_s,
                "nominal_gflops": r.gflops, "ok": r.m.ok,
                "spare_runs": r.m.spares.map(|s| s.started),
                "spare_runs_used": r.m.spares.map(|s| s.used),
                "gflops": r.gflops,
                "peak": r.peak.name(),
                "peak_gflops": r.peak_gflops,
                "percent_of_peak": r.percent_of_peak(),
                "software_adapter": r.on_cpu.as_ref().map(|(name, _)| name),
                "cpu_f32_peak_gflops": r.on_cpu.as_ref().and_then(|(_, p)| *p),
                "percent_of_cpu_f32_peak": r.percent_of_cpu_peak(),
                "sqrt_bound_instance_steps_per_s": r.sqrt_bound,
                "percent_of_sqrt_bound": r.percent_of_sqrt_bound(),
            })
        })
        .collect();
    let of = |name: &str| {
        rows.iter()
            .filter(|r| r.workload == name)
            .collect::<Vec<_>>()
    };
    let mut by_workload = serde_json::Map::new();
    for w in workloads {
        by_workload.insert(w.name.into(), ratios(&of(w.name)).into());
    }
    let doc = serde_json::json!({
        "workload": workload_json,
        "workloads": workloads.iter().map(|w| serde_json::json!({
            "name": w.name, "description": w.description, "rollers": w.rollers,
            "threads": w.threads, "flops_per_step": w.flops_per_step,
        })).collect::<Vec<_>>(),
        "peaks": peaks.json(),
        "results": rows_json,
        "ratios": ratios(&of(workloads[0].name)),
        "ratios_by_workload": by_workload,
        "workload_ratios": workload_ratios(rows),
    });
    println!("{}", serde_json::to_string_pretty(&doc)?);
    Ok(())
}

pub(super) fn print_text(workloads: &[Workload], rows: &[Row], peaks: &Peaks) {
    print_workloads(workloads, rows, peaks);
    for (backend, per) in workload_ratios(rows) {
        for (k, v) in per.as_object().into_iter().flatten() {
            println!("{backend}: {k} {:.3}", v.as_f64().unwrap_or(f64::NAN));
        }
    }
}

fn print_workloads(workloads: &[Workload], rows: &[Row], peaks: &Peaks) {
    let mut parts = Vec::new();
    if let (Some(f32p), Some(f64p)) = (&peaks.cpu_f32, &peaks.cpu_f64) {
        parts.push(format!(
            "cpu f32 {:.1}, f64 {:.1} GFLOP/s ({}, {} threads)",
            f32p.gflops, f64p.gflops, f64p.isa, f64p.threads
        ));
    }
    if let Some(g) = &peaks.gpu {
        for p in &g.adapters {
            parts.push(format!("gpu f32 {:.1} GFLOP/s ({})", p.gflops, p.adapter));
        }
    }
    if parts.is_empty() {
        println!("peak: not measured (--no-peak)");
    } else {
        println!("peak (FMA kernels, an FMA = 2 flop): {}", parts.join("; "));
    }
    if let (Some(s32), Some(s64)) = (&peaks.sqrt_f32, &peaks.sqrt_f64) {
        println!(
            "square roots: f32 {:.2}e9/s ({} lanes), f64 {:.2}e9/s ({} lanes) ({}, {} threads)",
            s32.gsqrt_per_s, s32.lanes, s64.gsqrt_per_s, s64.lanes, s64.isa, s64.threads
        );
    }
    for w in workloads {
        println!("prsm bench {}: {}", w.name, w.description);
        println!(
            "{} flop per instance-step (docs/performance.md)",
            w.flops_per_step
        );
        println!(
            "{:<10} {:>9} {:>9} {:>15} {:>16} {:>9} {:>7} {:>6}  hardware",
            "backend",
            "instances",
            "wall s",
            "inst-steps/s",
            "flank evals/s",
            "GFLOP/s",
            "% peak",
            "ok"
        );
        let of: Vec<&Row> = rows.iter().filter(|r| r.workload == w.name).collect();
        for r in &of {
            let pct = r
                .percent_of_peak()
                .map_or("-".to_string(), |p| format!("{p:.1}"));
            println!(
                "{:<10} {:>9} {:>9.3} {:>15} {:>16} {:>9.2} {:>7} {:>6}  {} [peak {}]",
                r.backend,
                r.m.instances,
                r.m.wall_s,
                prsm::format::number(r.instance_steps_per_s),
                prsm::format::number(r.flank_evaluations_per_s),
                r.gflops,
                pct,
                r.m.ok,
                r.hardware,
                r.peak.name()
            );
            if let (Some((name, _)), Some(cpu), Some(own)) =
                (&r.on_cpu, r.percent_of_cpu_peak(), r.percent_of_peak())
            {
                println!(
                    "  {} on a software adapter ({name}): {own:.1} % of the adapter's ceiling, {cpu:.1} % of the CPU's f32 peak",
                    r.backend
                );
            }
            if let Some(s) = r.m.spares.filter(|s| s.started > 0) {
                println!(
                    "  {}: {} spare runs on idle lanes, {} used by their ladders",
                    r.backend, s.started, s.used
                );
            }
            if let (Some(bound), Some(pct)) = (r.sqrt_bound, r.percent_of_sqrt_bound()) {
                println!(
                    "  {}: {pct:.1} % of the square-root bound, {} instance-steps/s ({} flank square roots per instance-step)",
                    r.backend,
                    prsm::format::number(bound),
                    w.flank_evaluations_per_step()
                );
            }
        }
        for (i, x) in of.iter().enumerate() {
            for y in &of[i + 1..] {
                println!(
                    "ratio {}/{}: {:.3}",
                    x.backend,
                    y.backend,
                    x.instance_steps_per_s / y.instance_steps_per_s
                );
            }
        }
    }
}
