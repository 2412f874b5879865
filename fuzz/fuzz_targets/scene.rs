//! The simulator's scene parser on arbitrary text: `Scene::from_toml` must
//! never panic, and a scene it accepts (validated and normalised) must
//! survive serialise → parse unchanged.
#![no_main]

use handd_core::sim::scene::Scene;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    let text = String::from_utf8_lossy(input);
    if let Ok(scene) = Scene::from_toml(&text) {
        let again = toml::to_string(&scene).expect("a valid scene serialises to TOML");
        assert_eq!(
            Scene::from_toml(&again).as_ref(),
            Ok(&scene),
            "TOML round trip of {again}"
        );
    }
});
