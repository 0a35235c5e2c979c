//! `jamflow methods`: where the methods fail. Runs preconditioned and unpreconditioned L-BFGS,
//! FIRE 2.0 and nonlinear CG on the same jams and the same pressure ladder
//! ([`sim::compare`]: a jam from the common dilute state at the first pressure, then each lower
//! pressure both from the method's own packing, `chain`, and from the common L-BFGS packing,
//! `common`) and prints one row per run.
//!
//! Writes `DIR/methods.json` (`"schema": "jamflow.methods/1"`: the arguments, the machine, and
//! the rows) and `DIR/methods.csv` (the same rows), both rewritten after every finished row so
//! a long run can be read while it goes. With `--json` the rows go to stdout as JSON instead of
//! the table. Units: Y = 1, V_p = 1; pressures in Y; times in seconds; residuals relative to
//! p_ext (see `sim::minimize::Residuals`).
//!
//! Exit codes: 0 (non-convergence is data in the rows), 2 for bad arguments.

use std::fmt::Write as _;
use std::path::PathBuf;

use serde_json::{json, Value};

use super::jam::write_atomic;
use super::BadInput;
use sim::compare::{compare, validate, Caps, CompareSpec, MethodId, Row};

/// Arguments of `jamflow methods`.
#[derive(clap::Args)]
pub struct Args {
    /// Grain shapes, comma-separated: tetrahedron, cube, octahedral (with --s), sphere.
    #[arg(long, default_value = "tetrahedron")]
    pub shape: String,
    /// Octahedral-family parameter s in [0, 1].
    #[arg(long, value_parser = super::finite)]
    pub s: Option<f64>,
    /// Numbers of grains, comma-separated.
    #[arg(long, default_value = "100")]
    pub n: String,
    /// Seeds of the initial states, comma-separated.
    #[arg(long, default_value = "1,2")]
    pub seeds: String,
    /// Pressures (Y), comma-separated, strictly decreasing: jam at the first, then the ladder.
    #[arg(long, default_value = "1e-3,1e-4,1e-5,1e-6,1e-7")]
    pub pressures: String,
    /// Cell mode: variable or fixed.
    #[arg(long, default_value = "variable")]
    pub cell: String,
    /// Methods, comma-separated (lbfgs, lbfgs-nopre, fire, fire-nopre, cg, cg-nopre); lbfgs,
    /// the reference of the common starts, always runs.
    #[arg(long, default_value = "lbfgs,lbfgs-nopre,fire,cg")]
    pub methods: String,
    /// Scenarios, comma-separated: jam (every method from the dilute state at the first
    /// pressure), chain (down the ladder from each method's own packing; implies its jam),
    /// common (from the L-BFGS packing at the previous pressure). The L-BFGS jam always runs.
    #[arg(long, default_value = "jam,chain,common")]
    pub scenarios: String,
    /// Iteration cap of every ladder step, the same for every method.
    #[arg(long, default_value_t = 20_000)]
    pub cap: usize,
    /// Evaluation cap of every ladder step (default: twice --cap).
    #[arg(long)]
    pub eval_cap: Option<usize>,
    /// Iteration cap of every jam stage (default: --cap).
    #[arg(long)]
    pub jam_cap: Option<usize>,
    /// Evaluation cap of every jam stage (default: twice the jam cap).
    #[arg(long)]
    pub jam_eval_cap: Option<usize>,
    /// Tolerance of the force, torque, pressure and stress residuals (relative to p_ext).
    #[arg(long, default_value_t = 1e-3, value_parser = super::finite)]
    pub tol: f64,
    /// Print the rows as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// No per-row progress lines on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Output directory (methods.json, methods.csv).
    #[arg(short = 'o', long = "output")]
    pub output: PathBuf,
}

fn bad(msg: String) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg))
}

fn list<T: std::str::FromStr>(flag: &str, text: &str) -> anyhow::Result<Vec<T>> {
    let items: Result<Vec<T>, _> = text
        .split(',')
        .map(|t| t.trim())
        .filter(|t| !t.is_empty())
        .map(|t| t.parse::<T>())
        .collect();
    match items {
        Ok(v) if !v.is_empty() => Ok(v),
        _ => Err(bad(format!("{flag} {text:?}: expected a comma-separated list"))),
    }
}

fn opt(v: Option<f64>) -> Value {
    v.filter(|x| x.is_finite()).map_or(Value::Null, |x| json!(x))
}

fn finite(x: f64) -> Value {
    opt(Some(x))
}

