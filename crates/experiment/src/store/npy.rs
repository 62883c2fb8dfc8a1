//! Reading `.npy` files that may lie, through one parse: the header's dictionary is parsed
//! strictly (exactly the keys `descr`, `fortran_order` and `shape`, each once, with the values
//! numpy writes), its shape is checked against the size of the file opened, and the data are
//! decoded from that same open file by the same header, so no second reader can read another
//! shape than the one checked. A 128-byte file whose header claims 10⁸ × 27 numbers is an
//! error naming the file, not an allocation of 21.6 GB. The array's shape is then checked
//! against the one its layout implies.

use std::io::Read as _;
use std::path::Path;

use crate::store::{ErrorContext as _, bail};
use crate::{ExperimentError, Result};
use ndarray::{Array, Dimension, IxDyn, ShapeBuilder as _};

/// The shape and element type a `.npy` header declares, and where its data start.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Header {
    descr: String,
    fortran_order: bool,
    shape: Vec<usize>,
    item_bytes: usize,
    data_offset: usize,
}

/// An element type dol reads from `.npy` files: little-endian 8-byte floats and integers, as
/// numpy writes them on every machine dol runs on.
pub trait Element: Copy + Default {
    /// The dtype's `descr` in the header.
    const DESCR: &'static str;
    /// The element of its 8 little-endian bytes.
    fn from_le(bytes: [u8; 8]) -> Self;
}

impl Element for f64 {
    const DESCR: &'static str = "<f8";
    fn from_le(bytes: [u8; 8]) -> Self {
        Self::from_le_bytes(bytes)
    }
}

impl Element for i64 {
    const DESCR: &'static str = "<i8";
    fn from_le(bytes: [u8; 8]) -> Self {
        Self::from_le_bytes(bytes)
    }
}

/// A cursor over the header's dictionary text.
struct Dict<'a>(&'a str);

impl<'a> Dict<'a> {
    fn skip_space(&mut self) {
        self.0 = self.0.trim_start_matches([' ', '\t']);
    }

    fn eat(&mut self, token: &str) -> bool {
        self.skip_space();
        match self.0.strip_prefix(token) {
            Some(rest) => {
                self.0 = rest;
                true
            }
            None => false,
        }
    }

    fn quoted(&mut self) -> Option<&'a str> {
        self.skip_space();
        let q = self.0.chars().next().filter(|c| *c == '\'' || *c == '"')?;
        let rest = &self.0[1..];
        let end = rest.find(q)?;
        self.0 = &rest[end + 1..];
        Some(&rest[..end])
    }

    /// A tuple of whole numbers as numpy writes a shape: `()`, `(5,)`, `(3, 4)`, `(3, 4,)`;
    /// `(5)` is the number 5 in Python, not a tuple, and refused as numpy would.
    fn shape(&mut self) -> Option<Vec<usize>> {
        if !self.eat("(") {
            return None;
        }
        let mut dims = Vec::new();
        if self.eat(")") {
            return Some(dims);
        }
        loop {
            self.skip_space();
            let digits = self.0.bytes().take_while(u8::is_ascii_digit).count();
            if digits == 0 {
                return None;
            }
            dims.push(self.0[..digits].parse().ok()?);
            self.0 = &self.0[digits..];
            if self.eat(",") {
                if self.eat(")") {
                    return Some(dims);
                }
            } else if self.eat(")") {
                return (dims.len() > 1).then_some(dims);
            } else {
                return None;
            }
        }
    }
}

