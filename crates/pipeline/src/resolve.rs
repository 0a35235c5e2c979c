//! Stage two of loading: merge defaults and profile overrides into each study, validate every
//! value, and report all problems at once with the position the offending value came from.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::error::{show_f64, Diagnostic, Diagnostics, Error, Result};
use crate::spec::{
    self, AnalysisSpec, DefaultsSpec, LadderSpec, OverrideSpec, PipelineSpec, ProfileSpec,
    ProtocolSpec, ShapeKind, ShearKind, Source, StudySpec,
};
use crate::study::{
    Analysis, AnalyzeAt, Ladder, Protocol, Shape, ShearSchedule, StopRule, Study, Tolerances,
    Variant,
};
use crate::yaml_loc::YamlPath;

/// Schema version of `pipeline.yaml` this crate reads.
pub const PIPELINE_VERSION: u32 = 1;

/// The loaded pipeline at one profile: what the expansion needs.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The profile applied.
    pub profile: String,
    /// All profile names, sorted.
    pub profiles: Vec<String>,
    /// Directory of `pipeline.yaml`.
    pub root: PathBuf,
    /// Cache directory (absolute or relative to the working directory).
    pub cache_dir: PathBuf,
    /// Report directory.
    pub reports_dir: PathBuf,
    /// Figure id -> caption.
    pub figures: BTreeMap<String, String>,
    /// Studies in `pipeline.yaml` order.
    pub studies: Vec<Study>,
}

/// Where a value came from.
#[derive(Clone)]
struct At<'a> {
    src: &'a Source,
    path: YamlPath,
}

impl At<'_> {
    fn diag(&self, msg: impl Into<String>) -> Diagnostic {
        self.src.at(&self.path, msg)
    }
    fn item(&self, i: usize) -> At<'_> {
        At { src: self.src, path: self.path.index(i) }
    }
}

/// One layer of a field-wise merge.
struct Layer<'a, S> {
    spec: Option<&'a S>,
    src: &'a Source,
    path: YamlPath,
}

impl<'a, S> Layer<'a, S> {
    fn sub<T>(&self, key: &str, get: impl Fn(&'a S) -> Option<&'a T>) -> Layer<'a, T> {
        Layer { spec: self.spec.and_then(get), src: self.src, path: self.path.key(key) }
    }
}

fn pick<'a, S, V>(
    layers: &[Layer<'a, S>],
    field: &str,
    get: impl Fn(&'a S) -> Option<V>,
) -> Option<(V, At<'a>)> {
    layers.iter().find_map(|l| {
        let v = get(l.spec?)?;
        Some((v, At { src: l.src, path: l.path.key(field) }))
    })
}

/// Index of the first layer that sets a field (0 is the most specific), if any.
fn layer_of<'a, S, V>(layers: &[Layer<'a, S>], get: impl Fn(&'a S) -> Option<V>) -> Option<usize> {
    layers.iter().position(|l| l.spec.is_some_and(|s| get(s).is_some()))
}

struct Ctx {
    diags: Vec<Diagnostic>,
}

