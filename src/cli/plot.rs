//! `prsm plot`: SVG plots from a run directory.

use super::UsageError;
use prsm::output::lock::Access;
use prsm::plot::bode::{bode_from_dir, render_bode};
use prsm::plot::map::{map_from_dir, render_map};
use prsm::plot::{factor, pooled_axes, series_from_dir, write_svg, write_text, Figure, Legend};
use prsm::spec::check_plain_name;
use std::path::{Path, PathBuf};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Run directory (as written by `prsm run`).
    dir: PathBuf,
    /// X column (`t` plots probe time series from probes.csv; with --map, the map's x axis).
    #[arg(long, required_unless_present = "bode")]
    x: Option<String>,
    /// Y metric (summary.csv, error_ratio.csv or instances.csv) or probe channel (with --x t);
    /// with --map, the map's y axis.
    #[arg(long, required_unless_present_any = ["bode", "bifurcation"])]
    y: Option<String>,
    /// Heatmap of the metric --z over the axes --x and --y (DIR/Z_map.svg): colour bar, the
    /// turning-point ridge per row, sensitive or failed cells hatched.
    #[arg(long, requires = "z", conflicts_with_all = ["bode", "band"])]
    map: bool,
    /// Metric coloured by --map.
    #[arg(long)]
    z: Option<String>,
    /// Bode plot of the first-harmonic dynamic stiffness (dyn_stiffness_h1, phase_h1) over
    /// frequency, one curve per --group value (DIR/bode.svg).
    #[arg(long, conflicts_with_all = ["band", "x", "y"])]
    bode: bool,
    /// Bifurcation diagram: each harmonic instance's once-per-period samples of x_N over its
    /// measuring window (the spec's `[output] poincare`) against --x, one colour per --group
    /// value (DIR/bifurcation.svg).
    #[arg(long, requires = "x", conflicts_with_all = ["band", "y", "map", "bode"])]
    bifurcation: bool,
    #[command(flatten)]
    verify: super::options::VerifyOpt,
    /// Column whose values split the data into series (an axis; with --x t, an axis of
    /// instances.csv that labels each instance's time series).
    #[arg(long)]
    group: Option<String>,
    /// Shaded band from two statistics of the summary, e.g. `p05,p95`.
    #[arg(long)]
    band: Option<String>,
    /// Logarithmic x axis.
    #[arg(long)]
    logx: bool,
    /// Draw only x in LO,HI, in the x axis's unit as labelled (e.g. `0,0.01` for the first
    /// 10 ms of a time series, `t (s)`; `0.01,0.02` for a clearance in mm).
    #[arg(long, value_name = "LO,HI")]
    xlim: Option<String>,
    /// Title (default: "Y against X").
    #[arg(long)]
    title: Option<String>,
    /// Output file (default DIR/Y_vs_X.svg).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn pair(flag: &str, s: &str, what: &str) -> anyhow::Result<(String, String)> {
    s.split_once(',')
        .map(|(a, b)| (a.trim().to_string(), b.trim().to_string()))
        .ok_or_else(|| UsageError(format!("{flag} {s}: expected {what}")).into())
}

