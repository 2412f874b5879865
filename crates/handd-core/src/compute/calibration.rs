//! `POST /v1/compute/calibration`: fit eq. 1–2 to an uploaded recording of
//! sensor voltages and tracker truth (see [`crate::estimation::calibration`]).

use serde::Serialize;

use super::ComputeError;
use crate::estimation::calibration::{
    Calibration, CalibrationError, CalibrationInput, CalibrationReport, calibrate,
};

/// The answer: the calibration report (its fixed API keys and extras) at the
/// top level and, beside it, the fitted calibration
/// (`{matrix, features, rest}`) ready to store.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationAnswer {
    #[serde(flatten)]
    pub report: CalibrationReport,
    pub calibration: Calibration,
}

/// Reads a request body. The optional `model` every compute request may
/// carry plays no part in a calibration fit; it is accepted and ignored.
pub fn calibration_request(mut body: serde_json::Value) -> Result<CalibrationInput, ComputeError> {
    if let Some(obj) = body.as_object_mut() {
        obj.remove("model");
    }
    serde_path_to_error::deserialize(body).map_err(|e| {
        let path = e.path().to_string();
        ComputeError::invalid(format!("{path}: {}", e.into_inner()))
    })
}

pub fn calibration(req: &CalibrationInput) -> Result<CalibrationAnswer, ComputeError> {
    let out = calibrate(req).map_err(|e| match e {
        CalibrationError::SolveFailed { .. }
        | CalibrationError::SyncFailed { .. }
        | CalibrationError::NoExcitation => ComputeError::unsolvable(e.to_string()),
        _ => ComputeError::invalid(e.to_string()),
    })?;
    Ok(CalibrationAnswer {
        report: out.report,
        calibration: out.calibration,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two sensors whose voltages are known linear-plus-cubic functions of
    /// two deflection axes; the JSON request recovers the generating matrix.
    #[test]
    fn recovers_a_known_matrix_from_json() {
        let a = [
            [0.5, 0.1, -0.2, 0.3, 0.0, 0.05, 0.02],
            [-0.4, 0.2, 0.1, 0.6, -0.1, 0.0, 0.03],
            [0.05, 0.0, 0.0, -0.02, 0.01, 0.0, 0.0],
        ];
        let mut samples = Vec::new();
        let mut truth = Vec::new();
        for k in 0..400 {
            let t = k as f64 * 0.01;
            let (v0, v1) = (0.3 * (1.3 * t).sin(), 0.25 * (0.7 * t + 1.0).cos());
            let f = [
                v0,
                v0 * v0,
                v0 * v0 * v0,
                v1,
                v1 * v1,
                v1 * v1 * v1,
                v0 * v1,
            ];
            let th: Vec<f64> = a
                .iter()
                .map(|row| row.iter().zip(&f).map(|(x, y)| x * y).sum())
                .collect();
            samples.push(serde_json::json!({"t": t, "v": [2.5 + v0, 2.5 + v1]}));
            truth.push(serde_json::json!({"t": t, "angles": th}));
        }
        let body = serde_json::json!({
            "samples": samples, "truth": truth, "rest": [2.5, 2.5], "features": "paper",
        });
        let req: CalibrationInput = serde_json::from_value(body).unwrap();
        let ans = calibration(&req).unwrap();
        for (row, want) in ans.report.matrix.iter().zip(&a) {
            for (x, y) in row.iter().zip(want) {
                assert!((x - y).abs() < 1e-9, "{x} vs {y}");
            }
        }
        let json = serde_json::to_value(&ans).unwrap();
        for key in [
            "matrix",
            "features",
            "time_offset_s",
            "condition_number",
            "per_axis",
            "n_samples",
        ] {
            assert!(json.get(key).is_some(), "missing {key}");
        }
        assert_eq!(json["features"][6], "V0*V1");
    }

    #[test]
    fn too_few_samples_is_a_bad_request() {
        let req: CalibrationInput = serde_json::from_str(
            r#"{"samples":[{"t":0,"v":[2.5,2.5]}],"truth":[{"t":0,"angles":[0,0,0]}]}"#,
        )
        .unwrap();
        assert_eq!(calibration(&req).unwrap_err().code, "invalid_request");
    }
}
