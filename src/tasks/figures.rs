//! The `figure` task kind: one SVG per figure id of `pipeline.yaml` (docs/design.md §6), drawn by the
//! `report` crate from the tables of the aggregates that feed it. Output: the figure's
//! `fig<id>.svg` (published to `reports/figures/`).
//!
//! Selection rules (documented here because the tables hold more than a figure shows): a
//! packing is "analysed" when its `t_order` is not null; scatter figures use analysed packings
//! at their ladder's first pressure (the jammed state); curves (RDF, trace) use the
//! smallest seed of each N and cell; the yield marks of Figs. 4 and 6 are the
//! `shear_summary` rows of their histories. The `spheres` validation figure is drawn here on the
//! report crate's chart API (`fig_spheres.svg`: φ_J and Z against N with O'Hern et al.'s φ_J
//! and the isostatic Z), as the report crate has no function for it.
//!
//! S2 is plotted in the paper's convention (`s2_literal` = 2 λ_max(Q) − 1, see
//! `report::figures::S2_AXIS`) with the random-orientation baseline at each N as a band;
//! φ_J marked unreliable (`phi_j_reliable` false) is drawn as an open marker; literature marks
//! come from `report::literature`.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{anyhow, bail, Result};

use pipeline::task::FigureParams;
use pipeline::{InputArtifact, TaskSpec};
use report::chart::band::{Band, BandAxis};
use report::chart::{write_figure, Axis, Colour, Figure, Marker, Panel, Series, Thumbnail};
use report::figures::{
    self as fig, CellFreedMark, ClusterBins, Curve, Group, MethodRun, RampData, RdfCurve,
    ScatterData, ShapeView, ShearSeries, TraceData, XyPoint,
};
use report::literature::{self, Mark};
use report::result_tables::{
    MethodRow, PackingRow, RdfRow, ShearRow, ShearSummaryRow, ThetaFfRow, TraceRow,
};
use report::scene::{Scene, SceneGrain};
use report::{Table, Value as Cell};

use super::records::{self, ThumbnailRecord};
use super::util::load_table;

/// Row access by column name.
struct Rows(Table);

impl Rows {
    fn len(&self) -> usize {
        self.0.len()
    }
    fn get(&self, c: &str, i: usize) -> Cell {
        self.0.column(c).map_or(Cell::Null, |col| col.get(i))
    }
    fn of(&self, c: &str, i: usize) -> Option<f64> {
        match self.get(c, i) {
            Cell::F64(v) => Some(v),
            Cell::U64(v) => Some(v as f64),
            Cell::I64(v) => Some(v as f64),
            _ => None,
        }
    }
    fn f(&self, c: &str, i: usize) -> f64 {
        self.of(c, i).unwrap_or(f64::NAN)
    }
    fn s(&self, c: &str, i: usize) -> String {
        match self.get(c, i) {
            Cell::Str(s) => s,
            _ => String::new(),
        }
    }
    fn u(&self, c: &str, i: usize) -> u64 {
        self.ou(c, i).unwrap_or(0)
    }
    fn ou(&self, c: &str, i: usize) -> Option<u64> {
        match self.get(c, i) {
            Cell::U64(v) => Some(v),
            _ => None,
        }
    }
    fn b(&self, c: &str, i: usize) -> bool {
        matches!(self.get(c, i), Cell::Bool(true))
    }
    fn ob(&self, c: &str, i: usize) -> Option<bool> {
        match self.get(c, i) {
            Cell::Bool(b) => Some(b),
            _ => None,
        }
    }
}

/// Legend note of the open markers of φ_J (packings.phi_j_reliable false).
const OPEN_PHI_J: &str = "open marker: φ_J unreliable (fewer than 3 converged rungs in its fit)";

/// Whether packing `i`'s φ_J is marked unreliable (null = not marked: drawn filled).
fn unreliable(pk: &Rows, i: usize) -> bool {
    pk.ob("phi_j_reliable", i) == Some(false)
}

