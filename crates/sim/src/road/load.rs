//! A user's road network from two CSV files.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::Deserialize;
use serde::de::DeserializeOwned;

use super::{RoadNetwork, distance};
use crate::config::limits::{COORDINATE_M, CSV_BYTES, EDGE_LENGTH_M, EDGES, VERTICES};
use crate::error::{Result, SimError};

impl RoadNetwork {
    /// Loads a network from a nodes CSV (`id,x_m,y_m`) and an edges CSV
    /// (`from,to[,length_m[,shape]]`; the length defaults to the Euclidean distance; the shape,
    /// for drawing, is the street's points between its ends as `x y` pairs separated by `;`, from
    /// `from` to `to`, as `dol import-osm` writes them). Columns are found by header name, in
    /// any order; extra columns are ignored.
    ///
    /// # Errors
    /// A distinct [`SimError`] for each fault, naming the file and line: missing column,
    /// unparsable or non-finite value, duplicate node, unknown node in an edge, self-loop,
    /// duplicate edge, non-positive length, a coordinate or length out of its
    /// [`limits`](crate::config::limits), no rows, missing depot, disconnected network.
    pub fn from_csv(nodes: &Path, edges: &Path, depot_id: i64) -> Result<Self> {
        let Nodes { ids, xy, index } = read_nodes(nodes)?;
        let (list, shapes) = read_edges(edges, &index, &xy)?;
        let depot = *index
            .get(&depot_id)
            .ok_or(SimError::MissingDepot { depot: depot_id })?;
        let shapes = if shapes.iter().any(|s| !s.is_empty()) {
            shapes
        } else {
            Vec::new()
        };
        Self::new_with_shapes(ids, xy, list, shapes, depot)
    }
}

/// The nodes of a network's CSV: their ids, coordinates, and the row of each id.
struct Nodes {
    ids: Vec<i64>,
    xy: Vec<[f64; 2]>,
    index: BTreeMap<i64, usize>,
}

/// A row of the nodes file; columns are matched by header name, extra ones ignored.
#[derive(Deserialize)]
struct NodeRow {
    id: i64,
    x_m: f64,
    y_m: f64,
}

/// A row of the edges file; an empty or missing `length_m` is the Euclidean distance.
#[derive(Deserialize)]
struct EdgeRow {
    from: i64,
    to: i64,
    #[serde(default)]
    length_m: Option<f64>,
    #[serde(default)]
    shape: Option<String>,
}

/// The nodes file (`id,x_m,y_m`): every row checked, its line named in each error.
fn read_nodes(nodes: &Path) -> Result<Nodes> {
    let mut reader = open_csv(nodes)?;
    let header = headers(&mut reader, nodes)?;
    for name in ["id", "x_m", "y_m"] {
        column(&header, nodes, name, "id, x_m, y_m")?;
    }
    let mut ids = Vec::new();
    let mut xy = Vec::new();
    let mut index: BTreeMap<i64, usize> = BTreeMap::new();
    let tail = tail_of(nodes)?;
    let mut buffer = csv::StringRecord::new();
    while let Some(line) = next_record(&mut reader, &mut buffer, nodes, tail)? {
        let NodeRow { id, x_m: x, y_m: y } = row_of(&buffer, &header, nodes, line)?;
        for (v, field) in [(x, "x_m"), (y, "y_m")] {
            if !v.is_finite() {
                return Err(SimError::NotFinite {
                    path: nodes.to_path_buf(),
                    line,
                    field,
                });
            }
            if v.abs() > COORDINATE_M {
                return Err(SimError::OutOfRange {
                    path: nodes.to_path_buf(),
                    line,
                    field,
                    value: v,
                    lo: -COORDINATE_M,
                    hi: COORDINATE_M,
                });
            }
        }
        if ids.len() == VERTICES {
            return Err(SimError::TooManyRows {
                path: nodes.to_path_buf(),
                max: VERTICES,
            });
        }
        if index.insert(id, ids.len()).is_some() {
            return Err(SimError::DuplicateNode {
                path: nodes.to_path_buf(),
                line,
                node: id,
            });
        }
        ids.push(id);
        xy.push([x, y]);
    }
    if ids.is_empty() {
        return Err(SimError::NoRows {
            path: nodes.to_path_buf(),
        });
    }
    Ok(Nodes { ids, xy, index })
}