impl Ctx {
    fn push(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    /// A required value absent from every layer.
    fn missing(&mut self, study: &Source, path: &str, layers_hint: &str) {
        let p = YamlPath::parse_serde(path);
        self.push(
            study.at_key(&p, format!("missing `{path}`: expected it in the study{layers_hint}")),
        );
    }

    fn positive(&mut self, v: f64, at: &At, what: &str) -> f64 {
        if !(v.is_finite() && v > 0.0) {
            self.push(at.diag(format!("{what} must be a positive finite number, found {v}")));
        }
        v
    }

    fn at_least(&mut self, v: u64, min: u64, at: &At, what: &str) -> u64 {
        if v < min {
            self.push(at.diag(format!("{what} must be at least {min}, found {v}")));
        }
        v
    }

    fn in_range(&mut self, v: u64, min: u64, max: u64, at: &At, what: &str) -> u64 {
        if !(min..=max).contains(&v) {
            self.push(at.diag(format!("{what} must lie in {min}..={max}, found {v}")));
        }
        v
    }
}

/// Largest accepted `protocol.lbfgs_memory` (pairs; the memory held grows with it, see there).
const MAX_LBFGS_MEMORY: u64 = 1024;

/// Largest size N a study may ask for (grains; the engine gets the same limit). A jam
/// holds a few kB per grain, so 10^6 grains are a few GB.
pub const MAX_GRAINS: u64 = 1_000_000;

/// Largest number of periods of an oscillatory shear schedule: each period is one task of the
/// plan (`shear/.../cycleK`).
pub const MAX_CYCLES: u64 = 1000;

/// Largest `steps_per_period` (oscillatory) or `steps` (ramp, each way) of a shear schedule:
/// each step is one minimization of a shear task.
pub const MAX_SHEAR_STEPS: u64 = 100_000;

/// Smallest `steps_per_period` the engine accepts (`sim::protocol::Schedule`).
pub const MIN_STEPS_PER_PERIOD: u64 = 4;

/// Largest `protocol.threads` (one minimization's thread demand; the executor gives each task
/// its own thread pool).
pub const MAX_THREADS: u64 = 1024;

/// Largest number of RDF bins the analysis accepts (`analysis::rdf`: at most 10^6 bins of
/// width `rdf_r_max / rdf_bins`).
pub const MAX_RDF_BINS: u64 = 1_000_000;

/// Smallest `protocol.phi_init`: a start more dilute only adds compression before the jam
/// (measured: 20 spheres from 1e-20 had not compressed at all after 100 iterations), and below
/// about 1e-150 the initial cell's metric overflows (the jam then fails on a non-finite metric).
pub const MIN_PHI_INIT: f64 = 1e-6;

/// Largest `analysis.rdf_r_max` (R_min), five times the paper's 4. The pair search of g(r)
/// costs ~ N r_max^3: measured 0.06 s for 64 spheres at 20 R_min and 0.38 s at 40, and 337 s
/// for 27 tetrahedra at 1000 (the analysis' own limit, `analysis::rdf::RdfSettings`), which
/// for N = 1600 would be hours. A root test runs the analysis at this limit.
pub const MAX_RDF_R_MAX: f64 = 20.0;

/// Largest number of protocol variants a sweep may expand into (the product of its lists).
pub const MAX_VARIANTS: usize = 10_000;

/// Largest number of jams one study may expand into (shapes x seeds over all sizes x cells x
/// sweep variants); every jam brings its ladder, phi_J, analysis and shear tasks.
pub const MAX_JAMS_PER_STUDY: usize = 1_000_000;

const DEFAULTS_HINT: &str = " or in `defaults` of pipeline.yaml";

fn is_name(s: &str) -> bool {
    !s.is_empty()
        && s.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-' || c == '_')
}

/// Check a list is non-empty and without repeats; report repeats at the repeated item.
fn distinct<T: PartialEq + std::fmt::Debug>(ctx: &mut Ctx, list: &[T], at: &At, what: &str) {
    if list.is_empty() {
        ctx.push(at.diag(format!("{what} must not be empty")));
    }
    for (i, x) in list.iter().enumerate() {
        if list[..i].contains(x) {
            ctx.push(at.item(i).diag(format!("{what} lists {x:?} twice")));
        }
    }
}

/// Load `pipeline.yaml` and its studies and resolve them at `profile` (the file's
/// `default_profile` when `None`). Every problem in every file is reported at once.
pub fn resolve(pipeline_path: &Path, profile: Option<&str>) -> Result<Resolved> {
    let pipeline_src = Source::read(pipeline_path).map_err(|e| Error::io(pipeline_path, e))?;
    let pipeline_spec: PipelineSpec =
        spec::parse_file(&pipeline_src).map_err(|d| Error::Invalid(Diagnostics(d)))?;
    let mut ctx = Ctx { diags: Vec::new() };
    let root = pipeline_path.parent().map(Path::to_path_buf).unwrap_or_default();
    let r = YamlPath::root();

    match pipeline_spec.version {
        Some(PIPELINE_VERSION) => {}
        Some(v) => ctx.push(pipeline_src.at(
            &r.key("version"),
            format!("unsupported version {v}: expected {PIPELINE_VERSION}"),
        )),
        None => ctx.push(
            pipeline_src
                .at(&r, format!("missing `version`: expected `version: {PIPELINE_VERSION}`")),
        ),
    }
    let figures = pipeline_spec.figures.clone().unwrap_or_default();
    if figures.is_empty() {
        ctx.push(
            pipeline_src.at_key(&r.key("figures"), "`figures` must declare at least one figure id"),
        );
    }
    for id in figures.keys() {
        if !is_name(id) {
            ctx.push(pipeline_src.at_key(
                &r.key("figures").key(id),
                format!("figure id `{id}` must be lowercase letters, digits, `-` or `_`"),
            ));
        }
    }
    let profiles = pipeline_spec.profiles.clone().unwrap_or_default();
    if profiles.is_empty() {
        ctx.push(
            pipeline_src.at_key(&r.key("profiles"), "`profiles` must define at least one profile"),
        );
    }
    let default_profile = match &pipeline_spec.default_profile {
        Some(p) if profiles.contains_key(p) => Some(p.clone()),
        Some(p) => {
            ctx.push(pipeline_src.at(
                &r.key("default_profile"),
                format!(
                    "default profile `{p}` is not defined; expected one of: {}",
                    list(profiles.keys())
                ),
            ));
            None
        }
        None => {
            ctx.push(
                pipeline_src.at(&r, "missing `default_profile`: expected the name of a profile"),
            );
            None
        }
    };
    let profile_name = match profile {
        Some(p) if profiles.contains_key(p) => Some(p.to_string()),
        Some(p) => {
            ctx.push(pipeline_src.at_key(
                &r.key("profiles"),
                format!("unknown profile `{p}`: expected one of: {}", list(profiles.keys())),
            ));
            None
        }
        None => default_profile,
    };

    // Study files.
    let study_paths = pipeline_spec.studies.clone().unwrap_or_default();
    if study_paths.is_empty() {
        ctx.push(
            pipeline_src.at_key(&r.key("studies"), "`studies` must list at least one study file"),
        );
    }
    let mut sources = Vec::new();
    // A study that did not load (unreadable, malformed, no valid name) may be the one a profile
    // overrides: its override is then not reported as naming an unknown study.
    let mut some_study_unnamed = false;
    for (i, rel) in study_paths.iter().enumerate() {
        let at = r.key("studies").index(i);
        if study_paths[..i].contains(rel) {
            ctx.push(pipeline_src.at(&at, format!("study file `{rel}` is listed twice")));
            continue;
        }
        let path = root.join(rel);
        match Source::read(&path) {
            Ok(src) => sources.push(src),
            Err(e) => {
                ctx.push(pipeline_src.at(
                    &at,
                    format!("cannot read study file `{rel}` (relative to pipeline.yaml): {e}"),
                ));
                some_study_unnamed = true;
            }
        }
    }
    let mut specs = Vec::new();
    for src in &sources {
        match spec::parse_file::<StudySpec>(src) {
            Ok(s) => specs.push((src, s)),
            Err(d) => {
                ctx.diags.extend(d);
                some_study_unnamed = true;
            }
        }
    }

    // Names, and profile overrides that must name existing studies (checked for every
    // profile, so `check` catches a typo in a profile that is not the one selected).
    let mut names: BTreeMap<String, usize> = BTreeMap::new();
    for (k, (src, s)) in specs.iter().enumerate() {
        match &s.name {
            None => {
                ctx.push(src.at(&r, "missing `name`: expected the study's name"));
                some_study_unnamed = true;
            }
            Some(n) if !is_name(n) => {
                ctx.push(src.at(
                    &r.key("name"),
                    format!("study name `{n}` must be lowercase letters, digits, `-` or `_`"),
                ));
                some_study_unnamed = true;
            }
            Some(n) => {
                if let Some(&j) = names.get(n) {
                    ctx.push(src.at(
                        &r.key("name"),
                        format!(
                            "study name `{n}` is already used by {}",
                            specs[j].0.path.display()
                        ),
                    ));
                } else {
                    names.insert(n.clone(), k);
                }
            }
        }
    }
    for (pname, p) in &profiles {
        for sname in p.studies.iter().flat_map(|m| m.keys()) {
            if !names.contains_key(sname) && !some_study_unnamed {
                ctx.push(pipeline_src.at_key(
                    &r.key("profiles").key(pname).key("studies").key(sname),
                    format!(
                        "profile `{pname}` overrides unknown study `{sname}`; expected one of: {}",
                        list(names.keys())
                    ),
                ));
            }
        }
    }

    let mut studies = Vec::new();
    if let Some(pn) = &profile_name {
        let prof = &profiles[pn];
        for (src, s) in &specs {
            if let Some(st) =
                resolve_study(&mut ctx, &pipeline_src, &pipeline_spec, pn, prof, src, s)
            {
                studies.push(st);
            }
        }
        // Every declared figure must be fed in this profile, and studies feed only declared ones.
        let fed: BTreeSet<&str> =
            studies.iter().flat_map(|s| s.figures.iter().map(String::as_str)).collect();
        for id in figures.keys() {
            if !fed.contains(id.as_str()) && ctx.diags.is_empty() {
                ctx.push(pipeline_src.at_key(
                    &r.key("figures").key(id),
                    format!("figure `{id}` is declared but no study feeds it in profile `{pn}`"),
                ));
            }
        }
        for (src, s) in &specs {
            for (i, f) in s.figures.iter().flatten().enumerate() {
                if !figures.contains_key(f) {
                    ctx.push(src.at(
                        &r.key("figures").index(i),
                        format!(
                            "unknown figure `{f}`: expected one declared in pipeline.yaml ({})",
                            list(figures.keys())
                        ),
                    ));
                }
            }
        }
    }

    // The cache and report directories: blank values name the pipeline's own directory, and
    // the cache must be a directory of its own (crate::dirs).
    let blank = |at: YamlPath, key: &str| {
        pipeline_src.at(&at, format!("`{key}` is blank: expected a directory path, relative to pipeline.yaml (such as `{key}: {}`)", key.trim_end_matches("_dir")))
    };
    for (v, key) in
        [(&pipeline_spec.cache_dir, "cache_dir"), (&pipeline_spec.reports_dir, "reports_dir")]
    {
        if v.as_deref().is_some_and(crate::dirs::is_blank) {
            ctx.push(blank(r.key(key), key));
        }
    }
    for (pname, p) in &profiles {
        if p.reports_dir.as_deref().is_some_and(crate::dirs::is_blank) {
            ctx.push(blank(r.key("profiles").key(pname).key("reports_dir"), "reports_dir"));
        }
    }
    let dir = |v: &Option<String>, dflt: &str| root.join(v.as_deref().unwrap_or(dflt));
    let (reports_dir, reports_at) = match profile_name
        .as_ref()
        .and_then(|p| profiles[p].reports_dir.as_ref().map(|d| (p, d)))
    {
        Some((p, d)) => (root.join(d), Some(r.key("profiles").key(p).key("reports_dir"))),
        None => (
            dir(&pipeline_spec.reports_dir, "reports"),
            pipeline_spec.reports_dir.as_ref().map(|_| r.key("reports_dir")),
        ),
    };
    // A blank JAMFLOW_CACHE_DIR is reported after the files' problems.
    let env_value = cache_dir_override(&root, std::env::var_os(CACHE_DIR_ENV).as_deref());
    let env_cache = env_value.as_ref().ok().cloned().flatten();
    let cache_dir = env_cache.clone().unwrap_or_else(|| dir(&pipeline_spec.cache_dir, "cache"));
    let cache_problem = ctx
        .diags
        .is_empty()
        .then(|| crate::dirs::cache_dir_problem(&cache_dir, &root, &reports_dir))
        .flatten();
    if let (Some(problem), None) = (&cache_problem, &env_cache) {
        // Point at the key that chose the cache directory, else at the report directory that
        // collides with the default one, else at the file.
        let at = match (&pipeline_spec.cache_dir, &reports_at) {
            (Some(_), _) => r.key("cache_dir"),
            (None, Some(at)) => at.clone(),
            (None, None) => r.clone(),
        };
        ctx.push(pipeline_src.at(&at, format!("cache directory {problem}")));
    }
    if !ctx.diags.is_empty() {
        let mut d = Diagnostics(ctx.diags);
        d.normalize();
        return Err(Error::Invalid(d));
    }
    env_value?;
    if let (Some(problem), Some(_)) = (cache_problem, &env_cache) {
        let value =
            std::env::var_os(CACHE_DIR_ENV).unwrap_or_default().to_string_lossy().into_owned();
        return Err(Error::BadEnv {
            var: CACHE_DIR_ENV,
            value,
            expected: format!("the cache directory {problem}"),
        });
    }
    Ok(Resolved {
        profile: profile_name.unwrap_or_default(),
        profiles: profiles.keys().cloned().collect(),
        root: root.clone(),
        cache_dir,
        reports_dir,
        figures,
        studies,
    })
}

/// Environment variable that, when set, replaces the pipeline's `cache_dir` for every command
/// (run, plan, dag, cache, slurm — Slurm jobs inherit the submitting environment): e.g. a
/// scratch file system on a cluster, or a cache kept outside a checkout that is re-cloned. A
/// relative value is taken from the pipeline file's directory, like `cache_dir` itself. An
/// empty or all-whitespace value is an error (unset the variable to use `cache_dir`), and
/// errors opening a cache it names say so.
pub const CACHE_DIR_ENV: &str = "JAMFLOW_CACHE_DIR";

/// The cache directory [`CACHE_DIR_ENV`] asks for, if any (`value` is the variable's value).
pub fn cache_dir_override(root: &Path, value: Option<&std::ffi::OsStr>) -> Result<Option<PathBuf>> {
    let Some(v) = value else { return Ok(None) };
    if v.to_string_lossy().trim().is_empty() {
        return Err(Error::BadEnv {
            var: CACHE_DIR_ENV,
            value: v.to_string_lossy().into_owned(),
            expected: "expected a directory path (unset it to use the pipeline's cache_dir)".into(),
        });
    }
    Ok(Some(root.join(v)))
}

fn list<'a>(it: impl Iterator<Item = &'a String>) -> String {
    let v: Vec<&str> = it.map(String::as_str).collect();
    if v.is_empty() {
        "(none)".into()
    } else {
        v.join(", ")
    }
}

