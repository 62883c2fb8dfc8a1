//! Road networks from OpenStreetMap extracts: reading the file (`read.rs`) and building the
//! network from its drivable ways (`build.rs`).

mod build;
mod read;

pub use build::{
    DEFAULT_HIGHWAYS, EARTH_RADIUS_M, OsmOptions, OsmReport, Projection, drivable, great_circle_m,
};
pub use read::{Format, OSM_BYTES, OSM_REFERENCES, WayTags, sniff};
