//! Contact of the skin with rigid objects (a ball in the hand, a cylinder
//! grasped, a table pressed): the skin does not pass into them, and each
//! object feels the skin's push.
//!
//! **Method.** The penalty planes of the skin's self-contact
//! ([`super::self_contact`], after McAdams et al. 2011), against an
//! object's surface instead of other skin: every skin point
//! ([`super::skin_samples`]: vertices, edge midpoints, triangle centroids)
//! carries a unilateral plane spring ([`crate::fem::Attachment::contact`],
//! energy $\frac{k}{2}\min(0, g)^2$, $g = n^T(x_p - t)$, finite-difference
//! tested with the assembly). A point within
//! [`super::BodySettings::object_contact_margin`] of an object, or inside it,
//! gets the tangent plane of the object's nearest surface point $q$ (parry's
//! point projection on the collider's shape), moved out along its outward
//! normal $n$ by the gap $\delta$ ([`super::BodySettings::object_contact_gap`]):
//! $t = q + \delta\,n$. The nearest object wins where two are within reach.
//! The planes are placed with the other contact planes (the frame's first
//! Newton steps and the contact rounds of [`super::HandBody::solve`]), so the
//! plane follows a curved object's surface as the skin slides over it.
//!
//! The stiffness is $k = c\,\mu\,\bar h$ of the skin
//! ([`super::BodySettings::object_contact`] $c$): under a load $f$ a point
//! sits $f/k$ behind its plane, $f/k - \delta$ inside the object.
//!
//! **What an object feels.** The spring's force on the skin is
//! $-k\,\min(0, g)\,n$; the object feels the opposite, and the sum over the
//! pressed points (those with $g < 0$) is the contact force on the object,
//! with its torque about the object's origin. The contact area is the sum
//! of the pressed points' shares of the skin's area ([`super::skin_samples`]).
//!
//! # References
//! - McAdams, A., Zhu, Y., Selle, A., Empey, M., Tamstorf, R., Teran, J.,
//!   Sifakis, E. (2011). Efficient elasticity for character skinning with
//!   contact and collisions. ACM TOG 30(4), 37.

use nalgebra::{Isometry3, Vector3};
use rapier3d_f64::parry::shape::SharedShape;
use rayon::prelude::*;

use super::BodySettings;
use super::skin_samples::{Sample, skin_samples};
use crate::fem::Attachment;
use crate::math::{dvec3, vector3};
use crate::skeleton::articulation::to_rapier;

/// A rigid object the skin touches: its shape (a parry shape, as a rapier
/// collider holds it) at its pose in the hand frame.
#[derive(Clone)]
pub struct ContactObject {
    /// The collider's shape.
    pub shape: SharedShape,
    /// Its pose (world from shape), hand frame.
    pub pose: Isometry3<f64>,
}

impl std::fmt::Debug for ContactObject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ContactObject")
            .field("shape", &self.shape.shape_type())
            .field("pose", &self.pose)
            .finish()
    }
}

impl ContactObject {
    /// Signed distance of `p` to the surface (negative inside), the nearest
    /// surface point and the outward normal there; `None` where `p` is on
    /// the surface to rounding (no normal).
    pub fn nearest(&self, p: &Vector3<f64>) -> Option<(f64, Vector3<f64>, Vector3<f64>)> {
        let proj = self.shape.project_point(&to_rapier(&self.pose), dvec3(p), false);
        let q = vector3(proj.point);
        let d = (p - q).norm();
        let n = ((p - q) / d).try_normalize(1e-12)?;
        Some(if proj.is_inside { (-d, q, -n) } else { (d, q, n) })
    }

    /// The object's bounding box grown by `margin`, hand frame.
    fn reach(&self, margin: f64) -> (Vector3<f64>, Vector3<f64>) {
        let aabb = self.shape.compute_aabb(&to_rapier(&self.pose));
        let m = Vector3::repeat(margin);
        (vector3(aabb.mins) - m, vector3(aabb.maxs) + m)
    }

    /// The object within `margin` of `p` (or containing it) whose surface is
    /// nearest, with what [`Self::nearest`] gives; `reach` holds each
    /// object's [`Self::reach`] for that margin.
    fn closest(
        objects: &[ContactObject],
        reach: &[(Vector3<f64>, Vector3<f64>)],
        p: &Vector3<f64>,
        margin: f64,
    ) -> Option<(usize, f64, Vector3<f64>, Vector3<f64>)> {
        objects
            .iter()
            .zip(reach)
            .enumerate()
            .filter(|(_, (_, (lo, hi)))| (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k]))
            .map(|(i, (o, _))| (i, o))
            .filter_map(|(i, o)| o.nearest(p).map(|(d, q, n)| (i, d, q, n)))
            .filter(|&(_, d, _, _)| d < margin)
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// A skin point near an object: the object, the point's signed distance to
/// it, where the point is, and the spring's push on the skin when pressed.
type Near = (usize, f64, Vector3<f64>, Option<Vector3<f64>>);

/// One skin point's spring.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ObjectSpring {
    attachment: usize,
    sample: Sample,
    /// Its share of the skin's area at rest, m².
    area: f64,
    /// Stiffness when in contact, N/m.
    stiffness: f64,
}