/// Analysed packings at their first (jamming) pressure: the largest p_ext of each realization.
fn jammed(p: &Rows) -> Vec<usize> {
    /// A realization: study, shape, s (as text), N, seed, cell.
    type RealizationLabels = (String, String, String, u64, u64, String);
    let mut top: BTreeMap<RealizationLabels, (f64, usize)> = BTreeMap::new();
    for i in 0..p.len() {
        if p.of("t_order", i).is_none() {
            continue;
        }
        let k = (
            p.s("study", i),
            p.s("shape", i),
            format!("{:?}", p.of("s", i)),
            p.u("n", i),
            p.u("seed", i),
            p.s("cell", i),
        );
        let e = top.entry(k).or_insert((f64::NEG_INFINITY, i));
        if p.f("p_ext", i) > e.0 {
            *e = (p.f("p_ext", i), i);
        }
    }
    let mut v: Vec<usize> = top.into_values().map(|(_, i)| i).collect();
    v.sort();
    v
}

/// Groups of (x, y, x_err) points keyed by a label, in natural order of the labels (digit
/// runs compared as numbers: "N = 50" before "N = 100", "seed 2" before "seed 10").
fn groups(
    rows: &[usize],
    label: impl Fn(usize) -> String,
    xy: impl Fn(usize) -> (f64, f64, Option<f64>),
) -> Vec<Group> {
    groups_of(rows, label, |i| {
        let (x, y, x_err) = xy(i);
        XyPoint { x, y, x_err, y_err: None, open: false }
    })
}

/// [`groups`] of whole points (e.g. open where a φ_J is unreliable).
fn groups_of(
    rows: &[usize],
    label: impl Fn(usize) -> String,
    point: impl Fn(usize) -> XyPoint,
) -> Vec<Group> {
    let mut m: BTreeMap<Vec<NaturalPart>, (String, Vec<XyPoint>)> = BTreeMap::new();
    for &i in rows {
        let l = label(i);
        m.entry(natural_key(&l)).or_insert_with(|| (l, Vec::new())).1.push(point(i));
    }
    m.into_values().map(|(label, points)| Group { label, points }).collect()
}

/// Scatter data whose φ_J (x or y, as `phi_j_on_x`) is open where unreliable, with the legend
/// note for open markers.
fn phi_j_scatter(
    pk: &Rows,
    rows: &[usize],
    label: &dyn Fn(usize) -> String,
    other: &dyn Fn(usize) -> f64,
    phi_j_on_x: bool,
) -> ScatterData {
    let groups = groups_of(rows, label, |i| {
        let (phi_j, err) = (pk.f("phi_j", i), pk.of("phi_j_err", i));
        let open = unreliable(pk, i);
        if phi_j_on_x {
            XyPoint { x: phi_j, y: other(i), x_err: err, y_err: None, open }
        } else {
            XyPoint { x: other(i), y: phi_j, x_err: None, y_err: err, open }
        }
    });
    ScatterData { groups, open_note: Some(OPEN_PHI_J.into()), ..ScatterData::default() }
}

/// The random-orientation baseline of S2 (paper's convention, packings.s2_literal_random and
/// its sd) at each N among `rows`, as bands on `axis`. With groups by N (labels "N = n"),
/// each band takes its group's colour and the first carries one legend entry for all;
/// otherwise the bands are grey, one entry per N.
fn s2_baseline_bands(pk: &Rows, rows: &[usize], groups: &[Group], axis: BandAxis) -> Vec<Band> {
    let mut by_n: BTreeMap<u64, (f64, Option<f64>)> = BTreeMap::new();
    for &i in rows {
        if let Some(m) = pk.of("s2_literal_random", i) {
            by_n.entry(pk.u("n", i)).or_insert((m, pk.of("s2_literal_random_sd", i)));
        }
    }
    let colour_of = |n: u64| groups.iter().position(|g| g.label == format!("N = {n}"));
    let by_group = by_n.keys().all(|&n| colour_of(n).is_some());
    by_n.into_iter()
        .enumerate()
        .map(|(k, (n, (mean, sd)))| {
            let (label, colour) = match (by_group, colour_of(n)) {
                (true, Some(c)) => (
                    if k == 0 {
                        fig::s2_baseline_label("at each N, colour of its N")
                    } else {
                        String::new()
                    },
                    Colour::Palette(c),
                ),
                _ => (fig::s2_baseline_label(&format!("N = {n}")), Colour::Grey),
            };
            fig::s2_baseline_band(&label, axis, mean, sd, colour)
        })
        .collect()
}

