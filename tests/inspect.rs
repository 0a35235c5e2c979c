//! End-to-end tests of `jamflow inspect` on the shipped example packings and on malformed
//! files.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

const EXAMPLES: [&str; 5] =
    ["tetrahedra-27-triclinic", "cubes-8-sheared", "cuboctahedra-27", "spheres-64", "cubes-8-thin"];

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/packings").join(format!("{name}.xyz"))
}

fn inspect(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .arg("inspect")
        .args(args)
        .output()
        .expect("run jamflow")
}

fn load(path: &Path) -> packing::Packing {
    packing::xyz::from_xyz(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// serde_json's default float parsing may be off by an ulp; everything else is exact.
fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 4.0 * f64::EPSILON * a.abs().max(b.abs())
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn mat_close(v: &Value, m: &nalgebra::Matrix3<f64>) -> bool {
    (0..3).all(|r| (0..3).all(|c| close(f(&v[r][c]), m[(r, c)])))
}

#[test]
fn json_matches_the_library_for_every_example() {
    for name in EXAMPLES {
        let path = example(name);
        let out = inspect(&[path.to_str().unwrap(), "--json"]);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let j: Value = serde_json::from_slice(&out.stdout).unwrap();
        let p = load(&path);
        let ev = packing::evaluate(&p).unwrap();
        assert_eq!(j["schema"], "jamflow.inspect/1");
        assert_eq!(j["n"].as_u64().unwrap() as usize, p.n());
        assert!((8..=64).contains(&p.n()));
        assert!(close(f(&j["phi"]), p.n() as f64 / p.cell.volume()), "{name}");
        assert!(mat_close(&j["cell"]["metric"], p.cell.metric()));
        assert!(mat_close(&j["cell"]["h"], p.cell.h()));
        assert!(close(f(&j["cell"]["volume"]), p.cell.volume()));
        assert!(close(f(&j["energy"]), ev.energy));
        assert!(close(f(&j["p_int"]), ev.p_int));
        assert!(mat_close(&j["stress_sym"], &ev.stress_sym));
        assert!(close(f(&j["stress_antisym_norm"]), ev.stress_antisym_norm));
        assert!(close(f(&j["tau_max"]), ev.tau_max));
        assert!(close(f(&j["mean_depth"]), ev.mean_depth));
        let nc = j["n_contacts"].as_u64().unwrap() as usize;
        assert_eq!(nc, ev.n_contacts);
        assert!(nc > 0, "{name}: examples overlap");
        assert!(close(f(&j["z"]), 2.0 * nc as f64 / p.n() as f64));
        // p_int is the trace of the symmetric part over 3.
        let tr: f64 = (0..3).map(|k| f(&j["stress_sym"][k][k])).sum();
        assert!((tr / 3.0 - f(&j["p_int"])).abs() <= 1e-14 * f(&j["p_int"]).abs());
        let grains = j["grains"].as_array().unwrap();
        assert_eq!(grains.len(), p.n());
        let mut net = [0.0; 3];
        let mut scale = 0.0;
        for (g, (fi, ti)) in grains.iter().zip(ev.forces.iter().zip(&ev.torques)) {
            for k in 0..3 {
                assert!(close(f(&g["force"][k]), fi[k]));
                assert!(close(f(&g["torque"][k]), ti[k]));
                net[k] += f(&g["force"][k]);
                scale += f(&g["force"][k]).abs();
            }
        }
        assert!(net.iter().all(|x| x.abs() <= 1e-13 * scale), "{name}: net force {net:?}");
        // Metadata.
        assert_eq!(j["shape"]["kind"], packing::xyz::shape_name(&p.shape.kind));
        assert_eq!(j["seed"].as_u64().unwrap(), p.meta.seed);
        assert_eq!(j["cell_mode"], "variable");
    }
}

#[test]
fn text_output_lists_every_quantity() {
    for name in EXAMPLES {
        let path = example(name);
        let out = inspect(&[path.to_str().unwrap()]);
        assert!(out.status.success());
        let text = String::from_utf8(out.stdout).unwrap();
        let p = load(&path);
        let ev = packing::evaluate(&p).unwrap();
        let value = |label: &str| -> f64 {
            let line = text
                .lines()
                .find(|l| l.starts_with(label))
                .unwrap_or_else(|| panic!("no {label} in\n{text}"));
            line[label.len()..].split_whitespace().next().unwrap().parse().unwrap()
        };
        assert_eq!(value("N ") as usize, p.n());
        assert!((value("phi ") - p.phi()).abs() <= 5e-7);
        assert!((value("volume V ") - p.cell.volume()).abs() <= 5e-7 * p.cell.volume());
        assert!((value("energy U ") - ev.energy).abs() <= 1e-6 * ev.energy);
        assert!((value("p_int ") - ev.p_int).abs() <= 1e-6 * ev.p_int.abs());
        assert!((value("tau_max ") - ev.tau_max).abs() <= 1e-6 * ev.tau_max);
        assert!(
            (value("|antisym sigma| ") - ev.stress_antisym_norm).abs()
                <= 1e-6 * ev.stress_antisym_norm
        );
        assert_eq!(value("contacts ") as usize, ev.n_contacts);
        assert!((value("Z ") - ev.z).abs() <= 5e-7);
        assert!((value("mean depth ") - ev.mean_depth).abs() <= 1e-6 * ev.mean_depth);
        for label in ["shape ", "metric g", "cell matrix h~", "sigma_int, symmetric part"] {
            assert!(text.contains(label), "{name}: no {label:?} in\n{text}");
        }
        if let geom::ShapeKind::Octahedral { .. } = p.shape.kind {
            assert!(text.contains("octahedral (s = 0.5)"));
        }
    }
}

#[test]
fn spheres_example_agrees_with_an_independent_lens_sum() {
    // Brute force over all image pairs with the analytic lens of two spheres of radius R at
    // distance d < 2R: V = π (4R + d)(2R - d)² / 12, |dV/dd| = π (4R² - d²) / 4,
    // U = Σ 0.25 V², p_int = Σ (0.5 V |dV/dd|) d / (3 V_cell).
    let path = example("spheres-64");
    let p = load(&path);
    let pi = std::f64::consts::PI;
    let r = (3.0 / (4.0 * pi)).cbrt();
    let h = p.cell.h();
    let (mut u, mut virial, mut nc) = (0.0, 0.0, 0);
    for i in 0..p.n() {
        for j in i..p.n() {
            for a in -2..=2 {
                for b in -2..=2 {
                    for c in -2..=2 {
                        let shift = nalgebra::Vector3::new(a as f64, b as f64, c as f64);
                        if i == j && (a, b, c) <= (0, 0, 0) {
                            continue; // own images: each ±n pair once; never itself
                        }
                        let d = (h * (p.s[j] + shift - p.s[i])).norm();
                        if d < 2.0 * r {
                            let v = pi * (4.0 * r + d) * (2.0 * r - d).powi(2) / 12.0;
                            u += 0.25 * v * v;
                            virial += 0.5 * v * pi * (4.0 * r * r - d * d) / 4.0 * d;
                            nc += 1;
                        }
                    }
                }
            }
        }
    }
    let out = inspect(&[path.to_str().unwrap(), "--json"]);
    let j: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["n_contacts"].as_u64().unwrap() as usize, nc);
    assert!((f(&j["energy"]) - u).abs() <= 1e-12 * u);
    let p_int = virial / (3.0 * p.cell.volume());
    assert!((f(&j["p_int"]) - p_int).abs() <= 1e-12 * p_int);
}

#[test]
fn thin_example_has_own_image_contacts_and_sheared_example_is_sheared() {
    let p = load(&example("cubes-8-thin"));
    let ev = packing::evaluate(&p).unwrap();
    // The cell is 0.9 wide, less than a unit cube's smallest width: every grain overlaps
    // its own images.
    let own: Vec<usize> = ev.contacts.iter().filter(|c| c.i == c.j).map(|c| c.i).collect();
    assert_eq!(own.len(), p.n());
    let p = load(&example("cubes-8-sheared"));
    let g = p.cell.metric();
    // a1 . a2 / (|a1| |a2|) = cos 45°.
    let cos = g[(0, 1)] / (g[(0, 0)] * g[(1, 1)]).sqrt();
    assert!((cos - 0.5f64.sqrt()).abs() < 1e-12);
}

#[test]
fn malformed_file_exits_2_and_names_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(example("cubes-8-sheared")).unwrap();
    let bad: String = text
        .lines()
        .enumerate()
        .map(|(k, l)| if k + 1 == 5 { l.replacen(' ', " 0.1.2 ", 1).rsplit_once(' ').unwrap().0.to_string() } else { l.to_string() } + "\n")
        .collect();
    let path = dir.path().join("bad.xyz");
    std::fs::write(&path, bad).unwrap();
    let out = inspect(&[path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.xyz")
            && err.contains("line 5")
            && err.contains("expected a finite float"),
        "{err}"
    );

    let path = dir.path().join("noshape.xyz");
    std::fs::write(&path, text.replace("shape=cube", "shape=blob")).unwrap();
    let out = inspect(&[path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("noshape.xyz") && err.contains("line 2") && err.contains("unknown shape"),
        "{err}"
    );

    let missing = dir.path().join("missing.xyz");
    let out = inspect(&[missing.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.xyz"));
}
