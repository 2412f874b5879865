//! The quasi-static compliant finger with one contact.
//!
//! Each flexure is a 3-DOF rotational spring with the model's stiffness K
//! and a viscoelastic lag: the flexure torque in the joint's rest frame is
//! Kelvin–Voigt, `τ = K (θ + τ_v θ̇)`, discretised by implicit Euler over the
//! step `dt`, so `τ = K (θ + β (θ − θ_prev))` with `β = τ_v / dt`. Free of
//! contact this is a first-order lag toward the equilibrium with time
//! constant τ_v; with τ_v = 0 it is the pure quasi-static finger.
//!
//! At every step the joint torques balance the loads, for every joint j:
//!
//! ```text
//!     K_j (θ_j + β (θ_j − θ_prev,j)) = T m_j + R_jᵀ Σ_loads on links ≥ j (c − p_j) × F
//! ```
//!
//! — the same convention as the estimator (`τ = K θ` in the rest frame;
//! docs: conventions), so that a static estimate from the simulator's
//! deflections is exact up to sensor noise. Loads are the tendon (tension T
//! through the model's moment arms m_j), an optional external force at the
//! tip (the string of the calibration experiment) and at most one contact
//! with a rigid object. (Strictly, minimising ½θᵀKθ would give `K θ = J(θ)ᵀ τ`
//! with the exponential map's Jacobian J; the flexure is *defined* here by
//! the estimator's linear law instead, which agrees to second order.)
//!
//! Contact: the finger's link boxes may not penetrate the objects. A contact
//! starts where a link first penetrates; it *sticks* (the finger's material
//! point stays on the object's anchor point, three equations for the force's
//! three components) while the tangential force is inside the Coulomb cone
//! |F_t| ≤ μ F_n, and *slides* otherwise (the finger stays touching the
//! surface, one equation, with F = λ (n + μ t̂) and t̂ the direction of the
//! tangential force the stick trial needed). A contact whose normal force
//! would pull is released. A flat pad rolling on a curved object re-anchors
//! at the new deepest point. Only one contact is modelled at a time (the
//! paper's single-contact assumption); a second penetrating pair is reported
//! in [`StepReport::penetration`], not resolved.
//!
//! Units: m, rad, N, N·m, s. Deterministic and pure: no I/O, no clock.

use nalgebra::{DVector, Isometry3, Matrix3, Vector3};

#[cfg(test)]
mod tests;

use super::newton::{self, NewtonError};
use super::objects::Object;
use crate::estimation::kinematics::{FingerPose, forward};
use crate::estimation::model::Finger;

/// Residual tolerance of the equilibrium solves (N·m and m).
const SOLVE_TOL: f64 = 1e-12;
/// A solve that stalls below this residual is accepted (N·m and m): six
/// orders below the 1e-6 N·m the physics checks demand.
const ACCEPT_TOL: f64 = 1e-9;
/// Penetration below which a contact is not started, m.
const TOUCH_TOL: f64 = 1e-9;
/// Objects farther than this from a link (by the cheap bound) are not
/// queried exactly, m.
const BROAD_PHASE_MARGIN: f64 = 0.005;
/// A sliding contact moves to another point of the link when that point
/// penetrates deeper than this, m.
const REANCHOR_DEPTH: f64 = 2e-6;
/// Re-anchorings tried within one sliding step.
const MAX_REANCHOR: usize = 6;
/// A stick solve leaving the finger's point farther than this from its
/// anchor means sticking is impossible, m.
const STICK_GAP_TOL: f64 = 1e-9;

/// One contact in force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveContact {
    pub object: usize,
    pub link: usize,
    /// The contact point on the object, world, m.
    pub anchor: Vector3<f64>,
    /// The finger's contact point in the link's frame, m.
    pub material: Vector3<f64>,
    /// Force of the object on the finger, world, N.
    pub force: Vector3<f64>,
    pub sliding: bool,
}

/// What acts on the finger during one step.
#[derive(Debug, Clone, Copy)]
pub struct Loads<'a> {
    pub hand: Isometry3<f64>,
    /// Tendon tension, N (0 = slack).
    pub tension: f64,
    /// External force at the tip, world, N (zero unless perturbed by hand).
    pub tip_force: Vector3<f64>,
    pub objects: &'a [Object],
    /// Coulomb coefficient for each object.
    pub friction: &'a [f64],
    pub dt: f64,
    /// Viscoelastic time constant τ_v of the flexures, s.
    pub lag: f64,
}

