//! The soft-tissue organs of the procedural hand as signed distance functions
//! in the neutral pose (hand frame, metres; see [`crate::skeleton::anatomy`]).
//!
//! - The **fat/skin envelope**: a smooth union of tapered capsules around every
//!   bone (finger soft tissue about 4–5 mm thick over the phalanges, with a
//!   finger pulp of 4.5 mm beyond each distal phalanx — the literature table
//!   gives 3.7–5.7 mm), a palm slab that is thicker palmarly (about 12 mm) than
//!   dorsally (about 6 mm), thenar and hypothenar eminences, the wrist and a
//!   forearm stump, holding every bone grown by [`BONE_COVER`] and every
//!   tendon grown by [`TENDON_COVER`]. The bones are embedded in it,
//!   not cut out of it, so that its boundary is the skin alone.
//! - **Intrinsic muscles** (merged where the groups act together): thenar group
//!   (abductor and flexor pollicis brevis, opponens pollicis), adductor
//!   pollicis, hypothenar group (abductor, flexor and opponens digiti minimi),
//!   four dorsal interossei, three palmar interossei, four lumbricals; each
//!   with its origin and insertion bones and the points of those regions.
//! - The **10 tendon groups** of the seed's Table 1: per digit one palmar
//!   (flexor) and one dorsal (extensor) group, each a slender tube along the
//!   bones from its insertion to beyond the wrist ([`TENDON_END_MM`]), where
//!   it ends in a forearm stump ([`WRIST_END_MM`]) that holds it as it slides
//!   out of the hand when the digit flexes.
//!
//! Shapes are hand-built approximations of anatomy-atlas geometry, not
//! segmentations; every dimension is a documented constant here.
//!
//! Materials (stable neo-Hookean, ν = 0.45 unless stated):
//! - fat/skin envelope E = 15 kPa: subcutaneous fat is about 1–4 kPa (Samani
//!   et al. 2003), the thin skin much stiffer (0.1–1 MPa); lumped into one
//!   soft layer, ν = 0.48: fat is mostly water and nearly incompressible
//!   (finite-element models of soft tissue take 0.49–0.499); 0.48 stops short
//!   of locking the linear tets. With 0.45 the palmar fat of the level-0 fist
//!   compresses until 3 tets at the PIP creases invert (the last 3 of 30
//!   frames); with 0.48 it bulges aside and none does;
//! - muscle E = 50 kPa: relaxed skeletal muscle, transverse stiffness of tens
//!   of kPa (Gennisson et al. 2005, shear-wave elastography);
//! - tendon E = 5 MPa, ν = 0.4: real tendon is about 1.2 GPa (Maganaris & Paul
//!   1999); 100× muscle keeps it practically inextensible at the loads of
//!   posing while the Hessian stays well conditioned (a modelling choice).
//!
//! # References
//! - Samani, A., Bishop, J., Luginbuhl, C., Plewes, D. (2003). Measuring the elastic modulus of ex vivo small tissue samples. Phys. Med. Biol. 48.
//! - Gennisson, J.-L. et al. (2005). Viscoelastic and anisotropic mechanical properties of in vivo muscle tissue assessed by supersonic shear imaging. Ultrasound Med. Biol. 36(5).
//! - McAdams, A., Zhu, Y., Selle, A., Empey, M., Tamstorf, R., Teran, J., Sifakis, E. (2011). Efficient elasticity for character skinning with contact and collisions. ACM TOG 30(4).
//! - Maganaris, C., Paul, J. (1999). In vivo human tendon mechanical properties. J. Physiol. 521(1).
//! - Zheng, M. et al. (2022). Simulation of hand anatomy using medical imaging, supplementary Table 1 (tendon groups).

use nalgebra::{Isometry3, Point3, Vector3};

pub use super::tendons::{DORSAL_JOINT_GAP_MM, PALMAR_JOINT_GAP_MM, TENDON_CLEARANCE, TENDON_END_MM, tendons};
use crate::fem::Material;
use crate::mesher::{BoxSdf, Ellipsoid, RoundCone, SdfExt, union_all};
use crate::model::anatomy::{BoneRegion, OrganKind, TendonGroup};
use crate::model::bone_shape::{bone_sdfs, rest_bones_sdf};
use crate::skeleton::{BoneId, Digit, HandSkeleton, Segment};

