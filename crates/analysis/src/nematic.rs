//! Nematic order S2 of cubic-symmetry grains (cubes and the octahedral family).
//!
//! A cubic grain has three {100} axes u_1, u_2, u_3 (lab frame, sign-free) and no preferred one,
//! so its axes are sorted among three orthonormal directors d_1, d_2, d_3 (the paper, after
//! Betts & al.), iterating until the assignment is stable:
//! 1. each grain's axes go to the directors by the permutation π maximising
//!    Σ_k (d_k · u_π(k))² (all 6 permutations tried; the sign of u never matters);
//! 2. each director's tensor Q'_k = (1/N) Σ_i u_i,π(k) u_i,π(k)^T is formed and d_k set to its
//!    leading eigenvector;
//! 3. the three d_k are re-orthogonalised to the nearest rotation (polar factor U V^T of the SVD
//!    of [d_1 d_2 d_3], which treats the directors alike).
//!
//! The iteration can stop in a local optimum, so it is started from the lab axes and from the
//! axes of a few grains spread through the list ([`NematicSettings::starts`]); the start with
//! the largest Σ_k λ_max(Q'_k) wins.
//!
//! Two conventions (docs/design.md §5), both reported for every director:
//! - S2 = λ_max(Q_k), Q_k = (1/N) Σ (3/2 u u^T - I/2) = (3/2) Q'_k - I/2: the standard uniaxial
//!   order parameter, 1 for perfect alignment, 0 for isotropic without sorting;
//! - S2' = 2 λ_max(Q'_k) - 1, the paper's "2 λ_max - 1" applied to Q'. Since
//!   λ_max(Q) = (3/2) λ_max(Q') - 1/2, S2' = (4 S2 - 1)/3;
//! - S2_literal = 2 λ_max(Q_k) - 1 = 2 S2 - 1, the paper's formula taken literally with its
//!   own Q (its Eq. for Q, then "S2 = 2 λ_max - 1"). All three are 1 for perfect alignment.
//!
//! The sorting makes uniformly random orientations score well above zero, so the same
//! statistic for N uniformly random orientations (mean and sample standard deviation over
//! [`NematicSettings::baseline_draws`] fixed-seed draws) is reported beside it.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::sync::{Mutex, OnceLock};

use crate::error::{AnalysisError, Result};

/// The six permutations of (0, 1, 2): `PERMS[p][k]` is the axis given to director k.
const PERMS: [[usize; 3]; 6] = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];

/// Settings of the director sorting and of the random baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NematicSettings {
    /// Cap on sorting iterations per start. Default 100 (aligned and ordered packings settle
    /// in a few; random ones in tens).
    pub max_iter: usize,
    /// Number of starts: the lab axes plus `starts - 1` grains' own axes. Default 4.
    pub starts: usize,
    /// Number of uniformly random draws of N orientations for the baseline; 0 skips it.
    /// Default 12.
    pub baseline_draws: usize,
    /// Seed of the baseline's ChaCha8 stream. Default 2013.
    pub baseline_seed: u64,
}

impl Default for NematicSettings {
    fn default() -> Self {
        NematicSettings { max_iter: 100, starts: 4, baseline_draws: 12, baseline_seed: 2013 }
    }
}

/// One director and its order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Director {
    /// Unit director (lab frame, sign arbitrary): leading eigenvector of Q'_k.
    pub axis: [f64; 3],
    /// S2 = λ_max(Q_k), Q = (1/N) Σ (3/2 u u - I/2).
    pub s2: f64,
    /// S2' = 2 λ_max(Q'_k) - 1, Q' = (1/N) Σ u u.
    pub s2_prime: f64,
    /// S2_literal = 2 λ_max(Q_k) - 1 = 2 S2 - 1 (the paper's formula with its Q).
    pub s2_literal: f64,
}

