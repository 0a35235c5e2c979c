//! Submitting the tiny stand-in study to a fake Slurm (`fake_slurm`): the jobs run this test
//! binary in a child mode (`child_job`) that behaves like `jamflow run --target ...` with the
//! stand-in runner, so the whole path — scripts, sbatch arguments, afterok order, concurrent
//! jobs on one cache — is exercised without a cluster; and the same submission on a real
//! Slurm (`real_slurm`) when `JAMFLOW_SLURM` names one.

#[allow(dead_code)]
#[path = "it/support.rs"]
mod support;

mod fake_slurm;
mod real_slurm;

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use fake_slurm::FakeSlurm;
use pipeline::slurm::{
    self, Granularity, JobCommand, Sbatch, SlurmError, SlurmOptions, Submission,
};
use pipeline::{
    execute, ExecOptions, InputArtifact, ProgressMode, RunContext, State, TaskError, TaskKind,
    TaskRunner, TaskSpec,
};
use real_slurm::RealSlurm;
use support::{Scratch, StandIn};

const ARGS_ENV: &str = "PIPELINE_SLURM_CHILD_ARGS";
const LOG_ENV: &str = "PIPELINE_SLURM_TASK_LOG";

/// The stand-in runner, logging `task, start ns, end ns, SLURM_JOB_ID` of every task it runs.
struct Timed {
    inner: StandIn,
    log: PathBuf,
}

fn now_ns() -> u128 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_nanos()
}

impl TaskRunner for Timed {
    fn code_fingerprint(&self, kind: TaskKind) -> String {
        self.inner.code_fingerprint(kind)
    }
    fn run(
        &self,
        task: &TaskSpec,
        inputs: &[InputArtifact],
        out: &Path,
        ctx: &RunContext,
    ) -> Result<(), TaskError> {
        let t0 = now_ns();
        self.inner.run(task, inputs, out, ctx)?;
        let line = format!(
            "{}\t{t0}\t{}\t{}\n",
            task.name,
            now_ns(),
            std::env::var("SLURM_JOB_ID").unwrap_or_default()
        );
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log)?
            .write_all(line.as_bytes())?;
        Ok(())
    }
}

/// Child side: what a job's `jamflow run --pipeline P --profile X --quiet -j N --target T...`
/// does, with the stand-in runner (sleeping 150 ms a task, so concurrent jobs overlap).
#[test]
#[ignore = "run by the fake cluster's jobs"]
fn child_job() {
    let (Ok(args), Ok(log)) = (std::env::var(ARGS_ENV), std::env::var(LOG_ENV)) else { return };
    let args: Vec<&str> = args.lines().collect();
    assert_eq!(args.first(), Some(&"run"), "{args:?}");
    let (mut pipeline, mut profile, mut jobs, mut targets) = (None, None, 1, Vec::new());
    let mut it = args[1..].iter();
    while let Some(a) = it.next() {
        match *a {
            "--pipeline" => pipeline = it.next().map(PathBuf::from),
            "--profile" => profile = it.next().map(|s| s.to_string()),
            "-j" => jobs = it.next().unwrap().parse().unwrap(),
            "--target" => targets.push(it.next().unwrap().to_string()),
            "--quiet" => {}
            other => panic!("unexpected argument {other}"),
        }
    }
    let plan = pipeline::load(&pipeline.unwrap(), profile.as_deref()).unwrap();
    let fail_on = std::env::var("PIPELINE_SLURM_FAIL_ON").ok();
    let r = Timed {
        inner: StandIn { sleep_ms: 150, fail_on, ..Default::default() },
        log: PathBuf::from(log),
    };
    let s = execute(
        &plan,
        &r,
        &ExecOptions { jobs, targets, progress: ProgressMode::Never, ..Default::default() },
    )
    .unwrap();
    print!("{}", s.render());
    std::process::exit(s.exit_code());
}

/// The command jobs run: a wrapper that re-enters this binary as `child_job`.
fn job_command(dir: &Path) -> JobCommand {
    let p = dir.join("fake-jamflow");
    let exe = std::env::current_exe().unwrap();
    // The task log defaults to <dir>/tasks.log, so jobs of a real Slurm (which need not pass
    // the test's environment on) log there too.
    let text = format!(
        "#!/bin/bash\nexport {ARGS_ENV}=\"$(printf '%s\\n' \"$@\")\"\nexport {LOG_ENV}=\"${{{LOG_ENV}:-{}}}\"\nexec '{}' --ignored --exact child_job --nocapture --test-threads=1\n",
        dir.join("tasks.log").display(),
        exe.display()
    );
    std::fs::write(&p, text).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    JobCommand { program: p, prefix: vec![] }
}

