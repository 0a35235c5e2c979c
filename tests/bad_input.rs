//! End-to-end tests of bad input to the binary: every case is a clear error (exit code 2, the
//! flag or file named) found before any long computation, never a crash.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{text, tiny_pipeline};

const STUDY: &str = "name: tiny\nshapes: [{kind: sphere}]\nsizes: [20]\nseeds: [1]\ncells: [variable]\nfigures: [spheres]\n";

fn jamflow(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_jamflow"));
    c.current_dir(dir).args(args).env_remove("JAMFLOW_CACHE_DIR");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("jamflow runs")
}

/// A shipped example packing, as an argument.
fn example() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/packings/tetrahedra-27-triclinic.xyz")
        .display()
        .to_string()
}

fn setup() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(d.path().join("studies")).unwrap();
    std::fs::write(d.path().join("pipeline.yaml"), tiny_pipeline("bad input", "", "5.0e-4", 2))
        .unwrap();
    std::fs::write(d.path().join("studies/tiny.yaml"), STUDY).unwrap();
    std::fs::write(d.path().join("afile"), "a regular file").unwrap();
    d
}

/// Exit code 2 and every `needles` in stderr.
fn bad_input(o: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{}", text(o));
    for n in needles {
        assert!(err.contains(n), "missing {n:?}\n{}", text(o));
    }
}

#[test]
fn deep_nesting_in_a_study_is_a_located_error_not_a_crash() {
    let d = setup();
    for deep in [
        format!("{STUDY}sizes: {}\n", "[".repeat(200_000)),
        format!("{STUDY}extra:\n  {}1\n", "- ".repeat(200_000)),
    ] {
        std::fs::write(d.path().join("studies/tiny.yaml"), deep).unwrap();
        let o = jamflow(d.path(), &["check"], &[]);
        bad_input(&o, &["studies/tiny.yaml:", "nested deeper than 128 lists and mappings"]);
    }
}

#[test]
fn jobs_above_the_cap_are_rejected() {
    let d = setup();
    let o = jamflow(d.path(), &["run", "--quiet", "-j", "100000"], &[]);
    bad_input(&o, &["-j/--jobs 100000: expected 0 (all cores) to 1024"]);
}

