//! End-to-end test of the shear chain: oscillatory shear of 20 jammed grains through
//! `jamflow run`, and the sign convention of its response (src/tasks/analyze.rs,
//! `analyze_shear`): stresses are compression positive and strains extension positive, so
//! G = dΔτ_xy / d(−ε_xy) must come out positive for a jammed solid and the loop work
//! W = ∮ Δτ_xy d(−ε_xy) non-negative (a passive packing dissipates, it does not deliver work).

mod common;

use std::path::Path;
use std::process::Command;

use common::{text, tiny_pipeline};

const STUDY: &str = r#"name: tiny
description: oscillatory shear of 20 jammed tetrahedra and spheres
shapes:
  - kind: tetrahedron
  - kind: sphere
sizes: [20]
seeds: [1]
cells: [variable]
ladder: {steps: []}
shear:
  - name: osc
    kind: oscillatory
    amplitude_over_p: 1.0e-2
    period: 1.0
    steps_per_period: 8
    cycles: 1
figures: [fig4a, fig4b, spheres]
"#;

/// The rows of a published CSV table as maps from column name to text.
fn csv_rows(path: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines.map(|l| head.iter().cloned().zip(l.split(',').map(String::from)).collect()).collect()
}

#[test]
fn shear_response_has_a_positive_modulus_and_dissipates() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("studies")).unwrap();
    let figures = "  fig4a: \"strain against pseudo-time\"\n  fig4b: \"Lissajous curves\"\n";
    std::fs::write(d.path().join("pipeline.yaml"), tiny_pipeline("tiny shear pipeline", figures, "", 2)).unwrap();
    std::fs::write(d.path().join("studies/tiny.yaml"), STUDY).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_jamflow")).current_dir(d.path()).args(["run", "--quiet", "-j", "2"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    for f in ["figures/fig4a.svg", "figures/fig4b.svg", "data/shear_history.csv"] {
        assert!(d.path().join("reports").join(f).is_file(), "{f} missing");
    }

    // The aggregate's per-history summary (G, yield, loops) is in its cache entry: the
    // `shear.json` that is a list (a shear task's own `shear.json` is one history's steps).
    let mut summaries = Vec::new();
    for e in std::fs::read_dir(d.path().join("cache/entries")).unwrap() {
        let f = e.unwrap().path().join("out/shear.json");
        if f.is_file() {
            if let serde_json::Value::Array(v) = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap() {
                summaries.extend(v);
            }
        }
    }
    assert_eq!(summaries.len(), 2, "{summaries:?}");
    let rows = csv_rows(&d.path().join("reports/data/shear_history.csv"));
    for s in &summaries {
        let shape = s["shape"].as_str().unwrap();
        let g = s["modulus"]["slope"].as_f64().unwrap();
        assert!(g > 0.0, "{shape}: G = {g}");
        let loops = s["loops"].as_array().unwrap();
        assert_eq!(loops.len(), 1, "{shape}: one full cycle");
        // An elastic loop encloses no area: W is zero up to the steps' convergence noise
        // (stress residuals of 1e-3 of the increments), so "no negative dissipation" means
        // W ≥ −1e-2 of the loop's bounding box, max|Δτ_xy| · (max ε_xy − min ε_xy).
        let mine: Vec<_> = rows.iter().filter(|r| r["shape"] == shape).collect();
        let col = |c: &str| mine.iter().map(|r| r[c].parse::<f64>().unwrap()).collect::<Vec<f64>>();
        let (dtau, eps) = (col("dtau_xy"), col("eps_xy"));
        let amplitude = dtau.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let span = eps.iter().copied().fold(f64::NEG_INFINITY, f64::max) - eps.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(amplitude > 0.0 && span > 0.0, "{shape}: {amplitude} {span}");
        for l in loops {
            let w = l["work"].as_f64().unwrap();
            assert!(w >= -1e-2 * amplitude * span, "{shape}: loop work {w} against the box {}", amplitude * span);
        }
        // G from the first two published rows of the table, by hand: the table keeps ε_xy
        // itself, so the response is −ε_xy (the modulus is fitted on the first two samples,
        // `modulus.n`).
        assert_eq!(s["modulus"]["n"].as_u64(), Some(2), "{s}");
        let mine: Vec<_> = rows.iter().filter(|r| r["shape"] == shape).collect();
        let f = |k: usize, c: &str| mine[k][c].parse::<f64>().unwrap();
        let by_hand = (f(1, "dtau_xy") - f(0, "dtau_xy")) / -(f(1, "eps_xy") - f(0, "eps_xy"));
        assert!((by_hand / g - 1.0).abs() < 1e-8, "{shape}: G = {g} against {by_hand} from the table");
        // And the measured stress follows the applied one, with the same sign.
        assert!(f(1, "sigma_int_xy") > 0.0 && f(1, "dtau_xy") > 0.0, "{shape}: {:?}", mine[1]);
    }
}
