//! The paper's own numbers (Smith, Srivastava, Fisher and Alam; docs/design.md §7 and the figure
//! captions), in one table: what `REPORT.md` compares the reproduction against
//! ([`crate::report_md`]). Literature values the paper quotes from other work (maximally random
//! jammed tetrahedra and the like) are not the paper's results and are not here.
//!
//! Each number carries the sizes and realizations the paper measured it on and its rounding:
//! half a unit of the last digit quoted ("0.627" → 5e-4, "≈ 2" → 0.5), the uncertainty the
//! quotation itself leaves.

/// What a quoted number is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Claim {
    /// Mean φ_J of variable-cell tetrahedra over Fig. 2b's realizations.
    TetraPhiJ,
    /// Mean T of variable-cell tetrahedra at N = 1600.
    TetraT1600,
    /// T of variable-cell tetrahedra extrapolated to N → ∞.
    TetraTInfinite,
    /// Z_ff of tetrahedra for N ≥ 400, fixed and variable cells together.
    TetraZff,
    /// Δτ_xy / p at which tetrahedra jammed in a fixed cell yield under oscillatory shear.
    TetraFixedYield,
    /// S2 of 1600 cubes (the paper's 2 λ_max(Q) − 1), "≈ 0.2 in six of eight".
    CubeS2,
    /// Z_ff of 1600 cubes.
    CubeZff,
    /// τ_xy / p at which 1600 cubes yield under the ramp.
    CubeYield,
    /// Z_ff of the octahedral family for s ≤ 0.5.
    FamilyZffLow,
    /// Z_ff of the octahedral family at the largest s (where it saturates).
    FamilyZffHigh,
    /// φ_J of the octahedral family rises most steeply next to s = 0.5.
    FamilyPhiJRise,
}

/// Which of our sizes a number is compared at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sizes {
    /// Every size of the study; the paper's were these.
    All(&'static [u64]),
    /// This N (the largest N when the profile lacks it).
    Exactly(u64),
    /// N at least this (the largest N when the profile has none).
    AtLeast(u64),
}

/// One number of the paper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperNumber {
    pub claim: Claim,
    /// Figure id in `pipeline.yaml` the number belongs to.
    pub figure: &'static str,
    /// What it is, in words.
    pub quantity: &'static str,
    /// As the paper writes it.
    pub quoted: &'static str,
    /// The value (NaN for a trend).
    pub value: f64,
    /// Half a unit of the last quoted digit.
    pub rounding: f64,
    /// The sizes it was measured at.
    pub sizes: Sizes,
    /// Realizations behind it (seeds × sizes the paper averaged).
    pub realizations: u64,
    /// Where the paper says it.
    pub source: &'static str,
}

