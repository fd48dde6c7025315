//! The hand model: skeleton and organs, saved to an asset folder
//! ([`super::manifest`]) and loaded back with full validation. The
//! procedural generator makes one (`crate::procedural::generate_hand`).
//!
//! Loading checks the version, every name (bones, digits, segments, degrees
//! of freedom, organ kinds, materials), every number (finite; positive
//! lengths, radii and moduli; unit quaternions) and every mesh (indices in
//! range, positive rest volumes via [`Tet4Mesh::new`]) and the pose-space
//! section ([`super::pose_space`]); a failure is an
//! [`AssetError`] that names the file, the item and the problem.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};

use super::error::AssetError;
use super::hand_entries::{bone_from_entry, invalid, organ_from_entry};
use super::manifest::{self, BoneEntry, DofEntry, Manifest, MaterialEntry, OrganEntry, RegionEntry, TendonEntry};
use super::{TriSurface, read_json, read_obj, write_json, write_npy, write_obj};
use crate::fem::{Material, MaterialKind, Tet4Mesh};
use crate::model::anatomy::{BoneRegion, OrganKind, Side, TendonGroup};
use crate::skeleton::{Bone, BoneId, Dof, HandSkeleton, bone_surface};

/// One soft-tissue organ of the model.
#[derive(Clone, Debug)]
pub struct Organ {
    /// Name.
    pub name: String,
    /// Tissue.
    pub kind: OrganKind,
    /// Material.
    pub material: Material,
    /// Rest mesh (neutral pose).
    pub mesh: Tet4Mesh,
    /// Boundary triangles (outward), indices into the mesh vertices.
    pub surface: Vec<[u32; 3]>,
    /// Origin regions (muscles).
    pub origin: Vec<BoneRegion>,
    /// Insertion regions (muscles, tendons).
    pub insertion: Vec<BoneRegion>,
    /// Tendon anatomy (tendon groups).
    pub tendon: Option<TendonGroup>,
    /// Fiber field and contraction handles (muscles; `None`: not stored,
    /// the fitter computes them).
    pub fibers: Option<super::MuscleFibers>,
    /// A finer surface embedded in the tets, drawn and measured instead of
    /// the boundary (the envelope; `None`: the boundary is the surface).
    pub render_surface: Option<super::EmbeddedSurface>,
}

/// The boundary an organ of `kind` meshed as `mesh` shows: every boundary
/// face, but for the envelope only its outer boundary (the skin), without
/// the walls of the cavities its mesh leaves inside the bones
/// ([`crate::fem::topology::outer_boundary_faces`]).
pub fn organ_surface(kind: OrganKind, mesh: &Tet4Mesh) -> Vec<[u32; 3]> {
    if kind == OrganKind::Envelope {
        crate::fem::topology::outer_boundary_faces(&mesh.vertices, &mesh.tets)
    } else {
        crate::fem::topology::boundary_faces(&mesh.tets)
    }
}

impl Organ {
    /// The surface shown and measured at the organ's vertex positions `x`
    /// (its own numbering; the rest mesh's vertices for the rest shape): the
    /// render surface carried by the tets where the organ has one
    /// ([`super::render_surface`]), else its boundary (only the vertices the
    /// boundary uses).
    pub fn display_surface(&self, x: &[Vector3<f64>]) -> TriSurface {
        self.posed_display_surface(x, &[])
    }

    /// [`Self::display_surface`] at posed bone transforms `bones` (hand from
    /// bone, the skeleton's order): the bones take their share of the
    /// render surface outside the mesh ([`super::render_carry`]; none for
    /// an empty `bones`).
    pub fn posed_display_surface(&self, x: &[Vector3<f64>], bones: &[Isometry3<f64>]) -> TriSurface {
        match &self.render_surface {
            Some(r) => TriSurface {
                vertices: r.posed_positions_in(x, &self.mesh, 0, bones),
                triangles: r.surface.triangles.clone(),
            },
            None => TriSurface::compact(x, &self.surface),
        }
    }
}

/// The static hand model: never changed by simulation.
#[derive(Clone, Debug)]
pub struct HandModel {
    /// Bones and joints.
    pub skeleton: HandSkeleton,
    /// Soft tissue.
    pub organs: Vec<Organ>,
    /// Level of detail it was generated at.
    pub level_of_detail: u8,
    /// Per-pose strain assets (example poses and strain fields); `None`
    /// for a model without a pose space (every strain identity).
    pub pose_space: Option<super::PoseSpaceAssets>,
}

