//! NumPy `.npy` array files: reading (format versions 1.0, 2.0 and 3.0) and writing
//! (version 1.0), for the element types of [`NpyElement`].
//!
//! # Format
//!
//! As specified in `numpy.lib.format` (NEP 1, "A simple file format for NumPy arrays"):
//!
//! 1. the magic string `\x93NUMPY`, then the major and minor version bytes;
//! 2. the header length, a little-endian `u16` in version 1.0 and a `u32` in 2.0 and 3.0;
//! 3. the header: a Python dict literal with exactly the keys `'descr'` (the dtype string,
//!    e.g. `'<f8'`), `'fortran_order'` (`True`/`False`) and `'shape'` (a tuple of
//!    non-negative ints), padded with spaces and ending in `\n`. Versions 1.0 and 2.0 encode
//!    it in Latin-1, version 3.0 in UTF-8;
//! 4. the raw element data, `shape.iter().product()` elements without gaps.
//!
//! # What is supported
//!
//! - Element types `f64`, `f32`, `u32`, `i32`, `i64` and `u8` (dtype strings `'<f8'`,
//!   `'<f4'`, `'<u4'`, `'<i4'`, `'<i8'` and `'|u1'`; for `u8` the byte-order characters
//!   `<`, `>` and `=` are accepted too). The caller names the type, and a file holding
//!   another dtype is rejected with a message naming both: there is no implicit
//!   conversion (convert in NumPy with `array.astype(...)`).
//! - Little-endian data only: big-endian dtypes (`'>f8'`) and the ambiguous native order
//!   (`'=f8'`, which NumPy never writes) are rejected.
//! - C (row-major) order only: `fortran_order: True` is rejected (save
//!   `numpy.ascontiguousarray(array)` instead).
//! - Structured, object, string and other dtypes are rejected.
//!
//! The reader is strict: it rejects a header with missing, repeated or extra keys, a
//! file shorter than the header and shape announce (truncated data), and bytes after the
//! data. Every failure is an [`AssetError`] naming the file; a format version other than
//! 1.0, 2.0 or 3.0 is [`AssetError::Version`], everything else [`AssetError::Npy`].
//!
//! The writer produces exactly the bytes `numpy.save` does for a C-contiguous
//! little-endian array: version 1.0 (2.0 only if the header would exceed 65535 bytes,
//! which needs thousands of dimensions), the dict with sorted keys as NumPy formats it,
//! padded with spaces so that the data starts at a multiple of 64 bytes.

use std::path::Path;

use nalgebra::Vector3;

use super::error::AssetError;
use super::file::{read_bytes, write_file};
use super::npy_header::parse_header;

/// The magic string every `.npy` file starts with.
const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// The data offset of a written file is a multiple of this (NumPy's `ARRAY_ALIGN`).
const ALIGN: usize = 64;

mod sealed {
    /// The element encoding; private so that only the types of this module implement
    /// [`super::NpyElement`].
    pub trait Sealed: Sized {
        /// Decodes one element from exactly `SIZE` little-endian bytes.
        fn from_le_slice(bytes: &[u8]) -> Self;
        /// Appends the element's little-endian bytes to `out`.
        fn extend_le(self, out: &mut Vec<u8>);
    }
}

/// An element type that `.npy` files of this crate can hold: `f64`, `f32`, `u32`, `i32`,
/// `i64` or `u8` (sealed: no other type can implement it).
pub trait NpyElement: sealed::Sealed + Copy + Send + Sync + 'static {
    /// The dtype string NumPy writes for this type, e.g. `'<f8'` for `f64`.
    const DESCR: &'static str;
    /// The NumPy name of the type, e.g. `float64`.
    const NAME: &'static str;
    /// Bytes per element.
    const SIZE: usize;
}

macro_rules! npy_element {
    ($t:ty, $descr:literal, $name:literal) => {
        impl sealed::Sealed for $t {
            fn from_le_slice(bytes: &[u8]) -> Self {
                let mut raw = [0u8; size_of::<$t>()];
                raw.copy_from_slice(bytes);
                <$t>::from_le_bytes(raw)
            }

            fn extend_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }

        impl NpyElement for $t {
            const DESCR: &'static str = $descr;
            const NAME: &'static str = $name;
            const SIZE: usize = size_of::<$t>();
        }
    };
}

npy_element!(f64, "<f8", "float64");
npy_element!(f32, "<f4", "float32");
npy_element!(u32, "<u4", "uint32");
npy_element!(i32, "<i4", "int32");
npy_element!(i64, "<i8", "int64");
npy_element!(u8, "|u1", "uint8");

