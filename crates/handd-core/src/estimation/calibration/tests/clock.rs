use super::super::sync::resample_uniform;
use super::*;

#[test]
fn uniform_resampling_interpolates_linearly() {
    let t = [0.0, 1.0, 3.0];
    let x = [0.0, 2.0, 6.0];
    let r = resample_uniform(&t, &x, -0.5, 0.5, 8);
    assert!(r[0].is_nan());
    assert_eq!(&r[1..7], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    assert_eq!(r[7], 6.0);
}

/// Sensor samples at 1 kHz from sensor time 10 s and tracker truth at
/// 100 Hz on a clock that reads `offset` less; a 30 ms pull at 10.8 s.
fn synced_recording(offset: f64, seed: u64) -> CalibrationInput {
    let mut rng = Rng(seed);
    let pulse = |t: f64| {
        let g = (-0.5 * ((t - 10.8) / 0.03f64).powi(2)).exp();
        let ramp = ((t - 11.5) / 0.5).clamp(0.0, 1.0);
        let e = excitation(t);
        [0.45 * g + ramp * e[0], -0.3 * g + ramp * e[1]]
    };
    let samples = (0..6000)
        .map(|i| {
            let t = 10.0 + i as f64 * 1e-3;
            let dv = pulse(t);
            let v = vec![
                REST[0] + dv[0] + rng.gauss(1e-3),
                REST[1] + dv[1] + rng.gauss(1e-3),
            ];
            VoltageSample { t, v }
        })
        .collect();
    let truth = (0..600)
        .map(|j| {
            let t = 9.5031 + j as f64 * 0.01;
            let th = theta_paper(pulse(t + offset));
            TruthSample {
                t,
                angles: th.map(|x| x + rng.gauss(2e-3)),
            }
        })
        .collect();
    let mut input = CalibrationInput::new(samples, truth);
    input.sync = SyncMode::Auto;
    input
}

#[test]
fn auto_sync_recovers_a_known_offset() {
    for (offset, seed) in [(0.137, 10), (-0.2613, 11), (0.0042, 12)] {
        let input = synced_recording(offset, seed);
        let out = calibrate(&input).unwrap();
        let r = &out.report;
        assert!(
            (r.time_offset_s - offset).abs() < 1e-3,
            "{offset}: {}",
            r.time_offset_s
        );
        assert!(r.sync_correlation.unwrap() > 0.5);
        // Sensor noise is amplified into θ; still a few mrad at most.
        for ax in &r.per_axis {
            assert!(ax.rms_error < 4e-3, "{ax:?}");
        }
        assert!(r.n_dropped > 0);
    }
}

/// An axis that barely moves (its θ a few tenths of the tracker's noise,
/// as a twist of a tenth of a degree is) correlates poorly at every offset.
/// It must not fail a sync that the axes that moved settle: the score
/// weighs each axis by how far it moved.
#[test]
fn an_axis_that_barely_moves_does_not_fail_the_sync() {
    for (offset, seed) in [(0.137, 21), (-0.2613, 22)] {
        let mut input = synced_recording(offset, seed);
        let mut rng = Rng(seed + 100);
        // Axis 2 scaled down to about its noise: its own correlation is low.
        let quiet: Vec<f64> = input.truth.iter().map(|s| 0.002 * s.angles[2]).collect();
        let sd = |x: &[f64]| {
            let m = x.iter().sum::<f64>() / x.len() as f64;
            (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
        };
        let noise = 2e-3;
        assert!(sd(&quiet) < 0.5 * noise, "axis 2 moves {} rad", sd(&quiet));
        for (s, q) in input.truth.iter_mut().zip(&quiet) {
            s.angles[2] = q + rng.gauss(noise);
        }
        let out = calibrate(&input).unwrap_or_else(|e| panic!("{offset}: {e}"));
        let r = &out.report;
        assert!(
            (r.time_offset_s - offset).abs() < 1e-3,
            "{offset}: {}",
            r.time_offset_s
        );
        assert!(
            r.sync_correlation.unwrap() > 0.95,
            "{:?}",
            r.sync_correlation
        );
    }
}

#[test]
fn sync_none_leaves_an_offset_uncorrected() {
    let mut input = synced_recording(0.137, 13);
    input.sync = SyncMode::None;
    let none = calibrate(&input).unwrap().report;
    input.sync = SyncMode::Auto;
    let auto = calibrate(&input).unwrap().report;
    assert_eq!(none.time_offset_s, 0.0);
    assert!(none.per_axis[1].rms_error > 10.0 * auto.per_axis[1].rms_error);
}

#[test]
fn sync_fails_cleanly_without_a_pulse() {
    let mut input = synced_recording(0.137, 14);
    input.truth.iter_mut().for_each(|s| s.angles = [0.0; 3]);
    assert!(matches!(
        calibrate(&input),
        Err(CalibrationError::SyncFailed { .. })
    ));
    let mut input = synced_recording(0.9, 15);
    input.max_offset_s = 0.3;
    assert!(matches!(
        calibrate(&input),
        Err(CalibrationError::SyncFailed { .. })
    ));
    input.sync_step_s = -1.0;
    assert!(matches!(
        calibrate(&input),
        Err(CalibrationError::InvalidOption { .. })
    ));
}

/// Found by `fuzz/` (target `requests`): a `sync_window_s` of 5·10^99
/// overflowed the grid size (a panic), and a fine `sync_step_s` over a
/// long window asked for an unbounded allocation. Both are refused.
#[test]
fn sync_grids_beyond_the_bounds_are_refused() {
    let refused = |window: f64, offset: f64, step: f64| {
        let mut input = synced_recording(0.137, 14);
        input.sync_window_s = window;
        input.max_offset_s = offset;
        input.sync_step_s = step;
        match calibrate(&input) {
            Err(CalibrationError::InvalidOption { name, .. }) => name == "sync_step_s",
            _ => false,
        }
    };
    assert!(refused(5e99, 0.03, 0.01));
    assert!(refused(1e6, 1e6, 1e-3));
    // 2·10^6 points.
    assert!(refused(2000.0, 0.01, 1e-3));
    // 10^6 points, 4001 lags: 4·10^9 terms.
    assert!(refused(1000.0, 2.0, 1e-3));
    // The defaults (3001 points, 2001 lags) are fine.
    let input = synced_recording(0.137, 14);
    assert!(calibrate(&input).is_ok());
}
