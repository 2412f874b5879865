//! Fits the paper's calibration (eq. 1–2) to a raw data file and times the
//! fit, for comparison with numpy (`scripts/calibration_vs_numpy.py`).
//!
//! Usage: `calibration_fit <file> [repetitions]` (default 5 repetitions).
//!
//! File format: raw little-endian IEEE-754 f64, no header, N rows of 5
//! values, row-major: `V0, V1, θx, θy, θz` (volts, radians). Rest voltages are
//! taken as 0, so the features are the voltages themselves.
//!
//! Only the fit (features + normal equations + solve) is timed; reading the
//! file and splitting the columns are not. Prints one JSON object:
//! `{"matrix": [[..7], [..7], [..7]], "seconds": <fastest repetition>,
//! "n": N, "method": .., "condition_number": .., "repetitions": R}`.

use std::time::Instant;

use anyhow::{Context, bail};
use handd::estimation::calibration::{FeatureSpec, fit};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .context("usage: calibration_fit <file> [repetitions]")?;
    let reps: usize = match args.next() {
        Some(r) => r
            .parse()
            .context("repetitions must be a positive integer")?,
        None => 5,
    };
    let bytes = std::fs::read(&path).with_context(|| format!("reading {path}"))?;
    if bytes.len() % 40 != 0 || bytes.is_empty() {
        bail!(
            "{path}: {} bytes is not a whole number of 5×f64 rows",
            bytes.len()
        );
    }
    let values: Vec<f64> = bytes
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
        .collect();
    let n = values.len() / 5;
    let mut volts = Vec::with_capacity(2 * n);
    let mut truth = Vec::with_capacity(n);
    for row in values.chunks_exact(5) {
        volts.extend_from_slice(&row[..2]);
        truth.push([row[2], row[3], row[4]]);
    }
    let rest = [0.0, 0.0];
    let features = FeatureSpec::Paper.resolve_for(2)?;
    let mut best = f64::INFINITY;
    let mut result = None;
    for _ in 0..reps.max(1) {
        let start = Instant::now();
        let f = fit(&features, &rest, &volts, &truth)?;
        best = best.min(start.elapsed().as_secs_f64());
        result = Some(f);
    }
    let f = result.context("no repetition ran")?;
    let out = serde_json::json!({
        "matrix": f.calibration.matrix_rows(),
        "seconds": best,
        "n": n,
        "method": f.method,
        "condition_number": f.condition_number,
        "repetitions": reps.max(1),
    });
    println!("{out}");
    Ok(())
}
