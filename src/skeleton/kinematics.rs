//! The bones of the hand as an articulated hierarchy, and the equation of
//! its forward kinematics (computed by rapier: [`super::articulation`]).
//!
//! Every bone has a frame whose origin is its proximal joint centre, whose +y
//! axis runs along the bone to its distal joint centre and whose +z is its
//! palmar side. A bone's world transform is
//! $$T_b = T_{parent(b)}\; O_b\; R_z(s_b\,\phi_b)\; R_x(\theta_b),$$
//! with $O_b$ the neutral offset of its joint in the parent frame, $\theta_b$ the
//! joint's flexion, $\phi_b$ its abduction (sign $s_b$ so that positive
//! abduction moves a finger away from the middle finger) — the abduction axis
//! is the palm normal and the flexion axis turns with it, as at the MCP joint.
//!
//! The thumb metacarpal's frame is turned toward the palm
//! ([`anatomy::digit_layout`]): its flexion carries it ulnarly and palmarly
//! across the palm, and its abduction axis (its local z, the flexion
//! direction) is chosen with $s = -1$ so that positive CMC abduction carries
//! it radially and palmarly, away from the index metacarpal (palmar
//! abduction), and adduction toward it. Opposition combines both (the thumb
//! in front of the palm). With the other sign, abduction would turn the
//! metacarpal dorsally into the first web space: at the abduction limit the
//! two metacarpals' surfaces would overlap by 2 mm and the level-0
//! opposition would end with 17 inverted tets; the named poses (spread,
//! pinch, key pinch) are written for the anatomical sense.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::anatomy::{self, Digit};
use super::pose::{Dof, Pose};

/// Index of a bone in [`HandSkeleton::bones`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BoneId(pub u16);

/// Which segment of a digit a bone is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Segment {
    /// The carpal block (the rigid base).
    Carpus,
    /// Metacarpal.
    Metacarpal,
    /// Proximal phalanx.
    Proximal,
    /// Middle phalanx (not in the thumb).
    Middle,
    /// Distal phalanx.
    Distal,
}

impl Segment {
    /// Lower-case name, as used in bone names.
    pub fn name(self) -> &'static str {
        match self {
            Segment::Carpus => "carpus",
            Segment::Metacarpal => "metacarpal",
            Segment::Proximal => "proximal_phalanx",
            Segment::Middle => "middle_phalanx",
            Segment::Distal => "distal_phalanx",
        }
    }
}

/// One rigid bone.
#[derive(Clone, Debug, PartialEq)]
pub struct Bone {
    /// Its index.
    pub id: BoneId,
    /// Name, e.g. `index_proximal_phalanx`, or `carpus`.
    pub name: String,
    /// The digit it belongs to (`None` for the carpus).
    pub digit: Option<Digit>,
    /// Which segment it is.
    pub segment: Segment,
    /// Parent bone (`None` for the carpus, the root).
    pub parent: Option<BoneId>,
    /// Neutral transform of this bone's frame in its parent's frame (the hand frame for the root).
    pub offset: Isometry3<f64>,
    /// Flexion degree of freedom (rotation about local x), if any.
    pub flexion: Option<Dof>,
    /// Abduction degree of freedom (rotation about local z) and its sign, if any.
    pub abduction: Option<(Dof, f64)>,
    /// Joint-centre-to-joint-centre length, m (the carpus: 0).
    pub length: f64,
    /// Radius at the proximal and distal ends, m.
    pub radii: (f64, f64),
}

/// The skeleton of a right hand: 20 bones (carpus, 5 metacarpals, 14
/// phalanges), 20 degrees of freedom. Static: never changed by posing.
#[derive(Clone, Debug, PartialEq)]
pub struct HandSkeleton {
    /// Bones, parents before children.
    pub bones: Vec<Bone>,
}

const MM: f64 = 1e-3;

fn frame(direction: [f64; 3], flexion_toward: [f64; 3]) -> UnitQuaternion<f64> {
    let y = Vector3::from(direction).normalize();
    let t = Vector3::from(flexion_toward);
    let z = (t - y * y.dot(&t)).normalize();
    let x = y.cross(&z);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])))
}

