//! The whole simulated hand: fingers, sensors, tracker, arm, tendon and
//! faults, advanced one sensor sample at a time on a virtual clock.
//!
//! Each [`SimHand::step`] advances `1 / rate_hz` seconds (1 ms at 1 kHz):
//! the arm moves the hand along its trajectory, every finger's quasi-static
//! equilibrium is solved ([`super::finger`]), the hall sensors read the true
//! deflections through the dipole model with noise ([`super::hall`]) and are
//! digitised, and the tracker reports when due. The result carries the
//! sensor counts the firmware puts on the bus and, separately, the ground
//! truth under `sim_truth` — which nothing on the estimating side may read.
//!
//! The clock is virtual: stepping as fast as possible is faster than real
//! time; a real-time driver paces calls to `step`. Same seed, same scene,
//! same commands ⇒ the same counts, bit for bit.

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

use super::excitation::Excitation;
use super::finger::{FingerState, Loads, SimError};
use super::hall::{HallElectrical, JointSensors};
use super::rng::SimRng;
use super::scene::Scene;
use super::string::Rehearsal;
use super::tracker::{Tracker, TrackerConfig, TrackerReport};
use crate::estimation::geometry::{Pose, Vec3, to_array};
use crate::estimation::model::{Face, Finger, HandModel};
use crate::motion::Trajectory;

/// Tunables of the simulated hand, with the defaults the book states (docs:
/// the simulator, noise and where it comes from).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    pub seed: u64,
    /// Sensor sample rate per finger, Hz.
    pub rate_hz: f64,
    /// Viscoelastic time constant of the flexures, s.
    pub lag: f64,
    pub hall: HallElectrical,
    pub tracker: TrackerConfig,
    /// The (finger, joint) whose link carries the tracker.
    pub tracked: (usize, usize),
    pub faults: Faults,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            seed: 1,
            rate_hz: 1000.0,
            lag: 0.02,
            hall: HallElectrical::default(),
            tracker: TrackerConfig::default(),
            tracked: (0, 0),
            faults: Faults::default(),
        }
    }
}

/// A time window, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Window {
    pub from: f64,
    pub to: f64,
}

impl Window {
    pub fn contains(&self, t: f64) -> bool {
        t >= self.from && t < self.to
    }
}

/// Injected faults. Sample-level faults are applied here; bus-level ones
/// (bus-off, corrupted frames) are flagged on each step for the firmware
/// that puts the samples on the bus.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Faults {
    /// Probability that a finger's sample of a step is lost.
    pub drop_probability: f64,
    /// (finger, window): the finger's sensor node sends nothing.
    pub silent: Vec<(usize, Window)>,
    /// (finger, sensor index, window): the sensor repeats its last count.
    pub stuck: Vec<(usize, usize, Window)>,
    /// Windows in which the bus is off.
    pub bus_off: Vec<Window>,
    /// Probability that a frame of a step is corrupted on the wire.
    pub corrupt_probability: f64,
}

/// Ground truth of one finger at one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FingerTruth {
    /// True joint deflections, rad.
    pub joints: Vec<Vec3>,
    /// World pose of every link frame.
    pub link_poses: Vec<Pose>,
    /// Flexure torques (elastic + viscous), rest frames, N·m.
    pub flexure_torques: Vec<Vec3>,
    pub contact: Option<ContactTruth>,
    /// Deepest penetration into any object, m.
    pub penetration: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContactTruth {
    pub object: usize,
    pub link: String,
    /// `"<link>:<face>"` of the face nearest the contact point.
    pub face: String,
    /// Contact point, world, m.
    pub point: Vec3,
    /// Contact point in the link frame, m.
    pub point_link: Vec3,
    /// Force of the object on the finger, world, N.
    pub force: Vec3,
    pub sliding: bool,
}

/// Everything the simulator knows about one step, for tests and `sim_truth`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimTruth {
    pub hand_pose: Pose,
    pub tension: f64,
    pub fingers: Vec<FingerTruth>,
}

/// One step's output.
#[derive(Debug, Clone, PartialEq)]
pub struct SimStep {
    /// Sensor-clock time, s.
    pub t: f64,
    pub index: u64,
    /// Per finger: the ADC counts of its sensors in the order of the
    /// model's sensor groups, or `None` when the sample was lost (dropped,
    /// silent node).
    pub counts: Vec<Option<Vec<u16>>>,
    pub tracker: Option<TrackerReport>,
    /// Bus-level faults to apply to this step's frames.
    pub bus_off: bool,
    pub corrupt: bool,
    pub sim_truth: SimTruth,
}