/// One organ: name, tissue, shape, material, attachments.
pub struct OrganSpec {
    /// Name, e.g. `thenar`, `tendon_index_palmar`, `skin`.
    pub name: String,
    /// Tissue kind.
    pub kind: OrganKind,
    /// The volume, neutral pose.
    pub sdf: BoxSdf,
    /// Material.
    pub material: Material,
    /// Origin regions (muscles), empty otherwise.
    pub origin: Vec<BoneRegion>,
    /// Insertion regions (muscles and tendons).
    pub insertion: Vec<BoneRegion>,
    /// Tendon anatomy, for tendon groups.
    pub tendon: Option<TendonGroup>,
    /// Smallest radius of the shape, m: the mesher's spacing must not exceed it.
    pub feature_size: f64,
    /// Rigid volumes embedded in the organ (the bones, in the envelope): its
    /// tets that lie wholly inside one of them are not meshed, since every
    /// vertex of such a tet is tied to that bone and the tet cannot deform.
    pub embedded: Vec<BoxSdf>,
    /// Balls (centre, radius, m) where the mesh is graded finer at the skin
    /// (the envelope: around the digits' joints, whose skin bends most).
    pub graded: Vec<(Vector3<f64>, f64)>,
}

impl<'a> From<&'a OrganSpec> for crate::posespace::OrganAnatomy<'a> {
    fn from(o: &'a OrganSpec) -> Self {
        Self {
            kind: o.kind,
            origin: &o.origin,
            insertion: &o.insertion,
            tendon: o.tendon.as_ref(),
        }
    }
}

impl std::fmt::Debug for OrganSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrganSpec")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .finish()
    }
}

/// Fat/skin Young's modulus, Pa.
pub const FAT_YOUNG: f64 = 15e3;
/// Fat/skin Poisson ratio (nearly incompressible; module docs).
pub const FAT_POISSON: f64 = 0.48;
/// Muscle Young's modulus, Pa.
pub const MUSCLE_YOUNG: f64 = 50e3;
/// Tendon Young's modulus, Pa.
pub const TENDON_YOUNG: f64 = 5e6;
/// Finger pulp beyond the distal phalanx tip, m.
pub const PULP: f64 = 4.5e-3;

pub(super) const MM: f64 = 1e-3;

fn smooth_union_all(mut parts: Vec<BoxSdf>, k: f64) -> BoxSdf {
    let mut acc = parts.remove(0);
    for p in parts {
        acc = acc.smooth_union(p, k).boxed();
    }
    acc
}

/// A point in a bone's frame (y along the bone, z palmar) at the neutral pose.
pub(super) fn at(t: &[Isometry3<f64>], b: BoneId, x: f64, y: f64, z: f64) -> Vector3<f64> {
    (t[b.0 as usize] * Point3::new(x, y, z)).coords
}

pub(super) fn bone(sk: &HandSkeleton, d: Digit, s: Segment) -> BoneId {
    sk.find(Some(d), s).map_or(BoneId(0), |b| b.id)
}

/// A digit's bones, metacarpal first.
pub(super) fn digit_chain(sk: &HandSkeleton, d: Digit) -> Vec<BoneId> {
    let segs: &[Segment] = if d == Digit::Thumb {
        &[Segment::Metacarpal, Segment::Proximal, Segment::Distal]
    } else {
        &[Segment::Metacarpal, Segment::Proximal, Segment::Middle, Segment::Distal]
    };
    segs.iter().map(|&s| bone(sk, d, s)).collect()
}

/// The fat/skin envelope: the whole hand volume, bones included, neutral
/// pose. The bones are embedded in it rather than cut out of it: its vertices
/// inside a bone are tied to that bone (the body's rule for tissue on a
/// bone), so that its only boundary is the skin, closed, wherever the tissue
/// over a bone is thinner than the lattice (McAdams et al. 2011 embed a
/// character's bones in its tissue lattice the same way).
pub fn envelope(sk: &HandSkeleton) -> OrganSpec {
    let sdf = hand_volume(sk);
    OrganSpec {
        name: "skin".into(),
        kind: OrganKind::Envelope,
        sdf,
        material: Material::stable_neo_hookean(FAT_YOUNG, FAT_POISSON).expect("valid constants"),
        // the forearm goes on beyond the stump's end, on the radius and ulna,
        // which move with the carpus (the root): the end is held there, or
        // the stump would hang as a soft mode
        origin: vec![region(
            BoneId(0),
            Vector3::new(0.0, WRIST_END_MM - 30.0, 2.0) * MM,
            27.0 * MM,
        )],
        insertion: Vec::new(),
        tendon: None,
        feature_size: 4.0 * MM,
        embedded: bone_sdfs(sk, &sk.rest_transforms()),
        graded: joint_balls(sk),
    }
}

