//! The validating half of [`super::hand`]'s loader: manifest entries
//! (bones, regions, organs with their mesh, tendon, fiber and render-surface
//! files) to model types, every failure an [`AssetError`] naming the file,
//! the item and the problem.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::error::AssetError;
use super::hand::Organ;
use super::manifest::{BoneEntry, OrganEntry, RegionEntry};
use super::{read_index_rows, read_points};
use crate::fem::{Material, Tet4Mesh};
use crate::model::anatomy::{BoneRegion, OrganKind, Side, TendonGroup};
use crate::skeleton::{Bone, BoneId, Digit, Dof, HandSkeleton, Segment};

pub(super) fn invalid(path: &Path, item: &str, problem: String) -> AssetError {
    AssetError::Invalid {
        path: path.to_path_buf(),
        item: item.to_string(),
        problem,
    }
}

/// The longest bone, the widest radius and the farthest bone offset or
/// vertex from the origin a hand asset may hold, m: a value beyond them is
/// another unit (millimetres read as metres) or a corrupt file.
pub(super) const MAX_BONE_LENGTH: f64 = 0.5;
/// See [`MAX_BONE_LENGTH`].
pub(super) const MAX_RADIUS: f64 = 0.1;
/// See [`MAX_BONE_LENGTH`].
pub(super) const MAX_EXTENT: f64 = 1.0;

/// `dir/rel` for a path the manifest names: relative, and inside the model
/// folder (no root, no `..`), so a model reads nothing outside its folder.
pub(super) fn inside(dir: &Path, manifest: &Path, item: &str, rel: &str) -> Result<PathBuf, AssetError> {
    use std::path::Component;
    let p = Path::new(rel);
    if rel.is_empty()
        || !p
            .components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(invalid(
            manifest,
            item,
            format!("path '{rel}' must be relative and inside the model folder (no leading '/', no '..')"),
        ));
    }
    Ok(dir.join(p))
}

/// `item` must be above 0 and at most `max`, m.
fn positive_at_most(path: &Path, item: &str, what: &str, value: f64, max: f64) -> Result<(), AssetError> {
    if value > 0.0 && value <= max {
        return Ok(());
    }
    Err(invalid(
        path,
        item,
        format!("{what} {value} m must be above 0 and at most {max} m (SI units: metres)"),
    ))
}

fn finite(path: &Path, item: &str, values: &[f64]) -> Result<(), AssetError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(AssetError::NonFinite {
            path: path.to_path_buf(),
            item: item.to_string(),
            index,
        }),
        None => Ok(()),
    }
}

fn parse_digit(path: &Path, item: &str, s: &str) -> Result<Digit, AssetError> {
    Digit::ALL
        .into_iter()
        .find(|d| d.name() == s)
        .ok_or_else(|| invalid(path, item, format!("unknown digit '{s}'")))
}

fn parse_dof(path: &Path, item: &str, s: &str) -> Result<Dof, AssetError> {
    Dof::from_name(s).ok_or_else(|| invalid(path, item, format!("unknown degree of freedom '{s}'")))
}