#[allow(clippy::too_many_arguments)]
fn resolve_study(
    ctx: &mut Ctx,
    pipeline_src: &Source,
    pipeline_spec: &PipelineSpec,
    pname: &str,
    prof: &ProfileSpec,
    src: &Source,
    s: &StudySpec,
) -> Option<Study> {
    let before = ctx.diags.len();
    let r = YamlPath::root();
    let name = s.name.clone().unwrap_or_default();
    let study_override: Option<&OverrideSpec> = prof.studies.as_ref().and_then(|m| m.get(&name));
    let override_path = r.key("profiles").key(pname).key("studies").key(&name);
    let override_layer =
        Layer { spec: study_override, src: pipeline_src, path: override_path.clone() };
    let study_layer = Layer { spec: Some(s), src, path: r.clone() };
    let profile_defaults = Layer {
        spec: prof.defaults.as_ref(),
        src: pipeline_src,
        path: r.key("profiles").key(pname).key("defaults"),
    };
    let global_defaults =
        Layer { spec: pipeline_spec.defaults.as_ref(), src: pipeline_src, path: r.key("defaults") };

    // Shapes.
    let mut shapes = Vec::new();
    match &s.shapes {
        None => ctx.missing(src, "shapes", ""),
        Some(list) if list.is_empty() => {
            ctx.push(src.at_key(&r.key("shapes"), "`shapes` must not be empty"))
        }
        Some(list) => {
            for (i, sh) in list.iter().enumerate() {
                let at = r.key("shapes").index(i);
                let s_override = study_override
                    .and_then(|o| o.s.as_ref())
                    .map(|v| (v, At { src: pipeline_src, path: override_path.key("s") }));
                match (sh.kind, &sh.s) {
                    (ShapeKind::Octahedral, None) => ctx.push(src.at(
                        &at,
                        "octahedral shape needs `s`: a list of shape parameters in [0, 1]",
                    )),
                    (ShapeKind::Octahedral, Some(values)) => {
                        let (values, vat) =
                            s_override.unwrap_or((values, At { src, path: at.key("s") }));
                        distinct(ctx, values, &vat, "`s`");
                        for (j, &x) in values.iter().enumerate() {
                            // Only valid shapes go on to the checks below that compute with
                            // their geometry (the dilute-cell rule).
                            if (0.0..=1.0).contains(&x) {
                                shapes.push(Shape::Octahedral { s: x });
                            } else {
                                ctx.push(vat.item(j).diag(format!(
                                    "shape parameter s must lie in [0, 1], found {x}"
                                )));
                            }
                        }
                    }
                    (k, Some(_)) => ctx.push(src.at_key(
                        &at.key("s"),
                        format!(
                            "`s` applies to octahedral shapes only, not to {}",
                            format!("{k:?}").to_lowercase()
                        ),
                    )),
                    (ShapeKind::Tetrahedron, None) => shapes.push(Shape::Tetrahedron),
                    (ShapeKind::Cube, None) => shapes.push(Shape::Cube),
                    (ShapeKind::Sphere, None) => shapes.push(Shape::Sphere),
                }
            }
        }
    }

    if let (Some(_), Some(list)) = (study_override.and_then(|o| o.s.as_ref()), &s.shapes) {
        if !list.iter().any(|sh| sh.kind == ShapeKind::Octahedral) {
            ctx.push(pipeline_src.at_key(
                &override_path.key("s"),
                format!("profile `{pname}` overrides `s` of study `{name}`, which has no octahedral shape: expected no `s` here"),
            ));
        }
    }

    // Sizes and seeds.
    let sizes = pick(
        &[Layer { spec: study_override, src: pipeline_src, path: override_path.clone() }],
        "sizes",
        |o| o.sizes.clone(),
    )
    .or_else(|| pick(std::slice::from_ref(&study_layer), "sizes", |s| s.sizes.clone()));
    let seeds = pick(std::slice::from_ref(&override_layer), "seeds", |o| o.seeds.clone())
        .or_else(|| pick(std::slice::from_ref(&study_layer), "seeds", |s| s.seeds.clone()));
    let by_size =
        pick(std::slice::from_ref(&override_layer), "seeds_by_size", |o| o.seeds_by_size.clone())
            .or_else(|| {
                pick(std::slice::from_ref(&study_layer), "seeds_by_size", |s| {
                    s.seeds_by_size.clone()
                })
            });
    let mut realizations = Vec::new();
    if seeds.is_none() && by_size.is_none() {
        ctx.missing(src, "seeds", "");
    }
    match &sizes {
        None => ctx.missing(src, "sizes", ""),
        Some((sz, at)) => {
            distinct(ctx, sz, at, "`sizes`");
            for (i, &n) in sz.iter().enumerate() {
                ctx.in_range(n, 1, MAX_GRAINS, &at.item(i), "a size N (grains)");
            }
            if let Some((m, mat)) = &by_size {
                for (n, list) in m {
                    let lat = At { src: mat.src, path: mat.path.key(&n.to_string()) };
                    if !sz.contains(n) {
                        ctx.push(mat.src.at_key(&lat.path, format!("`seeds_by_size` names N = {n}, which is not among the sizes {sz:?}")));
                    }
                    distinct(ctx, list, &lat, "seeds");
                }
            }
            for &n in sz {
                match (by_size.as_ref().and_then(|(m, _)| m.get(&n)), &seeds) {
                    (Some(list), _) => realizations.push((n, list.clone())),
                    (None, Some((list, _))) => realizations.push((n, list.clone())),
                    (None, None) => {
                        // Only some sizes have per-size seeds.
                        ctx.push(src.at_key(&r.key("seeds_by_size"), format!("N = {n} has no seeds: expected `seeds` or an entry for {n} in `seeds_by_size`")));
                    }
                }
            }
            if let Some((list, at)) = &seeds {
                distinct(ctx, list, at, "`seeds`");
            }
        }
    }
    let mut cells = Vec::new();
    match &s.cells {
        None => ctx.missing(src, "cells", ""),
        Some(c) => {
            distinct(ctx, c, &At { src, path: r.key("cells") }, "`cells`");
            cells = c.clone();
        }
    }

    // Ladder, protocol, analysis: field-wise over four layers.
    let ladder_layers = [
        override_layer.sub("ladder", |o| o.ladder.as_ref()),
        study_layer.sub("ladder", |s| s.ladder.as_ref()),
        profile_defaults.sub("ladder", |d: &DefaultsSpec| d.ladder.as_ref()),
        global_defaults.sub("ladder", |d: &DefaultsSpec| d.ladder.as_ref()),
    ];
    let ladder = resolve_ladder(ctx, src, &ladder_layers);
    let proto_layers = [
        override_layer.sub("protocol", |o| o.protocol.as_ref()),
        study_layer.sub("protocol", |s| s.protocol.as_ref()),
        profile_defaults.sub("protocol", |d: &DefaultsSpec| d.protocol.as_ref()),
        global_defaults.sub("protocol", |d: &DefaultsSpec| d.protocol.as_ref()),
    ];
    let (protocol, threads) = resolve_protocol(ctx, src, &proto_layers);
    // The jam's dilute random initial state must hold N grains (sim::protocol::initial_state).
    if let (Some(p), Some((sz, at))) = (&protocol, &sizes) {
        for (i, &n) in sz.iter().enumerate().filter(|(_, &n)| (1..=MAX_GRAINS).contains(&n)) {
            let tightest = shapes
                .iter()
                .filter(|sh| !sh.fits_dilute_cell(n, p.phi_init))
                .max_by(|a, b| a.circumradius().total_cmp(&b.circumradius()));
            if let Some(sh) = tightest {
                let least = sh
                    .min_dilute_n(p.phi_init)
                    .map_or(String::new(), |m| format!("N >= {m} (or a smaller phi_init)"));
                ctx.push(at.item(i).diag(format!(
                    "N = {n} is too small for the dilute initial cell of {} at phi_init = {}: expected {least}",
                    sh.label(),
                    p.phi_init,
                )));
            }
        }
    }
    let an_layers = [
        override_layer.sub("analysis", |o| o.analysis.as_ref()),
        study_layer.sub("analysis", |s| s.analysis.as_ref()),
        profile_defaults.sub("analysis", |d: &DefaultsSpec| d.analysis.as_ref()),
        global_defaults.sub("analysis", |d: &DefaultsSpec| d.analysis.as_ref()),
    ];
    let (analysis, analyze_at) = resolve_analysis(ctx, src, &an_layers);

    // Shear.
    let mut shear = Vec::new();
    let shear_override = study_override.and_then(|o| o.shear.as_ref());
    let sov_at = |f: &str| At { src: pipeline_src, path: override_path.key("shear").key(f) };
    for (i, sh) in s.shear.iter().flatten().enumerate() {
        let at = At { src, path: r.key("shear").index(i) };
        if !is_name(&sh.name) {
            ctx.push(at.src.at(
                &at.path.key("name"),
                format!("shear name `{}` must be lowercase letters, digits, `-` or `_`", sh.name),
            ));
        }
        if s.shear.iter().flatten().take(i).any(|o| o.name == sh.name) {
            ctx.push(at.src.at(
                &at.path.key("name"),
                format!("shear schedule `{}` is defined twice", sh.name),
            ));
        }
        let field = |f: &str| At { src, path: at.path.key(f) };
        let foreign = |ctx: &mut Ctx, present: bool, f: &str, kind: &str, hint: &str| {
            if present {
                ctx.push(src.at_key(
                    &at.path.key(f),
                    format!("`{f}` does not apply to {kind} schedules{hint}"),
                ));
            }
        };
        match sh.kind {
            ShearKind::Oscillatory => {
                foreign(
                    ctx,
                    sh.max_over_p.is_some(),
                    "max_over_p",
                    "oscillatory",
                    "; expected amplitude_over_p",
                );
                foreign(
                    ctx,
                    sh.steps.is_some(),
                    "steps",
                    "oscillatory",
                    "; expected steps_per_period",
                );
                let req = |ctx: &mut Ctx, v: Option<f64>, f: &str| match v {
                    Some(x) => ctx.positive(x, &field(f), &format!("`{f}`")),
                    None => {
                        ctx.push(src.at_key(
                            &at.path,
                            format!("oscillatory schedule `{}` needs `{f}`", sh.name),
                        ));
                        f64::NAN
                    }
                };
                let amplitude_over_p = req(ctx, sh.amplitude_over_p, "amplitude_over_p");
                let period = req(ctx, sh.period, "period");
                let int = |ctx: &mut Ctx,
                           own: Option<u64>,
                           o: Option<u64>,
                           f: &str,
                           min: u64,
                           max: u64| match (o, own) {
                    (Some(v), _) => ctx.in_range(v, min, max, &sov_at(f), &format!("`{f}`")),
                    (None, Some(v)) => ctx.in_range(v, min, max, &field(f), &format!("`{f}`")),
                    (None, None) => {
                        ctx.push(src.at_key(
                            &at.path,
                            format!("oscillatory schedule `{}` needs `{f}`", sh.name),
                        ));
                        0
                    }
                };
                let steps_per_period = int(
                    ctx,
                    sh.steps_per_period,
                    shear_override.and_then(|o| o.steps_per_period),
                    "steps_per_period",
                    MIN_STEPS_PER_PERIOD,
                    MAX_SHEAR_STEPS,
                );
                let cycles = int(
                    ctx,
                    sh.cycles,
                    shear_override.and_then(|o| o.cycles),
                    "cycles",
                    1,
                    MAX_CYCLES,
                );
                shear.push(ShearSchedule::Oscillatory {
                    name: sh.name.clone(),
                    amplitude_over_p,
                    period,
                    steps_per_period,
                    cycles,
                });
            }
            ShearKind::Ramp => {
                for f in ["amplitude_over_p", "period", "steps_per_period", "cycles"] {
                    let present = match f {
                        "amplitude_over_p" => sh.amplitude_over_p.is_some(),
                        "period" => sh.period.is_some(),
                        "steps_per_period" => sh.steps_per_period.is_some(),
                        _ => sh.cycles.is_some(),
                    };
                    foreign(ctx, present, f, "ramp", "; expected max_over_p and steps");
                }
                let max_over_p = match sh.max_over_p {
                    Some(x) => ctx.positive(x, &field("max_over_p"), "`max_over_p`"),
                    None => {
                        ctx.push(src.at_key(
                            &at.path,
                            format!("ramp schedule `{}` needs `max_over_p`", sh.name),
                        ));
                        f64::NAN
                    }
                };
                let steps = match (shear_override.and_then(|o| o.steps), sh.steps) {
                    (Some(v), _) => {
                        ctx.in_range(v, 1, MAX_SHEAR_STEPS, &sov_at("steps"), "`steps`")
                    }
                    (None, Some(v)) => {
                        ctx.in_range(v, 1, MAX_SHEAR_STEPS, &field("steps"), "`steps`")
                    }
                    (None, None) => {
                        ctx.push(src.at_key(
                            &at.path,
                            format!("ramp schedule `{}` needs `steps`", sh.name),
                        ));
                        0
                    }
                };
                shear.push(ShearSchedule::Ramp { name: sh.name.clone(), max_over_p, steps });
            }
        }
    }

    if let Some(o) = shear_override {
        let schedules: Vec<ShearKind> = s.shear.iter().flatten().map(|sh| sh.kind).collect();
        for (f, present, kind) in [
            ("steps_per_period", o.steps_per_period.is_some(), ShearKind::Oscillatory),
            ("cycles", o.cycles.is_some(), ShearKind::Oscillatory),
            ("steps", o.steps.is_some(), ShearKind::Ramp),
        ] {
            if present && !schedules.contains(&kind) {
                let which = if kind == ShearKind::Oscillatory { "oscillatory" } else { "ramp" };
                ctx.push(pipeline_src.at_key(
                    &override_path.key("shear").key(f),
                    format!("profile `{pname}` overrides shear `{f}` of study `{name}`, which has no {which} schedule: expected no `{f}` here"),
                ));
            }
        }
    }

    // Sweep -> variants.
    let sweep = pick(std::slice::from_ref(&override_layer), "sweep", |o| o.sweep.clone())
        .or_else(|| pick(std::slice::from_ref(&study_layer), "sweep", |s| s.sweep.clone()));
    let mut variants = Vec::new();
    if let (Some(protocol), Some(ladder)) = (&protocol, &ladder) {
        variants = expand_sweep(ctx, sweep.as_ref(), protocol, ladder);
    }
    if let Some((_, at)) = &sizes {
        let seeds: usize = realizations.iter().map(|(_, list)| list.len()).sum();
        let jams = [shapes.len(), cells.len(), variants.len()]
            .iter()
            .fold(seeds, |a, &b| a.saturating_mul(b));
        if jams > MAX_JAMS_PER_STUDY {
            ctx.push(at.src.at_key(
                &at.path,
                format!("study `{name}` expands into {jams} jams (shapes x seeds of every size x cells x sweep variants): expected at most {MAX_JAMS_PER_STUDY}"),
            ));
        }
    }

    // Figures.
    let figures = match &s.figures {
        None => {
            ctx.missing(src, "figures", "");
            Vec::new()
        }
        Some(f) => {
            distinct(ctx, f, &At { src, path: r.key("figures") }, "`figures`");
            f.clone()
        }
    };

    if ctx.diags.len() > before {
        return None;
    }
    Some(Study {
        name,
        description: s.description.clone().unwrap_or_default(),
        file: src.path.clone(),
        shapes,
        realizations,
        cells,
        variants,
        analysis: analysis?,
        analyze_at: analyze_at?,
        threads: threads?,
        shear,
        figures,
    })
}

