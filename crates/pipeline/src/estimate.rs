//! Expected run times of a plan's tasks, from recorded task times: for `jamflow plan`'s
//! estimate of the work left (from the times in the cache's slots), which matters for a study
//! that runs for days in pieces (`--stop-after`), and for the progress line's ETA ([`Eta`]),
//! which the executor redoes as tasks finish, from the slots and this run's finished tasks
//! ([`Estimator`]), so that a first run on an empty cache has one too. Both say how sure they
//! are: how many of the tasks are priced on each basis below ([`BasisCounts`]).
//!
//! A task's expected time (task-seconds: the CPU seconds of its last run where the cache
//! recorded them, else its wall seconds, which equal its CPU time for a one-thread task on an
//! idle core; see [`crate::cache::Manifest::cpu_seconds`]) is, in order of preference:
//! 1. [`Basis::Slot`]: its own slot's last run (the same name, possibly other parameters or
//!    code);
//! 2. [`Basis::Like`]: the mean over recorded tasks of the same *class*, the name with its
//!    `seed<digits>` component replaced (the other seeds of the same kind, shape, size, cell
//!    and step);
//! 3. [`Basis::Model`]: a product of three factors fitted to every recorded task that has a
//!    size: `t = A(shape) · B(size) · C(rest)`, where for a name
//!    `kind/shape/N<digits>/seed<digits>/rest…` the *shape* is the component after the kind,
//!    the *size* the `N<digits>` component and the *rest* the name with those two and the seed
//!    left out (kind, cell, protocol variant, step). Fitted by least squares on `ln t`
//!    (alternating means, [`FactorModel`]); it prices a task whose three factors have each
//!    been seen, e.g. the sixth ladder step of a shape that has so far only jammed, from how
//!    the sixth step compares with the jam in the shapes that have run it;
//! 4. [`Basis::Size`]: the mean over recorded tasks of the same kind and size (the name's
//!    `N<digits>` component: other shapes, cells or steps of the same N; the cost per
//!    iteration differs between shapes by a factor of 2-4, see BENCHMARKS.md);
//! 5. [`Basis::Kind`]: the mean over recorded tasks of the same kind (which mixes sizes, so it
//!    can be far off);
//! 6. [`Basis::Unknown`]: nothing recorded.

use std::collections::HashMap;

use crate::cache::Cache;
use crate::plan::Plan;
use crate::task::TaskKind;

/// Where an expected time comes from (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Basis {
    /// The task's own slot.
    Slot,
    /// Recorded tasks of the same class (other seeds).
    Like,
    /// The factor model over shape, size and the rest of the name.
    Model,
    /// Recorded tasks of the same kind and size.
    Size,
    /// Recorded tasks of the same kind.
    Kind,
    /// Nothing recorded.
    Unknown,
}

/// A task's expected run time, seconds, and its basis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expected {
    /// Task-seconds (`None` for [`Basis::Unknown`]).
    pub seconds: Option<f64>,
    /// Where it comes from.
    pub basis: Basis,
}

/// The class of a task name: path components `seed<digits>` become `seed*`.
pub fn class_of(name: &str) -> String {
    name.split('/')
        .map(|c| match c.strip_prefix("seed") {
            Some(d) if !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()) => "seed*",
            _ => c,
        })
        .collect::<Vec<_>>()
        .join("/")
}

/// The size component of a task name (`N1600`), if any.
pub fn size_of(name: &str) -> Option<&str> {
    name.split('/').find(|c| {
        c.strip_prefix('N').is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
    })
}

/// The three factors of a task name (see the module doc): `(shape, size, rest)`, or `None` for a
/// name without a size component after its shape (figures, aggregates, tables).
pub fn factors_of(name: &str) -> Option<(String, String, String)> {
    let parts: Vec<&str> = name.split('/').collect();
    let n = parts.iter().position(|c| size_of(c) == Some(*c))?;
    if n < 2 {
        return None;
    }
    let class = class_of(name);
    let rest: Vec<&str> =
        class.split('/').enumerate().filter(|&(i, _)| i != 1 && i != n).map(|(_, c)| c).collect();
    Some((parts[1].to_string(), parts[n].to_string(), rest.join("/")))
}

