//! The arm's motion as the hand feels it: timed keyframes of the gravity direction in Σh (and
//! optionally the hand's acceleration) and of the seat offset — lift, rotate, bank (§5).

use std::path::Path;

use ffkin::Vec3;
use serde::Deserialize;

use crate::config::ConfigError;

/// The built-in scenario (`config/scenarios/pick_rotate_bank.toml`).
pub const DEFAULT_SCENARIO: &str = include_str!("../../../config/scenarios/pick_rotate_bank.toml");

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    #[serde(default = "default_gravity")]
    gravity_mps2: f64,
    keyframe: Vec<KeyframeFile>,
}

fn default_gravity() -> f64 {
    9.81
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct KeyframeFile {
    t_s: f64,
    gravity_hand: [f64; 3],
    #[serde(default)]
    seat_offset_mm: f64,
    #[serde(default)]
    accel_hand_mps2: [f64; 3],
}

/// One keyframe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keyframe {
    /// Time from the scenario's start, s.
    pub t_s: f64,
    /// Unit gravity direction in Σh.
    pub gravity_dir_hand: Vec3,
    /// Seat offset, mm.
    pub seat_offset_mm: f64,
    /// The hand's acceleration in Σh, m/s².
    pub accel_hand_mps2: Vec3,
}

/// What the hand feels at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Gravity minus the hand's acceleration, Σh, m/s².
    pub gravity_hand_mps2: Vec3,
    /// Seat offset, mm.
    pub seat_offset_mm: f64,
}

/// A scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    gravity_mps2: f64,
    keyframes: Vec<Keyframe>,
}

impl Scenario {
    /// Parses a scenario (`name` for errors).
    pub fn parse(text: &str, name: &str) -> Result<Self, ConfigError> {
        let err = |what: String| ConfigError::new(name, what);
        let f: ScenarioFile =
            toml::from_str(text).map_err(|e| err(e.to_string().replace('\n', " ")))?;
        if !(f.gravity_mps2.is_finite() && f.gravity_mps2 >= 0.0) {
            return Err(err("gravity_mps2 must be finite and ≥ 0".into()));
        }
        if f.keyframe.is_empty() {
            return Err(err("at least one [[keyframe]] is needed".into()));
        }
        let mut keyframes = Vec::with_capacity(f.keyframe.len());
        for (i, k) in f.keyframe.iter().enumerate() {
            let finite = k.t_s.is_finite()
                && k.seat_offset_mm.is_finite()
                && k.gravity_hand
                    .iter()
                    .chain(&k.accel_hand_mps2)
                    .all(|v| v.is_finite());
            if !finite {
                return Err(err(format!("keyframe[{i}]: every number must be finite")));
            }
            if i > 0
                && k.t_s
                    <= keyframes
                        .last()
                        .map(|p: &Keyframe| p.t_s)
                        .unwrap_or(f64::NEG_INFINITY)
            {
                return Err(err(format!(
                    "keyframe[{i}]: t_s = {} does not increase",
                    k.t_s
                )));
            }
            if i == 0 && k.t_s != 0.0 {
                return Err(err("keyframe[0]: t_s must be 0".into()));
            }
            let dir = Vec3::from(k.gravity_hand)
                .try_normalize(1e-9)
                .ok_or_else(|| err(format!("keyframe[{i}]: gravity_hand must not be zero")))?;
            keyframes.push(Keyframe {
                t_s: k.t_s,
                gravity_dir_hand: dir,
                seat_offset_mm: k.seat_offset_mm,
                accel_hand_mps2: Vec3::from(k.accel_hand_mps2),
            });
        }
        Ok(Self {
            gravity_mps2: f.gravity_mps2,
            keyframes,
        })
    }

