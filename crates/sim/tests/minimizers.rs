//! The three minimizers on problems whose answers are known: Rosenbrock, badly scaled
//! quadratics (with and without the diagonal preconditioner), a non-finite region, caps,
//! traces, monitors, re-basing, and an inconsistent gradient (line-search failure).

use sim::minimize::{Cg, Criterion, Fire, Lbfgs, Method, Minimizer, Objective, Report, RunOptions, Status};

/// Extended Rosenbrock: sum over pairs of (1 - x_{2i})² + 100 (x_{2i+1} - x_{2i}²)²; minimum 0 at 1.
struct Rosenbrock {
    n: usize,
}

impl Objective for Rosenbrock {
    fn dim(&self) -> usize {
        self.n
    }
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        let mut f = 0.0;
        for i in (0..self.n).step_by(2) {
            let (a, b) = (1.0 - x[i], x[i + 1] - x[i] * x[i]);
            f += a * a + 100.0 * b * b;
            g[i] = -2.0 * a - 400.0 * x[i] * b;
            g[i + 1] = 200.0 * b;
        }
        f
    }
}

/// f = ½ Σ c_k (x_k - 1)² with curvatures c_k spread over `decades` decades; optionally coupled
/// through a well-conditioned SPD matrix: f = ½ (x-1)ᵀ D A D (x-1), D = diag(sqrt c).
struct Quadratic {
    c: Vec<f64>,
    coupled: bool,
    precondition: bool,
}

impl Quadratic {
    fn new(n: usize, decades: f64, coupled: bool, precondition: bool) -> Self {
        let c = (0..n).map(|k| 10f64.powf(decades * k as f64 / (n - 1) as f64)).collect();
        Quadratic { c, coupled, precondition }
    }
}

impl Objective for Quadratic {
    fn dim(&self) -> usize {
        self.c.len()
    }
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        let n = self.c.len();
        let u: Vec<f64> = (0..n).map(|k| self.c[k].sqrt() * (x[k] - 1.0)).collect();
        // A = I + 0.3 (tridiagonal neighbours): eigenvalues in [0.4, 1.6].
        let au: Vec<f64> = (0..n)
            .map(|k| {
                let mut v = u[k];
                if self.coupled {
                    if k > 0 {
                        v += 0.3 * u[k - 1];
                    }
                    if k + 1 < n {
                        v += 0.3 * u[k + 1];
                    }
                }
                v
            })
            .collect();
        for k in 0..n {
            g[k] = self.c[k].sqrt() * au[k];
        }
        0.5 * u.iter().zip(&au).map(|(a, b)| a * b).sum::<f64>()
    }
    fn preconditioner(&mut self, _x: &[f64], diag: &mut [f64]) -> bool {
        if self.precondition {
            for (d, c) in diag.iter_mut().zip(&self.c) {
                *d = 1.0 / c;
            }
        }
        self.precondition
    }
}

/// f = Σ (x_k - 2)² - μ log(1 - x_k): finite only for x_k < 1 (+∞ beyond), minimum inside at
/// the root of 2 (x - 2) + μ / (1 - x) = 0.
struct Barrier {
    n: usize,
    mu: f64,
}

impl Barrier {
    fn minimizer(&self) -> f64 {
        // 2(x-2)(1-x) + μ = 0  <=>  -2x² + 6x - 4 + μ = 0; the root below 1.
        let (a, b, c) = (-2.0, 6.0, -4.0 + self.mu);
        let disc = (b * b - 4.0 * a * c).sqrt();
        let r1 = (-b + disc) / (2.0 * a);
        let r2 = (-b - disc) / (2.0 * a);
        if r1 < 1.0 { r1 } else { r2 }
    }
}

impl Objective for Barrier {
    fn dim(&self) -> usize {
        self.n
    }
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        let mut f = 0.0;
        for k in 0..self.n {
            if x[k] >= 1.0 {
                g[k] = f64::NAN;
                f = f64::INFINITY;
                continue;
            }
            f += (x[k] - 2.0).powi(2) - self.mu * (1.0 - x[k]).ln();
            g[k] = 2.0 * (x[k] - 2.0) + self.mu / (1.0 - x[k]);
        }
        f
    }
}

fn grad_crit(tol: f64) -> Criterion {
    Criterion { gradient: tol, max_iterations: 20_000, ..Criterion::default() }
}