/// Mean and sd of the random-orientation S2 (paper's convention) of `shape` packings of `n`
/// grains, from the first packing that has them.
fn s2_random_at(pk: &Rows, shape: &str, n: u64) -> Option<(f64, Option<f64>)> {
    (0..pk.len())
        .filter(|&i| pk.s("shape", i) == shape && pk.u("n", i) == n)
        .find_map(|i| pk.of("s2_literal_random", i).map(|m| (m, pk.of("s2_literal_random_sd", i))))
}

/// A piece of a label for natural ordering: a run of digits (by value) or of other text.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
enum NaturalPart {
    Number(u128, String),
    Text(String),
}

fn natural_key(s: &str) -> Vec<NaturalPart> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut digits = false;
    let flush = |cur: &mut String, digits: bool, out: &mut Vec<NaturalPart>| {
        if !cur.is_empty() {
            let part = std::mem::take(cur);
            // The text keeps digit runs too long for u128 (and leading zeros) apart.
            out.push(if digits {
                NaturalPart::Number(part.parse().unwrap_or(u128::MAX), part)
            } else {
                NaturalPart::Text(part)
            });
        }
    };
    for c in s.chars() {
        if c.is_ascii_digit() != digits {
            flush(&mut cur, digits, &mut out);
            digits = c.is_ascii_digit();
        }
        cur.push(c);
    }
    flush(&mut cur, digits, &mut out);
    out
}

/// Thumbnails from the aggregates' `thumbnails.json` (at most `max`, those passing `keep`):
/// polyhedra coloured by the bin of their face-face cluster size, spheres (no faces, so no
/// face-face clusters) drawn as spheres of the shape's radius in colour index 0 of the
/// figure's palette.
fn thumbnails(
    inputs: &[InputArtifact],
    bins: &ClusterBins,
    max: usize,
    keep: impl Fn(&ThumbnailRecord) -> bool,
) -> Result<Vec<Thumbnail>> {
    let mut out = Vec::new();
    for i in inputs {
        let path = i.file("thumbnails.json");
        if !path.exists() {
            continue;
        }
        for t in records::read_list::<ThumbnailRecord>(&path)? {
            if out.len() >= max || !keep(&t) {
                continue;
            }
            out.push(thumbnail(&t, bins)?);
        }
    }
    Ok(out)
}

/// One thumbnail: its grains in the lab frame, the cell, and a caption naming the packing.
fn thumbnail(t: &ThumbnailRecord, bins: &ClusterBins) -> Result<Thumbnail> {
    let geo = geom::Shape::new(super::util::shape_kind(&t.shape)).map_err(|e| anyhow!("{e}"))?;
    let mut grains = Vec::with_capacity(t.positions.len());
    for (k, r) in t.positions.iter().enumerate() {
        let c = nalgebra::Vector3::from(*r);
        if geo.polyhedron().is_none() {
            // A sphere's inradius is its radius.
            grains.push(SceneGrain::sphere([c.x, c.y, c.z], geo.inradius(), 0));
            continue;
        }
        let [w, x, y, z] = t.orientations.get(k).copied().unwrap_or([1.0, 0.0, 0.0, 0.0]);
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let faces = geo
            .faces()
            .iter()
            .map(|f| {
                f.iter()
                    .map(|&v| {
                        let x = q * geo.vertices()[v] + c;
                        [x.x, x.y, x.z]
                    })
                    .collect()
            })
            .collect();
        let size = t.cluster_size.get(k).copied().unwrap_or(1).max(1);
        grains.push(SceneGrain::polyhedron(faces, bins.index(size)));
    }
    let lv = |c: usize| t.lattice.get(c).copied().unwrap_or([0.0; 3]);
    let phi = t.phi_j.map(|p| format!("\nφ_J = {p:.4}")).unwrap_or_default();
    let s = t.s.map(|s| format!(" s = {s}")).unwrap_or_default();
    Ok(Thumbnail {
        label: format!("{}{s}, N = {}, seed {}, {} cell{phi}", t.shape.kind(), t.n, t.seed, t.cell),
        scene: Scene { grains, lattice: Some([lv(0), lv(1), lv(2)]), origin: [0.0, 0.0, 0.0] },
    })
}