/// Beyond the bone's radius at a joint, how far the graded ball around the
/// joint reaches, m.
pub const JOINT_GRADING_REACH: f64 = 3.0 * MM;

/// A ball around each joint of the digits (MCP, PIP, DIP; the thumb's MCP
/// and IP): the joint centre, and the proximal bone's end radius plus
/// [`JOINT_GRADING_REACH`]. The skin there wraps the joint when it flexes.
pub fn joint_balls(sk: &HandSkeleton) -> Vec<(Vector3<f64>, f64)> {
    let t = sk.rest_transforms();
    let mut out = Vec::new();
    for d in Digit::ALL {
        let chain = digit_chain(sk, d);
        for w in chain.windows(2) {
            let r = sk.bones[w[0].0 as usize].radii.1;
            out.push((t[w[1].0 as usize].translation.vector, r + JOINT_GRADING_REACH));
        }
    }
    out
}

/// The whole hand's volume (bones included), neutral pose.
pub fn hand_volume(sk: &HandSkeleton) -> BoxSdf {
    let t = sk.rest_transforms();
    let mut parts: Vec<BoxSdf> = Vec::new();
    for d in Digit::ALL {
        let chain = digit_chain(sk, d);
        for (i, &b) in chain.iter().enumerate() {
            let bone = &sk.bones[b.0 as usize];
            let (r0, r1) = bone.radii;
            let is_meta = i == 0;
            let is_tip = i == chain.len() - 1;
            if is_meta && d != Digit::Thumb {
                // palm: thick palmar pad, thin dorsal layer (centre shifted palmar)
                parts.push(
                    RoundCone::new(
                        at(&t, b, 0.0, 0.2 * bone.length, 3.5 * MM),
                        at(&t, b, 0.0, bone.length, 3.0 * MM),
                        12.0 * MM,
                        10.5 * MM,
                    )
                    .boxed(),
                );
            } else {
                let end = if is_tip {
                    bone.length + PULP - 4.0 * MM
                } else {
                    bone.length
                };
                let thick = if is_meta { 9.0 * MM } else { 4.5 * MM };
                parts.push(
                    RoundCone::new(
                        at(&t, b, 0.0, 0.0, 0.8 * MM),
                        at(&t, b, 0.0, end, 1.0 * MM),
                        r0 + thick,
                        r1 + 4.0 * MM,
                    )
                    .boxed(),
                );
            }
        }
    }
    // thenar and hypothenar eminences, wrist
    parts.push(Ellipsoid::new(Vector3::new(20.0, 22.0, 9.0) * MM, Vector3::new(13.0, 20.0, 11.0) * MM).boxed());
    parts.push(Ellipsoid::new(Vector3::new(-22.0, 30.0, 8.0) * MM, Vector3::new(10.0, 24.0, 10.0) * MM).boxed());
    parts.push(
        RoundCone::new(
            Vector3::new(0.0, WRIST_END_MM, 2.0) * MM,
            Vector3::new(0.0, 12.0, 2.0) * MM,
            18.0 * MM,
            20.0 * MM,
        )
        .boxed(),
    );
    // every bone and tendon at least BONE_COVER / TENDON_COVER under the skin
    let tendons = union_all(
        tendons(sk)
            .into_iter()
            .map(|t| t.sdf.offset(TENDON_COVER).boxed())
            .collect(),
    );
    // (blended in, so that the skin over a tendon is a broad ridge the
    // render surface's lattice resolves, not a groove-edged tube)
    smooth_union_all(parts, 6.0 * MM)
        .union(rest_bones_sdf(sk).offset(BONE_COVER))
        .smooth_union(tendons, 3.0 * MM)
        .boxed()
}

/// Where the forearm stump's axis ends, mm (the hand frame's y; the stump's
/// round end lies 18 mm beyond): far enough that the tendon groups, which
/// end [`TENDON_END_MM`], stay inside as they slide out of the hand in a
/// fist.
pub const WRIST_END_MM: f64 = -55.0;

/// The least soft tissue over a tendon at rest, m.
pub const TENDON_COVER: f64 = 1.5 * MM;

