//! Killed runs and concurrent runs, with real processes: the test binary re-runs itself in a
//! child mode (`child_process`, ignored unless asked for).

use std::path::{Path, PathBuf};
use std::process::Child;

use pipeline::{execute, Outcome};

use crate::support::*;

const CHILD_ENV: &str = "PIPELINE_TEST_CHILD";
const DIR_ENV: &str = "PIPELINE_TEST_DIR";
const ABORT_AT: &str = "phi_j/tetrahedron/N8/seed2/variable";

fn spawn(mode: &str, dir: &Path) -> Child {
    child_test("crash::child_process", &[(CHILD_ENV, mode.as_ref()), (DIR_ENV, dir.as_os_str())])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

/// Child side: `abort` runs with -j1 and aborts the process inside one task;
/// `concurrent` runs the whole plan slowly with -j2, logging every task it executes.
#[test]
#[ignore = "run by the crash tests in a child process"]
fn child_process() {
    let (Ok(mode), Ok(dir)) = (std::env::var(CHILD_ENV), std::env::var(DIR_ENV)) else { return };
    let dir = PathBuf::from(dir);
    let plan = pipeline::load(&Scratch::at(&dir), None).unwrap();
    match mode.as_str() {
        "abort" => {
            let r = StandIn { abort_on: Some(ABORT_AT.into()), ..Default::default() };
            execute(&plan, &r, &opts(1)).unwrap();
            unreachable!("the runner aborts the process");
        }
        "concurrent" => {
            let r =
                StandIn { sleep_ms: 40, log: Some(dir.join("executed.log")), ..Default::default() };
            let s = execute(&plan, &r, &opts(2)).unwrap();
            assert_eq!(s.exit_code(), 0);
        }
        other => panic!("unknown child mode {other}"),
    }
}

#[test]
fn a_killed_run_leaves_no_corrupt_entry_and_finished_tasks_are_not_redone() {
    let s = Scratch::new();
    let status = spawn("abort", s.dir.path()).wait().unwrap();
    assert!(!status.success(), "the child should have aborted");
    let cache = s.cache();
    let rep = cache.verify().unwrap();
    assert!(rep.damaged.is_empty(), "{:?}", rep.damaged);
    assert!(rep.checked > 0, "some tasks finished before the abort");
    assert_eq!(rep.stale_staging, 1, "the aborted task's staging directory is left behind");
    let finished = cache.keys().unwrap();

    let sum = execute(&s.plan(None), &StandIn::default(), &opts(2)).unwrap();
    assert_eq!(sum.exit_code(), 0);
    for t in &sum.tasks {
        if matches!(t.outcome, Outcome::Ran { .. }) {
            assert!(
                !finished.contains(t.key.as_ref().unwrap()),
                "{} was finished before the kill but ran again",
                t.name
            );
        } else {
            assert!(
                finished.contains(t.key.as_ref().unwrap()),
                "{} is cached but was not finished",
                t.name
            );
        }
    }
    assert!(sum.executed().contains(&ABORT_AT));
    assert_eq!(finished.len() + sum.executed().len(), 25);
    let rep = cache.verify().unwrap();
    assert!(rep.damaged.is_empty() && rep.stale_staging == 0, "{rep:?}");
}

#[test]
fn two_concurrent_runs_on_one_cache_neither_corrupt_it_nor_duplicate_work() {
    let s = Scratch::new();
    let mut a = spawn("concurrent", s.dir.path());
    let mut b = spawn("concurrent", s.dir.path());
    assert!(a.wait().unwrap().success());
    assert!(b.wait().unwrap().success());
    let log = std::fs::read_to_string(s.dir.path().join("executed.log")).unwrap();
    let mut names: Vec<&str> = log.lines().collect();
    names.sort();
    let n = names.len();
    names.dedup();
    assert_eq!(n, names.len(), "some task ran twice: {log}");
    assert_eq!(n, 25);
    assert!(s.cache().verify().unwrap().damaged.is_empty());
    assert!(execute(&s.plan(None), &StandIn::default(), &opts(2)).unwrap().executed().is_empty());
}
