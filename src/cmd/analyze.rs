//! `jamflow analyze FILE.xyz [--json]`: every structure and mechanics observable of a packing.
//!
//! Reads the packing, evaluates its contacts (`packing::evaluate`) and runs
//! `analysis::adapt::analyze_packing`: g(r) and T (both readings), θ_ff, Z_ff, Z with and
//! without rattlers, the θ_ff PDF, face-face clusters with their lattice winding, nematic S2
//! (cubic shapes, three conventions, with the random baseline), the σ_int summary and, with
//! `--reference REF.xyz`, the strain against REF's cell. Definitions: the `analysis` crate
//! docs (docs/design.md §5).
//!
//! `--json` prints one object: `"schema": "jamflow.analyze/1"`, `"file"`, and every field of
//! `analysis::Analysis` under its Rust name (`rdf`, `translational_order`, `contacts`,
//! `theta_ff_pdf`, `clusters`, `nematic`, `stress`, `strain`, ...; each documented on its
//! struct, units in the doc comments). Matrices are row-major `[[f64; 3]; 3]`.
//!
//! Units: Y = 1, V_p = 1; lengths V_p^(1/3), RDF distances in units of R_min (minimum centroid
//! separation of touching grains), angles in degrees, stresses in Y (compression positive).
//!
//! Errors: an unreadable or malformed file, or a bad option value, exits with code 2.

use anyhow::Context;
use serde_json::Value;

use super::jam::read_packing;
use super::BadInput;

/// Arguments of `jamflow analyze`.
#[derive(clap::Args)]
pub struct Args {
    /// Packing file (extended XYZ).
    pub file: std::path::PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Reference packing whose cell is h_0 for the strain (e.g. the jammed state before shear).
    #[arg(long, value_name = "REF.xyz")]
    pub reference: Option<std::path::PathBuf>,
    /// Face-face threshold: a contact is face-face when θ_ff is below this (degrees).
    #[arg(long, default_value_t = 1.0, value_name = "DEG", value_parser = super::finite)]
    pub face_face_deg: f64,
    /// RDF bin width (units of R_min).
    #[arg(long, default_value_t = 0.02, value_name = "DR", value_parser = super::finite)]
    pub bin_width: f64,
    /// Bin width of the histogram T integrates (units of R_min; `analysis::rdf::T_BIN_WIDTH`).
    #[arg(long, default_value_t = analysis::rdf::T_BIN_WIDTH, value_name = "DR", value_parser = super::finite)]
    pub t_bin_width: f64,
}

