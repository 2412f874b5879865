//! The daemon's configuration file on arbitrary text: parsing it and
//! settling it (the checks the daemon makes before it starts) must never
//! panic, and a settled configuration must satisfy those checks.
#![no_main]

use handd_core::config::{Config, FileConfig, Overrides, Source};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|input: &[u8]| {
    let text = String::from_utf8_lossy(input);
    let Ok(file) = FileConfig::parse(&text, "fuzz.toml") else {
        return;
    };
    let Ok(c) = Config::settle(Overrides::default(), file.clone()) else {
        return;
    };
    assert!(c.listen.ip().is_loopback() || c.token.is_some());
    if let Some(t) = &c.token {
        assert!(t.len() >= 16 && !t.chars().any(char::is_whitespace));
    }
    assert!(c.default_lease_s.is_finite() && c.default_lease_s > 0.0);
    assert!(c.scene.is_none() || c.source == Source::Sim);
    assert_eq!(c.seed, file.seed.unwrap_or(1));
});
