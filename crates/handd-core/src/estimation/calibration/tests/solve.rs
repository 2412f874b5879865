use nalgebra::{DMatrix, QR};

use super::*;

#[test]
fn paper_fit_recovers_known_matrix_noise_free() {
    let (volts, truth) = random_data(2000, 1, theta_paper, 0.0);
    let (samples, truth) = samples_and_truth(&volts, &truth);
    let mut input = CalibrationInput::new(samples, truth);
    input.rest = Some(REST.to_vec());
    let out = calibrate(&input).unwrap();
    let r = &out.report;
    assert!(
        rel_err(&r.matrix, &rows(&A_PAPER)) < 1e-9,
        "{}",
        rel_err(&r.matrix, &rows(&A_PAPER))
    );
    assert_eq!(
        (r.method, r.rank, r.n_samples, r.n_dropped),
        (SolveMethod::Cholesky, 7, 2000, 0)
    );
    assert!(
        r.condition_number > 1.0 && r.condition_number < 1e3,
        "{}",
        r.condition_number
    );
    for ax in &r.per_axis {
        assert!(ax.max_abs_error < 1e-12 && ax.range > 0.1, "{ax:?}");
    }
    assert_eq!(out.calibration.matrix_rows(), r.matrix);
}

#[test]
fn the_default_features_fit_joints_with_one_and_three_sensors() {
    // θ written out by hand in the features "paper" takes for that many
    // sensors (wire.rs lists them); voltages from incommensurate sines.
    type Theta = fn(&[f64]) -> [f64; 3];
    let one: Theta = |v| {
        let x = v[0];
        [
            0.5 * x - 0.2 * x * x + 0.1 * x * x * x,
            -0.3 * x + 0.05 * x * x,
            0.7 * x * x * x,
        ]
    };
    let three: Theta = |v| {
        let (a, b, c) = (v[0], v[1], v[2]);
        [
            0.4 * a - 0.1 * b * b + 0.2 * a * c,
            0.3 * b + 0.05 * c * c * c - 0.15 * b * c,
            -0.2 * c + 0.1 * a * a * a + 0.25 * a * b,
        ]
    };
    let input = |sensors: usize, theta: Theta| {
        let (mut samples, mut truth) = (Vec::new(), Vec::new());
        for i in 0..3000 {
            let t = i as f64 * 1e-3;
            let v: Vec<f64> = (0..sensors)
                .map(|k| 0.8 * (t * (7.1 + 3.3 * k as f64) + k as f64).sin())
                .collect();
            truth.push(TruthSample {
                t,
                angles: theta(&v),
            });
            samples.push(VoltageSample { t, v });
        }
        let mut input = CalibrationInput::new(samples, truth);
        input.rest = Some(vec![0.0; sensors]);
        input
    };
    for (sensors, theta, features) in [(1, one, 3), (3, three, 12)] {
        let r = calibrate(&input(sensors, theta)).unwrap().report;
        assert_eq!(r.features.len(), features, "{:?}", r.features);
        assert_eq!(r.rank, features);
        for ax in &r.per_axis {
            assert!(ax.max_abs_error < 1e-9, "{sensors} sensors: {ax:?}");
        }
    }
    // A list that reads a sensor the samples lack is refused.
    let mut bad = input(1, one);
    bad.features = FeatureSpec::Custom(vec!["V0".into(), "V1".into()]);
    let err = calibrate(&bad).unwrap_err().to_string();
    assert!(err.contains("sensor 1"), "{err}");
}

#[test]
fn cubic_fit_recovers_known_matrix_noise_free() {
    let (volts, truth) = random_data(2000, 2, theta_cubic, 0.0);
    let f = FeatureSpec::Cubic.resolve_for(2).unwrap();
    let fit = fit(&f, &REST, &volts, &truth).unwrap();
    let got = fit.calibration.matrix_rows();
    assert!(
        rel_err(&got, &rows(&A_CUBIC)) < 1e-9,
        "{}",
        rel_err(&got, &rows(&A_CUBIC))
    );
    assert_eq!((fit.method, fit.rank), (SolveMethod::Cholesky, 9));
}

