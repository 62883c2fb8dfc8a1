//! The commands, one file each (`dol <command>`).

pub mod ablation;
pub mod bench;
pub mod energy;
pub mod evaluate;
pub mod example;
pub mod fit;
pub mod generate;
pub mod import_osm;
pub mod reproduce;
pub mod simulate;
pub mod sweep;
pub mod train;
