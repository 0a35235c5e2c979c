//! End-to-end tests of `jamflow slurm` with the real task runner on a fake Slurm (a bash
//! `sbatch` that queues jobs and runs them in afterok order; see its module): a tiny study
//! submitted, run by the fake cluster, then found complete by `jamflow run`; a dry run; and
//! the error cases (no sbatch, sbatch failing, a malformed time limit).
//!
//! Then on a real Slurm (`real_slurm`: the one-node cluster of scripts/slurm-local.sh when
//! `JAMFLOW_SLURM=local`, as in CI; skipped when unset): the same cache keys and tables as the
//! local executor, a failed task whose dependents never run and whose failure
//! `jamflow slurm --status` reports with its log, and an interrupted submission completed by
//! submitting again.

mod common;

#[path = "../crates/pipeline/tests/fake_slurm/mod.rs"]
mod fake_slurm;
#[path = "../crates/pipeline/tests/real_slurm/mod.rs"]
mod real_slurm;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

use common::{text, tiny_pipeline};

use fake_slurm::FakeSlurm;
use pipeline::slurm::Submission;
use real_slurm::RealSlurm;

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
    std::fs::write(
        d.path().join("pipeline.yaml"),
        tiny_pipeline("tiny Slurm pipeline", "", "5.0e-4", 2),
    )
    .unwrap();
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
    let path = format!(
        "{}:{}",
        fake.sbatch.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let o = jamflow(
        d.path(),
        &["slurm", "-o", "sub", "--partition", "debug", "--time-limit", "10:00"],
        Some(Path::new(&path)),
    );
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("3 job(s) submitted for 12 task(s); 0 needed task(s) already cached"),
        "{out}"
    );
    let rec = Submission::read(&d.path().join("sub/submission.json")).unwrap();
    assert!(rec.complete && rec.profile == "tiny");
    assert_eq!(rec.job_ids(), vec!["1001", "1002", "1003"]);
    assert!(rec.command.program.starts_with(d.path().join("sub/bin")));
    let calls = fake.calls();
    assert_eq!(calls.len(), 3);
    assert_eq!(calls[2].afterok(), vec!["1001", "1002"]);
    assert!(rec.jobs[2].tasks.iter().all(|t| t.starts_with("aggregate/")
        || t.starts_with("figure/")
        || t == "tables"
        || t == "report"));
    assert!(std::fs::read_to_string(&rec.jobs[0].script)
        .unwrap()
        .contains("#SBATCH --partition=debug"));
    assert!(!sbatch.is_empty());

    let (ok, status) = fake.run(&[]);
    assert!(
        ok,
        "{status}\n{}\n{}",
        fake.ran(),
        std::fs::read_to_string(&rec.jobs[0].log).unwrap_or_default()
    );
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
    let none = jamflow(
        d.path(),
        &["slurm", "-o", "sub2", "--sbatch", &sbatch, "--binary", env!("CARGO_BIN_EXE_jamflow")],
        None,
    );
    assert_eq!(none.status.code(), Some(0), "{}", text(&none));
    assert!(
        String::from_utf8_lossy(&none.stdout)
            .contains("0 job(s) submitted for 0 task(s); 12 needed task(s) already cached"),
        "{}",
        text(&none)
    );
    assert_eq!(fake.calls().len(), 3);
}

