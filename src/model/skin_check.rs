//! Whether a model's drawn skin is whole and holds its anatomy at rest
//! ([`SkinReport::of`], what `handsim check` prints): the topology of the
//! skin as drawn (the envelope's render surface, else its outer boundary;
//! [`crate::geometry::SurfaceTopology`]), its folded and self-intersecting
//! triangles, and the bone, muscle and tendon surface vertices outside it
//! by more than [`OUTSIDE_TOLERANCE`] (exact signed distance, confirmed by
//! the winding number; [`crate::geometry::SignedDistance`]).

use nalgebra::{Point3, Vector3};

use super::HandModel;
use super::anatomy::OrganKind;
use crate::geometry::{SignedDistance, SurfaceTopology, folded_triangles, self_intersections};
use crate::skeleton::{Pose, bone_surface};

/// A vertex farther than this outside the skin shows through it, m (0.2 mm).
pub const OUTSIDE_TOLERANCE: f64 = 0.2e-3;

/// The drawn skin of a model at rest (module docs).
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
    /// Per class (bones, muscles, tendons): surface vertices more than
    /// [`OUTSIDE_TOLERANCE`] outside the skin, and the largest distance
    /// outside (m, 0 when none is outside).
    pub outside: [(usize, f64); 3],
}

impl SkinReport {
    /// The report of `model` at rest; `None` without an envelope.
    pub fn of(model: &HandModel) -> Option<Self> {
        let envelope = model.organs.iter().find(|o| o.kind == OrganKind::Envelope)?;
        let skin = envelope.display_surface(&envelope.mesh.vertices);
        let mut out = Self {
            organ: envelope.name.clone(),
            topology: SurfaceTopology::of(&skin),
            folded: folded_triangles(&skin).len(),
            intersecting: self_intersections(&skin).len(),
            outside: [(0, 0.0); 3],
        };
        let sd = SignedDistance::new(skin);
        let rest = model.skeleton.forward_kinematics(&Pose::default());
        let mut points: Vec<(usize, Vector3<f64>)> = Vec::new();
        for (b, t) in model.skeleton.bones.iter().zip(&rest) {
            points.extend(
                bone_surface(b)
                    .vertices
                    .iter()
                    .map(|p| (0, (t * Point3::from(*p)).coords)),
            );
        }
        for o in &model.organs {
            let class = match o.kind {
                OrganKind::Envelope => continue,
                OrganKind::Muscle => 1,
                OrganKind::Tendon => 2,
            };
            let mut used: Vec<u32> = o.surface.iter().flatten().copied().collect();
            used.sort_unstable();
            used.dedup();
            points.extend(used.iter().map(|&v| (class, o.mesh.vertices[v as usize])));
        }
        for (class, p) in points {
            if let Some(d) = sd.outside(&p) {
                out.outside[class].0 += usize::from(d > OUTSIDE_TOLERANCE);
                out.outside[class].1 = out.outside[class].1.max(d);
            }
        }
        Some(out)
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
        for (name, (n, d)) in ["bones", "muscles", "tendons"].iter().zip(&self.outside) {
            write!(f, " {name} {n} (deepest {:.2} mm)", d * 1e3)?;
        }
        Ok(())
    }
}