pub(super) fn bone_from_entry(path: &Path, i: usize, e: &BoneEntry, earlier: &[Bone]) -> Result<Bone, AssetError> {
    let item = format!("bones[{i}] ({})", e.name);
    finite(
        path,
        &item,
        &[
            e.translation.as_slice(),
            e.rotation_xyzw.as_slice(),
            &[e.length, e.radii[0], e.radii[1], e.abduction_sign],
        ]
        .concat(),
    )?;
    let segment = [
        Segment::Carpus,
        Segment::Metacarpal,
        Segment::Proximal,
        Segment::Middle,
        Segment::Distal,
    ]
    .into_iter()
    .find(|s| s.name() == e.segment)
    .ok_or_else(|| invalid(path, &item, format!("unknown segment '{}'", e.segment)))?;
    let digit = e.digit.as_deref().map(|d| parse_digit(path, &item, d)).transpose()?;
    let parent = match &e.parent {
        None => None,
        Some(p) => Some(
            earlier
                .iter()
                .find(|b| &b.name == p)
                .map(|b| b.id)
                .ok_or_else(|| invalid(path, &item, format!("parent '{p}' is not an earlier bone")))?,
        ),
    };
    if earlier.iter().any(|b| b.name == e.name) {
        return Err(invalid(path, &item, "duplicate bone name".into()));
    }
    if segment != Segment::Carpus {
        positive_at_most(path, &item, "length", e.length, MAX_BONE_LENGTH)?;
        positive_at_most(path, &item, "radius", e.radii[0], MAX_RADIUS)?;
        positive_at_most(path, &item, "radius", e.radii[1], MAX_RADIUS)?;
    }
    let offset = Vector3::from(e.translation).norm();
    if offset > MAX_EXTENT {
        return Err(invalid(
            path,
            &item,
            format!("translation is {offset} m from its parent, more than {MAX_EXTENT} m (SI units: metres)"),
        ));
    }
    let [x, y, z, w] = e.rotation_xyzw;
    let q = Quaternion::new(w, x, y, z);
    if (q.norm() - 1.0).abs() > 1e-6 {
        return Err(invalid(
            path,
            &item,
            format!("rotation is not a unit quaternion (norm {})", q.norm()),
        ));
    }
    if e.abduction.is_some() && e.abduction_sign.abs() != 1.0 {
        return Err(invalid(
            path,
            &item,
            format!(
                "abduction_sign must be 1 or -1 (the abduction axis is the bone's +z or -z), found {}",
                e.abduction_sign
            ),
        ));
    }
    let flexion = e.flexion.as_deref().map(|d| parse_dof(path, &item, d)).transpose()?;
    let abduction = e
        .abduction
        .as_deref()
        .map(|d| parse_dof(path, &item, d))
        .transpose()?
        .map(|d| (d, e.abduction_sign));
    Ok(Bone {
        id: BoneId(earlier.len() as u16),
        name: e.name.clone(),
        digit,
        segment,
        parent,
        offset: Isometry3::from_parts(
            Translation3::from(Vector3::from(e.translation)),
            UnitQuaternion::new_normalize(q),
        ),
        flexion,
        abduction,
        length: e.length,
        radii: (e.radii[0], e.radii[1]),
    })
}

fn region_from_entry(path: &Path, item: &str, r: &RegionEntry, sk: &HandSkeleton) -> Result<BoneRegion, AssetError> {
    finite(path, item, &[r.centre.as_slice(), &[r.radius]].concat())?;
    positive_at_most(path, item, "radius", r.radius, MAX_RADIUS)?;
    let bone = sk
        .bone(&r.bone)
        .ok_or_else(|| invalid(path, item, format!("unknown bone '{}'", r.bone)))?
        .id;
    Ok(BoneRegion {
        bone,
        centre: Vector3::from(r.centre),
        radius: r.radius,
    })
}