#[test]
fn dry_run_needs_no_sbatch_and_bad_input_names_what_was_expected() {
    let d = setup();
    let empty = d.path().join("empty-bin");
    std::fs::create_dir_all(&empty).unwrap();
    let bin = env!("CARGO_BIN_EXE_jamflow");

    let dry = jamflow(
        d.path(),
        &["slurm", "--dry-run", "--per-task", "-o", "dry", "--binary", bin],
        Some(&empty),
    );
    assert_eq!(dry.status.code(), Some(0), "{}", text(&dry));
    let out = String::from_utf8_lossy(&dry.stdout);
    assert!(out.contains("12 job(s) planned (dry run, nothing submitted)"), "{out}");
    assert_eq!(out.matches("\"$sb\" --parsable").count(), 12, "{out}");
    assert!(out.contains("--dependency=afterok:$J0"), "{out}");
    assert!(
        !d.path().join("cache/entries").read_dir().map(|r| r.count() > 0).unwrap_or(false),
        "a dry run runs nothing"
    );

    let none = jamflow(d.path(), &["slurm", "-o", "s1", "--binary", bin], Some(&empty));
    assert_eq!(none.status.code(), Some(2), "{}", text(&none));
    assert!(
        String::from_utf8_lossy(&none.stderr)
            .contains("sbatch not found: no `sbatch` in any directory of PATH"),
        "{}",
        text(&none)
    );

    let fake = FakeSlurm::new(&d.path().join("fake"));
    fake.fail_at(2);
    let sb = fake.sbatch.to_string_lossy().into_owned();
    let fail = jamflow(d.path(), &["slurm", "-o", "s2", "--sbatch", &sb, "--binary", bin], None);
    assert_eq!(fail.status.code(), Some(1), "{}", text(&fail));
    let err = String::from_utf8_lossy(&fail.stderr);
    assert!(
        err.contains("submission stopped after 1 of 3 jobs") && err.contains("Invalid account"),
        "{err}"
    );
    let rec = Submission::read(&d.path().join("s2/submission.json")).unwrap();
    assert_eq!(rec.job_ids(), vec!["1001"]);

    let bad = jamflow(
        d.path(),
        &["slurm", "-o", "s3", "--sbatch", &sb, "--time-limit", "4h", "--binary", bin],
        None,
    );
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    assert!(
        String::from_utf8_lossy(&bad.stderr)
            .contains("invalid --time-limit \"4h\": expected a Slurm time"),
        "{}",
        text(&bad)
    );
    let unknown =
        jamflow(d.path(), &["slurm", "--dry-run", "--target", "fig9", "--binary", bin], None);
    assert_eq!(unknown.status.code(), Some(2), "{}", text(&unknown));
}

// ---- On a real Slurm ----------------------------------------------------------------------

/// A study whose shear fails: its jam stops after one iteration, a dilute gas with p_int = 0,
/// and shearing a packing that is not jammed is an error of the shear task.
const UNJAMMED: &str = r#"name: unjammed
description: a jam stopped after one iteration, so its shear has no jammed packing to start from
shapes:
  - kind: sphere
sizes: [20]
seeds: [1]
cells: [variable]
protocol: {max_iterations: 1}
ladder: {steps: []}
shear:
  - name: osc
    kind: oscillatory
    amplitude_over_p: 1.0e-2
    period: 1.0
    steps_per_period: 4
    cycles: 1
figures: [spheres]
"#;

/// Longest a test waits for its jobs (each runs well under a second of tasks).
const DRAIN: Duration = Duration::from_secs(180);

