//! Triangle surfaces ([`TriSurface`]): reading and writing Wavefront OBJ files, and
//! writing ASCII PLY files for viewers.
//!
//! # OBJ (reading)
//!
//! After the Wavefront OBJ specification (Wavefront Technologies, *Advanced Visualizer*
//! manual, appendix B1, "Object Files (.obj)"), restricted to polygonal geometry:
//!
//! - `v x y z` defines a vertex; an optional weight `w` (`v x y z w`) and the common
//!   per-vertex colour extension (`v x y z r g b`) are accepted and ignored. Coordinates
//!   must be finite.
//! - `f v1 v2 v3 ...` defines a face by vertex references: 1-based, or negative for
//!   relative references (`-1` is the last vertex defined before the face). The forms
//!   `v/vt`, `v/vt/vn` and `v//vn` are accepted; texture and normal references are
//!   ignored. Positive references may point at vertices defined later in the file.
//! - A face with more than 3 vertices is triangulated as a fan around its first vertex
//!   (`v1 v2 v3`, `v1 v3 v4`, ...), which is exact for the convex planar quads and
//!   polygons modelling tools export. A face with fewer than 3 vertices is an error.
//! - `vn`, `vt`, `vp`, `o`, `g`, `s`, `usemtl` and `mtllib` lines, blank lines and `#`
//!   comments are ignored. Any other statement (`l` polylines, `p` points, free-form
//!   curves and surfaces, line continuation with `\`) is rejected rather than silently
//!   dropped.
//!
//! Every failure is an [`AssetError::Obj`] naming the file and the 1-based line (or
//! [`AssetError::Io`] if the file cannot be read). Bytes that are not UTF-8 are only
//! tolerated inside ignored statements and comments.
//!
//! # OBJ (writing)
//!
//! [`write_obj`] writes one `v` line per vertex in Rust's shortest round-trip
//! representation, so a write-then-read round trip reproduces every `f64` bit for bit,
//! then one `f a b c` line per triangle (1-based).
//!
//! # PLY
//!
//! [`write_ply_ascii`] writes the ASCII variant of the Stanford PLY format (Turk, *The PLY
//! Polygon File Format*): `double` vertex coordinates `x y z`, optionally normals
//! `nx ny nz`, and faces as `list uchar int vertex_indices`. Only writing is supported.

use std::io::Write;
use std::path::Path;

use nalgebra::Vector3;

use super::error::AssetError;
use super::file::{read_bytes, write_file};
use crate::geometry::TriSurface;

/// The statements [`read_obj`] ignores.
const IGNORED: [&str; 8] = ["vn", "vt", "vp", "o", "g", "s", "usemtl", "mtllib"];

fn obj_error(path: &Path, line: usize, problem: impl Into<String>) -> AssetError {
    AssetError::Obj {
        path: path.to_path_buf(),
        line,
        problem: problem.into(),
    }
}

/// Reads a triangle surface from a Wavefront OBJ file (see the [module docs](self) for
/// what is accepted; polygons are triangulated as fans).
///
/// # Errors
/// - [`AssetError::Io`] if the file cannot be read;
/// - [`AssetError::Obj`] with the 1-based line for a malformed or unsupported statement, a
///   non-finite coordinate, a face with fewer than 3 vertices, or a vertex reference that
///   is 0 or refers to no vertex of the file.
pub fn read_obj(path: &Path) -> Result<TriSurface, AssetError> {
    let bytes = read_bytes(path)?;
    parse_obj(path, &bytes)
}

