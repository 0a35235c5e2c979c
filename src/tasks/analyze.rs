//! The analysis task kinds: `analyze` (structure of one packing) and `analyze_shear`
//! (observables along a shear history: G, loop areas, yield).
//!
//! Outputs: `analysis.json` (the `analysis::Analysis` of the packing, its documented serde
//! form) and `shear_analysis.json` (`"jamflow.shear_analysis/2"`, below). Units: Y = 1,
//! V_p = 1; strains dimensionless (tensor components, ε_xy = γ_xy / 2), stresses in Y.

use std::path::Path;

use anyhow::{anyhow, Context, Result};
use nalgebra::Matrix3;
use serde_json::{json, Value};

use pipeline::study::{Analysis as AnalysisSpec, ShearSchedule};
use pipeline::task::AnalyzeShearParams;
use pipeline::{InputArtifact, TaskSpec};

use super::records::{self, ShearFile};
use super::util::{read_packing, write_json};

/// The analysis crate's settings from a study's analysis block: the face-face threshold
/// θ_ff (degrees), g(r) on `rdf_bins` bins over [0, rdf_r_max] R_min with T integrated over
/// [1, rdf_r_max] R_min, a fixed KDE bandwidth (degrees), and the random-orientation S2
/// baseline on or off. T is read from a histogram of its own, of the analysis crate's
/// `T_BIN_WIDTH` (0.1 R_min, chosen against T's noise floor: `analysis::rdf`), not from the
/// `rdf_bins` that resolve the plotted g(r).
pub fn settings(a: &AnalysisSpec) -> analysis::Settings {
    let mut s = analysis::Settings::default();
    s.contacts.face_face_deg = a.theta_ff_deg;
    s.rdf.r_max = a.rdf_r_max;
    s.rdf.bin_width = a.rdf_r_max / a.rdf_bins.max(1) as f64;
    s.rdf.t_range = [1.0, a.rdf_r_max];
    s.theta_pdf.bandwidth = analysis::kde::Bandwidth::Fixed(a.kde_bandwidth_deg);
    if !a.random_baseline {
        s.nematic.baseline_draws = 0;
    }
    s
}

/// `analyze`: every observable of the input packing.
pub fn analyze(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let p: pipeline::task::AnalyzeParams = task.params_as()?;
    let input = inputs.first().ok_or_else(|| anyhow!("analyze needs a packing as input"))?;
    let packing = read_packing(&input.file("packing.xyz"))?;
    let a = analysis::adapt::analyze_packing(&packing, None, &settings(&p.analysis))
        .context("analysing")?;
    write_json(&out.join("analysis.json"), &serde_json::to_value(&a)?)
}

/// G is the slope dΔτ_xy/dε_xy over the first `MODULUS_FRACTION` of the loading branch (at
/// least its first two samples, and none from the first unstable step on): the nearly
/// linear start. Dimensionless.
pub const MODULUS_FRACTION: f64 = 0.25;

/// Number of samples (from t = 0) of the loading branch: a quarter period (Δτ rising to its
/// amplitude) of an oscillatory schedule, the way up of a ramp (`up` samples: it ends early
/// at yield).
fn loading_len(s: &ShearSchedule, up: usize) -> usize {
    match *s {
        ShearSchedule::Oscillatory { steps_per_period, .. } => steps_per_period as usize / 4 + 1,
        ShearSchedule::Ramp { .. } => up,
    }
}

/// Samples per closed loop (one period) of an oscillatory schedule, `None` for a ramp.
fn loop_len(s: &ShearSchedule) -> Option<usize> {
    match *s {
        ShearSchedule::Oscillatory { steps_per_period, .. } => Some(steps_per_period as usize),
        ShearSchedule::Ramp { .. } => None,
    }
}

/// The yield of a history as `shear_analysis.json` records it: the bracket (over p_ext) and
/// why the first unstable step was unstable (`not_converged`: the minimizer stopped
/// otherwise than converged; `strain_jump`: it converged after a strain jump beyond the shear
/// task's threshold).
fn yield_json(b: &analysis::mechanics::YieldBracket, rows: &[Value], p_ext: f64) -> Value {
    let row = &rows[b.index];
    let reason = if row["status"] == "converged" { "strain_jump" } else { "not_converged" };
    json!({
        "index": b.index,
        "t": row["t"],
        "reason": reason,
        "strain_jump": row["strain_jump"],
        "last_stable_over_p": b.last_stable / p_ext,
        "first_unstable_over_p": b.first_unstable / p_ext,
        "bracketed": b.first_unstable > b.last_stable,
    })
}