/// An n-dimensional array as stored in a `.npy` file: the shape and the elements in C
/// (row-major) order, `data.len() == shape.iter().product()` (1 for the 0-dimensional
/// shape `[]`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NpyArray<T> {
    /// Extent of each dimension, outermost first.
    pub shape: Vec<usize>,
    /// The elements, last index fastest.
    pub data: Vec<T>,
}

fn npy_error(path: &Path, problem: impl Into<String>) -> AssetError {
    AssetError::Npy {
        path: path.to_path_buf(),
        problem: problem.into(),
    }
}

/// A shape as Python writes a tuple: `()`, `(3,)`, `(2, 3)`.
fn shape_str(shape: &[usize]) -> String {
    match shape {
        [] => "()".to_owned(),
        [n] => format!("({n},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", dims.join(", "))
        }
    }
}

/// The number of elements of `shape`, or `None` on overflow.
fn element_count(shape: &[usize]) -> Option<usize> {
    shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d))
}

/// Reads a `.npy` file holding elements of type `T`.
///
/// # Errors
/// - [`AssetError::Io`] if the file cannot be read;
/// - [`AssetError::Version`] for a format version other than 1.0, 2.0 or 3.0;
/// - [`AssetError::Npy`] for a bad magic string, a malformed or truncated header, a dtype
///   other than `T`'s (the message names both), big-endian data, Fortran order, or data
///   shorter or longer than the shape needs (see the [module docs](self)).
pub fn read_npy<T: NpyElement>(path: &Path) -> Result<NpyArray<T>, AssetError> {
    let bytes = read_bytes(path)?;
    parse_npy(path, &bytes)
}

/// Decodes the bytes of a whole `.npy` file ([`read_npy`] without the
/// reading); `path` is only used in errors.
pub fn parse_npy<T: NpyElement>(path: &Path, bytes: &[u8]) -> Result<NpyArray<T>, AssetError> {
    if !bytes.starts_with(MAGIC) {
        let head = &bytes[..bytes.len().min(MAGIC.len())];
        return Err(npy_error(
            path,
            format!(
                "not a .npy file: it starts with \"{}\", not the magic string \"\\x93NUMPY\"",
                head.escape_ascii()
            ),
        ));
    }
    let Some(&[major, minor]) = bytes.get(6..8) else {
        return Err(npy_error(
            path,
            "truncated .npy header: the file ends after the magic string",
        ));
    };
    let truncated = || npy_error(path, "truncated .npy header: the file ends inside the header length");
    let (header_start, header_len) = match (major, minor) {
        (1, 0) => match bytes.get(8..10) {
            Some(&[a, b]) => (10, usize::from(u16::from_le_bytes([a, b]))),
            _ => return Err(truncated()),
        },
        (2, 0) | (3, 0) => match bytes.get(8..12) {
            Some(&[a, b, c, d]) => (12, u32::from_le_bytes([a, b, c, d]) as usize),
            _ => return Err(truncated()),
        },
        _ => {
            return Err(AssetError::Version {
                path: path.to_path_buf(),
                found: format!(".npy {major}.{minor}"),
                supported: ".npy 1.0, 2.0, 3.0".to_owned(),
            });
        }
    };
    let available = bytes.len() - header_start;
    if header_len > available {
        return Err(npy_error(
            path,
            format!("truncated .npy header: it announces {header_len} bytes, but only {available} follow"),
        ));
    }
    let header_end = header_start + header_len;
    let raw_header = &bytes[header_start..header_end];
    let text: String = if major == 3 {
        std::str::from_utf8(raw_header)
            .map_err(|e| npy_error(path, format!("bad .npy header: not valid UTF-8 ({e})")))?
            .to_owned()
    } else {
        // Latin-1: every byte is the code point of the same value.
        raw_header.iter().map(|&b| char::from(b)).collect()
    };
    let header = parse_header(&text)
        .map_err(|problem| npy_error(path, format!("bad .npy header {}: {problem}", quoted(&text))))?;

    check_descr::<T>(&header.descr).map_err(|problem| npy_error(path, problem))?;
    if header.fortran_order {
        return Err(npy_error(
            path,
            format!(
                "array of shape {} is stored in Fortran (column-major) order, which is not supported; \
                 save numpy.ascontiguousarray(array) instead",
                shape_str(&header.shape)
            ),
        ));
    }
    let shape = header.shape;
    let count = element_count(&shape)
        .filter(|n| n.checked_mul(T::SIZE).is_some())
        .ok_or_else(|| npy_error(path, format!("shape {} is too large", shape_str(&shape))))?;
    let needed = count * T::SIZE;
    let data = &bytes[header_end..];
    if data.len() < needed {
        return Err(npy_error(
            path,
            format!(
                "truncated data: shape {} of {} needs {needed} bytes after the header, but the file holds {}",
                shape_str(&shape),
                T::NAME,
                data.len()
            ),
        ));
    }
    if data.len() > needed {
        return Err(npy_error(
            path,
            format!(
                "{} unexpected bytes after the data (shape {} of {} needs {needed} bytes)",
                data.len() - needed,
                shape_str(&shape),
                T::NAME
            ),
        ));
    }
    let data = data.chunks_exact(T::SIZE).map(T::from_le_slice).collect();
    Ok(NpyArray { shape, data })
}

