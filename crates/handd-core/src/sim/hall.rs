//! Hall-effect joint-angle sensors from a magnetic dipole model (paper §2.2).
//!
//! A small magnet sits on the child link of a joint; two linear hall sensors
//! sit on the parent side, beside the joint, on the outside of the finger
//! (+z, away from the pad), each with its sensitive axis mounted at 60° to
//! the magnet's axis as in the paper's Fig. 3. The field of a point dipole of
//! moment m at offset r is
//!
//! ```text
//!     B = μ0/(4π) · (3 (m·r̂) r̂ − m) / |r|³
//! ```
//!
//! so it falls off as 1/r³ and its direction turns with magnetic latitude.
//! The sensor output is ratiometric, `V = Vcc/2 + S · (B·â)` with the A1321's
//! S = 5 mV/G = 50 V/T at Vcc = 5 V, clipped to the supply, then digitised by
//! a 16-bit ADC over 0..Vcc. The response is nonlinear and monotonic over the
//! paper's ranges (twist ±10°, flexion 0–40°, abduction ±3.5°): flexion moves
//! both outputs together, twist and abduction move them apart — which is why
//! eq. 1–2 needs its cubic terms.
//!
//! Frames: the magnet is given in the child link frame; sensors in the
//! joint's rest frame (which is fixed to the parent link). Units: m, A·m², T, V.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::estimation::geometry::{Vec3, exp_map, vec3};

/// μ0 / 4π, T·m/A.
const MU0_OVER_4PI: f64 = 1e-7;

/// Electrical characteristics of the sensor and its ADC.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HallElectrical {
    /// V/T; the A1321 is 5 mV/G = 50 V/T.
    pub sensitivity: f64,
    /// Supply voltage; the output is ratiometric, quiescent at half of it.
    pub supply: f64,
    /// RMS output noise, V (white, per sample).
    pub noise_rms: f64,
    /// ADC resolution in bits over 0..supply.
    pub adc_bits: u32,
}

impl Default for HallElectrical {
    fn default() -> Self {
        HallElectrical {
            sensitivity: 50.0,
            supply: 5.0,
            noise_rms: DEFAULT_NOISE_RMS,
            adc_bits: 16,
        }
    }
}

/// Default output noise of the hall sensor, V RMS.
///
/// Taken as 1.0 mV RMS (≈ 6 mV peak-to-peak), the order of magnitude of the
/// output noise that unchopped linear hall ICs of the A132x generation
/// specify at full bandwidth. The exact A1321 datasheet figure could not be
/// checked on this machine (no copy offline); the value is a named constant
/// and a scene setting so it can be replaced. It is ≈ 13 LSB of the 16-bit
/// ADC over 5 V (1 LSB = 76 µV), so quantisation (76 µV/√12 = 22 µV RMS) is
/// negligible beside it.
pub const DEFAULT_NOISE_RMS: f64 = 1.0e-3;

/// The magnet on the child link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Magnet {
    /// Position in the child link frame, m.
    pub position: Vec3,
    /// Dipole moment in the child link frame, A·m².
    pub moment: Vec3,
}

/// One hall sensor on the parent side.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HallSensor {
    /// Position in the joint's rest frame, m.
    pub position: Vec3,
    /// Sensitive axis (unit) in the joint's rest frame.
    pub axis: Vec3,
}

/// The magnet and sensors of one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSensors {
    pub magnet: Magnet,
    pub sensors: Vec<HallSensor>,
}

impl JointSensors {
    /// The default layout: a 0.06 A·m² magnet (≈ a 4 mm NdFeB cube) 3 mm past
    /// the pivot and 5 mm above the link axis on the back of the finger,
    /// pointing back across the joint; two sensors 3 mm before the pivot at
    /// y = ±3 mm, same height, sensitive axes at 60° to the magnet axis.
    pub fn default_layout() -> JointSensors {
        let tilt = 60f64.to_radians();
        let axis = [tilt.cos(), 0.0, -tilt.sin()];
        JointSensors {
            magnet: Magnet {
                position: [0.003, 0.0, 0.005],
                moment: [-0.06, 0.0, 0.0],
            },
            sensors: vec![
                HallSensor {
                    position: [-0.003, 0.003, 0.005],
                    axis,
                },
                HallSensor {
                    position: [-0.003, -0.003, 0.005],
                    axis,
                },
            ],
        }
    }