/// The header's dictionary: `{'descr': …, 'fortran_order': …, 'shape': (…), }`, every key
/// exactly once and no other.
fn parse_dict(text: &str) -> Result<(String, bool, Vec<usize>), String> {
    let body = text.trim_end_matches(['\n', ' ', '\0']);
    let mut d = Dict(body);
    if !d.eat("{") {
        return Err("the header is not a dictionary".into());
    }
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    loop {
        if d.eat("}") {
            break;
        }
        let key = d
            .quoted()
            .ok_or("the header's dictionary has a key that is not a string")?;
        if !d.eat(":") {
            return Err(format!("the header's key '{key}' has no value"));
        }
        let seen = match key {
            "descr" => descr
                .replace(
                    d.quoted()
                        .ok_or("'descr' is not a string (a structured dtype?)")?
                        .to_string(),
                )
                .is_some(),
            "fortran_order" => fortran
                .replace(if d.eat("True") {
                    true
                } else if d.eat("False") {
                    false
                } else {
                    return Err("'fortran_order' is neither True nor False".into());
                })
                .is_some(),
            "shape" => shape
                .replace(
                    d.shape()
                        .ok_or("'shape' is not a tuple of non-negative whole numbers")?,
                )
                .is_some(),
            other => {
                return Err(format!(
                    "the header has the key '{other}', which a .npy header does not"
                ));
            }
        };
        if seen {
            return Err(format!("the header gives '{key}' twice"));
        }
        if !d.eat(",") {
            if d.eat("}") {
                break;
            }
            return Err("the header's dictionary is malformed".into());
        }
    }
    d.skip_space();
    if !d.0.is_empty() {
        return Err("the header has text after its dictionary".into());
    }
    Ok((
        descr.ok_or("the header has no 'descr'")?,
        fortran.ok_or("the header has no 'fortran_order'")?,
        shape.ok_or("the header has no 'shape'")?,
    ))
}

/// The first bytes of the file: the magic string, the version, the header's length and text.
fn parse_header(bytes: &[u8]) -> Result<Header, String> {
    const MAGIC: &[u8] = b"\x93NUMPY";
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not a .npy file (no \\x93NUMPY magic string)".into());
    }
    let (len, start): (usize, usize) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        v => return Err(format!("unsupported .npy version {v}")),
    };
    let end = start
        .checked_add(len)
        .filter(|&e| e <= bytes.len())
        .ok_or("the header is longer than the file")?;
    let text = std::str::from_utf8(&bytes[start..end]).map_err(|_| "the header is not text")?;
    let (descr, fortran_order, shape) = parse_dict(text)?;
    let item_bytes = item_bytes(&descr).ok_or_else(|| format!("unsupported dtype '{descr}'"))?;
    Ok(Header {
        descr,
        fortran_order,
        shape,
        item_bytes,
        data_offset: end,
    })
}

/// The size of one element of a simple dtype (`<f8`, `|b1`, `<i4`, `<U10`, …).
fn item_bytes(descr: &str) -> Option<usize> {
    let d = descr.trim_start_matches(['<', '>', '|', '=']);
    let kind = d.chars().next()?;
    let n: usize = d[kind.len_utf8()..].parse().ok()?;
    match kind {
        'U' => n.checked_mul(4),
        'b' | 'i' | 'u' | 'f' | 'c' | 'S' | 'V' => Some(n),
        _ => None,
    }
}

/// Reads the `.npy` file `path` as an array of `A` with `D`'s dimensions: one open file, one
/// header parse (checked against the file's size exactly), the data decoded by it. `what`
/// names the file in errors (e.g. its path or `--weights FILE`).
///
/// # Errors
/// A missing or non-regular file, a malformed, ambiguous or lying header, or a dtype or
/// dimensionality other than `A`'s and `D`'s (naming `what`).
pub fn read<A: Element, D: Dimension>(path: &Path, what: &str) -> Result<Array<A, D>> {
    let (mut file, header) = checked_header(path, what)?;
    if header.descr != A::DESCR {
        bail!(
            "reading {what}: its elements are '{}', but dol reads '{}' here ({})",
            header.descr,
            A::DESCR,
            if A::DESCR == "<f8" {
                "float64: numpy.save(path, a.astype(numpy.float64))"
            } else {
                "int64: numpy.save(path, a.astype(numpy.int64))"
            }
        );
    }
    if let Some(n) = D::NDIM
        && n != header.shape.len()
    {
        bail!(
            "reading {what}: it has {} dimension(s) (shape {:?}), but dol reads {n} here",
            header.shape.len(),
            header.shape
        );
    }
    let count: usize = header.shape.iter().product();
    let mut values = Vec::with_capacity(count);
    let mut buf = vec![0u8; 8 << 13];
    let mut left = count;
    while left > 0 {
        let chunk = left.min(buf.len() / 8);
        file.read_exact(&mut buf[..chunk * 8])
            .with_context(|| format!("reading {what}"))?;
        values.extend(buf[..chunk * 8].chunks_exact(8).map(|b| {
            let mut e = [0u8; 8];
            e.copy_from_slice(b);
            A::from_le(e)
        }));
        left -= chunk;
    }
    let shape = IxDyn(&header.shape);
    let array = if header.fortran_order {
        Array::from_shape_vec(shape.f(), values).map(|a| a.as_standard_layout().into_owned())
    } else {
        Array::from_shape_vec(shape, values)
    }
    .map_err(|e| ExperimentError::Store(format!("reading {what}: {e}")))?;
    array
        .into_dimensionality::<D>()
        .map_err(|e| ExperimentError::Store(format!("reading {what}: {e}")))
}

