//! docs/cluster.md's job files are the tested ones: the Slurm scripts between its `ci:` marks are
//! what `.ci/slurm` submits to a real Slurm cluster (here: they exist, are valid shell and use
//! the options the scale-out relies on), and its Kubernetes manifest is valid YAML with the
//! fields an Indexed Job needs.

use serde_yaml::Value;
use std::path::Path;

fn doc() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cluster.md"))
        .expect("docs/cluster.md")
}

/// The fenced block between `<!-- ci:NAME -->` and `<!-- /ci:NAME -->`, without its fences
/// (what `.ci/slurm`'s `doc_block` extracts).
fn block(doc: &str, name: &str) -> String {
    let open = format!("<!-- ci:{name} -->");
    let close = format!("<!-- /ci:{name} -->");
    let start = doc
        .lines()
        .position(|l| l == open)
        .unwrap_or_else(|| panic!("no `{open}` in docs/cluster.md"));
    let lines: Vec<&str> = doc.lines().skip(start + 1).collect();
    let end = lines
        .iter()
        .position(|l| *l == close)
        .unwrap_or_else(|| panic!("no `{close}` after `{open}`"));
    assert!(
        lines[0].starts_with("```"),
        "`{open}` is not followed by a fence"
    );
    assert_eq!(lines[end - 1], "```", "`{close}` does not follow a fence");
    lines[1..end - 1].join("\n") + "\n"
}

/// `bash -n`: the script parses.
fn parses_as_shell(what: &str, script: &str) {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("s.sh");
    std::fs::write(&f, script).unwrap();
    let o = std::process::Command::new("bash")
        .arg("-n")
        .arg(&f)
        .output()
        .expect("bash runs");
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn every_block_ci_slurm_takes_is_in_the_doc() {
    let ci = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(".ci/slurm"))
        .expect(".ci/slurm");
    let doc = doc();
    let names: Vec<&str> = ci
        .lines()
        .filter_map(|l| l.trim().strip_prefix("doc_block "))
        .filter_map(|rest| rest.split_whitespace().next())
        .collect();
    for want in ["slurm-job", "slurm-submit", "slurm-recover"] {
        assert!(names.contains(&want), ".ci/slurm does not take `{want}`");
    }
    for n in names {
        parses_as_shell(n, &block(&doc, n));
    }
    let ci_run = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(".ci/run"))
        .expect(".ci/run");
    assert!(
        ci_run.lines().any(|l| l.trim() == ".ci/slurm"),
        ".ci/run does not run .ci/slurm"
    );
}

#[test]
fn the_slurm_script_shards_requeues_and_resumes() {
    let doc = doc();
    let job = block(&doc, "slurm-job");
    for want in [
        "#!/bin/bash",
        "#SBATCH --array=",
        "#SBATCH --requeue",
        "--shard auto",
        "--resume",
        "${SLURM_ARRAY_TASK_ID}",
    ] {
        assert!(job.contains(want), "job script lacks `{want}`:\n{job}");
    }
    let submit = block(&doc, "slurm-submit");
    for want in [
        "sbatch --parsable kd-map.sbatch",
        "--dependency=afterok:${jid}",
        "prsm merge runs/kd-map/shard-*",
    ] {
        assert!(submit.contains(want), "submit lacks `{want}`:\n{submit}");
    }
    let recover = block(&doc, "slurm-recover");
    assert!(recover.contains("scontrol requeue"), "{recover}");
    assert!(recover.contains("afterany:${jid}"), "{recover}");
}

/// The ```yaml block of the Kubernetes section, split into its documents.
fn manifests() -> Vec<Value> {
    let doc = doc();
    let start = doc.find("```yaml\n").expect("a ```yaml block") + "```yaml\n".len();
    let len = doc[start..].find("\n```").expect("the block ends");
    serde_yaml::Deserializer::from_str(&doc[start..start + len])
        .map(|d| serde::Deserialize::deserialize(d).expect("valid YAML"))
        .collect()
}

fn at<'a>(v: &'a Value, path: &[&str]) -> &'a Value {
    path.iter().fold(v, |v, k| {
        v.get(*k)
            .unwrap_or_else(|| panic!("no `{}` in the manifest", path.join(".")))
    })
}

/// The container's command and arguments as one line.
fn command_line(job: &Value) -> String {
    let c = &at(job, &["spec", "template", "spec", "containers"])[0];
    let words = |k: &str| -> Vec<String> {
        c.get(k)
            .and_then(Value::as_sequence)
            .map(|s| {
                s.iter()
                    .filter_map(|w| w.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default()
    };
    [words("command"), words("args")].concat().join(" ")
}

#[test]
fn the_kubernetes_manifest_is_an_indexed_job_and_its_merge() {
    let docs = manifests();
    assert_eq!(docs.len(), 2, "the shards' Job and the merge Job");
    for d in &docs {
        assert_eq!(at(d, &["apiVersion"]).as_str(), Some("batch/v1"));
        assert_eq!(at(d, &["kind"]).as_str(), Some("Job"));
    }
    let job = &docs[0];
    assert_eq!(
        at(job, &["spec", "completionMode"]).as_str(),
        Some("Indexed")
    );
    let completions = at(job, &["spec", "completions"])
        .as_u64()
        .expect("completions is a number");
    let parallelism = at(job, &["spec", "parallelism"])
        .as_u64()
        .expect("parallelism is a number");
    assert!(parallelism >= 1 && parallelism <= completions);
    // backoffLimitPerIndex needs pods that are not restarted in place.
    assert_eq!(
        at(job, &["spec", "template", "spec", "restartPolicy"]).as_str(),
        Some("Never")
    );
    let cmd = command_line(job);
    assert!(
        cmd.starts_with("/bin/sh -c "),
        "the variable needs a shell: {cmd}"
    );
    for want in [
        "prsm run".to_string(),
        "--shard auto".to_string(),
        format!("--shard-count {completions}"),
        // Read by the shell from the environment Kubernetes sets in every pod of the Job.
        "${JOB_COMPLETION_INDEX}".to_string(),
        "--resume".to_string(),
    ] {
        assert!(
            cmd.contains(&want),
            "the shard command lacks `{want}`: {cmd}"
        );
    }
    let merge = command_line(&docs[1]);
    assert!(merge.contains("prsm merge /data/kd-map/shard-*"), "{merge}");
}
