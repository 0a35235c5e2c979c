//! `jamflow jam`: jam N grains from a dilute random state (paper Sec. III) and write the
//! packing (extended XYZ) and a JSON report beside it (`OUT.json` for `-o OUT.xyz`).
//!
//! The report (`"schema": "jamflow.jam/1"`) holds the spec, the minimizer's status, criterion,
//! iterations, evaluations, residuals, wall and CPU time, the final observables (φ, p_int, Z,
//! ⟨δ⟩, U, H, τ_max, σ_int) and, with `--trace-every K`, the trace of φ, p_int/p_ext, H, U, Z, V
//! every K iterations (Fig. 1c). Units: Y = 1, V_p = 1; stresses in Y, compression positive.
//!
//! Exit codes: 0 when the run converged (or did not, without `--strict`: non-convergence is
//! data in the report), 1 with `--strict` when it did not converge, 2 for bad arguments.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use nalgebra::Matrix3;
use serde_json::{json, Value};

use super::BadInput;
use sim::minimize::{Criterion, Method, Progress, Report, Residuals};
use sim::protocol::{JamSpec, RelaxOptions, Summary};

/// Arguments of `jamflow jam`.
#[derive(clap::Args)]
pub struct Args {
    /// Grain shape: tetrahedron, cube, octahedral (with --s) or sphere.
    #[arg(long, default_value = "tetrahedron")]
    pub shape: String,
    /// Octahedral-family parameter s in [0, 1] (0 octahedron, 0.5 cuboctahedron, 1 cube).
    #[arg(long, value_parser = super::finite)]
    pub s: Option<f64>,
    /// Number of grains.
    #[arg(long, default_value_t = 400)]
    pub n: usize,
    /// Seed of the ChaCha8 RNG of the initial state.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// External pressure p_ext (units of Y).
    #[arg(long, default_value_t = 1e-4, value_parser = super::finite)]
    pub pressure: f64,
    /// Cell mode: variable (6 metric entries) or fixed (cubic shape, volume only).
    #[arg(long, default_value = "variable")]
    pub cell: String,
    /// Minimizer: lbfgs, lbfgs-nopre, fire, cg.
    #[arg(long, default_value = "lbfgs")]
    pub method: String,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Initial packing fraction.
    #[arg(long, default_value_t = 1e-3, value_parser = super::finite)]
    pub phi0: f64,
    /// Variable cell: fixed-shape precompression until p_int >= this fraction of p_ext (0: off).
    #[arg(long, default_value_t = 0.1, value_parser = super::finite)]
    pub precompress: f64,
    /// Output packing file (extended XYZ); the report goes to the same name with `.json`.
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

/// Options shared by jam, ladder and shear.
#[derive(clap::Args, Clone)]
pub struct CommonArgs {
    /// Tolerance of the force, torque, pressure and stress residuals (each relative to p_ext).
    #[arg(long, default_value_t = 1e-3, value_parser = super::finite)]
    pub tol: f64,
    /// Iteration cap of each minimization.
    #[arg(long, default_value_t = 200_000)]
    pub max_iterations: usize,
    /// Record the trace every K iterations (0: no trace).
    #[arg(long, default_value_t = 0)]
    pub trace_every: usize,
    /// Exit with code 1 if a minimization did not converge.
    #[arg(long)]
    pub strict: bool,
    /// No progress display.
    #[arg(long)]
    pub quiet: bool,
}

fn bad(msg: String) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg))
}

pub(crate) fn relax_options(method: &str, common: &CommonArgs) -> anyhow::Result<RelaxOptions> {
    let method = Method::from_name(method)
        .ok_or_else(|| bad(format!("unknown method {method:?} (lbfgs, lbfgs-nopre, fire, cg)")))?;
    if !(common.tol.is_finite() && common.tol > 0.0) {
        return Err(bad(format!("--tol {} must be > 0", common.tol)));
    }
    let t = common.tol;
    let criterion = Criterion {
        force: t,
        torque: t,
        pressure: t,
        stress: t,
        max_iterations: common.max_iterations,
        ..Criterion::default()
    };
    Ok(RelaxOptions {
        method,
        criterion,
        trace_every: common.trace_every,
        ..RelaxOptions::default()
    })
}

pub(crate) fn mat_json(m: &Matrix3<f64>) -> Value {
    json!((0..3).map(|r| (0..3).map(|c| m[(r, c)]).collect::<Vec<f64>>()).collect::<Vec<_>>())
}

fn residuals_json(r: &Residuals) -> Value {
    json!({ "gradient": r.gradient, "force": r.force, "torque": r.torque, "pressure": r.pressure, "stress": r.stress })
}