/// `jamflow slurm ARGS` (or any subcommand) on `cluster`, run in `dir`.
fn on_cluster(cluster: &RealSlurm, dir: &Path, args: &[&str]) -> Output {
    cluster
        .command(env!("CARGO_BIN_EXE_jamflow"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("jamflow runs")
}

/// Task name -> cache key, for every task of the pipeline in `dir` (from each task's slot: the
/// key of its last completion).
fn keys(dir: &Path) -> BTreeMap<String, String> {
    let plan = pipeline::load(&dir.join("pipeline.yaml"), None).unwrap();
    let cache = pipeline::Cache::open(dir.join("cache")).unwrap();
    plan.tasks()
        .iter()
        .map(|t| (t.name.clone(), cache.slot(&t.name).map(|r| r.key).unwrap_or_default()))
        .collect()
}

/// Every released CSV table of `dir` without its `cpu_s` column: file -> rows of cells.
fn tables_without_cpu_times(dir: &Path) -> BTreeMap<String, Vec<Vec<String>>> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(dir.join("reports/data")).unwrap() {
        let p = e.unwrap().path();
        // `timings` holds the machine's times by design (no task reads it); every other table
        // must be equal.
        if p.extension().is_some_and(|x| x == "csv")
            && p.file_stem().is_some_and(|s| s != "timings")
        {
            let text = std::fs::read_to_string(&p).unwrap();
            let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
            let keep: Vec<usize> = (0..rows[0].len()).filter(|&k| rows[0][k] != "cpu_s").collect();
            let rows =
                rows.iter().map(|r| keep.iter().map(|&k| r[k].to_string()).collect()).collect();
            out.insert(p.file_name().unwrap().to_string_lossy().into_owned(), rows);
        }
    }
    out
}

/// Submit the pipeline in `dir` to `cluster` into `dir/<sub>`, wait for its jobs; the record
/// and the jobs' final states.
fn submit_and_drain(
    cluster: &RealSlurm,
    dir: &Path,
    sub: &str,
) -> (Submission, BTreeMap<String, String>) {
    let o = on_cluster(cluster, dir, &["slurm", "-o", sub, "--time-limit", "5:00"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let rec = Submission::read(&dir.join(sub).join("submission.json")).unwrap();
    let states = cluster.wait(&rec.job_ids(), DRAIN);
    (rec, states)
}

#[test]
fn real_slurm_gives_the_keys_and_tables_of_the_local_executor() {
    let Some(cluster) =
        RealSlurm::get("real_slurm_gives_the_keys_and_tables_of_the_local_executor")
    else {
        return;
    };
    let local = setup();
    let o = jamflow(local.path(), &["run", "--quiet"], None);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));

    let d = setup();
    let (rec, states) = submit_and_drain(&cluster, d.path(), "sub");
    assert_eq!(rec.jobs.len(), 3);
    assert!(states.values().all(|s| s == "COMPLETED") && states.len() == 3, "{states:?}");
    let status = on_cluster(&cluster, d.path(), &["slurm", "--status", "sub"]);
    assert_eq!(status.status.code(), Some(0), "{}", text(&status));
    assert!(
        String::from_utf8_lossy(&status.stdout).contains("3 job(s): 3 done, 0 waiting, 0 failed"),
        "{}",
        text(&status)
    );
    let again = jamflow(d.path(), &["run", "--quiet"], None);
    assert!(String::from_utf8_lossy(&again.stdout).starts_with("0 ran"), "{}", text(&again));

    // Every task has the local run's key: no output a key covers carries a machine time
    // (they are in the `timings` table, which no task reads).
    let (a, b) = (keys(local.path()), keys(d.path()));
    assert_eq!(a.len(), 12);
    for (name, key) in &a {
        assert!(!key.is_empty() && !b[name].is_empty(), "{name} not completed");
        assert_eq!(&b[name], key, "{name}: Slurm and local keys differ");
    }
    let (ta, tb) = (tables_without_cpu_times(local.path()), tables_without_cpu_times(d.path()));
    assert!(ta.contains_key("packings.csv") && ta["packings.csv"].len() == 5, "{:?}", ta.keys());
    assert_eq!(ta, tb);
}

#[test]
fn a_failed_task_on_real_slurm_cancels_its_dependents_and_status_reports_it_with_its_log() {
    let Some(cluster) = RealSlurm::get(
        "a_failed_task_on_real_slurm_cancels_its_dependents_and_status_reports_it_with_its_log",
    ) else {
        return;
    };
    let d = setup();
    let yaml = std::fs::read_to_string(d.path().join("pipeline.yaml")).unwrap();
    std::fs::write(
        d.path().join("pipeline.yaml"),
        yaml.replace(
            "  - studies/tiny.yaml\n",
            "  - studies/tiny.yaml\n  - studies/unjammed.yaml\n",
        ),
    )
    .unwrap();
    std::fs::write(d.path().join("studies/unjammed.yaml"), UNJAMMED).unwrap();
    let (rec, states) = submit_and_drain(&cluster, d.path(), "sub");
    let names: Vec<&str> = rec.jobs.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "jam/sphere/N20/seed1/variable@tiny+3",
            "jam/sphere/N20/seed2/variable+3",
            "jam/sphere/N20/seed1/variable@unjammed+3",
            "aggregate/tiny+4"
        ]
    );
    let state = |k: usize| states.get(rec.jobs[k].job_id.as_deref().unwrap()).map(String::as_str);
    assert_eq!(
        [state(0), state(1), state(2), state(3)],
        [Some("COMPLETED"), Some("COMPLETED"), Some("FAILED"), Some("CANCELLED")],
        "{states:?}"
    );

    // The gathering job never started, and nothing below the failed shear is in the cache.
    assert!(!rec.jobs[3].log.exists(), "the cancelled job wrote a log");
    let cached = keys(d.path());
    let shear = "shear/sphere/N20/seed1/variable/osc/cycle1";
    for t in [
        shear,
        "analyze_shear/sphere/N20/seed1/variable/osc",
        "aggregate/tiny",
        "aggregate/unjammed",
        "figure/spheres",
        "tables",
    ] {
        assert_eq!(cached.get(t).map(String::as_str), Some(""), "{t} ran");
    }
    assert!(!cached["phi_j/sphere/N20/seed2/variable"].is_empty(), "the other realizations finish");

    let status = on_cluster(&cluster, d.path(), &["slurm", "--status", "sub"]);
    assert_eq!(status.status.code(), Some(1), "{}", text(&status));
    let out = String::from_utf8_lossy(&status.stdout);
    let failed_id = rec.jobs[2].job_id.as_deref().unwrap();
    assert!(
        out.contains(&format!(
            "{failed_id:>10}  FAILED (Slurm: FAILED, NonZeroExitCode)  2/4 task(s) cached"
        )),
        "{out}"
    );
    assert!(
        out.contains(&format!("FAILED {shear}: the packing to shear is not jammed (p_int = 0)")),
        "{out}"
    );
    assert!(out.contains(&format!("log: {}\n", rec.jobs[2].log.display())), "{out}");
    assert!(out.contains("cancelled (Slurm: CANCELLED, DependencyNeverSatisfied)  0/5 task(s) cached  aggregate/tiny+4"), "{out}");
    assert!(out.contains("4 job(s): 2 done, 0 waiting, 1 failed, 1 cancelled"), "{out}");
}

