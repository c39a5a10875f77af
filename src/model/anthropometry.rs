//! Segment inertia parameters the subject file does not give, from a published table: de Leva
//! (1996), "Adjustments to Zatsiorsky–Seluyanov's segment inertia parameters", J. Biomech.
//! 29(9):1223–1230, Table 4 (males). Each segment's mass is a fraction of the body mass, its
//! centre of mass a fraction of its length from the proximal joint, its radii of gyration
//! fractions of its length.

/// One segment's row of de Leva's Table 4 (fractions, not %).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeLeva {
    /// Segment mass / body mass.
    pub mass: f64,
    /// Centre of mass from the proximal joint / segment length.
    pub com: f64,
    /// Radius of gyration about the sagittal (flexion) axis / segment length.
    pub sagittal: f64,
    /// Radius of gyration about the longitudinal axis / segment length.
    pub longitudinal: f64,
}

/// Thigh, males: 14.16 %, 40.95 % from the hip, r 32.9 % (sagittal), 14.9 % (longitudinal).
pub const THIGH: DeLeva = DeLeva {
    mass: 0.1416,
    com: 0.4095,
    sagittal: 0.329,
    longitudinal: 0.149,
};

/// Lower trunk (pelvis, de Leva's LPT), males: 11.17 %.
pub const PELVIS_MASS: f64 = 0.1117;

/// A segment's mass (kg), COM distance from its proximal joint (m) and principal moments of
/// inertia about its COM (kg m²): longitudinal, then the two transverse ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentInertia {
    pub mass_kg: f64,
    pub com_m: f64,
    pub longitudinal_kgm2: f64,
    pub transverse_kgm2: f64,
}

impl DeLeva {
    /// The segment of a subject of `body_mass_kg` whose segment is `length_m` long:
    /// `m = f_m M`, `c = f_c L`, `I = m (f_r L)²`.
    pub fn segment(&self, body_mass_kg: f64, length_m: f64) -> SegmentInertia {
        let mass_kg = self.mass * body_mass_kg;
        let gyration = |f: f64| mass_kg * (f * length_m).powi(2);
        SegmentInertia {
            mass_kg,
            com_m: self.com * length_m,
            longitudinal_kgm2: gyration(self.longitudinal),
            transverse_kgm2: gyration(self.sagittal),
        }
    }
}