#[test]
fn the_cache_dir_variable_is_named_in_its_errors() {
    let d = setup();
    let o = jamflow(d.path(), &["plan"], &[("JAMFLOW_CACHE_DIR", "   ")]);
    bad_input(&o, &["environment variable JAMFLOW_CACHE_DIR=\"   \": expected a directory path"]);
    assert!(!d.path().join("   ").exists());
    let o = jamflow(d.path(), &["plan"], &[("JAMFLOW_CACHE_DIR", "afile/cache")]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(err.contains("comes from JAMFLOW_CACHE_DIR"), "{}", text(&o));
    assert_eq!(err.matches("Not a directory").count(), 1, "{}", text(&o));
}

#[test]
fn jam_flags_are_checked_before_the_jam_and_name_the_flag() {
    let d = setup();
    let out = ["-o", "out/p.xyz"];
    for (args, msg) in [
        (
            vec!["--precompress", "NaN"],
            "invalid value 'NaN' for '--precompress <PRECOMPRESS>': expected a finite number",
        ),
        (vec!["--precompress", "5"], "--precompress 5: expected a fraction of p_ext in [0, 1)"),
        (vec!["--pressure=-1"], "--pressure -1: expected a positive finite p_ext"),
        (vec!["--n", "0"], "--n 0: expected a number of grains from 1 to 1000000"),
        (vec!["--n", "2000000"], "--n 2000000: expected a number of grains from 1 to 1000000"),
        (
            vec!["--n", "12", "--phi0", "0.3"],
            "--n 12 --phi0 0.3: invalid input: N = 12 is too small",
        ),
        (vec!["--phi0", "0.7"], "--phi0 0.7: expected an initial packing fraction in [1e-6, 0.5)"),
    ] {
        let mut a = vec!["jam", "--quiet"];
        a.extend(&args);
        a.extend(out);
        bad_input(&jamflow(d.path(), &a, &[]), &[msg]);
    }
    // An output under a regular file fails before the jam, naming the path.
    let o = jamflow(d.path(), &["jam", "--quiet", "--n", "10", "-o", "afile/out.xyz"], &[]);
    bad_input(&o, &["-o afile/out.xyz: cannot create the directory afile"]);
}

#[test]
fn ladder_and_shear_outputs_are_probed_before_computing() {
    let d = setup();
    let input = &example();
    let o = jamflow(
        d.path(),
        &[
            "ladder",
            input,
            "--pressures",
            "1e-4,5e-5",
            "--fit-points",
            "2",
            "--quiet",
            "-o",
            "afile/dir",
        ],
        &[],
    );
    bad_input(&o, &["-o afile/dir: cannot create the directory"]);
    let o = jamflow(
        d.path(),
        &["shear", input, "--ramp", "0.01", "2", "--quiet", "-o", "afile/dir"],
        &[],
    );
    bad_input(&o, &["-o afile/dir: cannot create the directory"]);
    let o = jamflow(
        d.path(),
        &["shear", input, "--oscillatory", "1e-3", "1000000", "1000000", "--quiet", "-o", "sh"],
        &[],
    );
    bad_input(&o, &["--oscillatory STEPS_PER_PERIOD must be a whole number in 4..=100000"]);
}

#[test]
fn analyze_flags_name_the_flag() {
    let d = setup();
    let input = &example();
    let o = jamflow(d.path(), &["analyze", input, "--bin-width", "1e-12"], &[]);
    bad_input(
        &o,
        &["--bin-width 0.000000000001: expected a positive width of at least 5e-6 R_min"],
    );
    for deg in ["1000", "0"] {
        let o = jamflow(d.path(), &["analyze", input, "--face-face-deg", deg], &[]);
        bad_input(&o, &[&format!("--face-face-deg {deg}: expected an angle in (0, 90] degrees")]);
    }
    let o = jamflow(d.path(), &["analyze", input, "--face-face-deg", "NaN"], &[]);
    bad_input(&o, &["invalid value 'NaN' for '--face-face-deg <DEG>': expected a finite number"]);
}

#[test]
fn the_dilute_cell_rule_of_check_matches_the_engine_geometry() {
    use pipeline::study::Shape;
    let shapes: Vec<(Shape, geom::ShapeKind)> = [0.0, 0.1, 0.25, 0.4, 0.5, 0.6, 0.75, 0.9, 1.0]
        .iter()
        .map(|&s| (Shape::Octahedral { s }, geom::ShapeKind::Octahedral { s }))
        .chain([
            (Shape::Tetrahedron, geom::ShapeKind::Tetrahedron),
            (Shape::Cube, geom::ShapeKind::Cube),
            (Shape::Sphere, geom::ShapeKind::Sphere),
        ])
        .collect();
    for (mine, theirs) in shapes {
        let g = geom::Shape::new(theirs).unwrap();
        let r = g.circumradius() / g.volume().cbrt();
        assert!(
            (mine.circumradius() - r).abs() < 1e-9,
            "{mine:?}: {} vs geom {r}",
            mine.circumradius()
        );
        // The smallest N check accepts is the smallest the engine does not call too small
        // (the engine may still find phi_init too dense for random sequential addition).
        let n = mine.min_dilute_n(0.3).expect("a valid shape has a smallest N") as usize;
        let too_small = |n| {
            let spec = sim::protocol::JamSpec { shape: theirs, n, phi0: 0.3, ..Default::default() };
            sim::protocol::initial_state(&spec)
                .err()
                .is_some_and(|e| e.to_string().contains("too small"))
        };
        assert!(too_small(n - 1), "{mine:?}: N = {} not too small for the engine", n - 1);
        assert!(!too_small(n), "{mine:?}: N = {n} too small for the engine");
    }
}

#[test]
fn the_largest_rdf_range_check_accepts_is_analysed_promptly() {
    // The analyze task's settings at `rdf_r_max` = r (src/tasks/analyze.rs: bins of r / 50,
    // T integrated over [1, r]) on a shipped packing: the analysis takes the check's limit.
    let text = std::fs::read_to_string(example()).unwrap();
    let p = packing::xyz::from_xyz(&text).unwrap();
    let at = |r: f64| {
        let mut s = analysis::Settings::default();
        s.rdf.r_max = r;
        s.rdf.bin_width = r / 50.0;
        s.rdf.t_range = [1.0, r];
        s.nematic.baseline_draws = 0;
        analysis::adapt::analyze_packing(&p, None, &s).map(|_| ())
    };
    let max = pipeline::resolve::MAX_RDF_R_MAX;
    let t0 = std::time::Instant::now();
    assert!(at(max).is_ok(), "{:?}", at(max));
    assert!(
        t0.elapsed().as_secs_f64() < 10.0,
        "27 grains at rdf_r_max = {max} took {:?}",
        t0.elapsed()
    );
}
