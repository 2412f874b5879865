//! The hand model parsers on arbitrary text: `HandModel::from_toml` and
//! `from_json` must never panic, and a model either parser accepts (it is
//! validated and normalised) must survive serialise → parse unchanged in
//! both formats.
#![no_main]

use handd_core::estimation::model::HandModel;
use libfuzzer_sys::fuzz_target;

fn round_trips(m: &HandModel) {
    let json = serde_json::to_string(m).expect("a valid model serialises to JSON");
    assert_eq!(
        HandModel::from_json(&json).as_ref(),
        Ok(m),
        "JSON round trip of {json}"
    );
    let toml = toml::to_string(m).expect("a valid model serialises to TOML");
    assert_eq!(
        HandModel::from_toml(&toml).as_ref(),
        Ok(m),
        "TOML round trip of {toml}"
    );
}

fuzz_target!(|input: &[u8]| {
    let text = String::from_utf8_lossy(input);
    if let Ok(m) = HandModel::from_toml(&text) {
        round_trips(&m);
    }
    if let Ok(m) = HandModel::from_json(&text) {
        round_trips(&m);
    }
});
