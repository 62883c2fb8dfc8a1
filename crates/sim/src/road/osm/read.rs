//! Reading an OpenStreetMap file, `.osm.pbf` (with `osmpbf`) or `.osm` XML (with `quick-xml`):
//! its ways with the tags that decide whether a UGV can drive them, then the coordinates of the
//! nodes those ways name. Two passes over the file, so that only the nodes of drivable ways are
//! held.

use std::collections::HashMap;
use std::io::{BufReader, Read as _};
use std::path::Path;

use crate::error::{Result, SimError};

/// The most bytes an OpenStreetMap file may have (a large city's extract is tens of MB).
pub const OSM_BYTES: u64 = 1 << 30;
/// The most node references the kept ways may make (each costs about 40 bytes while the graph
/// is built; a large city has about a million).
pub const OSM_REFERENCES: usize = 10_000_000;

/// The two encodings of OpenStreetMap data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The protocol-buffer binary format (`.osm.pbf`).
    Pbf,
    /// The XML format (`.osm`).
    Xml,
}

impl Format {
    /// Its name in reports.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Pbf => "PBF",
            Self::Xml => "XML",
        }
    }
}

/// The tags of a way that the drivable filter reads.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct WayTags {
    /// `highway`.
    pub highway: Option<String>,
    /// `area`.
    pub area: Option<String>,
    /// `access`.
    pub access: Option<String>,
    /// `motor_vehicle`.
    pub motor_vehicle: Option<String>,
    /// `motorcar`.
    pub motorcar: Option<String>,
    /// `service`.
    pub service: Option<String>,
    /// `oneway`.
    pub oneway: Option<String>,
    /// `junction`.
    pub junction: Option<String>,
}

impl WayTags {
    fn set(&mut self, key: &str, value: &str) {
        let slot = match key {
            "highway" => &mut self.highway,
            "area" => &mut self.area,
            "access" => &mut self.access,
            "motor_vehicle" => &mut self.motor_vehicle,
            "motorcar" => &mut self.motorcar,
            "service" => &mut self.service,
            "oneway" => &mut self.oneway,
            "junction" => &mut self.junction,
            _ => return,
        };
        *slot = Some(value.to_string());
    }
}

/// A kept way: its node references in order.
#[derive(Debug, Clone)]
pub struct RawWay {
    /// The node ids, in the way's order.
    pub refs: Vec<i64>,
    /// Whether it is one-way (`oneway` yes/true/1/-1/reversible, or a roundabout).
    pub oneway: bool,
}

/// What a file holds of use: the kept ways and the coordinates of their nodes.
#[derive(Debug, Clone)]
pub struct Extract {
    /// The file's encoding.
    pub format: Format,
    /// Nodes in the file.
    pub nodes_read: u64,
    /// Ways in the file.
    pub ways_read: u64,
    /// Ways with a `highway` tag.
    pub highway_ways: u64,
    /// The ways `keep` accepted.
    pub ways: Vec<RawWay>,
    /// `(lon, lat)` in degrees of every node the kept ways name that the file has.
    pub coords: HashMap<i64, (f64, f64)>,
}

fn osm_err(path: &Path, reason: impl Into<String>) -> SimError {
    SimError::Osm {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Opens `path` for reading: a regular file of at most [`OSM_BYTES`], not blocking on a FIFO.
fn open(path: &Path) -> Result<std::fs::File> {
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
    if meta.len() > OSM_BYTES {
        return Err(osm_err(
            path,
            format!(
                "{} bytes, more than the {OSM_BYTES} dol reads; crop the extract first (osmium extract --bbox)",
                meta.len()
            ),
        ));
    }
    std::fs::File::open(path).map_err(io)
}

/// The file's encoding, told by its first bytes: a PBF file opens with the length of its first
/// block header and the block type `OSMHeader`; an XML file with `<` (after a byte-order mark
/// and white space).
///
/// # Errors
/// A file that is neither.
pub fn sniff(path: &Path) -> Result<Format> {
    let mut head = Vec::with_capacity(64);
    open(path)?
        .take(64)
        .read_to_end(&mut head)
        .map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    if head.len() >= 8
        && head[..4] == [0, 0, 0, head[3]]
        && head[4..].windows(9).any(|w| w == b"OSMHeader")
    {
        return Ok(Format::Pbf);
    }
    let text = head.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&head);
    if text.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'<') {
        return Ok(Format::Xml);
    }
    Err(osm_err(
        path,
        if head.is_empty() {
            "the file is empty".to_string()
        } else {
            "not an OpenStreetMap file: neither PBF (.osm.pbf) nor XML (.osm)".to_string()
        },
    ))
}

/// Degrees from OSM's integer units of 1e-7 degrees, the same for PBF and XML.
fn degrees(decimicro: i32) -> f64 {
    f64::from(decimicro) / 1e7
}

