//! Four-lane helpers of the vertex masks: signed distances of a point to four planes and bit
//! masks of comparisons. With AVX each is a few vector instructions ending in `vcmppd` +
//! `vmovmskpd` (the compiler does not find these by itself when the comparisons sit in
//! unrolled loops over vertices); otherwise a scalar loop over the lanes. Both compute the same
//! expressions in the same order (no FMA), so they give the same bits.

/// Bit l set when a[l] > b (false for NaN), l = 0..4.
#[inline(always)]
pub(super) fn gt_mask(a: &[f64; 4], b: f64) -> u32 {
    cmp_mask::<false>(a, b)
}

/// Bit l set when a[l] <= b (false for NaN), l = 0..4.
#[inline(always)]
pub(super) fn le_mask(a: &[f64; 4], b: f64) -> u32 {
    cmp_mask::<true>(a, b)
}

/// Bit l set when a[l] <= b (`LE`) or a[l] > b (not `LE`); false for NaN either way.
#[inline(always)]
fn cmp_mask<const LE: bool>(a: &[f64; 4], b: f64) -> u32 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
    {
        use std::arch::x86_64::{_mm256_cmp_pd, _mm256_loadu_pd, _mm256_movemask_pd, _mm256_set1_pd, _CMP_GT_OQ, _CMP_LE_OQ};
        // SAFETY: `a` is four readable f64 (an unaligned load of exactly its 32 bytes), and the
        // AVX instructions exist on the CPU: this branch is compiled only when the build
        // targets AVX (`target_feature = "avx"`, e.g. x86-64-v3), whose code requires it
        // throughout.
        unsafe {
            let (x, y) = (_mm256_loadu_pd(a.as_ptr()), _mm256_set1_pd(b));
            let c = if LE { _mm256_cmp_pd::<_CMP_LE_OQ>(x, y) } else { _mm256_cmp_pd::<_CMP_GT_OQ>(x, y) };
            _mm256_movemask_pd(c) as u32
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
    {
        let mut m = 0;
        for (l, &x) in a.iter().enumerate() {
            m |= ((if LE { x <= b } else { x > b }) as u32) << l;
        }
        m
    }
}

/// Lanes c..c+4 of `a`, zero past its end.
#[inline(always)]
pub(super) fn chunk<const N: usize>(a: &[f64; N], c: usize) -> [f64; 4] {
    let mut r = [0.0; 4];
    let n = N.saturating_sub(c).min(4);
    r[..n].copy_from_slice(&a[c..c + n]);
    r
}

/// Masks of the signed distances dist_l = (nx_l x + ny_l y + nz_l z) - d_l of the point
/// (x, y, z) to four planes (summed left to right, as `Vector3::dot` then the offset):
/// (bits dist_l > 0, bits dist_l > -cd, bits dist_l > cd).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn dist_masks(nx: &[f64; 4], ny: &[f64; 4], nz: &[f64; 4], d: &[f64; 4], x: f64, y: f64, z: f64, cd: f64) -> (u32, u32, u32) {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
    {
        use std::arch::x86_64::*;
        // SAFETY: each load reads exactly the 32 bytes of a [f64; 4]; the AVX instructions
        // exist on the CPU, see `cmp_mask`. Separate multiplies and adds (no FMA), in the
        // scalar order, so the distances are the scalar ones bit for bit.
        unsafe {
            let s = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(_mm256_loadu_pd(nx.as_ptr()), _mm256_set1_pd(x)), _mm256_mul_pd(_mm256_loadu_pd(ny.as_ptr()), _mm256_set1_pd(y))),
                _mm256_mul_pd(_mm256_loadu_pd(nz.as_ptr()), _mm256_set1_pd(z)),
            );
            let dist = _mm256_sub_pd(s, _mm256_loadu_pd(d.as_ptr()));
            let m = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(dist, _mm256_setzero_pd())) as u32;
            let o = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(dist, _mm256_set1_pd(-cd))) as u32;
            let e = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(dist, _mm256_set1_pd(cd))) as u32;
            (m, o, e)
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
    {
        let (mut m, mut o, mut e) = (0, 0, 0);
        for l in 0..4 {
            let dist = nx[l] * x + ny[l] * y + nz[l] * z - d[l];
            m |= ((dist > 0.0) as u32) << l;
            o |= ((dist > -cd) as u32) << l;
            e |= ((dist > cd) as u32) << l;
        }
        (m, o, e)
    }
}
