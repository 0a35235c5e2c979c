//! Literature values the figures mark, each with its source: the one table of them in the code
//! ([`TABLE`]), so that a value is changed, and its source checked, in one place.
//!
//! The paper (Smith et al., variable-cell jamming) quotes these beside its figures: Fig. 3a
//! draws "previous results from Refs. SmiPRE2011, JiaPRE2011" as reference points; the text of
//! Figs. 2b and 3a sets the maximally random jammed (MRJ) hard tetrahedra of Jiao and Torquato
//! and the earlier fixed-cell soft tetrahedra against its own mean φ_J of 0.627; the text of
//! Fig. 8b quotes about one face-face contact per octahedron in a cube-shaped cell; the
//! sphere validation figure (ours) sets φ_J and Z against O'Hern et al. Each entry says where
//! it is drawn ([`LiteratureValue::drawn_on`]).
//!
//! Values are as the paper quotes them (its `\cite` key is kept in [`LiteratureValue::cite_key`]);
//! "≈" values carry no uncertainty. Units: packing fractions and contact numbers are
//! dimensionless.
//!
//! ```
//! use report::literature::{Mark, TABLE};
//! let mrj = Mark::MrjTetrahedraZff.value();
//! assert_eq!((mrj.value, mrj.uncertainty), (2.21, Some(0.01)));
//! assert_eq!(TABLE.len(), Mark::ALL.len());
//! assert!(mrj.label().contains("Jiao & Torquato 2011"));
//! ```

use crate::chart::band::{Band, BandAxis};
use crate::chart::Colour;

/// What a literature value measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Packing fraction φ of a jammed (or maximally random jammed) packing.
    Phi,
    /// Jamming threshold φ_J of soft grains.
    PhiJ,
    /// Face-face contacts per grain Z_ff.
    Zff,
    /// Contacts per grain Z.
    Z,
}

impl Quantity {
    /// The symbol drawn in labels.
    pub fn symbol(self) -> &'static str {
        match self {
            Quantity::Phi => "φ",
            Quantity::PhiJ => "φ_J",
            Quantity::Zff => "Z_ff",
            Quantity::Z => "Z",
        }
    }
}

/// One literature value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiteratureValue {
    /// Which entry this is ([`Mark`]); `TABLE[m as usize].mark == m`.
    pub mark: Mark,
    /// The system, short enough for a legend: grains, hard or soft, cell, protocol.
    pub system: &'static str,
    pub quantity: Quantity,
    /// The value as quoted (dimensionless).
    pub value: f64,
    /// The quoted ± (same units), `None` for a value quoted as "≈" or without an error.
    pub uncertainty: Option<f64>,
    /// Short citation drawn in labels, e.g. "Jiao & Torquato 2011".
    pub short: &'static str,
    /// Full reference.
    pub source: &'static str,
    /// The paper's `\cite` key for it ("" for the paper itself).
    pub cite_key: &'static str,
    /// The figures that draw it, and how.
    pub drawn_on: &'static str,
}

impl LiteratureValue {
    /// "value ± error" or "≈ value" as drawn.
    pub fn value_text(&self) -> String {
        match self.uncertainty {
            Some(e) => format!("{} = {} ± {}", self.quantity.symbol(), self.value, e),
            None => format!("{} ≈ {}", self.quantity.symbol(), self.value),
        }
    }
    /// Legend label: system, value and short citation.
    pub fn label(&self) -> String {
        format!("{}: {} ({})", self.system, self.value_text(), self.short)
    }
    /// The quoted interval [value − error, value + error] (a point without an error).
    pub fn interval(&self) -> (f64, f64) {
        let e = self.uncertainty.unwrap_or(0.0);
        (self.value - e, self.value + e)
    }
}

/// A reference band on `axis` for `primary` (its value ± its quoted error, a line when it has
/// none), labelled with the system, the values of `primary` and `also` (other quantities of the
/// same system and source, quoted in the label only) and the short citation.
pub fn band(primary: Mark, also: &[Mark], axis: BandAxis, colour: Colour) -> Band {
    let p = primary.value();
    let values: Vec<String> = std::iter::once(primary)
        .chain(also.iter().copied())
        .map(|m| m.value().value_text())
        .collect();
    let label = format!("{}: {} ({})", p.system, values.join(", "), p.short);
    Band::around(&label, axis, p.value, p.uncertainty.unwrap_or(0.0), colour)
}