/// The edges file (`from,to[,length_m]`) over the nodes `index` (their coordinates `xy` give a
/// missing length): every row checked, its line named in each error.
fn read_edges(edges: &Path, index: &BTreeMap<i64, usize>, xy: &[[f64; 2]]) -> Result<Edges> {
    let mut reader = open_csv(edges)?;
    let header = headers(&mut reader, edges)?;
    for name in ["from", "to"] {
        column(&header, edges, name, "from, to and optionally length_m")?;
    }
    let mut seen = BTreeSet::new();
    let mut list = Vec::new();
    let mut shapes = Vec::new();
    let tail = tail_of(edges)?;
    let mut buffer = csv::StringRecord::new();
    while let Some(line) = next_record(&mut reader, &mut buffer, edges, tail)? {
        let EdgeRow {
            from,
            to,
            length_m,
            shape,
        } = row_of(&buffer, &header, edges, line)?;
        let lookup = |node: i64| {
            index.get(&node).copied().ok_or(SimError::UnknownNode {
                path: edges.to_path_buf(),
                line,
                node,
            })
        };
        let (a, b) = (lookup(from)?, lookup(to)?);
        if a == b {
            return Err(SimError::SelfLoop {
                path: edges.to_path_buf(),
                line,
                node: from,
            });
        }
        if !seen.insert((a.min(b), a.max(b))) {
            return Err(SimError::DuplicateEdge {
                path: edges.to_path_buf(),
                line,
                from,
                to,
            });
        }
        let length_m = length_m.unwrap_or_else(|| distance(xy[a], xy[b]));
        if !length_m.is_finite() {
            return Err(SimError::NotFinite {
                path: edges.to_path_buf(),
                line,
                field: "length_m",
            });
        }
        if length_m <= 0.0 {
            return Err(SimError::BadLength {
                path: edges.to_path_buf(),
                line,
                length_m,
            });
        }
        let (lo, hi) = EDGE_LENGTH_M;
        if !(lo..=hi).contains(&length_m) {
            return Err(SimError::OutOfRange {
                path: edges.to_path_buf(),
                line,
                field: "length_m",
                value: length_m,
                lo,
                hi,
            });
        }
        if list.len() == EDGES {
            return Err(SimError::TooManyRows {
                path: edges.to_path_buf(),
                max: EDGES,
            });
        }
        list.push((a, b, length_m));
        shapes.push(parse_shape(shape.as_deref().unwrap_or(""), edges, line)?);
    }
    if list.is_empty() {
        return Err(SimError::NoRows {
            path: edges.to_path_buf(),
        });
    }
    Ok((list, shapes))
}

/// The edges of a file and the shape of each (empty where it has none).
type Edges = (Vec<(usize, usize, f64)>, Vec<Vec<[f64; 2]>>);

/// A `shape` field: `x y` pairs separated by `;` (empty: a straight edge).
fn parse_shape(text: &str, path: &Path, line: u64) -> Result<Vec<[f64; 2]>> {
    let mut points = Vec::new();
    for (k, pair) in text
        .split(';')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .enumerate()
    {
        let mut parts = pair.split_whitespace().map(str::parse::<f64>);
        let point = match (parts.next(), parts.next(), parts.next()) {
            (Some(Ok(x)), Some(Ok(y)), None) => [x, y],
            _ => {
                return Err(record_err(
                    path,
                    line,
                    format!(
                        "`shape` point {} = {pair:?} is not two numbers `x y` (a shape is `x y` pairs separated by `;`)",
                        k + 1
                    ),
                ));
            }
        };
        if point
            .iter()
            .any(|v| !v.is_finite() || v.abs() > COORDINATE_M)
        {
            return Err(SimError::OutOfRange {
                path: path.to_path_buf(),
                line,
                field: "shape",
                value: if point[0].is_finite() && point[0].abs() <= COORDINATE_M {
                    point[1]
                } else {
                    point[0]
                },
                lo: -COORDINATE_M,
                hi: COORDINATE_M,
            });
        }
        points.push(point);
    }
    Ok(points)
}