/// The least soft tissue over a bone at rest, m: the hand volume holds every
/// bone grown by this much (the thinnest dorsal tissue over the phalanges is
/// about 2 mm, see the module docs).
pub const BONE_COVER: f64 = 1.5 * MM;

/// Depth below the skin that muscles are kept from, m.
pub const MUSCLE_SKIN_CLEARANCE: f64 = 1.0 * MM;

fn muscle(
    name: &str,
    a: Vector3<f64>,
    b: Vector3<f64>,
    r0: f64,
    r1: f64,
    origin: BoneRegion,
    insertion: BoneRegion,
) -> OrganSpec {
    OrganSpec {
        name: name.into(),
        kind: OrganKind::Muscle,
        sdf: RoundCone::new(a, b, r0, r1).boxed(),
        material: Material::stable_neo_hookean(MUSCLE_YOUNG, 0.45).expect("valid constants"),
        origin: vec![origin],
        insertion: vec![insertion],
        tendon: None,
        feature_size: r0.min(r1),
        embedded: Vec::new(),
        graded: Vec::new(),
    }
}

pub(super) fn region(bone: BoneId, centre: Vector3<f64>, radius: f64) -> BoneRegion {
    BoneRegion { bone, centre, radius }
}

/// The intrinsic muscles, neutral pose.
pub fn muscles(sk: &HandSkeleton) -> Vec<OrganSpec> {
    let t = sk.rest_transforms();
    let carpus = BoneId(0);
    let thumb_meta = bone(sk, Digit::Thumb, Segment::Metacarpal);
    let thumb_prox = bone(sk, Digit::Thumb, Segment::Proximal);
    let little_prox = bone(sk, Digit::Little, Segment::Proximal);
    let little_meta = bone(sk, Digit::Little, Segment::Metacarpal);
    let middle_meta = bone(sk, Digit::Middle, Segment::Metacarpal);
    let thumb_len = sk.bones[thumb_meta.0 as usize].length;
    let mut out = Vec::new();
    // thenar group: carpus (radial, palmar) to the base of the thumb's proximal phalanx
    let a = Vector3::new(12.0, 4.0, 9.0) * MM;
    let b = at(&t, thumb_meta, -1.5 * MM, 0.85 * thumb_len, 6.0 * MM);
    out.push(muscle(
        "thenar",
        a,
        b,
        8.0 * MM,
        5.0 * MM,
        region(carpus, a, 7.0 * MM),
        region(thumb_prox, at(&t, thumb_prox, 0.0, 2.0 * MM, 4.0 * MM), 6.0 * MM),
    ));
    // adductor pollicis: palmar shaft of the middle metacarpal to the thumb's proximal phalanx
    let mlen = sk.bones[middle_meta.0 as usize].length;
    let a = at(&t, middle_meta, 0.0, 0.55 * mlen, 7.5 * MM);
    let b = at(&t, thumb_meta, -5.0 * MM, 0.9 * thumb_len, 4.0 * MM);
    out.push(muscle(
        "adductor_pollicis",
        a,
        b,
        5.0 * MM,
        4.0 * MM,
        region(middle_meta, a, 6.0 * MM),
        region(thumb_prox, at(&t, thumb_prox, -3.0 * MM, 2.0 * MM, 2.0 * MM), 5.0 * MM),
    ));
    // hypothenar group: carpus (ulnar, palmar) to the little finger's proximal phalanx
    let llen = sk.bones[little_meta.0 as usize].length;
    let a = Vector3::new(-16.0, 4.0, 8.0) * MM;
    let b = at(&t, little_meta, -5.5 * MM, 0.9 * llen, 4.0 * MM);
    out.push(muscle(
        "hypothenar",
        a,
        b,
        7.0 * MM,
        4.5 * MM,
        region(carpus, a, 7.0 * MM),
        region(
            little_prox,
            at(&t, little_prox, -3.0 * MM, 2.0 * MM, 1.0 * MM),
            5.0 * MM,
        ),
    ));
    // interossei between neighbouring metacarpals: dorsal (4) and palmar (3)
    let pairs = [
        (Digit::Thumb, Digit::Index, Digit::Index),
        (Digit::Index, Digit::Middle, Digit::Middle),
        (Digit::Middle, Digit::Ring, Digit::Middle),
        (Digit::Ring, Digit::Little, Digit::Ring),
    ];
    for (i, &(d0, d1, inserts)) in pairs.iter().enumerate() {
        let (m0, m1) = (bone(sk, d0, Segment::Metacarpal), bone(sk, d1, Segment::Metacarpal));
        let (l0, l1) = (sk.bones[m0.0 as usize].length, sk.bones[m1.0 as usize].length);
        let a = 0.5 * (at(&t, m0, 0.0, 0.2 * l0, -2.0 * MM) + at(&t, m1, 0.0, 0.2 * l1, -2.0 * MM));
        let b = 0.5 * (at(&t, m0, 0.0, 0.85 * l0, -2.0 * MM) + at(&t, m1, 0.0, 0.85 * l1, -2.0 * MM));
        let r = if i == 0 { 5.5 * MM } else { 3.2 * MM };
        let prox = bone(sk, inserts, Segment::Proximal);
        let mut m = muscle(
            &format!("dorsal_interosseous_{}", i + 1),
            a,
            b,
            r,
            0.8 * r,
            region(m1, a, 5.0 * MM),
            region(prox, at(&t, prox, 0.0, 2.0 * MM, 0.0), 4.5 * MM),
        );
        // bipennate: it arises from both metacarpals (the same ball; its
        // vertices on the first metacarpal's surface are tied to it, see
        // `region_tie_bone`), so the first one's pose space sees the thumb's CMC
        m.origin.push(region(m0, a, 5.0 * MM));
        out.push(m);
    }
    for (i, &(d0, d1, inserts)) in [
        (Digit::Index, Digit::Middle, Digit::Index),
        (Digit::Middle, Digit::Ring, Digit::Ring),
        (Digit::Ring, Digit::Little, Digit::Little),
    ]
    .iter()
    .enumerate()
    {
        let (m0, m1) = (bone(sk, d0, Segment::Metacarpal), bone(sk, d1, Segment::Metacarpal));
        let (l0, l1) = (sk.bones[m0.0 as usize].length, sk.bones[m1.0 as usize].length);
        let a = 0.5 * (at(&t, m0, 0.0, 0.25 * l0, 3.5 * MM) + at(&t, m1, 0.0, 0.25 * l1, 3.5 * MM));
        let b = 0.5 * (at(&t, m0, 0.0, 0.85 * l0, 3.5 * MM) + at(&t, m1, 0.0, 0.85 * l1, 3.5 * MM));
        let prox = bone(sk, inserts, Segment::Proximal);
        let origin_meta = bone(sk, inserts, Segment::Metacarpal);
        out.push(muscle(
            &format!("palmar_interosseous_{}", i + 1),
            a,
            b,
            2.6 * MM,
            2.2 * MM,
            region(origin_meta, a, 4.5 * MM),
            region(prox, at(&t, prox, 0.0, 2.0 * MM, 1.0 * MM), 4.0 * MM),
        ));
    }
    // lumbricals: from the flexor tendons in the palm to the radial side of each proximal phalanx base
    for (i, d) in Digit::FINGERS.into_iter().enumerate() {
        let meta = bone(sk, d, Segment::Metacarpal);
        let prox = bone(sk, d, Segment::Proximal);
        let l = sk.bones[meta.0 as usize].length;
        let a = at(&t, meta, 3.0 * MM, 0.4 * l, 9.0 * MM);
        let b = at(&t, meta, 4.0 * MM, 0.95 * l, 7.0 * MM);
        out.push(muscle(
            &format!("lumbrical_{}", i + 1),
            a,
            b,
            2.0 * MM,
            1.8 * MM,
            region(meta, a, 3.5 * MM),
            region(prox, at(&t, prox, 4.0 * MM, 2.0 * MM, 2.0 * MM), 4.0 * MM),
        ));
    }
    out
}

/// Every organ of the hand: envelope, muscles, tendon groups. The muscles are
/// clipped to the hand (at least [`MUSCLE_SKIN_CLEARANCE`] below the skin) and
/// cut away from the bones, so that they lie inside the envelope and outside
/// the bones.
pub fn hand_organs(sk: &HandSkeleton) -> Vec<OrganSpec> {
    let mut v = vec![envelope(sk)];
    v.extend(muscles(sk).into_iter().map(|mut m| {
        let inside = hand_volume(sk).offset(-MUSCLE_SKIN_CLEARANCE);
        m.sdf = m.sdf.intersection(inside).difference(rest_bones_sdf(sk)).boxed();
        m
    }));
    v.extend(tendons(sk));
    v
}
