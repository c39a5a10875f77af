use crate::model::subject::{Segments, Subject};

/// World pose of a link frame: translation (m) and rotation quaternion `[x, y, z, w]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkPose {
    pub translation: [f32; 3],
    pub rotation_xyzw: [f32; 4],
}

/// Segment lengths that place the links (SPEC §2.1 geometry, URDF frames of `urdf/leg.urdf`):
/// x forward, y left, z up; hip at the origin, thigh horizontal along +x, knee axis −y, so a
/// positive angle swings the hanging shank (−z) forward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry {
    pub thigh_length: f64,
    pub shank_length: f64,
    pub foot_length: f64,
}

impl LegGeometry {
    pub fn of(subject: &Subject) -> Self {
        Self::of_segments(&subject.segments)
    }

    pub fn of_segments(s: &Segments) -> Self {
        Self {
            thigh_length: s.thigh_length_m,
            shank_length: s.shank_length_m,
            foot_length: s.foot_length_m,
        }
    }

    /// Thigh, shank and foot frames at knee angle `theta` (rad).
    pub fn link_poses(&self, theta: f64) -> [LinkPose; 3] {
        let (s, c) = (theta / 2.0).sin_cos();
        let rotation_xyzw = [0.0, -s as f32, 0.0, c as f32];
        let knee = [self.thigh_length as f32, 0.0, 0.0];
        // The ankle is the knee plus R(−y, θ)·(0, 0, −q2) = q2 (sin θ, 0, −cos θ).
        let q2 = self.shank_length;
        let ankle = [
            (self.thigh_length + q2 * theta.sin()) as f32,
            0.0,
            (-q2 * theta.cos()) as f32,
        ];
        [
            LinkPose {
                translation: [0.0; 3],
                rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
            },
            LinkPose {
                translation: knee,
                rotation_xyzw,
            },
            LinkPose {
                translation: ankle,
                rotation_xyzw,
            },
        ]
    }
}
