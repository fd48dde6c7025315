//! Whether a model's drawn skin is whole and holds its anatomy, at rest
//! ([`SkinReport::of`], what `handsim check` prints) or posed
//! ([`SkinReport::posed`], per frame): the topology of the skin as drawn
//! (the envelope's render surface, else its outer boundary;
//! [`crate::geometry::SurfaceTopology`]), its folded and self-intersecting
//! triangles, and the bone, muscle and tendon surface vertices (as drawn)
//! outside it by more than [`OUTSIDE_TOLERANCE`] (exact signed distance,
//! confirmed by the winding number; [`crate::geometry::SignedDistance`]).

use nalgebra::{Isometry3, Point3, Vector3};

use super::HandModel;
use super::anatomy::OrganKind;
use crate::geometry::{SignedDistance, SurfaceTopology, folded_triangles, self_intersections};
use crate::skeleton::bone_surface;

/// A vertex farther than this outside the skin shows through it, m (0.2 mm).
pub const OUTSIDE_TOLERANCE: f64 = 0.2e-3;

/// The classes of what must stay inside the skin, in [`SkinReport::outside`]'s order.
pub const CLASSES: [&str; 3] = ["bones", "muscles", "tendons"];

/// One organ's vertices outside the skin.
#[derive(Clone, Debug, PartialEq)]
pub struct OrganOutside {
    /// Organ name, or `bones` for the skeleton.
    pub name: String,
    /// Surface vertices more than [`OUTSIDE_TOLERANCE`] outside.
    pub count: usize,
    /// The largest distance outside, m.
    pub deepest: f64,
}

/// The drawn skin of a model at rest or posed (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct SkinReport {
    /// Name of the envelope organ.
    pub organ: String,
    /// Topology of the drawn skin.
    pub topology: SurfaceTopology,
    /// Folded triangles.
    pub folded: usize,
    /// Pairs of triangles that intersect.
    pub intersecting: usize,
    /// Per class ([`CLASSES`]): surface vertices more than
    /// [`OUTSIDE_TOLERANCE`] outside the skin, and the largest distance
    /// outside (m, 0 when none is outside).
    pub outside: [(usize, f64); 3],
    /// The organs with a vertex more than [`OUTSIDE_TOLERANCE`] outside, in
    /// the model's order (the bones last).
    pub organs: Vec<OrganOutside>,
    /// The point farthest outside the skin and its distance (m), if any is.
    pub deepest: Option<(Vector3<f64>, f64)>,
}

impl SkinReport {
    /// The report of `model` at rest; `None` without an envelope.
    pub fn of(model: &HandModel) -> Option<Self> {
        let rest = model.skeleton.rest_transforms();
        let x: Vec<&[Vector3<f64>]> = model.organs.iter().map(|o| o.mesh.vertices.as_slice()).collect();
        Self::posed(model, &x, &rest)
    }

    /// The report with organ `i`'s mesh vertices at `x[i]` (the model's
    /// order) and the bones at `bones` (hand from bone, the skeleton's
    /// order); `None` without an envelope or if `x` does not match the
    /// organs.
    pub fn posed(model: &HandModel, x: &[&[Vector3<f64>]], bones: &[Isometry3<f64>]) -> Option<Self> {
        if x.len() != model.organs.len()
            || bones.len() != model.skeleton.bones.len()
            || model
                .organs
                .iter()
                .zip(x)
                .any(|(o, x)| o.mesh.vertices.len() != x.len())
        {
            return None;
        }
        let e = model.organs.iter().position(|o| o.kind == OrganKind::Envelope)?;
        let skin = model.organs[e].posed_display_surface(x[e], bones);
        let mut out = Self {
            organ: model.organs[e].name.clone(),
            topology: SurfaceTopology::of(&skin),
            folded: folded_triangles(&skin).len(),
            intersecting: self_intersections(&skin).len(),
            outside: [(0, 0.0); 3],
            organs: Vec::new(),
            deepest: None,
        };
        let sd = SignedDistance::new(skin);
        let mut parts: Vec<(usize, &str, Vec<Vector3<f64>>)> = Vec::new();
        for (o, x) in model.organs.iter().zip(x) {
            let class = match o.kind {
                OrganKind::Envelope => continue,
                OrganKind::Muscle => 1,
                OrganKind::Tendon => 2,
            };
            parts.push((class, &o.name, o.posed_display_surface(x, bones).vertices));
        }
        let skeleton: Vec<Vector3<f64>> = model
            .skeleton
            .bones
            .iter()
            .zip(bones)
            .flat_map(|(b, t)| {
                bone_surface(b)
                    .vertices
                    .into_iter()
                    .map(move |p| (t * Point3::from(p)).coords)
            })
            .collect();
        parts.push((0, "bones", skeleton));
        for (class, name, points) in parts {
            let mut organ = OrganOutside {
                name: name.to_string(),
                count: 0,
                deepest: 0.0,
            };
            for p in points {
                let Some(d) = sd.outside(&p) else { continue };
                out.outside[class].1 = out.outside[class].1.max(d);
                if out.deepest.is_none_or(|(_, e)| d > e) {
                    out.deepest = Some((p, d));
                }
                if d > OUTSIDE_TOLERANCE {
                    out.outside[class].0 += 1;
                    organ.count += 1;
                    organ.deepest = organ.deepest.max(d);
                }
            }
            if organ.count > 0 {
                out.organs.push(organ);
            }
        }
        Some(out)
    }

    /// Vertices more than [`OUTSIDE_TOLERANCE`] outside, over every class.
    pub fn vertices_outside(&self) -> usize {
        self.outside.iter().map(|o| o.0).sum()
    }

    /// True when the skin is a closed 2-manifold without self-intersections,
    /// at most 0.1 % of its triangles folded, and nothing is more than
    /// [`OUTSIDE_TOLERANCE`] outside it.
    pub fn is_whole(&self) -> bool {
        self.topology.is_closed_manifold()
            && self.intersecting == 0
            && self.folded as f64 <= 1e-3 * self.topology.triangles as f64
            && self.outside.iter().all(|o| o.0 == 0)
    }
}

impl std::fmt::Display for SkinReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "drawn skin ({}): {}", self.organ, self.topology)?;
        write!(
            f,
            "  {} folded triangles, {} self-intersecting pairs; outside it by more than {:.1} mm at rest:",
            self.folded,
            self.intersecting,
            OUTSIDE_TOLERANCE * 1e3
        )?;
        for (name, (n, d)) in CLASSES.iter().zip(&self.outside) {
            write!(f, " {name} {n} (deepest {:.2} mm)", d * 1e3)?;
        }
        Ok(())
    }
}