/// Every number of the paper the reproduction is checked against, in figure order.
pub const PAPER: [PaperNumber; 11] = [
    PaperNumber {
        claim: Claim::TetraPhiJ,
        figure: "fig2b",
        quantity: "mean φ_J, tetrahedra, variable cell (all N of Fig. 2b)",
        quoted: "0.627",
        value: 0.627,
        rounding: 5e-4,
        sizes: Sizes::All(&[100, 400, 1600]),
        realizations: 12,
        source: "Sec. III.A.1: \"an average jamming threshold density of 0.627 [Fig. 2(b)]\"",
    },
    PaperNumber {
        claim: Claim::TetraT1600,
        figure: "fig2b",
        quantity: "mean T, tetrahedra, variable cell, N = 1600",
        quoted: "0.064",
        value: 0.064,
        rounding: 5e-4,
        sizes: Sizes::Exactly(1600),
        realizations: 4,
        source: "Sec. III.A.1: \"on average ... for systems of 1600 tetrahedra is 0.064\"",
    },
    PaperNumber {
        claim: Claim::TetraTInfinite,
        figure: "fig2b",
        quantity: "T extrapolated to N → ∞, tetrahedra, variable cell",
        quoted: "0.058",
        value: 0.058,
        rounding: 5e-4,
        sizes: Sizes::All(&[100, 400, 1600]),
        realizations: 12,
        source: "Sec. III.A.1: \"by extrapolation ... the infinite system to have T = 0.058\"",
    },
    PaperNumber {
        claim: Claim::TetraZff,
        figure: "fig3a",
        quantity: "Z_ff, tetrahedra, N ≥ 400, fixed and variable cells",
        quoted: "≈ 1.2",
        value: 1.2,
        rounding: 0.05,
        sizes: Sizes::AtLeast(400),
        realizations: 16,
        source: "Sec. III.A.2: \"the grouping of Z_ff ≈ 1.2 ... (≳ 400 tetrahedra)\"",
    },
    PaperNumber {
        claim: Claim::TetraFixedYield,
        figure: "fig4a",
        quantity: "yield Δτ_xy / p, 100 tetrahedra jammed in a fixed cell, oscillatory shear",
        quoted: "≈ 5 × 10⁻⁴",
        value: 5e-4,
        rounding: 0.5e-4,
        sizes: Sizes::Exactly(100),
        realizations: 1,
        source: "Sec. III.A.2: \"yielding ... at Δτ_xy/p_ext ≈ 5 × 10⁻⁴\"",
    },
    PaperNumber {
        claim: Claim::CubeS2,
        figure: "fig5a",
        quantity: "S2 = 2 λ_max(Q) − 1, cubes, N = 1600",
        quoted: "≈ 0.2 (six of eight)",
        value: 0.2,
        rounding: 0.05,
        sizes: Sizes::Exactly(1600),
        realizations: 8,
        source: "Sec. III.B: \"six of eight 1600-cube realizations exhibit S2 ≈ 0.2\"",
    },
    PaperNumber {
        claim: Claim::CubeZff,
        figure: "fig5b",
        quantity: "Z_ff, cubes, N = 1600",
        quoted: "≈ 2",
        value: 2.0,
        rounding: 0.5,
        sizes: Sizes::Exactly(1600),
        realizations: 8,
        source: "Sec. III.B: \"approximately 2 per cube on average\"",
    },
    PaperNumber {
        claim: Claim::CubeYield,
        figure: "fig6",
        quantity: "yield τ_xy / p, 1600 cubes, ramp",
        quoted: "≈ 0.035",
        value: 0.035,
        rounding: 5e-4,
        sizes: Sizes::Exactly(1600),
        realizations: 1,
        source: "Sec. III.B: \"the system yields at τ_xy/p_ext ≈ 0.035\"",
    },
    PaperNumber {
        claim: Claim::FamilyZffLow,
        figure: "fig8b",
        quantity: "Z_ff, octahedral family, s ≤ 0.5, N = 1600",
        quoted: "≈ 0.6",
        value: 0.6,
        rounding: 0.05,
        sizes: Sizes::Exactly(1600),
        realizations: 24,
        source: "Sec. III.C: \"for 0 ≤ s ≤ 0.5 ... constant at ≈ 0.6\"",
    },
    PaperNumber {
        claim: Claim::FamilyZffHigh,
        figure: "fig8b",
        quantity: "Z_ff, octahedral family, largest s, N = 1600",
        quoted: "≈ 2",
        value: 2.0,
        rounding: 0.5,
        sizes: Sizes::Exactly(1600),
        realizations: 8,
        source: "Sec. III.C: \"increases linearly and saturates to ≈ 2 contacts per grain\"",
    },
    PaperNumber {
        claim: Claim::FamilyPhiJRise,
        figure: "fig7b",
        quantity: "steepest rise of mean φ_J against s, octahedral family, N = 1600",
        quoted: "near s ≈ 0.5",
        value: 0.5,
        rounding: 0.0,
        sizes: Sizes::Exactly(1600),
        realizations: 8,
        source: "Sec. III.C: \"φ_J exhibits a marked increase as s increases near s ≈ 0.5\"",
    },
];

/// The paper's number for `claim`.
pub fn number(claim: Claim) -> &'static PaperNumber {
    PAPER.iter().find(|p| p.claim == claim).expect("PAPER lists every claim")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_claim_appears_once_with_its_rounding() {
        for (i, a) in PAPER.iter().enumerate() {
            assert_eq!(number(a.claim), a);
            assert!(PAPER[i + 1..].iter().all(|b| b.claim != a.claim), "{:?} twice", a.claim);
            assert!(a.figure.starts_with("fig"), "{}", a.figure);
            assert!(a.realizations >= 1);
        }
        // Rounding is half a unit of the last quoted digit.
        let phi = PAPER.iter().find(|p| p.claim == Claim::TetraPhiJ).unwrap();
        assert_eq!((phi.value, phi.rounding), (0.627, 5e-4));
    }
}
