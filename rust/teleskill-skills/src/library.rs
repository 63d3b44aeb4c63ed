//! Versioned JSON skill files and a named skill library.
//!
//! Format `teleskill-skill`, version 2 (one skill per file):
//! ```json
//! { "format": "teleskill-skill", "version": 2, "name": "reach",
//!   "metadata": { "demo_source": "demo.csv", "samples": 2001, "frame": "base",
//!                 "units": { "position": "m", "orientation": "unit quaternion w,x,y,z", "time": "s" },
//!                 "created_by": "teleskill 0.1.0", "notes": "" },
//!   "gains": { "alpha_z": 60.0, "beta_z": 15.0, "alpha_x": 4.605, "basis": 50, "scaling": "rotation_scale" },
//!   "demo": { "start": [x,y,z,qw,qx,qy,qz], "goal": [...], "duration_s": 2.0,
//!             "goal_velocity": [vx,vy,vz], "goal_angular_velocity": [wx,wy,wz],
//!             "rotation": [rx,ry,rz], "has_orientation": true,
//!             "position_scalable": true, "orientation_scalable": true },
//!   "weights": { "position": [[w_1..w_N] ×3], "orientation": [[w_1..w_N] ×3] } }
//! ```
//! `rotation` is the demonstrated `2 log(q_g q̄₀)` on the branch the demo took (norm > π for
//! rotations beyond 180°). Weights are in the demonstration's units and frame (forcing term of the error dynamics, see
//! [`crate::cartesian`]). A library file (`teleskill-skill-library`, version 2) holds
//! `{ "skills": { name: <skill object> } }`.
//!
//! Version 2 learns the forcing term against a minimum-jerk transport instead of a fixed goal
//! (see [`crate::cartesian`]): version-1 weights mean something else, so a version-1 file is
//! refused with a message asking to refit it from its demonstration (nothing is guessed).
//!
//! Readers reject other formats, newer versions ([`Error::UnsupportedVersion`]), truncated or
//! corrupt JSON and inconsistent content with a clear [`Error`]. Writers write a temporary file in
//! the same directory and rename it over the target, so a failure never leaves a partial file.

use crate::basis::Basis;
use crate::cartesian::{CartesianModel, DmpGains, Pose};
use crate::error::Error;
use crate::quat;
use crate::transform::ScalingMode;
use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Format name of a single skill file.
pub const SKILL_FORMAT: &str = "teleskill-skill";
/// Format name of a library file.
pub const LIBRARY_FORMAT: &str = "teleskill-skill-library";
/// Newest format version this build reads and the one it writes.
pub const FORMAT_VERSION: u64 = 2;

/// Descriptive metadata stored with a skill.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    /// Where the demonstration came from (file name, device, session).
    pub demo_source: String,
    /// Number of demonstration samples.
    pub samples: usize,
    /// Frame the poses are expressed in.
    pub frame: String,
    /// Units per quantity.
    pub units: BTreeMap<String, String>,
    /// Writer identification.
    pub created_by: String,
    /// Free text (e.g. "corrected from reach by 3 human corrections").
    #[serde(default)]
    pub notes: String,
}

