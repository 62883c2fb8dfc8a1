//! Reading `.npy` files that may lie: the header is parsed and checked against the file's size
//! before anything is allocated, so a 128-byte file whose header claims 10⁸ × 27 numbers is an
//! error naming the file, not an allocation of 21.6 GB; then the array's shape is checked
//! against the one its layout implies.

use std::io::Read as _;
use std::path::Path;

use crate::store::{Context as _, bail};
use crate::{ExperimentError, Result};
use ndarray::Dimension;
use ndarray_npy::ReadNpyExt;

/// The shape and element size a `.npy` header declares, and where its data start.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Header {
    shape: Vec<usize>,
    item_bytes: usize,
    data_offset: usize,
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
    let descr = quoted_value(text, "descr").ok_or("the header has no 'descr'")?;
    let item_bytes = item_bytes(&descr).ok_or_else(|| format!("unsupported dtype '{descr}'"))?;
    let shape = shape_value(text).ok_or("the header has no readable 'shape'")?;
    Ok(Header {
        shape,
        item_bytes,
        data_offset: end,
    })
}

/// The string value of `'key': '…'` in the header's dictionary.
fn quoted_value(text: &str, key: &str) -> Option<String> {
    let at = text.find(&format!("'{key}'"))?;
    let rest = text[at + key.len() + 2..].trim_start().strip_prefix(':')?;
    let rest = rest.trim_start().strip_prefix('\'')?;
    Some(rest[..rest.find('\'')?].to_string())
}

/// The tuple of `'shape': (…)`.
fn shape_value(text: &str) -> Option<Vec<usize>> {
    let at = text.find("'shape'")?;
    let rest = text[at + 7..].trim_start().strip_prefix(':')?;
    let rest = rest.trim_start().strip_prefix('(')?;
    let inner = &rest[..rest.find(')')?];
    inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.trim_end_matches('L').parse().ok())
        .collect()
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

/// Reads the `.npy` file `path` into `T` after checking that its header's shape fits the file's
/// size exactly; `what` names it in errors (e.g. the file's path or `--weights FILE`).
///
/// # Errors
/// A missing or non-regular file, a malformed or lying header, or a dtype or dimensionality
/// other than `T`'s (naming `what`).
pub fn read<T: ReadNpyExt>(path: &Path, what: &str) -> Result<T> {
    checked_header(path, what)?;
    let file = std::fs::File::open(path).with_context(|| format!("reading {what}"))?;
    T::read_npy(std::io::BufReader::new(file))
        .map_err(|e| ExperimentError::Store(format!("reading {what}: {e}")))
}

/// A number as a message shows it: plainly when it is of ordinary size, else in scientific
/// notation (`1e300`, not a 301-digit integer).
#[must_use]
pub fn number(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The shape the header of the `.npy` file `path` declares (checked against the file's size as
/// [`read`] does), without reading the data.
///
/// # Errors
/// As [`read`].
pub fn shape_of(path: &Path, what: &str) -> Result<Vec<usize>> {
    Ok(checked_header(path, what)?.shape)
}

/// The header of `path`, checked against the file's size.
fn checked_header(path: &Path, what: &str) -> Result<Header> {
    let meta = std::fs::metadata(path).with_context(|| format!("reading {what}"))?;
    if !meta.is_file() {
        bail!("{what} is not a regular file");
    }
    let mut head = Vec::with_capacity(4096);
    std::fs::File::open(path)
        .with_context(|| format!("reading {what}"))?
        .take(1 << 16)
        .read_to_end(&mut head)
        .with_context(|| format!("reading {what}"))?;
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
    let have = meta.len();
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
    Ok(header)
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
        let e = read::<ndarray::Array2<f64>>(&path, "w.npy").unwrap_err();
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
        assert!(read::<ndarray::Array2<f64>>(&path, "w.npy").is_err());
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
            let e = read::<ndarray::Array2<f64>>(&path, "w.npy").unwrap_err();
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
        // One byte more than the header says: refused as well.
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.push(0);
        std::fs::write(&path, bytes).unwrap();
        assert!(read::<ndarray::Array2<f64>>(&path, "w.npy").is_err());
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
            let r1 = read::<ndarray::ArrayD<f64>>(&path, "claim.npy");
            let r2 = read::<ndarray::ArrayD<i64>>(&path, "claim.npy");
            prop_assert_eq!(r1.is_ok(), agrees && !i8_type);
            prop_assert_eq!(r2.is_ok(), agrees && i8_type);
            if !agrees {
                let e = format!("{:#}", r1.unwrap_err());
                prop_assert!(e.contains("claim.npy"), "{}", e);
            }
        }
    }
}
