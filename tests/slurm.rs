//! End-to-end tests of `jamflow slurm` with the real task runner on a fake Slurm (a bash
//! `sbatch` that queues jobs and runs them in afterok order; see its module): a tiny study
//! submitted, run by the fake cluster, then found complete by `jamflow run`; a dry run; and
//! the error cases (no sbatch, sbatch failing, a malformed time limit).

mod common;

#[path = "../crates/pipeline/tests/fake_slurm/mod.rs"]
mod fake_slurm;

use std::path::Path;
use std::process::{Command, Output};

use common::{text, tiny_pipeline};

use fake_slurm::FakeSlurm;
use pipeline::slurm::Submission;

const STUDY: &str = r#"name: tiny
description: spheres, N = 20, two seeds, one ladder step
shapes:
  - kind: sphere
sizes: [20]
seeds: [1, 2]
cells: [variable]
figures: [spheres]
"#;

fn setup() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("studies")).unwrap();
    std::fs::write(d.path().join("pipeline.yaml"), tiny_pipeline("tiny Slurm pipeline", "", "5.0e-4", 2)).unwrap();
    std::fs::write(d.path().join("studies/tiny.yaml"), STUDY).unwrap();
    d
}

fn jamflow(dir: &Path, args: &[&str], path_env: Option<&Path>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_jamflow"));
    c.current_dir(dir).args(args);
    if let Some(p) = path_env {
        c.env("PATH", p);
    }
    c.output().expect("jamflow runs")
}

#[test]
fn a_submission_run_by_the_fake_cluster_fills_the_cache_and_run_then_executes_nothing() {
    let d = setup();
    let fake = FakeSlurm::new(&d.path().join("fake"));
    let sbatch = fake.sbatch.to_string_lossy().into_owned();
    // sbatch found on PATH; the binary is copied into the submission directory.
    let path = format!("{}:{}", fake.sbatch.parent().unwrap().display(), std::env::var("PATH").unwrap_or_default());
    let o = jamflow(d.path(), &["slurm", "-o", "sub", "--partition", "debug", "--time-limit", "10:00"], Some(Path::new(&path)));
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("3 job(s) submitted for 12 task(s); 0 needed task(s) already cached"), "{out}");
    let rec = Submission::read(&d.path().join("sub/submission.json")).unwrap();
    assert!(rec.complete && rec.profile == "tiny");
    assert_eq!(rec.job_ids(), vec!["1001", "1002", "1003"]);
    assert!(rec.command.program.starts_with(d.path().join("sub/bin")));
    let calls = fake.calls();
    assert_eq!(calls.len(), 3);
    assert_eq!(calls[2].afterok(), vec!["1001", "1002"]);
    assert!(rec.jobs[2].tasks.iter().all(|t| t.starts_with("aggregate/") || t.starts_with("figure/") || t == "tables" || t == "report"));
    assert!(std::fs::read_to_string(&rec.jobs[0].script).unwrap().contains("#SBATCH --partition=debug"));
    assert!(!sbatch.is_empty());

    let (ok, status) = fake.run(&[]);
    assert!(ok, "{status}\n{}\n{}", fake.ran(), std::fs::read_to_string(&rec.jobs[0].log).unwrap_or_default());
    for j in &rec.jobs {
        let log = std::fs::read_to_string(&j.log).unwrap();
        assert!(log.contains(" 0 failed"), "{log}");
    }
    assert!(d.path().join("reports/figures/fig_spheres.svg").is_file());
    assert!(d.path().join("reports/data/packings.parquet").is_file());

    let again = jamflow(d.path(), &["run", "--quiet"], None);
    assert_eq!(again.status.code(), Some(0), "{}", text(&again));
    assert!(String::from_utf8_lossy(&again.stdout).starts_with("0 ran"), "{}", text(&again));
    // And a new submission has nothing to do.
    let none = jamflow(d.path(), &["slurm", "-o", "sub2", "--sbatch", &sbatch, "--binary", env!("CARGO_BIN_EXE_jamflow")], None);
    assert_eq!(none.status.code(), Some(0), "{}", text(&none));
    assert!(String::from_utf8_lossy(&none.stdout).contains("0 job(s) submitted for 0 task(s); 12 needed task(s) already cached"), "{}", text(&none));
    assert_eq!(fake.calls().len(), 3);
}

#[test]
fn dry_run_needs_no_sbatch_and_bad_input_names_what_was_expected() {
    let d = setup();
    let empty = d.path().join("empty-bin");
    std::fs::create_dir_all(&empty).unwrap();
    let bin = env!("CARGO_BIN_EXE_jamflow");

    let dry = jamflow(d.path(), &["slurm", "--dry-run", "--per-task", "-o", "dry", "--binary", bin], Some(&empty));
    assert_eq!(dry.status.code(), Some(0), "{}", text(&dry));
    let out = String::from_utf8_lossy(&dry.stdout);
    assert!(out.contains("12 job(s) planned (dry run, nothing submitted)"), "{out}");
    assert_eq!(out.matches("\"$sb\" --parsable").count(), 12, "{out}");
    assert!(out.contains("--dependency=afterok:$J0"), "{out}");
    assert!(!d.path().join("cache/entries").read_dir().map(|r| r.count() > 0).unwrap_or(false), "a dry run runs nothing");

    let none = jamflow(d.path(), &["slurm", "-o", "s1", "--binary", bin], Some(&empty));
    assert_eq!(none.status.code(), Some(2), "{}", text(&none));
    assert!(String::from_utf8_lossy(&none.stderr).contains("sbatch not found: no `sbatch` in any directory of PATH"), "{}", text(&none));

    let fake = FakeSlurm::new(&d.path().join("fake"));
    fake.fail_at(2);
    let sb = fake.sbatch.to_string_lossy().into_owned();
    let fail = jamflow(d.path(), &["slurm", "-o", "s2", "--sbatch", &sb, "--binary", bin], None);
    assert_eq!(fail.status.code(), Some(1), "{}", text(&fail));
    let err = String::from_utf8_lossy(&fail.stderr);
    assert!(err.contains("submission stopped after 1 of 3 jobs") && err.contains("Invalid account"), "{err}");
    let rec = Submission::read(&d.path().join("s2/submission.json")).unwrap();
    assert_eq!(rec.job_ids(), vec!["1001"]);

    let bad = jamflow(d.path(), &["slurm", "-o", "s3", "--sbatch", &sb, "--time-limit", "4h", "--binary", bin], None);
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("invalid --time-limit \"4h\": expected a Slurm time"), "{}", text(&bad));
    let unknown = jamflow(d.path(), &["slurm", "--dry-run", "--target", "fig9", "--binary", bin], None);
    assert_eq!(unknown.status.code(), Some(2), "{}", text(&unknown));
}