pub fn run(a: Args) -> anyhow::Result<i32> {
    if let Some(o) = &a.out {
        prsm::output::guard::check_output("--out", o)?;
    }
    // A plot into the run directory (the default) writes there; one elsewhere only reads it.
    let inside = a.out.as_deref().is_none_or(|o| {
        let parent = o.parent().filter(|p| !p.as_os_str().is_empty());
        parent.map_or(Path::new("."), |p| p).canonicalize().ok() == a.dir.canonicalize().ok()
    });
    let access = if inside { Access::Write } else { Access::Read };
    let _lock = super::lock::existing(&a.dir, access)?;
    // A directory of prsm's own is checked before its rows are drawn; plain CSV files are not.
    if a.dir.join("manifest.json").exists() {
        a.verify
            .check(&a.dir, &prsm::output::Manifest::read(&a.dir)?)?;
    }
    if a.map || a.bode {
        return run_special(
            &a.dir,
            a.map,
            a.x.as_deref(),
            a.y.as_deref(),
            a.z.as_deref(),
            a.group.as_deref(),
            a.title.as_deref(),
            a.out.as_deref(),
        );
    }
    if a.z.is_some() {
        return Err(UsageError("--z applies with --map".into()).into());
    }
    if a.bifurcation {
        let x = a.x.clone().unwrap_or_default();
        let out = a
            .out
            .clone()
            .unwrap_or_else(|| a.dir.join("bifurcation.svg"));
        let series = prsm::plot::bifurcation::bifurcation_from_dir(&a.dir, &x, a.group.as_deref())?;
        let title = a.title.clone().unwrap_or_else(|| {
            format!("Bifurcation diagram: x_N once per load period against {x}")
        });
        let mut fig = Figure::of(title, &x, "nut_displacement");
        fig.logx = a.logx;
        fig.series = series;
        write_svg(&fig, &out)?;
        println!("wrote {} ({} series)", out.display(), fig.series.len());
        return Ok(0);
    }
    let (x, y) = (
        a.x.clone().unwrap_or_default(),
        a.y.clone().unwrap_or_default(),
    );
    let out = match &a.out {
        Some(o) => o.clone(),
        None => {
            // The default file is named after the columns: they must not lead out of DIR.
            let hint = " (it names the default file DIR/Y_vs_X.svg; give --out to name another)";
            check_plain_name("--x", &x, hint)?;
            check_plain_name("--y", &y, hint)?;
            a.dir.join(format!("{}_vs_{}.svg", y, x))
        }
    };
    let title = a
        .title
        .clone()
        .unwrap_or_else(|| format!("{} against {}", y, x));
    let band = a
        .band
        .as_deref()
        .map(|b| pair("--band", b, "two statistics, e.g. p05,p95"))
        .transpose()?;
    let x_range = match a.xlim.as_deref() {
        Some(s) => {
            let (lo, hi) = pair("--xlim", s, "two numbers LO,HI")?;
            match (lo.parse::<f64>(), hi.parse::<f64>()) {
                (Ok(l), Ok(h)) if l.is_finite() && h.is_finite() && h > l => Some((l, h)),
                _ => {
                    return Err(UsageError(format!(
                        "--xlim {s}: expected two finite numbers LO,HI with LO < HI"
                    ))
                    .into())
                }
            }
        }
        None => None,
    };
    if x != "t" && !a.dir.join("summary.csv").exists() && !a.dir.join("instances.csv").exists() {
        return Err(UsageError(format!(
            "{}: no summary.csv or instances.csv: not a run directory",
            a.dir.display()
        ))
        .into());
    }
    let series = series_from_dir(
        &a.dir,
        &x,
        &y,
        a.group.as_deref(),
        band.as_ref().map(|(l, h)| (l.as_str(), h.as_str())),
    )?;
    // A sweep axis off the plot with several values is averaged into every point: say so.
    if let Ok(m) = prsm::output::manifest::Manifest::read(&a.dir) {
        for p in pooled_axes(&a.dir, &m.axis_names(), &x, &y, a.group.as_deref())? {
            let values: Vec<String> = p
                .values
                .iter()
                .map(|v| {
                    v.parse()
                        .map_or(v.clone(), |x| prsm::format::quantity(&p.axis, x))
                })
                .collect();
            eprintln!(
                "note: each point pools {} = {} (an axis not on the plot); --group {} draws one curve per value",
                p.axis,
                values.join(", "),
                p.axis
            );
        }
    }
    let mut fig = Figure::of(title, &x, &y);
    fig.logx = a.logx;
    // --xlim is read in the axis's unit as labelled; the series are in SI.
    fig.x_range = x_range.map(|(l, h)| (l / factor(&x), h / factor(&x)));
    fig.legend = if x == "t" {
        Legend::LowerRight
    } else {
        Legend::UpperRight
    };
    fig.series = series;
    write_svg(&fig, &out)?;
    println!("wrote {} ({} series)", out.display(), fig.series.len());
    Ok(0)
}

/// `--map` and `--bode`: the two plots that are not curves of one column against another.
#[allow(clippy::too_many_arguments)]
fn run_special(
    dir: &Path,
    map: bool,
    x: Option<&str>,
    y: Option<&str>,
    z: Option<&str>,
    group: Option<&str>,
    title: Option<&str>,
    out: Option<&Path>,
) -> anyhow::Result<i32> {
    let m = prsm::output::manifest::Manifest::read(dir)?;
    let axes = m.axis_names();
    if map {
        let (Some(x), Some(y), Some(z)) = (x, y, z) else {
            return Err(UsageError("--map needs --x AXIS --y AXIS --z METRIC".into()).into());
        };
        if group.is_some() {
            return Err(UsageError(
                "--group does not apply with --map (the map's rows are --y)".into(),
            )
            .into());
        }
        let data = map_from_dir(dir, &axes, &m.metrics, x, y, z)?;
        for p in pooled_axes(dir, &axes, x, z, Some(y))? {
            eprintln!(
                "note: each cell pools {} ({} values, an axis not on the map)",
                p.axis,
                p.values.len()
            );
        }
        let out = match out {
            Some(o) => o.to_path_buf(),
            None => {
                check_plain_name(
                    "--z",
                    z,
                    " (it names the default file DIR/Z_map.svg; give --out to name another)",
                )?;
                dir.join(format!("{z}_map.svg"))
            }
        };
        let title = title.map_or_else(|| format!("{z} over {x} and {y}"), str::to_string);
        let svg = render_map(&data, &title, &out.display().to_string())?;
        write_text(&out, &svg)?;
        let ridge = data.ridge();
        println!(
            "wrote {} ({} × {} cells, ridge through {} of {} rows)",
            out.display(),
            data.xs.len(),
            data.ys.len(),
            ridge.len(),
            data.ys.len()
        );
    } else {
        if let Some(g) = group {
            if !axes.iter().any(|a| a == g) {
                return Err(prsm::suggest::unknown_name(
                    "--group",
                    "axis",
                    g,
                    axes.iter().map(String::as_str),
                )
                .into());
            }
        }
        let b = bode_from_dir(dir, &m.metrics, group)?;
        let out = out.map_or_else(|| dir.join("bode.svg"), Path::to_path_buf);
        let title = title.map_or_else(
            || "complex dynamic stiffness (first harmonic)".to_string(),
            str::to_string,
        );
        let svg = render_bode(&b, &title, &out.display().to_string())?;
        write_text(&out, &svg)?;
        println!("wrote {} ({} curves)", out.display(), b.magnitude.len());
    }
    Ok(0)
}
