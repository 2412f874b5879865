//! The hand pose at a sample's time, from poses stamped with their own
//! times.
//!
//! A real arm reports where the hand was at some instant, and the report
//! reaches the daemon later; samples of the joint sensors arrive at their
//! own rate. [`PoseHistory`] keeps the poses of the last second, in time
//! order, and gives the pose at any time: interpolated between the two
//! poses around it (position linearly, orientation by slerp), extrapolated
//! with the last two poses' velocity for at most [`MAX_EXTRAPOLATION_S`]
//! past the newest and then held, held at the oldest before it.
//!
//! A query at exactly a pose's time gives that pose, bit for bit.
//!
//! Units: s, m. Pure: no clock, no I/O.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

/// How far past the newest pose the pose is extrapolated, s; beyond, it
/// holds.
pub const MAX_EXTRAPOLATION_S: f64 = 0.05;

/// Poses older than the newest by more than this are dropped, s.
pub const HISTORY_S: f64 = 1.0;

/// At most this many poses are kept (an arm reporting at 1 kHz fills a
/// second of them).
pub const MAX_POSES: usize = 1024;

/// The pose at one time, and how it was found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseAt {
    pub pose: Isometry3<f64>,
    /// 0 when the time lies between two known poses (or on one); else the
    /// time from the nearest known pose to the query, s.
    pub age_s: f64,
    /// The pose was extrapolated past the newest known one.
    pub extrapolated: bool,
}

impl PoseAt {
    /// A pose known at exactly the time asked for.
    pub fn exact(pose: Isometry3<f64>) -> PoseAt {
        PoseAt {
            pose,
            age_s: 0.0,
            extrapolated: false,
        }
    }
}

/// Timed poses of the last [`HISTORY_S`], in time order.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct PoseHistory {
    poses: VecDeque<(f64, Isometry3<f64>)>,
}

impl PoseHistory {
    pub fn new() -> PoseHistory {
        PoseHistory::default()
    }

    /// How many poses are kept.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The newest pose and its time.
    pub fn newest(&self) -> Option<(f64, Isometry3<f64>)> {
        self.poses.back().copied()
    }

    /// Forgets every pose.
    pub fn clear(&mut self) {
        self.poses.clear();
    }

    /// Adds the pose at time `t` (s; finite, else ignored). A pose of a
    /// time already held replaces it; one older than the newest goes in
    /// its place in time order.
    pub fn insert(&mut self, t: f64, pose: Isometry3<f64>) {
        if !t.is_finite() {
            return;
        }
        let i = self.poses.partition_point(|(ti, _)| *ti < t);
        match self.poses.get_mut(i) {
            Some(slot) if slot.0 == t => slot.1 = pose,
            _ => self.poses.insert(i, (t, pose)),
        }
        let newest = self.poses.back().map_or(t, |p| p.0);
        while self.poses.len() > MAX_POSES
            || (self.poses.len() > 2
                && self.poses.front().is_some_and(|p| p.0 < newest - HISTORY_S))
        {
            self.poses.pop_front();
        }
    }

    /// The pose at time `t`, s; `None` before any pose is known.
    pub fn at(&self, t: f64) -> Option<PoseAt> {
        let (&(t0, p0), &(tn, pn)) = (self.poses.front()?, self.poses.back()?);
        if t <= t0 {
            return Some(PoseAt {
                pose: p0,
                age_s: t0 - t,
                extrapolated: false,
            });
        }
        if t >= tn {
            let n = self.poses.len();
            if t == tn || n < 2 {
                return Some(PoseAt {
                    pose: pn,
                    age_s: t - tn,
                    extrapolated: false,
                });
            }
            let (ta, pa) = self.poses[n - 2];
            let s = (t - tn).min(MAX_EXTRAPOLATION_S) / (tn - ta);
            return Some(PoseAt {
                pose: along(&pa, &pn, 1.0 + s),
                age_s: t - tn,
                extrapolated: true,
            });
        }
        // t0 < t < tn: the poses around t.
        let i = self.poses.partition_point(|(ti, _)| *ti <= t);
        let (ta, pa) = self.poses[i - 1];
        if ta == t {
            return Some(PoseAt::exact(pa));
        }
        let (tb, pb) = self.poses[i];
        Some(PoseAt::exact(along(&pa, &pb, (t - ta) / (tb - ta))))
    }
}

