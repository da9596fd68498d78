//! The grasp database: what `ffd plan-catalogue --db` writes and the daemon serves
//! (`[planner] database`). Per part the content digest of its files
//! (`ffgrasp::ObjectModel::content_digest`) and its plan's configuration (pose, base joints,
//! contacts) or the reason it has none, under a header naming what else a plan depends on:
//! the format, the ffhand version, the hand model and the planner's settings. A reader with
//! another of these refuses the whole file, with the reason.

use std::path::{Path, PathBuf};

use ffgrasp::{GraspConfig, ObjectPose, PlannerSettings, SurfacePoint};
use ffkin::HandModel;
use nalgebra::{Matrix3, Rotation3};
use serde_json::{Value, json};
use sha2::Digest;

/// The database's format (the header's `format`).
pub const FORMAT: u64 = 1;

/// This build's version (the header's `ffhand_version`).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Lower-case hex of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex32(s: &str) -> Option<[u8; 32]> {
    if s.len() != 64 || !s.is_ascii() {
        return None;
    }
    let mut out = [0u8; 32];
    for (k, b) in out.iter_mut().enumerate() {
        *b = u8::from_str_radix(&s[2 * k..2 * k + 2], 16).ok()?;
    }
    Some(out)
}

fn sha256_hex(text: &str) -> String {
    hex(&sha2::Sha256::digest(text.as_bytes()))
}

/// SHA-256 of the hand model as parsed: its `Debug` text, which names every link, joint,
/// limit and pad and prints each number in its shortest exact form. A URDF that differs only
/// in comments or layout gives the same digest; one different number does not.
pub fn hand_digest(hand: &HandModel) -> String {
    sha256_hex(&format!("{hand:?}"))
}

/// SHA-256 of the planner's settings (their `Debug` text, as [`hand_digest`]).
pub fn settings_digest(settings: &PlannerSettings) -> String {
    sha256_hex(&format!("{settings:?}"))
}

/// The header a database planned with `hand` and `settings` carries.
pub fn header(hand: &HandModel, settings: &PlannerSettings) -> Value {
    json!({
        "format": FORMAT,
        "ffhand_version": VERSION,
        "hand_digest": hand_digest(hand),
        "settings_digest": settings_digest(settings),
    })
}

/// A rotation's rows (the plan JSON's `r_hm`: exact, where the quaternion beside it is not).
pub fn rotation_rows(r: &Rotation3<f64>) -> [[f64; 3]; 3] {
    let m = r.matrix();
    [0, 1, 2].map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]])
}

/// One part of a database.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredPart {
    /// The part's name.
    pub name: String,
    /// Its object file as planned (absolute).
    pub file: PathBuf,
    /// The content digest of its files when planned.
    pub digest: [u8; 32],
    /// What the catalogue found.
    pub outcome: StoredOutcome,
}

/// A stored part's plan, or why it has none.
#[derive(Clone, Debug, PartialEq)]
pub enum StoredOutcome {
    /// Planned: the optimum's configuration and its d_min (N).
    Planned {
        /// Pose, base joints and contacts.
        config: Box<GraspConfig>,
        /// d_min of the plan, N.
        d_min: f64,
    },
    /// The planner's refusal (`no_grasp`), with its reason.
    Refused(String),
}

/// Why a database is refused.
#[derive(Debug, thiserror::Error)]
pub enum DatabaseError {
    /// The file cannot be read.
    #[error("grasp database {}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a grasp database of this format.
    #[error("grasp database {}: {what}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the field.
        what: String,
    },
    /// Planned by another ffhand version.
    #[error(
        "grasp database {}: planned by ffhand {found}, this is {VERSION}; plan the catalogue again (ffd plan-catalogue --db)",
        path.display()
    )]
    Version {
        /// The file.
        path: PathBuf,
        /// Its version.
        found: String,
    },
    /// Planned with another hand model.
    #[error(
        "grasp database {}: planned with another hand model (digest {found}, this daemon's {ours}); plan the catalogue again with this hand (ffd plan-catalogue --hand)",
        path.display()
    )]
    Hand {
        /// The file.
        path: PathBuf,
        /// Its digest.
        found: String,
        /// Ours.
        ours: String,
    },
    /// Planned with other planner settings.
    #[error(
        "grasp database {}: planned with other planner settings (digest {found}, this daemon's {ours}); plan the catalogue again with this configuration (ffd plan-catalogue --config)",
        path.display()
    )]
    Settings {
        /// The file.
        path: PathBuf,
        /// Its digest.
        found: String,
        /// Ours.
        ours: String,
    },
    /// A stored plan does not evaluate to its stored d_min here (another build's planner).
    #[error(
        "grasp database {}: the plan of {part} gives d_min {here} N here against {stored} N stored; plan the catalogue again with this build",
        path.display()
    )]
    Disagrees {
        /// The file.
        path: PathBuf,
        /// The part.
        part: String,
        /// Its d_min here, N (NaN: the configuration is no longer a grasp).
        here: f64,
        /// Its stored d_min, N.
        stored: f64,
    },
}

