//! Hand motions, planned and followed: a trajectory of the hand pose
//! (`world_T_hand`) over time, in the vocabulary the jobs plan in and every
//! arm follows (the simulated arm here; a real arm's controller, given the
//! same poses).
//!
//! A trajectory is a start pose and a list of segments, each moving linearly
//! (position) and by slerp (orientation) to its target over its duration;
//! holds are segments to the same pose. Builders give straight moves, moves
//! at a speed and rotations about a point. Jitter — the "jagged hand
//! trajectory" of a real arm — is a deterministic sum of sinusoids, smooth
//! and bounded, added to position and orientation; it can be evaluated at
//! any time without state (the simulator draws its terms from a seed).
//!
//! Units: m, rad, s. Pure: time is an argument.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// One leg of a trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    pub duration: f64,
    pub to: Isometry3<f64>,
}

/// Smooth pseudo-random wobble: `Σ a sin(2π f t + φ)` per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Jitter {
    /// (amplitude m, frequency Hz, phase rad) per position axis.
    position: Vec<[(f64, f64, f64); 3]>,
    /// (amplitude rad, frequency Hz, phase rad) per rotation axis.
    rotation: Vec<[(f64, f64, f64); 3]>,
}

impl Jitter {
    /// The jitter of these sinusoids: (amplitude, frequency Hz, phase rad)
    /// per term and axis, amplitudes in m for position and rad for rotation.
    pub fn from_terms(
        position: Vec<[(f64, f64, f64); 3]>,
        rotation: Vec<[(f64, f64, f64); 3]>,
    ) -> Jitter {
        Jitter { position, rotation }
    }

    fn eval(terms: &[[(f64, f64, f64); 3]], t: f64) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        for axis in terms {
            for (i, (a, f, p)) in axis.iter().enumerate() {
                v[i] += a * (std::f64::consts::TAU * f * t + p).sin();
            }
        }
        v
    }

    pub fn offset(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        (Self::eval(&self.position, t), Self::eval(&self.rotation, t))
    }
}

/// A scripted hand trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub start: Isometry3<f64>,
    pub segments: Vec<Segment>,
    pub jitter: Option<Jitter>,
}

impl Trajectory {
    pub fn hold(pose: Isometry3<f64>) -> Trajectory {
        Trajectory {
            start: pose,
            segments: Vec::new(),
            jitter: None,
        }
    }

    /// Appends a move to `to` over `duration` s.
    pub fn then(mut self, to: Isometry3<f64>, duration: f64) -> Trajectory {
        self.segments.push(Segment {
            duration: duration.max(0.0),
            to,
        });
        self
    }

    /// Appends a straight translation by `delta` (world) at `speed` m/s.
    pub fn then_translate(self, delta: Vector3<f64>, speed: f64) -> Trajectory {
        let end = self.end();
        let to = Isometry3::from_parts(
            Translation3::from(end.translation.vector + delta),
            end.rotation,
        );
        let duration = delta.norm() / speed.max(1e-9);
        self.then(to, duration)
    }

    /// Appends a rotation of the hand by the rotation vector `rot` (world)
    /// about the world point `pivot`, over `duration` s. The arc is split
    /// into legs of at most 0.5°, so points of the hand stay within
    /// r·(1 − cos 0.25°) ≈ 1e-5·r of the true circle.
    pub fn then_rotate_about(
        mut self,
        pivot: Vector3<f64>,
        rot: Vector3<f64>,
        duration: f64,
    ) -> Trajectory {
        let legs = (rot.norm() / 0.5f64.to_radians()).ceil().max(1.0) as usize;
        let start = self.end();
        for k in 1..=legs {
            let q = UnitQuaternion::from_scaled_axis(rot * (k as f64 / legs as f64));
            let p = q * (start.translation.vector - pivot) + pivot;
            let to = Isometry3::from_parts(Translation3::from(p), q * start.rotation);
            self = self.then(to, duration / legs as f64);
        }
        self
    }

    pub fn with_jitter(mut self, jitter: Jitter) -> Trajectory {
        self.jitter = Some(jitter);
        self
    }

    pub fn end(&self) -> Isometry3<f64> {
        self.segments.last().map_or(self.start, |s| s.to)
    }

    pub fn duration(&self) -> f64 {
        self.segments.iter().map(|s| s.duration).sum()
    }

    /// The hand pose at time `t` s (held at the ends).
    pub fn pose_at(&self, t: f64) -> Isometry3<f64> {
        let base = self.nominal_at(t);
        match &self.jitter {
            None => base,
            Some(j) => {
                let (dp, dr) = j.offset(t);
                Isometry3::from_parts(
                    Translation3::from(base.translation.vector + dp),
                    UnitQuaternion::from_scaled_axis(dr) * base.rotation,
                )
            }
        }
    }

    fn nominal_at(&self, t: f64) -> Isometry3<f64> {
        let mut from = self.start;
        let mut t0 = 0.0;
        for s in &self.segments {
            if t < t0 + s.duration {
                let a = ((t - t0) / s.duration).clamp(0.0, 1.0);
                let p = from.translation.vector.lerp(&s.to.translation.vector, a);
                let q = from.rotation.slerp(&s.to.rotation, a);
                return Isometry3::from_parts(Translation3::from(p), q);
            }
            t0 += s.duration;
            from = s.to;
        }
        from
    }
}

/// Where a point fixed to the hand is in world at pose `hand`.
pub fn hand_point(hand: &Isometry3<f64>, p_hand: &Vector3<f64>) -> Vector3<f64> {
    (hand * Point3::from(*p_hand)).coords
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_drag_moves_at_constant_speed() {
        let t = Trajectory::hold(Isometry3::identity())
            .then_translate(Vector3::new(0.1, 0.0, 0.0), 0.05);
        assert!((t.duration() - 2.0).abs() < 1e-15);
        let p = t.pose_at(1.0).translation.vector;
        assert!((p - Vector3::new(0.05, 0.0, 0.0)).norm() < 1e-15);
        assert_eq!(t.pose_at(5.0), t.end());
        assert_eq!(t.pose_at(-1.0), t.start);
    }

    #[test]
    fn rotation_about_a_pivot_keeps_the_pivot_distance() {
        let start = Isometry3::translation(0.1, 0.0, 0.0);
        let pivot = Vector3::new(0.2, 0.0, 0.0);
        let t = Trajectory::hold(start).then_rotate_about(pivot, Vector3::new(0.0, 0.0, 0.2), 1.0);
        // 0.2 rad in 23 legs: chord sag ≤ 0.1·(1 − cos(0.2/46)) ≈ 9.5e-7 m.
        for k in 0..=100 {
            let p = t.pose_at(k as f64 / 100.0).translation.vector;
            assert!(((p - pivot).norm() - 0.1).abs() < 1e-6);
        }
        // The pivot, expressed in the hand, stays put in world.
        let ph = start.inverse_transform_point(&Point3::from(pivot)).coords;
        assert!((hand_point(&t.end(), &ph) - pivot).norm() < 1e-12);
    }
}