/// Run the command.
pub fn run(args: Args) -> anyhow::Result<i32> {
    let path = args.file.display().to_string();
    let p = read_packing(&args.file)?;
    let h0 = match &args.reference {
        Some(r) => Some(*read_packing(r)?.cell.h()),
        None => None,
    };
    let mut settings = analysis::Settings::default();
    // The flags' ranges, checked here so the message names the flag (the YAML's analysis
    // settings have the same limits).
    if !(args.face_face_deg > 0.0 && args.face_face_deg <= 90.0) {
        return Err(anyhow::Error::new(BadInput(format!(
            "--face-face-deg {}: expected an angle in (0, 90] degrees",
            args.face_face_deg
        ))));
    }
    let r_max = settings.rdf.r_max;
    // The analysis' own test: at most 10^6 bins up to r_max.
    for (flag, w) in [("--bin-width", args.bin_width), ("--t-bin-width", args.t_bin_width)] {
        if !(w.is_finite() && w > 0.0 && r_max / w <= 1e6) {
            return Err(anyhow::Error::new(BadInput(format!(
                "{flag} {w}: expected a positive width of at least {:e} R_min (at most 10^6 bins up to r = {r_max} R_min)",
                r_max / 1e6
            ))));
        }
    }
    settings.contacts.face_face_deg = args.face_face_deg;
    settings.rdf.bin_width = args.bin_width;
    settings.rdf.t_bin_width = args.t_bin_width;
    let a = match analysis::adapt::analyze_packing(&p, h0, &settings) {
        Ok(a) => a,
        Err(e @ analysis::AnalysisError::Setting { .. }) => {
            return Err(anyhow::Error::new(BadInput(e.to_string())))
        }
        Err(e) => return Err(e).with_context(|| format!("analysing {path}")),
    };
    if args.json {
        let mut v = serde_json::to_value(&a)?;
        if let Value::Object(m) = &mut v {
            m.insert("schema".into(), Value::from("jamflow.analyze/1"));
            m.insert("file".into(), Value::from(path));
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", text_report(&path, &a));
    }
    Ok(0)
}

fn text_report(path: &str, a: &analysis::Analysis) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(o, "file             {path}");
    let _ = writeln!(o, "N                {}", a.n);
    let _ = writeln!(o, "shape            {}", a.shape);
    let _ = writeln!(o, "phi              {:.6}  (V = {:.6} V_p)", a.phi, a.volume);
    let t = &a.translational_order;
    let _ = writeln!(
        o,
        "\n# translational order (r in units of R_min = {:.6} V_p^(1/3))",
        a.rdf.r_min_length
    );
    let _ = writeln!(
        o,
        "T                {:.6}  over r/R_min in [{}, {}], bins of {} R_min",
        t.t, t.t_range[0], t.t_range[1], t.bin_width
    );
    let _ = writeln!(o, "T_random         {:.6}  (ideal gas at the same N, density and bins: T's counting-noise floor)", t.t_random);
    let _ = writeln!(o, "T_literal        {:.6}  over r/R_min in [{}, {}] (R_min read as half the contact separation)", t.t_literal, t.t_literal_range[0], t.t_literal_range[1]);
    let c = &a.contacts;
    let _ = writeln!(o, "\n# contacts");
    let _ = writeln!(o, "contacts         {}", c.n_contacts);
    let _ = writeln!(o, "Z                {:.6}", c.z);
    let _ = writeln!(
        o,
        "rattlers         {}  (fewer than 4 contacts, removed iteratively)",
        c.n_rattlers
    );
    let _ = writeln!(o, "Z (no rattlers)  {:.6}", c.z_no_rattlers);
    let _ = writeln!(o, "face-face        {}  (theta_ff < {} deg)", c.n_face_face, c.face_face_deg);
    let _ = writeln!(o, "Z_ff             {:.6}", c.z_ff);
    let cl = &a.clusters;
    let _ = writeln!(o, "\n# face-face clusters");
    let _ = writeln!(o, "largest          {}  ({:.4} of N)", cl.largest, cl.largest_fraction);
    let _ = writeln!(
        o,
        "percolating      {}  (max winding rank {})",
        cl.n_percolating, cl.max_winding_rank
    );
    for (k, x) in cl.clusters.iter().enumerate().filter(|(_, x)| x.winding_rank > 0) {
        let _ = writeln!(o, "  cluster {k}: size {}, winding basis {:?}", x.size, x.winding_basis);
    }
    let sizes: Vec<String> = cl.size_counts.iter().map(|(s, n)| format!("{s}:{n}")).collect();
    let _ = writeln!(o, "sizes (size:count) {}", sizes.join(" "));
    if let Some(nematic) = &a.nematic {
        let order = &nematic.order;
        let _ = writeln!(o, "\n# nematic order (largest director first)");
        let _ = writeln!(o, "S2 = lambda_max(Q)        {:.6}", order.s2);
        let _ = writeln!(o, "S2' = 2 lambda_max(Q')-1  {:.6}", order.s2_prime);
        let _ = writeln!(o, "S2_lit = 2 lambda_max(Q)-1 {:.6}", order.s2_literal);
        for d in &order.directors {
            let _ = writeln!(
                o,
                "  director [{:+.4} {:+.4} {:+.4}]  S2 {:.6}",
                d.axis[0], d.axis[1], d.axis[2], d.s2
            );
        }
        if let Some(b) = &nematic.baseline {
            let _ = writeln!(o, "random baseline (N = {}, {} draws): S2 {:.4} ± {:.4}, S2' {:.4} ± {:.4}, S2_lit {:.4} ± {:.4}", b.n, b.draws, b.s2_mean, b.s2_std, b.s2_prime_mean, b.s2_prime_std, b.s2_literal_mean, b.s2_literal_std);
        }
    }
    if let Some(s) = &a.stress {
        let _ = writeln!(o, "\n# stress (Y, compression positive)");
        let _ = writeln!(o, "p_int            {:.6e}", s.pressure);
        let _ = writeln!(
            o,
            "principal        {:.6e} {:.6e} {:.6e}",
            s.principal[0], s.principal[1], s.principal[2]
        );
        let _ = writeln!(o, "tau_max          {:.6e}", s.tau_max);
        let _ = writeln!(o, "|antisym|        {:.6e}", s.antisymmetric_norm);
    }
    if let Some(e) = &a.strain {
        let _ = writeln!(o, "\n# strain against the reference cell");
        for row in &e.eps {
            let _ = writeln!(o, "  [{:>13.6e} {:>13.6e} {:>13.6e}]", row[0], row[1], row[2]);
        }
        let _ = writeln!(o, "eps_V            {:.6e}", e.eps_v);
    }
    let _ = writeln!(o, "\n# g(r) (every 0.1 R_min)");
    let step = ((0.1 / a.rdf.bin_width).round() as usize).max(1);
    for k in (0..a.rdf.r.len()).step_by(step) {
        let hi = (k + step).min(a.rdf.r.len());
        let n: u64 = a.rdf.counts[k..hi].iter().sum();
        let g: f64 = a.rdf.g[k..hi].iter().sum::<f64>() / (hi - k) as f64;
        let _ = writeln!(
            o,
            "  r/R_min {:5.2}-{:5.2}  g {:8.4}  pairs {n}",
            k as f64 * a.rdf.bin_width,
            hi as f64 * a.rdf.bin_width,
            g
        );
    }
    let pdf = &a.theta_ff_pdf;
    let _ = writeln!(
        o,
        "\n# theta_ff PDF (bounded KDE, bandwidth {:.4} deg, {} samples, {} above {} deg)",
        pdf.bandwidth,
        pdf.n_samples,
        pdf.n_outside,
        pdf.x.last().copied().unwrap_or(0.0)
    );
    for (x, d) in pdf.x.iter().zip(&pdf.density).step_by(8) {
        let _ = writeln!(o, "  {x:6.2} deg  {d:.6e} /deg");
    }
    o
}
