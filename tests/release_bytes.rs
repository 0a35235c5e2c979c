//! The release is byte-reproducible: the same code and study, run from two empty caches (so
//! every task runs twice and records other times), give the same bytes for every table, the
//! data dictionary, every figure and REPORT.md; only the `timings` table differs.

mod common;

use std::path::Path;

use common::{jamflow, text, tiny_setup as setup};

/// Every file below `dir`, as paths relative to it, sorted.
fn files(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn two_runs_from_empty_caches_differ_in_the_timings_table_only() {
    let (a, b) = (setup(), setup());
    for d in [&a, &b] {
        let o = jamflow(d.path(), &["run", "--quiet", "-j", "1"]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    }
    let (ra, rb) = (a.path().join("reports"), b.path().join("reports"));
    let names = files(&ra);
    assert_eq!(names, files(&rb));
    for f in [
        "REPORT.md",
        "data/packings.csv",
        "data/methods.parquet",
        "data/README.md",
        "figures/fig2b.svg",
        "data/timings.csv",
        "data/timings.parquet",
    ] {
        assert!(names.iter().any(|n| n == f), "{f} missing: {names:?}");
    }
    for f in names.iter().filter(|n| !n.starts_with("data/timings.")) {
        assert!(
            std::fs::read(ra.join(f)).unwrap() == std::fs::read(rb.join(f)).unwrap(),
            "{f} differs between the two runs"
        );
    }
    // The timings are the machine's: one row per task, and not the same twice.
    let (ta, tb) = (
        std::fs::read_to_string(ra.join("data/timings.csv")).unwrap(),
        std::fs::read_to_string(rb.join("data/timings.csv")).unwrap(),
    );
    assert_ne!(ta, tb, "two runs recorded identical times");
    // `check` prints "profile tiny: 1 studies, <n> tasks (...)".
    let check = jamflow(a.path(), &["check"]);
    let out = String::from_utf8_lossy(&check.stdout).to_string();
    let tasks: usize = out
        .split(" tasks (")
        .next()
        .and_then(|h| h.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{out}"));
    assert_eq!(ta.lines().count(), 1 + tasks, "a header and one row per task\n{ta}");
    assert!(ta.lines().next().unwrap() == "task,kind,cache_key,wall_s,cpu_s");
    // No other table carries a time.
    for t in ["packings", "ladder", "methods"] {
        let header = std::fs::read_to_string(ra.join(format!("data/{t}.csv"))).unwrap();
        assert!(!header.lines().next().unwrap().contains("cpu_s"), "{t}");
    }
}
