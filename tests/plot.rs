//! Plots: the SVG files `prsm plot` and `prsm reproduce` write are well-formed SVG with one
//! legend entry and one drawn curve per series, from the library and from the command line
//! (summary statistics with bands, time series grouped by an axis, instances).

use prsm::plot::{log_ticks, tick, write_svg, Figure, Level, Series, Style};
use std::path::Path;
use std::process::Command;

use crate::common::svg::{legend_entries, numbers, texts, valid_svg};

const BIN: &str = env!("CARGO_BIN_EXE_prsm");

const MARKER_POINTS: [(f64, f64); 2] = [(2.0, 3.0), (3.0, 2.0)];

/// Data curves drawn as solid lines: 2-px polylines with more than two points.
pub fn curves(svg: &str) -> usize {
    svg.split("<polyline")
        .skip(1)
        .filter(|p| {
            p.contains("stroke-width=\"2\"")
                && p.split("points=\"")
                    .nth(1)
                    .and_then(|q| q.split('"').next())
                    .is_some_and(|q| q.split_whitespace().count() > 2)
        })
        .count()
}

#[test]
fn library_figure_has_one_legend_entry_per_series() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.svg");
    let mut fig = Figure::new("three curves, a reference and markers", "x [s]", "y [N]");
    fig.series = (0..3)
        .map(|k| {
            Series::line(
                format!("curve {k}"),
                (0..50)
                    .map(|i| (i as f64 * 0.1, (i * (k + 1)) as f64))
                    .collect(),
            )
        })
        .collect();
    fig.series[0].band = (0..50).map(|i| (i as f64 * 0.1, 0.0, 10.0)).collect();
    fig.series
        .push(Series::line("reference", vec![(0.0, 0.0), (4.9, 49.0)]).styled(Style::Dashed));
    fig.series
        .push(Series::line("markers", MARKER_POINTS.to_vec()).styled(Style::Markers));
    write_svg(&fig, &path).unwrap();
    let svg = valid_svg(&path);
    assert_eq!(legend_entries(&svg), 5);
    assert_eq!(curves(&svg), 3);
    assert_eq!(svg.matches("<polygon").count(), 1, "one shaded band");
    for label in ["curve 0", "curve 2", "reference", "markers", "three curves"] {
        assert!(svg.contains(label), "{label}");
    }
}

#[test]
fn x_range_leaves_out_points_outside_it() {
    let dir = tempfile::tempdir().unwrap();
    let (all, part) = (dir.path().join("all.svg"), dir.path().join("part.svg"));
    let mut fig = Figure::new("t", "t [s]", "v [m/s]");
    fig.series = vec![Series::line(
        "v",
        (0..1000).map(|i| (i as f64, (i % 7) as f64)).collect(),
    )];
    write_svg(&fig, &all).unwrap();
    fig.x_range = Some((0.0, 10.0));
    write_svg(&fig, &part).unwrap();
    let count = |p: &Path| {
        let s = valid_svg(p);
        let line = s
            .split("<polyline")
            .filter(|q| q.contains("stroke-width=\"2\""))
            .map(|q| {
                q.split("points=\"")
                    .nth(1)
                    .unwrap()
                    .split('"')
                    .next()
                    .unwrap()
                    .split_whitespace()
                    .count()
            })
            .max()
            .unwrap();
        line
    };
    assert_eq!(count(&part), 11, "points 0..=10");
    assert!(count(&all) > 11);
}

#[test]
fn tick_labels_are_short() {
    assert_eq!(tick(0.0), "0");
    assert_eq!(tick(1.5), "1.5");
    assert_eq!(tick(688.04), "688");
    assert_eq!(tick(0.05), "0.05");
    // Engineering notation beyond 1e6 (issue 14: exponents in multiples of 3, as in 150 MN/m).
    assert_eq!(tick(1.5e8), "150e6");
    assert_eq!(tick(2000.0), "2000");
    assert_eq!(tick(-2.5e-6), "-2.5e-6");
}

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

