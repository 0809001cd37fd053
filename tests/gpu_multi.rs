//! Several adapters in one run (`--adapter all`, [`MultiGpuEngine`]): each instance's outcome is
//! bit for bit the one a single-adapter run on the adapter it was given produces; adapters are
//! numbered stably and `--adapter` takes the number.
//!
//! Here the two software adapters run side by side in one process: lavapipe (Vulkan) and
//! llvmpipe (GL); with `WGPU_BACKEND` set to one of them, the same adapter opened twice stands
//! in for two cards. Without an adapter these tests print why and return, unless
//! `PRSM_REQUIRE_GPU=1`, when they fail.

use crate::common::sweep::{ok, prsm, read, setup, text, SPEC};
use prsm::batch::Engine;
use prsm::gpu::{adapter_of, GpuConfig, GpuContext, GpuEngine, MultiGpuEngine};
use prsm::model::{Clearances, Params};
use prsm::scenario::{HarmonicCase, Scenario, StepChoice};
use prsm::simulate::{Instance, Outcome};
use std::sync::Arc;

/// Every adapter, or `None` (skip) when there is none and a GPU is not required.
fn all_contexts() -> Option<Vec<Arc<GpuContext>>> {
    match GpuContext::all() {
        Ok(v) => Some(v.into_iter().map(Arc::new).collect()),
        Err(e) => {
            if std::env::var("PRSM_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("PRSM_REQUIRE_GPU=1 but no GPU adapter: {e}");
            }
            eprintln!("skipping GPU test: {e}");
            None
        }
    }
}

/// Short harmonic instances that differ in frequency and machining-error draw, so that the
/// hash spreads them over the adapters.
fn batch(n: u64) -> Vec<Instance> {
    let params = Params {
        error_sd: 0.44e-6,
        ..Params::default()
    };
    (0..n)
        .map(|k| {
            let c = Clearances::drawn(&params, 7, k);
            let h = HarmonicCase {
                frequency: 200.0 + 50.0 * k as f64,
                settle_cycles: Some(2),
                measure_cycles: 1,
                ..Default::default()
            };
            Instance::new(
                params.clone(),
                c,
                Scenario::Harmonic(h),
                StepChoice::AUTO,
                1e-8,
            )
            .expect("valid instance")
        })
        .collect()
}

fn run(e: &dyn Engine, batch: &[Instance]) -> Vec<Outcome> {
    e.run_batch(batch, &|_| {}).expect("batch runs")
}

/// Outcomes compared through their serialised form: every metric and probe sample, bit for bit
/// (NaN included, which `==` on f64 would not call equal).
fn same(what: &str, got: &[Outcome], want: &[Outcome]) {
    assert_eq!(got.len(), want.len(), "{what}: count");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(
            serde_json::to_string(g).unwrap(),
            serde_json::to_string(w).unwrap(),
            "{what}: outcome {i}"
        );
    }
}

#[test]
fn every_adapter_gives_each_instance_what_it_alone_gives() {
    let Some(ctxs) = all_contexts() else { return };
    for c in &ctxs {
        eprintln!("adapter: {}", c.describe());
    }
    let n = ctxs.len();
    let insts = batch(12);
    let multi = MultiGpuEngine::new(ctxs.clone(), GpuConfig::default());
    let got = run(&multi, &insts);
    let mut used = 0;
    for (k, ctx) in ctxs.iter().enumerate() {
        let idx: Vec<usize> = (0..insts.len())
            .filter(|&i| adapter_of(&insts[i], n) == k)
            .collect();
        used += usize::from(!idx.is_empty());
        let part: Vec<Instance> = idx.iter().map(|&i| insts[i].clone()).collect();
        let alone = run(
            &GpuEngine::with_context(ctx.clone(), GpuConfig::default()),
            &part,
        );
        let mine: Vec<Outcome> = idx.iter().map(|&i| got[i].clone()).collect();
        same(&format!("adapter [{k}] {}", ctx.describe()), &mine, &alone);
    }
    assert_eq!(used, n.min(insts.len()), "every adapter got instances");
}

#[test]
fn the_same_adapter_opened_twice_matches_one_engine() {
    let Some(ctxs) = all_contexts() else { return };
    let twice: Vec<Arc<GpuContext>> = (0..2)
        .map(|_| Arc::new(GpuContext::new(Some("0")).expect("adapter 0 opens again")))
        .collect();
    let insts = batch(8);
    assert!(
        (0..insts.len()).any(|i| adapter_of(&insts[i], 2) == 0)
            && (0..insts.len()).any(|i| adapter_of(&insts[i], 2) == 1),
        "the batch is split"
    );
    let multi = MultiGpuEngine::new(twice, GpuConfig::default());
    let one = GpuEngine::with_context(ctxs[0].clone(), GpuConfig::default());
    same("adapter 0 twice", &run(&multi, &insts), &run(&one, &insts));
}

#[test]
fn assignment_depends_on_the_instance_alone() {
    let insts = batch(6);
    let mut shuffled = insts.clone();
    shuffled.reverse();
    for inst in &insts {
        let k = adapter_of(inst, 3);
        assert!(k < 3);
        let twin = shuffled
            .iter()
            .find(|s| serde_json::to_string(s).unwrap() == serde_json::to_string(inst).unwrap())
            .unwrap();
        assert_eq!(adapter_of(twin, 3), k);
        assert_eq!(adapter_of(inst, 1), 0);
    }
}

#[test]
fn run_with_adapter_all_matches_each_index_when_the_kinds_agree() {
    let Some(ctxs) = all_contexts() else { return };
    let (dir, _) = setup(SPEC);
    let csv = |a: &str| {
        let out = format!("out-{a}");
        let o = prsm(
            dir.path(),
            &[
                "run",
                "spec.toml",
                "--backend",
                "gpu",
                "--adapter",
                a,
                "--quiet",
                "--out",
                &out,
            ],
        );
        ok(&o);
        read(dir.path().join(&out).join("instances.csv"))
    };
    let all = csv("all");
    let each: Vec<Vec<u8>> = (0..ctxs.len()).map(|k| csv(&k.to_string())).collect();
    // Where every adapter gives the same bits on its own (lavapipe and llvmpipe do here), the
    // spread run must too; different kinds side by side are covered per instance above.
    if each.iter().all(|c| *c == each[0]) {
        assert!(all == each[0], "--adapter all differs from --adapter 0");
    } else {
        eprintln!("adapters differ from each other; compared per instance only");
    }
}

#[test]
fn adapter_index_out_of_range_names_the_range() {
    let Some(ctxs) = all_contexts() else { return };
    let (dir, _) = setup(SPEC);
    let o = prsm(
        dir.path(),
        &[
            "run",
            "spec.toml",
            "--backend",
            "gpu",
            "--adapter",
            "99",
            "--quiet",
            "--out",
            "x",
        ],
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--adapter"), "{err}");
    assert!(err.contains(&format!("0..={}", ctxs.len() - 1)), "{err}");
    assert!(err.contains("99"), "{err}");
}

#[test]
fn info_numbers_the_adapters() {
    let Some(ctxs) = all_contexts() else { return };
    let (dir, _) = setup(SPEC);
    let o = prsm(dir.path(), &["info", "--adapters"]);
    ok(&o);
    let out = text(&o.stdout);
    for (k, c) in ctxs.iter().enumerate() {
        let line = format!("[{k}] {}", c.info.name);
        assert!(out.contains(&line), "no `{line}` in\n{out}");
    }
}
