//! The motion files: CSV and JSON keyframes read into a [`Motion`] and
//! written from one (the formats of the parent module's docs), every error a
//! [`MotionError`] naming the file and the place.

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Interpolation, Keyframe, Location, Motion, MotionError};
use crate::skeleton::{Dof, Pose};

/// JSON form of a motion (angles in degrees).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MotionFile {
    #[serde(default)]
    interpolation: Interpolation,
    keyframes: Vec<KeyframeFile>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct KeyframeFile {
    time: f64,
    #[serde(default)]
    pose: PoseEntries,
}

/// A keyframe's `pose` object, every entry in file order: a JSON map read
/// into a map would keep only the last of two equal keys, silently.
#[derive(Default)]
struct PoseEntries(Vec<(String, f64)>);

impl Serialize for PoseEntries {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for PoseEntries {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Entries;
        impl<'de> serde::de::Visitor<'de> for Entries {
            type Value = PoseEntries;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object of joint angles in degrees")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<PoseEntries, A::Error> {
                let mut entries = Vec::with_capacity(map.size_hint().unwrap_or(0));
                while let Some(entry) = map.next_entry::<String, f64>()? {
                    entries.push(entry);
                }
                Ok(PoseEntries(entries))
            }
        }
        deserializer.deserialize_map(Entries)
    }
}

impl Motion {
    /// Loads a `.csv` or `.json` motion file (module docs).
    pub fn load(path: &Path) -> Result<Self, MotionError> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        if !matches!(ext.as_deref(), Some("csv" | "json")) {
            return Err(MotionError::Format { file: path.into() });
        }
        let text = std::fs::read_to_string(path).map_err(|source| MotionError::Io {
            file: path.into(),
            source,
        })?;
        // a UTF-8 byte order mark (spreadsheet exports) is not part of the text
        let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
        if ext.as_deref() == Some("csv") {
            Self::parse_csv(text, path)
        } else {
            Self::parse_json(text, path)
        }
    }

    /// Writes the motion as `.csv` or `.json` by the extension of `path`.
    /// (CSV keeps no interpolation: it loads back linear.)
    pub fn save(&self, path: &Path) -> Result<(), MotionError> {
        let text = match path.extension().and_then(|e| e.to_str()) {
            Some("csv") => self.to_csv(),
            Some("json") => self.to_json(),
            _ => return Err(MotionError::Format { file: path.into() }),
        };
        std::fs::write(path, text).map_err(|source| MotionError::Io {
            file: path.into(),
            source,
        })
    }

    /// Parses CSV text; `file` names it in errors.
    pub fn parse_csv(text: &str, file: &Path) -> Result<Self, MotionError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut rows = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let Some((header_line, header)) = rows.next() else {
            return Err(MotionError::Empty { file: file.into() });
        };
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        if names[0] != "time" {
            return Err(MotionError::Header {
                file: file.into(),
                location: Location::Line(header_line),
                found: names[0].into(),
            });
        }
        let mut dofs = Vec::with_capacity(names.len() - 1);
        for name in &names[1..] {
            let location = Location::Line(header_line);
            let dof = Dof::from_name(name).ok_or_else(|| MotionError::UnknownDof {
                file: file.into(),
                location,
                name: (*name).into(),
            })?;
            if dofs.contains(&dof) {
                return Err(MotionError::DuplicateDof {
                    file: file.into(),
                    location,
                    name: (*name).into(),
                });
            }
            dofs.push(dof);
        }
        let mut keyframes = Vec::new();
        let mut lines = Vec::new();
        for (line, row) in rows {
            let location = Location::Line(line);
            let fields: Vec<&str> = row.split(',').map(str::trim).collect();
            if fields.len() != names.len() {
                return Err(MotionError::FieldCount {
                    file: file.into(),
                    location,
                    expected: names.len(),
                    got: fields.len(),
                });
            }
            let mut values = Vec::with_capacity(fields.len());
            for (field, text) in names.iter().zip(&fields) {
                let v: f64 = text.parse().map_err(|_| MotionError::Number {
                    file: file.into(),
                    location,
                    field: (*field).into(),
                    text: (*text).into(),
                })?;
                if !v.is_finite() {
                    return Err(MotionError::NonFinite {
                        file: file.into(),
                        location,
                        field: (*field).into(),
                    });
                }
                values.push(v);
            }
            let mut pose = Pose::default();
            for (dof, deg) in dofs.iter().zip(&values[1..]) {
                pose.set(*dof, deg.to_radians());
            }
            keyframes.push(Keyframe { time: values[0], pose });
            lines.push(line);
        }
        Self::validated(keyframes, Interpolation::Linear, file, |k| Location::Line(lines[k]))
    }

    /// Parses JSON text; `file` names it in errors.
    pub fn parse_json(text: &str, file: &Path) -> Result<Self, MotionError> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let parsed: MotionFile = serde_json::from_str(text).map_err(|e| MotionError::Json {
            file: file.into(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        let mut keyframes = Vec::with_capacity(parsed.keyframes.len());
        for (k, key) in parsed.keyframes.into_iter().enumerate() {
            let mut pose = Pose::default();
            let mut seen = Vec::with_capacity(key.pose.0.len());
            for (name, deg) in &key.pose.0 {
                let dof = Dof::from_name(name).ok_or_else(|| MotionError::UnknownDof {
                    file: file.into(),
                    location: Location::Keyframe(k),
                    name: name.clone(),
                })?;
                if seen.contains(&dof) {
                    return Err(MotionError::DuplicateDof {
                        file: file.into(),
                        location: Location::Keyframe(k),
                        name: name.clone(),
                    });
                }
                seen.push(dof);
                pose.set(dof, deg.to_radians());
            }
            keyframes.push(Keyframe { time: key.time, pose });
        }
        Self::validated(keyframes, parsed.interpolation, file, Location::Keyframe)
    }

    /// The motion as CSV (every degree of freedom, degrees).
    pub fn to_csv(&self) -> String {
        let mut out = String::from("time");
        for dof in Dof::ALL {
            out.push(',');
            out.push_str(&dof.name());
        }
        out.push('\n');
        for key in &self.keyframes {
            out.push_str(&key.time.to_string());
            for a in key.pose.angles {
                out.push(',');
                out.push_str(&a.to_degrees().to_string());
            }
            out.push('\n');
        }
        out
    }

    /// The motion as JSON (every degree of freedom, degrees).
    pub fn to_json(&self) -> String {
        let file = MotionFile {
            interpolation: self.interpolation,
            keyframes: self
                .keyframes
                .iter()
                .map(|k| KeyframeFile {
                    time: k.time,
                    pose: PoseEntries(k.pose.named().map(|(n, a)| (n, a.to_degrees())).collect()),
                })
                .collect(),
        };
        serde_json::to_string_pretty(&file).unwrap_or_default()
    }
}