fn options(s: &Scratch, granularity: Granularity, sub: &str) -> SlurmOptions {
    SlurmOptions {
        targets: vec![],
        granularity,
        partition: None,
        account: None,
        time_limit: Some("0:10:00".into()),
        command: job_command(s.dir.path()),
        copy_program: false,
        out_dir: s.dir.path().join(sub),
        dry_run: false,
        in_flight: BTreeMap::new(),
    }
}

/// One executed task: name, start, end, job id.
struct Ran {
    name: String,
    start: u128,
    end: u128,
    job: String,
}

fn task_log(path: &Path) -> Vec<Ran> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            Ran {
                name: f[0].into(),
                start: f[1].parse().unwrap(),
                end: f[2].parse().unwrap(),
                job: f[3].into(),
            }
        })
        .collect()
}

/// Task name -> job id, from the record.
fn job_of_task(rec: &Submission) -> BTreeMap<String, String> {
    rec.jobs
        .iter()
        .flat_map(|j| j.tasks.iter().map(move |t| (t.clone(), j.job_id.clone().unwrap())))
        .collect()
}

/// Submit, run the fake cluster; return the record and the tasks executed.
fn submit_and_run(
    s: &Scratch,
    fake: &FakeSlurm,
    o: &SlurmOptions,
    log: &Path,
) -> (Submission, Vec<Ran>, String) {
    let plan = s.plan(None);
    let mut sb = Sbatch::locate(Some(&fake.sbatch)).unwrap();
    let rec = slurm::submit(&plan, &s.pipeline(), &StandIn::default(), o, Some(&mut sb)).unwrap();
    let (ok, status) = fake.run(&[(LOG_ENV, log)]);
    assert!(ok, "a job failed:\n{status}\n{}", fake.ran());
    (rec, task_log(log), status)
}

fn assert_every_task_cached_and_a_rerun_executes_nothing(s: &Scratch) {
    let plan = s.plan(None);
    let e = plan.explain(&s.cache(), &StandIn::default(), &[]).unwrap();
    assert_eq!(e.counts().get(&State::Cached), Some(&plan.tasks().len()), "{}", e.render(true));
    let again = execute(&plan, &StandIn::default(), &support::opts(2)).unwrap();
    assert!(again.executed().is_empty(), "{:?}", again.executed());
    assert!(s.cache().verify().unwrap().damaged.is_empty());
}

