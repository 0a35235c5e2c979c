//! Bounded kernel density estimate by reflection, for the θ_ff distribution on [0, θ_max].
//!
//! f(x) = (1/(n h)) Σ_i [K((x - x_i)/h) + K((x + x_i)/h) + K((x - 2θ_max + x_i)/h)], K the
//! standard normal kernel, x_i the n samples inside [0, θ_max]. Reflecting each sample about
//! both bounds restores the mass a plain KDE would leak outside the support, so f integrates to
//! 1 over [0, θ_max] (up to the mass of second reflections, below 1e-9 when h < θ_max / 6) and
//! has zero slope at the bounds.
//!
//! Bandwidth (default, [`Bandwidth::Silverman`]): Silverman's rule of thumb
//! h = 0.9 min(σ, IQR/1.34) n^(-1/5), σ the sample standard deviation and IQR the interquartile
//! range of the samples in [0, θ_max]; when that is 0 (all samples equal), h = θ_max / 100.
//! [`Bandwidth::Fixed`] gives h directly. The kernel is truncated at 8h (weight below 1e-14).

use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, Result};

/// How the bandwidth is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Bandwidth {
    /// Silverman's rule of thumb (module doc).
    Silverman,
    /// A fixed bandwidth, in the unit of the samples.
    Fixed(f64),
}

/// Settings of the bounded KDE.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KdeSettings {
    /// Upper bound θ_max of the support (unit of the samples: degrees for θ_ff). Default 90°.
    /// Samples above it are left out and counted in [`Kde::n_outside`].
    pub upper: f64,
    /// Number of evenly spaced evaluation points on [0, upper], ends included. Default 361
    /// (0.25° spacing on [0°, 90°]).
    pub grid_points: usize,
    /// Bandwidth rule. Default Silverman.
    pub bandwidth: Bandwidth,
}

impl Default for KdeSettings {
    fn default() -> Self {
        KdeSettings { upper: 90.0, grid_points: 361, bandwidth: Bandwidth::Silverman }
    }
}

/// A density on [0, upper] evaluated on a grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Kde {
    /// Evaluation points (unit of the samples).
    pub x: Vec<f64>,
    /// Density at each point (inverse unit of the samples); all zero when there are no samples.
    pub density: Vec<f64>,
    /// Bandwidth used.
    pub bandwidth: f64,
    /// Number of samples in [0, upper].
    pub n_samples: usize,
    /// Number of samples above `upper` (left out).
    pub n_outside: usize,
}

/// Silverman's rule of thumb h = 0.9 min(σ, IQR/1.34) n^(-1/5) of sorted samples; `None` when it
/// is zero or there are fewer than 2 samples.
pub fn silverman_bandwidth(sorted: &[f64]) -> Option<f64> {
    let n = sorted.len();
    if n < 2 {
        return None;
    }
    let mean = sorted.iter().sum::<f64>() / n as f64;
    let var = sorted.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let quantile = |p: f64| {
        let pos = p * (n - 1) as f64;
        let (k, f) = (pos.floor() as usize, pos.fract());
        if k + 1 < n {
            sorted[k] * (1.0 - f) + sorted[k + 1] * f
        } else {
            sorted[n - 1]
        }
    };
    let iqr = quantile(0.75) - quantile(0.25);
    let spread = if iqr > 0.0 { var.sqrt().min(iqr / 1.34) } else { var.sqrt() };
    let h = 0.9 * spread * (n as f64).powf(-0.2);
    (h > 0.0).then_some(h)
}

