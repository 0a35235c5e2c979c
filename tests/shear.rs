//! End-to-end test of the shear chain: oscillatory shear of 20 jammed grains through
//! `jamflow run`, and the sign convention of its response (src/tasks/analyze.rs,
//! `analyze_shear`): stresses are compression positive and strains extension positive, so
//! G = dΔτ_xy / d(−ε_xy) must come out positive for a jammed solid and the loop work
//! W = ∮ Δτ_xy d(−ε_xy) non-negative (a passive packing dissipates, it does not deliver work).
//! And yield: a ramp of 100 cubes past their yield stress stops loading at the first unstable
//! step, reports the bracket and unloads from there, while a small oscillation of the same
//! packing reports none.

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

/// `jamflow run` of the tiny pipeline with `study` feeding `figures` (lines of its figures
/// map), in a fresh directory, which is returned.
fn run_study(study: &str, figures: &str) -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("studies")).unwrap();
    std::fs::write(
        d.path().join("pipeline.yaml"),
        tiny_pipeline("tiny shear pipeline", figures, "", 2),
    )
    .unwrap();
    std::fs::write(d.path().join("studies/tiny.yaml"), study).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .current_dir(d.path())
        .args(["run", "--quiet", "-j", "2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    d
}

#[test]
fn shear_response_has_a_positive_modulus_and_dissipates() {
    let d = run_study(
        STUDY,
        "  fig4a: \"strain against pseudo-time\"\n  fig4b: \"Lissajous curves\"\n",
    );
    for f in ["figures/fig4a.svg", "figures/fig4b.svg", "data/shear_history.csv"] {
        assert!(d.path().join("reports").join(f).is_file(), "{f} missing");
    }

    // The aggregate's per-history summary (G, yield, loops) is in its cache entry: the
    // `shear.json` that is a list (a shear task's own `shear.json` is one history's steps).
    let mut summaries = Vec::new();
    for e in std::fs::read_dir(d.path().join("cache/entries")).unwrap() {
        let f = e.unwrap().path().join("out/shear.json");
        if f.is_file() {
            if let serde_json::Value::Array(v) =
                serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap()
            {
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
        let span = eps.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - eps.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(amplitude > 0.0 && span > 0.0, "{shape}: {amplitude} {span}");
        for l in loops {
            let w = l["work"].as_f64().unwrap();
            assert!(
                w >= -1e-2 * amplitude * span,
                "{shape}: loop work {w} against the box {}",
                amplitude * span
            );
        }
        // G from the first two published rows of the table, by hand: the table keeps ε_xy
        // itself, so the response is −ε_xy (the modulus is fitted on the first two samples,
        // `modulus.n`).
        assert_eq!(s["modulus"]["n"].as_u64(), Some(2), "{s}");
        let mine: Vec<_> = rows.iter().filter(|r| r["shape"] == shape).collect();
        let f = |k: usize, c: &str| mine[k][c].parse::<f64>().unwrap();
        let by_hand = (f(1, "dtau_xy") - f(0, "dtau_xy")) / -(f(1, "eps_xy") - f(0, "eps_xy"));
        assert!(
            (by_hand / g - 1.0).abs() < 1e-8,
            "{shape}: G = {g} against {by_hand} from the table"
        );
        // And the measured stress follows the applied one, with the same sign.
        assert!(f(1, "sigma_int_xy") > 0.0 && f(1, "dtau_xy") > 0.0, "{shape}: {:?}", mine[1]);
    }
}

const YIELD_STUDY: &str = r#"name: tiny
description: a shear ramp of 100 cubes past yield, and a small stable oscillation of the same packing
shapes:
  - kind: cube
sizes: [100]
seeds: [1]
cells: [variable]
ladder: {p_jam: 1.0e-4, steps: []}
protocol: {phi_init: 0.001, lbfgs_memory: 120, max_iterations: 20000}
shear:
  - name: ramp
    kind: ramp
    max_over_p: 0.1
    steps: 20
  - name: osc
    kind: oscillatory
    amplitude_over_p: 5.0e-3
    period: 1.0
    steps_per_period: 8
    cycles: 1
figures: [fig6, fig4b, spheres]
"#;

/// Measured on this packing (100 cubes, seed 1, p = 1e-4, residuals 1e-3): the ramp's steps 1
/// and 2 (Δτ/p = 0.005, 0.010) respond elastically (strain jump 0.33 at step 2), step 3
/// (0.015) converges only after a plastic event (jump 5.6 elastic increments, ε_V = −2.3 %,
/// Z_ff 1.36 → 1.92); the oscillation of amplitude 0.005 p stays below it (jumps ≤ 0.1).
#[test]
fn a_cube_ramp_yields_and_unloads_from_the_bracket() {
    let d = run_study(YIELD_STUDY, "  fig6: \"ramp\"\n  fig4b: \"Lissajous curves\"\n");
    let data = d.path().join("reports/data");
    let summary = csv_rows(&data.join("shear_summary.csv"));
    let of = |protocol: &str| {
        summary
            .iter()
            .find(|r| r["protocol"] == protocol)
            .unwrap_or_else(|| panic!("no {protocol} row in {summary:?}"))
    };
    let num = |r: &std::collections::BTreeMap<String, String>, c: &str| {
        r[c].parse::<f64>().unwrap_or_else(|_| panic!("{c} = {:?}", r[c]))
    };

    let ramp = of("ramp");
    assert_eq!(
        (ramp["yielded"].as_str(), ramp["yield_reason"].as_str(), ramp["yield_step"].as_str()),
        ("true", "strain_jump", "3"),
        "{ramp:?}"
    );
    assert!(
        (num(ramp, "tau_y_last_stable_over_p") - 0.010).abs() < 1e-12
            && (num(ramp, "tau_y_first_unstable_over_p") - 0.015).abs() < 1e-12,
        "{ramp:?}"
    );
    assert_eq!(ramp["tau_y_bracketed"], "true");
    assert!(num(ramp, "yield_strain_jump") > 3.0, "{ramp:?}");
    // Up to t = 3, then down from there: t = 4, 5, 6 at 0.010, 0.005, 0 — not on to 0.1.
    assert_eq!(ramp["steps"], "7");
    assert!((num(ramp, "max_dtau_over_p") - 0.015).abs() < 1e-12);
    let rows: Vec<_> = csv_rows(&data.join("shear_history.csv"))
        .into_iter()
        .filter(|r| r["protocol"] == "ramp")
        .collect();
    let dtau: Vec<f64> = rows.iter().map(|r| num(r, "dtau_xy") / num(r, "p_ext")).collect();
    let want = [0.0, 0.005, 0.010, 0.015, 0.010, 0.005, 0.0];
    assert!(
        dtau.len() == want.len() && dtau.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12),
        "{dtau:?}"
    );
    let stable: Vec<&str> = rows.iter().map(|r| r["stable"].as_str()).collect();
    assert_eq!(&stable[..4], ["true", "true", "true", "false"]);
    assert!(num(&rows[2], "strain_jump") < 1.0, "{:?}", rows[2]);
    // The plastic event compacts the packing and adds face-face contacts (the paper's Sec. III.B).
    assert!(
        num(&rows[3], "eps_v") < -1e-2 && num(&rows[3], "z_ff") > num(&rows[2], "z_ff"),
        "{:?}",
        rows[3]
    );

    let osc = of("oscillatory");
    assert_eq!(
        (
            osc["yielded"].as_str(),
            osc["yield_step"].as_str(),
            osc["tau_y_last_stable_over_p"].as_str()
        ),
        ("false", "", ""),
        "{osc:?}"
    );
    assert_eq!(osc["steps"], "9");
    assert!(num(osc, "modulus") > 0.0);

    let fig6 = std::fs::read_to_string(d.path().join("reports/figures/fig6.svg")).unwrap();
    assert!(fig6.contains("yield: τ_y/p_ext ∈ (0.0100, 0.0150]"), "the bracket on Fig. 6");
}
