//! Runs that stop early and resume: a full file system (a task's write to /dev/full fails with
//! ENOSPC, as on a full disk) and SIGINT / SIGTERM sent to a real child process running the
//! executor (the test binary re-runs itself in `child_process` mode, as in `crash`).

use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

use pipeline::{execute, ExecOptions, Outcome};

use crate::support::*;

const CHILD_ENV: &str = "PIPELINE_STOPS_CHILD";
const DIR_ENV: &str = "PIPELINE_STOPS_DIR";
const FULL_AT: &str = "relax/tetrahedron/N8/seed1/variable/step1";

#[test]
fn a_full_file_system_stops_the_run_stores_nothing_partial_and_a_rerun_resumes() {
    let s = Scratch::new();
    let plan = s.plan(None);
    let full = StandIn { full_on: Some(FULL_AT.into()), ..Default::default() };
    let first = execute(&plan, &full, &opts(1)).unwrap();
    let why = first.halted.clone().expect("the run says why it stopped");
    assert!(
        why.contains(FULL_AT)
            && why.contains("/dev/full")
            && why.contains("No space left on device"),
        "{why}"
    );
    assert_eq!(first.exit_code(), 1);
    let r = first.render();
    assert!(
        r.contains("STOPPED: the file system is full")
            && r.contains("free space, then rerun the same command"),
        "{r}"
    );
    // With one core nothing ran after the failure: every other task completed before it, or
    // was skipped (its dependents) or not started.
    let t = first.get(FULL_AT).unwrap();
    assert!(
        matches!(&t.outcome, Outcome::Failed { error } if error.contains("No space left on device")),
        "{:?}",
        t.outcome
    );
    let order: Vec<String> = full.runs.lock().unwrap().clone();
    let before = order.len();
    assert!(before > 0 && first.deferred() > 0, "{r}");
    for t in &first.tasks {
        match &t.outcome {
            Outcome::Ran { .. } => assert!(order.contains(&t.name)),
            Outcome::Failed { .. } => assert_eq!(t.name, FULL_AT),
            Outcome::Skipped { failed } => assert_eq!(failed, FULL_AT),
            Outcome::Deferred => {}
            other => panic!("{}: {other:?}", t.name),
        }
    }
    // No entry of the failed task, no staging directory left, nothing damaged.
    let cache = s.cache();
    let rep = cache.verify().unwrap();
    assert!(rep.damaged.is_empty() && rep.stale_staging == 0, "{rep:?}");
    assert!(cache.lookup(t.key.as_ref().unwrap()).is_none());
    assert_eq!(rep.checked, before);

    // Space is back: the rerun runs exactly what the first run did not store.
    let rest = execute(&plan, &StandIn::default(), &opts(2)).unwrap();
    assert_eq!(rest.exit_code(), 0, "{}", rest.render());
    assert_eq!(rest.executed().len(), 25 - before, "{}", rest.render());
    assert!(rest.executed().contains(&FULL_AT));
}

fn spawn(dir: &Path) -> Child {
    child_test("stops::child_process", &[(CHILD_ENV, "run".as_ref()), (DIR_ENV, dir.as_os_str())])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Child side: the whole plan with slow tasks on 2 cores, stopping on signals.
#[test]
#[ignore = "run by the signal tests in a child process"]
fn child_process() {
    let (Ok(_), Ok(dir)) = (std::env::var(CHILD_ENV), std::env::var(DIR_ENV)) else { return };
    let dir = PathBuf::from(dir);
    let plan = pipeline::load(&Scratch::at(&dir), None).unwrap();
    let r = StandIn { sleep_ms: 400, ..Default::default() };
    let s = execute(&plan, &r, &ExecOptions { stop_on_signal: true, ..opts(2) }).unwrap();
    panic!("the run was not stopped by the signal: {}", s.render());
}

/// The staging directories in the cache's tmp/.
fn staging(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir.join("cache/tmp"))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect()
}

/// Start a child run, wait until it has completed a few tasks and runs two, signal it.
fn interrupt_with(signal: i32) {
    let s = Scratch::new();
    let child = spawn(s.dir.path());
    let t0 = Instant::now();
    loop {
        let entries =
            std::fs::read_dir(s.dir.path().join("cache/entries")).map(|d| d.count()).unwrap_or(0);
        if entries >= 3 && staging(s.dir.path()).len() == 2 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "the child run did not get going");
        std::thread::sleep(Duration::from_millis(5));
    }
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(128 + signal), "{err}");
    // It stopped tasks that were still running (the executor notices within 250 ms; each
    // task takes 400 ms), without waiting for them.
    assert!(
        err.contains("interrupted by")
            && err.contains("running task(s) (")
            && err.contains("rerun the same command to resume"),
        "{err}"
    );
    assert!(staging(s.dir.path()).is_empty(), "staging left: {:?}", staging(s.dir.path()));
    let cache = s.cache();
    let rep = cache.verify().unwrap();
    assert!(rep.damaged.is_empty(), "{rep:?}");
    let finished = cache.keys().unwrap();

    // The rerun does the rest and nothing twice.
    let sum = execute(&s.plan(None), &StandIn::default(), &opts(2)).unwrap();
    assert_eq!(sum.exit_code(), 0);
    for t in &sum.tasks {
        let done_before = finished.contains(t.key.as_ref().unwrap());
        assert_eq!(
            matches!(t.outcome, Outcome::Ran { .. }),
            !done_before,
            "{}: {:?}",
            t.name,
            t.outcome
        );
    }
    assert_eq!(finished.len() + sum.executed().len(), 25);
}

#[test]
fn ctrl_c_stops_the_running_tasks_removes_their_staging_and_the_rerun_resumes() {
    interrupt_with(libc::SIGINT);
}

#[test]
fn sigterm_stops_the_run_alike_with_exit_code_143() {
    interrupt_with(libc::SIGTERM);
}