/// Parses the bytes of a whole OBJ file ([`read_obj`] without the reading);
/// `path` is only used in errors.
pub fn parse_obj(path: &Path, bytes: &[u8]) -> Result<TriSurface, AssetError> {
    let text = String::from_utf8_lossy(bytes);
    let mut vertices = Vec::new();
    // Each triangle with the line of its face, checked once all vertices are known.
    let mut faces: Vec<(usize, [u64; 3])> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("");
        let mut tokens = content.split_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        match keyword {
            "v" => {
                let coords = tokens
                    .map(|t| {
                        t.parse::<f64>()
                            .map_err(|_| obj_error(path, line, format!("vertex coordinate {t:?} is not a number")))
                    })
                    .collect::<Result<Vec<f64>, _>>()?;
                if !matches!(coords.len(), 3 | 4 | 6) {
                    return Err(obj_error(
                        path,
                        line,
                        format!(
                            "a vertex needs 3 coordinates (x y z, optionally w or r g b), found {}",
                            coords.len()
                        ),
                    ));
                }
                if coords[..3].iter().any(|x| !x.is_finite()) {
                    return Err(obj_error(
                        path,
                        line,
                        format!("vertex {} has a non-finite coordinate", vertices.len() + 1),
                    ));
                }
                vertices.push(Vector3::new(coords[0], coords[1], coords[2]));
            }
            "f" => {
                let refs = tokens
                    .map(|t| vertex_reference(t, vertices.len()).map_err(|p| obj_error(path, line, p)))
                    .collect::<Result<Vec<u64>, _>>()?;
                if refs.len() < 3 {
                    return Err(obj_error(
                        path,
                        line,
                        format!("a face needs at least 3 vertices, found {}", refs.len()),
                    ));
                }
                for k in 1..refs.len() - 1 {
                    faces.push((line, [refs[0], refs[k], refs[k + 1]]));
                }
            }
            _ if IGNORED.contains(&keyword) => {}
            _ => {
                return Err(obj_error(
                    path,
                    line,
                    format!("unsupported statement {keyword:?} (only v and f define a triangle surface)"),
                ));
            }
        }
    }
    let n = vertices.len();
    if u32::try_from(n).is_err() {
        return Err(obj_error(
            path,
            text.lines().count(),
            format!("{n} vertices do not fit 32-bit indices"),
        ));
    }
    let triangles = faces
        .into_iter()
        .map(|(line, tri)| {
            if let Some(&v) = tri.iter().find(|&&v| v >= n as u64) {
                return Err(obj_error(
                    path,
                    line,
                    format!(
                        "face refers to vertex {} (1-based), but the file defines {n} vertices",
                        v + 1
                    ),
                ));
            }
            // In range of `n`, which fits u32.
            Ok(tri.map(|v| v as u32))
        })
        .collect::<Result<_, _>>()?;
    Ok(TriSurface { vertices, triangles })
}

/// The 0-based vertex index of an OBJ face reference (`v`, `v/vt`, `v/vt/vn` or `v//vn`),
/// with `defined` vertices defined so far. Positive references are checked against the
/// vertex count later.
fn vertex_reference(token: &str, defined: usize) -> Result<u64, String> {
    let mut parts = token.split('/');
    let vertex = parts.next().unwrap_or("");
    let rest: Vec<&str> = parts.collect();
    if rest.len() > 2 || rest.iter().any(|p| !p.is_empty() && p.parse::<i64>().is_err()) {
        return Err(format!(
            "bad face vertex {token:?} (expected v, v/vt, v/vt/vn or v//vn)"
        ));
    }
    let index: i64 = vertex
        .parse()
        .map_err(|_| format!("bad face vertex {token:?}: {vertex:?} is not an integer vertex reference"))?;
    match index {
        0 => Err(format!("face vertex {token:?} is 0, but OBJ references start at 1")),
        i if i > 0 => Ok(i as u64 - 1),
        i => {
            let back = i.unsigned_abs();
            (defined as u64).checked_sub(back).ok_or_else(|| {
                format!("relative face vertex {i} reaches before the first vertex ({defined} defined so far)")
            })
        }
    }
}

/// Checks that every vertex is finite and every triangle refers to existing vertices.
fn check_surface(path: &Path, surface: &TriSurface) -> Result<(), AssetError> {
    if let Some(index) = surface.vertices.iter().position(|v| !v.iter().all(|x| x.is_finite())) {
        return Err(AssetError::NonFinite {
            path: path.to_path_buf(),
            item: "vertex".to_owned(),
            index,
        });
    }
    let limit = surface.vertices.len();
    for (index, tri) in surface.triangles.iter().enumerate() {
        if let Some(&value) = tri.iter().find(|&&v| v as usize >= limit) {
            return Err(AssetError::IndexOutOfRange {
                path: path.to_path_buf(),
                item: "triangle".to_owned(),
                index,
                value: u64::from(value),
                limit,
            });
        }
    }
    Ok(())
}

