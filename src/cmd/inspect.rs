//! `jamflow inspect FILE [--json]`: read a packing file and print its state and mechanics.
//!
//! Text output: N, shape (and s), φ, the cell (g, h~, V), U, p_int, the symmetric part of
//! σ_int, the Frobenius norm of its antisymmetric part, τ_max, the number of overlapping pairs,
//! Z and ⟨δ⟩. `--json` prints one JSON object with the same numbers plus per-grain force and
//! torque; its fields are documented in `docs/packing-format.md` ("inspect --json") and are
//! versioned by `"schema": "jamflow.inspect/1"`. Floats in JSON are shortest round-trip, so
//! they equal `packing::evaluate`'s values bit for bit.
//!
//! Units: Y = 1, V_p = 1; lengths V_p^(1/3), energy Y V_p, stresses Y (compression positive),
//! forces Y V_p^(2/3), torques Y V_p, all lab frame.
//!
//! Errors: an unreadable or malformed file exits with code 2, naming the file (and the line).

use anyhow::Context;
use nalgebra::{Matrix3, Vector3};
use serde_json::{json, Value};

/// Arguments of `jamflow inspect`.
#[derive(clap::Args)]
pub struct Args {
    /// Packing file (extended XYZ).
    pub file: std::path::PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

fn mat_json(m: &Matrix3<f64>) -> Value {
    json!((0..3).map(|r| (0..3).map(|c| m[(r, c)]).collect::<Vec<f64>>()).collect::<Vec<_>>())
}

fn vec_json(v: &Vector3<f64>) -> Value {
    json!([v.x, v.y, v.z])
}

fn shape_json(kind: &geom::ShapeKind) -> Value {
    match kind {
        geom::ShapeKind::Octahedral { s } => json!({ "kind": "octahedral", "s": s }),
        k => json!({ "kind": packing::xyz::shape_name(k) }),
    }
}

fn mat_text(name: &str, m: &Matrix3<f64>) -> String {
    let mut out = format!("{name}\n");
    for r in 0..3 {
        out.push_str(&format!(
            "  [{:>14.6e} {:>14.6e} {:>14.6e}]\n",
            m[(r, 0)],
            m[(r, 1)],
            m[(r, 2)]
        ));
    }
    out
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<i32> {
    let path = args.file.display().to_string();
    let p = super::jam::read_packing(&args.file)?;
    let ev = packing::evaluate(&p).with_context(|| format!("evaluating {path}"))?;

    if args.json {
        let grains: Vec<Value> = ev
            .forces
            .iter()
            .zip(&ev.torques)
            .map(|(f, t)| json!({ "force": vec_json(f), "torque": vec_json(t) }))
            .collect();
        let out = json!({
            "schema": "jamflow.inspect/1",
            "file": path,
            "n": p.n(),
            "shape": shape_json(&p.shape.kind),
            "y": p.y,
            "v_p": p.vp,
            "p_ext": p.meta.p_ext,
            "cell_mode": p.meta.cell_mode.name(),
            "seed": p.meta.seed,
            "code_version": p.meta.code_version,
            "phi": p.phi(),
            "cell": {
                "metric": mat_json(p.cell.metric()),
                "h": mat_json(p.cell.h()),
                "volume": p.cell.volume(),
            },
            "energy": ev.energy,
            "p_int": ev.p_int,
            "stress_sym": mat_json(&ev.stress_sym),
            "stress_antisym_norm": ev.stress_antisym_norm,
            "tau_max": ev.tau_max,
            "n_contacts": ev.n_contacts,
            "z": ev.z,
            "mean_depth": ev.mean_depth,
            "grains": grains,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(0);
    }

    let shape = match p.shape.kind {
        geom::ShapeKind::Octahedral { s } => format!("octahedral (s = {s})"),
        k => packing::xyz::shape_name(&k).to_string(),
    };
    let mut out = String::new();
    out.push_str(&format!("file             {path}\n"));
    out.push_str(&format!("N                {}\n", p.n()));
    out.push_str(&format!("shape            {shape}\n"));
    out.push_str(&format!("phi              {:.6}\n", p.phi()));
    out.push_str(&format!(
        "meta             p_ext = {:e} Y, cell_mode = {}, seed = {}, code_version = {}\n",
        p.meta.p_ext,
        p.meta.cell_mode.name(),
        p.meta.seed,
        p.meta.code_version
    ));
    out.push_str(&mat_text("metric g (V_p^(2/3))", p.cell.metric()));
    out.push_str(&mat_text(
        "cell matrix h~ = g^(1/2), columns = lattice vectors (V_p^(1/3))",
        p.cell.h(),
    ));
    out.push_str(&format!("volume V         {:.6} V_p\n", p.cell.volume()));
    out.push_str(&format!("energy U         {:.6e} Y V_p\n", ev.energy));
    out.push_str(&format!("p_int            {:.6e} Y (compression positive)\n", ev.p_int));
    out.push_str(&mat_text("sigma_int, symmetric part (Y, compression positive)", &ev.stress_sym));
    out.push_str(&format!("|antisym sigma|  {:.6e} Y (Frobenius norm)\n", ev.stress_antisym_norm));
    out.push_str(&format!("tau_max          {:.6e} Y\n", ev.tau_max));
    out.push_str(&format!("contacts         {} overlapping pairs\n", ev.n_contacts));
    out.push_str(&format!("Z                {:.6}\n", ev.z));
    out.push_str(&format!("mean depth       {:.6e} V_p^(1/3)\n", ev.mean_depth));
    print!("{out}");
    Ok(0)
}
