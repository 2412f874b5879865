//! The live localiser's workload, shared by the `pipeline` bench and the
//! `live_cost` example: a distal-pad press rocked ±5° (2000 readings) with
//! 0.3° RMS of uniform noise (xorshift, fixed seed), a 1 s memory at 1 kHz,
//! and the noise models to time it under.

use handd::estimation::localize::Reading;
use handd::estimation::localize::live::{JointNoise, LiveOptions};
use handd::estimation::localize::synth::PadPress;
use handd::estimation::model::Finger;
use nalgebra::{UnitQuaternion, Vector3};

/// The deflections' noise, rad (0.3°).
pub fn sigma() -> f64 {
    0.3f64.to_radians()
}

/// The press's readings on `finger` (a two-link finger).
pub fn readings(finger: &Finger) -> Vec<Reading> {
    let press = PadPress::new(finger, 1, [0.4, 0.6, 0.5, 0.3, 0.5]);
    let base = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.5, 0.8));
    let c = Vector3::new(0.3, 0.0, 0.1);
    let mut readings = press
        .readings(finger, &c, &base, 5f64.to_radians(), 2000)
        .expect("equilibrium");
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    for r in &mut readings {
        for th in &mut r.joints {
            for k in 0..3 {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                let u = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                th[k] += u * sigma() * 12f64.sqrt();
            }
        }
    }
    readings
}

/// A 1 s memory at 1 kHz.
pub fn options() -> LiveOptions {
    LiveOptions {
        forgetting: LiveOptions::forgetting_for(1.0, 1000.0),
        ..LiveOptions::default()
    }
}

/// Each joint's noise as the pipeline gives a calibrated one (white noise,
/// the calibration's error, and, with `blind`, the blind combination of two
/// sensors along that error).
pub fn calibrated(blind: bool) -> Vec<JointNoise> {
    let s = sigma();
    let blind = if blind {
        JointNoise::blind_from_error(&[s; 3])
    } else {
        [0.0; 3]
    };
    vec![
        JointNoise {
            white: [s; 3],
            systematic: [s; 3],
            blind,
        };
        2
    ]
}

/// White noise alone (the compute path's model).
pub fn white() -> Vec<JointNoise> {
    vec![JointNoise::white(sigma()); 2]
}