/// Interns strings as dense indices (in first-seen order), so that fits and means run on
/// vectors instead of string maps.
#[derive(Debug, Clone, Default)]
struct Interner {
    ids: HashMap<String, usize>,
}

impl Interner {
    fn id(&mut self, s: &str) -> usize {
        if let Some(&i) = self.ids.get(s) {
            return i;
        }
        let i = self.ids.len();
        self.ids.insert(s.to_string(), i);
        i
    }

    fn get(&self, s: &str) -> Option<usize> {
        self.ids.get(s).copied()
    }

    fn len(&self) -> usize {
        self.ids.len()
    }
}

/// The fitted levels of [`FactorModel`] over interned factor indices; `None` for a level no
/// fitted task had.
#[derive(Debug, Clone)]
struct FactorFit {
    levels: [Vec<Option<f64>>; 3],
    smear: f64,
}

impl FactorFit {
    /// Fits `ln t` over rows `([shape, size, rest], seconds)`; `counts[f]` is the number of
    /// levels of factor `f`. See [`FactorModel`].
    fn fit(rows: &[([usize; 3], f64)], counts: [usize; 3]) -> FactorFit {
        let ys: Vec<f64> = rows.iter().map(|(_, t)| t.max(FactorModel::FLOOR_S).ln()).collect();
        let mut levels: [Vec<Option<f64>>; 3] = counts.map(|n| vec![None; n]);
        for (f, _) in rows {
            for k in 0..3 {
                levels[k][f[k]] = Some(0.0);
            }
        }
        let at = |levels: &[Vec<Option<f64>>; 3], k: usize, i: usize| levels[k][i].unwrap_or(0.0);
        let mut sums: [Vec<(f64, usize)>; 3] = counts.map(|n| vec![(0.0, 0); n]);
        for _ in 0..FactorModel::SWEEPS {
            let mut moved: f64 = 0.0;
            for which in 0..3 {
                let acc = &mut sums[which];
                acc.iter_mut().for_each(|a| *a = (0.0, 0));
                for ((f, _), y) in rows.iter().zip(&ys) {
                    let others: f64 =
                        (0..3).filter(|&k| k != which).map(|k| at(&levels, k, f[k])).sum();
                    let e = &mut acc[f[which]];
                    e.0 += y - others;
                    e.1 += 1;
                }
                for (l, &(sum, count)) in levels[which].iter_mut().zip(acc.iter()) {
                    if count > 0 {
                        let new = sum / count as f64;
                        moved = moved.max((new - l.unwrap_or(0.0)).abs());
                        *l = Some(new);
                    }
                }
            }
            if moved <= 1e-9 {
                break;
            }
        }
        let mut smear = 1.0;
        if !rows.is_empty() {
            smear = rows
                .iter()
                .zip(&ys)
                .map(|((f, _), y)| (y - (0..3).map(|k| at(&levels, k, f[k])).sum::<f64>()).exp())
                .sum::<f64>()
                / rows.len() as f64;
        }
        FactorFit { levels, smear }
    }

    fn predict(&self, f: [usize; 3]) -> Option<f64> {
        let mut s = 0.0;
        for (k, &i) in f.iter().enumerate() {
            s += (*self.levels[k].get(i)?)?;
        }
        Some(s.exp() * self.smear)
    }
}

/// `ln t = a(shape) + b(size) + c(rest)`, fitted by least squares to recorded task times.
///
/// Alternating means (backfitting): each sweep sets every level of one factor to the mean
/// residual of the tasks at that level, which never increases the sum of squares; it stops
/// after [`FactorModel::SWEEPS`] sweeps or when no level moves by more than 1e-9. Times are
/// floored at [`FactorModel::FLOOR_S`] before the logarithm (tasks that take no measurable
/// time). The fit is deterministic: levels are updated independently within a sweep and
/// each level's sum runs over the tasks in input order.
///
/// The exponential of a least-squares fit in `ln t` is a geometric mean, which undercounts a
/// sum over tasks whose times scatter (seeds of one task differ by up to 10×): predictions
/// are multiplied by the smearing factor, the mean of `exp(residual)` over the fitted tasks,
/// so that they estimate arithmetic means.
#[derive(Debug, Clone)]
pub struct FactorModel {
    names: [Interner; 3],
    fit: FactorFit,
}