/// Nematic order of a set of cubic grains.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NematicOrder {
    /// The three directors, largest S2 first.
    pub directors: Vec<Director>,
    /// S2 of the largest director (the reported value).
    pub s2: f64,
    /// S2' of the largest director.
    pub s2_prime: f64,
    /// S2_literal of the largest director.
    pub s2_literal: f64,
    /// Sorting iterations of the winning start.
    pub iterations: usize,
    /// Whether the winning start reached a stable assignment within `max_iter`.
    pub converged: bool,
}

/// The same statistic for uniformly random orientations at the same N.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NematicBaseline {
    /// Number of grains per draw.
    pub n: usize,
    /// Number of draws.
    pub draws: usize,
    /// Seed of the draws.
    pub seed: u64,
    /// Mean of S2 (largest director) over the draws.
    pub s2_mean: f64,
    /// Sample standard deviation of S2 over the draws.
    pub s2_std: f64,
    /// Mean of S2'.
    pub s2_prime_mean: f64,
    /// Sample standard deviation of S2'.
    pub s2_prime_std: f64,
    /// Mean of S2_literal.
    pub s2_literal_mean: f64,
    /// Sample standard deviation of S2_literal.
    pub s2_literal_std: f64,
}

/// Nematic order and its random baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Nematic {
    /// The packing's order.
    pub order: NematicOrder,
    /// Baseline for N random orientations (`None` when `baseline_draws` is 0).
    pub baseline: Option<NematicBaseline>,
}

/// Lab-frame {100} axes of each grain: `q_i * axes[k]`.
pub fn lab_axes(q: &[UnitQuaternion<f64>], axes: &[Vector3<f64>; 3]) -> Vec<[Vector3<f64>; 3]> {
    q.iter().map(|q| [q * axes[0], q * axes[1], q * axes[2]]).collect()
}

struct Sorted {
    t: [Matrix3<f64>; 3],
    iterations: usize,
    converged: bool,
}

fn leading(m: &Matrix3<f64>) -> (f64, Vector3<f64>) {
    let e = m.symmetric_eigen();
    let k = e.eigenvalues.imax();
    (e.eigenvalues[k], e.eigenvectors.column(k).into_owned())
}

/// One start of the sorting iteration from the directors `d` (columns).
fn sort_from(
    u: &[[Vector3<f64>; 3]],
    mut d: Matrix3<f64>,
    max_iter: usize,
    assign: &mut [u8],
) -> Sorted {
    assign.iter_mut().for_each(|a| *a = u8::MAX);
    let mut iterations = 0;
    loop {
        iterations += 1;
        let dk = [d.column(0).into_owned(), d.column(1).into_owned(), d.column(2).into_owned()];
        let mut t = [Matrix3::zeros(); 3];
        let mut changed = false;
        for (axes, a) in u.iter().zip(assign.iter_mut()) {
            let mut c = [[0.0; 3]; 3];
            for k in 0..3 {
                for m in 0..3 {
                    c[k][m] = dk[k].dot(&axes[m]).powi(2);
                }
            }
            let mut best = 0;
            let mut best_v = f64::NEG_INFINITY;
            for (p, perm) in PERMS.iter().enumerate() {
                let v = c[0][perm[0]] + c[1][perm[1]] + c[2][perm[2]];
                if v > best_v {
                    best_v = v;
                    best = p;
                }
            }
            if *a != best as u8 {
                changed = true;
                *a = best as u8;
            }
            for k in 0..3 {
                let x = &axes[PERMS[best][k]];
                t[k] += x * x.transpose();
            }
        }
        if !changed || iterations >= max_iter {
            return Sorted { t, iterations, converged: !changed };
        }
        let e = Matrix3::from_columns(&[leading(&t[0]).1, leading(&t[1]).1, leading(&t[2]).1]);
        let svd = e.svd(true, true);
        d = svd.u.expect("u requested") * svd.v_t.expect("v_t requested");
    }
}