    /// The default magnet with `count` sensors. One sensor sits 3 mm before
    /// the pivot at y = 0, at the default height and with the default axis
    /// (it sees flexion); two are [`JointSensors::default_layout`] exactly
    /// (flexion, and one combination of twist and abduction); a third and a
    /// fourth sit 3 mm before the pivot on the link's axis (z = 0),
    /// sensitive along y and along z. Another sensor beside the pair, or
    /// one between them sensitive along y, would see the pair's own
    /// combination of twist and abduction again: the magnet's
    /// displacement and turn come in the same ratio there. The third's
    /// place makes the response to the three axes about ten to one in
    /// its singular values.
    pub fn layout(count: usize) -> JointSensors {
        let mut l = JointSensors::default_layout();
        if count < 2 {
            l.sensors.truncate(count);
            if let Some(s) = l.sensors.first_mut() {
                s.position = [-0.003, 0.0, 0.005];
            }
        } else {
            let extra = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            for k in 2..count {
                l.sensors.push(HallSensor {
                    position: [-0.003, 0.0, 0.0],
                    axis: extra[(k - 2) % extra.len()],
                });
            }
        }
        l
    }

    /// Field along each sensor's axis for deflection θ (rad), T.
    pub fn fields(&self, theta: &Vector3<f64>) -> impl Iterator<Item = f64> + '_ {
        let rot = exp_map(theta);
        let m_pos = rot * vec3(&self.magnet.position);
        let m = rot * vec3(&self.magnet.moment);
        self.sensors.iter().map(move |s| {
            let r = vec3(&s.position) - m_pos;
            let d = r.norm();
            let rh = r / d;
            let b = (rh * (3.0 * m.dot(&rh)) - m) * (MU0_OVER_4PI / (d * d * d));
            b.dot(&vec3(&s.axis).normalize())
        })
    }

    /// Noise-free output voltages for deflection θ, clipped to the supply.
    pub fn volts(&self, theta: &Vector3<f64>, e: &HallElectrical) -> Vec<f64> {
        self.fields(theta)
            .map(|b| (e.supply / 2.0 + e.sensitivity * b).clamp(0.0, e.supply))
            .collect()
    }
}

impl HallElectrical {
    /// The ADC count for a voltage (rounded, saturating).
    pub fn to_counts(&self, v: f64) -> u16 {
        let full = ((1u64 << self.adc_bits) - 1) as f64;
        (v / self.supply * full).round().clamp(0.0, full) as u16
    }

