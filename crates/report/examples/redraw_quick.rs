//! Redraw figures from a finished run's data release, without rerunning the pipeline: a way to
//! look at layout changes on real data.
//!
//! `cargo run --release -p report --example redraw_quick -- DATA_DIR OUT_DIR [CUBES_THUMBS.json] [SPHERES_THUMBS.json]`
//!
//! DATA_DIR holds `packings.parquet` and `methods.parquet` (a `reports/data/`); the optional
//! JSON files are aggregate outputs `thumbnails.json` (lab-frame centroids, quaternions
//! [w, i, j, k] and face-face cluster sizes). Writes `fig5a.svg`, `fig5b.svg`,
//! `fig_method_failure.svg` and `fig_sphere_thumbnails.svg` into OUT_DIR. The selection follows
//! `src/tasks/figures.rs` in spirit (jammed = highest p_ext of a realization) but is not the
//! pipeline's figure task: use `jamflow run --target <figure>` for the published figures.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use report::canvas::PALETTE;
use report::chart::{Figure, Thumbnail};
use report::figures::{self, ClusterBins, Group, MethodRun, ScatterData, SmallS2Window, XyPoint};
use report::result_tables::{MethodRow, PackingRow};
use report::scene::{unit_cube_faces, Scene, SceneGrain};
use report::{Table, Value};

fn num(t: &Table, c: &str, i: usize) -> f64 {
    match t.column(c).map(|c| c.get(i)) {
        Some(Value::F64(v)) => v,
        Some(Value::U64(v)) => v as f64,
        _ => f64::NAN,
    }
}
fn text(t: &Table, c: &str, i: usize) -> String {
    match t.column(c).map(|c| c.get(i)) {
        Some(Value::Str(s)) => s,
        _ => String::new(),
    }
}

/// Rotate v by the unit quaternion q = [w, i, j, k]: v + 2 w (u × v) + 2 u × (u × v).
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let (w, u) = (q[0], [q[1], q[2], q[3]]);
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    };
    let t = cross(u, v);
    let t2 = cross(u, t);
    [
        v[0] + 2.0 * (w * t[0] + t2[0]),
        v[1] + 2.0 * (w * t[1] + t2[1]),
        v[2] + 2.0 * (w * t[2] + t2[2]),
    ]
}