/// The entries of [`TABLE`], in its order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Mark {
    MrjTetrahedraPhi,
    MrjTetrahedraZff,
    FixedCellTetrahedraPhiJ,
    FixedCellTetrahedraZff,
    PaperTetrahedraPhiJ,
    FixedCellOctahedraZff,
    SoftSpheresPhiJ,
    SoftSpheresZ,
}

impl Mark {
    /// Every mark, in table order.
    pub const ALL: [Mark; 8] = [
        Mark::MrjTetrahedraPhi,
        Mark::MrjTetrahedraZff,
        Mark::FixedCellTetrahedraPhiJ,
        Mark::FixedCellTetrahedraZff,
        Mark::PaperTetrahedraPhiJ,
        Mark::FixedCellOctahedraZff,
        Mark::SoftSpheresPhiJ,
        Mark::SoftSpheresZ,
    ];
    /// Its entry of [`TABLE`].
    pub fn value(self) -> &'static LiteratureValue {
        &TABLE[self as usize]
    }
}

const JIAO_TORQUATO: &str = "Y. Jiao and S. Torquato, Phys. Rev. E 84, 041309 (2011)";
const SMITH_2011: &str = "K. C. Smith, T. S. Fisher and M. Alam, Phys. Rev. E 84, 030301(R) (2011)";
const OHERN_2003: &str =
    "C. S. O'Hern, L. E. Silbert, A. J. Liu and S. R. Nagel, Phys. Rev. E 68, 011306 (2003)";
const PAPER: &str = "Smith, Srivastava, Fisher and Alam, variable-cell method for stress-controlled jamming (the reproduced paper)";

