//! `prsm info`: derived quantities and natural modes.

use prsm::format::{number, sig};
use prsm::model::{Derived, Params, PARAMS};

/// Significant digits of `info`'s values: enough to compare with the reference values of
/// docs/model.md §2 (given to 5 digits) without reading an exponent of every line.
const INFO_DIGITS: usize = 6;
use prsm::spec::Spec;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Spec file (defaults when omitted).
    spec: Option<PathBuf>,
    /// Print every parameter and derived quantity with its unit.
    #[arg(long)]
    model: bool,
    /// Solve the static equilibrium under the spec's load and print the natural frequencies.
    #[arg(long)]
    modes: bool,
    /// List the GPU adapters wgpu finds (also printed by a plain `prsm info`), numbered as
    /// `--adapter N` takes them, and which one `--backend auto` would take.
    #[arg(long)]
    adapters: bool,
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    let spec = match &a.spec {
        Some(p) => Some(Spec::from_file(p)?),
        None => None,
    };
    let params = spec
        .as_ref()
        .map_or_else(Params::default, |s| s.model.clone());
    let d = Derived::new(&params)?;
    let show_model = a.model || !(a.modes || a.adapters);
    if show_model {
        println!("parameters");
        for p in PARAMS {
            match params.get(p.key) {
                Some(v) => println!("  {:<24} {:>14} {}", p.key, sig(v, INFO_DIGITS), p.unit),
                None => println!("  {:<24} {:>14} {}", p.key, "(derived)", p.unit),
            }
        }
        println!("derived quantities");
        for (name, v, unit) in d.table() {
            println!("  {name:<30} {:>14} {unit}", sig(v, INFO_DIGITS));
        }
        let load = spec.as_ref().map_or(16000.0, |s| s.scenario().load_scale());
        let auto = prsm::scenario::auto_step(&d, load);
        println!(
            "  {:<30} {:>14} s (at {} N)",
            "automatic step dt",
            sig(auto.dt, INFO_DIGITS),
            number(load)
        );
        println!(
            "  {:<30} {:>14} m",
            "design deflection delta*_SR",
            sig(auto.delta_star_sr, INFO_DIGITS)
        );
        println!(
            "  {:<30} {:>14} m",
            "design deflection delta*_RN",
            sig(auto.delta_star_rn, INFO_DIGITS)
        );
    }
    if a.modes {
        let spec = spec.unwrap_or_else(|| Spec::default_for(prsm::scenario::ScenarioKind::Speed));
        let inst = spec.instance(0)?;
        let load = spec.scenario().load_scale();
        let plant = inst.plant::<f64>()?;
        let (y, modes) = prsm::modes::modes(&plant, load)?;
        let l = plant.layout;
        let x_n = prsm::model::nut_displacement(&plant, &y, 0.0);
        println!("static equilibrium under {} N", number(load));
        println!("  {:<24} {:>14} rad", "phi", sig(y[0], INFO_DIGITS));
        println!("  {:<24} {:>14} m", "x_S", sig(y[2], INFO_DIGITS));
        for i in 0..l.rollers {
            println!(
                "  {:<24} {:>14} m   z_RN = {} m",
                format!("z_SR[{i}]"),
                sig(y[l.z_sr(i)], INFO_DIGITS),
                sig(y[l.z_rn(i)], INFO_DIGITS)
            );
        }
        println!("  {:<24} {:>14} m", "x_N", sig(x_n, INFO_DIGITS));
        println!("undamped natural modes");
        for (k, m) in modes.iter().enumerate() {
            println!(
                "  {:>3} {:>14} Hz  {:<14} ({:.0} % of kinetic energy)",
                k + 1,
                sig(m.frequency, INFO_DIGITS),
                m.body.to_string(),
                100.0 * m.share
            );
        }
    }
    if a.adapters || !(a.model || a.modes) {
        print_adapters();
    }
    Ok(0)
}

/// The adapters wgpu finds (honouring WGPU_BACKEND) with their `--adapter` index (by backend,
/// then PCI bus id: see `prsm::gpu::ordered_adapters`), their limits, and auto's choice.
fn print_adapters() {
    let list = prsm::gpu::list_adapters();
    println!(
        "GPU adapters (WGPU_BACKEND={})",
        std::env::var("WGPU_BACKEND").unwrap_or_else(|_| "all".into())
    );
    if list.is_empty() {
        println!("  none found");
    }
    for ad in &list {
        let bus = if ad.pci_bus_id.is_empty() {
            String::new()
        } else {
            format!(", pci {}", ad.pci_bus_id)
        };
        println!(
            "  [{}] {} [{}, {}{bus}] {}",
            ad.index, ad.name, ad.backend, ad.device_type, ad.driver
        );
        println!(
            "    max_storage_buffer_binding_size {} B, max_buffer_size {} B, workgroups/dim {}, invocations/workgroup {}, storage buffers/stage {}",
            ad.max_storage_buffer_binding_size,
            ad.max_buffer_size,
            ad.max_workgroups_per_dimension,
            ad.max_invocations_per_workgroup,
            ad.max_storage_buffers_per_stage
        );
    }
    if list.len() > 1 {
        println!("  --adapter N takes adapter [N]; --adapter all spreads a run over all of them");
    }
    // The rule `prsm run --backend auto` follows (`backend::open`), not a copy of it.
    match prsm::backend::open(prsm::backend::BackendKind::Auto, None) {
        Ok(s) => match s.fallback {
            None => println!("  --backend auto takes: {}", s.engine.describe()),
            Some(f) => println!("  --backend auto takes: {}\n    ({f})", s.engine.describe()),
        },
        Err(e) => println!("  --backend auto takes nothing: {e}"),
    }
}