/// Reads the database at `path`, refused unless it was planned by this version with `hand`
/// and `settings`.
pub fn read(
    path: &Path,
    hand: &HandModel,
    settings: &PlannerSettings,
) -> Result<Vec<StoredPart>, DatabaseError> {
    let text = std::fs::read_to_string(path).map_err(|source| DatabaseError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, path, hand, settings)
}

fn parse(
    text: &str,
    path: &Path,
    hand: &HandModel,
    settings: &PlannerSettings,
) -> Result<Vec<StoredPart>, DatabaseError> {
    let bad = |what: String| DatabaseError::Malformed {
        path: path.to_path_buf(),
        what,
    };
    let db: Value = serde_json::from_str(text).map_err(|e| bad(format!("not JSON: {e}")))?;
    let head = &db["header"];
    if head.is_null() {
        return Err(bad(
            "no header (a database from before format 1: plan the catalogue again)".into(),
        ));
    }
    let field = |k: &str| {
        head[k]
            .as_str()
            .map(str::to_string)
            .ok_or_else(|| bad(format!("header.{k} missing")))
    };
    if head["format"].as_u64() != Some(FORMAT) {
        return Err(bad(format!(
            "header.format is {}, this ffd reads {FORMAT}",
            head["format"]
        )));
    }
    let version = field("ffhand_version")?;
    if version != VERSION {
        return Err(DatabaseError::Version {
            path: path.to_path_buf(),
            found: version,
        });
    }
    let (found, ours) = (field("hand_digest")?, hand_digest(hand));
    if found != ours {
        return Err(DatabaseError::Hand {
            path: path.to_path_buf(),
            found,
            ours,
        });
    }
    let (found, ours) = (field("settings_digest")?, settings_digest(settings));
    if found != ours {
        return Err(DatabaseError::Settings {
            path: path.to_path_buf(),
            found,
            ours,
        });
    }
    let parts = db["parts"]
        .as_array()
        .ok_or_else(|| bad("parts missing".into()))?;
    let mut stored = Vec::new();
    for (k, p) in parts.iter().enumerate() {
        let what = |w: &str| bad(format!("parts[{k}]: {w}"));
        let status = p["status"].as_str().ok_or_else(|| what("status missing"))?;
        let outcome = match status {
            "planned" => StoredOutcome::Planned {
                config: Box::new(config_of(&p["plan"]).ok_or_else(|| what("plan malformed"))?),
                d_min: p["d_min"].as_f64().ok_or_else(|| what("d_min missing"))?,
            },
            "no_grasp" => StoredOutcome::Refused(
                p["reason"]
                    .as_str()
                    .ok_or_else(|| what("reason missing"))?
                    .to_string(),
            ),
            // A file the catalogue could not load has no content to look up.
            _ => continue,
        };
        stored.push(StoredPart {
            name: p["name"]
                .as_str()
                .ok_or_else(|| what("name missing"))?
                .to_string(),
            file: PathBuf::from(p["file"].as_str().ok_or_else(|| what("file missing"))?),
            digest: p["content_digest"]
                .as_str()
                .and_then(unhex32)
                .ok_or_else(|| what("content_digest missing or not 64 hex digits"))?,
            outcome,
        });
    }
    Ok(stored)
}

