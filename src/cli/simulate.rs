//! `prsm simulate`: one instance on the CPU RK4 or the reference path.

use super::backend::{BackendKind, OneInstanceArg};
use anyhow::Context;
use prsm::observe::ProbeSeries;
use prsm::simulate::Outcome;
use prsm::spec::Spec;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Spec file (TOML).
    spec: PathBuf,
    /// Integrator (the CPU paths, which run one instance with its probe series).
    #[arg(long, value_enum, default_value = "reference")]
    backend: OneInstanceArg,
    /// Machining-error draw index (docs/model.md §10): an instance's `draw` column, which with
    /// its values reproduces it.
    #[arg(long, default_value_t = 0)]
    draw: u64,
    /// Write the probe series (long format: t, channel, value) to this CSV.
    #[arg(long)]
    probes: Option<PathBuf>,
    /// Write the per-thread effective clearances used to this CSV.
    #[arg(long)]
    errors: Option<PathBuf>,
    /// Print the metrics as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    for (option, path) in [("--probes", &a.probes), ("--errors", &a.errors)] {
        if let Some(p) = path {
            prsm::output::guard::check_output(option, p)?;
        }
    }
    let spec = Spec::from_file(&a.spec)?;
    if spec.sweep.is_some() {
        eprintln!("note: [sweep] is ignored by `simulate`, which runs the base instance");
    }
    let inst = spec.instance(a.draw)?;
    if let Some(path) = &a.errors {
        prsm::output::atomic::write(path, inst.clearances.to_csv())?;
    }
    let started = std::time::Instant::now();
    let backend = a.backend.0;
    let out: Outcome = prsm::backend::simulate(backend, &inst)?;
    let wall = started.elapsed().as_secs_f64();
    if let Some(path) = &a.probes {
        write_probes(path, &out.probes).with_context(|| format!("writing {}", path.display()))?;
    }
    let m = &out.metrics;
    if a.json {
        let mut obj = serde_json::Map::new();
        obj.insert("name".into(), spec.name.clone().into());
        obj.insert("scenario".into(), inst.scenario.name().into());
        obj.insert("backend".into(), backend.name().into());
        obj.extend(prsm::output::record::metrics(m));
        obj.insert("wall_s".into(), wall.into());
        println!("{}", serde_json::to_string_pretty(&obj)?);
    } else {
        println!(
            "{} ({}, {:?} backend, draw {})",
            spec.name,
            inst.scenario.name(),
            backend,
            a.draw
        );
        println!("  {:<20} {}", "status", m.status.name());
        let duration = match &inst.scenario {
            prsm::scenario::Scenario::Speed(c) => Some(c.duration),
            prsm::scenario::Scenario::Harmonic(_) => None,
        };
        let window = m.steady.as_ref();
        if let Some(st) = window {
            println!("  {:<20} {}", "response", st.response.name());
            println!(
                "  {:<20} {} periods settled, {} measured",
                "window", st.settled, st.measured
            );
        }
        for (k, v) in m.values() {
            let err = window.and_then(|st| st.errors.iter().find(|e| e.0 == k));
            match err {
                Some(&(_, e)) => println!(
                    "  {k:<20} {}  (window error {})",
                    prsm::format::metric(k, v, duration),
                    prsm::format::window_error(k, e, window.map_or(0.0, |st| st.tol))
                ),
                None => println!("  {k:<20} {}", prsm::format::metric(k, v, duration)),
            }
        }
        println!("  {:<20} {}", "evaluations", m.evaluations);
        if backend == BackendKind::Reference {
            println!("  {:<20} {}", "rejected", m.rejected);
        }
        println!("  {:<20} {} s", "wall time", prsm::format::sig(wall, 3));
    }
    Ok(0)
}

fn write_probes(path: &Path, p: &ProbeSeries) -> anyhow::Result<()> {
    prsm::output::atomic::write_csv(path, |w| {
        w.write_record(["t", "channel", "value"])?;
        for (k, t) in p.times.iter().enumerate() {
            for (c, vals) in p.channels.iter().zip(&p.values) {
                w.write_record([
                    format!("{t:e}"),
                    c.name().to_string(),
                    format!("{:e}", vals[k]),
                ])?;
            }
        }
        Ok(())
    })?;
    Ok(())
}