/// A number as a message shows it ([`dol_text::number`], the one formatter of every crate).
#[must_use]
pub fn number(v: f64) -> String {
    dol_text::number(v)
}

/// The shape the header of the `.npy` file `path` declares (checked against the file's size as
/// [`read`] does), without reading the data.
///
/// # Errors
/// As [`read`].
pub fn shape_of(path: &Path, what: &str) -> Result<Vec<usize>> {
    Ok(checked_header(path, what)?.1.shape)
}

/// `path` opened (a regular file, without blocking), its header parsed and checked against the
/// size of the opened file; the reader is left at the first byte of the data.
fn checked_header(path: &Path, what: &str) -> Result<(std::io::BufReader<std::fs::File>, Header)> {
    let file =
        crate::store::folder::open_regular(path).with_context(|| format!("reading {what}"))?;
    let have = file
        .metadata()
        .with_context(|| format!("reading {what}"))?
        .len();
    let mut reader = std::io::BufReader::new(file);
    let mut head = Vec::with_capacity(4096);
    let mut take = |head: &mut Vec<u8>, n: usize| {
        (&mut reader)
            .take(n as u64)
            .read_to_end(head)
            .with_context(|| format!("reading {what}"))
    };
    // The magic string and version, the header's length (2 bytes in version 1, 4 after), then
    // exactly the header: the reader stops where the data start.
    take(&mut head, 10)?;
    if head.len() == 10 && head[6] != 1 {
        take(&mut head, 2)?;
    }
    let len = match (head.get(6), head.len()) {
        (Some(1), 10) => usize::from(u16::from_le_bytes([head[8], head[9]])),
        (Some(_), 12) => u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as usize,
        _ => 0,
    };
    if len > 1 << 20 {
        bail!("reading {what}: its header claims {len} bytes, more than a .npy header has");
    }
    take(&mut head, len)?;
    let header =
        parse_header(&head).map_err(|e| ExperimentError::Store(format!("reading {what}: {e}")))?;
    // The bytes of the nonzero axes must be addressable (what `ndarray` asks of a shape, even
    // one with a zero-length axis and so no data): an axis of 2⁶⁴ − 1 beside one of 0 is a lie
    // too, not an empty array.
    let addressable = header
        .shape
        .iter()
        .filter(|&&d| d != 0)
        .try_fold(header.item_bytes, |acc, &d| acc.checked_mul(d))
        .filter(|&b| isize::try_from(b).is_ok());
    let need = addressable
        .map(|b| if header.shape.contains(&0) { 0 } else { b })
        .and_then(|b| b.checked_add(header.data_offset));
    if need.is_none_or(|n| n as u64 != have) {
        bail!(
            "reading {what}: its header declares shape {:?} of {}-byte elements ({} bytes with the header), but the file holds {have} bytes",
            header.shape,
            header.item_bytes,
            need.map_or_else(
                || "more than this machine can address".to_string(),
                |n| n.to_string()
            )
        );
    }
    Ok((reader, header))
}

