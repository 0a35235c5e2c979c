//! The `phi_j` task kind: the least-squares line φ = φ_J + b ⟨δ⟩ through a ladder's rungs
//! (sim's `fit_phi_j`). Output `phi_j.json` (`"jamflow.phi_j/2"`).

use std::path::Path;

use anyhow::Result;
use serde_json::json;

use pipeline::task::PhiJParams;
use pipeline::{InputArtifact, TaskSpec};

use super::util::{read_json, write_json};

/// Fewer accepted rungs than this in the fit mark φ_J as unreliable (two points give a line
/// but no error estimate).
pub const RELIABLE_POINTS: usize = 3;

/// `phi_j`: the least-squares line φ = φ_J + b ⟨δ⟩ through the input packings (the ladder's
/// `fit_points` lowest pressures) that have contacts and whose minimization ended in an
/// accepted state (converged or settled); a rung that hit its iteration cap or failed is listed
/// in `rungs` with `used: false` and left out of the fit. φ_J null when fewer than two rungs are
/// usable; `reliable` false when fewer than [`RELIABLE_POINTS`] entered the fit.
pub fn phi_j(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let p: PhiJParams = task.params_as()?;
    let mut points = Vec::new();
    let mut used = Vec::new();
    let mut rungs = Vec::new();
    for i in inputs {
        let st = read_json(&i.file("state.json"))?;
        let s = &st["summary"];
        let (depth, phi, nc) = (s["mean_depth"].as_f64(), s["phi"].as_f64(), s["n_contacts"].as_u64().unwrap_or(0));
        let status = st["report"]["status"].as_str().unwrap_or("").to_string();
        let accepted = status == "converged" || status == "settled";
        let usable = match (depth, phi) {
            (Some(d), Some(f)) if nc > 0 && accepted => {
                points.push((d, f));
                used.push(st["p_ext"].clone());
                true
            }
            _ => false,
        };
        rungs.push(json!({ "p_ext": st["p_ext"], "phi": phi, "mean_depth": depth, "status": status, "used": usable }));
    }
    let fit = sim::protocol::fit_phi_j(&points);
    let v = json!({
        "schema": "jamflow.phi_j/2",
        "pressures": p.pressures,
        "fit_points": p.fit_points,
        "pressures_used": used,
        "rungs": rungs,
        "reliable": fit.is_some() && points.len() >= RELIABLE_POINTS,
        "phi_j": fit.as_ref().map(|f| f.phi_j),
        "phi_j_stderr": fit.as_ref().map(|f| f.phi_j_stderr),
        "slope": fit.as_ref().map(|f| f.slope),
        "slope_stderr": fit.as_ref().map(|f| f.slope_stderr),
        "r2": fit.as_ref().map(|f| f.r2),
        "rms_residual": fit.as_ref().map(|f| f.rms_residual),
        "n_points": fit.as_ref().map(|f| f.n_points).unwrap_or(0),
        "points": points,
    });
    write_json(&out.join("phi_j.json"), &v)
}