impl FactorModel {
    /// Maximum number of sweeps.
    pub const SWEEPS: usize = 200;
    /// Floor of a recorded time before its logarithm, seconds.
    pub const FLOOR_S: f64 = 1e-3;

    /// Fits the model to `(task name, seconds)`; names without factors are ignored.
    pub fn fit<'a>(records: impl IntoIterator<Item = (&'a str, f64)>) -> FactorModel {
        let mut names: [Interner; 3] = Default::default();
        let rows: Vec<([usize; 3], f64)> = records
            .into_iter()
            .filter_map(|(name, t)| {
                let (a, b, c) = factors_of(name)?;
                Some(([names[0].id(&a), names[1].id(&b), names[2].id(&c)], t))
            })
            .collect();
        let counts = [names[0].len(), names[1].len(), names[2].len()];
        FactorModel { fit: FactorFit::fit(&rows, counts), names }
    }

    /// The model's time for `name`, seconds, if each of its factors was seen in the fit.
    pub fn predict(&self, name: &str) -> Option<f64> {
        let (a, b, c) = factors_of(name)?;
        self.fit.predict([self.names[0].get(&a)?, self.names[1].get(&b)?, self.names[2].get(&c)?])
    }
}

/// What the estimate needs of each task of a plan, worked out once from its name and kind
/// (interned), so that re-estimating as tasks finish costs a few passes over vectors.
#[derive(Debug, Clone)]
pub struct Estimator {
    /// Per task: class, (kind, size) group, kind, and model factors.
    class: Vec<usize>,
    size: Vec<Option<usize>>,
    kind: Vec<usize>,
    factors: Vec<Option<[usize; 3]>>,
    counts: Counts,
}

#[derive(Debug, Clone, Copy)]
struct Counts {
    classes: usize,
    sizes: usize,
    kinds: usize,
    factors: [usize; 3],
}

impl Estimator {
    /// The estimator of `plan`'s tasks.
    pub fn new(plan: &Plan) -> Estimator {
        Estimator::from_tasks(plan.tasks().iter().map(|t| (t.name.as_str(), t.kind)))
    }

