//! The model files checked in under `api/` parse, validate, and are the
//! built-in default (drift check: regenerate with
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
