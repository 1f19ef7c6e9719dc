//! `.slugsin`: any bytes give a spec or a located error, never a panic; a spec round-trips.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = gr1::error::decode_utf8("fuzz.slugsin", data) else {
        return;
    };
    if let Ok(spec) = gr1::parse::slugsin::parse_str("fuzz.slugsin", &text) {
        dynabs_fuzz::check_round_trips(&spec);
    }
});
