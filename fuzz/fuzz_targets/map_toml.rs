//! TOML maps: any text gives a map or a located error, never a panic; a valid map written
//! back (`Map::to_toml_string`) reads again into the same regions and adjacency.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(map) = workspace::Map::from_toml_str(text, "fuzz.toml") else {
        return;
    };
    let written = map.to_toml_string();
    let again = workspace::Map::from_toml_str(&written, "written.toml")
        .unwrap_or_else(|e| panic!("the written map does not read back: {e}\n{written}"));
    assert_eq!(map.region_names(), again.region_names(), "{written}");
    assert_eq!(map.adjacency(), again.adjacency(), "{written}");
    assert_eq!(map.to_spec(), again.to_spec(), "{written}");
});
