//! The crate's one error type.

use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong building a world or reading a user's files. Every message names the
/// file, line or config field and the reason.
#[derive(Debug, Error)]
pub enum SimError {
    /// A file could not be read.
    #[error("cannot read {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Work or memory past a documented limit.
    #[error("{reason}")]
    TooLarge {
        /// What would be too large, with the estimate and the limit.
        reason: String,
    },
    /// An OpenStreetMap file that cannot be read as a road network.
    #[error("{path}: {reason}")]
    Osm {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A CSV file lacks a required column.
    #[error("{path}: missing column `{column}` (the header must name {expected})")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column.
        column: &'static str,
        /// The columns the file must have.
        expected: &'static str,
    },
    /// A CSV record could not be parsed.
    #[error("{path}, line {line}: {reason}")]
    Record {
        /// The file.
        path: PathBuf,
        /// 1-based line number (the header is line 1).
        line: u64,
        /// What is wrong.
        reason: String,
    },
    /// An edge names a node that the nodes file does not have.
    #[error("{path}, line {line}: edge refers to unknown node {node}")]
    UnknownNode {
        /// The edges file.
        path: PathBuf,
        /// Line of the edge.
        line: u64,
        /// The missing node id.
        node: i64,
    },
    /// A coordinate or length is NaN or infinite.
    #[error("{path}, line {line}: `{field}` is not a finite number")]
    NotFinite {
        /// The file.
        path: PathBuf,
        /// Line of the record.
        line: u64,
        /// The field.
        field: &'static str,
    },
    /// The same edge is listed twice.
    #[error("{path}, line {line}: duplicate edge {from}–{to}")]
    DuplicateEdge {
        /// The edges file.
        path: PathBuf,
        /// Line of the second occurrence.
        line: u64,
        /// One end.
        from: i64,
        /// The other end.
        to: i64,
    },
    /// An edge from a node to itself.
    #[error("{path}, line {line}: self-loop at node {node}")]
    SelfLoop {
        /// The edges file.
        path: PathBuf,
        /// Line of the edge.
        line: u64,
        /// The node.
        node: i64,
    },
    /// The same node id is listed twice.
    #[error("{path}, line {line}: duplicate node id {node}")]
    DuplicateNode {
        /// The nodes file.
        path: PathBuf,
        /// Line of the second occurrence.
        line: u64,
        /// The id.
        node: i64,
    },
    /// A coordinate or length outside its range (see [`limits`](crate::config::limits)).
    #[error("{path}, line {line}: `{field}` = {value} must lie in [{lo}, {hi}]")]
    OutOfRange {
        /// The file.
        path: PathBuf,
        /// Line of the record.
        line: u64,
        /// The field.
        field: &'static str,
        /// The value given.
        value: f64,
        /// Smallest allowed.
        lo: f64,
        /// Largest allowed.
        hi: f64,
    },
    /// A CSV file with a header but no records.
    #[error("{path}: no rows after the header")]
    NoRows {
        /// The file.
        path: PathBuf,
    },
    /// A CSV file with more records than a network may have.
    #[error("{path}: more than {max} rows")]
    TooManyRows {
        /// The file.
        path: PathBuf,
        /// The most allowed.
        max: usize,
    },
    /// An edge length that is not positive.
    #[error("{path}, line {line}: edge length {length_m} m must be > 0")]
    BadLength {
        /// The edges file.
        path: PathBuf,
        /// Line of the edge.
        line: u64,
        /// The length given.
        length_m: f64,
    },
    /// The road network is not connected.
    #[error(
        "road network is disconnected: {components} components (node {example} is not reachable from the depot)"
    )]
    Disconnected {
        /// Number of connected components.
        components: usize,
        /// A node id not reachable from the depot.
        example: i64,
    },
    /// The depot node is not in the network.
    #[error("depot node {depot} (road.depot_id, or --depot) is not in the road network")]
    MissingDepot {
        /// The depot id asked for.
        depot: i64,
    },
    /// The network has too few nodes or no edges.
    #[error("road network is empty or too small: {reason}")]
    TooSmall {
        /// What is missing.
        reason: String,
    },
    /// A unit of work numbered past its random stream's field.
    #[error("{0}")]
    Stream(#[from] dol_streams::StreamError),
    /// The physics gave a non-finite or non-positive quantity.
    #[error("simulation: {0}")]
    Physics(String),
    /// A config field has an invalid value.
    #[error("config field `{field}`: {reason}")]
    Config {
        /// The field, with its table, e.g. `uav.radius_min_m`.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// The config file is not valid TOML for this schema (unknown fields included).
    #[error("config {path}: {reason}")]
    ConfigParse {
        /// The file (or `<string>`).
        path: PathBuf,
        /// The parser's message.
        reason: String,
    },
    /// The graph partitioner failed.
    #[error("graph partitioning failed: {reason}")]
    Partition {
        /// METIS's message.
        reason: String,
    },
}

/// `Result` with this crate's [`SimError`].
pub type Result<T, E = SimError> = std::result::Result<T, E>;

/// A config error for `field`.
pub(crate) fn config_err(field: &str, reason: impl Into<String>) -> SimError {
    SimError::Config {
        field: field.to_string(),
        reason: reason.into(),
    }
}