fn thumbs(path: &Path, bins: &ClusterBins) -> Vec<Thumbnail> {
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("read thumbnails"))
            .expect("parse thumbnails");
    let radius = (3.0 / (4.0 * std::f64::consts::PI)).cbrt();
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(0.0);
    json.as_array()
        .into_iter()
        .flatten()
        .map(|t| {
            let kind = t["shape"]["kind"].as_str().unwrap_or("");
            let pos = t["positions"].as_array().cloned().unwrap_or_default();
            let grains = pos
                .iter()
                .enumerate()
                .map(|(k, r)| {
                    let c = [f(&r[0]), f(&r[1]), f(&r[2])];
                    if kind == "sphere" {
                        return SceneGrain::sphere(c, radius, 0);
                    }
                    let q = &t["orientations"][k];
                    let q = [f(&q[0]), f(&q[1]), f(&q[2]), f(&q[3])];
                    let faces = unit_cube_faces([0.0; 3])
                        .into_iter()
                        .map(|fc| {
                            fc.into_iter()
                                .map(|v| {
                                    let x = rotate(q, v);
                                    [x[0] + c[0], x[1] + c[1], x[2] + c[2]]
                                })
                                .collect()
                        })
                        .collect();
                    SceneGrain::polyhedron(
                        faces,
                        bins.index(t["cluster_size"][k].as_u64().unwrap_or(1).max(1) as usize),
                    )
                })
                .collect();
            let lat = &t["lattice"];
            let lv = |c: usize| [f(&lat[c][0]), f(&lat[c][1]), f(&lat[c][2])];
            let phi = t["phi_j"].as_f64().map(|p| format!("\nφ_J = {p:.4}")).unwrap_or_default();
            Thumbnail {
                label: format!(
                    "{kind}, N = {}, seed {}, {} cell{phi}",
                    t["n"],
                    t["seed"],
                    t["cell"].as_str().unwrap_or("")
                ),
                scene: Scene { grains, lattice: Some([lv(0), lv(1), lv(2)]), origin: [0.0; 3] },
            }
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: redraw_quick DATA_DIR OUT_DIR [CUBES_THUMBS.json] [SPHERES_THUMBS.json]");
        std::process::exit(2);
    }
    let (data, out) = (PathBuf::from(&args[1]), PathBuf::from(&args[2]));
    let pk =
        Table::read_parquet(&PackingRow::SPEC, &data.join("packings.parquet")).expect("packings");
    // Jammed cubes: the highest p_ext of each (N, seed, cell), analysed rows only.
    let mut top: BTreeMap<(u64, u64, String), usize> = BTreeMap::new();
    for i in 0..pk.len() {
        if text(&pk, "shape", i) != "cube" || num(&pk, "t_order", i).is_nan() {
            continue;
        }
        let e = top
            .entry((num(&pk, "n", i) as u64, num(&pk, "seed", i) as u64, text(&pk, "cell", i)))
            .or_insert(i);
        if num(&pk, "p_ext", i) > num(&pk, "p_ext", *e) {
            *e = i;
        }
    }
    let mut by_n: BTreeMap<u64, (Vec<XyPoint>, Vec<XyPoint>)> = BTreeMap::new();
    for (&(n, _, _), &i) in &top {
        let e = by_n.entry(n).or_default();
        let open =
            matches!(pk.column("phi_j_reliable").map(|c| c.get(i)), Some(Value::Bool(false)));
        e.0.push(XyPoint {
            x: num(&pk, "phi_j", i),
            y: num(&pk, "s2_literal", i),
            x_err: Some(num(&pk, "phi_j_err", i)),
            y_err: None,
            open,
        });
        e.1.push(XyPoint::new(num(&pk, "s2_literal", i), num(&pk, "z_ff", i)));
    }
    let bins = ClusterBins::default();
    let mut a = ScatterData {
        groups: by_n
            .iter()
            .map(|(n, (p, _))| Group { label: format!("N = {n}"), points: p.clone() })
            .collect(),
        ..Default::default()
    };
    if let Some(p) = args.get(3) {
        a.thumbnails = thumbs(Path::new(p), &bins);
    }
    let b = ScatterData {
        groups: by_n
            .iter()
            .map(|(n, (_, p))| Group { label: format!("N = {n}"), points: p.clone() })
            .collect(),
        ..Default::default()
    };
    println!("{}", figures::fig5a(&out, &a, &bins).expect("fig5a").display());
    println!("{}", figures::fig5b(&out, &b, &SmallS2Window::default()).expect("fig5b").display());
    let m = Table::read_parquet(&MethodRow::SPEC, &data.join("methods.parquet")).expect("methods");
    let runs: Vec<MethodRun> = (0..m.len())
        .map(|i| MethodRun {
            study: text(&m, "study", i),
            method: format!("{} tol {:e}", text(&m, "minimizer", i), num(&m, "tolerance", i)),
            p_ext: num(&m, "p_ext", i),
            iterations: num(&m, "iterations", i) as u64,
            cost: num(&m, "n", i) * num(&m, "evaluations", i),
            converged: matches!(m.column("converged").map(|c| c.get(i)), Some(Value::Bool(true))),
            phi_j_error: Some(num(&m, "phi_j_error", i)).filter(|v| v.is_finite()),
        })
        .collect();
    println!("{}", figures::fig_method_failure(&out, &runs).expect("failure").display());
    println!("{}", figures::fig_speed_accuracy(&out, &runs).expect("speed").display());
    if let Some(p) = args.get(4) {
        let mut f = Figure::new("_sphere_thumbnails", "Spheres (validation scene)", vec![], 2);
        f.panel_height = 0;
        f.thumbnails = thumbs(Path::new(p), &bins);
        f.thumbnail_palette = vec![(PALETTE[5], "sphere of unit volume".into())];
        f.thumbnail_legend_title = "grains:".into();
        f.thumbnail_height = 300;
        println!("{}", report::chart::write_figure(&f, &out).expect("spheres").display());
    }
}