/// A run directory by hand: 2 clearances × 3 frequencies × 2 draws, probes of two instances.
fn run_dir(dir: &Path) {
    let mut summary = String::from(
        "clearance,frequency,metric,n,n_excluded,mean,std,min,max,p05,p50,p95,ci95_lo,ci95_hi\n",
    );
    let mut inst = String::from("instance,draw,clearance,frequency,status,dyn_stiffness\n");
    let mut probes = String::from("instance,t,channel,value\n");
    let mut id = 0;
    for (bi, b) in ["1e-5", "2e-5"].iter().enumerate() {
        for (fi, f) in ["1e2", "1e3", "1e4"].iter().enumerate() {
            let k = 1e8 / (1 + bi + fi) as f64;
            for m in ["dyn_stiffness", "x_amp"] {
                summary.push_str(&format!(
                    "{b},{f},{m},2,0,{k:e},1e6,{:e},{:e},{:e},{k:e},{:e},{:e},{:e}\n",
                    0.9 * k,
                    1.1 * k,
                    0.92 * k,
                    1.08 * k,
                    0.95 * k,
                    1.05 * k
                ));
            }
            for d in 0..2 {
                inst.push_str(&format!("{id},{d},{b},{f},ok,{k:e}\n"));
                if id < 2 {
                    for s in 0..20 {
                        probes.push_str(&format!(
                            "{id},{:e},friction_force,{}\n",
                            s as f64 * 1e-3,
                            s * (id + 1)
                        ));
                    }
                }
                id += 1;
            }
        }
    }
    write(dir, "summary.csv", &summary);
    write(dir, "instances.csv", &inst);
    write(dir, "probes.csv", &probes);
}

