//! `.structuredslugs`: any text gives a spec or a located error, never a panic; a spec
//! round-trips through both writers.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = gr1::error::decode_utf8("fuzz.structuredslugs", data) else {
        return;
    };
    if let Ok(spec) = gr1::parse::structured::parse_str("fuzz.structuredslugs", &text) {
        dynabs_fuzz::check_round_trips(&spec);
    }
});