#[test]
fn rest_defaults_to_mean_of_rest_window() {
    // 300 ms at exactly REST, then excitation: rest recovered, fit exact.
    let n = 3000;
    let mut samples = Vec::new();
    let mut truth = Vec::new();
    for i in 0..n {
        let t = i as f64 * 1e-3;
        let dv = if t < 0.3 { [0.0, 0.0] } else { excitation(t) };
        samples.push(VoltageSample {
            t,
            v: vec![REST[0] + dv[0], REST[1] + dv[1]],
        });
        truth.push(TruthSample {
            t,
            angles: theta_paper(dv),
        });
    }
    let out = calibrate(&CalibrationInput::new(samples, truth)).unwrap();
    for (r, want) in out.report.rest.iter().zip(REST) {
        assert!((r - want).abs() < 1e-13, "{r}");
    }
    assert!(rel_err(&out.report.matrix, &rows(&A_PAPER)) < 1e-9);
}

#[test]
fn fit_agrees_with_an_independent_qr_solve_on_noisy_data() {
    let (volts, truth) = random_data(3000, 3, theta_paper, 2e-3);
    let f = FeatureSpec::Paper.resolve_for(2).unwrap();
    let got = fit(&f, &REST, &volts, &truth)
        .unwrap()
        .calibration
        .matrix_rows();
    // Unscaled design, Householder QR: x = R⁻¹ Qᵀ y.
    let n = truth.len();
    let design = DMatrix::from_fn(n, 7, |r, k| {
        let (x, y) = (volts[2 * r] - REST[0], volts[2 * r + 1] - REST[1]);
        [x, x * x, x * x * x, y, y * y, y * y * y, x * y][k]
    });
    let y = DMatrix::from_fn(n, 3, |r, a| truth[r][a]);
    let qr = QR::new(design);
    let x = qr
        .r()
        .solve_upper_triangular(&(qr.q().transpose() * y))
        .unwrap();
    let want: Vec<Vec<f64>> = (0..3)
        .map(|a| (0..7).map(|k| x[(k, a)]).collect())
        .collect();
    assert!(rel_err(&got, &want) < 1e-9, "{}", rel_err(&got, &want));
    // The noise does move the answer away from the generating matrix.
    assert!(rel_err(&got, &rows(&A_PAPER)) > 1e-6);
}

#[test]
fn streaming_accumulator_agrees_with_in_memory_fit() {
    let (volts, truth) = random_data(5000, 4, theta_paper, 1e-3);
    let f = FeatureSpec::Paper.resolve_for(2).unwrap();
    let mem = fit(&f, &REST, &volts, &truth).unwrap();
    let mut whole = CalibrationAccumulator::new(f.clone(), REST.to_vec()).unwrap();
    let mut a = CalibrationAccumulator::new(f.clone(), REST.to_vec()).unwrap();
    let mut b = CalibrationAccumulator::new(f, REST.to_vec()).unwrap();
    for (i, (v, t)) in volts.chunks_exact(2).zip(&truth).enumerate() {
        whole.push(v, t).unwrap();
        if i < 1777 { a.push(v, t) } else { b.push(v, t) }.unwrap();
    }
    a.merge(&b).unwrap();
    let (s, m) = (whole.solve().unwrap(), a.solve().unwrap());
    let want = mem.calibration.matrix_rows();
    assert!(rel_err(&s.calibration.matrix_rows(), &want) < 1e-12);
    assert!(rel_err(&m.calibration.matrix_rows(), &want) < 1e-12);
    assert_eq!((s.n_samples, m.n_samples), (5000, 5000));
    assert!((s.condition_number / mem.condition_number - 1.0).abs() < 1e-9);
    // Streaming error statistics equal the in-memory ones.
    let mut e = ErrorAccumulator::new();
    for (v, t) in volts.chunks_exact(2).zip(&truth) {
        e.push(&s.calibration.apply(v).unwrap(), t);
    }
    let (es, em) = (
        e.finish().unwrap(),
        evaluate(&mem.calibration, &volts, &truth).unwrap(),
    );
    for a in 0..3 {
        assert!((es[a].rms_error / em[a].rms_error - 1.0).abs() < 1e-9);
        assert_eq!(es[a].range, em[a].range);
        // Gaussian noise of 1 mrad: rms ≈ 1e-3, mean |e| ≈ 0.8e-3.
        assert!((es[a].rms_error - 1e-3).abs() < 1e-4, "{:?}", es[a]);
        assert!((es[a].mean_abs_error / es[a].rms_error - 0.798).abs() < 0.03);
    }
}