/// The minimizer's report as JSON (trace included when recorded).
pub(crate) fn report_json(r: &Report) -> Value {
    let c = &r.criterion;
    let trace = r.trace.as_ref().map(|t| {
        json!({
            "names": t.names,
            "iteration": t.rows.iter().map(|row| row.iteration).collect::<Vec<_>>(),
            "value": t.rows.iter().map(|row| row.value).collect::<Vec<_>>(),
            "observables": t.rows.iter().map(|row| row.observables.clone()).collect::<Vec<_>>(),
        })
    });
    json!({
        "method": r.method,
        "status": r.status.as_str(),
        "criterion": { "gradient": c.gradient, "force": c.force, "torque": c.torque, "pressure": c.pressure,
                       "stress": c.stress, "max_iterations": c.max_iterations, "max_evaluations": c.max_evaluations },
        "iterations": r.iterations,
        "evaluations": r.evaluations,
        "restarts": r.restarts,
        "rebases": r.rebases,
        "value": r.value,
        "residuals": residuals_json(&r.residuals),
        "wall_seconds": r.wall_seconds,
        "cpu_seconds": r.cpu_seconds,
        "trace": trace,
    })
}

/// A relaxed state's observables as JSON.
pub(crate) fn summary_json(s: &Summary) -> Value {
    json!({
        "phi": s.phi, "volume": s.volume, "p_ext": s.p_ext, "p_int": s.p_int,
        "p_int_over_p_ext": s.p_int / s.p_ext, "stress_sym": mat_json(&s.stress_sym),
        "stress_antisym_norm": s.stress_antisym_norm, "tau_max": s.tau_max, "energy": s.energy,
        "enthalpy": s.enthalpy, "n_contacts": s.n_contacts, "z": s.z, "mean_depth": s.mean_depth,
    })
}

/// A spinner showing iterations, φ and the largest residual; hidden with `quiet`.
pub(crate) fn spinner(quiet: bool, prefix: String) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new_spinner();
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {prefix} {msg}")
    {
        pb.set_style(style);
    }
    pb.set_prefix(prefix);
    pb.enable_steady_tick(Duration::from_millis(200));
    pb
}

/// Update the spinner from a minimizer's progress (every 20 iterations).
pub(crate) fn show(pb: &indicatif::ProgressBar, p: &Progress<'_>) {
    if !p.iteration.is_multiple_of(20) {
        return;
    }
    let r = &p.residuals;
    let worst =
        [r.force, r.torque, r.pressure, r.stress].iter().flatten().fold(0.0f64, |m, v| m.max(*v));
    let phi = p.observables.first().copied().unwrap_or(f64::NAN);
    pb.set_message(format!(
        "it {} φ {:.5} residual {:.2e} H {:.6e}",
        p.iteration, phi, worst, p.value
    ));
}

