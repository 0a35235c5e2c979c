//! End-to-end test of `jamflow bench overlap`: every shape pair and class is reported, in the
//! table and in the JSON. No timing is asserted (speed belongs in the benchmark itself).

use std::process::{Command, Output};

use serde_json::Value;

const PAIRS: [&str; 8] = [
    "tetra-tetra",
    "cube-cube",
    "s0.5-s0.5",
    "s0-s0",
    "s0.25-s0.25",
    "s0.75-s0.75",
    "sphere-sphere",
    "tetra-cube",
];
const METRICS: [&str; 3] = ["overlapping", "contact (δ < 1% reach)", "rejected"];

fn bench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .arg("bench")
        .args(args)
        .output()
        .expect("run jamflow")
}

/// Few pairs and no minimum timing time, so the run takes well under a second of kernel work.
const QUICK: [&str; 6] = ["overlap", "--repeats", "1", "--pairs", "16", "--seconds"];

#[test]
fn overlap_table_has_every_row() {
    let out = bench(&[&QUICK[..], &["0"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    for key in ["machine:", "load average", "== overlap", "median", "target", "status"] {
        assert!(text.contains(key), "missing `{key}` in\n{text}");
    }
    for pair in PAIRS {
        let lines: Vec<&str> =
            text.lines().filter(|l| l.starts_with(&format!("{pair} "))).collect();
        for m in METRICS {
            assert_eq!(lines.iter().filter(|l| l.contains(m)).count(), 1, "{pair} {m} in\n{text}");
        }
    }
    // The three targeted pairs and every rejection row carry a status; spheres cannot be
    // rejected (a sphere is its own bounding sphere), so theirs is n/a.
    let statuses =
        text.lines().filter(|l| l.contains("  met  ") || l.contains("  NOT MET  ")).count();
    assert_eq!(statuses, 3 + PAIRS.len() - 1, "{text}");
    assert!(
        text.lines().any(|l| l.starts_with("sphere-sphere ")
            && l.contains("rejected")
            && l.contains("n/a")),
        "{text}"
    );
}

#[test]
fn overlap_json_has_every_row_with_finite_medians() {
    let out = bench(&[&QUICK[..], &["0", "--json"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["schema"], "jamflow.bench/1");
    assert!(j["machine"]["nproc"].as_u64().unwrap() >= 1);
    assert!(j["machine"]["date"].as_str().unwrap().ends_with("UTC"));
    // The binary's own code fingerprints (the working directory's commit may be another one).
    for k in ["engine_fingerprint", "analysis_fingerprint"] {
        let fp = j["machine"][k].as_str().unwrap();
        assert!(fp.len() == 12 && fp.chars().all(|c| c.is_ascii_hexdigit()), "{k}: {fp}");
    }
    let rows = j["sections"]["overlap"]["rows"].as_array().unwrap();
    assert_eq!(rows.len(), PAIRS.len() * METRICS.len());
    for pair in PAIRS {
        for m in METRICS {
            let r = rows
                .iter()
                .find(|r| r["item"] == pair && r["metric"] == m)
                .unwrap_or_else(|| panic!("{pair} {m}"));
            assert_eq!(r["samples"], 1);
            assert_eq!(r["unit"], "ns");
            if pair == "sphere-sphere" && m == "rejected" {
                assert!(r["median"].is_null() && r["status"] == "n/a", "{r}");
                continue;
            }
            // Every other class of every pair was sampled, so its median is a positive number.
            assert!(r["median"].as_f64().is_some_and(|v| v > 0.0), "{pair} {m}: {r}");
        }
    }
    let tetra =
        rows.iter().find(|r| r["item"] == "tetra-tetra" && r["metric"] == "overlapping").unwrap();
    assert_eq!(tetra["target"], "<= 500");
    assert!(["met", "NOT MET"].contains(&tetra["status"].as_str().unwrap()));
}

#[test]
fn bad_arguments_exit_with_code_2() {
    let out = bench(&["overlap", "--repeats", "0"]);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let out = bench(&["overlap", "--threads", "0"]);
    assert_eq!(out.status.code(), Some(2));
}

/// `jamflow bench pipeline` on a small generated study: every row is reported, the cache is
/// complete, and `--write-only` writes a study `jamflow check` accepts. No timing is asserted.
#[test]
fn pipeline_bench_reports_every_row_and_writes_its_study() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let out = bench(&["pipeline", "--realizations", "10", "--repeats", "1", "--dir", d, "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = j["sections"]["pipeline"]["rows"].as_array().unwrap();
    for (item, metric) in [
        ("first run", "overhead per task"),
        ("tiny tasks", "overhead per task"),
        ("check", "wall"),
        ("plan (all cached)", "wall"),
        ("no-op run (all cached)", "wall"),
        ("no-op run (all cached)", "CPU"),
        ("cache", "files per entry"),
    ] {
        let r = rows
            .iter()
            .find(|r| r["item"] == item && r["metric"] == metric)
            .unwrap_or_else(|| panic!("{item} {metric}"));
        assert!(r["median"].as_f64().is_some_and(f64::is_finite), "{item} {metric}: {r}");
    }
    let files = rows.iter().find(|r| r["metric"] == "files per entry").unwrap();
    assert!(files["note"].as_str().unwrap().contains("74 entries"), "{files}");

    let w = tempfile::tempdir().unwrap();
    let out = bench(&[
        "pipeline",
        "--realizations",
        "20",
        "--write-only",
        "--dir",
        w.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let yaml = String::from_utf8(out.stdout).unwrap();
    let check = Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .args(["check", "--pipeline", yaml.trim()])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&check.stdout).contains("144 tasks"),
        "{}",
        String::from_utf8_lossy(&check.stdout)
    );
    let bad = bench(&[
        "pipeline",
        "--realizations",
        "15",
        "--write-only",
        "--dir",
        w.path().to_str().unwrap(),
    ]);
    assert_eq!(bad.status.code(), Some(2));
}
