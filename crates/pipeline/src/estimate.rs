//! Expected run times of a plan's tasks, from the times recorded in the cache's slots: for
//! the progress bar's ETA and for `jamflow plan`'s estimate of the work left, which matters
//! for a study that runs for days in pieces (`--stop-after`).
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

use std::collections::BTreeMap;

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
    name.split('/').find(|c| c.strip_prefix('N').is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit())))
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
    let rest: Vec<&str> = class.split('/').enumerate().filter(|&(i, _)| i != 1 && i != n).map(|(_, c)| c).collect();
    Some((parts[1].to_string(), parts[n].to_string(), rest.join("/")))
}

/// `ln t = a(shape) + b(size) + c(rest)`, fitted by least squares to recorded task times.
///
/// Alternating means (backfitting): each sweep sets every level of one factor to the mean
/// residual of the tasks at that level, which never increases the sum of squares; it stops
/// after [`FactorModel::SWEEPS`] sweeps or when no level moves by more than 1e-9. Times are
/// floored at [`FactorModel::FLOOR_S`] before the logarithm (tasks that take no measurable
/// time). The fit is deterministic: levels are kept in sorted maps and tasks in input order.
///
/// The exponential of a least-squares fit in `ln t` is a geometric mean, which undercounts a
/// sum over tasks whose times scatter (seeds of one task differ by up to 10×): predictions
/// are multiplied by the smearing factor, the mean of `exp(residual)` over the fitted tasks,
/// so that they estimate arithmetic means.
#[derive(Debug, Clone)]
pub struct FactorModel {
    shape: BTreeMap<String, f64>,
    size: BTreeMap<String, f64>,
    rest: BTreeMap<String, f64>,
    /// The smearing factor (1 for an empty or exact fit).
    smear: f64,
}

impl FactorModel {
    /// Maximum number of sweeps.
    pub const SWEEPS: usize = 200;
    /// Floor of a recorded time before its logarithm, seconds.
    pub const FLOOR_S: f64 = 1e-3;

    /// Fits the model to `(task name, seconds)`; names without factors are ignored.
    pub fn fit<'a>(records: impl IntoIterator<Item = (&'a str, f64)>) -> FactorModel {
        let rows: Vec<((String, String, String), f64)> = records
            .into_iter()
            .filter_map(|(name, t)| factors_of(name).map(|f| (f, t.max(Self::FLOOR_S).ln())))
            .collect();
        let mut m = FactorModel { shape: BTreeMap::new(), size: BTreeMap::new(), rest: BTreeMap::new(), smear: 1.0 };
        for ((a, b, c), _) in &rows {
            m.shape.insert(a.clone(), 0.0);
            m.size.insert(b.clone(), 0.0);
            m.rest.insert(c.clone(), 0.0);
        }
        for _ in 0..Self::SWEEPS {
            let mut moved: f64 = 0.0;
            for which in 0..3 {
                let mut sums: BTreeMap<&str, (f64, usize)> = BTreeMap::new();
                for ((a, b, c), y) in &rows {
                    let (key, others) = match which {
                        0 => (a.as_str(), m.size[b] + m.rest[c]),
                        1 => (b.as_str(), m.shape[a] + m.rest[c]),
                        _ => (c.as_str(), m.shape[a] + m.size[b]),
                    };
                    let e = sums.entry(key).or_insert((0.0, 0));
                    e.0 += y - others;
                    e.1 += 1;
                }
                let levels = match which {
                    0 => &mut m.shape,
                    1 => &mut m.size,
                    _ => &mut m.rest,
                };
                for (k, (sum, count)) in sums {
                    let v = levels.get_mut(k).expect("every level was inserted above");
                    let new = sum / count as f64;
                    moved = moved.max((new - *v).abs());
                    *v = new;
                }
            }
            if moved <= 1e-9 {
                break;
            }
        }
        if !rows.is_empty() {
            m.smear = rows.iter().map(|((a, b, c), y)| (y - m.shape[a] - m.size[b] - m.rest[c]).exp()).sum::<f64>() / rows.len() as f64;
        }
        m
    }

    /// The model's time for `name`, seconds, if each of its factors was seen in the fit.
    pub fn predict(&self, name: &str) -> Option<f64> {
        let (a, b, c) = factors_of(name)?;
        Some((self.shape.get(&a)? + self.size.get(&b)? + self.rest.get(&c)?).exp() * self.smear)
    }
}