    /// Reads a scenario file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(&name, format!("cannot read: {e}")))?;
        Self::parse(&text, &name)
    }

    /// The built-in §5 scenario.
    pub fn builtin() -> Self {
        Self::parse(DEFAULT_SCENARIO, "built-in scenario").expect("the built-in scenario parses")
    }

    /// Length, s (the last keyframe's time).
    pub fn length_s(&self) -> f64 {
        self.keyframes.last().map(|k| k.t_s).unwrap_or(0.0)
    }

    /// The keyframes.
    pub fn keyframes(&self) -> &[Keyframe] {
        &self.keyframes
    }

    /// The motion at `t_s` from the start (before 0: the first keyframe, after the end: the
    /// last). Directions are blended linearly and normalised, with a smoothstep in time.
    pub fn at(&self, t_s: f64) -> Motion {
        let ks = &self.keyframes;
        let motion = |dir: Vec3, seat: f64, accel: Vec3| Motion {
            gravity_hand_mps2: dir * self.gravity_mps2 - accel,
            seat_offset_mm: seat,
        };
        let first = &ks[0];
        if t_s <= first.t_s {
            return motion(
                first.gravity_dir_hand,
                first.seat_offset_mm,
                first.accel_hand_mps2,
            );
        }
        for w in ks.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            if t_s < b.t_s {
                let x = (t_s - a.t_s) / (b.t_s - a.t_s);
                let s = x * x * (3.0 - 2.0 * x);
                let dir = (a.gravity_dir_hand * (1.0 - s) + b.gravity_dir_hand * s)
                    .try_normalize(1e-9)
                    .unwrap_or(b.gravity_dir_hand);
                return motion(
                    dir,
                    a.seat_offset_mm + (b.seat_offset_mm - a.seat_offset_mm) * s,
                    a.accel_hand_mps2 * (1.0 - s) + b.accel_hand_mps2 * s,
                );
            }
        }
        let last = ks.last().unwrap_or(first);
        motion(
            last.gravity_dir_hand,
            last.seat_offset_mm,
            last.accel_hand_mps2,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_scenario_lifts_rotates_banks_and_returns() {
        let s = Scenario::builtin();
        assert_eq!(s.length_s(), 18.0);
        let g0 = s.at(0.0);
        assert!((g0.gravity_hand_mps2 - Vec3::new(0.0, 9.81, 0.0)).norm() < 1e-12);
        assert_eq!(s.at(2.5).seat_offset_mm, 60.0);
        let banked = s.at(11.0).gravity_hand_mps2;
        assert!((banked.norm() - 9.81).abs() < 1e-9 && banked.x < -3.0 && banked.z > 6.0);
        let end = s.at(100.0);
        assert_eq!(end.seat_offset_mm, 0.0);
        assert!((end.gravity_hand_mps2 - g0.gravity_hand_mps2).norm() < 1e-12);
        // Continuous at keyframes, magnitude kept in between.
        for i in 0..1800 {
            let t = i as f64 * 0.01;
            let (a, b) = (s.at(t), s.at(t + 1e-6));
            assert!(
                (a.gravity_hand_mps2 - b.gravity_hand_mps2).norm() < 1e-3,
                "jump at {t}"
            );
            assert!((a.gravity_hand_mps2.norm() - 9.81).abs() < 1e-9);
        }
    }

    #[test]
    fn refuses_bad_scenarios_by_key() {
        let bad = |text: &str, what: &str| {
            let e = Scenario::parse(text, "s.toml").unwrap_err();
            assert!(e.to_string().contains(what), "{e} should mention {what}");
        };
        bad("keyframe = []", "at least one");
        bad(
            "[[keyframe]]\nt_s = 1.0\ngravity_hand = [0,1,0]",
            "t_s must be 0",
        );
        bad(
            "[[keyframe]]\nt_s = 0.0\ngravity_hand = [0,0,0]",
            "must not be zero",
        );
        bad(
            "[[keyframe]]\nt_s = 0.0\ngravity_hand = [0,1,0]\n[[keyframe]]\nt_s = 0.0\ngravity_hand = [0,1,0]",
            "does not increase",
        );
        bad(
            "[[keyframe]]\nt_s = 0.0\ngravity_hand = [0,1,0]\ncolour = 1",
            "colour",
        );
    }
}