#[test]
fn per_realization_jobs_fill_the_cache_concurrently_without_duplicating_work() {
    let s = Scratch::new();
    let fake = FakeSlurm::new(&s.dir.path().join("slurm"));
    let log = s.dir.path().join("tasks.log");
    let o = SlurmOptions { copy_program: true, ..options(&s, Granularity::Realization, "sub") };
    let (rec, ran, _) = submit_and_run(&s, &fake, &o, &log);

    // Three realizations (seed 1 variable with its shear chain, seed 2, seed 1 fixed) and the
    // gathering job after all of them.
    let names: Vec<&str> = rec.jobs.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        vec![
            "jam/tetrahedron/N8/seed1/variable+7",
            "jam/tetrahedron/N8/seed2/variable+4",
            "jam/tetrahedron/N8/seed1/fixed+4",
            "aggregate/tiny+6"
        ]
    );
    assert_eq!(rec.jobs[3].after, vec![0, 1, 2]);
    let calls = fake.calls();
    assert_eq!(calls.len(), 4);
    assert_eq!(calls[3].afterok(), vec!["1001", "1002", "1003"]);
    assert!(calls[..3].iter().all(|c| c.afterok().is_empty()));
    assert!(
        rec.command.program.starts_with(o.out_dir.join("bin")),
        "the program was copied: {:?}",
        rec.command
    );

    // Every task ran exactly once, inside the job the record assigns it to: upstream tasks of
    // other jobs were cache hits.
    let plan = s.plan(None);
    assert_eq!(ran.len(), plan.tasks().len());
    let owner = job_of_task(&rec);
    let mut seen = BTreeSet::new();
    for r in &ran {
        assert!(seen.insert(r.name.clone()), "{} ran twice", r.name);
        assert_eq!(
            owner[&r.name], r.job,
            "{} ran in job {} instead of {}",
            r.name, r.job, owner[&r.name]
        );
    }
    // The three realization jobs ran at the same time on the one cache (no global lock
    // serialized them): some task of each overlaps a task of another.
    let busy = |job: &str| {
        let v: Vec<&Ran> = ran.iter().filter(|r| r.job == job).collect();
        (v.iter().map(|r| r.start).min().unwrap(), v.iter().map(|r| r.end).max().unwrap())
    };
    let spans: Vec<(u128, u128)> = ["1001", "1002", "1003"].iter().map(|j| busy(j)).collect();
    for a in 0..3 {
        for b in a + 1..3 {
            assert!(
                spans[a].0 < spans[b].1 && spans[b].0 < spans[a].1,
                "jobs {a} and {b} did not overlap: {spans:?}"
            );
        }
    }
    // Publishing happened in the gathering job.
    assert!(s.dir.path().join("reports/figures/phi.svg").is_file());
    let tsv = std::fs::read_to_string(o.out_dir.join("jobs.tsv")).unwrap();
    assert_eq!(tsv.lines().count(), plan.tasks().len());
    assert!(o.out_dir.join("logs").read_dir().unwrap().count() == 4);
    assert_every_task_cached_and_a_rerun_executes_nothing(&s);

    // Submitting again: nothing is left to do, so no job.
    let mut sb = Sbatch::locate(Some(&fake.sbatch)).unwrap();
    let again = slurm::submit(
        &plan,
        &s.pipeline(),
        &StandIn::default(),
        &options(&s, Granularity::Realization, "sub2"),
        Some(&mut sb),
    )
    .unwrap();
    assert!(again.jobs.is_empty() && again.cached.len() == plan.tasks().len());
    assert_eq!(fake.calls().len(), 4);
}

#[test]
fn per_task_jobs_mirror_the_plan_edges_and_run_in_afterok_order() {
    let s = Scratch::new();
    let fake = FakeSlurm::new(&s.dir.path().join("slurm"));
    let log = s.dir.path().join("tasks.log");
    let (rec, ran, _) = submit_and_run(&s, &fake, &options(&s, Granularity::Task, "sub"), &log);
    let plan = s.plan(None);
    assert_eq!(rec.jobs.len(), plan.tasks().len());

    // From the arguments sbatch actually received: each task's job runs after exactly the jobs
    // of the tasks it reads in the plan.
    let by_script: BTreeMap<String, &slurm::JobRecord> =
        rec.jobs.iter().map(|j| (j.script.display().to_string(), j)).collect();
    let owner = job_of_task(&rec);
    for c in fake.calls() {
        let job = by_script[c.script()];
        let i = plan.find(&job.tasks[0]).unwrap();
        let want: BTreeSet<&str> =
            plan.deps(i).iter().map(|&d| owner[&plan.tasks()[d].name].as_str()).collect();
        let got: BTreeSet<String> = c.afterok().into_iter().collect();
        assert_eq!(got.iter().map(String::as_str).collect::<BTreeSet<_>>(), want, "{}", job.name);
        assert_eq!(c.args.contains(&"--kill-on-invalid-dep=yes".to_string()), !want.is_empty());
    }
    // afterok held: every task started after each of its inputs had finished.
    let at: BTreeMap<&str, &Ran> = ran.iter().map(|r| (r.name.as_str(), r)).collect();
    assert_eq!(at.len(), plan.tasks().len());
    for (i, t) in plan.tasks().iter().enumerate() {
        for &d in plan.deps(i) {
            assert!(
                at[plan.tasks()[d].name.as_str()].end <= at[t.name.as_str()].start,
                "{} started before {} ended",
                t.name,
                plan.tasks()[d].name
            );
        }
    }
    assert_every_task_cached_and_a_rerun_executes_nothing(&s);
}