/// `text` in double quotes with control characters escaped, cut to a readable length.
fn quoted(text: &str) -> String {
    const MAX_CHARS: usize = 200;
    let trimmed = text.trim_end();
    if trimmed.chars().count() > MAX_CHARS {
        let head: String = trimmed.chars().take(MAX_CHARS).collect();
        format!("{head:?}...")
    } else {
        format!("{trimmed:?}")
    }
}

/// The NumPy name of a dtype code (the descr without its byte-order character).
fn dtype_name(code: &str) -> Option<&'static str> {
    Some(match code {
        "b1" => "bool",
        "i1" => "int8",
        "i2" => "int16",
        "i4" => "int32",
        "i8" => "int64",
        "u1" => "uint8",
        "u2" => "uint16",
        "u4" => "uint32",
        "u8" => "uint64",
        "f2" => "float16",
        "f4" => "float32",
        "f8" => "float64",
        "f16" => "longdouble",
        "c8" => "complex64",
        "c16" => "complex128",
        _ => return None,
    })
}

/// Checks that the dtype string `descr` of a file is `T`'s, in little-endian order.
fn check_descr<T: NpyElement>(descr: &str) -> Result<(), String> {
    let (order, code) = match descr.chars().next() {
        Some(c @ ('<' | '>' | '=' | '|')) => (c, &descr[1..]),
        _ => ('|', descr),
    };
    let expected_code = &T::DESCR[1..];
    let described = match dtype_name(code) {
        Some(name) => format!("'{descr}' ({name})"),
        None => format!("'{descr}'"),
    };
    if code != expected_code {
        return Err(format!(
            "dtype {described} does not match the expected '{}' ({}); convert with array.astype(numpy.{})",
            T::DESCR,
            T::NAME,
            T::NAME
        ));
    }
    match order {
        _ if T::SIZE == 1 => Ok(()),
        '<' => Ok(()),
        '>' => Err(format!(
            "dtype {described} is big-endian, which is not supported; save little-endian data with \
             array.astype('{}')",
            T::DESCR
        )),
        '=' => Err(format!(
            "dtype {described} has native byte order, which is ambiguous in a file; save with an explicit \
             little-endian dtype '{}'",
            T::DESCR
        )),
        _ => Err(format!(
            "dtype {described} has no byte order, which a {}-byte type needs; expected '{}'",
            T::SIZE,
            T::DESCR
        )),
    }
}

/// Writes `data` with the given `shape` (C order) as a `.npy` file, byte for byte as
/// `numpy.save` would (see the [module docs](self)).
///
/// # Errors
/// - [`AssetError::Npy`] if the shape's element count differs from `data.len()` (nothing
///   is written);
/// - [`AssetError::Io`] if the file cannot be written.
pub fn write_npy<T: NpyElement>(path: &Path, shape: &[usize], data: &[T]) -> Result<(), AssetError> {
    match element_count(shape) {
        Some(n) if n == data.len() => {}
        Some(n) => {
            return Err(npy_error(
                path,
                format!(
                    "shape {} holds {n} elements, but {} were given",
                    shape_str(shape),
                    data.len()
                ),
            ));
        }
        None => return Err(npy_error(path, format!("shape {} is too large", shape_str(shape)))),
    }
    let preamble = preamble(T::DESCR, shape);
    write_file(path, |w| {
        use std::io::Write;
        w.write_all(&preamble)?;
        let mut buf = Vec::with_capacity(8192 * T::SIZE);
        for chunk in data.chunks(8192) {
            buf.clear();
            for &x in chunk {
                x.extend_le(&mut buf);
            }
            w.write_all(&buf)?;
        }
        Ok(())
    })
}