/// The literature values, one row each.
pub static TABLE: [LiteratureValue; 8] = [
    LiteratureValue {
        mark: Mark::MrjTetrahedraPhi,
        system: "MRJ hard tetrahedra",
        quantity: Quantity::Phi,
        value: 0.763,
        uncertainty: Some(0.005),
        short: "Jiao & Torquato 2011",
        source: JIAO_TORQUATO,
        cite_key: "JiaPRE2011",
        drawn_on:
            "quoted in the Fig. 3a reference label (Fig. 2b's phi_J axis in the paper's text)",
    },
    LiteratureValue {
        mark: Mark::MrjTetrahedraZff,
        system: "MRJ hard tetrahedra",
        quantity: Quantity::Zff,
        value: 2.21,
        uncertainty: Some(0.01),
        short: "Jiao & Torquato 2011",
        source: JIAO_TORQUATO,
        cite_key: "JiaPRE2011",
        drawn_on: "Fig. 3a: horizontal reference band (T is not quoted, so a line across T)",
    },
    LiteratureValue {
        mark: Mark::FixedCellTetrahedraPhiJ,
        system: "soft tetrahedra, fixed cubic cell",
        quantity: Quantity::PhiJ,
        value: 0.634,
        uncertainty: Some(0.011),
        short: "Smith et al. 2011",
        source: SMITH_2011,
        cite_key: "SmiPRE2011",
        drawn_on:
            "quoted in the Fig. 3a reference label (Fig. 2b's phi_J axis in the paper's text)",
    },
    LiteratureValue {
        mark: Mark::FixedCellTetrahedraZff,
        system: "soft tetrahedra, fixed cubic cell",
        quantity: Quantity::Zff,
        value: 1.0,
        uncertainty: None,
        short: "Smith et al. 2011",
        source: SMITH_2011,
        cite_key: "SmiPRE2011",
        drawn_on: "Fig. 3a: horizontal reference line (T is not quoted)",
    },
    LiteratureValue {
        mark: Mark::PaperTetrahedraPhiJ,
        system: "soft tetrahedra, variable cell (the paper)",
        quantity: Quantity::PhiJ,
        value: 0.627,
        uncertainty: None,
        short: "Smith et al., this paper",
        source: PAPER,
        cite_key: "",
        drawn_on: "the paper's mean over Fig. 2b (the figure that plots tetrahedra's phi_J)",
    },
    LiteratureValue {
        mark: Mark::FixedCellOctahedraZff,
        system: "soft octahedra, fixed cubic cell",
        quantity: Quantity::Zff,
        value: 1.0,
        uncertainty: None,
        short: "Smith et al. 2011",
        source: SMITH_2011,
        cite_key: "SmiPRE2011",
        drawn_on: "Fig. 8b: reference point at s = 0 (the octahedron)",
    },
    LiteratureValue {
        mark: Mark::SoftSpheresPhiJ,
        system: "monodisperse soft spheres",
        quantity: Quantity::PhiJ,
        value: 0.639,
        uncertainty: None,
        short: "O'Hern et al. 2003",
        source: OHERN_2003,
        cite_key: "HerPRE2003",
        drawn_on: "sphere validation figure: horizontal reference line on the phi_J panel",
    },
    LiteratureValue {
        mark: Mark::SoftSpheresZ,
        system: "frictionless spheres at jamming, isostatic 2d",
        quantity: Quantity::Z,
        value: 6.0,
        uncertainty: None,
        short: "O'Hern et al. 2003",
        source: OHERN_2003,
        cite_key: "HerPRE2003",
        drawn_on: "sphere validation figure: horizontal reference line on the Z panel",
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_index_their_rows() {
        for (i, m) in Mark::ALL.iter().enumerate() {
            assert_eq!(*m as usize, i);
            assert_eq!(m.value().mark, *m);
        }
    }

    /// The values as the paper quotes them (docs/design.md §7).
    #[test]
    fn values_are_the_quoted_ones() {
        let v = |m: Mark| (m.value().value, m.value().uncertainty);
        assert_eq!(v(Mark::MrjTetrahedraPhi), (0.763, Some(0.005)));
        assert_eq!(v(Mark::MrjTetrahedraZff), (2.21, Some(0.01)));
        assert_eq!(v(Mark::FixedCellTetrahedraPhiJ), (0.634, Some(0.011)));
        assert_eq!(v(Mark::FixedCellTetrahedraZff), (1.0, None));
        assert_eq!(v(Mark::PaperTetrahedraPhiJ), (0.627, None));
        assert_eq!(v(Mark::SoftSpheresPhiJ), (0.639, None));
        assert_eq!(v(Mark::SoftSpheresZ), (6.0, None));
    }

    #[test]
    fn bands_span_the_quoted_error() {
        let b = band(Mark::MrjTetrahedraZff, &[Mark::MrjTetrahedraPhi], BandAxis::Y, Colour::Black);
        assert_eq!(
            b.label,
            "MRJ hard tetrahedra: Z_ff = 2.21 ± 0.01, φ = 0.763 ± 0.005 (Jiao & Torquato 2011)"
        );
        assert!(
            (b.lo - 2.20).abs() < 1e-12 && (b.hi - 2.22).abs() < 1e-12 && b.centre == Some(2.21)
        );
        let l = band(Mark::SoftSpheresPhiJ, &[], BandAxis::Y, Colour::Grey);
        assert_eq!((l.lo, l.hi), (0.639, 0.639));
        assert_eq!(l.label, "monodisperse soft spheres: φ_J ≈ 0.639 (O'Hern et al. 2003)");
    }

    #[test]
    fn labels_and_intervals() {
        let m = Mark::FixedCellTetrahedraPhiJ.value();
        assert_eq!(
            m.label(),
            "soft tetrahedra, fixed cubic cell: φ_J = 0.634 ± 0.011 (Smith et al. 2011)"
        );
        let (lo, hi) = m.interval();
        assert!((lo - 0.623).abs() < 1e-12 && (hi - 0.645).abs() < 1e-12);
        assert_eq!(Mark::SoftSpheresPhiJ.value().value_text(), "φ_J ≈ 0.639");
        assert_eq!(Mark::SoftSpheresZ.value().interval(), (6.0, 6.0));
        for r in &TABLE {
            assert!(
                !r.source.is_empty() && !r.short.is_empty() && !r.drawn_on.is_empty(),
                "{:?}",
                r.mark
            );
        }
    }
}
