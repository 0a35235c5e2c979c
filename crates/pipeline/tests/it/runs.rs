//! Incremental runs: what reruns after which change, failures, targets, threads.

use std::collections::BTreeMap;

use std::time::Duration;

use pipeline::{execute, ExecOptions, Outcome, State, TaskKind};

use crate::support::*;

const SEED1: &str = "tetrahedron/N8/seed1/variable";
const SEED2: &str = "tetrahedron/N8/seed2/variable";
const FIXED: &str = "tetrahedron/N8/seed1/fixed";

#[test]
fn second_run_executes_nothing_and_publishes_figures() {
    let s = Scratch::new();
    let plan = s.plan(None);
    assert_eq!(plan.tasks().len(), 25);
    let first = execute(&plan, &StandIn::default(), &opts(2)).unwrap();
    assert_eq!(first.executed().len(), 25, "{}", first.render());
    assert_eq!(first.exit_code(), 0);
    let second = execute(&plan, &StandIn::default(), &opts(2)).unwrap();
    assert!(second.executed().is_empty(), "{:?}", second.executed());
    assert!(second.tasks.iter().all(|t| t.outcome == Outcome::Cached));
    for f in ["order.svg", "phi.svg", "shear.svg"] {
        assert!(s.dir.path().join("reports/figures").join(f).is_file(), "{f} not published");
    }
    assert!(s.dir.path().join("reports/data/packings.csv").is_file());
    let e = plan.explain(&s.cache(), &StandIn::default(), &[]).unwrap();
    assert_eq!(e.counts().get(&State::Cached), Some(&25));
}

#[test]
fn changing_one_ladder_pressure_reruns_exactly_the_affected_tasks() {
    let s = Scratch::new();
    execute(&s.plan(None), &StandIn::default(), &opts(2)).unwrap();
    s.edit(
        "studies/tiny.yaml",
        "cells: [variable]",
        "cells: [variable]\nladder: {steps: [5.0e-5, 1.0e-5]}",
    );
    let plan = s.plan(None);

    // The plan says why, with old and new values, before anything runs.
    let e = plan.explain(&s.cache(), &StandIn::default(), &[]).unwrap();
    let relax2 = e.items.iter().find(|t| t.name == format!("relax/{SEED1}/step2")).unwrap();
    assert_eq!(relax2.state, State::Run);
    let why = relax2.reasons.iter().map(|r| r.render()).collect::<Vec<_>>().join(" | ");
    assert_eq!(why, "parameters changed: p_ext: 0.00002 -> 0.00001", "{}", e.render(true));
    let phij = e.items.iter().find(|t| t.name == format!("phi_j/{SEED1}")).unwrap();
    assert_eq!(phij.state, State::Run);
    assert_eq!(phij.reasons[0].render(), "parameters changed: pressures[2]: 0.00002 -> 0.00001");
    assert_eq!(e.state_of("aggregate/tiny"), Some(State::Waits));
    assert_eq!(e.state_of(&format!("relax/{SEED1}/step1")), Some(State::Cached));

    let sum = execute(&plan, &StandIn::default(), &opts(2)).unwrap();
    let mut expected = Vec::new();
    for pk in [SEED1, SEED2] {
        expected.push(format!("relax/{pk}/step2"));
        expected.push(format!("phi_j/{pk}"));
    }
    expected.extend(
        ["aggregate/tiny", "figure/order", "figure/phi", "tables", "report"].map(String::from),
    );
    assert_eq!(sorted(sum.executed()), sorted(&expected));
}

#[test]
fn changed_analysis_fingerprint_reruns_only_analysis_and_downstream() {
    let s = Scratch::new();
    execute(&s.plan(None), &StandIn::default(), &opts(2)).unwrap();
    let mut v2 = StandIn { analyze_version: 2, ..Default::default() };
    v2.fingerprints.insert(TaskKind::Analyze, "v2".into());
    let plan = s.plan(None);
    let e = plan.explain(&s.cache(), &v2, &[]).unwrap();
    let a = e.items.iter().find(|t| t.name == format!("analyze/{SEED1}/step0")).unwrap();
    assert_eq!(
        a.reasons.iter().map(|r| r.render()).collect::<Vec<_>>(),
        vec!["code changed: analyze fingerprint v1 -> v2"]
    );

    let sum = execute(&plan, &v2, &opts(2)).unwrap();
    let mut expected: Vec<String> =
        [SEED1, SEED2, FIXED].iter().map(|pk| format!("analyze/{pk}/step0")).collect();
    expected.extend(
        [
            "aggregate/tiny",
            "aggregate/tiny-shear",
            "figure/order",
            "figure/phi",
            "figure/shear",
            "tables",
            "report",
        ]
        .map(String::from),
    );
    assert_eq!(sorted(sum.executed()), sorted(&expected));
    for t in &sum.tasks {
        if matches!(
            t.kind,
            TaskKind::Jam
                | TaskKind::Relax
                | TaskKind::PhiJ
                | TaskKind::Shear
                | TaskKind::AnalyzeShear
        ) {
            assert_eq!(t.outcome, Outcome::Cached, "{}", t.name);
        }
    }
}