pub(super) fn organ_from_entry(
    dir: &Path,
    path: &Path,
    i: usize,
    e: &OrganEntry,
    sk: &HandSkeleton,
) -> Result<Organ, AssetError> {
    let item = format!("organs[{i}] ({})", e.name);
    let kind = match e.kind.as_str() {
        "envelope" => OrganKind::Envelope,
        "muscle" => OrganKind::Muscle,
        "tendon" => OrganKind::Tendon,
        other => return Err(invalid(path, &item, format!("unknown organ kind '{other}'"))),
    };
    let mat = &e.material;
    let material = match mat.model.as_str() {
        "stable_neo_hookean" => Material::stable_neo_hookean(mat.young, mat.poisson),
        "stvk" => Material::stvk(mat.young, mat.poisson),
        other => return Err(invalid(path, &item, format!("unknown material model '{other}'"))),
    }
    .and_then(|m| m.with_density(mat.density))
    .map_err(|err| invalid(path, &format!("{item}.material"), err.to_string()))?;
    let vpath: PathBuf = inside(dir, path, &format!("{item}.vertices"), &e.vertices)?;
    let vertices = read_points(&vpath)?;
    if let Some((k, v)) = vertices.iter().enumerate().find(|(_, v)| v.norm() > MAX_EXTENT) {
        return Err(invalid(
            &vpath,
            &format!("vertex {k}"),
            format!(
                "({:e}, {:e}, {:e}) is more than {MAX_EXTENT} m from the origin (SI units: metres)",
                v.x, v.y, v.z
            ),
        ));
    }
    let tpath = inside(dir, path, &format!("{item}.tets"), &e.tets)?;
    let tets = read_index_rows::<4>(&tpath, vertices.len())?;
    let mesh = Tet4Mesh::new(vertices, tets).map_err(|err| invalid(&tpath, "tets", err.to_string()))?;
    let origin = e
        .origin
        .iter()
        .enumerate()
        .map(|(k, r)| region_from_entry(path, &format!("{item}.origin[{k}]"), r, sk))
        .collect::<Result<_, _>>()?;
    let insertion = e
        .insertion
        .iter()
        .enumerate()
        .map(|(k, r)| region_from_entry(path, &format!("{item}.insertion[{k}]"), r, sk))
        .collect::<Result<_, _>>()?;
    let tendon = match &e.tendon {
        None => None,
        Some(t) => {
            let titem = format!("{item}.tendon");
            if t.centreline.len() != t.centreline_bones.len() || t.centreline.len() < 2 {
                return Err(invalid(
                    path,
                    &titem,
                    "centreline and centreline_bones must have the same length >= 2".into(),
                ));
            }
            finite(
                path,
                &titem,
                &t.centreline
                    .iter()
                    .flatten()
                    .copied()
                    .chain([t.radius])
                    .collect::<Vec<_>>(),
            )?;
            positive_at_most(path, &titem, "radius", t.radius, MAX_RADIUS)?;
            let side = match t.side.as_str() {
                "palmar" => Side::Palmar,
                "dorsal" => Side::Dorsal,
                other => return Err(invalid(path, &titem, format!("unknown side '{other}'"))),
            };
            let mut centreline = Vec::with_capacity(t.centreline.len());
            for (p, b) in t.centreline.iter().zip(&t.centreline_bones) {
                let bone = match b {
                    None => None,
                    Some(name) => Some(
                        sk.bone(name)
                            .ok_or_else(|| invalid(path, &titem, format!("unknown bone '{name}'")))?
                            .id,
                    ),
                };
                centreline.push((Vector3::from(*p), bone));
            }
            Some(TendonGroup {
                digit: parse_digit(path, &titem, &t.digit)?,
                side,
                members: t.members.clone(),
                centreline,
                radius: t.radius,
            })
        }
    };
    let fibers = e
        .fibers
        .as_ref()
        .map(|f| super::fibers::load(dir, path, &item, f, &mesh))
        .transpose()?;
    // the organ's surface file: read and checked, though the surface used is
    // the mesh's own boundary
    let spath = inside(dir, path, &format!("{item}.surface"), &e.surface)?;
    let surface_file = super::read_obj(&spath)?;
    if surface_file.triangles.is_empty() {
        return Err(invalid(&spath, "surface", "no triangles".into()));
    }
    let render_surface = e
        .render_surface
        .as_ref()
        .map(|r| super::render_surface::load(dir, r, &mesh).map(|s| s.with_bones(sk)))
        .transpose()?;
    Ok(Organ {
        surface: super::organ_surface(kind, &mesh),
        name: e.name.clone(),
        kind,
        material,
        mesh,
        origin,
        insertion,
        tendon,
        fibers,
        render_surface,
    })
}
