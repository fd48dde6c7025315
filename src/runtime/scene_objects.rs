//! The rigid objects of a scene file ([`super::scene`]), and its gravity.
//!
//! ```toml
//! gravity = [0, 0, -9.81]          # m/s², hand frame (x radial, y distal, z palmar); default none
//!
//! [[objects]]
//! name = "ball"
//! shape = "ball"                   # ball | box | cylinder | capsule | mesh
//! radius_mm = 20                   # ball, cylinder, capsule
//! # half_extents_mm = [12, 12, 5]  # box
//! # half_height_mm = 50            # cylinder, capsule: half the length along the object's y
//! # mesh = "cup.obj"               # mesh: a closed OBJ, in mm, relative to the scene file
//! position_mm = [0, 80, 35]        # the object's origin, hand frame
//! rotation_deg = [0, 0, 90]        # about x, then y, then z (fixed axes); default none
//! motion = "dynamic"               # fixed (default) | kinematic | dynamic
//! density = 700                    # dynamic: kg/m³
//! # kinematic: the keyframes (time s, position_mm, rotation_deg), ascending
//! # keyframes = [{ time = 0, position_mm = [0, 80, 40] }, { time = 1, position_mm = [0, 80, 30] }]
//! ```

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use toml_edit::{Item, Table, Value};

use super::objects::{Object, ObjectMotion, ObjectShape};

const MM: f64 = 1e-3;

/// The keys of an `[[objects]]` table.
const KEYS: &str = "name, shape, radius_mm, half_extents_mm, half_height_mm, mesh, position_mm, rotation_deg, motion, density, keyframes";