fn run(m: &dyn Minimizer, obj: &mut dyn Objective, x: &mut [f64], crit: &Criterion) -> Report {
    m.minimize(obj, x, crit, &RunOptions::default(), None)
}

fn fire_for_stiff() -> Fire {
    // Rosenbrock's curvature reaches ~1000 near the valley: Δt must stay below ~2/sqrt(1000).
    Fire { dt_start: 0.002, dt_max: 0.02, dt_min: 1e-5, ..Fire::default() }
}

#[test]
fn rosenbrock_all_methods_reach_the_minimum() {
    let cases: Vec<(Box<dyn Minimizer>, f64)> = vec![
        (Box::new(Lbfgs::default()), 1e-8),
        (Box::new(Cg::default()), 1e-8),
        (Box::new(fire_for_stiff()), 1e-6),
    ];
    for (m, tol) in cases {
        let mut obj = Rosenbrock { n: 2 };
        let mut x = vec![-1.2, 1.0];
        let r = run(m.as_ref(), &mut obj, &mut x, &grad_crit(tol));
        assert_eq!(r.status, Status::Converged, "{}: {:?}", m.name(), r);
        assert!((x[0] - 1.0).abs() < 1e-4 && (x[1] - 1.0).abs() < 1e-4, "{}: x = {x:?}", m.name());
        assert!(r.residuals.gradient.unwrap() <= tol);
        assert!(r.evaluations >= r.iterations);
    }
}

#[test]
fn lbfgs_extended_rosenbrock_is_fast() {
    let mut obj = Rosenbrock { n: 20 };
    let mut x: Vec<f64> = (0..20).map(|k| if k % 2 == 0 { -1.2 } else { 1.0 }).collect();
    let r = run(&Lbfgs::default(), &mut obj, &mut x, &grad_crit(1e-8));
    assert_eq!(r.status, Status::Converged);
    assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-6));
    // Textbook L-BFGS (m = 10) solves this in a few tens of iterations.
    assert!(r.iterations < 100, "iterations {}", r.iterations);
}

#[test]
fn preconditioning_helps_on_badly_scaled_quadratics() {
    for coupled in [false, true] {
        let n = 60;
        let crit = grad_crit(1e-6);
        let mut counts = Vec::new();
        for pre in [true, false] {
            for m in [Method::Lbfgs(Lbfgs::default()), Method::Cg(Cg::default())] {
                let mut obj = Quadratic::new(n, 6.0, coupled, pre);
                let mut x = vec![0.0; n];
                let r = run(&m, &mut obj, &mut x, &crit);
                assert_eq!(r.status, Status::Converged, "{} pre={pre} coupled={coupled}: {:?}", m.name(), r.status);
                counts.push((m.name(), pre, r.iterations));
            }
        }
        let it = |name: &str, pre: bool| counts.iter().find(|c| c.0 == name && c.1 == pre).unwrap().2;
        // Diagonal preconditioning removes the 1e6 spread: with an exact diagonal (uncoupled)
        // one or two steps; with coupling the remaining condition number is 4.
        if !coupled {
            assert!(it("lbfgs", true) <= 3, "{counts:?}");
        }
        assert!(it("lbfgs", true) <= 25, "{counts:?}");
        assert!(it("lbfgs", false) >= 5 * it("lbfgs", true), "{counts:?}");
        assert!(it("cg", false) >= 5 * it("cg", true), "{counts:?}");
    }
}

#[test]
fn fire_uses_the_preconditioner_as_inverse_mass() {
    // Curvatures 1 .. 1e4: unpreconditioned FIRE needs Δt < 2e-2 and crawls along the soft
    // directions; with P = 1/c every mode has unit frequency.
    let n = 20;
    let crit = grad_crit(1e-6);
    let mut obj = Quadratic::new(n, 4.0, true, true);
    let mut x = vec![0.0; n];
    let pre = run(&Fire::default(), &mut obj, &mut x, &crit);
    assert_eq!(pre.status, Status::Converged, "{pre:?}");
    let mut obj = Quadratic::new(n, 4.0, true, false);
    let mut x = vec![0.0; n];
    let plain = Fire { precondition: false, dt_start: 0.001, dt_max: 0.01, dt_min: 1e-6, ..Fire::default() };
    let nopre = run(&plain, &mut obj, &mut x, &crit);
    assert_eq!(nopre.status, Status::Converged, "{nopre:?}");
    assert!(nopre.iterations >= 5 * pre.iterations, "pre {} nopre {}", pre.iterations, nopre.iterations);
}

