//! End-to-end tests of `jamflow run` on a tiny study in a temporary directory: spheres and
//! tetrahedra with N = 20, one short ladder, the analysis, one table set and two figures.

mod common;

use std::process::Command;

use common::{jamflow, text, tiny_setup as setup, TINY_STUDY as STUDY};

use report::result_tables::PackingRow;
use report::Table;

#[test]
fn tiny_study_runs_end_to_end_then_is_cached() {
    let d = setup();
    // A zero time budget starts nothing: every task deferred, exit code 3, and a bad duration
    // is bad input (exit 2).
    let none = jamflow(d.path(), &["run", "--quiet", "--stop-after", "0s"]);
    assert_eq!(none.status.code(), Some(3), "{}", text(&none));
    assert!(text(&none).contains("time budget reached"), "{}", text(&none));
    let bad = jamflow(d.path(), &["run", "--stop-after", "soon"]);
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    let first = jamflow(d.path(), &["run", "--quiet", "-j", "2"]);
    assert_eq!(first.status.code(), Some(0), "{}", text(&first));
    let summary = String::from_utf8_lossy(&first.stdout).to_string();
    assert!(summary.contains(" 0 failed"), "{summary}");

    for f in [
        "figures/fig2b.svg",
        "figures/fig_spheres.svg",
        "data/packings.csv",
        "data/packings.parquet",
        "data/ladder.parquet",
        "data/rdf.csv",
        "data/README.md",
    ] {
        let p = d.path().join("reports").join(f);
        assert!(p.is_file(), "{} missing\n{}", p.display(), text(&first));
    }
    let svg = std::fs::read_to_string(d.path().join("reports/figures/fig2b.svg")).unwrap();
    assert!(svg.starts_with("<svg") || svg.contains("<svg"), "not an SVG");

    // The Parquet table reads back: 2 shapes x 3 pressures, φ_J fitted for each realization.
    let t = Table::read_parquet(&PackingRow::SPEC, &d.path().join("reports/data/packings.parquet"))
        .unwrap();
    assert_eq!(t.len(), 6, "{t:?}");
    let phi_j = match t.column("phi_j").unwrap() {
        report::ColumnData::F64(v) => v.clone(),
        other => panic!("phi_j is {other:?}"),
    };
    assert!(phi_j.iter().all(|p| matches!(p, Some(x) if (0.3..0.9).contains(x))), "{phi_j:?}");
    // Which rungs entered each fit: a count (2 or 3 of the 3-step ladder) and that many
    // pressures, listed.
    let (count, used) =
        (t.column("phi_j_rungs_used").unwrap(), t.column("phi_j_pressures_used").unwrap());
    for i in 0..6 {
        let report::Value::U64(k) = count.get(i) else { panic!("row {i}: {count:?}") };
        assert!((2..=3).contains(&k), "row {i}: {k} rungs");
        assert!(
            matches!(used.get(i), report::Value::Str(s) if s.split(';').count() == k as usize),
            "row {i}: {used:?}"
        );
    }
    let t_order = match t.column("t_order").unwrap() {
        report::ColumnData::F64(v) => v.iter().filter(|x| x.is_some()).count(),
        _ => 0,
    };
    assert_eq!(t_order, 2, "one analysed (jammed) packing per realization");
    let csv_before = std::fs::read(d.path().join("reports/data/packings.csv")).unwrap();

    // A zero time budget on a complete cache starts nothing and has nothing left: exit 0.
    let budget = jamflow(d.path(), &["run", "--quiet", "--stop-after", "0s"]);
    assert_eq!(budget.status.code(), Some(0), "{}", text(&budget));

    // Second run: nothing executes, the outputs are the same bytes.
    let second = jamflow(d.path(), &["run", "--quiet"]);
    assert_eq!(second.status.code(), Some(0), "{}", text(&second));
    let s = String::from_utf8_lossy(&second.stdout);
    assert!(s.starts_with("0 ran"), "{s}");
    assert_eq!(std::fs::read(d.path().join("reports/data/packings.csv")).unwrap(), csv_before);

    // export writes one format with the dictionary.
    let ex = jamflow(d.path(), &["export", "--format", "csv", "out"]);
    assert_eq!(ex.status.code(), Some(0), "{}", text(&ex));
    assert!(
        d.path().join("out/packings.csv").is_file() && d.path().join("out/README.md").is_file()
    );
    assert!(!d.path().join("out/packings.parquet").exists());

    // plan lists the cached tasks; dag writes Graphviz.
    let plan = jamflow(d.path(), &["plan"]);
    assert_eq!(plan.status.code(), Some(0), "{}", text(&plan));
    let dot = jamflow(d.path(), &["dag", "--dot"]);
    assert_eq!(dot.status.code(), Some(0), "{}", text(&dot));
    assert!(String::from_utf8_lossy(&dot.stdout).contains("digraph"));
    let v = jamflow(d.path(), &["cache", "verify"]);
    assert_eq!(v.status.code(), Some(0), "{}", text(&v));
}

#[test]
fn check_reports_bad_yaml_with_file_and_line_and_exits_2() {
    let d = setup();
    let ok = jamflow(d.path(), &["check"]);
    assert_eq!(ok.status.code(), Some(0), "{}", text(&ok));
    // An unknown key on line 10 of the study.
    std::fs::write(d.path().join("studies/tiny.yaml"), format!("{STUDY}seedz: [1]\n")).unwrap();
    let bad = jamflow(d.path(), &["check"]);
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("tiny.yaml:10"), "{err}");
    assert!(err.contains("seedz"), "{err}");
    // A run on it is bad input too, and runs nothing.
    let run = jamflow(d.path(), &["run", "--quiet"]);
    assert_eq!(run.status.code(), Some(2), "{}", text(&run));
    assert!(!d.path().join("reports").exists());
}

#[test]
fn jamflow_cache_dir_replaces_the_pipeline_cache_dir() {
    let d = setup();
    let elsewhere = d.path().join("scratch/cache");
    let o = Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .current_dir(d.path())
        .env("JAMFLOW_CACHE_DIR", &elsewhere)
        .args(["plan"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains(&format!("cache {}", elsewhere.display())), "{out}");
    assert!(elsewhere.is_dir(), "the cache was opened where the variable says");
    assert!(!d.path().join("cache").exists(), "the pipeline's own cache_dir is not touched");
}