/// Magic string, version, header length and padded header, as `numpy.save` writes them.
fn preamble(descr: &str, shape: &[usize]) -> Vec<u8> {
    let dict = format!(
        "{{'descr': '{descr}', 'fortran_order': False, 'shape': {}, }}",
        shape_str(shape)
    );
    // NumPy pads with 1..=64 spaces (never 0) before the final newline.
    let padded = |len_size: usize| {
        let unpadded = MAGIC.len() + 2 + len_size + dict.len() + 1;
        let pad = ALIGN - unpadded % ALIGN;
        let mut header = dict.clone().into_bytes();
        header.resize(dict.len() + pad, b' ');
        header.push(b'\n');
        header
    };
    let mut out = MAGIC.to_vec();
    let header = padded(2);
    if let Ok(len) = u16::try_from(header.len()) {
        out.extend_from_slice(&[1, 0]);
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(&header);
    } else {
        let header = padded(4);
        out.extend_from_slice(&[2, 0]);
        // A header of 4 GiB would need a shape with more than 10^8 dimensions.
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(&header);
    }
    out
}

/// Reads a 2-D array with `expected_columns` columns (`Some(c)`: shape `(rows, c)`), or a
/// 1-D array (`None`: shape `(rows,)`, one value per row), and returns the number of rows
/// and the elements in row-major order.
///
/// The dimensionality is not negotiable: with `Some(1)` a 1-D file is rejected, and with
/// `None` a 2-D one (use [`read_npy`] for arrays of unknown shape).
///
/// # Errors
/// As [`read_npy`], and [`AssetError::Npy`] naming the found and expected shapes if they
/// differ.
pub fn read_npy_matrix<T: NpyElement>(
    path: &Path,
    expected_columns: Option<usize>,
) -> Result<(usize, Vec<T>), AssetError> {
    let array = read_npy::<T>(path)?;
    match (expected_columns, array.shape.as_slice()) {
        (Some(c), &[rows, columns]) if columns == c => Ok((rows, array.data)),
        (None, &[rows]) => Ok((rows, array.data)),
        (expected, found) => {
            let expected = match expected {
                Some(c) => format!("(n, {c})"),
                None => "(n,)".to_owned(),
            };
            Err(npy_error(
                path,
                format!(
                    "array of {} has shape {}, but shape {expected} was expected",
                    T::NAME,
                    shape_str(found)
                ),
            ))
        }
    }
}

/// Reads points from an `(n, 3)` array of `float64`, all coordinates finite.
///
/// # Errors
/// As [`read_npy_matrix`], and [`AssetError::NonFinite`] (item `point`) naming the first
/// row with a NaN or infinite coordinate.
pub fn read_points(path: &Path) -> Result<Vec<Vector3<f64>>, AssetError> {
    let (_, data) = read_npy_matrix::<f64>(path, Some(3))?;
    data.chunks_exact(3)
        .enumerate()
        .map(|(row, p)| {
            if p.iter().all(|x| x.is_finite()) {
                Ok(Vector3::new(p[0], p[1], p[2]))
            } else {
                Err(AssetError::NonFinite {
                    path: path.to_path_buf(),
                    item: "point".to_owned(),
                    index: row,
                })
            }
        })
        .collect()
}

/// Reads index rows (triangles, tets, ...) from an `(n, N)` array of `uint32`, every index
/// below `limit` (e.g. the number of vertices).
///
/// Only `'<u4'` files are accepted: `int32`, `int64` and `uint8` index arrays are
/// rejected with a dtype error (convert with `array.astype(numpy.uint32)`), so that a
/// negative or oversized index cannot be wrapped silently.
///
/// # Errors
/// As [`read_npy_matrix`]; [`AssetError::IndexOutOfRange`] (item `row`) naming the first
/// row holding an index `>= limit` and that index; [`AssetError::Invalid`] if `N == 0`.
pub fn read_index_rows<const N: usize>(path: &Path, limit: usize) -> Result<Vec<[u32; N]>, AssetError> {
    if N == 0 {
        return Err(AssetError::Invalid {
            path: path.to_path_buf(),
            item: "index rows".to_owned(),
            problem: "rows of 0 indices were requested".to_owned(),
        });
    }
    let (_, data) = read_npy_matrix::<u32>(path, Some(N))?;
    data.chunks_exact(N)
        .enumerate()
        .map(|(row, indices)| {
            if let Some(&value) = indices.iter().find(|&&i| i as usize >= limit) {
                return Err(AssetError::IndexOutOfRange {
                    path: path.to_path_buf(),
                    item: "row".to_owned(),
                    index: row,
                    value: u64::from(value),
                    limit,
                });
            }
            let mut out = [0u32; N];
            out.copy_from_slice(indices);
            Ok(out)
        })
        .collect()
}