/// One shear history of the `shear_history` table: its label, rows in step order, N, and
/// the yield from its `shear_summary` row (step index; bracket over p_ext when it brackets a
/// yield stress).
struct HistoryRows {
    label: String,
    rows: Vec<usize>,
    n: u64,
    yield_index: Option<usize>,
    yield_bracket: Option<(f64, f64)>,
}

fn shear_histories(sh: &Rows, summary: &Rows, protocol: &str) -> Vec<HistoryRows> {
    let mut m: BTreeMap<(u64, u64, String, String), Vec<usize>> = BTreeMap::new();
    for i in 0..sh.len() {
        if sh.s("protocol", i) == protocol {
            m.entry((sh.u("n", i), sh.u("seed", i), sh.s("cell", i), sh.s("shape", i)))
                .or_default()
                .push(i);
        }
    }
    m.into_iter()
        .map(|((n, seed, cell, shape), mut rows)| {
            rows.sort_by_key(|&i| sh.u("step", i));
            let y = (0..summary.len()).find(|&i| {
                summary.u("n", i) == n
                    && summary.u("seed", i) == seed
                    && summary.s("cell", i) == cell
                    && summary.s("shape", i) == shape
                    && summary.s("protocol", i) == protocol
            });
            let yield_index = y.and_then(|i| summary.ou("yield_step", i)).map(|k| k as usize);
            let bracket = y.filter(|&i| summary.b("tau_y_bracketed", i)).and_then(|i| {
                Some((
                    summary.of("tau_y_last_stable_over_p", i)?,
                    summary.of("tau_y_first_unstable_over_p", i)?,
                ))
            });
            // The protocol itself runs in a variable cell; `cell` is how its start was jammed.
            HistoryRows {
                label: format!("{shape} N = {n} seed {seed}, jammed in a {cell} cell"),
                rows,
                n,
                yield_index,
                yield_bracket: bracket,
            }
        })
        .collect()
}

/// Fig. 1c's trace: the largest N, variable cell first, smallest seed, highest pressure; its
/// rows in iteration order with their stages, and where its cell shape was freed (the
/// packing's `cell_freed_*` columns).
fn trace_data(tr: &Rows, pk: &Rows) -> TraceData {
    let best = (0..tr.len()).min_by(|&a, &b| {
        let k = |i: usize| {
            (std::cmp::Reverse(tr.u("n", i)), tr.s("cell", i) != "variable", tr.u("seed", i))
        };
        k(a).cmp(&k(b)).then(tr.f("p_ext", b).total_cmp(&tr.f("p_ext", a)))
    });
    let same = |t: &Rows, i: usize, b: usize| {
        t.s("study", i) == tr.s("study", b)
            && t.s("shape", i) == tr.s("shape", b)
            && t.u("n", i) == tr.u("n", b)
            && t.u("seed", i) == tr.u("seed", b)
            && t.s("cell", i) == tr.s("cell", b)
            && t.f("p_ext", i) == tr.f("p_ext", b)
    };
    let mut rows: Vec<usize> =
        best.map(|b| (0..tr.len()).filter(|&i| same(tr, i, b)).collect()).unwrap_or_default();
    rows.sort_by_key(|&i| tr.u("iteration", i));
    let col = |c: &str| rows.iter().map(|&i| tr.f(c, i)).collect::<Vec<f64>>();
    let packing = best.and_then(|b| (0..pk.len()).find(|&i| same(pk, i, b)));
    let cell_freed = packing.and_then(|i| {
        pk.ou("cell_freed_iteration", i).map(|it| CellFreedMark {
            iteration: it as f64,
            phi: pk.of("cell_freed_phi", i),
            z: pk.of("cell_freed_z", i),
            p_ratio: pk.of("cell_freed_p_ratio", i),
        })
    });
    TraceData {
        n: best.map_or(0, |b| tr.u("n", b)),
        p_ext: best.map_or(f64::NAN, |b| tr.f("p_ext", b)),
        iteration: col("iteration"),
        stage: rows.iter().map(|&i| tr.ou("stage", i).unwrap_or(1)).collect(),
        phi: col("phi"),
        p_ratio: col("p_ratio"),
        enthalpy: col("enthalpy"),
        cell_freed,
    }
}

