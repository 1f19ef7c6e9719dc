//! Draws a map file as SVG: `cargo run -p viz --example map_svg -- MAP.toml OUT.svg`.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 3 {
        eprintln!("usage: map_svg MAP.toml OUT.svg");
        std::process::exit(2);
    }
    let map = match workspace::Map::from_file(std::path::Path::new(&args[1])) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    let mut canvas = viz::svg::Canvas::new(&map, 800.0);
    canvas.map(&map);
    std::fs::write(&args[2], canvas.finish()).expect("write");
}