/// The state of one simulated finger.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerState {
    /// True joint deflections, rad, one rotation vector per link.
    pub theta: Vec<Vector3<f64>>,
    pub contact: Option<ActiveContact>,
    /// The hand pose of the last step, for substepping.
    last_hand: Option<Isometry3<f64>>,
}

/// The outcome of a step, for ground truth and physics checks.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    pub contact: Option<ActiveContact>,
    /// Flexure torques `K(θ + β(θ − θ_prev))` in each joint's rest frame.
    pub flexure_torques: Vec<Vector3<f64>>,
    /// Deepest penetration of any link into any object after the step, m.
    pub penetration: f64,
    /// Substeps the step needed (1 unless a solve had to be retried).
    pub substeps: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("equilibrium solve failed: {0}")]
    Solve(#[from] NewtonError),
    #[error("bad loads: {0}")]
    BadInput(String),
}

/// Deflections after a step and the contact then in force.
type Outcome = (Vec<Vector3<f64>>, Option<ActiveContact>);

/// A stick solve: deflections, force, and the gap left between the finger's
/// point and its anchor.
type StickTrial = (Vec<Vector3<f64>>, Vector3<f64>, Vector3<f64>);

/// The deepest link–object pair of a configuration.
#[derive(Debug, Clone, Copy)]
struct Deepest {
    object: usize,
    link: usize,
    distance: f64,
    point_object: Vector3<f64>,
    point_box: Vector3<f64>,
}

/// A point force on a link (world point and force).
#[derive(Debug, Clone, Copy)]
struct PointLoad {
    link: usize,
    point: Vector3<f64>,
    force: Vector3<f64>,
}

impl FingerState {
    pub fn at_rest(finger: &Finger) -> FingerState {
        FingerState {
            theta: vec![Vector3::zeros(); finger.links.len()],
            contact: None,
            last_hand: None,
        }
    }

    /// Advances one step of `loads.dt`. When a solve fails (the contact
    /// jumps between features of a box, say), the step is retried as 4 and
    /// then 16 substeps with the hand moving linearly from its last pose.
    pub fn step(&mut self, finger: &Finger, loads: &Loads) -> Result<StepReport, SimError> {
        if !(loads.dt > 0.0 && loads.lag >= 0.0 && loads.tension.is_finite()) {
            return Err(SimError::BadInput(
                "dt must be > 0, lag ≥ 0, tension finite".into(),
            ));
        }
        let from = self.last_hand.unwrap_or(loads.hand);
        let saved = (self.theta.clone(), self.contact);
        let mut failure = None;
        for n in [1, 4, 16] {
            match self.substeps(finger, loads, &from, n) {
                Ok(mut rep) => {
                    self.last_hand = Some(loads.hand);
                    rep.substeps = n;
                    return Ok(rep);
                }
                Err(e) => {
                    (self.theta, self.contact) = saved.clone();
                    failure = Some(e);
                }
            }
        }
        Err(failure.unwrap_or_else(|| SimError::BadInput("no substeps".into())))
    }

    fn substeps(
        &mut self,
        finger: &Finger,
        loads: &Loads,
        from: &Isometry3<f64>,
        n: usize,
    ) -> Result<StepReport, SimError> {
        let mut report = None;
        for k in 1..=n {
            let a = k as f64 / n as f64;
            let hand = from.lerp_slerp(&loads.hand, a);
            let sub = Loads {
                hand,
                dt: loads.dt / n as f64,
                ..*loads
            };
            report = Some(self.single(finger, &sub)?);
        }
        report.ok_or_else(|| SimError::BadInput("no substeps".into()))
    }

    fn single(&mut self, finger: &Finger, loads: &Loads) -> Result<StepReport, SimError> {
        let prev = self.theta.clone();
        let solver = Solver {
            finger,
            loads,
            prev: &prev,
        };
        let (theta, contact) = match self.contact {
            Some(c) => solver.continue_contact(&self.theta, c)?,
            None => solver.free_or_new_contact(&self.theta)?,
        };
        self.theta = theta;
        self.contact = contact;
        let flexure_torques = solver.flexure_torques(&self.theta);
        let penetration = solver.penetration(&self.theta);
        Ok(StepReport {
            contact,
            flexure_torques,
            penetration,
            substeps: 1,
        })
    }
}

struct Solver<'a> {
    finger: &'a Finger,
    loads: &'a Loads<'a>,
    prev: &'a [Vector3<f64>],
}

