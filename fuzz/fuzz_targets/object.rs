//! Any bytes as an object model: the part before the first NUL is the TOML, the rest its OBJ
//! mesh (`mesh = "part.obj"` in the seeds). A model, or an `ObjectError` naming the file.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (toml, mesh) = match data.iter().position(|&b| b == 0) {
        Some(k) => (&data[..k], &data[k + 1..]),
        None => (data, &[][..]),
    };
    let dir = std::env::temp_dir().join(format!("ffhand_fuzz_object_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("part.toml"), toml).unwrap();
    std::fs::write(dir.join("part.obj"), mesh).unwrap();
    if let Err(e) = ffgrasp::ObjectModel::load(dir.join("part.toml")) {
        assert!(e.to_string().contains("part.toml"), "{e}");
    }
});