#[test]
fn non_finite_region_is_avoided() {
    let methods: Vec<Box<dyn Minimizer>> = vec![Box::new(Lbfgs::default()), Box::new(Cg::default()), Box::new(Fire { dt_start: 0.05, dt_max: 0.2, ..Fire::default() })];
    for m in methods {
        let mut obj = Barrier { n: 5, mu: 0.01 };
        let xstar = obj.minimizer();
        let mut x: Vec<f64> = (0..5).map(|k| -0.5 + 0.1 * k as f64).collect();
        let r = run(m.as_ref(), &mut obj, &mut x, &grad_crit(1e-7));
        assert_eq!(r.status, Status::Converged, "{}: {r:?}", m.name());
        assert!(r.value.is_finite());
        for v in &x {
            assert!((v - xstar).abs() < 1e-6, "{}: {v} vs {xstar}", m.name());
        }
    }
}

#[test]
fn non_finite_start_is_reported() {
    let mut obj = Barrier { n: 2, mu: 0.1 };
    for m in [Method::Lbfgs(Lbfgs::default()), Method::Cg(Cg::default()), Method::Fire(Fire::default())] {
        let mut x = vec![2.0, 0.0];
        let r = run(&m, &mut obj, &mut x, &grad_crit(1e-8));
        assert_eq!(r.status, Status::NonFinite, "{}", m.name());
        assert_eq!(r.evaluations, 1);
        assert_eq!(x, vec![2.0, 0.0], "state untouched");
    }
}

#[test]
fn iteration_cap_is_reported_not_raised() {
    let mut obj = Rosenbrock { n: 2 };
    let mut x = vec![-1.2, 1.0];
    let crit = Criterion { gradient: 1e-12, max_iterations: 3, ..Criterion::default() };
    let r = run(&Lbfgs::default(), &mut obj, &mut x, &crit);
    assert_eq!(r.status, Status::IterationCap);
    assert_eq!(r.iterations, 3);
    assert_eq!(r.criterion, crit);
    assert!(r.value < 24.2, "three descent steps lower f(-1.2, 1) = 24.2");
}

#[test]
fn inconsistent_gradient_ends_in_line_search_failure() {
    /// f = x², gradient reported with the wrong sign: every "descent" direction goes uphill.
    struct Liar;
    impl Objective for Liar {
        fn dim(&self) -> usize {
            1
        }
        fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
            g[0] = -2.0 * x[0];
            x[0] * x[0]
        }
    }
    for m in [Method::Lbfgs(Lbfgs::default()), Method::Cg(Cg::default())] {
        let mut x = vec![1.0];
        let r = run(&m, &mut Liar, &mut x, &grad_crit(1e-8));
        assert_eq!(r.status, Status::LineSearchFailure, "{}", m.name());
        assert_eq!(x, vec![1.0], "no uphill step accepted");
    }
}

/// Observables for the trace: f and x_0.
struct Traced(Rosenbrock);
impl Objective for Traced {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        self.0.eval(x, g)
    }
    fn observable_names(&self) -> Vec<String> {
        vec!["x0".into(), "x0^2".into()]
    }
    fn observe(&mut self, x: &[f64], out: &mut Vec<f64>) {
        out.push(x[0]);
        out.push(x[0] * x[0]);
    }
}

#[test]
fn trace_records_observables_every_iteration() {
    let mut obj = Traced(Rosenbrock { n: 2 });
    let mut x = vec![-1.2, 1.0];
    let r = Lbfgs::default().minimize(&mut obj, &mut x, &grad_crit(1e-8), &RunOptions { trace_every: 1 }, None);
    let t = r.trace.expect("trace requested");
    assert_eq!(t.names, vec!["x0", "x0^2"]);
    assert_eq!(t.rows.len(), r.iterations + 1, "initial state plus one row per iteration");
    assert_eq!(t.rows[0].observables, vec![-1.2, 1.44]);
    let last = t.rows.last().unwrap();
    assert_eq!(last.iteration, r.iterations);
    assert_eq!(last.observables[0], x[0]);
    assert!(t.rows.windows(2).all(|w| w[1].value <= w[0].value), "L-BFGS descends every iteration");
}