fn kind_name(k: OrganKind) -> &'static str {
    match k {
        OrganKind::Envelope => "envelope",
        OrganKind::Muscle => "muscle",
        OrganKind::Tendon => "tendon",
    }
}

impl HandModel {
    /// Total tets over all organs.
    pub fn n_tets(&self) -> usize {
        self.organs.iter().map(|o| o.mesh.n_tets()).sum()
    }

    /// The organ called `name`.
    pub fn organ(&self, name: &str) -> Option<&Organ> {
        self.organs.iter().find(|o| o.name == name)
    }

    /// Writes the asset folder `dir` (created if needed; existing files of the
    /// same names are overwritten).
    pub fn save(&self, dir: &Path) -> Result<(), AssetError> {
        let mkdir = |p: &Path| {
            std::fs::create_dir_all(p).map_err(|source| AssetError::Io {
                path: p.to_path_buf(),
                source,
            })
        };
        mkdir(&dir.join("bones"))?;
        let bone_name = |id: BoneId| self.skeleton.bones[id.0 as usize].name.clone();
        let mut bones = Vec::new();
        for b in &self.skeleton.bones {
            let surface = format!("bones/{}.obj", b.name);
            let s = bone_surface(b);
            write_obj(
                &dir.join(&surface),
                &TriSurface {
                    vertices: s.vertices,
                    triangles: s.triangles,
                },
            )?;
            let q = b.offset.rotation.quaternion();
            bones.push(BoneEntry {
                name: b.name.clone(),
                digit: b.digit.map(|d| d.name().to_string()),
                segment: b.segment.name().to_string(),
                parent: b.parent.map(bone_name),
                translation: b.offset.translation.vector.into(),
                rotation_xyzw: [q.i, q.j, q.k, q.w],
                flexion: b.flexion.map(|d| d.name()),
                abduction: b.abduction.map(|(d, _)| d.name()),
                abduction_sign: b.abduction.map_or(1.0, |(_, s)| s),
                length: b.length,
                radii: [b.radii.0, b.radii.1],
                surface,
            });
        }
        let region = |r: &BoneRegion| RegionEntry {
            bone: bone_name(r.bone),
            centre: r.centre.into(),
            radius: r.radius,
        };
        let mut organs = Vec::new();
        for o in &self.organs {
            let folder = format!("organs/{}", o.name);
            mkdir(&dir.join(&folder))?;
            let (vertices, tets, surface) = (
                format!("{folder}/vertices.npy"),
                format!("{folder}/tets.npy"),
                format!("{folder}/surface.obj"),
            );
            let flat: Vec<f64> = o.mesh.vertices.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
            write_npy(&dir.join(&vertices), &[o.mesh.n_vertices(), 3], &flat)?;
            let idx: Vec<u32> = o.mesh.tets.iter().flatten().copied().collect();
            write_npy(&dir.join(&tets), &[o.mesh.n_tets(), 4], &idx)?;
            write_obj(&dir.join(&surface), &TriSurface::compact(&o.mesh.vertices, &o.surface))?;
            let fibers = o
                .fibers
                .as_ref()
                .map(|f| super::fibers::save(dir, &folder, f))
                .transpose()?;
            let render_surface = o
                .render_surface
                .as_ref()
                .map(|r| super::render_surface::save(dir, &folder, r))
                .transpose()?;
            organs.push(OrganEntry {
                name: o.name.clone(),
                kind: kind_name(o.kind).into(),
                material: MaterialEntry {
                    model: match o.material.kind {
                        MaterialKind::StableNeoHookean => "stable_neo_hookean".into(),
                        MaterialKind::StVenantKirchhoff => "stvk".into(),
                    },
                    young: o.material.lame.young(),
                    poisson: o.material.lame.poisson(),
                    density: o.material.density,
                },
                vertices,
                tets,
                surface,
                origin: o.origin.iter().map(region).collect(),
                insertion: o.insertion.iter().map(region).collect(),
                tendon: o.tendon.as_ref().map(|t| TendonEntry {
                    digit: t.digit.name().into(),
                    side: if t.side == Side::Palmar {
                        "palmar".into()
                    } else {
                        "dorsal".into()
                    },
                    members: t.members.clone(),
                    radius: t.radius,
                    centreline: t.centreline.iter().map(|p| p.0.into()).collect(),
                    centreline_bones: t.centreline.iter().map(|p| p.1.map(bone_name)).collect(),
                }),
                fibers,
                render_surface,
            });
        }
        let m = Manifest {
            format: manifest::FORMAT.into(),
            version: manifest::VERSION,
            generator: manifest::Generator {
                program: format!("handsim {}", env!("CARGO_PKG_VERSION")),
                level_of_detail: self.level_of_detail,
            },
            units: "SI: metres, kilograms, seconds, pascals; angles in radians".into(),
            frame: "right hand; x radial (toward the thumb), y distal (toward the fingertips), z palmar".into(),
            dofs: Dof::ALL
                .iter()
                .map(|d| {
                    let (min, max) = d.limits();
                    DofEntry {
                        name: d.name(),
                        min,
                        max,
                    }
                })
                .collect(),
            bones,
            organs,
            pose_space: self
                .pose_space
                .as_ref()
                .map(|ps| super::pose_space::save(dir, ps, &self.organs))
                .transpose()?,
        };
        write_json(&dir.join("manifest.json"), &m)
    }