/// Checks that `array` has `expected` shape, where `None` leaves an axis free.
///
/// # Errors
/// Another shape, naming `what` and `why` (what the expected shape comes from).
pub fn expect_shape<A, D: Dimension>(
    array: &ndarray::ArrayBase<A, D>,
    expected: &[Option<usize>],
    what: &str,
    why: &str,
) -> Result<()>
where
    A: ndarray::Data,
{
    expect_dims(array.shape(), expected, what, why)
}

/// Checks the shape `shape` of `what` against `expected` (see [`expect_shape`]).
///
/// # Errors
/// Another shape.
pub fn expect_dims(
    shape: &[usize],
    expected: &[Option<usize>],
    what: &str,
    why: &str,
) -> Result<()> {
    let ok = shape.len() == expected.len()
        && shape
            .iter()
            .zip(expected)
            .all(|(s, e)| e.is_none_or(|e| e == *s));
    if !ok {
        let want: Vec<String> = expected
            .iter()
            .map(|e| e.map_or_else(|| "·".to_string(), |e| e.to_string()))
            .collect();
        bail!(
            "{what} has shape {shape:?}, but {why} implies ({})",
            want.join(", ")
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![expect(clippy::unwrap_used, reason = "a test fails loudly")]
    use super::*;

    fn header(dict: &str) -> Vec<u8> {
        let mut text = dict.to_string();
        while !(10 + text.len() + 1).is_multiple_of(64) {
            text.push(' ');
        }
        text.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&u16::try_from(text.len()).unwrap().to_le_bytes());
        b.extend_from_slice(text.as_bytes());
        b
    }

    #[test]
    fn headers_are_parsed_as_numpy_writes_them() {
        let h = parse_header(&header(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (100000000, 27), }",
        ))
        .unwrap();
        assert_eq!(h.shape, vec![100_000_000, 27]);
        assert_eq!(h.item_bytes, 8);
        assert_eq!(h.data_offset % 64, 0, "numpy pads the header to 64 bytes");
        let h = parse_header(&header(
            "{'descr': '<i8', 'fortran_order': False, 'shape': (5,), }",
        ))
        .unwrap();
        assert_eq!(h.shape, vec![5]);
        let h = parse_header(&header(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (), }",
        ))
        .unwrap();
        assert!(h.shape.is_empty());
        for bad in [
            "{'fortran_order': False, 'shape': (5,), }",
            "{'descr': '<f8', 'fortran_order': False, }",
            "{'descr': '<f8', 'shape': (-5,), }",
            "{'descr': [('a', '<f8')], 'shape': (5,), }",
        ] {
            assert!(parse_header(&header(bad)).is_err(), "{bad}");
        }
        // Every key once, no other: a second 'shape' (which a reader taking the last one would
        // read past the size check of the first) and an unknown key are refused.
        for bad in [
            "{'descr': '<f8', 'fortran_order': False, 'shape': (3, 21), 'shape': (100000000, 27), }",
            "{'descr': '<f8', 'descr': '<i8', 'fortran_order': False, 'shape': (3,), }",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (3,), 'extra': 1, }",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (3), }",
            "{'descr': '<f8', 'fortran_order': 0, 'shape': (3,), }",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (3,), } trailing",
        ] {
            let e = parse_header(&header(bad)).unwrap_err();
            assert!(!e.is_empty(), "{bad}");
        }
        let e = parse_header(&header(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (3, 21), 'shape': (1, 2), }",
        ))
        .unwrap_err();
        assert!(e.contains("'shape' twice"), "{e}");
        assert!(parse_header(b"\x93NUMP").is_err());
        assert!(parse_header(b"PK\x03\x04 not numpy at all").is_err());
    }

    #[test]
    fn a_header_that_claims_more_than_the_file_holds_is_refused_before_reading() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.npy");
        std::fs::write(
            &path,
            header("{'descr': '<f8', 'fortran_order': False, 'shape': (100000000, 27), }"),
        )
        .unwrap();
        let e = read::<f64, ndarray::Ix2>(&path, "w.npy").unwrap_err();
        assert!(format!("{e:#}").contains("[100000000, 27]"), "{e:#}");
        // Overflowing products, too.
        std::fs::write(
            &path,
            header(&format!(
                "{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}",
                u64::MAX,
                u64::MAX
            )),
        )
        .unwrap();
        assert!(read::<f64, ndarray::Ix2>(&path, "w.npy").is_err());
        // An axis of 2⁶⁴ − 1 beside one of 0 (no data, but no array either), in either order.
        for dims in [(u64::MAX, 0), (0, u64::MAX)] {
            std::fs::write(
                &path,
                header(&format!(
                    "{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}",
                    dims.0, dims.1
                )),
            )
            .unwrap();
            let e = read::<f64, ndarray::Ix2>(&path, "w.npy").unwrap_err();
            assert!(format!("{e:#}").contains("w.npy"), "{e:#}");
        }
        // A true one reads.
        let a = ndarray::Array2::<f64>::from_shape_fn((3, 4), |(i, j)| (i * 4 + j) as f64);
        ndarray_npy::write_npy(&path, &a).unwrap();
        let b: ndarray::Array2<f64> = read(&path, "w.npy").unwrap();
        assert_eq!(a, b);
        expect_shape(&b, &[Some(3), None], "w.npy", "the config").unwrap();
        let e = expect_shape(&b, &[Some(3), Some(5)], "w.npy", "the config").unwrap_err();
        assert!(format!("{e}").contains("(3, 5)"), "{e}");
        // Fortran order reads as the same array; another dtype is named.
        let f = a.t().as_standard_layout().into_owned();
        ndarray_npy::write_npy(&path, &f.t()).unwrap();
        let back: ndarray::Array2<f64> = read(&path, "w.npy").unwrap();
        assert_eq!(back, a);
        ndarray_npy::write_npy(&path, &a.mapv(|x| x as i64)).unwrap();
        let e = read::<f64, ndarray::Ix2>(&path, "w.npy").unwrap_err();
        assert!(
            format!("{e}").contains("'<i8'") && format!("{e}").contains("float64"),
            "{e}"
        );
        let e = read::<i64, ndarray::Ix3>(&path, "w.npy").unwrap_err();
        assert!(format!("{e}").contains("2 dimension(s)"), "{e}");
        ndarray_npy::write_npy(&path, &a).unwrap();
        // One byte more than the header says: refused as well.
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.push(0);
        std::fs::write(&path, bytes).unwrap();
        assert!(read::<f64, ndarray::Ix2>(&path, "w.npy").is_err());
    }

    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Any claimed shape with any amount of data: an error unless the two agree, never an
        /// abort (an allocation the size of the claim would kill the test process).
        #[test]
        fn claimed_shapes_are_checked_against_the_data_before_reading(
            shape in proptest::collection::vec(prop_oneof![0u64..6, 0u64..(1 << 40), Just(u64::MAX)], 0..4),
            extra in 0usize..64,
            i8_type in any::<bool>(),
        ) {
            let dict = format!(
                "{{'descr': '{}', 'fortran_order': False, 'shape': ({}), }}",
                if i8_type { "<i8" } else { "<f8" },
                shape.iter().map(|d| format!("{d},")).collect::<String>()
            );
            let mut bytes = header(&dict);
            bytes.extend(std::iter::repeat_n(0u8, extra * 8));
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("claim.npy");
            std::fs::write(&path, &bytes).unwrap();
            let elements = shape.iter().try_fold(1u64, |a, &d| a.checked_mul(d));
            // The nonzero axes' bytes must fit in an `isize`, also beside an axis of 0.
            let addressable = shape.iter().filter(|&&d| d != 0).try_fold(8u64, |a, &d| a.checked_mul(d))
                .is_some_and(|b| b <= isize::MAX as u64);
            let agrees = addressable && elements == Some(extra as u64);
            let r1 = read::<f64, ndarray::IxDyn>(&path, "claim.npy");
            let r2 = read::<i64, ndarray::IxDyn>(&path, "claim.npy");
            prop_assert_eq!(r1.is_ok(), agrees && !i8_type);
            prop_assert_eq!(r2.is_ok(), agrees && i8_type);
            if !agrees {
                let e = format!("{:#}", r1.unwrap_err());
                prop_assert!(e.contains("claim.npy"), "{}", e);
            }
        }
    }
}