#[test]
fn monitor_can_interrupt() {
    let mut obj = Rosenbrock { n: 2 };
    let mut x = vec![-1.2, 1.0];
    let mut seen = 0;
    let mut mon = |p: &sim::minimize::Progress| {
        seen += 1;
        p.iteration < 5
    };
    let r = Cg::default().minimize(&mut obj, &mut x, &grad_crit(1e-10), &RunOptions::default(), Some(&mut mon));
    assert_eq!(r.status, Status::Interrupted);
    assert_eq!(r.iterations, 5);
    assert_eq!(seen, 6);
}

/// f = Σ (1 - cos(ref_k + x_k - φ_k)): the variables are offsets from references that the
/// rebase hook absorbs once |x_k| > 0.3. Minimum where ref + x = φ.
struct Angles {
    reference: Vec<f64>,
    target: Vec<f64>,
    rebased: usize,
}
impl Objective for Angles {
    fn dim(&self) -> usize {
        self.target.len()
    }
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        let mut f = 0.0;
        for k in 0..x.len() {
            let a = self.reference[k] + x[k] - self.target[k];
            f += 1.0 - a.cos();
            g[k] = a.sin();
        }
        f
    }
    fn rebase(&mut self, x: &mut [f64], _grad: &mut [f64], _tangents: &mut [&mut [f64]]) -> bool {
        // A translation of the chart: gradient and tangents are unchanged.
        let mut any = false;
        for (r, xk) in self.reference.iter_mut().zip(x.iter_mut()) {
            if xk.abs() > 0.3 {
                *r += *xk;
                *xk = 0.0;
                self.rebased += 1;
                any = true;
            }
        }
        any
    }
}

#[test]
fn rebase_hook_is_called_and_counted() {
    for m in [Method::Lbfgs(Lbfgs::default()), Method::Cg(Cg::default()), Method::Fire(Fire::default())] {
        let mut obj = Angles { reference: vec![0.0; 3], target: vec![1.0, -2.0, 2.5], rebased: 0 };
        let mut x = vec![0.0; 3];
        let r = run(&m, &mut obj, &mut x, &grad_crit(1e-9));
        assert_eq!(r.status, Status::Converged, "{}: {r:?}", m.name());
        assert!(r.rebases > 0 && obj.rebased >= r.rebases, "{}", m.name());
        for ((r, xk), t) in obj.reference.iter().zip(&x).zip(&obj.target) {
            let a = r + xk - t;
            assert!(a.sin().abs() < 1e-8 && a.cos() > 0.0, "{}: residual angle {a}", m.name());
        }
    }
}

/// `f = ½ (x - 100.05)²` in one variable with a trust cap `|α d| ≤ 0.1` on every trial step (like
/// the enthalpy's displacement cap), that records the largest `|x|` it was asked about.
struct FarMinimum {
    max_abs_x: f64,
}
impl Objective for FarMinimum {
    fn dim(&self) -> usize {
        1
    }
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        self.max_abs_x = self.max_abs_x.max(x[0].abs());
        g[0] = x[0] - 100.05;
        0.5 * (x[0] - 100.05).powi(2)
    }
    fn max_step(&mut self, _x: &[f64], d: &[f64]) -> f64 {
        0.1 / d[0].abs()
    }
}

/// Regression (docs/methods.md, finding 4: FIRE in a fixed-shape cell from φ = 0.001 could end
/// with a fractional coordinate of 3.7e8). Far from the minimum every FIRE step is cut by the
/// objective's step cap; if the velocity kept growing by `Δt F` regardless, the first uphill
/// step would move back by `Δt v / 2`, the uncapped velocity, i.e. thousands of times the step
/// taken. A capped step caps the velocity too, so the back-step undoes half the step actually
/// taken and no trial leaves the region the steps have explored.
#[test]
fn fire_never_jumps_beyond_its_capped_steps() {
    let mut obj = FarMinimum { max_abs_x: 0.0 };
    let mut x = [0.0];
    let crit = Criterion { gradient: 1e-6, max_iterations: 20_000, ..Criterion::default() };
    let r = run(&Fire { dt_start: 0.1, dt_max: 1.0, ..Fire::default() }, &mut obj, &mut x, &crit);
    assert_eq!(r.status, Status::Converged, "{r:?}");
    assert!((x[0] - 100.05).abs() <= 1e-6);
    // Steps of at most 0.1 from 0 towards 100.05: no trial beyond the minimum plus one step.
    assert!(obj.max_abs_x <= 100.2, "FIRE evaluated x = {}", obj.max_abs_x);
}