#[derive(Debug)]
pub struct SimHand {
    model: HandModel,
    scene: Scene,
    config: SimConfig,
    fingers: Vec<FingerState>,
    rigs: Vec<Vec<JointSensors>>,
    /// Per finger, the (joint, sensor of that joint) of each sensor in the
    /// order the bus carries them.
    sensor_order: Vec<Vec<(usize, usize)>>,
    noise: SimRng,
    faults_rng: SimRng,
    tracker: Tracker,
    trajectory: Trajectory,
    time_origin: f64,
    tension: f64,
    excitation: Vec<Option<Excitation>>,
    /// Coulomb μ of each scene object.
    friction: Vec<f64>,
    last_counts: Vec<Vec<u16>>,
    index: u64,
    lenient: bool,
    solver_failures: u64,
}

impl SimHand {
    pub fn new(model: HandModel, scene: Scene, config: SimConfig) -> SimHand {
        let seed = config.seed;
        let fingers: Vec<FingerState> = model.fingers.iter().map(FingerState::at_rest).collect();
        // Each joint carries the sensors the model gives it; the bus
        // carries them in the model's order (its sensor groups in turn).
        let rigs = model
            .fingers
            .iter()
            .map(|f| {
                (0..f.links.len())
                    .map(|j| JointSensors::layout(f.sensor_count(j)))
                    .collect()
            })
            .collect();
        let sensor_order = model
            .fingers
            .iter()
            .map(|f| {
                let mut taken = vec![0usize; f.links.len()];
                let mut order = Vec::new();
                for g in &f.sensors {
                    for _ in 0..g.count {
                        if let Some(k) = taken.get_mut(g.joint) {
                            order.push((g.joint, *k));
                            *k += 1;
                        }
                    }
                }
                order
            })
            .collect();
        let mount = scene.mount.to_isometry();
        let n = model.fingers.len();
        let friction = (0..scene.objects.len())
            .map(|i| scene.friction_of(i).unwrap_or(scene.friction))
            .collect();
        SimHand {
            friction,
            fingers,
            rigs,
            sensor_order,
            noise: SimRng::fork(seed, "hall-noise"),
            faults_rng: SimRng::fork(seed, "faults"),
            tracker: Tracker::new(config.tracker, seed),
            trajectory: Trajectory::hold(mount),
            time_origin: 0.0,
            tension: 0.0,
            excitation: vec![None; n],
            last_counts: vec![Vec::new(); n],
            index: 0,
            lenient: false,
            solver_failures: 0,
            model,
            scene,
            config,
        }
    }

    pub fn model(&self) -> &HandModel {
        &self.model
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Sensor samples per second per finger.
    pub fn rate_hz(&self) -> f64 {
        self.config.rate_hz
    }

    /// Sensor-clock time of the next step, s.
    pub fn time(&self) -> f64 {
        self.index as f64 / self.config.rate_hz
    }

    /// The hand pose now.
    pub fn hand_pose(&self) -> Isometry3<f64> {
        self.trajectory.pose_at(self.time() - self.time_origin)
    }

    /// Follow `trajectory` from now on (its time 0 is now).
    pub fn set_trajectory(&mut self, trajectory: Trajectory) {
        self.time_origin = self.time();
        self.trajectory = trajectory;
    }

    /// Tendon tension, N (clamped to ≥ 0; a tendon cannot push).
    pub fn set_tension(&mut self, tension: f64) {
        self.tension = if tension.is_finite() {
            tension.max(0.0)
        } else {
            0.0
        };
    }

    /// A finger as it is now (pose, tendon, flexure lag), for rehearsing a
    /// calibration string on a copy of it ([`crate::sim::string`]).
    pub fn rehearsal(&self, finger: usize) -> Option<Rehearsal<'_>> {
        Some(Rehearsal {
            finger: self.model.fingers.get(finger)?,
            hand: self.hand_pose(),
            tension: self.tension,
            lag: self.config.lag,
        })
    }

    /// An external force on one fingertip, as a function of (absolute) time.
    pub fn set_excitation(&mut self, finger: usize, e: Option<Excitation>) {
        if let Some(slot) = self.excitation.get_mut(finger) {
            *slot = e;
        }
    }

