//! Schema stage: bad files give located errors (golden messages beside each file), the
//! repository's own pipeline validates in every profile.

use std::path::{Path, PathBuf};

use pipeline::{Error, TaskKind};

use crate::support::*;

/// Diagnostics of loading `bad/NAME.yaml`, with paths shown relative to `tests/data/bad`.
/// `pipeline-*.yaml` files are pipelines; the others are studies loaded by the test pipeline.
fn diagnostics(file: &Path) -> String {
    let name = file.file_name().unwrap().to_str().unwrap();
    let bad_dir = file.parent().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let pipeline_path = if name.starts_with("pipeline-") {
        file.to_path_buf()
    } else {
        let good = std::fs::read_to_string(data_dir().join("good/pipeline.yaml")).unwrap();
        let text = good
            .replace(
                "studies:\n  - studies/tiny.yaml\n  - studies/tiny-shear.yaml\n",
                &format!("studies:\n  - {}\n", file.display()),
            )
            .replace("    studies:\n      tiny: {seeds: [1, 2, 3]}\n", "");
        let p = tmp.path().join("pipeline.yaml");
        std::fs::write(&p, text).unwrap();
        p
    };
    match pipeline::load(&pipeline_path, None) {
        Ok(_) => panic!("{name} loaded without error"),
        Err(Error::Invalid(d)) => {
            let mut s = String::new();
            for x in &d.0 {
                let shown = x
                    .file
                    .strip_prefix(bad_dir)
                    .map(|p| p.to_path_buf())
                    .unwrap_or_else(|_| x.file.clone());
                s.push_str(&format!(
                    "{}:{}:{}: {}\n",
                    shown.display(),
                    x.line,
                    x.column,
                    x.message
                ));
            }
            s
        }
        Err(e) => panic!("{name}: unexpected error {e}"),
    }
}

#[test]
fn bad_files_report_every_problem_with_file_line_and_column() {
    let dir = data_dir().join("bad");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    files.sort();
    assert!(files.len() >= 6);
    let mut failures = Vec::new();
    for f in files {
        let got = diagnostics(&f);
        let expected_path = f.with_extension("expected");
        let want = std::fs::read_to_string(&expected_path).unwrap_or_default();
        if got != want {
            failures.push(format!("== {}\n-- expected:\n{want}-- got:\n{got}", f.display()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_repository_pipeline_validates_in_every_profile() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../pipeline.yaml");
    let plans = pipeline::cli::load_all(&root).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = plans.iter().map(|p| p.profile.as_str()).collect();
    assert_eq!(names, vec!["quick", "paper", "paper-residuals"]);
    // The paper profile publishes its release apart from the quick profile's scratch output.
    let reports: Vec<PathBuf> = plans
        .iter()
        .map(|p| p.reports_dir.strip_prefix(root.parent().unwrap()).unwrap().to_path_buf())
        .collect();
    assert_eq!(reports, ["reports", "reports/paper", "reports/paper-residuals"].map(PathBuf::from));
    for p in &plans {
        for id in p.figures.keys() {
            let i = p.targets()[id];
            assert!(!p.deps(i).is_empty(), "profile {}: figure {id} has no input", p.profile);
        }
    }
    let (quick, paper) = (&plans[0], &plans[1]);
    assert!(quick.tasks().len() < paper.tasks().len());
    // Paper: tetrahedra N = 100, 400, 1600 x 4 seeds x {variable, fixed} jams, each with a phi_J.
    let tet_phij = paper
        .tasks()
        .iter()
        .filter(|t| t.kind == TaskKind::PhiJ && t.studies.contains(&"tetrahedra".to_string()))
        .count();
    assert_eq!(tet_phij, 3 * 4 * 2);
    // Quick speed sweep: L-BFGS at 2 tolerances x 2 ladder lengths x 3 memories, FIRE and CG
    // at 2 x 2 without a memory axis: 20 phi_J estimates of its one realization.
    let speed: Vec<&str> = quick
        .tasks()
        .iter()
        .filter(|t| t.kind == TaskKind::PhiJ && t.studies.contains(&"speed".to_string()))
        .map(|t| t.name.as_str())
        .collect();
    assert_eq!(speed.len(), 20, "{speed:?}");
    // (The m120 variant at the profile's tolerance and ladder equals its defaults and shares
    // the tetrahedra study's task and name.)
    for (m, named) in [("m10", 4), ("m120", 3), ("m250", 4)] {
        let with: Vec<&&str> = speed.iter().filter(|n| n.ends_with(&format!("-{m}"))).collect();
        assert_eq!(with.len(), named, "{m}: {with:?}");
        assert!(with.iter().all(|n| n.contains("/lbfgs-")), "{with:?}");
    }
    // The protocols studies sweep the rungs' stop rule and the tolerance over the paper's N = 400
    // realizations: 8 tetrahedron and 4 cube realizations x 4 variants. The settled variant at
    // the profile's tolerance is the tetrahedra (cubes) study's own computation, the residual
    // one the paper-residuals profile's, and all four variants at a tolerance share one jam.
    let residuals = &plans[2];
    for (study, of, realizations) in
        [("protocols-tetrahedra", "tetrahedra", 8), ("protocols-cubes", "cubes", 4)]
    {
        let phij: Vec<_> = paper
            .tasks()
            .iter()
            .filter(|t| t.kind == TaskKind::PhiJ && t.studies.contains(&study.to_string()))
            .collect();
        assert_eq!(phij.len(), 4 * realizations, "{study}");
        let shared = phij.iter().filter(|t| t.studies.contains(&of.to_string())).count();
        assert_eq!(shared, realizations, "{study}: settled variants at 1e-4 shared with {of}");
        let in_residuals = |t: &&&pipeline::TaskSpec| {
            residuals
                .tasks()
                .iter()
                .any(|r| r.identity == t.identity && r.studies.contains(&of.to_string()))
        };
        assert_eq!(
            phij.iter().filter(in_residuals).count(),
            realizations,
            "{study}: residual variants at 1e-4 are paper-residuals' {of}"
        );
        let jams = paper
            .tasks()
            .iter()
            .filter(|t| t.kind == TaskKind::Jam && t.studies.contains(&study.to_string()))
            .count();
        assert_eq!(jams, 2 * realizations, "{study}: one jam per tolerance");
    }
    // The shear study's N = 100 jams are the tetrahedra study's (same computation, one task).
    let shared =
        paper.tasks().iter().filter(|t| t.kind == TaskKind::Jam && t.studies.len() > 1).count();
    assert!(shared >= 2, "{shared}");
}