#[test]
fn dry_run_writes_scripts_and_a_submit_script_with_the_same_graph() {
    let s = Scratch::new();
    let fake = FakeSlurm::new(&s.dir.path().join("slurm"));
    let o = SlurmOptions {
        dry_run: true,
        partition: Some("debug".into()),
        account: Some("proj1".into()),
        ..options(&s, Granularity::Realization, "dry")
    };
    let rec = slurm::submit(&s.plan(None), &s.pipeline(), &StandIn::default(), &o, None).unwrap();
    assert!(rec.dry_run && !rec.complete && rec.job_ids().is_empty());
    assert_eq!(rec.jobs.len(), 4);
    assert!(fake.calls().is_empty());
    for j in &rec.jobs {
        let text = std::fs::read_to_string(&j.script).unwrap();
        assert!(text.starts_with("#!/bin/bash\n#SBATCH --job-name="), "{text}");
        for l in [
            "#SBATCH --partition=debug",
            "#SBATCH --account=proj1",
            "#SBATCH --time=0:10:00",
            "--profile small",
            "-j \"${SLURM_CPUS_PER_TASK:-1}\"",
        ] {
            assert!(text.contains(l), "{l} missing:\n{text}");
        }
        assert_eq!(text.matches("--target ").count(), j.tasks.len());
    }
    assert!(!o.out_dir.join("jobs.tsv").exists());
    let printed = slurm::render(&rec, &o.out_dir);
    assert!(
        printed.contains("4 job(s) planned (dry run, nothing submitted) for 25 task(s)"),
        "{printed}"
    );

    // submit.sh, run by hand with the fake sbatch, submits the same graph.
    let out = std::process::Command::new("bash")
        .arg(o.out_dir.join("submit.sh"))
        .env("SBATCH", &fake.sbatch)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let calls = fake.calls();
    assert_eq!(calls.len(), 4);
    for (c, j) in calls.iter().zip(&rec.jobs) {
        assert_eq!(c.script(), j.script.display().to_string());
        let want: Vec<String> = j.after.iter().map(|a| (1001 + a).to_string()).collect();
        assert_eq!(c.afterok(), want);
    }
    let log = s.dir.path().join("tasks.log");
    let (ok, status) = fake.run(&[(LOG_ENV, &log)]);
    assert!(ok, "{status}");
    assert_every_task_cached_and_a_rerun_executes_nothing(&s);
}

#[test]
fn a_rejected_or_garbled_submission_is_recorded_up_to_where_it_stopped() {
    let s = Scratch::new();
    let fake = FakeSlurm::new(&s.dir.path().join("slurm"));
    fake.fail_at(3);
    let plan = s.plan(None);
    let mut sb = Sbatch::locate(Some(&fake.sbatch)).unwrap();
    let o = options(&s, Granularity::Task, "sub");
    let e =
        slurm::submit(&plan, &s.pipeline(), &StandIn::default(), &o, Some(&mut sb)).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, SlurmError::Partial { submitted: 2, total: 25, .. }), "{msg}");
    assert!(msg.contains("Invalid account") && msg.contains("exit status: 1"), "{msg}");
    let rec = Submission::read(&o.out_dir.join("submission.json")).unwrap();
    assert_eq!(rec.job_ids(), vec!["1001", "1002"]);
    assert_eq!(rec.error.as_deref().map(|e| e.contains("Invalid account")), Some(true));
    let tsv = std::fs::read_to_string(o.out_dir.join("jobs.tsv")).unwrap();
    assert_eq!(
        tsv.lines().map(|l| l.split('\t').next().unwrap()).collect::<Vec<_>>(),
        vec!["1001", "1002"]
    );
    assert!(std::fs::read_to_string(o.out_dir.join("cancel.sh"))
        .unwrap()
        .contains("scancel 1001 1002"));

    std::fs::remove_file(fake.state.join("fail_at")).unwrap();
    fake.print("queued, thank you\n");
    let o = options(&s, Granularity::Task, "sub2");
    let e =
        slurm::submit(&plan, &s.pipeline(), &StandIn::default(), &o, Some(&mut sb)).unwrap_err();
    assert!(
        e.to_string().contains("printed \"queued, thank you\\n\"")
            && e.to_string().contains("expected a job id"),
        "{e}"
    );
    assert!(matches!(e, SlurmError::Partial { submitted: 0, .. }));

    // An unknown target is bad input and writes nothing.
    let o = SlurmOptions { targets: vec!["fig9".into()], ..options(&s, Granularity::Task, "sub3") };
    let e =
        slurm::submit(&plan, &s.pipeline(), &StandIn::default(), &o, Some(&mut sb)).unwrap_err();
    assert!(e.is_bad_input() && e.to_string().contains("unknown target `fig9`"), "{e}");
    assert!(!o.out_dir.exists());
}

