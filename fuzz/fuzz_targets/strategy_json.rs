//! Strategy JSON: any text gives a strategy or an error, never a panic; a strategy written
//! back (`to_json`) reads again into the same strategy, and `to_text` works on it; what
//! is read is well formed (state lengths, node ids, `num_inputs`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(strategy) = gr1::strategy::Strategy::from_json(text) else {
        return;
    };
    // What a strategy read from a file promises its users.
    let n = strategy.nodes.len();
    assert!(strategy.num_inputs <= strategy.variables.len());
    for node in &strategy.nodes {
        assert_eq!(node.state.len(), strategy.variables.len());
        assert!(node.successors.iter().all(|&s| s < n));
    }
    assert!(strategy.initial.iter().all(|&i| i < n));
    let json = strategy.to_json();
    let again = gr1::strategy::Strategy::from_json(&json)
        .unwrap_or_else(|e| panic!("the written strategy does not read back: {e}\n{json}"));
    assert_eq!(strategy, again, "{json}");
    let _ = strategy.to_text();
});