impl Solver<'_> {
    fn beta(&self) -> f64 {
        self.loads.lag / self.loads.dt
    }

    fn pose(&self, theta: &[Vector3<f64>]) -> FingerPose {
        // Joint counts always match the finger here; NaNs propagate into
        // the residuals and stop the Newton solve instead of panicking.
        forward(self.finger, &self.loads.hand, theta)
            .unwrap_or_else(|_| FingerPose { links: Vec::new() })
    }

    fn flexure_torques(&self, theta: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        let b = self.beta();
        self.finger
            .links
            .iter()
            .zip(theta.iter().zip(self.prev))
            .map(|(l, (th, p))| l.joint.stiffness_matrix() * (th + (th - p) * b))
            .collect()
    }

    fn tip_load(&self, pose: &FingerPose) -> Option<PointLoad> {
        if self.loads.tip_force.norm() == 0.0 {
            return None;
        }
        let link = self.finger.links.iter().rposition(|l| l.tip.is_some())?;
        Some(PointLoad {
            link,
            point: pose.tip(self.finger)?,
            force: self.loads.tip_force,
        })
    }

    /// Joint balance residuals (N·m), 3 per joint.
    fn balance(&self, theta: &[Vector3<f64>], pose: &FingerPose, extra: &[PointLoad]) -> Vec<f64> {
        let flex = self.flexure_torques(theta);
        let tip = self.tip_load(pose);
        let mut out = Vec::with_capacity(3 * theta.len());
        for (j, tau) in flex.iter().enumerate() {
            let r_t = pose
                .rest_rotation(j)
                .to_rotation_matrix()
                .into_inner()
                .transpose();
            let mut load = Vector3::zeros();
            for l in extra.iter().chain(tip.iter()).filter(|l| l.link >= j) {
                load += (l.point - pose.pivot(j)).cross(&l.force);
            }
            let tendon = self.tendon_torque(j);
            let r = tau - tendon - r_t * load;
            out.extend_from_slice(r.as_slice());
        }
        out
    }

    fn tendon_torque(&self, j: usize) -> Vector3<f64> {
        match &self.finger.tendon {
            Some(t) => Vector3::from(t.moment_arms[j]) * self.loads.tension.max(0.0),
            None => Vector3::zeros(),
        }
    }

    /// The deflections with no contact, in closed form:
    /// `θ = (T K⁻¹ m + β θ_prev) / (1 + β)` plus the tip force, which
    /// depends on the pose and is solved by Newton when present.
    fn free(&self, start: &[Vector3<f64>]) -> Result<Vec<Vector3<f64>>, SimError> {
        let b = self.beta();
        let closed: Vec<Vector3<f64>> = (0..self.finger.links.len())
            .map(|j| {
                let k = self.finger.links[j].joint.stiffness_matrix();
                let kinv = k.try_inverse().unwrap_or_else(Matrix3::zeros);
                (kinv * self.tendon_torque(j) + self.prev[j] * b) / (1.0 + b)
            })
            .collect();
        if self.loads.tip_force.norm() == 0.0 {
            return Ok(closed);
        }
        let x0 = flatten(start, &[]);
        let x = newton::solve(x0, SOLVE_TOL, ACCEPT_TOL, 30, |x| {
            let th = unflatten(x, self.finger.links.len());
            let pose = self.pose(&th);
            DVector::from_vec(self.balance(&th, &pose, &[]))
        })?;
        Ok(unflatten(&x, self.finger.links.len()))
    }

    /// The deepest (most negative signed distance) link–object pair among
    /// those within the broad-phase margin; `None` when all are clear.
    fn deepest(&self, pose: &FingerPose) -> Option<Deepest> {
        let mut best: Option<Deepest> = None;
        for (object, obj) in self.loads.objects.iter().enumerate() {
            for (link, l) in self.finger.links.iter().enumerate() {
                let iso = &pose.links[link].world_t_link;
                // Broad phase: for a convex object, the box is at least
                // SDF(centre) − (half-diagonal) away.
                let b = &l.geometry;
                let centre = (Vector3::from(b.min) + Vector3::from(b.max)) / 2.0;
                let half = (Vector3::from(b.max) - Vector3::from(b.min)).norm() / 2.0;
                let bound =
                    obj.signed_distance(&(iso * nalgebra::Point3::from(centre)).coords) - half;
                if bound > BROAD_PHASE_MARGIN {
                    continue;
                }
                let c = obj.contact_with_box(b, iso);
                if best.is_none_or(|b| c.distance < b.distance) {
                    best = Some(Deepest {
                        object,
                        link,
                        distance: c.distance,
                        point_object: c.point_object,
                        point_box: c.point_box,
                    });
                }
            }
        }
        best
    }

    fn penetration(&self, theta: &[Vector3<f64>]) -> f64 {
        let pose = self.pose(theta);
        self.deepest(&pose).map_or(0.0, |d| (-d.distance).max(0.0))
    }

    /// The free finger and, when it penetrates something, the contact that
    /// starts at its deepest point.
    fn free_and_touch(
        &self,
        start: &[Vector3<f64>],
    ) -> Result<(Vec<Vector3<f64>>, Option<ActiveContact>), SimError> {
        let theta = self.free(start)?;
        let pose = self.pose(&theta);
        let touch = self
            .deepest(&pose)
            .filter(|d| d.distance < -TOUCH_TOL)
            .map(|d| ActiveContact {
                object: d.object,
                link: d.link,
                anchor: d.point_object,
                material: pose.to_link(d.link, &d.point_box),
                force: Vector3::zeros(),
                sliding: false,
            });
        Ok((theta, touch))
    }

    fn free_or_new_contact(&self, start: &[Vector3<f64>]) -> Result<Outcome, SimError> {
        match self.free_and_touch(start)? {
            (theta, Some(c)) => self.continue_contact(&theta, c),
            (theta, None) => Ok((theta, None)),
        }
    }

    /// Stick trial, then slide or release as Coulomb's law says. The cone
    /// is taken about the contact normal of the box–object query (for an
    /// object edge or corner on a finger face, the face's normal).
    fn continue_contact(
        &self,
        start: &[Vector3<f64>],
        mut c: ActiveContact,
    ) -> Result<Outcome, SimError> {
        let obj = &self.loads.objects[c.object];
        let geometry = self.finger.links[c.link].geometry;
        let mu = self.loads.friction.get(c.object).copied().unwrap_or(0.5);
        for _ in 0..4 {
            let (theta, force, gap) = match self.stick(start, &c) {
                Ok(s) => s,
                Err(_) => return self.slide(start, c, obj.normal_at(&c.anchor), None),
            };
            let pose = self.pose(&theta);
            let q = obj.contact_with_box(&geometry, &pose.links[c.link].world_t_link);
            let n = q.normal;
            if gap.norm() > STICK_GAP_TOL {
                // The finger's point must slip by `gap`; friction opposes it.
                let slip = gap - n * gap.dot(&n);
                let dir = (slip.norm() > 0.0).then(|| -slip / slip.norm());
                return self.slide(start, c, n, dir);
            }
            let force = self.least_tangential(&theta, &c, force, &n);
            let fnorm = force.dot(&n);
            let ft = force - n * fnorm;
            if fnorm <= 0.0 || ft.norm() > mu * fnorm {
                // Not sticking: slide against the tangential pull (which
                // releases the contact if even sliding would pull).
                let dir = (ft.norm() > 0.0).then(|| ft / ft.norm());
                return self.slide(start, c, n, dir);
            }
            // Rolling: re-anchor where the link now penetrates deepest.
            if q.distance < -TOUCH_TOL && (q.point_object - c.anchor).norm() > 1e-6 {
                c.anchor = q.point_object;
                c.material = pose.to_link(c.link, &q.point_box);
                continue;
            }
            c.force = force;
            c.sliding = false;
            return Ok((theta, Some(c)));
        }
        self.slide(start, c, obj.normal_at(&c.anchor), None)
    }

    /// The material point held on the anchor: unknowns θ and F, solved in
    /// the least-squares sense. Returns the deflections, the force and the
    /// remaining gap `point − anchor` (world, m): zero when sticking is
    /// geometrically possible. It is not when, say, a contact on the
    /// proximal link is dragged toward or away from the pivot — a rotational
    /// flexure cannot keep that point fixed and the contact must slip.
    ///
    /// A contact on a link with a single proximal joint cannot determine the
    /// force component along the lever (the joint takes it); the solve leaves
    /// it at its starting value and [`Solver::least_tangential`] then picks
    /// the value that needs the least friction.
    fn stick(&self, start: &[Vector3<f64>], c: &ActiveContact) -> Result<StickTrial, SimError> {
        let n = self.finger.links.len();
        let x0 = flatten(start, c.force.as_slice());
        let eval = |x: &DVector<f64>| {
            let th = unflatten(x, n);
            let f = Vector3::new(x[3 * n], x[3 * n + 1], x[3 * n + 2]);
            let pose = self.pose(&th);
            let point = pose.to_world(c.link, &c.material);
            let load = PointLoad {
                link: c.link,
                point,
                force: f,
            };
            let mut r = self.balance(&th, &pose, &[load]);
            r.extend_from_slice((point - c.anchor).as_slice());
            DVector::from_vec(r)
        };
        // A square system first (quadratic convergence); the damped least
        // squares when it is singular or inconsistent (a single proximal
        // joint: the lever force is undetermined, the point may be unable
        // to stay put).
        let (x, r) = match newton::solve(x0.clone(), SOLVE_TOL, ACCEPT_TOL, 20, eval) {
            Ok(x) => {
                let r = eval(&x);
                (x, r)
            }
            Err(_) => newton::least_squares(x0, 40, eval)?,
        };
        let f = Vector3::new(x[3 * n], x[3 * n + 1], x[3 * n + 2]);
        let gap = Vector3::new(r[3 * n], r[3 * n + 1], r[3 * n + 2]);
        Ok((unflatten(&x, n), f, gap))
    }

    /// For a contact whose lever leaves one force direction `u` undetermined
    /// (one proximal joint), the force `F + s u` with the smallest tangential
    /// part about `n`; other forces are returned as they are.
    fn least_tangential(
        &self,
        theta: &[Vector3<f64>],
        c: &ActiveContact,
        f: Vector3<f64>,
        n: &Vector3<f64>,
    ) -> Vector3<f64> {
        if c.link != 0 {
            return f;
        }
        let pose = self.pose(theta);
        let u = (pose.to_world(0, &c.material) - pose.pivot(0)).normalize();
        let ut = u - n * u.dot(n);
        if ut.norm_squared() < 1e-12 {
            return f;
        }
        let ft = f - n * f.dot(n);
        f - u * (ft.dot(&ut) / ut.norm_squared())
    }

    /// The contact separates: the free finger, unless that penetrates some
    /// object, in which case a frictionless touch there is tried once.
    fn release(&self, start: &[Vector3<f64>]) -> Result<Outcome, SimError> {
        match self.free_and_touch(start)? {
            (theta, Some(c)) => {
                let c = ActiveContact { sliding: true, ..c };
                let normal = self.loads.objects[c.object].normal_at(&c.anchor);
                match self.slide_once(start, c, normal, None)? {
                    Some(done) => Ok(done),
                    None => Ok((theta, None)),
                }
            }
            (theta, None) => Ok((theta, None)),
        }
    }

    /// Sliding: the link touches the object (one equation) and the force is
    /// λ (n + μ t̂) with t̂ the friction direction (none: frictionless).
    fn slide(
        &self,
        start: &[Vector3<f64>],
        c: ActiveContact,
        normal: Vector3<f64>,
        friction_dir: Option<Vector3<f64>>,
    ) -> Result<Outcome, SimError> {
        match self.slide_once(start, c, normal, friction_dir) {
            Ok(Some(done)) => Ok(done),
            Ok(None) => self.release(start),
            Err(e) => Err(e),
        }
    }

    /// One sliding solve; `None` when the normal force would pull.
    ///
    /// The equations are kept smooth by holding one point fixed during the
    /// solve: for an object edge or corner on a finger face, the object's
    /// point, with the finger's face sliding over it (distance: the link
    /// box's SDF there); otherwise the finger's point, sliding over the
    /// object's surface (distance: the object's SDF). The solve is repeated
    /// from the deepest point when another part of the link ends up deeper
    /// (an edge taking over from its neighbour, a face rolling).
    fn slide_once(
        &self,
        start: &[Vector3<f64>],
        mut c: ActiveContact,
        normal: Vector3<f64>,
        friction_dir: Option<Vector3<f64>>,
    ) -> Result<Option<Outcome>, SimError> {
        let n_links = self.finger.links.len();
        let obj = &self.loads.objects[c.object];
        let geometry = self.finger.links[c.link].geometry;
        let mu = self.loads.friction.get(c.object).copied().unwrap_or(0.5);
        let dir = normal + friction_dir.map_or(Vector3::zeros(), |t| t * mu);
        let mut lambda = c.force.dot(&normal).max(0.0);
        let mut x0 = flatten(start, &[lambda]);
        let mut held = self.held_point(start, &c);
        for tries in 0..MAX_REANCHOR {
            let x = newton::solve(x0.clone(), SOLVE_TOL, ACCEPT_TOL, 40, |x| {
                let th = unflatten(x, n_links);
                let pose = self.pose(&th);
                let (point, gap) = held.locate(&pose, c.link, &geometry, obj);
                let load = PointLoad {
                    link: c.link,
                    point,
                    force: dir * x[3 * n_links],
                };
                let mut r = self.balance(&th, &pose, &[load]);
                r.push(gap);
                DVector::from_vec(r)
            })?;
            lambda = x[3 * n_links];
            if lambda <= 0.0 {
                return Ok(None);
            }
            let theta = unflatten(&x, n_links);
            let pose = self.pose(&theta);
            let (point, _) = held.locate(&pose, c.link, &geometry, obj);
            let material = pose.to_link(c.link, &point);
            let q = obj.contact_with_box(&geometry, &pose.links[c.link].world_t_link);
            let switch = q.distance < -REANCHOR_DEPTH
                && (pose.to_link(c.link, &q.point_box) - material).norm() > 1e-7;
            if switch && tries + 1 < MAX_REANCHOR {
                c.material = pose.to_link(c.link, &q.point_box);
                c.anchor = q.point_object;
                held = self.held_point(&theta, &c);
                x0 = x;
                continue;
            }
            // Out of tries (a face lying flat, its corners taking turns):
            // keep the last solution; its penetration is reported.
            let contact = ActiveContact {
                anchor: point,
                material,
                force: dir * lambda,
                sliding: true,
                ..c
            };
            return Ok(Some((theta, Some(contact))));
        }
        Err(SimError::Solve(NewtonError::NoConvergence {
            iterations: MAX_REANCHOR,
            residual: lambda,
        }))
    }

    /// Which point a sliding solve holds fixed (see [`Solver::slide_once`]).
    fn held_point(&self, theta: &[Vector3<f64>], c: &ActiveContact) -> Held {
        let pose = self.pose(theta);
        let obj = &self.loads.objects[c.object];
        let iso = &pose.links[c.link].world_t_link;
        let q = obj.contact_with_box(&self.finger.links[c.link].geometry, iso);
        let on_finger_face =
            (0..3).any(|i| (iso.rotation * Vector3::ith(i, 1.0)).dot(&q.normal).abs() > 1.0 - 1e-9);
        let object_face = obj.normal_at(&q.point_object).dot(&q.normal) > 1.0 - 1e-6;
        if on_finger_face && !object_face {
            Held::Object(q.point_object)
        } else {
            Held::Finger(c.material)
        }
    }
}