/// One row as JSON (non-finite numbers become null).
pub(crate) fn row_json(r: &Row) -> Value {
    let res = &r.residuals;
    json!({
        "method": r.method, "scenario": r.scenario.as_str(), "shape": r.shape, "n": r.n, "seed": r.seed,
        "cell": r.cell.name(), "p_ext": r.p_ext, "p_start": r.p_start, "start_converged": r.start_converged,
        "status": r.status.as_str(), "error": r.error, "converged": r.converged,
        "iterations": r.iterations, "evaluations": r.evaluations, "restarts": r.restarts,
        "max_iterations": r.max_iterations, "max_evaluations": r.max_evaluations,
        "wall_seconds": r.wall_seconds, "cpu_seconds": opt(r.cpu_seconds),
        "phi": finite(r.phi), "p_int_over_p_ext": finite(r.p_ratio), "z": finite(r.z), "enthalpy": finite(r.enthalpy),
        "residual_force": opt(res.force), "residual_torque": opt(res.torque),
        "residual_pressure": opt(res.pressure), "residual_stress": opt(res.stress),
        "shape_drift": finite(r.shape_drift), "anisotropy": finite(r.anisotropy),
        "precompression": r.precompression.map(|p| json!({"status": p.status.as_str(), "iterations": p.iterations, "evaluations": p.evaluations})),
    })
}

const CSV_COLUMNS: [&str; 28] = [
    "method",
    "scenario",
    "shape",
    "n",
    "seed",
    "cell",
    "p_ext",
    "p_start",
    "start_converged",
    "status",
    "converged",
    "iterations",
    "evaluations",
    "restarts",
    "max_iterations",
    "max_evaluations",
    "wall_seconds",
    "cpu_seconds",
    "phi",
    "p_int_over_p_ext",
    "z",
    "enthalpy",
    "residual_force",
    "residual_torque",
    "residual_pressure",
    "residual_stress",
    "shape_drift",
    "anisotropy",
];

/// The rows as CSV text (header line, then one line per row; empty field for a missing value).
pub(crate) fn csv(rows: &[Row]) -> String {
    let mut out = CSV_COLUMNS.join(",");
    out.push('\n');
    for r in rows {
        let v = row_json(r);
        let fields: Vec<String> = CSV_COLUMNS
            .iter()
            .map(|c| match &v[*c] {
                Value::Null => String::new(),
                Value::String(s) => s.clone(),
                x => x.to_string(),
            })
            .collect();
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    out
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.1e}"))
}

/// The rows as an aligned text table.
pub(crate) fn table(rows: &[Row]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<11} {:<6} {:<11} {:>5} {:>4} {:<8} {:>7} {:<19} {:>7} {:>7} {:>7} {:>8} {:>8} {:>7} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "method", "scen", "shape", "N", "seed", "cell", "p_ext", "status", "iters", "evals", "cap", "wall_s", "cpu_s", "phi", "p/p_ext",
        "r_force", "r_torq", "r_pres", "r_strs", "drift"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{:<11} {:<6} {:<11} {:>5} {:>4} {:<8} {:>7.0e} {:<19} {:>7} {:>7} {:>7} {:>8.2} {:>8} {:>7.4} {:>8.5} {:>7} {:>7} {:>7} {:>7} {:>7.1e}",
            r.method,
            r.scenario.as_str(),
            r.shape,
            r.n,
            r.seed,
            r.cell.name(),
            r.p_ext,
            if r.error.is_some() { "error" } else { r.status.as_str() },
            r.iterations,
            r.evaluations,
            r.max_iterations,
            r.wall_seconds,
            r.cpu_seconds.map_or("-".into(), |c| format!("{c:.2}")),
            r.phi,
            r.p_ratio,
            fmt_opt(r.residuals.force),
            fmt_opt(r.residuals.torque),
            fmt_opt(r.residuals.pressure),
            fmt_opt(r.residuals.stress),
            r.shape_drift,
        );
    }
    out
}

