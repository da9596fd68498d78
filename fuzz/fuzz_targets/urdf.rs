//! Any text as the hand's URDF: a hand model, or a `ModelError` with a message.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Err(e) = ffkin::HandModel::from_urdf_str(&text) {
        assert!(!e.to_string().is_empty());
    }
});
