use super::*;

#[test]
fn paper_features_are_eq1_with_the_typo_fixed() {
    let names = FeatureSpec::Paper.resolve_for(2).unwrap().names();
    assert_eq!(names, ["V0", "V0^2", "V0^3", "V1", "V1^2", "V1^3", "V0*V1"]);
    let cubic = FeatureSpec::Cubic.resolve_for(2).unwrap().names();
    assert_eq!(
        cubic,
        [
            "V0", "V1", "V0^2", "V0*V1", "V1^2", "V0^3", "V0^2*V1", "V0*V1^2", "V1^3"
        ]
    );
}

#[test]
fn paper_and_cubic_features_take_the_same_form_for_one_and_three_sensors() {
    let names = |spec: FeatureSpec, n| spec.resolve_for(n).unwrap().names();
    assert_eq!(names(FeatureSpec::Paper, 1), ["V0", "V0^2", "V0^3"]);
    assert_eq!(names(FeatureSpec::Cubic, 1), ["V0", "V0^2", "V0^3"]);
    assert_eq!(
        names(FeatureSpec::Paper, 3),
        [
            "V0", "V0^2", "V0^3", "V1", "V1^2", "V1^3", "V2", "V2^2", "V2^3", "V0*V1", "V0*V2",
            "V1*V2"
        ]
    );
    // Every monomial of degree 1 to 3 in three variables: 3 + 6 + 10.
    assert_eq!(
        names(FeatureSpec::Cubic, 3),
        [
            "V0", "V1", "V2", "V0^2", "V0*V1", "V0*V2", "V1^2", "V1*V2", "V2^2", "V0^3", "V0^2*V1",
            "V0^2*V2", "V0*V1^2", "V0*V1*V2", "V0*V2^2", "V1^3", "V1^2*V2", "V1*V2^2", "V2^3"
        ]
    );
}

#[test]
fn named_features_are_refused_without_sensors_and_beyond_the_feature_cap() {
    for spec in [FeatureSpec::Paper, FeatureSpec::Cubic] {
        assert!(spec.resolve_for(0).is_err(), "{spec:?}");
    }
    // 3n + n(n − 1)/2 for "paper": 250 at 20 sensors, 273 at 21; C(n + 3, 3)
    // − 1 for "cubic": 219 at 9, 285 at 10 (MAX_FEATURES is 256).
    assert_eq!(FeatureSpec::Paper.resolve_for(20).unwrap().len(), 250);
    assert!(FeatureSpec::Paper.resolve_for(21).is_err());
    assert_eq!(FeatureSpec::Cubic.resolve_for(9).unwrap().len(), 219);
    assert!(FeatureSpec::Cubic.resolve_for(10).is_err());
    // A request cannot make it allocate: refused before anything is built.
    assert!(FeatureSpec::Cubic.resolve_for(usize::MAX / 8).is_err());
    let long: Vec<String> = (0..=MAX_FEATURES).map(|i| format!("V{}", i % 4)).collect();
    assert_eq!(
        FeatureSet::from_names(&long).unwrap_err().index,
        MAX_FEATURES
    );
    assert!(FeatureSet::from_names(&long[..MAX_FEATURES]).is_ok());
}

#[test]
fn custom_names_are_parsed_and_canonicalised() {
    let set =
        FeatureSet::from_names(&["V1*V0", "V0²", "V1³·V0", "V0*V0", " V3^4 ", "V12"]).unwrap();
    assert_eq!(
        set.names(),
        ["V0*V1", "V0^2", "V0*V1^3", "V0^2", "V3^4", "V12"]
    );
    assert_eq!(set.sensors_needed(), 13);
    // φ at dv = [0.5, -2, 0, 3]: hand-computed.
    let dv = [
        0.5, -2.0, 0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 7.0,
    ];
    let mut out = [0.0; 6];
    set.evaluate_into(&dv, &mut out);
    assert_eq!(out, [-1.0, 0.25, -4.0, 0.25, 81.0, 7.0]);
}

#[test]
fn bad_feature_names_are_rejected_naming_the_entry() {
    for bad in [
        "", "X0", "V", "V0^", "V0^0", "V0**2", "V0*", "V1.5", "V0^10", "v0", "V0^-1",
    ] {
        let err = FeatureSet::from_names(&["V0", bad]).unwrap_err();
        assert_eq!(err.index, 1, "{bad}");
        assert_eq!(err.name, bad);
        assert!(err.to_string().contains(&format!("`{bad}`")), "{err}");
    }
    let empty: [&str; 0] = [];
    assert!(FeatureSet::from_names(&empty).is_err());
}