#[test]
fn repeated_monomial_falls_back_to_minimum_norm() {
    // θ = [0.6 dv0 + 0.2 dv1 − 0.1 dv1², ...] with V0 listed twice: the
    // minimum-norm answer splits the V0 coefficient evenly.
    let names = ["V0", "V0", "V1", "V1^2"];
    let f = FeatureSet::from_names(&names).unwrap();
    let model = |dv: [f64; 2]| {
        let [x, y] = dv;
        [
            0.6 * x + 0.2 * y - 0.1 * y * y,
            -0.4 * x + 0.5 * y,
            0.1 * x + 0.05 * y * y,
        ]
    };
    let (volts, truth) = random_data(1500, 5, model, 0.0);
    let want = vec![
        vec![0.3, 0.3, 0.2, -0.1],
        vec![-0.2, -0.2, 0.5, 0.0],
        vec![0.05, 0.05, 0.0, 0.05],
    ];
    let mem = fit(&f, &REST, &volts, &truth).unwrap();
    assert_eq!((mem.method, mem.rank), (SolveMethod::Svd, 3));
    assert!(mem.condition_number > MAX_CHOLESKY_CONDITION);
    let got = mem.calibration.matrix_rows();
    assert!(rel_err(&got, &want) < 1e-9, "{got:?}");

    let mut acc = CalibrationAccumulator::new(f, REST.to_vec()).unwrap();
    for (v, t) in volts.chunks_exact(2).zip(&truth) {
        acc.push(v, t).unwrap();
    }
    let s = acc.solve().unwrap();
    assert_eq!((s.method, s.rank), (SolveMethod::Eigen, 3));
    assert!(rel_err(&s.calibration.matrix_rows(), &want) < 1e-8);
}

#[test]
fn dead_sensor_gives_finite_reduced_rank_answer() {
    // V1 never moves: its four paper columns are zero; rank 3.
    let model = |dv: [f64; 2]| [0.5 * dv[0], -0.2 * dv[0] * dv[0], 0.1 * dv[0].powi(3)];
    let (mut volts, truth) = random_data(800, 6, model, 0.0);
    volts
        .iter_mut()
        .skip(1)
        .step_by(2)
        .for_each(|v| *v = REST[1]);
    let f = FeatureSpec::Paper.resolve_for(2).unwrap();
    let mem = fit(&f, &REST, &volts, &truth).unwrap();
    let want = vec![
        vec![0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        vec![0.0, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
        vec![0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0],
    ];
    assert_eq!((mem.method, mem.rank), (SolveMethod::Svd, 3));
    assert!(rel_err(&mem.calibration.matrix_rows(), &want) < 1e-9);
    let mut acc = CalibrationAccumulator::new(f, REST.to_vec()).unwrap();
    for (v, t) in volts.chunks_exact(2).zip(&truth) {
        acc.push(v, t).unwrap();
    }
    let s = acc.solve().unwrap();
    assert_eq!((s.method, s.rank), (SolveMethod::Eigen, 3));
    assert!(rel_err(&s.calibration.matrix_rows(), &want) < 1e-9);
}

#[test]
fn condition_number_of_a_hand_worked_design() {
    // Rows [1,0], [0,1], [1,1]: G = [[2,1],[1,2]], column RMS² = 2/3, scaled
    // Gram [[3,1.5],[1.5,3]] with eigenvalues 4.5 and 1.5: cond = √3.
    let f = FeatureSet::from_names(&["V0", "V1"]).unwrap();
    let volts = [1.0, 0.0, 0.0, 1.0, 1.0, 1.0];
    let truth = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]];
    let r = fit(&f, &[0.0, 0.0], &volts, &truth).unwrap();
    assert!(
        (r.condition_number - 3f64.sqrt()).abs() < 1e-12,
        "{}",
        r.condition_number
    );
    let want = vec![vec![1.0, 0.0], vec![0.0, 1.0], vec![0.0, 0.0]];
    assert!(rel_err(&r.calibration.matrix_rows(), &want) < 1e-15);
}