    /// Rewrites only the pose-space part of the asset folder `dir`, which
    /// holds this model: its strain files and the manifest's `pose_space`
    /// section (the manifest's other sections and every other file are left
    /// byte for byte as they are). This is what `handsim fit` writes: a
    /// whole [`Self::save`] would also rewrite the materials, whose Young's
    /// moduli and Poisson ratios do not survive a load–save round trip bit
    /// for bit (they are derived from the Lamé parameters), and the fit is
    /// sensitive to such last-bit changes of its input.
    pub fn save_pose_space(&self, dir: &Path) -> Result<(), AssetError> {
        let path = dir.join("manifest.json");
        let mut m: Manifest = read_json(&path)?;
        let names: Vec<&str> = m.organs.iter().map(|o| o.name.as_str()).collect();
        if names.iter().copied().ne(self.organs.iter().map(|o| o.name.as_str())) {
            return Err(invalid(
                &path,
                "organs",
                "the folder holds other organs than the model whose pose space is written".into(),
            ));
        }
        m.pose_space = self
            .pose_space
            .as_ref()
            .map(|ps| super::pose_space::save(dir, ps, &self.organs))
            .transpose()?;
        if m.pose_space.is_some() {
            m.version = m.version.max(2);
        }
        write_json(&path, &m)
    }

    /// Loads and validates the asset folder `dir`; what the manifest holds
    /// but this build does not read (unknown fields, joint limits other than
    /// the built-in ones) is printed to stderr as a warning
    /// ([`Self::load_with_warnings`] returns them instead).
    pub fn load(dir: &Path) -> Result<Self, AssetError> {
        let (model, warnings) = Self::load_with_warnings(dir)?;
        for w in warnings {
            eprintln!("warning: {w}");
        }
        Ok(model)
    }

