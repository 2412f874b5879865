//! The model files checked in under `api/` parse, validate, and are the
//! built-in default; those under `models/` parse and validate (drift check: regenerate with
//! `handd model default > api/default-model.json` and
//! `handd model default --format toml > api/default-model.toml`).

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
            vec![4; 4],
        ),
        (
            "three-link",
            include_str!("../models/three-link.toml"),
            vec![3],
            vec![4],
        ),
    ] {
        let m = HandModel::from_toml(text).unwrap_or_else(|e| panic!("{name}: {e}"));
        let got: Vec<usize> = m.fingers.iter().map(|f| f.links.len()).collect();
        assert_eq!(got, links, "{name}");
        let got: Vec<usize> = m
            .fingers
            .iter()
            .map(|f| f.sensors.iter().map(|s| s.count).sum())
            .collect();
        assert_eq!(got, sensors, "{name}");
    }
}