    /// The estimator of tasks given by name and kind (in the order of the times passed to
    /// [`Estimator::estimate`]).
    pub fn from_tasks<'a>(tasks: impl IntoIterator<Item = (&'a str, TaskKind)>) -> Estimator {
        let (mut classes, mut sizes, mut kinds) =
            (Interner::default(), Interner::default(), Interner::default());
        let mut factor_names: [Interner; 3] = Default::default();
        let mut e = Estimator {
            class: Vec::new(),
            size: Vec::new(),
            kind: Vec::new(),
            factors: Vec::new(),
            counts: Counts { classes: 0, sizes: 0, kinds: 0, factors: [0; 3] },
        };
        for (name, kind) in tasks {
            e.class.push(classes.id(&class_of(name)));
            e.size.push(size_of(name).map(|n| sizes.id(&format!("{kind}/{n}"))));
            e.kind.push(kinds.id(kind.as_str()));
            e.factors.push(factors_of(name).map(|(a, b, c)| {
                [factor_names[0].id(&a), factor_names[1].id(&b), factor_names[2].id(&c)]
            }));
        }
        e.counts = Counts {
            classes: classes.len(),
            sizes: sizes.len(),
            kinds: kinds.len(),
            factors: [0, 1, 2].map(|k| factor_names[k].len()),
        };
        e
    }

    /// Number of tasks.
    pub fn len(&self) -> usize {
        self.class.len()
    }

    /// Whether there are no tasks.
    pub fn is_empty(&self) -> bool {
        self.class.is_empty()
    }

    /// Expected times of every task (the estimator's task order) from `own[i]`, the recorded
    /// task-seconds of task i where there are any: its slot's last run, or its run in this
    /// run. The bases and their order of preference are in the module doc.
    pub fn estimate(&self, own: &[Option<f64>]) -> Vec<Expected> {
        assert_eq!(own.len(), self.len(), "one recorded time (or None) per task");
        let c = self.counts;
        let (mut by_class, mut by_size, mut by_kind) = (
            vec![(0.0, 0usize); c.classes],
            vec![(0.0, 0usize); c.sizes],
            vec![(0.0, 0usize); c.kinds],
        );
        let mut rows = Vec::new();
        for (i, s) in own.iter().enumerate() {
            let Some(s) = *s else { continue };
            let add = |x: &mut (f64, usize)| {
                x.0 += s;
                x.1 += 1;
            };
            add(&mut by_class[self.class[i]]);
            if let Some(z) = self.size[i] {
                add(&mut by_size[z]);
            }
            add(&mut by_kind[self.kind[i]]);
            if let Some(f) = self.factors[i] {
                rows.push((f, s));
            }
        }
        let model = FactorFit::fit(&rows, c.factors);
        let mean = |x: &(f64, usize)| (x.1 > 0).then(|| x.0 / x.1 as f64);
        (0..self.len())
            .map(|i| {
                let (seconds, basis) = if let Some(s) = own[i] {
                    (Some(s), Basis::Slot)
                } else if let Some(m) = mean(&by_class[self.class[i]]) {
                    (Some(m), Basis::Like)
                } else if let Some(m) = self.factors[i].and_then(|f| model.predict(f)) {
                    (Some(m), Basis::Model)
                } else if let Some(m) = self.size[i].and_then(|z| mean(&by_size[z])) {
                    (Some(m), Basis::Size)
                } else if let Some(m) = mean(&by_kind[self.kind[i]]) {
                    (Some(m), Basis::Kind)
                } else {
                    (None, Basis::Unknown)
                };
                Expected { seconds, basis }
            })
            .collect()
    }
}

/// Expected times of every task of `plan` (plan task order) from `cache`'s slot records.
pub fn expected_times(plan: &Plan, cache: &Cache) -> Vec<Expected> {
    let own: Vec<Option<f64>> =
        plan.tasks().iter().map(|t| cache.slot(&t.name).map(|r| r.task_seconds())).collect();
    Estimator::new(plan).estimate(&own)
}

/// How many tasks are estimated on each [`Basis`]: how sure an estimate is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BasisCounts {
    counts: [usize; 6],
}

impl BasisCounts {
    /// The counts over `expected[i]` for `i` in `tasks`.
    pub fn of(expected: &[Expected], tasks: impl IntoIterator<Item = usize>) -> BasisCounts {
        let mut c = BasisCounts::default();
        for i in tasks {
            c.counts[expected[i].basis as usize] += 1;
        }
        c
    }

    /// Tasks estimated on `basis`.
    pub fn get(&self, basis: Basis) -> usize {
        self.counts[basis as usize]
    }

    /// The nonzero counts, most precise basis first, in the progress line's short words:
    /// `own` (its slot), `like` (other seeds), `model`, `same N`, `kind mean`, `untimed`;
    /// empty when there are no tasks.
    pub fn short(&self) -> String {
        const WORDS: [&str; 6] = ["own", "like", "model", "same N", "kind mean", "untimed"];
        self.counts
            .iter()
            .zip(WORDS)
            .filter(|(n, _)| **n > 0)
            .map(|(n, w)| format!("{n} {w}"))
            .collect::<Vec<_>>()
            .join(" · ")
    }
}

/// The ETA of the progress line: the expected work left over the cores, and how sure it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Eta {
    /// Expected wall seconds left, counting only the tasks with an estimate.
    pub seconds: f64,
    /// The bases of the tasks left.
    pub bases: BasisCounts,
}