    /// Lenient mode (the daemon's simulated hand): a contact the solver
    /// cannot settle releases the finger to rest instead of failing the
    /// step (and, where even the rest pose cannot be settled, steps it once
    /// free of the objects), so the hand never stops; each is counted in
    /// [`SimHand::solver_failures`].
    /// Every finger back at rest, out of any contact (the next step seats
    /// it on whatever it touches).
    pub fn reseat(&mut self) {
        for (state, finger) in self.fingers.iter_mut().zip(&self.model.fingers) {
            *state = FingerState::at_rest(finger);
        }
    }

    pub fn set_lenient(&mut self, lenient: bool) {
        self.lenient = lenient;
    }

    /// Steps whose solve failed and were released (lenient mode).
    pub fn solver_failures(&self) -> u64 {
        self.solver_failures
    }

    /// Moves the tracker to the link of `joint` of `finger`.
    pub fn set_tracked(&mut self, finger: usize, joint: usize) {
        self.config.tracked = (finger, joint);
    }

    pub fn faults_mut(&mut self) -> &mut Faults {
        &mut self.config.faults
    }

    /// Whether the hand is off the bus at time `t` (an injected bus-off).
    pub fn bus_off_at(&self, t: f64) -> bool {
        self.config.faults.bus_off.iter().any(|w| w.contains(t))
    }

    /// The true state of a finger (for tests).
    pub fn finger_state(&self, finger: usize) -> Option<&FingerState> {
        self.fingers.get(finger)
    }

    /// Advances one sample period.
    pub fn step(&mut self) -> Result<SimStep, SimError> {
        let t = self.time();
        let dt = 1.0 / self.config.rate_hz;
        let hand = self.hand_pose();
        let objects = &self.scene.objects;
        let friction = &self.friction;
        let mut truths = Vec::with_capacity(self.fingers.len());
        for (fi, finger) in self.model.fingers.iter().enumerate() {
            let tip_force = self.excitation[fi]
                .as_ref()
                .map_or(Vector3::zeros(), |e| e.force_at(t));
            let loads = Loads {
                hand,
                tension: self.tension,
                tip_force,
                objects,
                friction,
                dt,
                lag: self.config.lag,
            };
            let report = match self.fingers[fi].step(finger, &loads) {
                Ok(r) => r,
                // A contact the solver cannot settle (the arm drove the
                // finger deep into an object): in lenient mode the finger
                // springs back to rest, and the failure is counted, instead
                // of the whole hand stopping.
                Err(e) if self.lenient => {
                    self.solver_failures += 1;
                    self.fingers[fi] = FingerState::at_rest(finger);
                    match self.fingers[fi].step(finger, &loads) {
                        Ok(r) => r,
                        // Not even from rest (the finger's rest pose is
                        // inside the object): one step without the
                        // objects, so that the hand goes on; the next step
                        // seats the finger again.
                        Err(_) => {
                            let free = Loads {
                                objects: &[],
                                ..loads
                            };
                            self.fingers[fi] = FingerState::at_rest(finger);
                            self.fingers[fi].step(finger, &free).map_err(|_| e)?
                        }
                    }
                }
                Err(e) => return Err(e),
            };
            truths.push(finger_truth(finger, &hand, &self.fingers[fi], &report));
        }
        let counts = self.read_sensors(t);
        let (tf, tj) = self.config.tracked;
        let tracker = self
            .fingers
            .get(tf)
            .and_then(|f| f.theta.get(tj))
            .copied()
            .and_then(|th| self.tracker.sample(t, &th));
        let f = &self.config.faults;
        let bus_off = f.bus_off.iter().any(|w| w.contains(t));
        let corrupt = f.corrupt_probability > 0.0 && self.faults_rng.chance(f.corrupt_probability);
        let step = SimStep {
            t,
            index: self.index,
            counts,
            tracker,
            bus_off,
            corrupt,
            sim_truth: SimTruth {
                hand_pose: Pose::from_isometry(&hand),
                tension: self.tension,
                fingers: truths,
            },
        };
        self.index += 1;
        Ok(step)
    }

    /// Noise-free sensor voltages of a finger at deflections `theta`, in the
    /// order the bus carries them (the model's sensor groups in turn).
    pub fn ideal_volts(&self, finger: usize, theta: &[Vector3<f64>]) -> Vec<f64> {
        let per_joint: Vec<Vec<f64>> = self.rigs[finger]
            .iter()
            .zip(theta)
            .map(|(rig, th)| rig.volts(th, &self.config.hall))
            .collect();
        self.sensor_order[finger]
            .iter()
            .filter_map(|&(j, k)| per_joint.get(j).and_then(|v| v.get(k)).copied())
            .collect()
    }

