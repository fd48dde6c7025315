//! The hand model's manifest (`manifest.json`): what the asset folder holds,
//! in plain, documented JSON that a numpy user can read next to the `.npy`
//! arrays and OBJ surfaces it names.
//!
//! Layout of an asset folder (version 3):
//! ```text
//! manifest.json                 this file
//! bones/<bone>.obj              bone surface in the bone's local frame (m)
//! organs/<organ>/vertices.npy   (n, 3) float64 rest positions, m
//! organs/<organ>/tets.npy       (m, 4) uint32 vertex indices, positively oriented
//! organs/<organ>/surface.obj    boundary surface (for viewing; the loader derives it from the tets)
//! organs/<muscle>/fiber_coordinate.npy, fibers.npy
//!                               the muscle's fiber field (version 3, see [`super::fibers`])
//! organs/<envelope>/render_surface.obj, render_tets.npy, render_weights.npy, render_offsets.npy
//!                               the skin's finer render surface embedded in the envelope's tets
//!                               (version 3, see [`super::render_surface`])
//! pose_space/<organ>/<pose>.npy (m, 6) float32 or float64 plastic strain of every tet of the
//!                               organ at example pose <pose>: [xx, yy, zz, xy, xz, yz] of the
//!                               symmetric positive definite F_p (optional section `pose_space`)
//! ```
//! The `pose_space` section ([`PoseSpaceEntry`], new in version 2) lists the
//! example poses (name and every joint angle) and, per organ, one strain file
//! per example pose; organs it does not list have the identity strain in
//! every pose (`unlisted_organs = "identity"`). `source` says where the
//! strains come from: `"ground-truth transfer"` (the synthetic ground truth
//! evaluated on this mesh, [`crate::groundtruth`]) or `"fitted"` (`handsim
//! fit`, [`crate::fit::job::plan`]); a strain file whose strains come from
//! elsewhere than the section's `source` says so in its own `source`. Version 1
//! folders (no pose space) and version 2 folders (no fiber fields: the
//! fitter computes them) still load.
//! Units are SI (metres, kilograms, seconds, pascals); angles are radians.
//! The frame is the hand frame of [`crate::skeleton::anatomy`]: x radial,
//! y distal, z palmar.

use serde::{Deserialize, Serialize};

/// Format name written in every manifest.
pub const FORMAT: &str = "handsim-hand";
/// The manifest version this build writes.
pub const VERSION: u32 = 3;
/// The manifest versions this build reads (1: without the pose-space
/// section; 2: without the muscles' fiber fields).
pub const SUPPORTED_VERSIONS: [u32; 3] = [1, 2, 3];

/// The whole manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// What wrote it.
    pub generator: Generator,
    /// Units, as text (documentation for a reader).
    pub units: String,
    /// The frame, as text.
    pub frame: String,
    /// Degrees of freedom with their limits.
    pub dofs: Vec<DofEntry>,
    /// Bones, parents first.
    pub bones: Vec<BoneEntry>,
    /// Organs.
    pub organs: Vec<OrganEntry>,
    /// Per-pose strain assets (version 2; absent: no pose space).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_space: Option<PoseSpaceEntry>,
}

/// The pose-space section: example poses and per-organ strain files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseSpaceEntry {
    /// `ground-truth transfer` or `fitted`.
    pub source: String,
    /// Element type of the strain files: `float32` or `float64`.
    pub strain_dtype: String,
    /// The layout of a strain file, as text (documentation for a reader).
    pub strain_layout: String,
    /// What organs not listed in `strains` have: always `identity`.
    pub unlisted_organs: String,
    /// The example poses, in interpolation order.
    pub example_poses: Vec<ExamplePoseEntry>,
    /// Strain files of the organs that are not identity.
    pub strains: Vec<OrganStrainsEntry>,
}

/// One example pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExamplePoseEntry {
    /// Name (unique), e.g. `pinch`.
    pub name: String,
    /// Every joint's angle, radians, by degree-of-freedom name.
    pub angles: std::collections::BTreeMap<String, f64>,
}

/// One organ's strain files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OrganStrainsEntry {
    /// Organ name.
    pub organ: String,
    /// One file per example pose.
    pub fields: Vec<StrainFileEntry>,
}

/// One strain file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StrainFileEntry {
    /// Example pose name.
    pub pose: String,
    /// File, relative to the folder.
    pub file: String,
    /// Where this file's strains come from, when not from the section's
    /// `source` (e.g. `fitted` files beside `ground-truth transfer` ones after
    /// `handsim fit --organ ...` fitted some of them); absent: the section's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// Who generated the assets and how.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Generator {
    /// `handsim <version>`.
    pub program: String,
    /// Level of detail used.
    pub level_of_detail: u8,
}

/// One degree of freedom.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DofEntry {
    /// Name, e.g. `index_mcp_flexion`.
    pub name: String,
    /// Lower limit, radians.
    pub min: f64,
    /// Upper limit, radians.
    pub max: f64,
}