/// The point a sliding solve keeps fixed.
#[derive(Debug, Clone, Copy)]
enum Held {
    /// An object feature (world point) with the finger's face sliding on it.
    Object(Vector3<f64>),
    /// A finger feature (link-frame point) sliding on the object's surface.
    Finger(Vector3<f64>),
}

impl Held {
    /// The contact point (world) and the signed gap to drive to zero.
    fn locate(
        &self,
        pose: &FingerPose,
        link: usize,
        geometry: &crate::estimation::model::LinkBox,
        obj: &Object,
    ) -> (Vector3<f64>, f64) {
        match *self {
            Held::Object(p) => (p, box_sdf(geometry, &pose.to_link(link, &p))),
            Held::Finger(m) => {
                let p = pose.to_world(link, &m);
                (p, obj.signed_distance(&p))
            }
        }
    }
}

/// Signed distance of a link-frame point from a link box (negative inside).
fn box_sdf(b: &crate::estimation::model::LinkBox, p: &Vector3<f64>) -> f64 {
    let d = Vector3::from_fn(|i, _| (b.min[i] - p[i]).max(p[i] - b.max[i]));
    let outside = d.map(|v| v.max(0.0)).norm();
    outside + d.max().min(0.0)
}

fn flatten(theta: &[Vector3<f64>], extra: &[f64]) -> DVector<f64> {
    let mut v: Vec<f64> = theta.iter().flat_map(|t| t.iter().copied()).collect();
    v.extend_from_slice(extra);
    DVector::from_vec(v)
}

fn unflatten(x: &DVector<f64>, n: usize) -> Vec<Vector3<f64>> {
    (0..n)
        .map(|j| Vector3::new(x[3 * j], x[3 * j + 1], x[3 * j + 2]))
        .collect()
}
