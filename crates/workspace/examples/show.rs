fn main() {
    let p = std::env::args().nth(1).unwrap();
    match workspace::Map::from_file(&p) {
        Ok(m) => {
            println!("tol {}", m.tolerance());
            println!("adj {:?}", m.adjacency_names());
            let g: Vec<_> = m
                .geometric_adjacency()
                .iter()
                .map(|&(i, j)| (m.regions()[i].name.clone(), m.regions()[j].name.clone()))
                .collect();
            println!("geo {:?}", g);
            for (i, j) in m.adjacency() {
                println!("face {} {}: {:?}", i, j, m.transition_faces(i, j));
            }
        }
        Err(e) => println!("{e}"),
    }
}
