//! Mean absolute deviation of a Poisson count, in closed form: the statistical floor of T.
//!
//! A histogram bin of g(r) holding a Poisson count X of mean μ, read against the count c that
//! g = 1 stands for, contributes E|X/c − 1| = E|X − c| / c to T. Splitting
//! |x − c| = (x − c) + 2 (c − x)⁺ gives
//!
//! `E|X − c| = μ − c + 2 Σ_{x=0}^{⌊c⌋} (c − x) P(x)`, `P(x) = e^{−μ} μ^x / x!`,
//!
//! a finite sum: no series is truncated except where its terms fall below 1e-18 of the
//! accumulated sum. At c = μ = an integer k it reduces to the textbook 2 e^{−k} k^{k+1} / k!
//! (tested).

/// ln x! — exact sums below 20, Stirling's series with three correction terms from 20 on
/// (absolute error below the next term, 1/(1680 x⁷): 4e-13 at x = 20).
fn ln_factorial(x: u64) -> f64 {
    if x < 20 {
        return (2..=x).map(|k| (k as f64).ln()).sum();
    }
    let n = x as f64;
    let (n2, n3) = (n * n, n * n * n);
    n * n.ln() - n + 0.5 * (std::f64::consts::TAU * n).ln() + 1.0 / (12.0 * n) - 1.0 / (360.0 * n3)
        + 1.0 / (1260.0 * n3 * n2)
}

/// Poisson probability P(X = x) for mean `mu` > 0.
fn pmf(x: u64, mu: f64) -> f64 {
    (x as f64 * mu.ln() - mu - ln_factorial(x)).exp()
}

/// E|X − c| for X ~ Poisson(`mu`), `mu` ≥ 0, any real `c`.
pub fn mean_abs_deviation(mu: f64, c: f64) -> f64 {
    if mu <= 0.0 {
        return c.abs(); // X = 0 surely
    }
    if c < 0.0 {
        return mu - c; // X ≥ 0 > c
    }
    let k = c.floor() as u64;
    // Σ_{x ≤ k} (c − x) P(x), downwards from x = k with P(x − 1) = P(x) x / μ. Below the mode
    // (x < μ) the terms only shrink, so the sum stops once they are negligible.
    let mut p = pmf(k, mu);
    let mut below = 0.0;
    let mut x = k;
    loop {
        let term = (c - x as f64) * p;
        below += term;
        if x == 0 || ((x as f64) < mu && term < 1e-18 * below) {
            break;
        }
        p *= x as f64 / mu;
        x -= 1;
    }
    mu - c + 2.0 * below
}

/// E|X/c − 1| for X ~ Poisson(`mu`) and `c` > 0: one bin's contribution to the noise in
/// |g − 1| when g = X / c.
pub fn mean_abs_relative_deviation(mu: f64, c: f64) -> f64 {
    mean_abs_deviation(mu, c) / c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// E|X − c| by brute force: the sum over x = 0 .. 50 + 20 μ with P(x) from the recursion
    /// P(0) = e^{−μ}, P(x) = P(x − 1) μ / x (no Stirling), for moderate μ.
    fn brute(mu: f64, c: f64) -> f64 {
        let mut p = (-mu).exp();
        let mut s = c.abs() * p;
        for x in 1..(50 + 20 * mu as u64) {
            p *= mu / x as f64;
            s += (x as f64 - c).abs() * p;
        }
        s
    }

    #[test]
    fn agrees_with_the_brute_force_sum() {
        for &(mu, c) in &[
            (0.3, 0.3),
            (1.0, 1.0),
            (2.5, 3.0),
            (7.0, 6.2),
            (30.0, 29.5),
            (30.0, 40.0),
            (0.5, 0.0),
            (12.0, -1.0),
        ] {
            let (a, b) = (mean_abs_deviation(mu, c), brute(mu, c));
            assert!((a - b).abs() < 1e-12 * b.max(1.0), "mu {mu} c {c}: {a} vs {b}");
        }
    }

    #[test]
    fn integer_mean_matches_the_textbook_formula() {
        // E|X − k| = 2 e^{−k} k^{k+1} / k! for X ~ Poisson(k); k! by direct product in logs.
        for k in [1u64, 4, 10, 25, 100, 400] {
            let ln_kfact: f64 = (2..=k).map(|j| (j as f64).ln()).sum();
            let textbook = 2.0 * (-(k as f64) + (k + 1) as f64 * (k as f64).ln() - ln_kfact).exp();
            let ours = mean_abs_deviation(k as f64, k as f64);
            assert!((ours - textbook).abs() < 1e-11 * textbook, "k = {k}: {ours} vs {textbook}");
        }
    }

    #[test]
    fn large_means_approach_the_normal_limit() {
        // For μ → ∞, E|X − μ| → sqrt(2 μ / π) (1 + O(1/μ)).
        let mu = 1.0e6;
        let r = mean_abs_deviation(mu, mu) / (2.0 * mu / std::f64::consts::PI).sqrt();
        assert!((r - 1.0).abs() < 1e-5, "{r}");
    }
}
