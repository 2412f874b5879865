//! The model files checked in under `api/` parse, validate, and are the
//! built-in default (drift check: regenerate with
//! `handd model default > api/default-model.json` and
//! `handd model default --format toml > api/default-model.toml`); those
//! under `models/` parse and validate, with the links and sensors their
//! headers describe.

use handd::estimation::model::HandModel;

#[test]
fn checked_in_json_model_is_the_default() {
    let text = include_str!("../api/default-model.json");
    assert_eq!(
        HandModel::from_json(text).unwrap(),
        HandModel::default_sdm()
    );
}

#[test]
fn checked_in_toml_model_is_the_default() {
    let text = include_str!("../api/default-model.toml");
    assert_eq!(
        HandModel::from_toml(text).unwrap(),
        HandModel::default_sdm()
    );
}

#[test]
fn the_models_beside_the_default_parse_and_validate() {
    for (name, text, links, sensors) in [
        (
            "paper-finger",
            include_str!("../models/paper-finger.toml"),
            vec![2; 4],
            vec![vec![2, 2]; 4],
        ),
        (
            "three-link",
            include_str!("../models/three-link.toml"),
            vec![3],
            vec![vec![2, 1, 1]],
        ),
    ] {
        let m = HandModel::from_toml(text).unwrap_or_else(|e| panic!("{name}: {e}"));
        let got: Vec<usize> = m.fingers.iter().map(|f| f.links.len()).collect();
        assert_eq!(got, links, "{name}");
        // Sensors per joint, in joint order.
        let got: Vec<Vec<usize>> = m
            .fingers
            .iter()
            .map(|f| (0..f.links.len()).map(|j| f.sensor_count(j)).collect())
            .collect();
        assert_eq!(got, sensors, "{name}");
    }
}