    /// The voltage an ADC count stands for.
    pub fn to_volts(&self, counts: u16) -> f64 {
        let full = ((1u64 << self.adc_bits) - 1) as f64;
        f64::from(counts) / full * self.supply
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(layout: &JointSensors, th: [f64; 3]) -> Vec<f64> {
        let th = Vector3::from(th.map(f64::to_radians));
        layout.volts(&th, &HallElectrical::default())
    }

    /// The rank of the sensors' response to small deflections at rest
    /// (central differences, singular values above 1e-3 of the largest).
    fn observed_axes(layout: &JointSensors) -> usize {
        let h = 1e-4;
        let e = HallElectrical::default();
        let cols: Vec<Vec<f64>> = (0..3)
            .map(|a| {
                let mut d = Vector3::zeros();
                d[a] = h;
                let (p, m) = (layout.volts(&d, &e), layout.volts(&-d, &e));
                p.iter().zip(&m).map(|(p, m)| (p - m) / (2.0 * h)).collect()
            })
            .collect();
        let j = nalgebra::DMatrix::from_fn(layout.sensors.len(), 3, |r, c| cols[c][r]);
        let sv = j.singular_values();
        let top = sv.max();
        sv.iter().filter(|s| **s > 1e-3 * top).count()
    }

    #[test]
    fn a_joint_gets_the_sensors_its_model_gives_it() {
        assert_eq!(JointSensors::layout(2), JointSensors::default_layout());
        let ys = |n| {
            JointSensors::layout(n)
                .sensors
                .iter()
                .map(|s| s.position[1])
                .collect::<Vec<_>>()
        };
        assert_eq!(ys(1), [0.0]);
        assert_eq!(ys(3), [0.003, -0.003, 0.0]);
        assert!(ys(0).is_empty());
        // Each sensor sees its own combination: n sensors observe min(n, 3)
        // axes of the deflection.
        for (n, axes) in [(1, 1), (2, 2), (3, 3), (4, 3)] {
            assert_eq!(observed_axes(&JointSensors::layout(n)), axes, "{n} sensors");
        }
    }

    #[test]
    fn dipole_on_axis_field_closed_form() {
        // On the dipole axis, B = μ0/4π · 2m / r³ along m.
        let layout = JointSensors {
            magnet: Magnet {
                position: [0.0, 0.0, 0.0],
                moment: [0.0, 0.0, 0.02],
            },
            sensors: vec![HallSensor {
                position: [0.0, 0.0, 0.01],
                axis: [0.0, 0.0, 1.0],
            }],
        };
        let b: Vec<f64> = layout.fields(&Vector3::zeros()).collect();
        assert!((b[0] - 1e-7 * 2.0 * 0.02 / 1e-6).abs() < 1e-15);
        // On the equator the field is −μ0/4π · m / r³.
        let eq = JointSensors {
            sensors: vec![HallSensor {
                position: [0.01, 0.0, 0.0],
                axis: [0.0, 0.0, 1.0],
            }],
            ..layout
        };
        let b: Vec<f64> = eq.fields(&Vector3::zeros()).collect();
        assert!((b[0] + 1e-7 * 0.02 / 1e-6).abs() < 1e-15);
    }

    #[test]
    fn default_response_is_monotonic_over_the_papers_ranges() {
        let l = JointSensors::default_layout();
        let steps = |f: &dyn Fn(f64) -> f64, lo: f64, hi: f64| -> Vec<f64> {
            (0..=40)
                .map(|i| f(lo + (hi - lo) * i as f64 / 40.0))
                .collect()
        };
        let mono =
            |xs: &[f64]| xs.windows(2).all(|w| w[1] > w[0]) || xs.windows(2).all(|w| w[1] < w[0]);
        let flex = steps(&|a| v(&l, [0.0, a, 0.0]).iter().sum(), 0.0, 40.0);
        let twist = steps(
            &|a| {
                let o = v(&l, [a, 0.0, 0.0]);
                o[0] - o[1]
            },
            -10.0,
            10.0,
        );
        let abd = steps(
            &|a| {
                let o = v(&l, [0.0, 0.0, a]);
                o[0] - o[1]
            },
            -3.5,
            3.5,
        );
        assert!(mono(&flex) && mono(&twist) && mono(&abd));
        // Ranges stay inside the supply with margin (no clipping).
        for a in [-10.0, 10.0] {
            for o in v(&l, [a, 40.0, 3.5]) {
                assert!(o > 0.2 && o < 4.8, "{o}");
            }
        }
    }

    #[test]
    fn default_response_is_nonlinear() {
        // The flexion response departs from its chord by more than 5 % of its
        // span: a purely linear calibration would not do.
        let l = JointSensors::default_layout();
        let s = |a: f64| v(&l, [0.0, a, 0.0])[0];
        let (v0, v20, v40) = (s(0.0), s(20.0), s(40.0));
        let chord_mid = (v0 + v40) / 2.0;
        assert!((v20 - chord_mid).abs() > 0.05 * (v40 - v0).abs());
    }

    #[test]
    fn adc_round_trip_and_saturation() {
        let e = HallElectrical::default();
        assert_eq!(e.to_counts(0.0), 0);
        assert_eq!(e.to_counts(5.0), 65535);
        assert_eq!(e.to_counts(7.0), 65535);
        assert_eq!(e.to_counts(-1.0), 0);
        let lsb = 5.0 / 65535.0;
        for v in [0.1234, 2.5, 4.321] {
            assert!((e.to_volts(e.to_counts(v)) - v).abs() <= lsb / 2.0 + 1e-15);
        }
    }
}
