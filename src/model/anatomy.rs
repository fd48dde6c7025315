//! The model's anatomical vocabulary: what kind of tissue an organ is, the
//! side of a tendon group, where an organ attaches to a bone, and a tendon
//! group's path. The loader reads these from a model folder's manifest; the
//! body, the pose space and the recorder read them from the model.

use nalgebra::Vector3;

use crate::mesher::Sdf;
use crate::skeleton::{BoneId, Digit};

/// What kind of tissue an organ is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OrganKind {
    /// The fat/skin envelope.
    Envelope,
    /// An intrinsic muscle.
    Muscle,
    /// A tendon group.
    Tendon,
}

/// Palmar (flexor) or dorsal (extensor) side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Palm side.
    Palmar,
    /// Back of the hand.
    Dorsal,
}

/// Where an organ attaches to a bone: the bone and points of the region, in
/// the hand frame at the neutral pose (m).
#[derive(Clone, Debug, PartialEq)]
pub struct BoneRegion {
    /// The bone.
    pub bone: BoneId,
    /// Centre of the region, m.
    pub centre: Vector3<f64>,
    /// Radius of the region, m: organ vertices within it attach to the bone.
    pub radius: f64,
}

/// A tendon group's anatomy (seed, Table 1).
#[derive(Clone, Debug, PartialEq)]
pub struct TendonGroup {
    /// The digit.
    pub digit: Digit,
    /// Palmar or dorsal.
    pub side: Side,
    /// Anatomical members, e.g. `["flexor digitorum superficialis", "flexor digitorum profundus"]`.
    pub members: Vec<String>,
    /// Neutral-pose centreline from the insertion to the wrist end, m, with the
    /// bone whose sheath holds each point (`None` past the wrist).
    pub centreline: Vec<(Vector3<f64>, Option<BoneId>)>,
    /// Radius of the tube, m.
    pub radius: f64,
}

/// The region whose ball comes nearest to `p` (the deepest inside, if `p` is
/// in several); `None` for no regions.
pub fn nearest_region<'a>(regions: &'a [BoneRegion], p: &Vector3<f64>) -> Option<&'a BoneRegion> {
    regions
        .iter()
        .min_by(|a, b| ((p - a.centre).norm() - a.radius).total_cmp(&((p - b.centre).norm() - b.radius)))
}

/// The bone that an organ vertex at `p` (neutral pose) is tied to when it lies
/// in one of `regions`: the region's bone, unless the vertex lies on the
/// surface of another bone (its SDF in `bones`, indexed by bone id, at most
/// `on_bone`), then that bone. A region ball is larger than the bone it
/// names and reaches the bones beside it, and the muscles are cut away from
/// every bone, so some of its vertices sit on another bone's surface: the
/// thenar's carpal origin reaches the base of the thumb metacarpal (where the
/// opponens inserts), the first dorsal interosseous's reaches the thumb
/// metacarpal (it arises from both metacarpals). Tied to the region's bone, such
/// a vertex stays put while the other bone turns into it (at the level-0
/// thumb opposition a thenar vertex ends 1.4 mm inside the thumb
/// metacarpal). `None` when `p` is in no region.
pub fn region_tie_bone<S: Sdf>(regions: &[BoneRegion], p: &Vector3<f64>, bones: &[S], on_bone: f64) -> Option<BoneId> {
    let region = nearest_region(regions, p).filter(|r| (p - r.centre).norm() <= r.radius)?;
    let own = bones
        .get(region.bone.0 as usize)
        .map_or(f64::INFINITY, |s| s.distance(p));
    let surface = bones
        .iter()
        .enumerate()
        .map(|(b, s)| (b, s.distance(p)))
        .filter(|&(b, d)| b != region.bone.0 as usize && d <= on_bone && d < own)
        .min_by(|a, b| a.1.total_cmp(&b.1));
    Some(surface.map_or(region.bone, |(b, _)| BoneId(b as u16)))
}