impl Eta {
    /// Lowest efficiency [`Eta::of`] assumes (so that a stall does not make the ETA endless).
    pub const MIN_EFFICIENCY: f64 = 0.05;

    /// The ETA of the tasks `left` on `cores` cores, where `running(i)` is the seconds task i
    /// has been running (`None` when it waits). A running task counts with what is left of its
    /// expected time (none once it has overrun it). `efficiency` is the share of the cores'
    /// time so far that went into task-seconds (see [`efficiency`]): the work left is done at
    /// that rate, which prices what the estimate of each task leaves out (the executor's own
    /// time per task, a loaded host whose cores the tasks share, cores idle for want of a
    /// ready task).
    pub fn of(
        expected: &[Expected],
        left: &[usize],
        running: impl Fn(usize) -> Option<f64>,
        cores: usize,
        efficiency: f64,
    ) -> Eta {
        let mut work = 0.0;
        for &i in left {
            if let Some(e) = expected[i].seconds {
                work += running(i).map_or(e, |t| (e - t).max(0.0));
            }
        }
        let rate = cores.max(1) as f64 * efficiency.clamp(Self::MIN_EFFICIENCY, 1.0);
        Eta { seconds: work / rate, bases: BasisCounts::of(expected, left.iter().copied()) }
    }

    /// `ETA 3m20s (7900 like · 90 model · 4 untimed)`: the ETA, then how many of the tasks
    /// left are estimated on each basis ([`BasisCounts::short`]); `ETA ? (4 untimed)` while no
    /// task left has an estimate.
    pub fn render(&self) -> String {
        let timed = self.bases.counts[..5].iter().sum::<usize>();
        if timed == 0 && self.bases.get(Basis::Unknown) > 0 {
            return format!("ETA ? ({})", self.bases.short());
        }
        let bases = self.bases.short();
        if bases.is_empty() {
            format!("ETA {}", fmt_secs(self.seconds))
        } else {
            format!("ETA {} ({bases})", fmt_secs(self.seconds))
        }
    }
}

/// The share of `cores` × `wall` seconds that went into task-seconds: `done` (the recorded
/// task-seconds of the tasks this run has finished) plus `running` (the seconds the running
/// tasks have run so far). 1 before a second has passed (nothing to tell yet).
pub fn efficiency(done: f64, running: f64, cores: usize, wall: f64) -> f64 {
    if wall < 1.0 {
        return 1.0;
    }
    ((done + running) / (cores.max(1) as f64 * wall)).clamp(Eta::MIN_EFFICIENCY, 1.0)
}