    fn read_sensors(&mut self, t: f64) -> Vec<Option<Vec<u16>>> {
        let e = self.config.hall;
        let mut out = Vec::with_capacity(self.fingers.len());
        for fi in 0..self.fingers.len() {
            let volts = self.ideal_volts(fi, &self.fingers[fi].theta.clone());
            let mut counts: Vec<u16> = volts
                .iter()
                .map(|v| e.to_counts(v + self.noise.normal(e.noise_rms)))
                .collect();
            let faults = &self.config.faults;
            for &(f, s, w) in &faults.stuck {
                if f == fi && w.contains(t) {
                    if let (Some(c), Some(last)) = (counts.get_mut(s), self.last_counts[fi].get(s))
                    {
                        *c = *last;
                    }
                }
            }
            self.last_counts[fi].clone_from(&counts);
            let silent = faults.silent.iter().any(|&(f, w)| f == fi && w.contains(t));
            let dropped =
                faults.drop_probability > 0.0 && self.faults_rng.chance(faults.drop_probability);
            out.push((!silent && !dropped).then_some(counts));
        }
        out
    }
}

fn finger_truth(
    finger: &Finger,
    hand: &Isometry3<f64>,
    state: &FingerState,
    report: &super::finger::StepReport,
) -> FingerTruth {
    let pose = crate::estimation::kinematics::forward(finger, hand, &state.theta).ok();
    let link_poses = pose
        .as_ref()
        .map(|p| {
            p.links
                .iter()
                .map(|l| Pose::from_isometry(&l.world_t_link))
                .collect()
        })
        .unwrap_or_default();
    let contact = report.contact.map(|c| {
        let face = nearest_face(finger, c.link, &c.material);
        ContactTruth {
            object: c.object,
            link: finger.links[c.link].name.clone(),
            face: format!("{}:{}", finger.links[c.link].name, face.as_str()),
            point: to_array(&c.anchor),
            point_link: to_array(&c.material),
            force: to_array(&c.force),
            sliding: c.sliding,
        }
    });
    FingerTruth {
        joints: state.theta.iter().map(to_array).collect(),
        link_poses,
        flexure_torques: report.flexure_torques.iter().map(to_array).collect(),
        contact,
        penetration: report.penetration,
    }
}

/// The face of a link's box closest to a point in the link frame.
pub fn nearest_face(finger: &Finger, link: usize, p: &Vector3<f64>) -> Face {
    let b = &finger.links[link].geometry;
    let mut best = (f64::INFINITY, Face::NegZ);
    for f in Face::ALL {
        let a = f.axis();
        let plane = if f.sign() > 0.0 { b.max[a] } else { b.min[a] };
        let d = (p[a] - plane).abs();
        if d < best.0 {
            best = (d, f);
        }
    }
    best.1
}

#[cfg(test)]
mod lenient_tests {
    use nalgebra::Translation3;

    use super::*;
    use crate::estimation::geometry::Quat;
    use crate::sim::objects::{Cuboid, Object};

    /// The hand jumped (in 1 ms) into a block that swallows its fingers
    /// whole: no equilibrium out of it exists near the finger.
    fn swallowed(lenient: bool) -> (SimHand, Result<(), SimError>) {
        let scene = Scene {
            objects: vec![Object::Cuboid(Cuboid {
                name: None,
                friction: None,
                center: [0.4, 0.0, 0.1],
                size: [0.2, 0.2, 0.2],
                orientation: Quat::IDENTITY,
            })],
            ..Scene::default_scene()
        };
        let mut hand = SimHand::new(HandModel::default_sdm(), scene, SimConfig::default());
        hand.set_lenient(lenient);
        let start = hand.hand_pose();
        let inside = Isometry3::from_parts(Translation3::new(0.3, 0.0, 0.1), start.rotation);
        hand.set_trajectory(Trajectory::hold(start).then(inside, 0.001));
        let mut r = Ok(());
        for _ in 0..200 {
            if let Err(e) = hand.step() {
                r = Err(e);
                break;
            }
        }
        (hand, r)
    }

    #[test]
    fn a_contact_the_solver_cannot_settle_fails_the_step_unless_lenient() {
        let (_, strict) = swallowed(false);
        assert!(
            strict.is_err(),
            "the strict simulator reports the failed solve"
        );
        let (hand, lenient) = swallowed(true);
        assert!(lenient.is_ok(), "{lenient:?}");
        assert!(hand.solver_failures() > 0);
        assert!(
            (hand.time() - 0.2).abs() < 1e-9,
            "the hand went on: {}",
            hand.time()
        );
    }
}