fn resolve_ladder(ctx: &mut Ctx, src: &Source, layers: &[Layer<'_, LadderSpec>]) -> Option<Ladder> {
    let before = ctx.diags.len();
    let p_jam = match pick(layers, "p_jam", |l| l.p_jam) {
        Some((v, at)) => ctx.positive(v, &at, "`p_jam`"),
        None => {
            ctx.missing(src, "ladder.p_jam", DEFAULTS_HINT);
            f64::NAN
        }
    };
    let steps = match pick(layers, "steps", |l| l.steps.clone()) {
        Some((v, at)) => {
            let mut prev = p_jam;
            for (i, &p) in v.iter().enumerate() {
                let it = at.item(i);
                if !(p.is_finite() && p > 0.0) {
                    ctx.push(it.diag(format!(
                        "a ladder pressure must be a positive finite number, found {p}"
                    )));
                } else if p_jam.is_finite() && p_jam > 0.0 && p >= prev {
                    let what = if i == 0 {
                        format!("p_jam = {p_jam}")
                    } else {
                        format!("the previous step {prev}")
                    };
                    ctx.push(it.diag(format!(
                        "ladder pressures must decrease strictly: {p} is not below {what}"
                    )));
                }
                prev = p;
            }
            v
        }
        None => {
            ctx.missing(src, "ladder.steps", DEFAULTS_HINT);
            Vec::new()
        }
    };
    let fit_points = match pick(layers, "fit_points", |l| l.fit_points) {
        Some((v, at)) => {
            // A `fit_points` at least as specific as an empty ladder was meant for it (one
            // inherited from the defaults of a ladder with steps is not).
            if steps.is_empty()
                && layer_of(layers, |l| l.fit_points) <= layer_of(layers, |l| l.steps.as_ref())
            {
                ctx.push(at.diag(format!(
                    "`fit_points` does not apply to a ladder without steps (`steps: []`, the jammed packing only), found {v}: expected no `fit_points` or some steps"
                )));
            }
            if !steps.is_empty() && (v < 2 || v as usize > steps.len() + 1) {
                ctx.push(at.diag(format!(
                    "`fit_points` must lie in 2..={} (the ladder has {} packings), found {v}",
                    steps.len() + 1,
                    steps.len() + 1
                )));
            }
            v as usize
        }
        None if steps.is_empty() => 0,
        None => {
            ctx.missing(src, "ladder.fit_points", DEFAULTS_HINT);
            0
        }
    };
    (ctx.diags.len() == before).then_some(Ladder { p_jam, steps, fit_points })
}

fn resolve_protocol(
    ctx: &mut Ctx,
    src: &Source,
    layers: &[Layer<'_, ProtocolSpec>],
) -> (Option<Protocol>, Option<u64>) {
    let before = ctx.diags.len();
    let tol_layers: Vec<Layer<'_, spec::TolerancesSpec>> = layers
        .iter()
        .map(|l| l.sub("tolerances", |p: &ProtocolSpec| p.tolerances.as_ref()))
        .collect();
    macro_rules! req {
        ($layers:expr, $field:ident, $path:expr) => {
            match pick($layers, stringify!($field), |p| p.$field) {
                Some(v) => Some(v),
                None => {
                    ctx.missing(src, $path, DEFAULTS_HINT);
                    None
                }
            }
        };
    }
    let phi_init = req!(layers, phi_init, "protocol.phi_init").map(|(v, at)| {
        // The engine's random sequential addition needs a dilute state (sim::protocol::jam);
        // see MIN_PHI_INIT for the lower end.
        if !(MIN_PHI_INIT..0.5).contains(&v) {
            ctx.push(at.diag(format!(
                "`phi_init` must lie in [{MIN_PHI_INIT:e}, 0.5), found {}",
                show_f64(v)
            )));
        }
        v
    });
    let minimizer = req!(layers, minimizer, "protocol.minimizer").map(|(v, _)| v);
    let lbfgs_memory = req!(layers, lbfgs_memory, "protocol.lbfgs_memory").map(|(v, at)| {
        ctx.at_least(v, 1, &at, "`lbfgs_memory`");
        // Each stored pair holds 2 (6N + 6) f32: 1024 pairs of 1600 grains are 79 MB.
        if v > MAX_LBFGS_MEMORY {
            ctx.push(at.diag(format!(
                "`lbfgs_memory` must be at most {MAX_LBFGS_MEMORY} (stored pairs), found {v}"
            )));
        }
        v
    });
    let preconditioning = req!(layers, preconditioning, "protocol.preconditioning").map(|(v, _)| v);
    let max_iterations = req!(layers, max_iterations, "protocol.max_iterations")
        .map(|(v, at)| ctx.at_least(v, 1, &at, "`max_iterations`"));
    let threads = req!(layers, threads, "protocol.threads")
        .map(|(v, at)| ctx.in_range(v, 1, MAX_THREADS, &at, "`threads`"));
    let trace_every = req!(layers, trace_every, "protocol.trace_every").map(|(v, _)| v);
    // Optional (unlike the fields above): absent means the residual criterion alone.
    let stop = Some(pick(layers, "stop", |p| p.stop).map_or(StopRule::Residuals, |(v, _)| v));
    let gradient = req!(&tol_layers, gradient, "protocol.tolerances.gradient")
        .map(|(v, at)| ctx.positive(v, &at, "`gradient`"));
    let stress = req!(&tol_layers, stress, "protocol.tolerances.stress")
        .map(|(v, at)| ctx.positive(v, &at, "`stress`"));
    let energy = req!(&tol_layers, energy, "protocol.tolerances.energy")
        .map(|(v, at)| ctx.positive(v, &at, "`energy`"));
    if ctx.diags.len() > before {
        return (None, None);
    }
    let p = (|| {
        Some(Protocol {
            phi_init: phi_init?,
            minimizer: minimizer?,
            lbfgs_memory: lbfgs_memory?,
            preconditioning: preconditioning?,
            tolerances: Tolerances { gradient: gradient?, stress: stress?, energy: energy? },
            max_iterations: max_iterations?,
            trace_every: trace_every?,
            stop: stop?,
        })
    })();
    (p, threads)
}

fn resolve_analysis(
    ctx: &mut Ctx,
    src: &Source,
    layers: &[Layer<'_, AnalysisSpec>],
) -> (Option<Analysis>, Option<AnalyzeAt>) {
    let before = ctx.diags.len();
    macro_rules! req {
        ($field:ident) => {
            match pick(layers, stringify!($field), |a| a.$field) {
                Some(v) => Some(v),
                None => {
                    ctx.missing(src, concat!("analysis.", stringify!($field)), DEFAULTS_HINT);
                    None
                }
            }
        };
    }
    let at = req!(at).map(|(v, _)| v);
    let theta = req!(theta_ff_deg).map(|(v, at)| {
        if !(v > 0.0 && v <= 90.0) {
            ctx.push(at.diag(format!("`theta_ff_deg` must lie in (0, 90] degrees, found {v}")));
        }
        v
    });
    let bins = req!(rdf_bins).map(|(v, at)| ctx.in_range(v, 1, MAX_RDF_BINS, &at, "`rdf_bins`"));
    let rmax = req!(rdf_r_max).map(|(v, at)| {
        if !(v > 1.0 && v <= MAX_RDF_R_MAX) {
            ctx.push(at.diag(format!(
                "`rdf_r_max` (in R_min) must lie in (1, {MAX_RDF_R_MAX}], found {}",
                show_f64(v)
            )));
        }
        v
    });
    if let (Some((b, bat)), Some(r)) = (pick(layers, "rdf_bins", |a| a.rdf_bins), rmax) {
        // The analysis task's bin width and the analysis crate's test, exactly
        // (src/tasks/analyze.rs, analysis::rdf): r_max / bin_width may round above 10^6.
        let width = r / b.max(1) as f64;
        if b <= MAX_RDF_BINS && r > 1.0 && r <= MAX_RDF_R_MAX && r / width > 1e6 {
            ctx.push(bat.diag(format!("`rdf_bins` must lie in 1..={} here (the analysis' limit of 10^6 bins of width rdf_r_max / rdf_bins), found {b}", MAX_RDF_BINS - 1)));
        }
    }
    let bw = req!(kde_bandwidth_deg).map(|(v, at)| ctx.positive(v, &at, "`kde_bandwidth_deg`"));
    let rb = req!(random_baseline).map(|(v, _)| v);
    if ctx.diags.len() > before {
        return (None, None);
    }
    let a = Analysis {
        theta_ff_deg: theta.unwrap_or_default(),
        rdf_bins: bins.unwrap_or_default(),
        rdf_r_max: rmax.unwrap_or_default(),
        kde_bandwidth_deg: bw.unwrap_or_default(),
        random_baseline: rb.unwrap_or_default(),
    };
    (Some(a), at)
}

fn expand_sweep(
    ctx: &mut Ctx,
    sweep: Option<&(spec::SweepSpec, At<'_>)>,
    protocol: &Protocol,
    ladder: &Ladder,
) -> Vec<Variant> {
    let Some((sw, at)) = sweep else {
        return vec![Variant {
            label: String::new(),
            protocol: protocol.clone(),
            ladder: ladder.clone(),
        }];
    };
    let key = |k: &str| At { src: at.src, path: at.path.key(k) };
    let mins: Vec<Option<_>> = match &sw.minimizer {
        Some(v) => {
            distinct(ctx, v, &key("minimizer"), "`minimizer`");
            v.iter().map(|m| Some(*m)).collect()
        }
        None => vec![None],
    };
    let tols: Vec<Option<f64>> = match &sw.gradient_tolerance {
        Some(v) => {
            distinct(ctx, v, &key("gradient_tolerance"), "`gradient_tolerance`");
            for (i, &t) in v.iter().enumerate() {
                ctx.positive(t, &key("gradient_tolerance").item(i), "a gradient tolerance");
            }
            v.iter().map(|t| Some(*t)).collect()
        }
        None => vec![None],
    };
    let lens: Vec<Option<usize>> = match &sw.ladder_length {
        Some(v) => {
            distinct(ctx, v, &key("ladder_length"), "`ladder_length`");
            for (i, &k) in v.iter().enumerate() {
                if k < 1 || k as usize > ladder.steps.len() {
                    ctx.push(key("ladder_length").item(i).diag(format!(
                        "a ladder length must lie in 1..={} (the ladder's steps), found {k}",
                        ladder.steps.len()
                    )));
                }
            }
            v.iter().map(|k| Some(*k as usize)).collect()
        }
        None => vec![None],
    };
    let mems: Vec<Option<u64>> = match &sw.lbfgs_memory {
        Some(v) => {
            distinct(ctx, v, &key("lbfgs_memory"), "`lbfgs_memory`");
            for (i, &k) in v.iter().enumerate() {
                if !(1..=MAX_LBFGS_MEMORY).contains(&k) {
                    ctx.push(key("lbfgs_memory").item(i).diag(format!(
                        "an L-BFGS memory must lie in 1..={MAX_LBFGS_MEMORY} (stored pairs), found {k}"
                    )));
                }
            }
            v.iter().map(|k| Some(*k)).collect()
        }
        None => vec![None],
    };
    let stops: Vec<Option<StopRule>> = match &sw.stop {
        Some(v) => {
            distinct(ctx, v, &key("stop"), "`stop`");
            v.iter().map(|r| Some(*r)).collect()
        }
        None => vec![None],
    };
    // FIRE and CG have no memory axis (as below).
    let per_tol_and_len: usize =
        mins.iter()
            .map(|m| {
                if m.unwrap_or(protocol.minimizer) == spec::Minimizer::Lbfgs {
                    mems.len()
                } else {
                    1
                }
            })
            .sum();
    let product = per_tol_and_len
        .saturating_mul(tols.len())
        .saturating_mul(lens.len())
        .saturating_mul(stops.len());
    if product > MAX_VARIANTS {
        ctx.push(at.src.at_key(&at.path, format!("the sweep expands into {product} variants (the product of its lists): expected at most {MAX_VARIANTS}")));
        return Vec::new();
    }
    let mut out = Vec::new();
    for m in &mins {
        // FIRE and CG have no memory: one variant each, whatever the memory list.
        let lbfgs = m.unwrap_or(protocol.minimizer) == spec::Minimizer::Lbfgs;
        let mems_here: &[Option<u64>] = if lbfgs { &mems } else { &[None] };
        for t in &tols {
            for l in &lens {
                for (k, r) in mems_here.iter().flat_map(|k| stops.iter().map(move |r| (k, r))) {
                    let mut p = protocol.clone();
                    let mut lad = ladder.clone();
                    let mut label = Vec::new();
                    if let Some(m) = m {
                        p.minimizer = *m;
                        label.push(m.as_str().to_string());
                    }
                    if let Some(t) = t {
                        p.tolerances.gradient = *t;
                        label.push(format!("g{t:e}"));
                    }
                    if let Some(l) = l {
                        lad.steps.truncate(*l);
                        lad.fit_points = lad.fit_points.min(l + 1);
                        label.push(format!("L{l}"));
                    }
                    if let Some(k) = k {
                        p.lbfgs_memory = *k;
                        label.push(format!("m{k}"));
                    }
                    if let Some(r) = r {
                        p.stop = *r;
                        label.push(r.as_str().to_string());
                    }
                    out.push(Variant { label: label.join("-"), protocol: p, ladder: lad });
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsStr;

    #[test]
    fn cache_dir_override_is_taken_from_the_pipeline_directory_and_rejects_blank_values() {
        let root = Path::new("/data/study");
        assert_eq!(cache_dir_override(root, None).unwrap(), None);
        assert_eq!(
            cache_dir_override(root, Some(OsStr::new("scratch/c"))).unwrap(),
            Some(PathBuf::from("/data/study/scratch/c"))
        );
        assert_eq!(
            cache_dir_override(root, Some(OsStr::new("/scratch/c"))).unwrap(),
            Some(PathBuf::from("/scratch/c"))
        );
        for blank in ["", "   ", "\t"] {
            let e = cache_dir_override(root, Some(OsStr::new(blank))).unwrap_err();
            assert!(e.is_bad_input());
            assert!(
                e.to_string().starts_with(&format!(
                    "environment variable JAMFLOW_CACHE_DIR={blank:?}: expected a directory path"
                )),
                "{e}"
            );
        }
    }
}