#[test]
fn feature_spec_wire_forms() {
    let p: FeatureSpec = serde_json::from_str(r#""paper""#).unwrap();
    assert_eq!(p, FeatureSpec::Paper);
    let c: FeatureSpec = serde_json::from_str(r#""cubic""#).unwrap();
    assert_eq!(c, FeatureSpec::Cubic);
    let l: FeatureSpec = serde_json::from_str(r#"["V0","V1^2"]"#).unwrap();
    assert_eq!(l, FeatureSpec::Custom(vec!["V0".into(), "V1^2".into()]));
    assert_eq!(
        serde_json::to_string(&FeatureSpec::Paper).unwrap(),
        r#""paper""#
    );
    let e = serde_json::from_str::<FeatureSpec>(r#""quadratic""#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("quadratic"), "{e}");
    let e = serde_json::from_str::<FeatureSpec>(r#"["V0","W1"]"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`W1`") && e.contains("#1"), "{e}");
    assert!(serde_json::from_str::<FeatureSpec>("3").is_err());
}

#[test]
fn apply_matches_hand_worked_value() {
    let f = FeatureSpec::Paper.resolve_for(2).unwrap();
    let cal = Calibration::new(f, &rows(&A_PAPER), REST.to_vec()).unwrap();
    // dv = [0.1, -0.2]; φ = [0.1, 0.01, 0.001, -0.2, 0.04, -0.008, -0.02].
    let th = cal.apply(&[2.6, 2.2]).unwrap();
    let want = [
        0.03 - 0.0005 + 0.00002 - 0.02 + 0.0016 + 0.00008 - 0.0012,
        0.08 + 0.001 - 0.00006 + 0.08 + 0.002 - 0.00024 + 0.0024,
        0.005 + 0.0001 - 0.00002 - 0.04 - 0.0012 - 0.00016 - 0.0008,
    ];
    for a in 0..3 {
        assert!(
            (th[a] - want[a]).abs() < 1e-15,
            "{a}: {} vs {}",
            th[a],
            want[a]
        );
    }
    assert!(matches!(
        cal.apply(&[2.6]),
        Err(CalibrationError::LengthMismatch { .. })
    ));
    assert!(matches!(
        cal.apply(&[2.6, f64::NAN]),
        Err(CalibrationError::NonFinite { index: 1, .. })
    ));
}

#[test]
fn calibration_serde_round_trip_and_validation() {
    let f = FeatureSpec::Paper.resolve_for(2).unwrap();
    let cal = Calibration::new(f, &rows(&A_PAPER), REST.to_vec()).unwrap();
    let json = serde_json::to_value(&cal).unwrap();
    assert_eq!(json["features"][6], "V0*V1");
    assert_eq!(json["matrix"][1][0], 0.8);
    let back: Calibration = serde_json::from_value(json).unwrap();
    assert_eq!(back, cal);
    let short = r#"{"matrix":[[1],[2]],"features":["V0"],"rest":[0]}"#;
    assert!(serde_json::from_str::<Calibration>(short).is_err());
    let sensor = r#"{"matrix":[[1],[2],[3]],"features":["V1"],"rest":[0]}"#;
    let e = serde_json::from_str::<Calibration>(sensor)
        .unwrap_err()
        .to_string();
    assert!(e.contains("sensor 1"), "{e}");
}

#[test]
fn calibrate_reports_and_keeps_the_range_it_was_fitted_on() {
    // Exact data on a known grid: the range is the grid's extent relative
    // to rest, and the truth's extent per axis.
    let (mut volts, mut truth) = (Vec::new(), Vec::new());
    for i in 0..21 {
        for j in 0..21 {
            let dv = [-0.25 + 0.025 * i as f64, -0.1 + 0.015 * j as f64];
            volts.extend_from_slice(&[REST[0] + dv[0], REST[1] + dv[1]]);
            truth.push(theta_paper(dv));
        }
    }
    let (samples, truth_s) = samples_and_truth(&volts, &truth);
    let mut input = CalibrationInput::new(samples, truth_s);
    input.rest = Some(REST.to_vec());
    let out = calibrate(&input).unwrap();
    let r = out.report.fitted_range.clone().expect("a fitted range");
    let near =
        |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12;
    assert!(near(r.sensor_v[0], [-0.25, 0.25]), "{:?}", r.sensor_v);
    assert!(near(r.sensor_v[1], [-0.1, 0.2]), "{:?}", r.sensor_v);
    for a in 0..3 {
        let lo = truth.iter().map(|t| t[a]).fold(f64::INFINITY, f64::min);
        let hi = truth.iter().map(|t| t[a]).fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(r.angles[a], [lo, hi]);
    }
    assert_eq!(out.calibration.fitted_range(), Some(&r));
    // 0.25 V + 10 % of 0.5 V = 0.3 V: 0.29 in, 0.31 out.
    assert_eq!(
        out.calibration.in_range(&[REST[0] + 0.29, REST[1]]),
        Some(true)
    );
    assert_eq!(
        out.calibration.in_range(&[REST[0] + 0.31, REST[1]]),
        Some(false)
    );
    // The range is part of the calibration's JSON and survives it.
    let json = serde_json::to_value(&out.calibration).unwrap();
    assert_eq!(
        json["fitted_range"]["sensor_v"][0][1]
            .as_f64()
            .map(|x| (x - 0.25).abs() < 1e-12),
        Some(true)
    );
    let back: Calibration = serde_json::from_value(json).unwrap();
    assert_eq!(back, out.calibration);
    // Exact data: every axis spans far more than 10 × its (zero) error and
    // more than 1°.
    assert!(
        out.report.per_axis.iter().all(|a| a.wide_enough),
        "{:?}",
        out.report.per_axis
    );
}

#[test]
fn an_axis_is_wide_enough_at_ten_times_its_rms_error_and_one_degree() {
    let deg = 1f64.to_radians();
    assert!(AxisError::new(0.0, 0.0, 0.001, 1.0 * deg).wide_enough);
    assert!(!AxisError::new(0.0, 0.0, 0.0, 0.99 * deg).wide_enough);
    assert!(AxisError::new(0.0, 0.0, 0.01, 0.1).wide_enough);
    assert!(!AxisError::new(0.0, 0.0, 0.01, 0.099).wide_enough);
    // The issue's distal fit: 0.65°, 1.23°, 0.71° of span.
    let spans = [0.65, 1.23, 0.71]
        .map(|d: f64| AxisError::new(0.0, 0.0, 0.0005, d.to_radians()).wide_enough);
    assert_eq!(spans, [false, true, false]);
}