/// Expected times of every task of `plan` (plan task order) from `cache`'s slot records.
pub fn expected_times(plan: &Plan, cache: &Cache) -> Vec<Expected> {
    let own: Vec<Option<f64>> = plan.tasks().iter().map(|t| cache.slot(&t.name).map(|r| r.task_seconds())).collect();
    let mut by_class: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let mut by_kind: BTreeMap<TaskKind, (f64, usize)> = BTreeMap::new();
    let mut by_size: BTreeMap<(TaskKind, String), (f64, usize)> = BTreeMap::new();
    for (t, s) in plan.tasks().iter().zip(&own) {
        if let Some(s) = s {
            if let Some(n) = size_of(&t.name) {
                let z = by_size.entry((t.kind, n.to_string())).or_insert((0.0, 0));
                z.0 += s;
                z.1 += 1;
            }
            let c = by_class.entry(class_of(&t.name)).or_insert((0.0, 0));
            c.0 += s;
            c.1 += 1;
            let k = by_kind.entry(t.kind).or_insert((0.0, 0));
            k.0 += s;
            k.1 += 1;
        }
    }
    let mean = |x: &(f64, usize)| x.0 / x.1 as f64;
    let model = FactorModel::fit(plan.tasks().iter().zip(&own).filter_map(|(t, s)| s.map(|s| (t.name.as_str(), s))));
    plan.tasks()
        .iter()
        .zip(&own)
        .map(|(t, s)| match s {
            Some(s) => Expected { seconds: Some(*s), basis: Basis::Slot },
            None => {
                if let Some(c) = by_class.get(&class_of(&t.name)) {
                    Expected { seconds: Some(mean(c)), basis: Basis::Like }
                } else if let Some(m) = model.predict(&t.name) {
                    Expected { seconds: Some(m), basis: Basis::Model }
                } else if let Some(z) = size_of(&t.name).and_then(|n| by_size.get(&(t.kind, n.to_string()))) {
                    Expected { seconds: Some(mean(z)), basis: Basis::Size }
                } else if let Some(k) = by_kind.get(&t.kind) {
                    Expected { seconds: Some(mean(k)), basis: Basis::Kind }
                } else {
                    Expected { seconds: None, basis: Basis::Unknown }
                }
            }
        })
        .collect()
}

/// The line `jamflow plan` prints for the tasks to run (indices `todo`): their expected total
/// and how it was estimated.
pub fn summary_line(expected: &[Expected], todo: &[usize]) -> String {
    let mut total = 0.0;
    let mut count: BTreeMap<Basis, usize> = BTreeMap::new();
    for &i in todo {
        let e = expected[i];
        total += e.seconds.unwrap_or(0.0);
        *count.entry(e.basis).or_insert(0) += 1;
    }
    let g = |b| count.get(&b).copied().unwrap_or(0);
    format!(
        "expected work to run: {} task-seconds ({:.1} task-hours), from recorded times: {} by their own slot, {} by like tasks of other seeds, {} by the shape x size x step model, {} by tasks of the same kind and N, {} by their kind's mean (mixes sizes), {} unknown",
        total.round(),
        total / 3600.0,
        g(Basis::Slot),
        g(Basis::Like),
        g(Basis::Model),
        g(Basis::Size),
        g(Basis::Kind),
        g(Basis::Unknown)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_drop_only_the_seed() {
        assert_eq!(class_of("relax/tetrahedron/N1600/seed12/fixed/step3"), "relax/tetrahedron/N1600/seed*/fixed/step3");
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
            Some(("tetrahedron".into(), "N100".into(), "jam/seed*/variable/lbfgs-g1e-3-L2-m10".into()))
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
                    let left_out = (a == "octahedral-s0.5" && c != "jam") || (a == "cube" && b == "N1600");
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
        let two = FactorModel::fit([("jam/cube/N100/seed1/fixed", 1.0), ("jam/cube/N100/seed2/fixed", 4.0)]);
        let p = two.predict("jam/cube/N100/seed3/fixed").unwrap();
        assert!((p - 2.5).abs() < 1e-9, "{p}");
        assert_eq!(m.predict(&name("sphere", "N100", "jam", 1)), None);
        assert_eq!(m.predict(&name("cube", "N6400", "jam", 1)), None);
        assert_eq!(m.predict("figure/fig2b"), None);
    }
}