/// One bone.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoneEntry {
    /// Name, e.g. `index_proximal_phalanx`.
    pub name: String,
    /// Digit name (`thumb`, `index`, ...), absent for the carpus.
    pub digit: Option<String>,
    /// Segment name (`carpus`, `metacarpal`, `proximal_phalanx`, `middle_phalanx`, `distal_phalanx`).
    pub segment: String,
    /// Parent bone name, absent for the root.
    pub parent: Option<String>,
    /// Joint offset in the parent frame: translation, m.
    pub translation: [f64; 3],
    /// Joint offset in the parent frame: rotation quaternion `[x, y, z, w]`.
    pub rotation_xyzw: [f64; 4],
    /// Flexion degree of freedom (rotation about local x).
    pub flexion: Option<String>,
    /// Abduction degree of freedom (rotation about local z).
    pub abduction: Option<String>,
    /// Sign applied to the abduction angle (+1 or -1).
    pub abduction_sign: f64,
    /// Length, m.
    pub length: f64,
    /// Radii at the proximal and distal ends, m.
    pub radii: [f64; 2],
    /// Surface file, relative to the folder.
    pub surface: String,
}

/// An attachment region on a bone.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegionEntry {
    /// Bone name.
    pub bone: String,
    /// Centre, m (hand frame, neutral pose).
    pub centre: [f64; 3],
    /// Radius, m.
    pub radius: f64,
}

/// A material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaterialEntry {
    /// `stable_neo_hookean` or `stvk`.
    pub model: String,
    /// Young's modulus, Pa.
    pub young: f64,
    /// Poisson ratio.
    pub poisson: f64,
    /// Density, kg/m³.
    pub density: f64,
}

/// Tendon-group anatomy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TendonEntry {
    /// Digit name.
    pub digit: String,
    /// `palmar` or `dorsal`.
    pub side: String,
    /// Anatomical members.
    pub members: Vec<String>,
    /// Tube radius, m.
    pub radius: f64,
    /// Neutral centreline, from the insertion to the wrist end, m.
    pub centreline: Vec<[f64; 3]>,
    /// Sheath bone of each centreline point (absent past the wrist).
    pub centreline_bones: Vec<Option<String>>,
}

/// One organ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OrganEntry {
    /// Name.
    pub name: String,
    /// `envelope`, `muscle` or `tendon`.
    pub kind: String,
    /// Material.
    pub material: MaterialEntry,
    /// Rest positions file.
    pub vertices: String,
    /// Tets file.
    pub tets: String,
    /// Boundary surface file (for viewing).
    pub surface: String,
    /// Origin regions.
    pub origin: Vec<RegionEntry>,
    /// Insertion regions.
    pub insertion: Vec<RegionEntry>,
    /// Tendon anatomy, for tendon groups.
    pub tendon: Option<TendonEntry>,
    /// Fiber field and handle tets, for muscles (version 3; absent: the
    /// fitter computes them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fibers: Option<FiberEntry>,
    /// Render surface embedded in the organ's tets, for the envelope
    /// (version 3; absent: its boundary is drawn).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub render_surface: Option<RenderSurfaceEntry>,
}

/// An embedded render surface ([`super::render_surface`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RenderSurfaceEntry {
    /// Rest surface OBJ file.
    pub surface: String,
    /// `(n,)` uint32 carrying tets file.
    pub tets: String,
    /// `(n, 4)` float64 barycentric weights file.
    pub weights: String,
    /// `(n, 3)` float64 rest offsets file.
    pub offsets: String,
}

/// A muscle's fiber field ([`super::fibers`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FiberEntry {
    /// `(n_vertices,)` float64 Laplace value file.
    pub coordinate: String,
    /// `(n_tets, 3)` float64 unit fiber file.
    pub directions: String,
    /// Handle tets of the contraction subspace (the automatic choice; edit to override).
    pub handles: Vec<usize>,
}

/// The fields of `original` (the manifest as read) that `known` (the
/// manifest as this build parsed and would write it) lacks, as paths such as
/// `organs[1].colour`; fields that are `null` are not counted.
pub fn unknown_fields(original: &serde_json::Value, known: &serde_json::Value, at: &str, out: &mut Vec<String>) {
    use serde_json::Value;
    match (original, known) {
        (Value::Object(o), Value::Object(k)) => {
            for (key, value) in o {
                let path = if at.is_empty() {
                    key.clone()
                } else {
                    format!("{at}.{key}")
                };
                match k.get(key) {
                    Some(kv) => unknown_fields(value, kv, &path, out),
                    None if value.is_null() => {}
                    None => out.push(path),
                }
            }
        }
        (Value::Array(o), Value::Array(k)) => {
            for (i, (value, kv)) in o.iter().zip(k).enumerate() {
                unknown_fields(value, kv, &format!("{at}[{i}]"), out);
            }
        }
        _ => {}
    }
}