/// Draw the figure `task` asks for into `out`.
pub fn figure(task: &TaskSpec, inputs: &[InputArtifact], out: &Path) -> Result<()> {
    let p: FigureParams = task.params_as()?;
    let pk = Rows(load_table(inputs, &PackingRow::SPEC)?);
    let bins = ClusterBins::default();
    let jam = jammed(&pk);
    let by_n = |i: usize| format!("N = {}", pk.u("n", i));
    let by_cell = |i: usize| format!("{} cell", pk.s("cell", i));
    let by_seed = |i: usize| format!("seed {}", pk.u("seed", i));
    let phi_j = |i: usize| (pk.of("phi_j", i).unwrap_or(f64::NAN), pk.of("phi_j_err", i));
    let variable: Vec<usize> =
        jam.iter().copied().filter(|&i| pk.s("cell", i) == "variable").collect();
    let scatter = |rows: &[usize],
                   label: &dyn Fn(usize) -> String,
                   xy: &dyn Fn(usize) -> (f64, f64, Option<f64>)| ScatterData {
        groups: groups(rows, label, xy),
        ..ScatterData::default()
    };
    let r = match p.id.as_str() {
        "fig1c" => fig::fig1c(out, &trace_data(&Rows(load_table(inputs, &TraceRow::SPEC)?), &pk)),
        "fig2a" => {
            let rdf = Rows(load_table(inputs, &RdfRow::SPEC)?);
            let mut first: BTreeMap<(u64, String), usize> = BTreeMap::new();
            for &i in &jam {
                let e = first.entry((pk.u("n", i), pk.s("cell", i))).or_insert(i);
                if pk.u("seed", i) < pk.u("seed", *e) {
                    *e = i;
                }
            }
            let mut curves = Vec::new();
            for ((n, cell), i) in first {
                let rows: Vec<usize> = (0..rdf.len())
                    .filter(|&k| {
                        rdf.u("n", k) == n
                            && rdf.s("cell", k) == cell
                            && rdf.u("seed", k) == pk.u("seed", i)
                            && rdf.f("p_ext", k) == pk.f("p_ext", i)
                            && rdf.s("shape", k) == pk.s("shape", i)
                    })
                    .collect();
                curves.push(RdfCurve {
                    label: format!("N = {n}, {cell} cell, seed {}", pk.u("seed", i)),
                    r_over_rmin: rows.iter().map(|&k| rdf.f("r_over_rmin", k)).collect(),
                    g: rows.iter().map(|&k| rdf.f("g", k)).collect(),
                    t_order: pk.of("t_order", i),
                });
            }
            fig::fig2a(out, &curves)
        }
        "fig2b" => {
            let mut d = scatter(&variable, &by_n, &|i| {
                let (x, e) = phi_j(i);
                (x, pk.f("t_order", i), e)
            });
            // The paper's mean φ_J and the earlier fixed-cell soft tetrahedra: lines across T
            // (the paper quotes no T for its mean; MRJ's 0.763 lies far outside this range).
            d.bands.push(literature::band(
                Mark::PaperTetrahedraPhiJ,
                &[],
                BandAxis::X,
                Colour::Black,
            ));
            d.bands.push(literature::band(
                Mark::FixedCellTetrahedraPhiJ,
                &[],
                BandAxis::X,
                Colour::Grey,
            ));
            d.thumbnails = thumbnails(inputs, &bins, 3, |t| t.cell == "variable")?;
            let limit: Vec<report::fig2b_limit::TPoint> = variable
                .iter()
                .filter_map(|&i| {
                    Some(report::fig2b_limit::TPoint {
                        n: pk.u("n", i),
                        t: pk.of("t_order", i)?,
                        t_random: pk.of("t_order_random", i),
                    })
                })
                .collect();
            fig::fig2b(out, &d, &limit, &bins)
        }
        "fig3a" => {
            let mut d = scatter(&jam, &by_cell, &|i| (pk.f("t_order", i), pk.f("z_ff", i), None));
            // The paper's reference points of Fig. 3a; their T is not quoted, so lines across T.
            d.bands.push(literature::band(
                Mark::MrjTetrahedraZff,
                &[Mark::MrjTetrahedraPhi],
                BandAxis::Y,
                Colour::Black,
            ));
            d.bands.push(literature::band(
                Mark::FixedCellTetrahedraZff,
                &[Mark::FixedCellTetrahedraPhiJ],
                BandAxis::Y,
                Colour::Grey,
            ));
            fig::fig3a(out, &d)
        }
        "fig3b" => fig::fig3b(
            out,
            &scatter(&jam, &by_cell, &|i| (pk.f("tau_max", i), pk.f("t_order", i), None)),
        ),
        "fig4a" | "fig4b" => {
            let sh = Rows(load_table(inputs, &ShearRow::SPEC)?);
            let summary = Rows(load_table(inputs, &ShearSummaryRow::SPEC)?);
            let hs: Vec<ShearSeries> = shear_histories(&sh, &summary, "oscillatory")
                .into_iter()
                .map(|h| ShearSeries {
                    label: h.label,
                    t: h.rows.iter().map(|&i| sh.f("t", i)).collect(),
                    dtau_over_p: h
                        .rows
                        .iter()
                        .map(|&i| sh.f("dtau_xy", i) / sh.f("p_ext", i))
                        .collect(),
                    eps_xy: h.rows.iter().map(|&i| sh.f("eps_xy", i)).collect(),
                    eps_v: h.rows.iter().map(|&i| sh.f("eps_v", i)).collect(),
                    yield_index: h.yield_index,
                    yield_bracket: h.yield_bracket,
                })
                .collect();
            if p.id == "fig4a" {
                fig::fig4a(out, &hs)
            } else {
                fig::fig4b(out, &hs)
            }
        }
        "fig5a" => {
            let mut d = phi_j_scatter(&pk, &jam, &by_n, &|i| pk.f("s2_literal", i), true);
            d.bands = s2_baseline_bands(&pk, &jam, &d.groups, BandAxis::Y);
            d.thumbnails = thumbnails(inputs, &bins, 3, |_| true)?;
            fig::fig5a(out, &d, &bins)
        }
        "fig5b" => {
            let mut d = scatter(&jam, &by_n, &|i| (pk.f("s2_literal", i), pk.f("z_ff", i), None));
            d.bands = s2_baseline_bands(&pk, &jam, &d.groups, BandAxis::X);
            fig::fig5b(out, &d, &fig::SmallS2Window::default())
        }
        "fig6" => {
            let sh = Rows(load_table(inputs, &ShearRow::SPEC)?);
            let summary = Rows(load_table(inputs, &ShearSummaryRow::SPEC)?);
            let h = shear_histories(&sh, &summary, "ramp").into_iter().next();
            let rows = h.as_ref().map_or(&[][..], |h| &h.rows[..]);
            let n = h.as_ref().map_or(0, |h| h.n);
            let shape = rows.first().map(|&i| sh.s("shape", i)).unwrap_or_default();
            let col = |f: &dyn Fn(usize) -> f64| rows.iter().map(|&i| f(i)).collect::<Vec<f64>>();
            let d = RampData {
                n: h.as_ref().map_or(0, |h| h.n),
                tau_over_p: col(&|i| sh.f("dtau_xy", i) / sh.f("p_ext", i)),
                eps_v: col(&|i| sh.f("eps_v", i)),
                z_ff: col(&|i| sh.f("z_ff", i)),
                s2: col(&|i| sh.f("s2_literal", i)),
                s2_random: s2_random_at(&pk, &shape, n),
                yield_bracket: h.and_then(|h| h.yield_bracket),
            };
            fig::fig6(out, &d)
        }
        "fig7a" => {
            let mut svals: Vec<f64> = (0..pk.len()).filter_map(|i| pk.of("s", i)).collect();
            if svals.is_empty() {
                svals = vec![0.0, 0.25, 0.5, 0.75, 1.0];
            }
            svals.sort_by(f64::total_cmp);
            svals.dedup();
            let mut shapes = Vec::new();
            for s in svals {
                let g = geom::Shape::new(geom::ShapeKind::Octahedral { s })
                    .map_err(|e| anyhow!("{e}"))?;
                // {100} faces have an outward normal along a body axis; the rest are {111}.
                let class = g
                    .planes()
                    .iter()
                    .map(|pl| usize::from(pl.n.iter().filter(|c| c.abs() > 1e-9).count() != 1))
                    .collect();
                shapes.push(ShapeView {
                    s,
                    vertices: g.vertices().iter().map(|v| [v.x, v.y, v.z]).collect(),
                    faces: g.faces().to_vec(),
                    face_class: class,
                });
            }
            fig::fig7a(out, &shapes)
        }
        "fig7b" => fig::fig7b(out, &phi_j_scatter(&pk, &jam, &by_seed, &|i| pk.f("s", i), false)),
        "fig8a" => {
            let th = Rows(load_table(inputs, &ThetaFfRow::SPEC)?);
            // Mean PDF over the realizations of each s, on the common angle grid.
            let mut m: BTreeMap<u64, BTreeMap<u64, (f64, f64, usize)>> = BTreeMap::new();
            for i in 0..th.len() {
                let Some(s) = th.of("s", i) else { continue };
                let e = m
                    .entry(s.to_bits())
                    .or_default()
                    .entry(th.f("theta_deg", i).to_bits())
                    .or_insert((th.f("theta_deg", i), 0.0, 0));
                e.1 += th.f("pdf", i);
                e.2 += 1;
            }
            let mut curves: Vec<(f64, Curve)> = m
                .into_iter()
                .map(|(s, pts)| {
                    let mut v: Vec<(f64, f64)> =
                        pts.into_values().map(|(x, sum, n)| (x, sum / n as f64)).collect();
                    v.sort_by(|a, b| a.0.total_cmp(&b.0));
                    let s = f64::from_bits(s);
                    (
                        s,
                        Curve {
                            label: format!("s = {s}"),
                            x: v.iter().map(|p| p.0).collect(),
                            y: v.iter().map(|p| p.1).collect(),
                        },
                    )
                })
                .collect();
            curves.sort_by(|a, b| a.0.total_cmp(&b.0));
            fig::fig8a(out, &curves.into_iter().map(|c| c.1).collect::<Vec<_>>())
        }
        "fig8b" => {
            let mut d = scatter(&jam, &by_seed, &|i| (pk.f("s", i), pk.f("z_ff", i), None));
            let octahedra = Mark::FixedCellOctahedraZff.value();
            d.references.push(fig::RefPoint {
                label: octahedra.label(),
                x: 0.0,
                y: octahedra.value,
            });
            d.thumbnails = thumbnails(inputs, &bins, 4, |_| true)?;
            fig::fig8b(out, &d, &bins)
        }
        "fig8c" => {
            let ratio = |i: usize| {
                pk.of("s", i)
                    .and_then(|s| geom::Shape::new(geom::ShapeKind::Octahedral { s }).ok())
                    .and_then(|g| g.edge_face_ratio())
                    .unwrap_or(f64::NAN)
            };
            let a = scatter(&jam, &by_seed, &|i| (ratio(i), pk.f("z_ff", i), None));
            let mut b =
                scatter(&jam, &by_seed, &|i| (pk.f("s2_literal", i), pk.f("z_ff", i), None));
            b.bands = s2_baseline_bands(&pk, &jam, &b.groups, BandAxis::X);
            fig::fig8c(out, &a, &b)
        }
        "spheres" => spheres(out, &pk, &jam, thumbnails(inputs, &bins, 4, |_| true)?),
        "speed" | "failure" => {
            let m = Rows(load_table(inputs, &MethodRow::SPEC)?);
            let runs: Vec<MethodRun> = (0..m.len())
                .map(|i| MethodRun {
                    study: m.s("study", i),
                    method: format!(
                        "{}{} tol {:e}, {}",
                        m.s("minimizer", i),
                        m.ou("lbfgs_memory", i).map(|k| format!(" m{k}")).unwrap_or_default(),
                        m.f("tolerance", i),
                        m.s("stop", i)
                    ),
                    p_ext: m.f("p_ext", i),
                    iterations: m.u("iterations", i),
                    cost: m.f("n", i) * m.f("evaluations", i),
                    converged: m.b("converged", i),
                    phi_j_error: m.of("phi_j_error", i),
                })
                .collect();
            if p.id == "speed" {
                fig::fig_speed_accuracy(out, &runs)
            } else {
                fig::fig_method_failure(out, &runs)
            }
        }
        other => bail!("no drawing is defined for figure `{other}`"),
    };
    r.map_err(|e| anyhow!("figure {}: {e}", p.id))?;
    Ok(())
}