/// Create `dir`, then write and remove the file `probe` in it; errors name `flag` and `shown`.
fn probe_dir(flag: &str, shown: &Path, dir: &Path, probe: &Path) -> anyhow::Result<()> {
    let fail =
        |what: String, e: std::io::Error| bad(format!("{flag} {}: {what}: {e}", shown.display()));
    if dir.exists() && !dir.is_dir() {
        return Err(bad(format!(
            "{flag} {}: cannot create the directory {}: a file of that name exists",
            shown.display(),
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| fail(format!("cannot create the directory {}", dir.display()), e))?;
    std::fs::write(probe, b"")
        .map_err(|e| fail(format!("cannot write in {}", dir.display()), e))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Check before a long computation that the file `path` can be written (its directory is
/// created, a probe file written and removed beside it), so the result is not lost at the
/// end. The error names the flag and the path; it is bad input (exit code 2).
pub(crate) fn probe_output_file(flag: &str, path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        return Err(bad(format!(
            "{flag} {}: is a directory; expected a file name",
            path.display()
        )));
    }
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    probe_dir(flag, path, dir, &path.with_extension("probe.tmp"))
}

/// [`probe_output_file`] for an output directory (created if missing).
pub(crate) fn probe_output_dir(flag: &str, dir: &Path) -> anyhow::Result<()> {
    probe_dir(flag, dir, dir, &dir.join(".jamflow-probe.tmp"))
}

/// Write `text` to `path` atomically (temporary file then rename), creating parent directories.
pub(crate) fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("out")
    ));
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// Write a packing file, stamping the code version.
pub(crate) fn write_packing(path: &Path, p: &packing::Packing) -> anyhow::Result<()> {
    let mut p = p.clone();
    p.meta.code_version = env!("CARGO_PKG_VERSION").to_string();
    let text =
        packing::xyz::to_xyz(&p).with_context(|| format!("formatting {}", path.display()))?;
    write_atomic(path, &text)
}

/// Largest packing file read (bytes): 10^6 grains (the largest N) of about 250 bytes a line.
const MAX_PACKING_BYTES: u64 = 1 << 30;

/// Read a packing file (errors are bad input, naming the file): a regular file, so that a
/// FIFO or a device cannot make the command wait or read forever.
pub(crate) fn read_packing(path: &Path) -> anyhow::Result<packing::Packing> {
    let name = path.display().to_string();
    let text = pipeline::spec::read_regular_text(path, MAX_PACKING_BYTES)
        .map_err(|e| bad(format!("cannot read {name}: {e}")))?;
    packing::xyz::from_xyz(&text).map_err(|e| bad(format!("{name}: {e}")))
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<i32> {
    let shape = geom::ShapeKind::parse(&args.shape, args.s)
        .map_err(|e| bad(format!("--shape {}: {e}", args.shape)))?;
    let mode = packing::CellMode::from_name(&args.cell)
        .ok_or_else(|| bad(format!("--cell {:?}: expected variable or fixed", args.cell)))?;
    let opts = relax_options(&args.method, &args.common)?;
    let max_n = pipeline::resolve::MAX_GRAINS;
    if !(1..=max_n).contains(&(args.n as u64)) {
        return Err(bad(format!("--n {}: expected a number of grains from 1 to {max_n}", args.n)));
    }
    if !(args.pressure.is_finite() && args.pressure > 0.0) {
        return Err(bad(format!(
            "--pressure {}: expected a positive finite p_ext (units of Y)",
            args.pressure
        )));
    }
    if !(pipeline::resolve::MIN_PHI_INIT..0.5).contains(&args.phi0) {
        return Err(bad(format!(
            "--phi0 {}: expected an initial packing fraction in [{:e}, 0.5)",
            pipeline::error::show_f64(args.phi0),
            pipeline::resolve::MIN_PHI_INIT
        )));
    }
    if !(0.0..1.0).contains(&args.precompress) {
        return Err(bad(format!(
            "--precompress {}: expected a fraction of p_ext in [0, 1) (0: off)",
            args.precompress
        )));
    }
    let spec = JamSpec {
        shape,
        n: args.n,
        seed: args.seed,
        p_ext: args.pressure,
        mode,
        phi0: args.phi0,
        precompress: args.precompress,
        ..JamSpec::default()
    };
    // Validate the spec and the output location as input before the long run.
    sim::protocol::initial_state(&spec)
        .map_err(|e| bad(format!("--n {} --phi0 {}: {e}", args.n, args.phi0)))?;
    probe_output_file("-o", &args.output)?;
    let pb = spinner(args.common.quiet, format!("jam {} N={}", args.shape, args.n));
    let mut mon = |p: &Progress<'_>| {
        show(&pb, p);
        true
    };
    let jammed = sim::protocol::jam(&spec, &opts, Some(&mut mon)).context("jamming")?;
    pb.finish_and_clear();
    let r = &jammed.relaxed;
    write_packing(&args.output, &r.packing)?;
    let report = json!({
        "schema": "jamflow.jam/1",
        "code_version": env!("CARGO_PKG_VERSION"),
        "spec": { "shape": args.shape, "s": args.s, "n": args.n, "seed": args.seed, "p_ext": args.pressure,
                  "cell": mode.name(), "method": args.method, "phi0": args.phi0, "precompress": args.precompress, "tol": args.common.tol },
        "output": args.output.display().to_string(),
        "report": report_json(&r.report),
        "precompression": jammed.precompression.as_ref().map(report_json),
        "cell_freed": jammed.freed.as_ref().map(|f| json!({
            "iteration": f.iteration, "phi": f.phi, "z": f.z, "p_int_over_p_ext": f.p_int_over_p_ext, "reason": f.reason.as_str(),
        })),
        "summary": summary_json(&r.summary),
        "stats": { "evaluations": r.stats.evaluations, "list_builds": r.stats.list_builds, "grains_rebased": r.stats.grains_rebased },
    });
    let json_path = args.output.with_extension("json");
    write_atomic(&json_path, &serde_json::to_string_pretty(&report)?)?;
    let rep = &r.report;
    eprintln!(
        "jam: {} after {} iterations ({} evaluations, {:.1} s): φ = {:.5}, p_int/p_ext = {:.6}, Z = {:.3}; wrote {} and {}",
        rep.status.as_str(),
        rep.iterations,
        rep.evaluations,
        rep.wall_seconds,
        r.summary.phi,
        r.summary.p_int / r.summary.p_ext,
        r.summary.z,
        args.output.display(),
        json_path.display()
    );
    let ok = rep.status == sim::minimize::Status::Converged;
    Ok(if args.common.strict && !ok { 1 } else { 0 })
}