/// An XML coordinate on OSM's grid of 1e-7 degrees (as PBF stores it), so that both formats
/// of one extract give the same numbers; non-finite and out-of-range values stay as they are,
/// to be refused.
fn on_grid(v: f64) -> f64 {
    if v.is_finite() && v.abs() <= 180.0 {
        (v * 1e7).round() / 1e7
    } else {
        v
    }
}

/// One pass over the file: `node(id, lon, lat)` for every node, `way(refs, tags)` for every way.
type NodeFn<'a> = dyn FnMut(i64, f64, f64) -> Result<()> + 'a;
type WayFn<'a> = dyn FnMut(&[i64], &WayTags) -> Result<()> + 'a;

fn each_pbf(path: &Path, node: &mut NodeFn<'_>, way: &mut WayFn<'_>) -> Result<()> {
    let reader = osmpbf::ElementReader::new(BufReader::new(open(path)?));
    let mut first_error: Option<SimError> = None;
    let mut refs = Vec::new();
    reader
        .for_each(|element| {
            if first_error.is_some() {
                return;
            }
            let done = match element {
                osmpbf::Element::Node(n) => node(
                    n.id(),
                    degrees(n.decimicro_lon()),
                    degrees(n.decimicro_lat()),
                ),
                osmpbf::Element::DenseNode(n) => node(
                    n.id(),
                    degrees(n.decimicro_lon()),
                    degrees(n.decimicro_lat()),
                ),
                osmpbf::Element::Way(w) => {
                    let mut tags = WayTags::default();
                    for (k, v) in w.tags() {
                        tags.set(k, v);
                    }
                    refs.clear();
                    refs.extend(w.refs());
                    way(&refs, &tags)
                }
                osmpbf::Element::Relation(_) => Ok(()),
            };
            if let Err(e) = done {
                first_error = Some(e);
            }
        })
        .map_err(|e| osm_err(path, format!("not a readable PBF file: {e}")))?;
    first_error.map_or(Ok(()), Err)
}

fn each_xml(path: &Path, node: &mut NodeFn<'_>, way: &mut WayFn<'_>) -> Result<()> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_reader(BufReader::new(open(path)?));
    let mut buf = Vec::new();
    let mut root_seen = false;
    // The way being read: its references and tags, until its end tag.
    let mut current: Option<(Vec<i64>, WayTags)> = None;
    loop {
        let at = reader.buffer_position();
        let event = reader.read_event_into(&mut buf).map_err(|e| {
            osm_err(
                path,
                format!(
                    "not well-formed XML near byte {}: {e}",
                    reader.error_position()
                ),
            )
        })?;
        let (start, empty) = match &event {
            Event::Start(e) => (Some(e.clone()), false),
            Event::Empty(e) => (Some(e.clone()), true),
            Event::End(e) => {
                if e.name().as_ref() == "way"
                    && let Some((refs, tags)) = current.take()
                {
                    way(&refs, &tags)?;
                }
                (None, false)
            }
            Event::Eof => break,
            _ => (None, false),
        };
        if let Some(e) = start {
            let tag = Tag { e: &e, at, path };
            if root_seen {
                tag.read(empty, &mut current, node, way)?;
            } else if e.name().as_ref() == "osm" {
                root_seen = true;
            } else {
                return Err(osm_err(
                    path,
                    format!(
                        "an XML file whose root element is <{}>, not <osm>: not OpenStreetMap data",
                        e.name().as_ref()
                    ),
                ));
            }
        }
        buf.clear();
    }
    if !root_seen {
        return Err(osm_err(path, "an XML file with no <osm> element"));
    }
    if current.is_some() {
        return Err(osm_err(path, "the file ends inside a <way> (truncated?)"));
    }
    Ok(())
}

/// A start tag of an XML extract, with where it begins and the file, for messages.
struct Tag<'a, 'e> {
    e: &'a quick_xml::events::BytesStart<'e>,
    at: u64,
    path: &'a Path,
}

