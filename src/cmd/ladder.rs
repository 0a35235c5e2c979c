//! `jamflow ladder IN.xyz --pressures P1,P2,... -o DIR`: continue a packing down a pressure
//! ladder (each rung starts from the previous one) and extrapolate φ_J as the intercept of φ
//! against the mean contact depth ⟨δ⟩ over the lowest `--fit-points` pressures (docs/design.md §3.8).
//!
//! Writes `DIR/step_K.xyz` per rung and `DIR/ladder.json` (`"schema": "jamflow.ladder/1"`):
//! per rung p_ext, φ, ⟨δ⟩, Z, U, H and the minimizer's report; the fit (φ_J, its standard
//! error, slope, R², RMS residual, the points used). The cell mode is the input packing's.

use std::cell::{Cell, RefCell};
use std::path::PathBuf;

use anyhow::Context;
use serde_json::json;

use super::jam::{
    probe_output_dir, read_packing, relax_options, report_json, show, spinner, summary_json,
    write_atomic, write_packing, CommonArgs,
};
use super::BadInput;
use sim::minimize::Progress;

/// Arguments of `jamflow ladder`.
#[derive(clap::Args)]
pub struct Args {
    /// Input packing (extended XYZ).
    pub input: PathBuf,
    /// Pressures in units of Y, comma separated, in the order to run (e.g. 1e-4,3e-5,1e-5,3e-6,1e-6).
    #[arg(long, value_delimiter = ',', required = true, value_parser = super::finite)]
    pub pressures: Vec<f64>,
    /// Number of lowest pressures the φ_J fit uses.
    #[arg(long, default_value_t = 4)]
    pub fit_points: usize,
    /// Minimizer: lbfgs, lbfgs-nopre, fire, cg.
    #[arg(long, default_value = "lbfgs")]
    pub method: String,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Output directory.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<i32> {
    let p = read_packing(&args.input)?;
    if let Some(bad) = args.pressures.iter().find(|p| !(p.is_finite() && **p > 0.0)) {
        return Err(anyhow::Error::new(BadInput(format!(
            "--pressures: {bad} is not a positive pressure"
        ))));
    }
    if args.fit_points < 2 {
        return Err(anyhow::Error::new(BadInput("--fit-points must be at least 2".into())));
    }
    let mut opts = relax_options(&args.method, &args.common)?;
    opts.enthalpy.mode = p.meta.cell_mode;
    probe_output_dir("-o", &args.output)?;
    // Each rung is written as it finishes: a failure at rung k keeps rungs 0..k.
    let written = Cell::new(0usize);
    let write_error = RefCell::new(None);
    let pb = spinner(args.common.quiet, format!("ladder N={}", p.n()));
    let mut mon = |pr: &Progress<'_>| {
        show(&pb, pr);
        true
    };
    let ladder =
        sim::protocol::ladder(p, &args.pressures, args.fit_points, &opts, Some(&mut mon), |step| {
            pb.println(format!(
                "p_ext {:.3e}: {} in {} it, φ {:.5}, ⟨δ⟩ {:.4e}, Z {:.3}",
                step.p_ext,
                step.report.status.as_str(),
                step.report.iterations,
                step.summary.phi,
                step.summary.mean_depth,
                step.summary.z
            ));
            let k = written.get();
            match write_packing(&args.output.join(format!("step_{k}.xyz")), &step.packing) {
                Ok(()) => written.set(k + 1),
                Err(e) => {
                    write_error.borrow_mut().get_or_insert(e);
                }
            }
        });
    pb.finish_and_clear();
    if let Some(e) = write_error.into_inner() {
        return Err(e.context(format!(
            "writing the ladder's rungs ({} written to {})",
            written.get(),
            args.output.display()
        )));
    }
    let ladder = ladder.with_context(|| {
        format!(
            "running the ladder ({} finished rungs written to {})",
            written.get(),
            args.output.display()
        )
    })?;
    let steps: Vec<_> = ladder
        .steps
        .iter()
        .map(|s| json!({ "p_ext": s.p_ext, "summary": summary_json(&s.summary), "report": report_json(&s.report) }))
        .collect();
    let fit = ladder.fit.as_ref().map(|f| {
        json!({ "phi_j": f.phi_j, "phi_j_stderr": f.phi_j_stderr, "slope": f.slope, "slope_stderr": f.slope_stderr,
                "r2": f.r2, "rms_residual": f.rms_residual, "n_points": f.n_points, "points": f.points })
    });
    let all_ok = ladder.steps.iter().all(|s| s.report.status == sim::minimize::Status::Converged);
    let out = json!({
        "schema": "jamflow.ladder/1",
        "code_version": env!("CARGO_PKG_VERSION"),
        "input": args.input.display().to_string(),
        "pressures": args.pressures,
        "fit_points": args.fit_points,
        "method": args.method,
        "steps": steps,
        "fit": fit,
        "all_converged": all_ok,
    });
    let path = args.output.join("ladder.json");
    write_atomic(&path, &serde_json::to_string_pretty(&out)?)?;
    match &ladder.fit {
        // Two points give the line but no error estimate (NaN standard error and R²).
        Some(f) if f.n_points < 3 => eprintln!(
            "ladder: φ_J = {:.5} (no error estimate from {} points); wrote {}",
            f.phi_j,
            f.n_points,
            path.display()
        ),
        Some(f) => eprintln!(
            "ladder: φ_J = {:.5} ± {:.5} (R² {:.4}, {} points); wrote {}",
            f.phi_j,
            f.phi_j_stderr,
            f.r2,
            f.n_points,
            path.display()
        ),
        None => eprintln!(
            "ladder: no φ_J fit (fewer than two rungs with contacts); wrote {}",
            path.display()
        ),
    }
    Ok(if args.common.strict && !all_ok { 1 } else { 0 })
}