    /// [`Self::load`], with the warnings returned rather than printed: each
    /// names the manifest and the item.
    pub fn load_with_warnings(dir: &Path) -> Result<(Self, Vec<String>), AssetError> {
        let path = dir.join("manifest.json");
        if !path.is_file() {
            return Err(AssetError::Missing {
                path: dir.to_path_buf(),
                item: "manifest.json (is this a hand model folder? `handsim generate --out DIR` makes one)".into(),
            });
        }
        let value: serde_json::Value = read_json(&path)?;
        let m: Manifest = serde_json::from_value(value.clone()).map_err(|source| AssetError::Json {
            path: path.clone(),
            source,
        })?;
        let mut warnings = Vec::new();
        if let Ok(known) = serde_json::to_value(&m) {
            let mut unknown = Vec::new();
            super::manifest::unknown_fields(&value, &known, "", &mut unknown);
            warnings.extend(
                unknown
                    .into_iter()
                    .map(|f| format!("{}: unknown field '{f}' (not read by this handsim)", path.display())),
            );
        }
        if m.format != manifest::FORMAT {
            return Err(invalid(
                &path,
                "format",
                format!("expected '{}', found '{}'", manifest::FORMAT, m.format),
            ));
        }
        if !manifest::SUPPORTED_VERSIONS.contains(&m.version) {
            return Err(AssetError::Version {
                path,
                found: m.version.to_string(),
                supported: manifest::SUPPORTED_VERSIONS.map(|v| v.to_string()).join(", "),
            });
        }
        if let Some(e) = m
            .organs
            .iter()
            .find(|o| o.fibers.is_some() && (m.version < 3 || o.kind != "muscle"))
        {
            return Err(invalid(
                &path,
                &format!("organs ({}).fibers", e.name),
                format!(
                    "fiber fields need version 3 and a muscle (the manifest says version {}, the organ is a {})",
                    m.version, e.kind
                ),
            ));
        }
        if m.version < 2 && m.pose_space.is_some() {
            return Err(invalid(
                &path,
                "pose_space",
                format!(
                    "the pose-space section needs version 2, the manifest says {}",
                    m.version
                ),
            ));
        }
        for (i, d) in m.dofs.iter().enumerate() {
            let item = format!("dofs[{i}] ({})", d.name);
            let Some(dof) = Dof::from_name(&d.name) else {
                return Err(invalid(
                    &path,
                    &format!("dofs[{i}]"),
                    format!("unknown degree of freedom '{}'", d.name),
                ));
            };
            if m.dofs[..i].iter().any(|e| e.name == d.name) {
                return Err(invalid(&path, &item, "degree of freedom listed twice".into()));
            }
            if !(d.min.is_finite() && d.max.is_finite() && d.min <= d.max) {
                return Err(invalid(
                    &path,
                    &item,
                    format!("joint limits [{}, {}] rad must be finite with min <= max", d.min, d.max),
                ));
            }
            let (lo, hi) = dof.limits();
            if (d.min - lo).abs() > 1e-9 || (d.max - hi).abs() > 1e-9 {
                warnings.push(format!(
                    "{}: {item}: joint limits [{:.4}, {:.4}] rad are not read: the runtime uses the built-in [{lo:.4}, {hi:.4}] rad",
                    path.display(),
                    d.min,
                    d.max
                ));
            }
        }
        let mut bones: Vec<Bone> = Vec::with_capacity(m.bones.len());
        for (i, e) in m.bones.iter().enumerate() {
            bones.push(bone_from_entry(&path, i, e, &bones)?);
            // the bone surface must be readable and not empty
            let item = format!("bones[{i}] ({}).surface", e.name);
            let surface_path = super::hand_entries::inside(dir, &path, &item, &e.surface)?;
            let surface = read_obj(&surface_path)?;
            if surface.triangles.is_empty() {
                return Err(invalid(&surface_path, "surface", "no triangles".into()));
            }
        }
        if bones.is_empty() {
            return Err(invalid(&path, "bones", "no bones".into()));
        }
        if m.organs.is_empty() {
            return Err(invalid(
                &path,
                "organs",
                "no organs: a hand model needs at least one".into(),
            ));
        }
        for (i, o) in m.organs.iter().enumerate() {
            if m.organs[..i].iter().any(|e| e.name == o.name) {
                return Err(invalid(
                    &path,
                    &format!("organs[{i}] ({})", o.name),
                    "duplicate organ name (organ names must be unique)".into(),
                ));
            }
        }
        let skeleton = HandSkeleton { bones };
        let mut organs = Vec::with_capacity(m.organs.len());
        for (i, e) in m.organs.iter().enumerate() {
            organs.push(organ_from_entry(dir, &path, i, e, &skeleton)?);
        }
        let pose_space = m
            .pose_space
            .as_ref()
            .map(|e| super::pose_space::load(dir, &path, e, &organs))
            .transpose()?;
        let model = Self {
            skeleton,
            organs,
            level_of_detail: m.generator.level_of_detail,
            pose_space,
        };
        Ok((model, warnings))
    }
}

/// World positions of a bone surface at a bone transform.
pub fn place(surface: &TriSurface, t: &Isometry3<f64>) -> Vec<Vector3<f64>> {
    surface.vertices.iter().map(|v| (t * Point3::from(*v)).coords).collect()
}