#[test]
fn bad_input_is_rejected() {
    let f = FeatureSpec::Paper.resolve_for(2).unwrap();
    let (volts, truth) = random_data(6, 7, theta_paper, 0.0);
    assert_eq!(
        fit(&f, &REST, &volts, &truth).unwrap_err(),
        CalibrationError::InsufficientSamples { needed: 7, got: 6 }
    );
    let (mut volts, truth) = random_data(50, 7, theta_paper, 0.0);
    assert!(matches!(
        fit(&f, &REST, &volts[..99], &truth),
        Err(CalibrationError::LengthMismatch { .. })
    ));
    volts[21] = f64::NAN;
    assert_eq!(
        fit(&f, &REST, &volts, &truth).unwrap_err(),
        CalibrationError::NonFinite {
            what: "voltages",
            index: 10
        }
    );
    assert!(matches!(
        fit(&f, &[2.5], &volts[..50], &truth),
        Err(CalibrationError::SensorOutOfRange {
            sensor: 1,
            sensors: 1,
            ..
        })
    ));
    let zeros = [2.5, 2.4].repeat(20);
    assert_eq!(
        fit(&f, &REST, &zeros, &[[0.1; 3]; 20]).unwrap_err(),
        CalibrationError::NoExcitation
    );
}

#[test]
fn bad_requests_are_rejected() {
    let (volts, truth) = random_data(100, 8, theta_paper, 0.0);
    let (mut samples, truth) = samples_and_truth(&volts, &truth);
    let mut input = CalibrationInput::new(samples.clone(), truth.clone());
    input.truth[5].angles[1] = f64::INFINITY;
    assert_eq!(
        calibrate(&input).unwrap_err(),
        CalibrationError::NonFinite {
            what: "truth angles",
            index: 5
        }
    );
    samples[9].t = samples[8].t;
    let input = CalibrationInput::new(samples.clone(), truth.clone());
    assert_eq!(
        calibrate(&input).unwrap_err(),
        CalibrationError::NotMonotonic {
            what: "sample",
            index: 9
        }
    );
    samples[9].t += 0.5e-3;
    samples[3].v.pop();
    assert!(matches!(
        calibrate(&CalibrationInput::new(samples, truth.clone())),
        Err(CalibrationError::LengthMismatch {
            what: "sample voltages",
            ..
        })
    ));
    let json = r#"{"samples":[{"t":0,"v":[1,2]}],"truth":[],"features":["V0","V0^x"]}"#;
    let e = serde_json::from_str::<CalibrationInput>(json)
        .unwrap_err()
        .to_string();
    assert!(e.contains("V0^x"), "{e}");
    let json = r#"{"samples":[],"truth":[],"sync":"sometimes"}"#;
    assert!(serde_json::from_str::<CalibrationInput>(json).is_err());
}

#[test]
fn report_has_the_design_keys() {
    let (volts, truth) = random_data(200, 9, theta_paper, 1e-3);
    let (samples, truth) = samples_and_truth(&volts, &truth);
    let json = format!(
        r#"{{"samples":{},"truth":{},"rest":[2.5,2.4],"features":"paper","sync":"none"}}"#,
        serde_json::to_string(&samples).unwrap(),
        serde_json::to_string(&truth).unwrap()
    );
    let input: CalibrationInput = serde_json::from_str(&json).unwrap();
    let v = serde_json::to_value(calibrate(&input).unwrap().report).unwrap();
    for key in [
        "matrix",
        "features",
        "time_offset_s",
        "condition_number",
        "per_axis",
        "n_samples",
    ] {
        assert!(v.get(key).is_some(), "{key}");
    }
    assert_eq!(v["method"], "cholesky");
    assert_eq!(v["matrix"].as_array().unwrap().len(), 3);
    assert_eq!(v["matrix"][0].as_array().unwrap().len(), 7);
    let ax = &v["per_axis"][1];
    for key in ["mean_abs_error", "max_abs_error", "rms_error", "range"] {
        let deg = ax[format!("{key}_deg")].as_f64().unwrap();
        assert!((deg - ax[key].as_f64().unwrap() * 180.0 / std::f64::consts::PI).abs() < 1e-12);
    }
}

#[test]
fn error_statistics_hand_worked() {
    let mut e = ErrorAccumulator::new();
    e.push(&[1.0, 0.0, 0.0], &[0.0, 0.0, 0.0]);
    e.push(&[0.0, 2.0, 0.0], &[3.0, 0.0, -1.0]);
    let s = e.finish().unwrap();
    // x: errors 1, 3 → mean 2, max 3, rms √5, range 3.
    assert_eq!(
        (s[0].mean_abs_error, s[0].max_abs_error, s[0].range),
        (2.0, 3.0, 3.0)
    );
    assert!((s[0].rms_error - 5f64.sqrt()).abs() < 1e-15);
    assert_eq!((s[2].mean_abs_error, s[2].range), (0.5, 1.0));
    assert!(ErrorAccumulator::new().finish().is_err());
}
