//! Any bytes as the simulator's configuration and as a scenario: loaded, or a `ConfigError`
//! naming the file.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("ffhand_fuzz_sim_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ffsim.toml");
    std::fs::write(&path, data).unwrap();
    if let Err(e) = ffsim::config::SimConfig::load(&path) {
        assert!(e.to_string().contains("ffsim.toml"), "{e}");
    }
    let text = String::from_utf8_lossy(data);
    if let Err(e) = ffsim::scenario::Scenario::parse(&text, "scenario.toml") {
        assert!(e.to_string().contains("scenario.toml"), "{e}");
    }
});