#[test]
fn a_failed_job_cancels_its_dependents_and_a_resubmission_does_only_the_rest() {
    let s = Scratch::new();
    let fake = FakeSlurm::new(&s.dir.path().join("slurm"));
    let log = s.dir.path().join("tasks.log");
    let plan = s.plan(None);
    let mut sb = Sbatch::locate(Some(&fake.sbatch)).unwrap();
    let rec = slurm::submit(
        &plan,
        &s.pipeline(),
        &StandIn::default(),
        &options(&s, Granularity::Realization, "sub"),
        Some(&mut sb),
    )
    .unwrap();
    let bad = "relax/tetrahedron/N8/seed2/variable/step1";
    let fail = PathBuf::from(bad);
    let (ok, status) = fake.run(&[(LOG_ENV, &log), ("PIPELINE_SLURM_FAIL_ON", &fail)]);
    assert!(!ok);
    // Job 1 (seed 2) fails, so the gathering job is cancelled; the other realizations finish.
    assert_eq!(
        status.lines().take(4).collect::<Vec<_>>(),
        vec!["1001 0", "1002 1", "1003 0", "1004 cancelled"],
        "{status}"
    );
    let log_text = std::fs::read_to_string(&rec.jobs[1].log).unwrap();
    assert!(log_text.contains(&format!("FAILED {bad}: stand-in failure")), "{log_text}");

    // A new submission covers exactly the failed task, what it skipped, and the gathering.
    let again = slurm::submit(
        &plan,
        &s.pipeline(),
        &StandIn::default(),
        &options(&s, Granularity::Realization, "sub2"),
        Some(&mut sb),
    )
    .unwrap();
    let todo: BTreeSet<&str> =
        again.jobs.iter().flat_map(|j| j.tasks.iter().map(String::as_str)).collect();
    let want: BTreeSet<&str> = [
        bad,
        "relax/tetrahedron/N8/seed2/variable/step2",
        "phi_j/tetrahedron/N8/seed2/variable",
        "aggregate/tiny",
        "aggregate/tiny-shear",
        "figure/order",
        "figure/phi",
        "figure/shear",
        "tables",
        "report",
    ]
    .into();
    assert_eq!(todo, want);
    let (ok, status) = fake.run(&[(LOG_ENV, &log)]);
    assert!(ok, "{status}");
    assert_every_task_cached_and_a_rerun_executes_nothing(&s);
}

/// Against a real Slurm (`real_slurm`: `JAMFLOW_SLURM=local` in CI, skipped when unset):
/// submit the stand-in study, wait for the queue to drain, check every task ran once in its
/// own job and the cache is complete. The scratch directory must be visible to the compute
/// nodes (one node: any).
#[test]
fn real_slurm_runs_the_submission() {
    let Some(cluster) = RealSlurm::get("real_slurm_runs_the_submission") else { return };
    let s = Scratch::new();
    let plan = s.plan(None);
    let mut sb = Sbatch::locate(Some(&cluster.sbatch_in(s.dir.path()))).unwrap();
    let o = options(&s, Granularity::Realization, "sub");
    let rec = slurm::submit(&plan, &s.pipeline(), &StandIn::default(), &o, Some(&mut sb)).unwrap();
    let ids = rec.job_ids();
    assert_eq!(ids.len(), 4);
    let t0 = std::time::Instant::now();
    let states = cluster.wait(&ids, std::time::Duration::from_secs(180));
    assert!(
        states.values().all(|v| v == "COMPLETED"),
        "{states:?}\n{}",
        std::fs::read_to_string(&rec.jobs[0].log).unwrap_or_default()
    );
    let ran = task_log(&s.dir.path().join("tasks.log"));
    let owner = job_of_task(&rec);
    assert_eq!(
        ran.len(),
        plan.tasks().len(),
        "{}",
        std::fs::read_to_string(&rec.jobs[0].log).unwrap_or_default()
    );
    for r in &ran {
        assert_eq!(owner[&r.name], r.job, "{}", r.name);
    }
    assert_every_task_cached_and_a_rerun_executes_nothing(&s);
    eprintln!(
        "real Slurm: {} jobs ({}) done in {:.1} s",
        rec.jobs.len(),
        ids.join(","),
        t0.elapsed().as_secs_f64()
    );
}