impl Metadata {
    /// Metadata with the standard units and frame.
    pub fn new(demo_source: &str, samples: usize) -> Metadata {
        let mut units = BTreeMap::new();
        units.insert("position".into(), "m".into());
        units.insert("orientation".into(), "unit quaternion w,x,y,z (Hamilton)".into());
        units.insert("time".into(), "s".into());
        Metadata {
            demo_source: demo_source.into(),
            samples,
            frame: "base".into(),
            units,
            created_by: concat!("teleskill ", env!("CARGO_PKG_VERSION")).into(),
            notes: String::new(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct GainsV1 {
    alpha_z: f64,
    beta_z: f64,
    alpha_x: f64,
    basis: usize,
    scaling: ScalingMode,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct DemoV1 {
    start: [f64; 7],
    goal: [f64; 7],
    duration_s: f64,
    goal_velocity: [f64; 3],
    /// Junction angular velocity \[rad/s\]; absent in files written before it existed (they
    /// end at rest in orientation, which is what 0 means).
    #[serde(default)]
    goal_angular_velocity: [f64; 3],
    rotation: [f64; 3],
    has_orientation: bool,
    position_scalable: bool,
    orientation_scalable: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct WeightsV1 {
    position: [Vec<f64>; 3],
    orientation: [Vec<f64>; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct SkillV1 {
    format: String,
    version: u64,
    name: String,
    metadata: Metadata,
    gains: GainsV1,
    demo: DemoV1,
    weights: WeightsV1,
}

/// A named skill: the learned model plus its metadata.
#[derive(Debug, Clone, PartialEq)]
pub struct Skill {
    /// Skill name (library key).
    pub name: String,
    /// Metadata.
    pub metadata: Metadata,
    /// The learned model.
    pub model: CartesianModel,
}

fn pose7(p: &Pose) -> [f64; 7] {
    let q = quat::to_wxyz(&p.orientation);
    [p.position.x, p.position.y, p.position.z, q[0], q[1], q[2], q[3]]
}

fn pose_from7(v: &[f64; 7]) -> Pose {
    Pose::new(Vector3::new(v[0], v[1], v[2]), [v[3], v[4], v[5], v[6]])
}

impl Skill {
    fn to_v1(&self) -> SkillV1 {
        let m = &self.model;
        let col = |c: usize| m.weights.iter().map(|w| w[c]).collect::<Vec<f64>>();
        SkillV1 {
            format: SKILL_FORMAT.into(),
            version: FORMAT_VERSION,
            name: self.name.clone(),
            metadata: self.metadata.clone(),
            gains: GainsV1 {
                alpha_z: m.gains.alpha_z,
                beta_z: 0.25 * m.gains.alpha_z,
                alpha_x: m.gains.alpha_x,
                basis: m.basis.len(),
                scaling: m.gains.scaling,
            },
            demo: DemoV1 {
                start: pose7(&m.demo_start),
                goal: pose7(&m.demo_goal),
                duration_s: m.demo_duration,
                goal_velocity: [m.demo_goal_velocity.x, m.demo_goal_velocity.y, m.demo_goal_velocity.z],
                goal_angular_velocity: m.demo_goal_angular_velocity.into(),
                rotation: [m.demo_rotation.x, m.demo_rotation.y, m.demo_rotation.z],
                has_orientation: m.has_orientation,
                position_scalable: m.position_scalable,
                orientation_scalable: m.orientation_scalable,
            },
            weights: WeightsV1 { position: [col(0), col(1), col(2)], orientation: [col(3), col(4), col(5)] },
        }
    }

    fn from_v1(v: SkillV1) -> Result<Skill, Error> {
        let bad = |reason: String| Error::SkillFile { reason };
        let g = &v.gains;
        if (g.beta_z - 0.25 * g.alpha_z).abs() > 1e-9 * g.alpha_z.abs().max(1.0) {
            return Err(bad(format!("beta_z must equal alpha_z/4 (critical damping), got {} and {}", g.alpha_z, g.beta_z)));
        }
        let gains = DmpGains { alpha_z: g.alpha_z, alpha_x: g.alpha_x, scaling: g.scaling };
        gains.validate()?;
        let basis = Basis::new(g.basis, g.alpha_x)?;
        for (name, cols) in [("position", &v.weights.position), ("orientation", &v.weights.orientation)] {
            for c in cols.iter() {
                if c.len() != g.basis {
                    return Err(bad(format!("{name} weights have {} entries, gains.basis says {}", c.len(), g.basis)));
                }
            }
        }
        let weights = (0..g.basis)
            .map(|i| {
                Vector6::new(
                    v.weights.position[0][i],
                    v.weights.position[1][i],
                    v.weights.position[2][i],
                    v.weights.orientation[0][i],
                    v.weights.orientation[1][i],
                    v.weights.orientation[2][i],
                )
            })
            .collect();
        let gv = v.demo.goal_velocity;
        let model = CartesianModel {
            gains,
            basis,
            weights,
            demo_start: pose_from7(&v.demo.start),
            demo_goal: pose_from7(&v.demo.goal),
            demo_duration: v.demo.duration_s,
            demo_goal_velocity: Vector3::new(gv[0], gv[1], gv[2]),
            demo_goal_angular_velocity: Vector3::from(v.demo.goal_angular_velocity),
            demo_rotation: Vector3::new(v.demo.rotation[0], v.demo.rotation[1], v.demo.rotation[2]),
            has_orientation: v.demo.has_orientation,
            position_scalable: v.demo.position_scalable,
            orientation_scalable: v.demo.orientation_scalable,
        };
        model.validate().map_err(|e| bad(format!("inconsistent content: {e}")))?;
        Ok(Skill { name: v.name, metadata: v.metadata, model })
    }

    /// Serialises to the current-version JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.to_v1()).expect("skill serialisation cannot fail")
    }

    /// Parses JSON text, checking format name and version first.
    pub fn from_json(text: &str) -> Result<Skill, Error> {
        let value = parse_checked(text, SKILL_FORMAT)?;
        let v: SkillV1 = serde_json::from_value(value).map_err(|e| Error::SkillFile { reason: format!("invalid content: {e}") })?;
        Skill::from_v1(v)
    }

    /// Writes the skill to `path` atomically (temporary file + rename).
    pub fn save(&self, path: &Path) -> Result<(), Error> {
        write_atomic(path, self.to_json().as_bytes())
    }

    /// Reads a skill file.
    pub fn load(path: &Path) -> Result<Skill, Error> {
        let text = read_text_limited(path)?;
        Skill::from_json(&text).map_err(|e| match e {
            Error::SkillFile { reason } => Error::SkillFile { reason: format!("{}: {reason}", path.display()) },
            other => other,
        })
    }
}

fn parse_checked(text: &str, format: &str) -> Result<serde_json::Value, Error> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| Error::SkillFile {
        reason: if e.is_eof() {
            format!("truncated JSON (ends early at line {} column {})", e.line(), e.column())
        } else {
            format!("corrupt JSON: {e}")
        },
    })?;
    let found = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
    if found != format {
        return Err(Error::SkillFile { reason: format!("not a {format} file (format = {found:?})") });
    }
    let version = value
        .get("version")
        .and_then(|v| v.as_u64())
        .ok_or(Error::SkillFile { reason: "missing or invalid `version`".into() })?;
    if version > FORMAT_VERSION {
        return Err(Error::UnsupportedVersion { found: version, supported: FORMAT_VERSION });
    }
    if version == 0 {
        return Err(Error::SkillFile { reason: "version 0 is not a released format".into() });
    }
    if version < FORMAT_VERSION {
        return Err(Error::SkillFile {
            reason: format!(
                "version {version} was learned with the fixed-goal formulation, whose weights version {FORMAT_VERSION} \
                 cannot reuse; refit the skill from its demonstration (teleskill dmp fit)"
            ),
        });
    }
    Ok(value)
}

/// Largest skill or library file read (skill files are kilobytes to a few megabytes; a device or
/// a wrong path must give an error, not exhaust memory).
pub const MAX_SKILL_FILE_BYTES: u64 = 256 << 20;

fn read_text_limited(path: &Path) -> Result<String, Error> {
    use std::io::Read;
    let io = |reason: String| Error::Io { path: path.display().to_string(), reason };
    let mut text = String::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_SKILL_FILE_BYTES + 1).read_to_string(&mut text))
        .map_err(|e| io(e.to_string()))?;
    if text.len() as u64 > MAX_SKILL_FILE_BYTES {
        return Err(io(format!("larger than {MAX_SKILL_FILE_BYTES} bytes")));
    }
    Ok(text)
}

/// Writes `bytes` to `path` through a temporary sibling file and a rename (atomic on POSIX).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), Error> {
    use std::io::Write;
    let io = |e: std::io::Error| Error::Io { path: path.display().to_string(), reason: e.to_string() };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let file_name = path.file_name().ok_or(Error::Io { path: path.display().to_string(), reason: "not a file path".into() })?;
    let tmp = dir.join(format!(".{}.tmp{}", file_name.to_string_lossy(), std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// A collection of named skills stored in one file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SkillLibrary {
    /// Skills by name.
    pub skills: BTreeMap<String, Skill>,
}

#[derive(Serialize, Deserialize)]
struct LibraryV1 {
    format: String,
    version: u64,
    skills: BTreeMap<String, serde_json::Value>,
}

impl SkillLibrary {
    /// Adds or replaces a skill under its name.
    pub fn insert(&mut self, skill: Skill) {
        self.skills.insert(skill.name.clone(), skill);
    }

    /// A skill by name.
    pub fn get(&self, name: &str) -> Option<&Skill> {
        self.skills.get(name)
    }

    /// Serialises the library.
    pub fn to_json(&self) -> String {
        let skills = self
            .skills
            .iter()
            .map(|(k, s)| (k.clone(), serde_json::to_value(s.to_v1()).expect("serialisable")))
            .collect();
        serde_json::to_string_pretty(&LibraryV1 { format: LIBRARY_FORMAT.into(), version: FORMAT_VERSION, skills }).expect("serialisable")
    }

    /// Parses a library, checking format and version of the library and of every skill.
    pub fn from_json(text: &str) -> Result<SkillLibrary, Error> {
        let value = parse_checked(text, LIBRARY_FORMAT)?;
        let lib: LibraryV1 = serde_json::from_value(value).map_err(|e| Error::SkillFile { reason: format!("invalid library: {e}") })?;
        let mut out = SkillLibrary::default();
        for (name, v) in lib.skills {
            let skill = Skill::from_json(&v.to_string()).map_err(|e| Error::SkillFile { reason: format!("skill `{name}`: {e}") })?;
            out.skills.insert(name, skill);
        }
        Ok(out)
    }

    /// Writes the library atomically.
    pub fn save(&self, path: &Path) -> Result<(), Error> {
        write_atomic(path, self.to_json().as_bytes())
    }

    /// Reads a library file.
    pub fn load(path: &Path) -> Result<SkillLibrary, Error> {
        let text = read_text_limited(path)?;
        SkillLibrary::from_json(&text)
    }
}
