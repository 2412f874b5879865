//! Hall sensor calibration (eq. 1–2). Being written.
