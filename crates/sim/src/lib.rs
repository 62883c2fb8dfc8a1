//! # dol-sim: the mobile-charging world
//!
//! The simulator that every number of the project is measured by. UGVs drive closed
//! tours on a road network from a depot; UAVs fly persistent-monitoring circles, their batteries
//! draining at a wind-dependent rate; when a UAV's state of charge reaches 30 % it flies to the
//! nearest road vertex and lands. A UAV is recharged by a selection of tours if its landing vertex
//! is on one of them (coverage mode, the paper's) or if a UGV reaches it in time (timed mode).
//! Knows nothing of learning.
//!
//! ## The rooms
//! - [`road`]: the default 11 × 11 grid with 70 nodes removed, a user's network from CSV, shortest
//!   paths, nearest vertices;
//! - [`partition`]: METIS k-way partitioning into the parts `W_i`, with edge cut, balance and
//!   contiguity;
//! - [`tsp`]: Held–Karp (exact up to 12 stops) and 2-opt + Or-opt;
//! - [`world`]: the static world — network, partition, candidate tours and their count vectors;
//! - [`energy`]: the Sorbelli et al. (2020) model and the authors' polynomial model;
//! - [`uav`]: contexts (task circles, wind) and one UAV's flight to its landing;
//! - [`montecarlo`]: rollouts and the recharge table that scores any selection in microseconds;
//! - [`config`]: the TOML configuration with documented defaults.
//!
//! ## Example
//! ```
//! use dol_sim::{Context, RechargeTable, World, WorldConfig, simulate};
//! use rand::SeedableRng;
//!
//! let world = World::new(&WorldConfig::default())?;
//! assert_eq!(world.road().n_vertices(), 121 - 70);
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! let context = Context::sample(&world, &mut rng);
//! let rollouts = simulate(&world, &context, 20, 7, 0)?;
//! let table = RechargeTable::new(&world, &rollouts, world.config().recharge.mode, 3600.0);
//! let expected = table.expected(&[0, 1, 2]);
//! assert!((0.0..=10.0).contains(&expected));
//! # Ok::<(), dol_sim::SimError>(())
//! ```

pub mod config;
pub mod energy;
mod error;
pub mod montecarlo;
pub mod partition;
pub mod road;
pub mod tsp;
pub mod uav;
pub mod world;

pub use config::{EnergyModelKind, RechargeMode, WorldConfig};
pub use energy::{EnergyModel, Polynomial, Sorbelli};
pub use error::{Result, SimError};
pub use montecarlo::{RechargeTable, Rollouts, next_arrival, rollout_rng, simulate};
pub use partition::Partition;
pub use road::{RoadNetwork, ShortestPaths};
pub use uav::{Circle, Context, Fate, Landing, Wind};
pub use world::{Tour, World};
