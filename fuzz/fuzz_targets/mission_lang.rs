//! The mission language over a fixed abstraction (the paper's three regions): any text gives
//! a mission or a located error, never a panic; a mission encodes into a GR(1) spec that
//! round-trips through the writers.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn abstraction() -> &'static abstraction::ControlledAbstraction {
    static ABS: OnceLock<abstraction::ControlledAbstraction> = OnceLock::new();
    ABS.get_or_init(|| {
        abstraction::ControlledAbstraction::topology(["r1", "r2", "r3"], &[(0, 1), (0, 2), (1, 2)])
            .expect("the three-region topology")
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let abs = abstraction();
    let Ok(mission) = abstraction::MissionSpec::parse("fuzz.spec", text, abs) else {
        return;
    };
    let spec = abs
        .encode(&mission)
        .unwrap_or_else(|e| panic!("a parsed mission does not encode: {e}"));
    dynabs_fuzz::check_round_trips(&spec);
});