/// The bounded reflection KDE of `samples` on [0, settings.upper]. Negative or non-finite
/// samples are an error.
pub fn bounded_kde(samples: &[f64], settings: &KdeSettings) -> Result<Kde> {
    let upper = settings.upper;
    if !(upper > 0.0 && upper.is_finite()) || settings.grid_points < 2 {
        return Err(AnalysisError::Setting {
            name: "kde",
            reason: "needs upper > 0 and at least 2 grid points".into(),
        });
    }
    crate::error::check_finite("KDE sample", samples)?;
    if let Some(index) = samples.iter().position(|&x| x < 0.0) {
        return Err(AnalysisError::Setting {
            name: "kde samples",
            reason: format!("sample {index} is negative"),
        });
    }
    let mut xs: Vec<f64> = samples.iter().copied().filter(|&x| x <= upper).collect();
    let n_outside = samples.len() - xs.len();
    xs.sort_by(f64::total_cmp);
    let h = match settings.bandwidth {
        Bandwidth::Fixed(h) if h > 0.0 && h.is_finite() => h,
        Bandwidth::Fixed(h) => {
            return Err(AnalysisError::Setting {
                name: "kde.bandwidth",
                reason: format!("{h} is not positive"),
            })
        }
        Bandwidth::Silverman => silverman_bandwidth(&xs).unwrap_or(upper / 100.0),
    };
    let m = settings.grid_points;
    let grid: Vec<f64> = (0..m).map(|k| upper * k as f64 / (m - 1) as f64).collect();
    let mut density = vec![0.0; m];
    if !xs.is_empty() {
        let reach = 8.0 * h;
        let norm = 1.0 / (xs.len() as f64 * h * (2.0 * std::f64::consts::PI).sqrt());
        let k = |u: f64| (-0.5 * u * u).exp();
        for (x, d) in grid.iter().zip(density.iter_mut()) {
            // Samples whose direct or reflected image lies within reach of x.
            let lo = xs.partition_point(|&v| v < x - reach);
            let hi = xs.partition_point(|&v| v <= x + reach);
            let mut acc = 0.0;
            for &v in &xs[lo..hi] {
                acc += k((x - v) / h);
            }
            // reflection about 0: images -v within reach means v < reach - x
            let hi0 = xs.partition_point(|&v| v < reach - x);
            for &v in &xs[..hi0] {
                acc += k((x + v) / h);
            }
            // reflection about upper: image 2 upper - v within reach means v > 2 upper - x - reach
            let lo1 = xs.partition_point(|&v| v <= 2.0 * upper - x - reach);
            for &v in &xs[lo1..] {
                acc += k((x - 2.0 * upper + v) / h);
            }
            *d = acc * norm;
        }
    }
    Ok(Kde { x: grid, density, bandwidth: h, n_samples: xs.len(), n_outside })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn trapezoid(k: &Kde) -> f64 {
        k.x.windows(2)
            .zip(k.density.windows(2))
            .map(|(x, d)| 0.5 * (x[1] - x[0]) * (d[0] + d[1]))
            .sum()
    }

    #[test]
    fn uniform_samples_give_a_flat_density_without_boundary_loss() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let s: Vec<f64> = (0..20000).map(|_| 10.0 * rng.random::<f64>()).collect();
        let k = bounded_kde(
            &s,
            &KdeSettings { upper: 10.0, grid_points: 201, bandwidth: Bandwidth::Fixed(0.5) },
        )
        .unwrap();
        assert!((trapezoid(&k) - 1.0).abs() < 2e-3);
        // flat at 0.1 everywhere, including at the bounds (a plain KDE would give 0.05 there)
        for d in &k.density {
            assert!((d - 0.1).abs() < 0.012, "{d}");
        }
    }

    #[test]
    fn linear_density_near_zero_is_recovered_away_from_the_boundary() {
        // f(x) = 2x on [0, 1]: inverse CDF sqrt(u).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let s: Vec<f64> = (0..50000).map(|_| rng.random::<f64>().sqrt()).collect();
        let k =
            bounded_kde(&s, &KdeSettings { upper: 1.0, grid_points: 101, ..Default::default() })
                .unwrap();
        // Silverman: σ = 1/(3√2) ≈ 0.236, IQR/1.34 ≈ 0.28 -> h ≈ 0.9·0.236·50000^-0.2 ≈ 0.0245
        assert!((k.bandwidth - 0.0245).abs() < 0.002, "h = {}", k.bandwidth);
        assert!((trapezoid(&k) - 1.0).abs() < 1e-3);
        for (x, d) in k.x.iter().zip(&k.density) {
            if *x > 3.0 * k.bandwidth && *x < 1.0 - 3.0 * k.bandwidth {
                assert!((d - 2.0 * x).abs() < 0.1, "f({x}) = {d}");
            }
        }
    }

    #[test]
    fn samples_outside_and_bad_input() {
        let k = bounded_kde(&[1.0, 2.0, 100.0], &KdeSettings::default()).unwrap();
        assert_eq!((k.n_samples, k.n_outside), (2, 1));
        assert!(bounded_kde(&[-1.0], &KdeSettings::default()).is_err());
        assert!(bounded_kde(&[f64::NAN], &KdeSettings::default()).is_err());
        let empty = bounded_kde(&[], &KdeSettings::default()).unwrap();
        assert!(empty.density.iter().all(|&d| d == 0.0));
        // all equal: fallback bandwidth
        let k = bounded_kde(&[5.0; 10], &KdeSettings::default()).unwrap();
        assert_eq!(k.bandwidth, 0.9);
    }
}