/// Writes a triangle surface as a Wavefront OBJ file (shortest round-trip coordinates,
/// 1-based faces), which [`read_obj`] reads back identically.
///
/// # Errors
/// - [`AssetError::NonFinite`] (item `vertex`) for a NaN or infinite coordinate and
///   [`AssetError::IndexOutOfRange`] (item `triangle`) for a triangle referring to a
///   vertex that does not exist (nothing is written);
/// - [`AssetError::Io`] if the file cannot be written.
pub fn write_obj(path: &Path, surface: &TriSurface) -> Result<(), AssetError> {
    check_surface(path, surface)?;
    write_file(path, |w| {
        writeln!(
            w,
            "# written by handsim: {} vertices, {} triangles",
            surface.vertices.len(),
            surface.triangles.len()
        )?;
        for v in &surface.vertices {
            writeln!(w, "v {:?} {:?} {:?}", v.x, v.y, v.z)?;
        }
        for tri in &surface.triangles {
            let [a, b, c] = tri.map(|v| u64::from(v) + 1);
            writeln!(w, "f {a} {b} {c}")?;
        }
        Ok(())
    })
}

/// Writes a triangle surface as an ASCII PLY file, optionally with one normal per vertex
/// (`double` properties `nx ny nz`).
///
/// # Errors
/// - as [`write_obj`] for the surface; [`AssetError::Invalid`] (item `normals`) if the
///   number of normals differs from the number of vertices, [`AssetError::NonFinite`]
///   (item `normal`) for a NaN or infinite normal, and [`AssetError::Invalid`] (item
///   `vertices`) for more vertices than PLY's `int` indices reach (nothing is written);
/// - [`AssetError::Io`] if the file cannot be written.
pub fn write_ply_ascii(path: &Path, surface: &TriSurface, normals: Option<&[Vector3<f64>]>) -> Result<(), AssetError> {
    check_surface(path, surface)?;
    let n = surface.vertices.len();
    if i32::try_from(n).is_err() {
        return Err(AssetError::Invalid {
            path: path.to_path_buf(),
            item: "vertices".to_owned(),
            problem: format!("{n} vertices exceed the range of PLY int indices"),
        });
    }
    if let Some(normals) = normals {
        if normals.len() != n {
            return Err(AssetError::Invalid {
                path: path.to_path_buf(),
                item: "normals".to_owned(),
                problem: format!("{} normals for {n} vertices", normals.len()),
            });
        }
        if let Some(index) = normals.iter().position(|v| !v.iter().all(|x| x.is_finite())) {
            return Err(AssetError::NonFinite {
                path: path.to_path_buf(),
                item: "normal".to_owned(),
                index,
            });
        }
    }
    write_file(path, |w| {
        writeln!(w, "ply")?;
        writeln!(w, "format ascii 1.0")?;
        writeln!(w, "comment written by handsim")?;
        writeln!(w, "element vertex {n}")?;
        for p in ["x", "y", "z"] {
            writeln!(w, "property double {p}")?;
        }
        if normals.is_some() {
            for p in ["nx", "ny", "nz"] {
                writeln!(w, "property double {p}")?;
            }
        }
        writeln!(w, "element face {}", surface.triangles.len())?;
        writeln!(w, "property list uchar int vertex_indices")?;
        writeln!(w, "end_header")?;
        for (i, v) in surface.vertices.iter().enumerate() {
            write!(w, "{:?} {:?} {:?}", v.x, v.y, v.z)?;
            if let Some(normals) = normals {
                let m = normals[i];
                write!(w, " {:?} {:?} {:?}", m.x, m.y, m.z)?;
            }
            writeln!(w)?;
        }
        for [a, b, c] in &surface.triangles {
            writeln!(w, "3 {a} {b} {c}")?;
        }
        Ok(())
    })
}