/// The pose a fraction `s` of the way from `a` to `b` (`s` > 1
/// extrapolates): position linearly, orientation along the great circle
/// (`(q_b q_a⁻¹)^s q_a`).
fn along(a: &Isometry3<f64>, b: &Isometry3<f64>, s: f64) -> Isometry3<f64> {
    let pa = a.translation.vector;
    let pb = b.translation.vector;
    let position = pa + (pb - pa) * s;
    let delta = b.rotation * a.rotation.inverse();
    let rotation = match delta.axis_angle() {
        Some((axis, angle)) => UnitQuaternion::from_axis_angle(&axis, angle * s) * a.rotation,
        None => a.rotation,
    };
    Isometry3::from_parts(Translation3::from(position), rotation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn pose(x: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::new(Vector3::new(x, 0.0, 0.0), Vector3::z() * yaw)
    }

    /// The yaw (about z) of a pose whose rotation is about z.
    fn yaw(p: &Isometry3<f64>) -> f64 {
        p.rotation.scaled_axis().z
    }

    #[test]
    fn nothing_is_known_before_a_pose() {
        assert_eq!(PoseHistory::new().at(0.0), None);
    }

    #[test]
    fn a_pose_time_gives_that_pose_exactly() {
        let mut h = PoseHistory::new();
        let poses = [
            (10.0, pose(0.1, 0.2)),
            (10.01, pose(0.13, 0.25)),
            (10.02, pose(0.2, -0.1)),
        ];
        for (t, p) in poses {
            h.insert(t, p);
        }
        for (t, p) in poses {
            let at = h.at(t).unwrap();
            assert_eq!(at.pose, p);
            assert_eq!((at.age_s, at.extrapolated), (0.0, false));
        }
    }

    #[test]
    fn between_two_poses_position_is_linear_and_orientation_slerped() {
        let mut h = PoseHistory::new();
        h.insert(1.0, pose(0.0, 0.0));
        h.insert(2.0, pose(1.0, 1.0));
        // A quarter of the way: x = 0.25, yaw = 0.25 rad (rotation about a
        // fixed axis: the angle is linear in the slerp parameter).
        let at = h.at(1.25).unwrap();
        assert!((at.pose.translation.x - 0.25).abs() < 1e-15);
        assert!((yaw(&at.pose) - 0.25).abs() < 1e-12);
        assert_eq!((at.age_s, at.extrapolated), (0.0, false));
    }

    #[test]
    fn slerp_between_rotations_about_different_axes_halves_the_relative_rotation() {
        let a = Isometry3::new(Vector3::zeros(), Vector3::new(0.3, 0.0, 0.0));
        let b = Isometry3::new(Vector3::zeros(), Vector3::new(0.0, 0.4, 0.2));
        let mut h = PoseHistory::new();
        h.insert(0.0, a);
        h.insert(1.0, b);
        let mid = h.at(0.5).unwrap().pose.rotation;
        // Independent: the half rotation applied twice is the whole.
        let half = mid * a.rotation.inverse();
        let whole = b.rotation * a.rotation.inverse();
        assert!((half * half).angle_to(&whole) < 1e-12);
        assert!((mid.angle_to(&a.rotation) - mid.angle_to(&b.rotation)).abs() < 1e-12);
    }

    #[test]
    fn past_the_newest_it_extrapolates_50_ms_then_holds() {
        let mut h = PoseHistory::new();
        h.insert(0.0, pose(0.0, 0.0));
        h.insert(0.1, pose(0.1, 0.1)); // 1 m/s, 1 rad/s
        let at = h.at(0.12).unwrap();
        assert!((at.pose.translation.x - 0.12).abs() < 1e-12);
        assert!((yaw(&at.pose) - 0.12).abs() < 1e-12);
        assert!(at.extrapolated);
        assert!((at.age_s - 0.02).abs() < 1e-12);
        // 0.3 s past: held where 50 ms took it.
        let at = h.at(0.4).unwrap();
        assert!((at.pose.translation.x - 0.15).abs() < 1e-12);
        assert!((yaw(&at.pose) - 0.15).abs() < 1e-12);
        assert!(at.extrapolated);
        assert!((at.age_s - 0.3).abs() < 1e-12);
    }

    #[test]
    fn one_pose_is_held_at_every_time() {
        let mut h = PoseHistory::new();
        h.insert(5.0, pose(0.3, 0.1));
        for (t, age) in [(4.0, 1.0), (5.0, 0.0), (7.5, 2.5)] {
            let at = h.at(t).unwrap();
            assert_eq!(at.pose, pose(0.3, 0.1));
            assert_eq!((at.age_s, at.extrapolated), (age, false));
        }
    }

    #[test]
    fn late_poses_go_in_time_order_and_a_repeated_time_replaces() {
        let mut h = PoseHistory::new();
        h.insert(0.5, pose(0.5, 0.0));
        h.insert(0.0, pose(0.0, 0.0));
        h.insert(0.25, pose(5.0, 0.0));
        h.insert(0.25, pose(0.25, 0.0));
        assert_eq!(h.len(), 3);
        assert!((h.at(0.125).unwrap().pose.translation.x - 0.125).abs() < 1e-15);
        assert!((h.at(0.375).unwrap().pose.translation.x - 0.375).abs() < 1e-15);
        assert_eq!(h.newest().unwrap().0, 0.5);
        h.insert(f64::NAN, pose(9.0, 0.0));
        assert_eq!(h.len(), 3);
    }

    #[test]
    fn the_history_keeps_one_second_and_a_bounded_count() {
        let mut h = PoseHistory::new();
        for k in 0..3000 {
            h.insert(f64::from(k) * 1e-3, pose(0.0, 0.0));
        }
        assert!(h.len() <= MAX_POSES);
        let oldest = h.poses.front().unwrap().0;
        assert!(oldest >= 2.999 - HISTORY_S - 1e-9, "{oldest}");
        // Two far-apart poses are both kept (a velocity needs two).
        let mut h = PoseHistory::new();
        h.insert(0.0, pose(0.0, 0.0));
        h.insert(100.0, pose(1.0, 0.0));
        assert_eq!(h.len(), 2);
    }
}