#[test]
fn early_cutoff_a_rerun_with_identical_output_invalidates_nothing() {
    let s = Scratch::new();
    execute(&s.plan(None), &StandIn::default(), &opts(2)).unwrap();
    // A refactor of the jam code: new fingerprint, same bytes out.
    let mut r = StandIn::default();
    r.fingerprints.insert(TaskKind::Jam, "v1-refactored".into());
    let plan = s.plan(None);
    let e = plan.explain(&s.cache(), &r, &[]).unwrap();
    assert_eq!(e.state_of(&format!("jam/{SEED1}")), Some(State::Run));
    assert_eq!(e.state_of(&format!("relax/{SEED1}/step1")), Some(State::Waits));
    let sum = execute(&plan, &r, &opts(2)).unwrap();
    assert_eq!(sorted(sum.executed()), sorted([SEED1, SEED2, FIXED].map(|pk| format!("jam/{pk}"))));
    assert_eq!(sum.tasks.iter().filter(|t| t.outcome == Outcome::Cached).count(), 22);
}

#[test]
fn a_failure_skips_its_dependents_only_and_a_rerun_finishes_the_rest() {
    let s = Scratch::new();
    let plan = s.plan(None);
    let bad = format!("relax/{SEED2}/step1");
    let r = StandIn { fail_on: Some(bad.clone()), ..Default::default() };
    let sum = execute(&plan, &r, &opts(2)).unwrap();
    assert_eq!(sum.exit_code(), 1);
    assert_eq!(sum.failures(), vec![(bad.as_str(), "stand-in failure: minimizer diverged")]);
    let skipped: Vec<&str> = sum
        .tasks
        .iter()
        .filter(|t| matches!(t.outcome, Outcome::Skipped { .. }))
        .map(|t| t.name.as_str())
        .collect();
    let expected = [
        format!("relax/{SEED2}/step2"),
        format!("phi_j/{SEED2}"),
        "aggregate/tiny".into(),
        "figure/order".into(),
        "figure/phi".into(),
        "tables".into(),
        "report".into(),
    ];
    assert_eq!(sorted(skipped), sorted(&expected));
    assert_eq!(sum.executed().len(), 25 - 1 - expected.len());
    let text = sum.render();
    assert!(
        text.contains(&format!("FAILED {bad}: stand-in failure: minimizer diverged"))
            && text.contains("7 dependent task(s) skipped"),
        "{text}"
    );

    let again = execute(&plan, &StandIn::default(), &opts(2)).unwrap();
    let mut rerun = expected.to_vec();
    rerun.push(bad);
    assert_eq!(sorted(again.executed()), sorted(&rerun));
    assert_eq!(again.exit_code(), 0);
}

#[test]
fn a_target_runs_only_what_it_needs() {
    let s = Scratch::new();
    let plan = s.plan(None);
    let o = pipeline::ExecOptions { targets: vec!["shear".into()], ..opts(2) };
    let sum = execute(&plan, &StandIn::default(), &o).unwrap();
    let mut expected = vec![
        format!("jam/{SEED1}"),
        format!("analyze/{SEED1}/step0"),
        format!("jam/{FIXED}"),
        format!("analyze/{FIXED}/step0"),
    ];
    for pk in [SEED1, FIXED] {
        expected.extend([
            format!("shear/{pk}/osc/cycle1"),
            format!("shear/{pk}/osc/cycle2"),
            format!("analyze_shear/{pk}/osc"),
        ]);
    }
    expected.extend(["aggregate/tiny-shear".to_string(), "figure/shear".to_string()]);
    assert_eq!(sorted(sum.executed()), sorted(&expected));
    assert!(sum
        .tasks
        .iter()
        .filter(|t| t.kind == TaskKind::Relax)
        .all(|t| t.outcome == Outcome::NotNeeded));
    let bad = pipeline::ExecOptions { targets: vec!["fig9".into()], ..opts(2) };
    let err = execute(&plan, &StandIn::default(), &bad).unwrap_err();
    assert!(err.is_bad_input() && err.to_string().contains("unknown target `fig9`"), "{err}");
}

