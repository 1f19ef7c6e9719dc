//! Workspace maps for dynabs: regions and obstacles as polygons, their adjacency (the topology
//! graph), map files and the geometric queries the funnel layer needs.
//!
//! This crate knows nothing about GR(1) or dynamics. Coordinates are meters.
//!
//! - [`map`]: [`Map`], [`Region`], [`Obstacle`] and the validation of a [`MapSpec`];
//! - [`io`]: the TOML map format, LTLMoP `.regions` and `map-facts.json` import;
//! - [`adjacency`]: [`Map::adjacency`], [`Map::neighbors`], [`Map::transition_faces`];
//! - [`query`]: [`Map::region_containing`], [`AllowedSet`] (point / convex polygon / ellipse
//!   inside a union of regions minus obstacles), [`Map::regions_touched_by_ellipse`].
//!
//! ```
//! use workspace::{Map, Ellipse};
//! let map = Map::from_toml_str(r#"
//! [[regions]]
//! name = "hall"
//! points = [[0, 0], [4, 0], [4, 2], [0, 2]]
//! [[regions]]
//! name = "room"
//! points = [[4, 0], [6, 0], [6, 2], [4, 2]]
//! [[obstacles]]
//! name = "pillar"
//! points = [[1, 0.8], [1.4, 0.8], [1.4, 1.2], [1, 1.2]]
//! "#, "example.toml").unwrap();
//! assert_eq!(map.adjacency_names(), vec![("hall", "room")]);
//! let hall = map.region_set(&["hall"]).unwrap();
//! let small = Ellipse::new([3.0, 1.0], [[16.0, 0.0], [0.0, 16.0]]).unwrap(); // radius 0.25
//! assert!(map.allowed(&hall).contains_ellipse(&small));
//! let on_pillar = Ellipse::new([1.2, 1.4], [[16.0, 0.0], [0.0, 16.0]]).unwrap();
//! assert!(!map.allowed(&hall).contains_ellipse(&on_pillar));
//! ```

pub mod adjacency;
pub mod error;
mod geom;
pub mod io;
pub mod map;
pub mod query;

pub use adjacency::Segment;
pub use error::{MapError, MapErrorKind, QueryError};
pub use geo;
pub use io::{ltlmop_to_toml, parse_ltlmop, parse_toml};
pub use map::{Map, MapSpec, Obstacle, PolygonSpec, Region};
pub use query::{AllowedSet, ConvexPolygon, Ellipse, RegionSet};