#[test]
fn an_interrupted_submission_is_completed_by_submitting_again() {
    let Some(cluster) =
        RealSlurm::get("an_interrupted_submission_is_completed_by_submitting_again")
    else {
        return;
    };
    let d = setup();
    // An sbatch that submits the first job on hold (so it is still queued when the user submits
    // again) and hangs on the second, as a stuck controller would; the submission is
    // interrupted there with SIGINT to its process group (Ctrl-C).
    let real = cluster.sbatch_in(d.path());
    let hanging = d.path().join("hanging-sbatch");
    let count = d.path().join("sbatch-calls");
    let script = format!("#!/bin/sh\nn=$(($(cat '{c}' 2>/dev/null || echo 0) + 1)); echo $n > '{c}'\n[ $n -ge 2 ] && exec sleep 120\nexec '{}' --hold \"$@\"\n", real.display(), c = count.display());
    std::fs::write(&hanging, script).unwrap();
    use std::os::unix::{fs::PermissionsExt, process::CommandExt};
    std::fs::set_permissions(&hanging, std::fs::Permissions::from_mode(0o755)).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .current_dir(d.path())
        .args(["slurm", "-o", "sub", "--time-limit", "5:00", "--sbatch"])
        .arg(&hanging)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .process_group(0)
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while std::fs::read_to_string(&count).unwrap_or_default().trim() != "2" {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the submission never reached its second job"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let killed =
        Command::new("kill").args(["-INT", "--", &format!("-{}", child.id())]).status().unwrap();
    assert!(killed.success());
    let exit = child.wait().unwrap();
    assert!(!exit.success(), "{exit:?}");

    // What the interrupted submission left: the first realization's job, accepted, queued,
    // and known from jobs.tsv.
    let lines = std::fs::read_to_string(d.path().join("sub/jobs.tsv")).unwrap();
    let first: BTreeSet<&str> = lines.lines().map(|l| l.split('\t').next().unwrap()).collect();
    assert_eq!(first.len(), 1, "{lines}");
    assert_eq!(lines.lines().count(), 4, "the first realization's 4 tasks: {lines}");
    let first = *first.iter().next().unwrap();
    assert_eq!(cluster.states(&[first]).get(first).map(String::as_str), Some("PENDING"));
    let status = on_cluster(&cluster, d.path(), &["slurm", "--status", "sub"]);
    assert_eq!(status.status.code(), Some(1), "{}", text(&status));
    assert!(
        String::from_utf8_lossy(&status.stdout)
            .contains("3 job(s): 0 done, 1 waiting, 0 failed, 0 cancelled, 2 not submitted"),
        "{}",
        text(&status)
    );

    // Submitting again at once sends only what is missing: the other realization, and the
    // gathering job after both realizations' jobs, the earlier one included.
    let o = on_cluster(&cluster, d.path(), &["slurm", "-o", "sub2", "--time-limit", "5:00"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains(&format!("2 job(s) submitted for 8 task(s); 0 needed task(s) already cached; 4 in earlier jobs still queued or running ({first})")), "{out}");
    let rec = Submission::read(&d.path().join("sub2/submission.json")).unwrap();
    assert_eq!(rec.jobs[1].after_ids, [first]);
    let again: BTreeSet<&str> =
        rec.jobs.iter().flat_map(|j| j.tasks.iter().map(String::as_str)).collect();
    let before: BTreeSet<&str> = lines.lines().map(|l| l.split('\t').nth(2).unwrap()).collect();
    assert!(again.is_disjoint(&before), "{again:?} repeats {before:?}");
    assert_eq!(again.len() + before.len(), 12);

    let released = cluster.command("scontrol").args(["release", first]).output().unwrap();
    assert!(released.status.success(), "{}", text(&released));
    let mut ids = rec.job_ids();
    ids.push(first);
    let states = cluster.wait(&ids, DRAIN);
    assert!(states.values().all(|s| s == "COMPLETED") && states.len() == 3, "{states:?}");
    let run = jamflow(d.path(), &["run", "--quiet"], None);
    assert!(String::from_utf8_lossy(&run.stdout).starts_with("0 ran"), "{}", text(&run));
}