/// The sphere validation figure: φ_J and Z (rattlers excluded) against N per cell mode, with
/// O'Hern et al.'s φ_J ≈ 0.639 of monodisperse soft spheres and the isostatic Z = 6 of
/// frictionless spheres (`report::literature`), φ_J open where unreliable, and thumbnails of
/// the jammed packings (one per N and cell, the smallest seed).
fn spheres(
    out: &Path,
    pk: &Rows,
    jam: &[usize],
    thumbs: Vec<Thumbnail>,
) -> Result<std::path::PathBuf, report::FigureError> {
    let mut a = Panel::new("jamming threshold", Axis::log("N", ""), Axis::linear("φ_J", ""));
    let mut b = Panel::new(
        "contact number at p_jam (rattlers excluded)",
        Axis::log("N", ""),
        Axis::linear("Z", ""),
    );
    let mut cells: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for &i in jam {
        cells.entry(pk.s("cell", i)).or_default().push(i);
    }
    let phi_j_point = |i: usize| (pk.f("n", i), pk.f("phi_j", i));
    for (k, (cell, rows)) in cells.iter().enumerate() {
        let (open, filled): (Vec<usize>, Vec<usize>) =
            rows.iter().partition(|&&i| unreliable(pk, i));
        let pb: Vec<(f64, f64)> =
            rows.iter().map(|&i| (pk.f("n", i), pk.f("z_no_rattlers", i))).collect();
        a.series.push(
            Series::scatter(
                &format!("{cell} cell"),
                filled.iter().map(|&i| phi_j_point(i)).collect(),
            )
            .colour(Colour::Palette(k)),
        );
        if !open.is_empty() {
            a.series.push(
                Series::scatter("", open.iter().map(|&i| phi_j_point(i)).collect())
                    .colour(Colour::Palette(k))
                    .marker(Marker::Hollow),
            );
        }
        b.series.push(Series::scatter(&format!("{cell} cell"), pb).colour(Colour::Palette(k)));
    }
    if jam.iter().any(|&i| unreliable(pk, i)) {
        a.series
            .push(Series::scatter(OPEN_PHI_J, vec![]).colour(Colour::Black).marker(Marker::Hollow));
    }
    a.bands.push(literature::band(Mark::SoftSpheresPhiJ, &[], BandAxis::Y, Colour::Black));
    b.bands.push(literature::band(Mark::SoftSpheresZ, &[], BandAxis::Y, Colour::Black));
    // One column: two make the SVG 1400 px wide, shown at about half size on a page.
    let mut f = Figure::new(
        "_spheres",
        "Validation — frictionless spheres against the literature",
        vec![a, b],
        1,
    );
    f.thumbnails = thumbs;
    f.thumbnail_palette = vec![(
        report::canvas::PALETTE[5],
        format!("sphere of unit volume, radius {:.3}", (3.0 / (4.0 * std::f64::consts::PI)).cbrt()),
    )];
    f.thumbnail_legend_title = "grains:".into();
    f.thumbnail_height = 300;
    write_figure(&f, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_are_in_natural_order() {
        let labels = ["N = 100", "N = 50", "N = 1600", "seed 10", "seed 2", "N = 50"];
        let g = groups(&[0, 1, 2, 3, 4, 5], |i| labels[i].to_string(), |i| (i as f64, 0.0, None));
        let names: Vec<&str> = g.iter().map(|g| g.label.as_str()).collect();
        assert_eq!(names, ["N = 50", "N = 100", "N = 1600", "seed 2", "seed 10"]);
        assert_eq!(g[0].points.len(), 2, "equal labels share a group");
        assert!(natural_key("a007") != natural_key("a7"), "leading zeros stay distinct");
    }
}
