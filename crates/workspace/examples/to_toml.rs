//! Convert an LTLMoP `.regions` / `map-facts.json` map to the dynabs TOML map format.
//!
//! `cargo run -p workspace --example to_toml -- INPUT [METERS_PER_UNIT] > map.toml`

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(input) = args.first() else {
        eprintln!("usage: to_toml INPUT [METERS_PER_UNIT]");
        std::process::exit(2);
    };
    let scale = match args.get(1).map(|s| s.parse::<f64>()) {
        None => None,
        Some(Ok(s)) => Some(s),
        Some(Err(e)) => {
            eprintln!("bad scale: {e}");
            std::process::exit(2);
        }
    };
    let text = match std::fs::read_to_string(input) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{input}: {e}");
            std::process::exit(1);
        }
    };
    match workspace::ltlmop_to_toml(&text, input, scale) {
        Ok(t) => print!("{t}"),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
}