#[test]
fn outputs_are_identical_whatever_the_number_of_jobs() {
    let mut hashes: Vec<BTreeMap<String, String>> = Vec::new();
    for jobs in [1, 2] {
        let s = Scratch::new();
        let sum = execute(&s.plan(Some("big")), &StandIn::default(), &opts(jobs)).unwrap();
        hashes.push(
            sum.tasks.iter().map(|t| (t.name.clone(), t.output_hash.clone().unwrap())).collect(),
        );
    }
    assert_eq!(hashes[0], hashes[1]);
}

#[test]
fn thread_demand_keeps_the_cores_within_jobs() {
    // Demand 2 on a 2-core budget: minimizations never overlap; analyses still may.
    let s = Scratch::new();
    s.edit("pipeline.yaml", "threads: 1", "threads: 2");
    let plan = s.plan(None);
    assert!(plan.tasks().iter().filter(|t| t.kind == TaskKind::Jam).all(|t| t.threads == 2));
    let r = StandIn { sleep_ms: 15, ..Default::default() };
    // Progress on (drawn only to a terminal): exercises the progress bookkeeping too.
    let o = pipeline::ExecOptions { progress: pipeline::ProgressMode::Always, ..opts(2) };
    execute(&plan, &r, &o).unwrap();
    assert_eq!(r.peak.load(std::sync::atomic::Ordering::SeqCst), 2);
    // And with demand 1 two tasks do run at once (so the bound above is not vacuous).
    let s = Scratch::new();
    let r = StandIn { sleep_ms: 15, ..Default::default() };
    execute(&s.plan(None), &r, &opts(2)).unwrap();
    assert_eq!(r.peak.load(std::sync::atomic::Ordering::SeqCst), 2);
    let s = Scratch::new();
    let r = StandIn { sleep_ms: 5, ..Default::default() };
    execute(&s.plan(None), &r, &opts(1)).unwrap();
    assert_eq!(r.peak.load(std::sync::atomic::Ordering::SeqCst), 1);
}

/// Each task runs on a rayon pool of exactly the threads granted to it: its demand, or all
/// `-j` when it runs alone. The cache records the CPU seconds of that pool beside the wall
/// seconds: a task that sleeps 60 ms costs almost no CPU.
#[test]
fn tasks_run_on_pools_of_their_demand_and_record_cpu_seconds() {
    let s = Scratch::new();
    let plan = s.plan(None);
    let r = StandIn { sleep_ms: 60, ..Default::default() };
    let sum = execute(&plan, &r, &opts(2)).unwrap();
    let pools = r.pools.lock().unwrap().clone();
    assert_eq!(pools.len(), plan.tasks().len());
    for (name, threads, granted, alone) in &pools {
        let t = plan.tasks().iter().find(|t| &t.name == name).unwrap();
        assert_eq!(threads, granted, "{name}");
        assert!(
            *granted == t.threads || (*alone && *granted == 2),
            "{name}: granted {granted}, demand {}, alone {alone}",
            t.threads
        );
    }
    assert!(pools.iter().any(|p| p.2 == 1), "{pools:?}");
    // A task that runs alone (here the only one needed) gets both cores.
    let alone = Scratch::new();
    let r1 = StandIn::default();
    let one = format!("jam/{SEED1}");
    let o = ExecOptions { targets: vec![one.clone()], ..opts(2) };
    execute(&alone.plan(None), &r1, &o).unwrap();
    assert_eq!(*r1.pools.lock().unwrap(), vec![(one, 2, 2, true)]);
    let cache = s.cache();
    for t in &sum.tasks {
        let Outcome::Ran { seconds, cpu_seconds } = t.outcome else {
            panic!("{} did not run", t.name)
        };
        let cpu = cpu_seconds.expect("CLOCK_THREAD_CPUTIME_ID on the test platforms");
        assert!(
            seconds >= 0.06 && cpu >= 0.0 && cpu < 0.5 * seconds,
            "{}: {seconds} s wall, {cpu} s CPU",
            t.name
        );
        // Read back through JSON (serde_json parses floats to within an ulp).
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        let m = cache.lookup(t.key.as_ref().unwrap()).unwrap();
        assert!(close(m.seconds, seconds) && close(m.task_seconds(), cpu), "{}: {m:?}", t.name);
        assert!(close(cache.slot(&t.name).unwrap().cpu_seconds.unwrap(), cpu), "{}", t.name);
    }
    assert!(sum.render().contains(" CPU s), "), "{}", sum.render());
}

