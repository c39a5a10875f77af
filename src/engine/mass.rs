//! The identified body as rapier mass properties (SPEC §2.1).

use rapier3d::prelude::*;

use crate::model::subject::BodyParams;

/// The shank–foot's mass properties in the shank frame (SPEC §2.1), the ankle at `ankle`
/// (m, `q2` from the knee): shank mass `m1` at `r1` along the shank with inertia `I1` about its
/// COM, plus the foot's point mass `m2` at the ankle and `r2` along the foot (+x).
pub fn shank_foot_mass(body: &BodyParams, ankle: [f64; 3]) -> MassProperties {
    shank_foot_mass_along(body, ankle, [1.0, 0.0, 0.0])
}

/// [`shank_foot_mass`] with the foot pointing along `forward` (a unit vector of the shank
/// frame, perpendicular to the shank):
///
/// `m = m1 + m2`, `m c = m1 r1 û + m2 (a + r2 f̂)`, `I = I1 𝟙` about the shank's COM plus the
/// parallel-axis terms (rapier adds the two parts), with `a` the ankle, `û = a / q2`.
pub fn shank_foot_mass_along(
    body: &BodyParams,
    [ax, ay, az]: [f64; 3],
    [fx, fy, fz]: [f64; 3],
) -> MassProperties {
    let q2 = body.q2;
    let along = Vector::new((ax / q2) as f32, (ay / q2) as f32, (az / q2) as f32);
    let ankle = Vector::new(ax as f32, ay as f32, az as f32);
    let shank = MassProperties::new(
        along * body.r1 as f32,
        body.m1 as f32,
        Vector::splat(body.i1 as f32),
    );
    let foot = MassProperties::new(
        ankle + Vector::new(fx as f32, fy as f32, fz as f32) * body.r2 as f32,
        body.m2 as f32,
        Vector::ZERO,
    );
    shank + foot
}
