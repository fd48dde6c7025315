//! Triangle surfaces.

use nalgebra::Vector3;

/// A triangle surface: vertex positions and triangles of 0-based vertex indices
/// (counter-clockwise seen from outside for a closed, outward-oriented surface).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriSurface {
    /// Vertex positions.
    pub vertices: Vec<Vector3<f64>>,
    /// Triangles, as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

impl TriSurface {
    /// The surface of triangles `faces` (indices into `vertices`) with only
    /// the vertices they use, renumbered in the order of first use.
    pub fn compact(vertices: &[Vector3<f64>], faces: &[[u32; 3]]) -> Self {
        let mut map = vec![u32::MAX; vertices.len()];
        let mut out = Self {
            vertices: Vec::new(),
            triangles: Vec::with_capacity(faces.len()),
        };
        for f in faces {
            out.triangles.push(f.map(|v| {
                if map[v as usize] == u32::MAX {
                    map[v as usize] = out.vertices.len() as u32;
                    out.vertices.push(vertices[v as usize]);
                }
                map[v as usize]
            }));
        }
        out
    }
}