/// The position of the column `name` in `header`, or an error naming the file and the columns
/// it must have.
fn column(
    header: &csv::StringRecord,
    path: &Path,
    name: &'static str,
    expected: &'static str,
) -> Result<usize> {
    header
        .iter()
        .position(|h| h == name)
        .ok_or(SimError::MissingColumn {
            path: path.to_path_buf(),
            column: name,
            expected,
        })
}

/// Opens a road CSV: a regular file (a FIFO would block, a device never end) of at most
/// [`CSV_BYTES`].
fn open_csv(path: &Path) -> Result<csv::Reader<std::fs::File>> {
    let io = |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(io(std::io::Error::other(
            "not a regular file (a FIFO, a device or a folder)",
        )));
    }
    if meta.len() > CSV_BYTES {
        return Err(io(std::io::Error::other(format!(
            "{} bytes, more than the {CSV_BYTES} a road network of at most {VERTICES} vertices and {EDGES} edges needs",
            meta.len()
        ))));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    Ok(csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(file))
}

/// The header row (trimmed, as every field is).
fn headers(reader: &mut csv::Reader<std::fs::File>, path: &Path) -> Result<csv::StringRecord> {
    reader
        .headers()
        .cloned()
        .map_err(|e| record_err(path, 1, e.to_string()))
}

/// A file's length and whether its last byte is a newline: what [`next_record`] needs to tell
/// the line a record is on.
fn tail_of(path: &Path) -> Result<(u64, bool)> {
    use std::io::{Read as _, Seek as _};
    let io = |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    if len == 0 {
        return Ok((0, true));
    }
    file.seek(std::io::SeekFrom::Start(len - 1)).map_err(io)?;
    let mut last = [0u8];
    file.read_exact(&mut last).map_err(io)?;
    Ok((len, last[0] == b'\n'))
}

/// Reads the next record into `buffer` and returns the line it is on (1-based, as an editor
/// counts them: the blank lines the reader skips before a record count too), or `None` at the
/// end. The reader's position after a record is the start of the next line, so the record's is
/// the one before, unless the file ends without a newline right there.
fn next_record(
    reader: &mut csv::Reader<std::fs::File>,
    buffer: &mut csv::StringRecord,
    path: &Path,
    (len, newline_at_end): (u64, bool),
) -> Result<Option<u64>> {
    let before = reader.position().line();
    let read = reader.read_record(buffer);
    let after = reader.position();
    let line = if after.byte() == len && !newline_at_end {
        after.line()
    } else {
        after.line().saturating_sub(1).max(before)
    };
    match read {
        Ok(true) => Ok(Some(line)),
        Ok(false) => Ok(None),
        Err(e) => Err(record_err(path, line, e.to_string())),
    }
}

fn record_err(path: &Path, line: u64, reason: String) -> SimError {
    SimError::Record {
        path: path.to_path_buf(),
        line,
        reason,
    }
}

/// The record on `line` as a row `T`, its columns found by `header`; a value that does not
/// parse is an error naming its column and the value.
fn row_of<T: DeserializeOwned>(
    record: &csv::StringRecord,
    header: &csv::StringRecord,
    path: &Path,
    line: u64,
) -> Result<T> {
    record.deserialize(Some(header)).map_err(|e| {
        let at = match e.kind() {
            csv::ErrorKind::Deserialize { err, .. } => err.field(),
            _ => None,
        }
        .and_then(|c| usize::try_from(c).ok());
        match at.and_then(|c| Some((header.get(c)?, record.get(c)?))) {
            // A node id is a whole number of 64 bits: one with more is out of range, not junk.
            Some((field, raw))
                if ["id", "from", "to"].contains(&field)
                    && !raw.is_empty()
                    && raw
                        .trim_start_matches('-')
                        .bytes()
                        .all(|b| b.is_ascii_digit()) =>
            {
                record_err(
                    path,
                    line,
                    format!(
                        "`{field}` = {raw} is out of range: node ids are whole numbers in [{}, {}]",
                        i64::MIN,
                        i64::MAX
                    ),
                )
            }
            Some((field, raw)) => record_err(
                path,
                line,
                format!("`{field}` = {raw:?} is not a valid number"),
            ),
            None => record_err(path, line, e.to_string()),
        }
    })
}