/// The configuration of a plan's JSON (`crate::plan::evaluation_json`).
fn config_of(plan: &Value) -> Option<GraspConfig> {
    let v3 = |v: &Value| -> Option<ffkin::Vec3> {
        let a = v.as_array().filter(|a| a.len() == 3)?;
        Some(ffkin::Vec3::new(
            a[0].as_f64()?,
            a[1].as_f64()?,
            a[2].as_f64()?,
        ))
    };
    let rows = plan["r_hm"].as_array().filter(|r| r.len() == 3)?;
    let rows: Vec<ffkin::Vec3> = rows.iter().map(v3).collect::<Option<_>>()?;
    let m = Matrix3::from_rows(&[
        rows[0].transpose(),
        rows[1].transpose(),
        rows[2].transpose(),
    ]);
    let q_s = plan["q_s"].as_array().filter(|q| q.len() == 2)?;
    let points = plan["contacts_object"]
        .as_array()
        .filter(|c| c.len() == 4)?;
    let normals = plan["normals_object"].as_array().filter(|c| c.len() == 4)?;
    let mut contacts = [SurfacePoint {
        point: ffkin::Vec3::zeros(),
        normal: ffkin::Vec3::zeros(),
    }; 4];
    for (c, (p, n)) in contacts.iter_mut().zip(points.iter().zip(normals)) {
        c.point = v3(p)?;
        c.normal = v3(n)?;
    }
    Some(GraspConfig {
        pose: ObjectPose {
            p_m: v3(&plan["p_m"])?,
            r_hm: Rotation3::from_matrix_unchecked(m),
            q_s_mm: [q_s[0].as_f64()?, q_s[1].as_f64()?],
        },
        contacts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> (HandModel, PlannerSettings) {
        let cfg = crate::serve::config::DaemonConfig::default();
        (
            HandModel::default_hand(),
            cfg.planner.planner_settings(&cfg.controller),
        )
    }

    fn database(header: Value) -> String {
        json!({"header": header, "parts": []}).to_string()
    }

    #[test]
    fn a_database_planned_otherwise_is_refused_with_what_differs() {
        let (hand, settings) = shipped();
        let path = Path::new("grasps.json");
        let ok = header(&hand, &settings);
        assert!(parse(&database(ok.clone()), path, &hand, &settings).is_ok());
        let mut other = ok.clone();
        other["ffhand_version"] = "0.0.0".into();
        let e = parse(&database(other), path, &hand, &settings).unwrap_err();
        assert!(matches!(e, DatabaseError::Version { .. }), "{e}");
        // One joint's torque limit changed is another hand.
        let urdf = ffkin::DEFAULT_URDF.replacen("effort=\"2.8\"", "effort=\"2.9\"", 1);
        assert_ne!(urdf, ffkin::DEFAULT_URDF);
        let hand2 = HandModel::from_urdf_str(&urdf).unwrap();
        let e = parse(&database(ok.clone()), path, &hand2, &settings).unwrap_err();
        assert!(matches!(e, DatabaseError::Hand { .. }), "{e}");
        assert!(e.to_string().contains("ffd plan-catalogue --hand"), "{e}");
        // So is one setting.
        let settings2 = PlannerSettings {
            pad_fit: None,
            ..settings
        };
        let e = parse(&database(ok.clone()), path, &hand, &settings2).unwrap_err();
        assert!(matches!(e, DatabaseError::Settings { .. }), "{e}");
        for (text, what) in [
            ("{", "not JSON"),
            ("{\"parts\": []}", "no header"),
            (&database(json!({"format": 7})), "header.format"),
        ] {
            let e = parse(text, path, &hand, &settings).unwrap_err();
            assert!(e.to_string().contains(what), "{e}");
        }
    }

    #[test]
    fn the_digests_are_of_what_was_parsed() {
        let (hand, settings) = shipped();
        let again =
            HandModel::from_urdf_str(&format!("{}\n<!-- a comment -->\n", ffkin::DEFAULT_URDF))
                .unwrap();
        assert_eq!(hand_digest(&hand), hand_digest(&again));
        assert_eq!(
            settings_digest(&settings),
            settings_digest(&settings.clone())
        );
        assert_eq!(hand_digest(&hand).len(), 64);
        assert_eq!(unhex32(&hex(&[7u8; 32])), Some([7u8; 32]));
        assert_eq!(unhex32("zz"), None);
    }
}
