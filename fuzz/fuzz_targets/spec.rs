//! Fuzz target: the descriptor spec language and its TOML form on arbitrary text; a parsed spec
//! must survive the TOML round trip.
#![no_main]

use modlat_descriptors::DescriptorSpec;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(spec) = DescriptorSpec::parse(text) {
        let _ = spec.n_columns();
        if let Ok(toml) = spec.to_toml() {
            assert!(DescriptorSpec::from_toml(&toml).is_ok(), "TOML round trip of {text:?} fails: {toml}");
        }
    }
    let _ = DescriptorSpec::from_toml(text);
});