/// Sort the axes `u` (per grain, lab frame, unit) among three directors and measure S2.
pub fn nematic_order(u: &[[Vector3<f64>; 3]], settings: &NematicSettings) -> Result<NematicOrder> {
    let n = u.len();
    if n == 0 {
        return Err(AnalysisError::TooFewSamples { what: "nematic order", needed: 1, got: 0 });
    }
    if settings.max_iter == 0 || settings.starts == 0 {
        return Err(AnalysisError::Setting {
            name: "nematic",
            reason: "max_iter and starts must be >= 1".into(),
        });
    }
    for (i, axes) in u.iter().enumerate() {
        if !axes.iter().all(|a| a.iter().all(|x| x.is_finite())) {
            return Err(AnalysisError::NonFinite { what: "grain axis", index: i });
        }
    }
    let mut assign = vec![u8::MAX; n];
    let mut best: Option<(f64, Sorted)> = None;
    for start in 0..settings.starts {
        let d0 = if start == 0 {
            Matrix3::identity()
        } else {
            let g = &u[(start * n / settings.starts).min(n - 1)];
            Matrix3::from_columns(g)
        };
        let s = sort_from(u, d0, settings.max_iter, &mut assign);
        let obj: f64 = s.t.iter().map(|t| leading(t).0).sum();
        if best.as_ref().is_none_or(|(b, _)| obj > *b) {
            best = Some((obj, s));
        }
    }
    let (_, s) = best.expect("at least one start");
    let mut directors: Vec<Director> =
        s.t.iter()
            .map(|t| {
                let (l, v) = leading(&(t / n as f64));
                Director {
                    axis: [v[0], v[1], v[2]],
                    s2: 1.5 * l - 0.5,
                    s2_prime: 2.0 * l - 1.0,
                    s2_literal: 3.0 * l - 2.0,
                }
            })
            .collect();
    directors.sort_by(|a, b| b.s2.total_cmp(&a.s2));
    Ok(NematicOrder {
        s2: directors[0].s2,
        s2_prime: directors[0].s2_prime,
        s2_literal: directors[0].s2_literal,
        directors,
        iterations: s.iterations,
        converged: s.converged,
    })
}