impl HandSkeleton {
    /// The procedural right hand of [`anatomy`]: measured bone lengths,
    /// hand-chosen layout.
    pub fn procedural_right_hand() -> Self {
        let mut bones = vec![Bone {
            id: BoneId(0),
            name: "carpus".into(),
            digit: None,
            segment: Segment::Carpus,
            parent: None,
            offset: Isometry3::identity(),
            flexion: None,
            abduction: None,
            length: 0.0,
            radii: (0.0, 0.0),
        }];
        for digit in Digit::ALL {
            let lengths = anatomy::bone_lengths_mm(digit);
            let radii = anatomy::bone_radii_mm(digit);
            let layout = anatomy::digit_layout(digit);
            let segments: &[(Segment, usize)] = if digit == Digit::Thumb {
                &[(Segment::Metacarpal, 0), (Segment::Proximal, 1), (Segment::Distal, 3)]
            } else {
                &[
                    (Segment::Metacarpal, 0),
                    (Segment::Proximal, 1),
                    (Segment::Middle, 2),
                    (Segment::Distal, 3),
                ]
            };
            let abduction_sign = match digit {
                Digit::Index | Digit::Middle => -1.0,
                _ => 1.0,
            };
            let mut parent = BoneId(0);
            let mut parent_length = 0.0;
            for &(segment, k) in segments {
                let id = BoneId(bones.len() as u16);
                let offset = if segment == Segment::Metacarpal {
                    Isometry3::from_parts(
                        Translation3::from(Vector3::from(layout.base_mm) * MM),
                        frame(layout.direction, layout.flexion_toward),
                    )
                } else {
                    Isometry3::translation(0.0, parent_length, 0.0)
                };
                let (flexion, abduction) = match (digit, segment) {
                    (Digit::Thumb, Segment::Metacarpal) => {
                        // palmar abduction (module docs)
                        (Some(Dof::ThumbCmcFlexion), Some((Dof::ThumbCmcAbduction, -1.0)))
                    }
                    (Digit::Thumb, Segment::Proximal) => (Some(Dof::ThumbMcpFlexion), None),
                    (Digit::Thumb, _) => (Some(Dof::ThumbIpFlexion), None),
                    (_, Segment::Metacarpal) => (None, None),
                    (d, Segment::Proximal) => (Some(Dof::McpFlexion(d)), Some((Dof::McpAbduction(d), abduction_sign))),
                    (d, Segment::Middle) => (Some(Dof::PipFlexion(d)), None),
                    (d, _) => (Some(Dof::DipFlexion(d)), None),
                };
                let length = lengths[k] * MM;
                bones.push(Bone {
                    id,
                    name: format!("{}_{}", digit.name(), segment.name()),
                    digit: Some(digit),
                    segment,
                    parent: Some(parent),
                    offset,
                    flexion,
                    abduction,
                    length,
                    radii: (radii[k].0 * MM, radii[k].1 * MM),
                });
                parent = id;
                parent_length = length;
            }
        }
        Self { bones }
    }

    /// Number of bones.
    pub fn len(&self) -> usize {
        self.bones.len()
    }

    /// True when there are no bones.
    pub fn is_empty(&self) -> bool {
        self.bones.is_empty()
    }

    /// The bone called `name`.
    pub fn bone(&self, name: &str) -> Option<&Bone> {
        self.bones.iter().find(|b| b.name == name)
    }

    /// The bone of `digit` and `segment`.
    pub fn find(&self, digit: Option<Digit>, segment: Segment) -> Option<&Bone> {
        self.bones.iter().find(|b| b.digit == digit && b.segment == segment)
    }

    /// World (hand-frame) transform of every bone for `pose` (angles used as
    /// given; clamp first with [`Pose::clamped`]), by rapier's forward
    /// kinematics on the skeleton's multibody ([`super::articulation`]),
    /// built for this call. A posed [`super::Skeleton`] keeps its multibody
    /// and reads the same transforms from it.
    pub fn forward_kinematics(&self, pose: &Pose) -> Vec<Isometry3<f64>> {
        let mut bodies = rapier3d_f64::prelude::RigidBodySet::new();
        let mut joints = rapier3d_f64::prelude::MultibodyJointSet::new();
        let articulation = super::articulation::Articulation::build(self, &mut bodies, &mut joints, None);
        articulation.set_pose(pose, &mut bodies, &mut joints);
        articulation.transforms(&joints, &bodies)
    }

    /// The bones' frames in the neutral pose (all angles zero): their
    /// offsets composed down the tree. A property of the model (the rest
    /// shape every organ is built and attached in), where the multibody
    /// starts; the same as [`Self::forward_kinematics_reference`] of the
    /// neutral pose.
    pub fn rest_transforms(&self) -> Vec<Isometry3<f64>> {
        self.forward_kinematics_reference(&Pose::default())
    }

    /// The same transforms composed directly, $T_b = T_{parent}\,O_b\,R_z(s\phi)\,R_x(\theta)$
    /// in nalgebra: the oracle the multibody is tested against, and the
    /// neutral pose the multibody's bodies start at.
    pub fn forward_kinematics_reference(&self, pose: &Pose) -> Vec<Isometry3<f64>> {
        let mut out: Vec<Isometry3<f64>> = Vec::with_capacity(self.bones.len());
        for bone in &self.bones {
            let parent = bone.parent.map_or(Isometry3::identity(), |p| out[p.0 as usize]);
            out.push(parent * bone.offset * joint_rotation(bone, pose));
        }
        out
    }
}

/// The rotation of a bone's joint at `pose`: $R_z(s\phi) R_x(\theta)$.
pub fn joint_rotation(bone: &Bone, pose: &Pose) -> UnitQuaternion<f64> {
    let abduction = bone.abduction.map_or(0.0, |(d, s)| s * pose.get(d));
    let flexion = bone.flexion.map_or(0.0, |d| pose.get(d));
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), abduction)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), flexion)
}