fn plot(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(BIN)
        .arg("plot")
        .arg(dir)
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn cli_plots_have_the_expected_series() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    run_dir(dir);
    let cases: [(&[&str], usize, usize); 4] = [
        // mean K_d against f, one series per clearance, bands shaded
        (
            &[
                "--x",
                "frequency",
                "--y",
                "dyn_stiffness",
                "--group",
                "clearance",
                "--band",
                "p05,p95",
                "--logx",
            ],
            2,
            2,
        ),
        // without a group: one mean curve
        (&["--x", "frequency", "--y", "x_amp"], 1, 0),
        // time series, labelled by an axis
        (
            &[
                "--x",
                "t",
                "--y",
                "friction_force",
                "--group",
                "draw",
                "--xlim",
                "0,0.01",
            ],
            2,
            0,
        ),
        // a column of instances.csv that has no statistics
        (
            &[
                "--x",
                "frequency",
                "--y",
                "dyn_stiffness",
                "--group",
                "draw",
            ],
            2,
            0,
        ),
    ];
    for (k, (args, series, bands)) in cases.iter().enumerate() {
        let out = dir.join(format!("p{k}.svg"));
        let mut a: Vec<&str> = args.to_vec();
        let o = out.to_str().unwrap().to_string();
        a.extend(["--out", &o]);
        let r = plot(dir, &a);
        assert!(
            r.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        let stdout = String::from_utf8_lossy(&r.stdout);
        assert!(
            stdout.contains(&format!("({series} series)")),
            "{args:?}: {stdout}"
        );
        let svg = valid_svg(&out);
        assert_eq!(legend_entries(&svg), *series, "{args:?}");
        assert_eq!(svg.matches("<polygon").count(), *bands, "{args:?}");
    }
    // the probe labels come from instances.csv
    let svg = valid_svg(&dir.join("p2.svg"));
    assert!(svg.contains("draw = 0") && svg.contains("draw = 1"));
}

#[test]
fn cli_plot_bad_input_exits_2() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    run_dir(dir);
    for args in [
        &["--x", "frequency", "--y", "dyn_stiffness", "--band", "p05"][..],
        &["--x", "t", "--y", "friction_force", "--xlim", "1,0"][..],
        &[
            "--x",
            "frequency",
            "--y",
            "dyn_stiffness",
            "--group",
            "nonesuch",
        ][..],
        &["--x", "t", "--y", "friction_force", "--group", "nonesuch"][..],
    ] {
        let r = plot(dir, args);
        assert_eq!(
            r.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
    }
}

/// A run directory written by hand: frequency × clearance, K(f) with a dip at 1 kHz · (1 + 10⁵ b),
/// and, with `harmonic`, the first-harmonic magnitude and phase; instance 0 diverged.
/// A hand-made run directory (a few columns, no seal): the commands read it with
/// `--unverified`, as a user's own edited file.
fn synthetic_run(harmonic: bool) -> tempfile::TempDir {
    use prsm::output::manifest::{AxisRecord, Manifest};
    let dir = tempfile::tempdir().unwrap();
    let fs: Vec<f64> = (0..12)
        .map(|k| 100.0 * 10f64.powf(k as f64 / 5.5))
        .collect();
    let bs = [1e-5, 2e-5, 3e-5];
    let mut metrics = vec!["dyn_stiffness".to_string()];
    if harmonic {
        metrics.extend(["dyn_stiffness_h1".to_string(), "phase_h1".to_string()]);
    }
    let m = Manifest {
        name: "synthetic".into(),
        axes: vec![
            AxisRecord {
                key: "clearance".into(),
                section: "model".into(),
                kind: "grid".into(),
                values: serde_json::json!(bs),
            },
            AxisRecord {
                key: "frequency".into(),
                section: "harmonic".into(),
                kind: "grid".into(),
                values: serde_json::json!(fs),
            },
        ],
        metrics: metrics.clone(),
        state: "complete".into(),
        ..Default::default()
    };
    m.write(dir.path()).unwrap();
    let mut csv = format!(
        "instance,draw,clearance,frequency,status,{}\n",
        metrics.join(",")
    );
    let mut id = 0;
    for b in bs {
        for f in &fs {
            let f0: f64 = 1000.0 * (1.0 + 1e5 * b);
            let k = 1e8 * (1.0 + (f.ln() - f0.ln()).powi(2));
            let status = if id == 0 { "diverged" } else { "ok" };
            csv += &format!("{id},0,{b:e},{f:e},{status},{k:e}");
            if harmonic {
                csv += &format!(",{k:e},{:e}", -90.0 * f / (f + f0));
            }
            csv += "\n";
            id += 1;
        }
    }
    std::fs::write(dir.path().join("instances.csv"), csv).unwrap();
    dir
}

#[test]
fn map_from_the_command_line_has_a_colour_bar_a_ridge_and_hatching() {
    let d = synthetic_run(false);
    let dir = d.path().to_str().unwrap();
    let o = Command::new(BIN)
        .args([
            "plot",
            "--unverified",
            dir,
            "--map",
            "--x",
            "frequency",
            "--y",
            "clearance",
            "--z",
            "dyn_stiffness",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let svg = valid_svg(&d.path().join("dyn_stiffness_map.svg"));
    assert!(
        svg.contains("dyn_stiffness (N/µm)"),
        "colour bar in the display unit"
    );
    assert!(svg.contains("turning point of dyn_stiffness per row"));
    // The diverged instance's cell is hatched: 6 white diagonals on black ones.
    assert_eq!(
        svg.matches("stroke=\"#FFFFFF\" stroke-width=\"1\"").count(),
        6
    );
    assert!(svg.contains("hatched: sensitive, or failed instances"));
    // An unknown metric names the valid ones (user error).
    let o = Command::new(BIN)
        .args([
            "plot",
            "--unverified",
            dir,
            "--map",
            "--x",
            "frequency",
            "--y",
            "clearance",
            "--z",
            "stiffness",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("dyn_stiffness"));
}

#[test]
fn bode_needs_phase_data_and_draws_one_curve_per_group() {
    let d = synthetic_run(false);
    let o = Command::new(BIN)
        .args([
            "plot",
            "--unverified",
            d.path().to_str().unwrap(),
            "--bode",
            "--group",
            "clearance",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("lacks phase data"));
    let d = synthetic_run(true);
    let o = Command::new(BIN)
        .args([
            "plot",
            "--unverified",
            d.path().to_str().unwrap(),
            "--bode",
            "--group",
            "clearance",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let svg = valid_svg(&d.path().join("bode.svg"));
    // Three clearances: three magnitude and three phase curves, three legend entries.
    assert_eq!(curves(&svg), 6);
    for b in ["0.01 mm", "0.02 mm", "0.03 mm"] {
        assert!(svg.contains(&format!("clearance = {b}")), "{b}");
    }
}

/// Curves of a known quantity are drawn in the unit the tables print it in, labelled with one
/// bracket style: `x_amp (µm)` against `clearance (mm)`, never raw SI (`45e-6`, `[m]`).
#[test]
fn curves_use_the_tables_display_units() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    run_dir(dir);
    let o = plot(
        dir,
        &["--x", "clearance", "--y", "x_amp", "--group", "frequency"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let svg = valid_svg(&dir.join("x_amp_vs_clearance.svg"));
    let t = texts(&svg);
    assert!(t.iter().any(|l| l == "clearance (mm)"), "{t:?}");
    assert!(t.iter().any(|l| l == "x_amp (µm)"), "{t:?}");
    assert!(!svg.contains('['), "square brackets: {t:?}");
    // The clearances 0.01 and 0.02 mm lie on the x axis; the x_amp means (1e8/k m, the data of
    // run_dir) read in µm, so every tick is far above a metre's SI value.
    let n = numbers(&svg);
    assert!(n.iter().any(|v| (*v - 0.01).abs() < 1e-9), "{n:?}");
    assert!(n.iter().all(|v| v.abs() < 1e3 || *v >= 1e13), "{n:?}");
    assert!(n.iter().any(|v| *v >= 1e13), "x_amp in µm: {n:?}");
    // --xlim is read in the axis's unit as labelled: 0.005–0.015 mm keeps one clearance.
    let o = plot(
        dir,
        &[
            "--x",
            "clearance",
            "--y",
            "x_amp",
            "--xlim",
            "0.005,0.015",
            "--out",
            dir.join("part.svg").to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let part = valid_svg(&dir.join("part.svg"));
    let n = numbers(&part);
    assert!(n.iter().all(|v| *v < 0.0151 || *v > 1.0), "{n:?}");
}

/// A log axis spanning less than a decade still gets labelled ticks over the data: the Bode
/// magnitude from 120 to 180 N/µm had none above 100 (`100e6` N/m), where the curves lay.
#[test]
fn log_ticks_cover_a_span_below_a_decade() {
    let t = log_ticks(120.0, 180.0);
    assert!(t.len() >= 3, "{t:?}");
    assert!(t.iter().all(|v| (120.0..=180.0).contains(v)), "{t:?}");
    assert!(t.iter().any(|v| *v >= 160.0), "{t:?}");
    // Over decades, 1-2-5.
    assert_eq!(log_ticks(100.0, 1000.0), vec![100.0, 200.0, 500.0, 1000.0]);
}

#[test]
fn bode_is_drawn_in_display_units_with_ticks_over_its_data() {
    use prsm::plot::bode::{render_bode, Bode};
    let fs: Vec<f64> = (0..8).map(|k| 1000.0 + 500.0 * k as f64).collect();
    let curve = |k0: f64| -> Vec<(f64, f64)> {
        fs.iter()
            .enumerate()
            .map(|(i, f)| (*f, k0 + 5e6 * i as f64))
            .collect()
    };
    // Two curves between 1.2e8 and 1.8e8 N/m: 120–180 N/µm.
    let b = Bode {
        magnitude: vec![
            Series::line("clearance = 0.01 mm", curve(1.2e8)),
            Series::line("clearance = 0.02 mm", curve(1.45e8)),
        ],
        phase: vec![
            Series::line("a", fs.iter().map(|f| (*f, -10.0)).collect()),
            Series::line("b", fs.iter().map(|f| (*f, -20.0)).collect()),
        ],
    };
    let svg = render_bode(&b, "bode", "test").unwrap();
    let t = texts(&svg);
    for l in [
        "frequency (Hz)",
        "|dyn_stiffness_h1| (N/µm)",
        "phase_h1 (°)",
    ] {
        assert!(t.iter().any(|x| x == l), "{l}: {t:?}");
    }
    // Frequency ticks lie in 1000–4500 Hz, phases below 0: a tick in 130–180 is a magnitude.
    let n = numbers(&svg);
    let upper: Vec<f64> = n
        .iter()
        .copied()
        .filter(|v| (130.0..=180.0).contains(v))
        .collect();
    assert!(upper.len() >= 2, "magnitude ticks above 130 N/µm: {n:?}");
    assert!(!n.iter().any(|v| *v >= 1e6), "raw N/m ticks: {n:?}");
}

/// A requirement on the plotted quantity is a labelled horizontal line at its value.
#[test]
fn a_level_is_a_labelled_line_in_the_display_unit() {
    let mut fig = Figure::of("K", "frequency", "dyn_stiffness");
    fig.series = vec![Series::line(
        "mean",
        vec![(100.0, 1.0e8), (200.0, 1.2e8), (300.0, 1.1e8)],
    )];
    fig.levels = vec![Level {
        label: "requirement dyn_stiffness ≥ 80 N/µm".into(),
        y: 8e7,
    }];
    let svg = prsm::plot::render_svg(&fig, "test").unwrap();
    assert!(svg.contains("requirement dyn_stiffness ≥ 80 N/µm"));
    // The line is in range: a tick at or below 80 N/µm.
    let n = numbers(&svg);
    assert!(n.iter().any(|v| *v <= 80.0 && *v > 50.0), "{n:?}");
    // Drawn in red, across the plot.
    assert!(svg.contains("stroke=\"#FF0000\""), "no red line");
}

/// A histogram of a required metric shows the requirement as a labelled line, in range.
#[test]
fn a_histogram_shows_its_requirement_in_the_display_unit() {
    use prsm::plot::hist::render_histogram;
    let values: Vec<f64> = (0..50).map(|i| 1.0e8 + 1e6 * i as f64).collect();
    let level = Level {
        label: "requirement dyn_stiffness ≥ 80 N/µm".into(),
        y: 8e7,
    };
    let svg = render_histogram("dyn_stiffness", &values, &[level], "K", "test").unwrap();
    assert!(svg.contains("requirement dyn_stiffness ≥ 80 N/µm"));
    assert!(texts(&svg).iter().any(|t| t == "dyn_stiffness (N/µm)"));
    // The x axis reaches down to the line at 80 N/µm, below the data (100–149 N/µm).
    let n = numbers(&svg);
    assert!(n.iter().any(|v| (75.0..=90.0).contains(v)), "{n:?}");
}