/// S2 statistics of `draws` sets of `n` uniformly random orientations (ChaCha8 from `seed`).
pub fn random_baseline(n: usize, settings: &NematicSettings) -> Result<NematicBaseline> {
    let draws = settings.baseline_draws;
    if draws < 2 {
        return Err(AnalysisError::TooFewSamples {
            what: "nematic baseline draws",
            needed: 2,
            got: draws,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(settings.baseline_seed);
    let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
    let mut s2 = Vec::with_capacity(draws);
    let mut s2p = Vec::with_capacity(draws);
    let mut s2l = Vec::with_capacity(draws);
    for _ in 0..draws {
        let q: Vec<UnitQuaternion<f64>> =
            (0..n).map(|_| crate::random::uniform_rotation(&mut rng)).collect();
        let o = nematic_order(&lab_axes(&q, &axes), settings)?;
        s2.push(o.s2);
        s2p.push(o.s2_prime);
        s2l.push(o.s2_literal);
    }
    let stats = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
        (m, var.sqrt())
    };
    let (s2_mean, s2_std) = stats(&s2);
    let (s2_prime_mean, s2_prime_std) = stats(&s2p);
    let (s2_literal_mean, s2_literal_std) = stats(&s2l);
    Ok(NematicBaseline {
        n,
        draws,
        seed: settings.baseline_seed,
        s2_mean,
        s2_std,
        s2_prime_mean,
        s2_prime_std,
        s2_literal_mean,
        s2_literal_std,
    })
}

/// [`random_baseline`], memoised for the life of the process: the baseline is a pure function
/// of N and the settings, and a study analyses many packings of the same N, so each baseline is
/// computed once (the first call pays for it, about half the cost of a full analysis at
/// N = 1600).
pub fn random_baseline_cached(n: usize, settings: &NematicSettings) -> Result<NematicBaseline> {
    type Key = (usize, usize, usize, usize, u64);
    static CACHE: OnceLock<Mutex<BTreeMap<Key, NematicBaseline>>> = OnceLock::new();
    let key =
        (n, settings.max_iter, settings.starts, settings.baseline_draws, settings.baseline_seed);
    let cache = CACHE.get_or_init(|| Mutex::new(BTreeMap::new()));
    if let Some(b) = cache.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
        return Ok(b.clone());
    }
    let b = random_baseline(n, settings)?;
    cache.lock().unwrap_or_else(|e| e.into_inner()).insert(key, b.clone());
    Ok(b)
}

/// Nematic order of grains with orientations `q` and body-frame {100} axes `axes`, with the
/// random baseline ([`random_baseline_cached`]) when `settings.baseline_draws > 0`.
pub fn nematic(
    q: &[UnitQuaternion<f64>],
    axes: &[Vector3<f64>; 3],
    settings: &NematicSettings,
) -> Result<Nematic> {
    let order = nematic_order(&lab_axes(q, axes), settings)?;
    let baseline = if settings.baseline_draws > 0 {
        Some(random_baseline_cached(q.len(), settings)?)
    } else {
        None
    };
    Ok(Nematic { order, baseline })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::uniform_rotations;
    use rand::RngExt;

    const E: [Vector3<f64>; 3] =
        [Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 1.0, 0.0), Vector3::new(0.0, 0.0, 1.0)];

    #[test]
    fn aligned_grains_give_one() {
        let q0 = UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0);
        // the same orientation up to cubic symmetry operations (90° turns, axis swaps)
        let ops = [
            UnitQuaternion::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
        ];
        let q: Vec<_> = (0..50).map(|i| q0 * ops[i % 3]).collect();
        let o = nematic_order(&lab_axes(&q, &E), &NematicSettings::default()).unwrap();
        for d in &o.directors {
            assert!((d.s2 - 1.0).abs() < 1e-12 && (d.s2_prime - 1.0).abs() < 1e-12, "{d:?}");
            assert!((d.s2_literal - 1.0).abs() < 1e-12);
        }
        assert!(o.converged);
        let lead = Vector3::from(o.directors[0].axis);
        let best = (0..3).map(|k| lead.dot(&(q0 * E[k])).abs()).fold(0.0, f64::max);
        assert!((best - 1.0).abs() < 1e-12);
    }

    #[test]
    fn in_plane_disorder_gives_the_known_partial_order() {
        // Every grain's z axis along lab z, rotated about it by a uniform angle. The z director
        // has S2 = 1. In the plane, each grain's nearest axis makes an angle ψ uniform on
        // [-π/4, π/4] with its director, <cos² ψ> = 1/2 + 1/π, so the in-plane directors have
        // S2 = (3/2)(1/2 + 1/π) - 1/2 = 1/4 + 3/(2π) ≈ 0.7275.
        let n = 4000;
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let q: Vec<_> = (0..n)
            .map(|_| {
                UnitQuaternion::from_axis_angle(
                    &Vector3::z_axis(),
                    std::f64::consts::TAU * rng.random::<f64>(),
                )
            })
            .collect();
        let o = nematic_order(&lab_axes(&q, &E), &NematicSettings::default()).unwrap();
        assert!((o.s2 - 1.0).abs() < 1e-12);
        assert!(Vector3::from(o.directors[0].axis).z.abs() > 1.0 - 1e-12);
        let expect = 0.25 + 1.5 / std::f64::consts::PI;
        for d in &o.directors[1..] {
            // sampling error of <cos²ψ> over 4000 grains ~ 0.2/sqrt(4000) = 0.003
            assert!((d.s2 - expect).abs() < 0.015, "{} vs {expect}", d.s2);
            assert!((d.s2_prime - (4.0 * d.s2 - 1.0) / 3.0).abs() < 1e-12);
            assert!((d.s2_literal - (2.0 * d.s2 - 1.0)).abs() < 1e-12);
        }
    }

    #[test]
    fn random_orientations_give_the_baseline() {
        let n = 400;
        let set = NematicSettings::default();
        let b = random_baseline(n, &set).unwrap();
        // well above zero: sorting alone orders random axes
        assert!(b.s2_mean > 0.1 && b.s2_std > 0.0 && b.s2_std < 0.1, "{b:?}");
        for seed in [101, 102, 103] {
            let o = nematic_order(&lab_axes(&uniform_rotations(n, seed), &E), &set).unwrap();
            assert!(
                (o.s2 - b.s2_mean).abs() < 4.0 * b.s2_std,
                "{} vs {} ± {}",
                o.s2,
                b.s2_mean,
                b.s2_std
            );
        }
        // deterministic, and the memo returns the same
        assert_eq!(random_baseline(n, &set).unwrap(), b);
        assert_eq!(random_baseline_cached(n, &set).unwrap(), b);
        assert_eq!(random_baseline_cached(n, &set).unwrap(), b);
    }

    /// The reference sampler: a ChaCha20 stream (not the crate's ChaCha8 stream) through
    /// Box-Muller into normalised 4D Gaussians, a different method from `crate::random`'s
    /// Shoemake draws, for reference Monte Carlo in these tests.
    struct Reference(rand_chacha::ChaCha20Rng);

    impl Reference {
        fn new(seed: u64) -> Reference {
            Reference(rand_chacha::ChaCha20Rng::seed_from_u64(seed))
        }

        /// Uniform on (0, 1].
        fn uniform(&mut self) -> f64 {
            use rand::RngExt;
            1.0 - self.0.random::<f64>()
        }

        /// Standard normal by Box-Muller (one of the pair).
        fn gauss(&mut self) -> f64 {
            let (u1, u2) = (self.uniform(), self.uniform());
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }

        /// Haar-random rotation: a normalised 4D Gaussian is uniform on the unit 3-sphere, and
        /// the double cover S^3 -> SO(3) carries that measure to the Haar measure.
        fn haar(&mut self) -> UnitQuaternion<f64> {
            loop {
                let v =
                    nalgebra::Vector4::new(self.gauss(), self.gauss(), self.gauss(), self.gauss());
                let r = v.norm();
                if r > 1e-6 {
                    return UnitQuaternion::new_unchecked(nalgebra::Quaternion::from(v / r));
                }
            }
        }
    }

    fn mean_sd(v: &[f64]) -> (f64, f64) {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt())
    }

    /// S2 of `draws` sets of `n` Haar-random orientations from the test's own sampler.
    fn reference_s2(
        rng: &mut Reference,
        n: usize,
        draws: usize,
        set: &NematicSettings,
    ) -> Vec<f64> {
        (0..draws)
            .map(|_| {
                let q: Vec<_> = (0..n).map(|_| rng.haar()).collect();
                nematic_order(&lab_axes(&q, &E), set).unwrap().s2
            })
            .collect()
    }

    /// Pins the random baseline (mean and spread of S2 over fixed-seed ChaCha8/Shoemake draws)
    /// against a plain Monte Carlo of the same statistic on rotations from an independent
    /// sampler (ChaCha20 -> Box-Muller -> normalised 4D Gaussian quaternion, Haar by the
    /// rotation invariance of the Gaussian). Both estimate the same expectation, so the means
    /// agree within 4 combined standard errors of the mean (per-draw spread: the larger of
    /// the two sample values): at N = 100 and N = 1600, for the default 12 draws and for a
    /// wider library sample. The three conventions are affine in λ_max, so the baseline's S2'
    /// and S2_literal means and spreads must be (4 m - 1)/3, 2 m - 1 and 4/3, 2 times S2's.
    #[test]
    fn random_baseline_agrees_with_an_independent_haar_monte_carlo() {
        let set = NematicSettings::default();
        let mut rng = Reference::new(0x5eed_2026);
        for (n, lib_draws, mc_draws) in [(100usize, 200usize, 400usize), (1600, 24, 36)] {
            let v = reference_s2(&mut rng, n, mc_draws, &set);
            let (m_mc, sd_mc) = mean_sd(&v);
            let wide =
                random_baseline(n, &NematicSettings { baseline_draws: lib_draws, ..set.clone() })
                    .unwrap();
            for b in [random_baseline_cached(n, &set).unwrap(), wide] {
                let se =
                    sd_mc.max(b.s2_std) * (1.0 / b.draws as f64 + 1.0 / mc_draws as f64).sqrt();
                assert!(
                    (b.s2_mean - m_mc).abs() < 4.0 * se,
                    "N = {n}, {} draws: {} vs reference {m_mc} ± {se}",
                    b.draws,
                    b.s2_mean
                );
                // 12 draws: the sample sd is within a factor ~2 of the true one (chi², 11 dof)
                let ratio = b.s2_std / sd_mc;
                assert!(
                    ratio > 0.4 && ratio < 2.0,
                    "N = {n}: sd {} vs reference {sd_mc}",
                    b.s2_std
                );
                assert!((b.s2_prime_mean - (4.0 * b.s2_mean - 1.0) / 3.0).abs() < 1e-12);
                assert!((b.s2_literal_mean - (2.0 * b.s2_mean - 1.0)).abs() < 1e-12);
                assert!((b.s2_prime_std - 4.0 / 3.0 * b.s2_std).abs() < 1e-12);
                assert!((b.s2_literal_std - 2.0 * b.s2_std).abs() < 1e-12);
            }
        }
    }

    /// Pins the baseline's large-N behaviour and the numbers ARCHITECTURE.md quotes. For
    /// N -> ∞ with Haar orientations every director frame is a fixed point of the sorting (the
    /// lab frame by symmetry), each grain's axes go to the directors by the best permutation,
    /// and Q'_k tends to its expectation, diagonal with leading entry
    /// a = E[(1/3) max_π Σ_k R_kπ(k)²]; so S2 -> 1.5 a - 0.5. a is computed here by plain Monte
    /// Carlo (2·10^5 independent Haar matrices, no sorting code; a ≈ 0.697, S2_∞ ≈ 0.546). At
    /// finite N the reported S2 exceeds it by the fitting bias of choosing the frame and the
    /// largest of three noisy directors, O(N^-1/2): positive, and about 4 times larger at
    /// N = 100 than at N = 1600. The N = 1600 baseline rounds to the quoted 0.560 / 0.414 /
    /// 0.121 (S2 / S2' / S2_literal).
    #[test]
    fn random_baseline_tends_to_the_unsorted_limit_and_matches_the_quoted_values() {
        let mut rng = Reference::new(1600);
        let m = 200_000;
        let mut sum = 0.0;
        for _ in 0..m {
            let r = rng.haar().to_rotation_matrix().into_inner();
            let best = PERMS
                .iter()
                .map(|p| (0..3).map(|k| r[(k, p[k])].powi(2)).sum::<f64>())
                .fold(0.0, f64::max);
            sum += best / 3.0;
        }
        let a = sum / m as f64;
        // per-sample spread of best/3 is < 0.15, so the SE of a is < 4e-4
        assert!(a > 2.0 / 3.0 && a < 0.72, "a = {a}");
        let s2_inf = 1.5 * a - 0.5;
        let set = NematicSettings::default();
        let b100 = random_baseline_cached(100, &set).unwrap();
        let b1600 = random_baseline_cached(1600, &set).unwrap();
        let (e100, e1600) = (b100.s2_mean - s2_inf, b1600.s2_mean - s2_inf);
        assert!(e1600 > 0.0 && e1600 < 0.03, "excess at N = 1600: {e1600} (S2_inf = {s2_inf})");
        let ratio = e100 / e1600;
        assert!(
            ratio > 2.5 && ratio < 6.5,
            "excess ratio N = 100 / 1600: {ratio} (1/sqrt(N) gives 4)"
        );
        let milli = |x: f64| (1000.0 * x).round() as i64;
        assert_eq!(
            (milli(b1600.s2_mean), milli(b1600.s2_prime_mean), milli(b1600.s2_literal_mean)),
            (560, 414, 121),
            "{b1600:?}"
        );
    }

    #[test]
    fn bad_input() {
        assert!(nematic_order(&[], &NematicSettings::default()).is_err());
        let bad = [[Vector3::new(f64::NAN, 0.0, 0.0), Vector3::y(), Vector3::z()]];
        assert!(nematic_order(&bad, &NematicSettings::default()).is_err());
    }
}
