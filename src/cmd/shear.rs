//! `jamflow shear IN.xyz --oscillatory A,STEPS_PER_PERIOD,CYCLES | --ramp MAX,STEPS_UP -o DIR`:
//! shear a jammed packing under stress control (paper Sec. III.A.2, III.B):
//! σ_ext,xy(t) = σ⁰_xy + Δτ_xy(t), other components held at their jammed values, all six cell
//! degrees of freedom active. Amplitudes are relative to the packing's pressure:
//! `A = Δτ_max / p` (oscillatory Δτ = A p sin(2π t / steps)), `MAX = Δτ_max / p` (ramp up in
//! STEPS_UP steps and back).
//!
//! Writes `DIR/shear.json` (`"schema": "jamflow.shear/1"`): σ⁰, h_0 and per step t, Δτ, ε (3x3,
//! relative to h_0), ε_V, σ_int, H, Z, iterations, status; and `DIR/final.xyz`.

use std::path::PathBuf;

use anyhow::Context;
use serde_json::json;

use super::jam::{
    mat_json, probe_output_dir, read_packing, relax_options, show, spinner, summary_json,
    write_atomic, write_packing, CommonArgs,
};
use super::BadInput;
use pipeline::resolve::{MAX_CYCLES, MAX_SHEAR_STEPS, MIN_STEPS_PER_PERIOD};
use sim::minimize::Progress;
use sim::protocol::Schedule;

/// Arguments of `jamflow shear`.
#[derive(clap::Args)]
pub struct Args {
    /// Input packing (extended XYZ), jammed.
    pub input: PathBuf,
    /// Oscillatory schedule: AMPLITUDE/p, STEPS_PER_PERIOD, CYCLES (e.g. 5e-4,20,2).
    #[arg(long, value_delimiter = ',', num_args = 3, conflicts_with = "ramp", required_unless_present = "ramp", value_parser = super::finite)]
    pub oscillatory: Option<Vec<f64>>,
    /// Ramp schedule: MAX/p, STEPS_UP (e.g. 0.05,25): up to MAX and back to 0.
    #[arg(long, value_delimiter = ',', num_args = 2, value_parser = super::finite)]
    pub ramp: Option<Vec<f64>>,
    /// Minimizer: lbfgs, lbfgs-nopre, fire, cg.
    #[arg(long, default_value = "lbfgs")]
    pub method: String,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Output directory.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// A whole number in `min..=max` (the pipeline's limits: `pipeline::resolve::MAX_SHEAR_STEPS`,
/// `MAX_CYCLES`).
fn count(v: f64, what: &str, min: u64, max: u64) -> anyhow::Result<usize> {
    if v.fract() == 0.0 && v >= min as f64 && v <= max as f64 {
        Ok(v as usize)
    } else {
        Err(anyhow::Error::new(BadInput(format!(
            "{what} must be a whole number in {min}..={max}, got {v}"
        ))))
    }
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<i32> {
    let p = read_packing(&args.input)?;
    let ev =
        packing::evaluate(&p).with_context(|| format!("evaluating {}", args.input.display()))?;
    let pressure = ev.p_int;
    if pressure.is_nan() || pressure <= 0.0 {
        return Err(anyhow::Error::new(BadInput(format!(
            "{} is not jammed (p_int = {pressure})",
            args.input.display()
        ))));
    }
    let schedule = match (&args.oscillatory, &args.ramp) {
        (Some(o), None) => Schedule::Oscillatory {
            amplitude: o[0] * pressure,
            steps_per_period: count(
                o[1],
                "--oscillatory STEPS_PER_PERIOD",
                MIN_STEPS_PER_PERIOD,
                MAX_SHEAR_STEPS,
            )?,
            cycles: count(o[2], "--oscillatory CYCLES", 1, MAX_CYCLES)?,
        },
        (None, Some(r)) => Schedule::Ramp {
            max: r[0] * pressure,
            steps_up: count(r[1], "--ramp STEPS_UP", 1, MAX_SHEAR_STEPS)?,
        },
        _ => {
            return Err(anyhow::Error::new(BadInput(
                "give exactly one of --oscillatory and --ramp".into(),
            )))
        }
    };
    schedule.values().map_err(|e| anyhow::Error::new(BadInput(e.to_string())))?;
    let opts = relax_options(&args.method, &args.common)?;
    probe_output_dir("-o", &args.output)?;
    let pb = spinner(args.common.quiet, format!("shear N={}", p.n()));
    let mut mon = |pr: &Progress<'_>| {
        show(&pb, pr);
        true
    };
    let history = sim::protocol::shear(p, &schedule, &opts, Some(&mut mon), |step| {
        pb.println(format!(
            "t {:>4}: Δτ/p {:+.3e} ε_xy {:+.4e} ε_V {:+.4e} Z {:.3} ({} in {} it)",
            step.t,
            step.dtau / pressure,
            step.strain[(0, 1)],
            step.volumetric_strain,
            step.summary.z,
            step.report.status.as_str(),
            step.report.iterations
        ));
    })
    .context("shearing")?;
    pb.finish_and_clear();
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("creating {}", args.output.display()))?;
    write_packing(&args.output.join("final.xyz"), &history.packing)?;
    let steps: Vec<_> = history
        .steps
        .iter()
        .map(|s| {
            json!({
                "t": s.t, "dtau": s.dtau, "dtau_over_p": s.dtau / pressure, "strain": mat_json(&s.strain),
                "volumetric_strain": s.volumetric_strain, "summary": summary_json(&s.summary),
                "status": s.report.status.as_str(), "iterations": s.report.iterations, "evaluations": s.report.evaluations,
                "wall_seconds": s.report.wall_seconds,
            })
        })
        .collect();
    let all_ok = history.steps.iter().all(|s| s.report.status == sim::minimize::Status::Converged);
    let out = json!({
        "schema": "jamflow.shear/1",
        "code_version": env!("CARGO_PKG_VERSION"),
        "input": args.input.display().to_string(),
        "schedule": match schedule {
            Schedule::Oscillatory { amplitude, steps_per_period, cycles } =>
                json!({ "kind": "oscillatory", "amplitude": amplitude, "steps_per_period": steps_per_period, "cycles": cycles }),
            Schedule::Ramp { max, steps_up } => json!({ "kind": "ramp", "max": max, "steps_up": steps_up }),
        },
        "pressure": pressure,
        "sigma0": mat_json(&history.sigma0),
        "h0": mat_json(&history.h0),
        "steps": steps,
        "all_converged": all_ok,
    });
    let path = args.output.join("shear.json");
    write_atomic(&path, &serde_json::to_string_pretty(&out)?)?;
    eprintln!(
        "shear: {} steps ({}); wrote {}",
        history.steps.len(),
        if all_ok { "all converged" } else { "some did not converge" },
        path.display()
    );
    Ok(if args.common.strict && !all_ok { 1 } else { 0 })
}