/// Run the whole plan, then damage seed 2's jam output in the cache; its key.
fn run_and_damage_the_seed2_jam(s: &Scratch, plan: &pipeline::Plan) -> String {
    let sum = execute(plan, &StandIn::default(), &opts(2)).unwrap();
    let key = sum.get(&format!("jam/{SEED2}")).unwrap().key.clone().unwrap();
    let f = s.dir.path().join("cache/entries").join(&key).join("out/packing.json");
    std::fs::write(&f, b"{\"phi\": \"0.9\"}").unwrap();
    key
}

#[test]
fn a_damaged_entry_is_found_removed_and_rerun_with_early_cutoff() {
    let s = Scratch::new();
    let plan = s.plan(None);
    let key = run_and_damage_the_seed2_jam(&s, &plan);
    let cache = s.cache();
    let rep = cache.verify().unwrap();
    assert_eq!(rep.damaged.iter().map(|(k, _)| k.clone()).collect::<Vec<_>>(), vec![key.clone()]);
    let mut out = Vec::new();
    assert_eq!(pipeline::cli::cache_verify(&s.pipeline(), false, &mut out).unwrap(), 1);
    let text = String::from_utf8(out).unwrap();
    assert!(
        text.contains(&format!("DAMAGED {key}"))
            && text.contains("run `jamflow cache verify --fix`"),
        "{text}"
    );
    let mut out = Vec::new();
    assert_eq!(pipeline::cli::cache_verify(&s.pipeline(), true, &mut out).unwrap(), 0);
    let e = plan.explain(&cache, &StandIn::default(), &[]).unwrap();
    let item = e.items.iter().find(|t| t.name == format!("jam/{SEED2}")).unwrap();
    assert_eq!(item.reasons, vec![pipeline::Reason::EntryMissing]);
    let again = execute(&plan, &StandIn::default(), &opts(2)).unwrap();
    assert_eq!(again.executed(), vec![format!("jam/{SEED2}")]);
}

#[test]
fn gc_removes_what_no_profile_references() {
    let s = Scratch::new();
    execute(&s.plan(Some("big")), &StandIn::default(), &opts(2)).unwrap();
    execute(&s.plan(None), &StandIn::default(), &opts(2)).unwrap();
    let before = s.cache().keys().unwrap().len();
    // 25 tasks in `small`; `big` adds seed 3's five tasks and its own aggregate, figures,
    // tables and report.
    assert_eq!(before, 25 + 5 + 5);
    s.edit("studies/tiny.yaml", "seeds: [1, 2]", "seeds: [1, 2, 4]");
    s.edit("pipeline.yaml", "seeds: [1, 2, 3]", "seeds: [1, 2]");
    let mut out = Vec::new();
    pipeline::cli::cache_gc(&s.pipeline(), &StandIn::default(), false, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    // Now `big` is seeds 1, 2 (the old `small`) and `small` is seeds 1, 2, 4 (seed 4 not run):
    // seed 3's tasks and the old `big` aggregate, figures and tables go; the old `small` stays.
    assert!(text.starts_with("kept 25 entries; removed 10 entries"), "{text}");
    let again = execute(&s.plan(Some("big")), &StandIn::default(), &opts(2)).unwrap();
    assert!(again.executed().is_empty());
}

#[test]
fn golden_task_list_of_the_sample_study() {
    let s = Scratch::new();
    let got = s.plan(None).listing();
    let path = data_dir().join("good/expected-tasks.txt");
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(&path, &got).unwrap();
    }
    let want = std::fs::read_to_string(&path).unwrap_or_default();
    assert_eq!(got, want, "task list changed; new listing:\n{got}");
}

#[test]
fn dot_output_has_every_task_and_edge() {
    let s = Scratch::new();
    let plan = s.plan(None);
    let dot = plan.dot(None, &[]).unwrap();
    assert!(dot.starts_with("digraph jamflow {"));
    assert_eq!(dot.matches("[label=").count(), plan.tasks().len());
    let edges: usize = (0..plan.tasks().len()).map(|i| plan.deps(i).len()).sum();
    assert_eq!(dot.matches(" -> ").count(), edges);
    let only = plan.dot(None, &["phi".into()]).unwrap();
    assert!(!only.contains("shear/"));
}