/// The skin's springs against objects.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct ObjectContact {
    springs: Vec<ObjectSpring>,
}

/// What the skin does to one object after a solve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ObjectContactReport {
    /// The skin's total force on the object, N (hand frame).
    pub force: Vector3<f64>,
    /// Its torque about the object's origin, N m.
    pub torque: Vector3<f64>,
    /// The sum of the pressed points' force magnitudes, N: the grip's
    /// normal force, where the net force of a wrap grasp cancels.
    pub normal_force: f64,
    /// The skin points pressed against the object (their plane springs in
    /// compression), where they are, m.
    pub points: Vec<Vector3<f64>>,
    /// The pressed points' share of the skin's area, m².
    pub area: f64,
    /// The deepest skin point inside the object, m (0: none inside).
    pub max_depth: f64,
}

impl ObjectContact {
    /// A spring of stiffness `stiffness` at every point of the skin
    /// `triangles` whose corners `free` admits, pushed onto `atts`.
    pub fn new(
        triangles: &[[u32; 3]],
        x: &[Vector3<f64>],
        free: impl Fn(usize) -> bool,
        stiffness: f64,
        atts: &mut Vec<Attachment>,
    ) -> Self {
        let springs = skin_samples(triangles, x, free)
            .into_iter()
            .map(|(sample, area)| {
                atts.push(sample.attachment(x));
                ObjectSpring {
                    attachment: atts.len() - 1,
                    sample,
                    area,
                    stiffness,
                }
            })
            .collect();
        Self { springs }
    }

    /// Places the planes of the skin at `x` against `objects` (module docs);
    /// returns how many points have one.
    pub fn place(
        &self,
        objects: &[ContactObject],
        settings: &BodySettings,
        atts: &mut [Attachment],
        x: &[Vector3<f64>],
    ) -> usize {
        if objects.is_empty() {
            // no object: every spring off, without a search
            for s in &self.springs {
                atts[s.attachment].stiffness = 0.0;
            }
            return 0;
        }
        let margin = settings.object_contact_margin;
        let reach: Vec<_> = objects.iter().map(|o| o.reach(margin)).collect();
        let planes: Vec<Option<(Vector3<f64>, Vector3<f64>)>> = self
            .springs
            .par_iter()
            .map(|s| {
                let p = s.sample.at(x);
                ContactObject::closest(objects, &reach, &p, margin).map(|(_, _, q, n)| (q, n))
            })
            .collect();
        let mut near = 0;
        for (s, plane) in self.springs.iter().zip(planes) {
            let att = &mut atts[s.attachment];
            match plane {
                Some((q, n)) => {
                    att.normal = Some(n);
                    att.target = q + n * settings.object_contact_gap;
                    att.stiffness = s.stiffness;
                    near += 1;
                }
                None => att.stiffness = 0.0,
            }
        }
        near
    }

    /// What the skin at `x` does to each of `objects` (module docs).
    pub fn report(
        &self,
        objects: &[ContactObject],
        settings: &BodySettings,
        atts: &[Attachment],
        x: &[Vector3<f64>],
    ) -> Vec<ObjectContactReport> {
        let mut out = vec![ObjectContactReport::default(); objects.len()];
        if objects.is_empty() {
            return out;
        }
        let margin = settings.object_contact_margin.max(settings.object_contact_gap);
        let reach: Vec<_> = objects.iter().map(|o| o.reach(margin)).collect();
        let found: Vec<Option<Near>> = self
            .springs
            .par_iter()
            .map(|s| {
                let p = s.sample.at(x);
                let (i, d, _, _) = ContactObject::closest(objects, &reach, &p, margin)?;
                let att = &atts[s.attachment];
                let n = att.normal?;
                let g = n.dot(&(p - att.target));
                // the spring's push on the skin, when pressed
                let push = (att.stiffness > 0.0 && g < 0.0).then(|| n * (-att.stiffness * g));
                Some((i, d, p, push))
            })
            .collect();
        for (s, f) in self.springs.iter().zip(found) {
            let Some((i, d, p, push)) = f else { continue };
            let r = &mut out[i];
            r.max_depth = r.max_depth.max(-d);
            if let Some(push) = push {
                let on_object = -push;
                r.force += on_object;
                r.normal_force += on_object.norm();
                r.torque += (p - objects[i].pose.translation.vector).cross(&on_object);
                r.points.push(p);
                r.area += s.area;
            }
        }
        out
    }
}