impl Tag<'_, '_> {
    /// A node is passed to `node`; a way's start begins `current` (an empty way is passed to
    /// `way` at once); `nd` and `tag` inside a way add to `current`; other tags are skipped.
    fn read(
        &self,
        empty: bool,
        current: &mut Option<(Vec<i64>, WayTags)>,
        node: &mut NodeFn<'_>,
        way: &mut WayFn<'_>,
    ) -> Result<()> {
        match self.e.name().as_ref() {
            "node" => {
                let id = self.id("id")?;
                match (self.number("lon")?, self.number("lat")?) {
                    // OSM's precision, 1e-7 degrees, as PBF stores it.
                    (Some(lon), Some(lat)) => node(id, on_grid(lon), on_grid(lat))?,
                    _ => {
                        return Err(osm_err(
                            self.path,
                            format!("node {id} (near byte {}) has no lat or no lon", self.at),
                        ));
                    }
                }
            }
            "way" => {
                self.id("id")?;
                if empty {
                    way(&[], &WayTags::default())?;
                } else {
                    *current = Some((Vec::new(), WayTags::default()));
                }
            }
            "nd" => {
                if let Some((refs, _)) = current.as_mut() {
                    refs.push(self.id("ref")?);
                }
            }
            "tag" => {
                if let Some((_, tags)) = current.as_mut()
                    && let (Some(k), Some(v)) = (self.attr("k")?, self.attr("v")?)
                {
                    tags.set(&k, &v);
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn malformed(&self, err: impl std::fmt::Display) -> SimError {
        osm_err(
            self.path,
            format!("not well-formed XML near byte {}: {err}", self.at),
        )
    }

    fn attr(&self, name: &str) -> Result<Option<String>> {
        for a in self.e.attributes() {
            let a = a.map_err(|err| self.malformed(err))?;
            if a.key.as_ref() == name {
                let v = a
                    .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                    .map_err(|err| self.malformed(err))?;
                return Ok(Some(v.into_owned()));
            }
        }
        Ok(None)
    }

    fn number(&self, name: &'static str) -> Result<Option<f64>> {
        self.attr(name)?
            .map(|v| {
                v.trim().parse::<f64>().map_err(|_| {
                    osm_err(
                        self.path,
                        format!(
                            "the `{name}` = {v:?} of an element near byte {} is not a number",
                            self.at
                        ),
                    )
                })
            })
            .transpose()
    }

    fn id(&self, name: &'static str) -> Result<i64> {
        let v = self.attr(name)?.ok_or_else(|| {
            osm_err(
                self.path,
                format!("an element near byte {} has no `{name}`", self.at),
            )
        })?;
        v.trim().parse::<i64>().map_err(|_| {
            osm_err(
                self.path,
                format!(
                    "the `{name}` = {v:?} near byte {} is not a whole number in [{}, {}]",
                    self.at,
                    i64::MIN,
                    i64::MAX
                ),
            )
        })
    }
}

fn each(path: &Path, format: Format, node: &mut NodeFn<'_>, way: &mut WayFn<'_>) -> Result<()> {
    match format {
        Format::Pbf => each_pbf(path, node, way),
        Format::Xml => each_xml(path, node, way),
    }
}

/// Reads the ways `keep` accepts and the coordinates of the nodes they name.
///
/// # Errors
/// A file that cannot be read or decoded, is not OpenStreetMap data, has a node outside
/// `[-180, 180] × [-90, 90]`, or whose kept ways make more than [`OSM_REFERENCES`] node
/// references; each names the file.
pub fn read(path: &Path, keep: &dyn Fn(&WayTags) -> bool) -> Result<Extract> {
    let format = sniff(path)?;
    let (mut ways_read, mut highway_ways, mut references) = (0u64, 0u64, 0usize);
    let mut ways = Vec::new();
    each(path, format, &mut |_, _, _| Ok(()), &mut |refs, tags| {
        ways_read += 1;
        highway_ways += u64::from(tags.highway.is_some());
        if keep(tags) {
            references += refs.len();
            if references > OSM_REFERENCES {
                return Err(osm_err(
                    path,
                    format!(
                        "the kept ways name more than {OSM_REFERENCES} nodes, more than dol holds; crop the extract (road.osm_bbox)"
                    ),
                ));
            }
            let oneway = matches!(
                tags.oneway.as_deref(),
                Some("yes" | "true" | "1" | "-1" | "reversible")
            ) || tags.junction.as_deref() == Some("roundabout");
            ways.push(RawWay {
                refs: refs.to_vec(),
                oneway,
            });
        }
        Ok(())
    })?;
    let mut wanted: HashMap<i64, (f64, f64)> = HashMap::new();
    for w in &ways {
        for &r in &w.refs {
            wanted.insert(r, (f64::NAN, f64::NAN));
        }
    }
    let mut nodes_read = 0u64;
    each(
        path,
        format,
        &mut |id, lon, lat| {
            nodes_read += 1;
            if !(lon.is_finite() && lat.is_finite() && lon.abs() <= 180.0 && lat.abs() <= 90.0) {
                return Err(osm_err(
                    path,
                    format!(
                        "node {id} is at lon {lon}, lat {lat}, outside [-180, 180] × [-90, 90]"
                    ),
                ));
            }
            if let Some(slot) = wanted.get_mut(&id) {
                *slot = (lon, lat);
            }
            Ok(())
        },
        &mut |_, _| Ok(()),
    )?;
    wanted.retain(|_, c| c.0.is_finite());
    Ok(Extract {
        format,
        nodes_read,
        ways_read,
        highway_ways,
        ways,
        coords: wanted,
    })
}