/// Seconds as `42s`, `3m20s` or `2h05m`.
pub fn fmt_secs(s: f64) -> String {
    let s = s.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

/// The line `jamflow plan` prints for the tasks to run (indices `todo`): their expected total
/// and how it was estimated.
pub fn summary_line(expected: &[Expected], todo: &[usize]) -> String {
    let total: f64 = todo.iter().map(|&i| expected[i].seconds.unwrap_or(0.0)).sum();
    let c = BasisCounts::of(expected, todo.iter().copied());
    format!(
        "expected work to run: {} task-seconds ({:.1} task-hours), from recorded times: {} by their own slot, {} by like tasks of other seeds, {} by the shape x size x step model, {} by tasks of the same kind and N, {} by their kind's mean (mixes sizes), {} unknown",
        total.round(),
        total / 3600.0,
        c.get(Basis::Slot),
        c.get(Basis::Like),
        c.get(Basis::Model),
        c.get(Basis::Size),
        c.get(Basis::Kind),
        c.get(Basis::Unknown)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_drop_only_the_seed() {
        assert_eq!(
            class_of("relax/tetrahedron/N1600/seed12/fixed/step3"),
            "relax/tetrahedron/N1600/seed*/fixed/step3"
        );
        assert_eq!(class_of("figure/fig2b"), "figure/fig2b");
        assert_eq!(class_of("jam/x/seedling/seed"), "jam/x/seedling/seed");
        assert_eq!(size_of("relax/cube/N1600/seed1/fixed/step3"), Some("N1600"));
        assert_eq!(size_of("figure/fig2b"), None);
        assert_eq!(size_of("jam/Nx/N/seed1"), None);
    }

    #[test]
    fn summary_counts_each_basis() {
        let e = [
            Expected { seconds: Some(10.0), basis: Basis::Slot },
            Expected { seconds: Some(20.0), basis: Basis::Like },
            Expected { seconds: Some(0.0), basis: Basis::Model },
            Expected { seconds: Some(0.0), basis: Basis::Size },
            Expected { seconds: Some(3600.0), basis: Basis::Kind },
            Expected { seconds: None, basis: Basis::Unknown },
        ];
        let s = summary_line(&e, &[0, 1, 2, 3, 4, 5]);
        assert!(s.starts_with("expected work to run: 3630 task-seconds (1.0 task-hours)"), "{s}");
        assert!(s.contains("1 by their own slot, 1 by like tasks of other seeds, 1 by the shape x size x step model, 1 by tasks of the same kind and N, 1 by their kind's mean (mixes sizes), 1 unknown"), "{s}");
    }

    #[test]
    fn factors_leave_out_shape_size_and_seed() {
        assert_eq!(
            factors_of("relax/cube/N1600/seed3/fixed/step2"),
            Some(("cube".into(), "N1600".into(), "relax/seed*/fixed/step2".into()))
        );
        assert_eq!(
            factors_of("jam/tetrahedron/N100/seed1/variable/lbfgs-g1e-3-L2-m10"),
            Some((
                "tetrahedron".into(),
                "N100".into(),
                "jam/seed*/variable/lbfgs-g1e-3-L2-m10".into()
            ))
        );
        assert_eq!(factors_of("figure/fig2b"), None);
        assert_eq!(factors_of("aggregate/N100"), None);
    }

    /// Times generated by an exact product of factors are reproduced for a combination that was
    /// never recorded (the sixth step of a shape that has only jammed, at a size where only
    /// another shape ran), to rounding.
    #[test]
    fn the_factor_model_recovers_a_product_of_factors() {
        let shape = [("tetrahedron", 1.0), ("cube", 1.7), ("octahedral-s0.5", 3.1)];
        let size = [("N100", 10.0), ("N400", 85.0), ("N1600", 700.0)];
        let rest = [("jam", 1.0), ("relax/step1", 0.4), ("relax/step6", 2.5)];
        let name = |a: &str, b: &str, c: &str, seed: u32| {
            let (kind, tail) = c.split_once('/').map_or((c, None), |(k, t)| (k, Some(t)));
            match tail {
                Some(t) => format!("{kind}/{a}/{b}/seed{seed}/variable/{t}"),
                None => format!("{kind}/{a}/{b}/seed{seed}/variable"),
            }
        };
        let mut records = Vec::new();
        for (a, fa) in shape {
            for (b, fb) in size {
                for (c, fc) in rest {
                    let left_out =
                        (a == "octahedral-s0.5" && c != "jam") || (a == "cube" && b == "N1600");
                    if !left_out {
                        for seed in 1..=2 {
                            records.push((name(a, b, c, seed), fa * fb * fc));
                        }
                    }
                }
            }
        }
        let m = FactorModel::fit(records.iter().map(|(n, t)| (n.as_str(), *t)));
        for (a, fa) in shape {
            for (b, fb) in size {
                for (c, fc) in rest {
                    let got = m.predict(&name(a, b, c, 9)).unwrap();
                    let want = fa * fb * fc;
                    assert!((got / want - 1.0).abs() < 1e-6, "{a} {b} {c}: {got} against {want}");
                }
            }
        }
        // Two seeds at 1 s and 4 s of one task: the geometric mean is 2 s, the arithmetic 2.5 s.
        let two = FactorModel::fit([
            ("jam/cube/N100/seed1/fixed", 1.0),
            ("jam/cube/N100/seed2/fixed", 4.0),
        ]);
        let p = two.predict("jam/cube/N100/seed3/fixed").unwrap();
        assert!((p - 2.5).abs() < 1e-9, "{p}");
        assert_eq!(m.predict(&name("sphere", "N100", "jam", 1)), None);
        assert_eq!(m.predict(&name("cube", "N6400", "jam", 1)), None);
        assert_eq!(m.predict("figure/fig2b"), None);
    }

    /// The tasks of a small first run: jams and two ladder steps of spheres at two sizes, four
    /// seeds each, and an aggregate; times an exact product of a size and a step factor.
    fn first_run() -> (Vec<(String, TaskKind)>, Vec<f64>) {
        let mut tasks = Vec::new();
        let mut times = Vec::new();
        for (n, fn_) in [("N20", 1.0), ("N40", 3.0)] {
            for seed in 1..=4 {
                tasks.push((format!("jam/sphere/{n}/seed{seed}/variable"), TaskKind::Jam));
                times.push(fn_ * 2.0);
                for (step, fs) in [(1, 0.5), (2, 0.25)] {
                    tasks.push((
                        format!("relax/sphere/{n}/seed{seed}/variable/step{step}"),
                        TaskKind::Relax,
                    ));
                    times.push(fn_ * fs);
                }
            }
        }
        tasks.push(("aggregate/spheres".into(), TaskKind::Aggregate));
        times.push(7.0);
        (tasks, times)
    }

    fn index(tasks: &[(String, TaskKind)], name: &str) -> usize {
        tasks.iter().position(|(n, _)| n == name).unwrap_or_else(|| panic!("{name}"))
    }

    /// As a first run's tasks finish, the estimate of the others moves from nothing to the
    /// kind's mean, then to the factor model and to like tasks, with the values those bases
    /// give (synthetic times, so nothing depends on a clock).
    #[test]
    fn a_first_run_is_estimated_from_its_own_finished_tasks() {
        let (tasks, times) = first_run();
        let est = Estimator::from_tasks(tasks.iter().map(|(n, k)| (n.as_str(), *k)));
        let at = |name: &str| index(&tasks, name);
        let mut own = vec![None; tasks.len()];
        let e = est.estimate(&own);
        assert!(e.iter().all(|x| *x == Expected { seconds: None, basis: Basis::Unknown }));

        // The first jam finished: the other jams of its size are like tasks, those of the other
        // size get the jams' mean; nothing is known of ladder steps yet.
        own[at("jam/sphere/N20/seed1/variable")] = Some(2.0);
        let e = est.estimate(&own);
        assert_eq!(
            e[at("jam/sphere/N20/seed3/variable")],
            Expected { seconds: Some(2.0), basis: Basis::Like }
        );
        assert_eq!(
            e[at("jam/sphere/N40/seed1/variable")],
            Expected { seconds: Some(2.0), basis: Basis::Kind }
        );
        assert_eq!(e[at("relax/sphere/N20/seed2/variable/step1")].basis, Basis::Unknown);

        // One realization of each size down the first step: the N40 step is priced by the
        // model from how the step compares with the jam at N20.
        for name in ["jam/sphere/N40/seed1/variable", "relax/sphere/N20/seed1/variable/step1"] {
            own[at(name)] = Some(times[at(name)]);
        }
        let e = est.estimate(&own);
        let m = e[at("relax/sphere/N40/seed2/variable/step1")];
        assert_eq!(m.basis, Basis::Model);
        assert!((m.seconds.unwrap() - 1.5).abs() < 1e-9, "{m:?}");
        assert_eq!(
            e[at("jam/sphere/N40/seed4/variable")],
            Expected { seconds: Some(6.0), basis: Basis::Like }
        );
        // Step 2 has run nowhere: the mean of the relax tasks of its size, else its kind.
        assert_eq!(
            e[at("relax/sphere/N20/seed1/variable/step2")],
            Expected { seconds: Some(0.5), basis: Basis::Size }
        );
        assert_eq!(
            e[at("relax/sphere/N40/seed1/variable/step2")],
            Expected { seconds: Some(0.5), basis: Basis::Kind }
        );
        assert_eq!(e[at("aggregate/spheres")].basis, Basis::Unknown);

        // Everything but the aggregate finished: the remaining work is the aggregate alone,
        // which no recorded task can price.
        let left: Vec<usize> = vec![at("aggregate/spheres")];
        for (i, t) in times.iter().enumerate() {
            if !left.contains(&i) {
                own[i] = Some(*t);
            }
        }
        let e = est.estimate(&own);
        assert_eq!(Eta::of(&e, &left, |_| None, 2, 1.0).render(), "ETA ? (1 untimed)");
    }

    /// The ETA sums what is left of each task over the cores and says on what basis the tasks
    /// left were estimated.
    #[test]
    fn the_eta_counts_what_is_left_and_how_it_was_estimated() {
        let e = [
            Expected { seconds: Some(100.0), basis: Basis::Like },
            Expected { seconds: Some(40.0), basis: Basis::Like },
            Expected { seconds: Some(30.0), basis: Basis::Model },
            Expected { seconds: Some(10.0), basis: Basis::Kind },
            Expected { seconds: None, basis: Basis::Unknown },
            Expected { seconds: Some(5.0), basis: Basis::Slot },
        ];
        // Task 0 has run for 70 s (30 s left), task 1 has overrun its estimate (nothing left).
        let running = |i: usize| match i {
            0 => Some(70.0),
            1 => Some(55.0),
            _ => None,
        };
        let eta = Eta::of(&e, &[0, 1, 2, 3, 4], running, 2, 1.0);
        assert_eq!(eta.seconds, (30.0 + 0.0 + 30.0 + 10.0) / 2.0);
        assert_eq!(eta.render(), "ETA 35s (2 like · 1 model · 1 kind mean · 1 untimed)");
        let eta = Eta::of(&e, &[5, 0], |_| None, 1, 1.0);
        assert_eq!(eta.render(), "ETA 1m45s (1 own · 1 like)");
        assert_eq!(Eta::of(&e, &[], |_| None, 1, 1.0).render(), "ETA 0s");
        // Half of the cores' time so far went into tasks (the rest into the executor, a
        // loaded host or idle cores): the work left takes twice as long.
        assert_eq!(efficiency(30.0, 10.0, 2, 40.0), 0.5);
        assert_eq!(Eta::of(&e, &[5, 0], |_| None, 1, 0.5).seconds, 210.0);
        assert_eq!(
            (
                efficiency(0.0, 0.0, 2, 0.5),
                efficiency(0.0, 0.0, 2, 100.0),
                efficiency(500.0, 0.0, 2, 100.0)
            ),
            (1.0, Eta::MIN_EFFICIENCY, 1.0)
        );
        assert_eq!(
            (fmt_secs(59.4), fmt_secs(3600.0 * 2.0 + 5.0 * 60.0)),
            ("59s".to_string(), "2h05m".to_string())
        );
    }

    /// The interned estimator gives what the string-keyed factor model gives.
    #[test]
    fn the_estimator_and_the_factor_model_agree() {
        let (tasks, times) = first_run();
        let est = Estimator::from_tasks(tasks.iter().map(|(n, k)| (n.as_str(), *k)));
        let keep = |n: &str| n.contains("seed1/") || (n.contains("N20") && n.starts_with("jam"));
        let own: Vec<Option<f64>> =
            tasks.iter().zip(&times).map(|((n, _), t)| keep(n).then_some(*t)).collect();
        let model = FactorModel::fit(
            tasks.iter().zip(&own).filter_map(|((n, _), t)| t.map(|t| (n.as_str(), t))),
        );
        let e = est.estimate(&own);
        for (i, (n, _)) in tasks.iter().enumerate() {
            if e[i].basis == Basis::Model {
                assert_eq!(e[i].seconds, model.predict(n), "{n}");
            }
        }
    }
}
