//! Point location in a tet mesh: which tet contains a point, with its
//! barycentric coordinates.
//!
//! A uniform grid of cells (about two mean edge lengths wide) lists the tets
//! whose bounding boxes overlap each cell; a query tests the tets of its cell
//! and keeps the one in which the point is deepest (largest smallest
//! barycentric coordinate), so that a point on a shared face or slightly
//! outside (within `tolerance`, in barycentric units) is still found.

use nalgebra::Vector3;

use super::attachment::barycentric;
use super::mesh::Tet4;

/// A grid over the tets of a mesh.
#[derive(Clone, Debug)]
pub struct TetLocator {
    origin: Vector3<f64>,
    cell: f64,
    dims: [usize; 3],
    /// CSR: tets of cell c are `tets[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    tets: Vec<u32>,
}

impl TetLocator {
    /// Builds the grid for `tets` over `vertices` (the positions the queries refer to).
    pub fn new(vertices: &[Vector3<f64>], tets: &[Tet4]) -> Self {
        let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
        let mut edge = 0.0;
        for t in tets {
            for &v in t {
                lo = lo.inf(&vertices[v as usize]);
                hi = hi.sup(&vertices[v as usize]);
            }
            edge += (vertices[t[1] as usize] - vertices[t[0] as usize]).norm();
        }
        if tets.is_empty() {
            return Self {
                origin: Vector3::zeros(),
                cell: 1.0,
                dims: [1, 1, 1],
                start: vec![0, 0],
                tets: Vec::new(),
            };
        }
        let extent = hi - lo;
        let mut cell = (2.0 * edge / tets.len() as f64)
            .max(extent.max() * 1e-3)
            .max(f64::MIN_POSITIVE);
        // keep the grid to at most ~4 cells per tet
        while (extent / cell).map(|e| e.floor() + 1.0).product() > 4.0 * tets.len() as f64 + 64.0 {
            cell *= 1.5;
        }
        let dims = [0, 1, 2].map(|k| (extent[k] / cell).floor() as usize + 1);
        let index = |c: [usize; 3]| (c[2] * dims[1] + c[1]) * dims[0] + c[0];
        let to_cell =
            |p: &Vector3<f64>| [0, 1, 2].map(|k| (((p[k] - lo[k]) / cell).floor().max(0.0) as usize).min(dims[k] - 1));
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); dims[0] * dims[1] * dims[2]];
        for (ti, t) in tets.iter().enumerate() {
            let (mut a, mut b) = (vertices[t[0] as usize], vertices[t[0] as usize]);
            for &v in &t[1..] {
                a = a.inf(&vertices[v as usize]);
                b = b.sup(&vertices[v as usize]);
            }
            let (ca, cb) = (to_cell(&a), to_cell(&b));
            for z in ca[2]..=cb[2] {
                for y in ca[1]..=cb[1] {
                    for x in ca[0]..=cb[0] {
                        lists[index([x, y, z])].push(ti as u32);
                    }
                }
            }
        }
        let mut start = Vec::with_capacity(lists.len() + 1);
        let mut flat = Vec::new();
        start.push(0);
        for l in lists {
            flat.extend(l);
            start.push(flat.len() as u32);
        }
        Self {
            origin: lo,
            cell,
            dims,
            start,
            tets: flat,
        }
    }

    /// The tet that contains `p` (the one it is deepest in, if several) and the
    /// barycentric coordinates, or `None` when no tet contains it to within
    /// `tolerance` (barycentric units: a coordinate may be as low as −tolerance).
    pub fn locate(
        &self,
        vertices: &[Vector3<f64>],
        tets: &[Tet4],
        p: &Vector3<f64>,
        tolerance: f64,
    ) -> Option<(usize, [f64; 4])> {
        let rel = (p - self.origin) / self.cell;
        let mut c = [0usize; 3];
        for k in 0..3 {
            // also rejects NaN
            if !(0.0..self.dims[k] as f64).contains(&rel[k]) {
                return None;
            }
            c[k] = rel[k] as usize;
        }
        let cell = (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0];
        let mut best: Option<(usize, [f64; 4], f64)> = None;
        for &t in &self.tets[self.start[cell] as usize..self.start[cell + 1] as usize] {
            let w = barycentric(vertices, &tets[t as usize], p);
            let depth = w.iter().copied().fold(f64::INFINITY, f64::min);
            if depth >= -tolerance && best.is_none_or(|b| depth > b.2) {
                best = Some((t as usize, w, depth));
            }
        }
        best.map(|(t, w, _)| (t, w))
    }
}