fn number(v: &Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

/// `[a, b, c]` of numbers.
fn triple(v: Option<&Value>, what: &str) -> Result<Option<[f64; 3]>, String> {
    let Some(v) = v else { return Ok(None) };
    let a = v
        .as_array()
        .ok_or_else(|| format!("'{what}' must be an array of 3 numbers"))?;
    let n: Vec<f64> = a.iter().filter_map(number).collect();
    match n.as_slice() {
        [x, y, z] if a.len() == 3 => Ok(Some([*x, *y, *z])),
        _ => Err(format!("'{what}' must be an array of 3 numbers")),
    }
}

/// A pose from `position_mm` and `rotation_deg` (about fixed x, y, z).
fn pose(position: Option<[f64; 3]>, rotation: Option<[f64; 3]>) -> Isometry3<f64> {
    let p = position.unwrap_or_default();
    let r = rotation.unwrap_or_default().map(f64::to_radians);
    Isometry3::from_parts(
        Translation3::new(p[0] * MM, p[1] * MM, p[2] * MM),
        UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
    )
}

/// The gravity of a scene file's `gravity` value, m/s².
pub(super) fn gravity(item: &Item) -> Result<[f64; 3], String> {
    triple(item.as_value(), "gravity")?.ok_or_else(|| "'gravity' must be an array of 3 numbers".into())
}

/// The objects of a scene file's `objects` value (an array of tables),
/// relative paths against `base`.
pub(super) fn objects(item: &Item, base: &Path) -> Result<Vec<Object>, String> {
    let tables = item
        .as_array_of_tables()
        .ok_or_else(|| "'objects' must be an array of tables ([[objects]])".to_string())?;
    tables
        .iter()
        .enumerate()
        .map(|(i, t)| object(t, base).map_err(|e| format!("objects[{i}]: {e}")))
        .collect()
}

fn object(t: &Table, base: &Path) -> Result<Object, String> {
    if let Some((k, _)) = t.iter().find(|(k, _)| !KEYS.split(", ").any(|known| known == *k)) {
        return Err(format!("unknown key '{k}' (known: {KEYS})"));
    }
    let value = |k: &str| t.get(k).and_then(Item::as_value);
    let text = |k: &str| -> Result<Option<String>, String> {
        match value(k) {
            None => Ok(None),
            Some(v) => v
                .as_str()
                .map(|s| Some(s.to_owned()))
                .ok_or_else(|| format!("'{k}' must be a string")),
        }
    };
    let num = |k: &str| -> Result<Option<f64>, String> {
        match value(k) {
            None => Ok(None),
            Some(v) => number(v).map(Some).ok_or_else(|| format!("'{k}' must be a number")),
        }
    };
    let need =
        |k: &str, shape: &str| -> Result<f64, String> { num(k)?.ok_or_else(|| format!("a {shape} needs '{k}'")) };
    let name = text("name")?.ok_or("'name' is missing")?;
    let kind = text("shape")?.ok_or("'shape' is missing")?;
    let shape = match kind.as_str() {
        "ball" => ObjectShape::Ball {
            radius: need("radius_mm", "ball")? * MM,
        },
        "box" => ObjectShape::Cuboid {
            half_extents: triple(value("half_extents_mm"), "half_extents_mm")?
                .ok_or("a box needs 'half_extents_mm'")?
                .map(|h| h * MM),
        },
        "cylinder" => ObjectShape::Cylinder {
            radius: need("radius_mm", "cylinder")? * MM,
            half_height: need("half_height_mm", "cylinder")? * MM,
        },
        "capsule" => ObjectShape::Capsule {
            radius: need("radius_mm", "capsule")? * MM,
            half_height: need("half_height_mm", "capsule")? * MM,
        },
        "mesh" => {
            let file = base.join(text("mesh")?.ok_or("a mesh needs 'mesh' (an OBJ file)")?);
            let surface = crate::model::obj::read_obj(&file).map_err(|e| e.to_string())?;
            ObjectShape::TriMesh {
                vertices: surface
                    .vertices
                    .iter()
                    .map(|v| [v.x * MM, v.y * MM, v.z * MM])
                    .collect(),
                triangles: surface.triangles,
            }
        }
        other => {
            return Err(format!(
                "unknown shape '{other}' (known: ball, box, cylinder, capsule, mesh)"
            ));
        }
    };
    let at = pose(
        triple(value("position_mm"), "position_mm")?,
        triple(value("rotation_deg"), "rotation_deg")?,
    );
    let motion = match text("motion")?.as_deref().unwrap_or("fixed") {
        "fixed" => ObjectMotion::Fixed,
        "dynamic" => ObjectMotion::Dynamic {
            density: num("density")?.ok_or("a dynamic object needs 'density' (kg/m³)")?,
        },
        "kinematic" => {
            let keys = value("keyframes")
                .and_then(Value::as_array)
                .ok_or("a kinematic object needs 'keyframes' (an array of inline tables)")?;
            let keys = keys
                .iter()
                .enumerate()
                .map(|(k, v)| {
                    let key = v
                        .as_inline_table()
                        .ok_or_else(|| format!("keyframes[{k}] must be an inline table"))?;
                    let time = key
                        .get("time")
                        .and_then(number)
                        .ok_or_else(|| format!("keyframes[{k}] needs a 'time' (s)"))?;
                    let p =
                        triple(key.get("position_mm"), "position_mm").map_err(|e| format!("keyframes[{k}]: {e}"))?;
                    let r =
                        triple(key.get("rotation_deg"), "rotation_deg").map_err(|e| format!("keyframes[{k}]: {e}"))?;
                    Ok((time, pose(p, r)))
                })
                .collect::<Result<Vec<_>, String>>()?;
            ObjectMotion::Kinematic(keys)
        }
        other => return Err(format!("unknown motion '{other}' (known: fixed, kinematic, dynamic)")),
    };
    let object = Object {
        name,
        shape,
        pose: at,
        motion,
    };
    object.validate().map_err(|e| e.to_string())?;
    Ok(object)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn parse(text: &str) -> Result<Vec<Object>, String> {
        let doc: toml_edit::DocumentMut = text.parse().unwrap();
        objects(&doc["objects"], Path::new(""))
    }

    #[test]
    fn every_shape_and_motion_reads_in_millimetres_and_degrees() {
        let objects = parse(
            r#"
[[objects]]
name = "ball"
shape = "ball"
radius_mm = 20
position_mm = [0, 80, 35]
motion = "dynamic"
density = 700

[[objects]]
name = "table"
shape = "box"
half_extents_mm = [50, 50, 5]
rotation_deg = [0, 0, 90]

[[objects]]
name = "rod"
shape = "capsule"
radius_mm = 5
half_height_mm = 30
motion = "kinematic"
keyframes = [{ time = 0, position_mm = [0, 0, 40] }, { time = 1.5, position_mm = [0, 0, 30] }]
"#,
        )
        .unwrap();
        assert_eq!(objects.len(), 3);
        assert_eq!(objects[0].shape, ObjectShape::Ball { radius: 0.02 });
        assert!((objects[0].pose.translation.vector - Vector3::new(0.0, 0.08, 0.035)).norm() < 1e-15);
        assert_eq!(objects[0].motion, ObjectMotion::Dynamic { density: 700.0 });
        let x = objects[1].pose.rotation * Vector3::x();
        assert!((x - Vector3::y()).norm() < 1e-12, "{x}");
        assert_eq!(objects[1].motion, ObjectMotion::Fixed);
        let ObjectMotion::Kinematic(keys) = &objects[2].motion else {
            panic!("kinematic")
        };
        assert_eq!(keys.len(), 2);
        assert!((keys[1].1.translation.z - 0.03).abs() < 1e-15);
        let halfway = objects[2].scripted_pose(0.75).unwrap();
        assert!((halfway.translation.z - 0.035).abs() < 1e-12);
    }

    #[test]
    fn bad_objects_name_the_object_and_the_key() {
        let e = parse("[[objects]]\nname = \"b\"\nshape = \"ball\"\n").unwrap_err();
        assert!(e.contains("objects[0]") && e.contains("radius_mm"), "{e}");
        let e = parse("[[objects]]\nname = \"b\"\nshape = \"ball\"\nradius_mm = 5\ncolour = 1\n").unwrap_err();
        assert!(e.contains("unknown key 'colour'"), "{e}");
        let e = parse("[[objects]]\nname = \"b\"\nshape = \"cone\"\n").unwrap_err();
        assert!(e.contains("unknown shape 'cone'"), "{e}");
        let e = parse("[[objects]]\nname = \"b\"\nshape = \"ball\"\nradius_mm = -5\n").unwrap_err();
        assert!(e.contains("radius must be positive"), "{e}");
        let e =
            parse("[[objects]]\nname = \"b\"\nshape = \"ball\"\nradius_mm = 5\nmotion = \"dynamic\"\n").unwrap_err();
        assert!(e.contains("density"), "{e}");
        let e = parse("[[objects]]\nname = \"b\"\nshape = \"box\"\nhalf_extents_mm = [1, 2]\n").unwrap_err();
        assert!(e.contains("3 numbers"), "{e}");
        let e = parse("[[objects]]\nname = \"m\"\nshape = \"mesh\"\nmesh = \"missing.obj\"\n").unwrap_err();
        assert!(e.contains("missing.obj"), "{e}");
    }
}