/// `analyze_shear`: per step the strain, measured σ_int,xy, φ, Z, Z_ff and S2 (analysis of the
/// step's packing with the jammed cell as reference) and the shear task's verdict (stable,
/// strain jump); G, the yield bracket (`analysis::mechanics::yield_bracket` over the steps the
/// shear task judged) and, for oscillatory schedules, the hysteresis of each full cycle
/// (t = 1 .. n, n+1 .. 2n, …). Sign convention: stresses are compression positive and strains
/// extension positive, so the response to Δτ_xy is read on −ε_xy: G = dΔτ_xy / d(−ε_xy)
/// (> 0 for a stable solid, units of Y) and W = ∮ Δτ_xy d(−ε_xy) (units of Y;
/// `analysis::mechanics` with x = −ε_xy). The table keeps ε_xy itself.
/// Inputs: the jammed packing, then every segment in order.
pub fn analyze_shear(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let p: AnalyzeShearParams = task.params_as()?;
    let settings = settings(&p.analysis);
    let mut rows = Vec::new();
    // eps_xy holds the response −ε_xy (see the doc above), dtau the applied Δτ_xy.
    let (mut eps_xy, mut dtau, mut stable) = (Vec::new(), Vec::new(), Vec::new());
    let mut up = 0;
    for (k, seg) in inputs.iter().skip(1).enumerate() {
        let sh: ShearFile = records::read(&seg.file("shear.json"))?;
        let h0 = Matrix3::from_fn(|r, c| sh.h0[r][c]);
        for st in &sh.steps {
            let t = st.t;
            let packing = read_packing(&seg.file(&format!("step_{t}.xyz")))?;
            let a = analysis::adapt::analyze_packing(&packing, Some(h0), &settings)
                .with_context(|| format!("analysing shear step {t}"))?;
            let e = st.strain[0][1];
            // Stresses are compression positive, strains extension positive: a positive
            // Δτ_xy shortens the xy diagonal, so the response is read on γ' = −ε_xy.
            let e_resp = -e;
            let d = st.dtau_xy;
            eps_xy.push(e_resp);
            dtau.push(d);
            stable.push(st.stable);
            up += usize::from(k == 0);
            rows.push(json!({
                "t": t,
                "pseudo_time": st.pseudo_time,
                "dtau_xy": d,
                "tau_xy": st.tau_xy,
                "eps_xy": e,
                "eps_v": st.eps_v,
                "sigma_int_xy": a.stress.as_ref().map(|s| s.symmetric[0][1]),
                "phi": a.phi,
                "z": a.contacts.z,
                "z_ff": a.contacts.z_ff,
                "s2": a.nematic.as_ref().map(|n| n.order.s2),
                "iterations": st.report.iterations,
                "status": st.report.status,
                "stable": st.stable,
                "strain_jump": st.strain_jump,
            }));
        }
    }
    let yielded = analysis::mechanics::yield_bracket(&dtau, &stable)?;
    let nload = loading_len(&p.schedule, up).min(eps_xy.len());
    let nfit = ((MODULUS_FRACTION * nload as f64).ceil() as usize)
        .max(2)
        .min(nload)
        .min(yielded.as_ref().map_or(usize::MAX, |b| b.index));
    let g = analysis::mechanics::shear_modulus(&eps_xy, &dtau, 0..nfit).ok();
    let loops = match loop_len(&p.schedule) {
        Some(n) if eps_xy.len() > n => {
            analysis::mechanics::loop_areas(&eps_xy[1..], &dtau[1..], n).unwrap_or_default()
        }
        _ => Vec::new(),
    };
    let v = json!({
        "schema": "jamflow.shear_analysis/2",
        "schedule": p.schedule.name(),
        "p_ext": p.p_ext,
        "steps": rows,
        "modulus": g,
        "modulus_samples": nfit,
        "yield": yielded.as_ref().map(|b| yield_json(b, &rows, p.p_ext)),
        "loops": loops,
    });
    write_json(&out.join("shear_analysis.json"), &v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn study_settings_map_onto_the_analysis() {
        let a = AnalysisSpec {
            theta_ff_deg: 2.0,
            rdf_bins: 200,
            rdf_r_max: 4.0,
            kde_bandwidth_deg: 0.5,
            random_baseline: false,
        };
        let s = settings(&a);
        assert_eq!(s.contacts.face_face_deg, 2.0);
        assert!((s.rdf.bin_width - 0.02).abs() < 1e-15);
        assert_eq!(s.rdf.t_range, [1.0, 4.0]);
        assert_eq!(s.nematic.baseline_draws, 0);
        assert_eq!(s.theta_pdf.bandwidth, analysis::kde::Bandwidth::Fixed(0.5));
    }
}