fn machine() -> Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split(':').nth(1))
            .map(|s| s.trim().to_string())
    });
    json!({
        "cpu": cpu,
        "available_parallelism": std::thread::available_parallelism().map(|n| n.get()).ok(),
        "rayon_threads": rayon::current_num_threads(),
        "os": std::env::consts::OS,
    })
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<i32> {
    let shapes: Vec<String> = list("--shape", &args.shape)?;
    let shapes = shapes
        .iter()
        .map(|s| geom::ShapeKind::parse(s, args.s).map_err(|e| bad(format!("--shape {s}: {e}"))))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let ns: Vec<usize> = list("--n", &args.n)?;
    let seeds: Vec<u64> = list("--seeds", &args.seeds)?;
    let pressures: Vec<f64> = list("--pressures", &args.pressures)?;
    if let Some(p) = pressures.iter().find(|p| !p.is_finite()) {
        return Err(bad(format!("--pressures {:?}: expected finite pressures, found {p} (NaN and infinities are accepted nowhere)", args.pressures)));
    }
    let mode = packing::CellMode::from_name(&args.cell)
        .ok_or_else(|| bad(format!("--cell {:?}: expected variable or fixed", args.cell)))?;
    let method_names: Vec<String> = list("--methods", &args.methods)?;
    let methods = method_names
        .iter()
        .map(|m| {
            MethodId::from_name(m).ok_or_else(|| bad(format!("--methods: unknown method {m:?}")))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let scenarios: Vec<String> = list("--scenarios", &args.scenarios)?;
    if let Some(s) = scenarios.iter().find(|s| !["jam", "chain", "common"].contains(&s.as_str())) {
        return Err(bad(format!("--scenarios: unknown scenario {s:?} (jam, chain, common)")));
    }
    let jam_cap = args.jam_cap.unwrap_or(args.cap);
    let caps = Caps {
        jam_iterations: jam_cap,
        jam_evaluations: args.jam_eval_cap.unwrap_or(2 * jam_cap),
        relax_iterations: args.cap,
        relax_evaluations: args.eval_cap.unwrap_or(2 * args.cap),
    };
    let mut specs = Vec::new();
    for &shape in &shapes {
        for &n in &ns {
            for &seed in &seeds {
                let spec = CompareSpec {
                    shape,
                    n,
                    seed,
                    mode,
                    pressures: pressures.clone(),
                    methods: methods.clone(),
                    jam: scenarios.iter().any(|s| s == "jam"),
                    chain: scenarios.iter().any(|s| s == "chain"),
                    common: scenarios.iter().any(|s| s == "common"),
                    caps,
                    tol: args.tol,
                    ..CompareSpec::default()
                };
                validate(&spec).map_err(|e| bad(format!("{shape} N={n} seed={seed}: {e}")))?;
                specs.push(spec);
            }
        }
    }
    let started = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let header = json!({
        "schema": "jamflow.methods/1",
        "code_version": env!("CARGO_PKG_VERSION"),
        "command": std::env::args().collect::<Vec<_>>(),
        "started_unix_seconds": started,
        "machine": machine(),
        "spec": {
            "shapes": shapes.iter().map(|s| s.to_string()).collect::<Vec<_>>(), "n": ns, "seeds": seeds,
            "pressures": pressures, "cell": mode.name(), "methods": method_names, "scenarios": scenarios, "tol": args.tol,
            "caps": { "jam_iterations": caps.jam_iterations, "jam_evaluations": caps.jam_evaluations,
                      "relax_iterations": caps.relax_iterations, "relax_evaluations": caps.relax_evaluations },
        },
    });
    let json_path = args.output.join("methods.json");
    let csv_path = args.output.join("methods.csv");
    let write = |rows: &[Row], done: bool| -> anyhow::Result<()> {
        let mut doc = header.clone();
        doc["complete"] = json!(done);
        doc["rows"] = Value::Array(rows.iter().map(row_json).collect());
        write_atomic(&json_path, &serde_json::to_string_pretty(&doc)?)?;
        write_atomic(&csv_path, &csv(rows))
    };
    let mut all: Vec<Row> = Vec::new();
    for spec in &specs {
        let mut failure: Option<anyhow::Error> = None;
        let done = all.len();
        let mut fresh: Vec<Row> = Vec::new();
        compare(spec, |r| {
            if !args.quiet {
                eprint!(
                    "{}",
                    table(std::slice::from_ref(r))
                        .lines()
                        .nth(1)
                        .map(|l| format!("{l}\n"))
                        .unwrap_or_default()
                );
            }
            fresh.push(r.clone());
            let mut so_far = all[..done].to_vec();
            so_far.extend(fresh.iter().cloned());
            if let Err(e) = write(&so_far, false) {
                failure.get_or_insert(e);
            }
        })
        .map_err(|e| bad(format!("{e}")))?;
        if let Some(e) = failure {
            return Err(e);
        }
        all.extend(fresh);
    }
    write(&all, true)?;
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&Value::Array(all.iter().map(row_json).collect()))?
        );
    } else {
        print!("{}", table(&all));
    }
    eprintln!(
        "methods: {} rows; wrote {} and {}",
        all.len(),
        json_path.display(),
        csv_path.display()
    );
    Ok(0)
}