/// `--stop-after`: past the budget nothing new starts, what is left is deferred (exit code 3),
/// running tasks finish and are cached, and the same command resumes without redoing them.
#[test]
fn time_budget_defers_the_rest_and_a_rerun_resumes() {
    let s = Scratch::new();
    let plan = s.plan(None);
    // A zero budget starts nothing.
    let none = execute(
        &plan,
        &StandIn::default(),
        &ExecOptions { stop_after: Some(Duration::ZERO), ..opts(2) },
    )
    .unwrap();
    assert!(none.executed().is_empty());
    assert_eq!(none.deferred(), 25);
    assert_eq!(none.exit_code(), 3);
    assert!(
        none.render().contains("time budget reached: 25 task(s) not started"),
        "{}",
        none.render()
    );

    // 100 ms tasks on 2 cores with a 250 ms budget: the first waves run, the rest waits.
    let slow = StandIn { sleep_ms: 100, ..StandIn::default() };
    let part = execute(
        &plan,
        &slow,
        &ExecOptions { stop_after: Some(Duration::from_millis(250)), ..opts(2) },
    )
    .unwrap();
    let ran = part.executed().len();
    assert!((2..25).contains(&ran), "{}", part.render());
    assert_eq!(ran + part.deferred(), 25, "{}", part.render());
    assert_eq!(part.exit_code(), 3);

    // The rerun does only the deferred tasks; a zero budget then finds everything cached (exit 0).
    let rest = execute(&plan, &StandIn::default(), &opts(2)).unwrap();
    assert_eq!(rest.executed().len(), 25 - ran, "{}", rest.render());
    assert_eq!(rest.exit_code(), 0);
    let after = execute(
        &plan,
        &StandIn::default(),
        &ExecOptions { stop_after: Some(Duration::ZERO), ..opts(2) },
    )
    .unwrap();
    assert_eq!(after.exit_code(), 0, "{}", after.render());
    assert!(after.tasks.iter().all(|t| t.outcome == Outcome::Cached));
}

#[test]
fn gc_keeps_the_entries_of_tasks_waiting_on_a_removed_upstream_entry() {
    let s = Scratch::new();
    let plan = s.plan(None);
    run_and_damage_the_seed2_jam(&s, &plan);
    let mut out = Vec::new();
    assert_eq!(pipeline::cli::cache_verify(&s.pipeline(), true, &mut out).unwrap(), 0);
    // Everything downstream of the removed jam waits: its entries are reused if the jam's
    // rerun gives the same output, so gc must not remove them.
    let e = plan.explain(&s.cache(), &StandIn::default(), &[]).unwrap();
    let waiting: Vec<&str> =
        e.items.iter().filter(|t| t.state == State::Waits).map(|t| t.name.as_str()).collect();
    assert!(waiting.len() >= 4, "{waiting:?}");
    let before = s.cache().keys().unwrap().len();
    let mut out = Vec::new();
    pipeline::cli::cache_gc(&s.pipeline(), &StandIn::default(), true, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert!(text.starts_with(&format!("kept {before} entries; would remove 0 entries")), "{text}");
    let mut out = Vec::new();
    pipeline::cli::cache_gc(&s.pipeline(), &StandIn::default(), false, &mut out).unwrap();
    assert_eq!(s.cache().keys().unwrap().len(), before);
    let again = execute(&plan, &StandIn::default(), &opts(2)).unwrap();
    assert_eq!(again.executed(), vec![format!("jam/{SEED2}")]);
}

#[test]
fn a_task_failing_on_a_damaged_input_entry_points_to_cache_verify() {
    let s = Scratch::new();
    let plan = s.plan(None);
    let key = run_and_damage_the_seed2_jam(&s, &plan);
    std::fs::write(
        s.dir.path().join("cache/entries").join(&key).join("out/packing.json"),
        b"{\"phi\": ",
    )
    .unwrap();
    // The first ladder step changes: the relaxations rerun from the (damaged) jam.
    s.edit("pipeline.yaml", "steps: [5.0e-5, 2.0e-5]", "steps: [4.0e-5, 2.0e-5]");
    let mut out = Vec::new();
    let code =
        pipeline::cli::run(&s.pipeline(), None, &StandIn::default(), &opts(2), false, &mut out)
            .unwrap();
    let text = String::from_utf8(out).unwrap();
    assert_eq!(code, 1, "{text}");
    assert!(text.contains(&key) && text.contains("jamflow cache verify --fix"), "{text}");
}
