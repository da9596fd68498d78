//! Gains and limits of the controller, with their units, defaults and validation.

use ffkin::Vec4;

/// Gains of the two loops of eq. (49)–(50).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// K_p of the joint PID of eq. (49) for q2..q5: N·mm/rad (q2..q4), N/mm (q5).
    pub kp: Vec4,
    /// K_v: N·mm·s/rad, N·s/mm. Acts on the measured velocity (derivative on measurement).
    pub kv: Vec4,
    /// K_i: N·mm/(rad·s), N/(mm·s).
    pub ki: Vec4,
    /// Bound on each joint integrator's contribution, as a fraction of the joint's effort
    /// limit (anti-windup).
    pub integral_limit_fraction: f64,
    /// K_fp of eq. (50): fingertip offset per newton of force error, mm/N.
    pub kfp: f64,
    /// K_fi of eq. (50): mm/(N·s).
    pub kfi: f64,
    /// Bound on |Δp_d| of eq. (50), mm (anti-windup of the force integrator).
    pub max_offset_mm: f64,
    /// Bound on the speed of Δp_d, mm/s: the sensorless estimate reads the servo's inertial
    /// torques as force, so the fingertip reference must move gently.
    pub max_offset_rate_mm_s: f64,
    /// Time constant of the low-pass on the force estimate that the force loop and the
    /// contact detection use, s.
    pub force_filter_s: f64,
    /// The force integrator stops inside this error, N.
    pub force_deadband_n: f64,
    /// Fraction of K_fi acting on the tangential part of the force error (the normal part
    /// gets all of it). The sensorless estimate of the tangential force is biased when the
    /// pad touches off its centre, and friction carries the tangential load passively, so a
    /// full tangential integrator only winds the fingertip along the surface until it slips.
    pub tangential_integral_fraction: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            // The joint PID keeps delay margin for a host that is late now and then: with every
            // second command lost (the drives keep the one before) or 4–8-cycle stalls, the
            // grasp still holds (ffd's `late_commands` test). Twice these gains did not: every
            // third command late was a squeeze timeout or a tracking error.
            kp: Vec4::new(30000.0, 30000.0, 30000.0, 12.0),
            kv: Vec4::new(110.0, 500.0, 225.0, 0.225),
            ki: Vec4::new(150000.0, 150000.0, 150000.0, 60.0),
            integral_limit_fraction: 0.3,
            kfp: 0.02,
            kfi: 3.0,
            max_offset_mm: 25.0,
            max_offset_rate_mm_s: 20.0,
            force_filter_s: 0.02,
            force_deadband_n: 0.2,
            tangential_integral_fraction: 0.3,
        }
    }
}

impl Gains {
    /// The revision of the built-in joint PID gains (K_p, K_v, K_i), which `config/ffd.toml`
    /// does not set: a recording names the revision it ran under, so that `ffd replay` runs a
    /// recording of an older binary with that binary's gains, bit for bit.
    pub const JOINT_PID_REVISION: u32 = 2;

    /// These gains with the joint PID gains of built-in revision `revision` (1: up to this
    /// change, twice as stiff and with too little delay margin; 2: today's); `None` for a
    /// revision this binary does not know.
    pub fn with_joint_pid_revision(self, revision: u32) -> Option<Self> {
        match revision {
            1 => Some(Self {
                kp: Vec4::new(50000.0, 50000.0, 50000.0, 20.0),
                kv: Vec4::new(220.0, 1000.0, 450.0, 0.45),
                ki: Vec4::new(250000.0, 250000.0, 250000.0, 100.0),
                ..self
            }),
            Self::JOINT_PID_REVISION => {
                let d = Self::default();
                Some(Self {
                    kp: d.kp,
                    kv: d.kv,
                    ki: d.ki,
                    ..self
                })
            }
            _ => None,
        }
    }
}

/// How long each moving phase may last before it is a fault, s (bus time). A joint move's
/// own duration is known (its slowest joint at its speed), so Preshape's and Release's
/// timeouts count from its end: they bound how long the joints may lag, not how far they go.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhaseTimeouts {
    /// Preshape: the joint move to the stand-off, beyond the move's own duration.
    pub preshape_s: f64,
    /// Approach: until every finger feels its contact.
    pub approach_s: f64,
    /// Squeeze: until the forces converge to their references.
    pub squeeze_s: f64,
    /// Release: beyond the force ramp down and the opening move's own duration.
    pub release_s: f64,
}

impl PhaseTimeouts {
    /// In the order Preshape, Approach, Squeeze, Release (the order of `config/ffd.toml`'s
    /// array form).
    pub const fn from_array(t: [f64; 4]) -> Self {
        Self {
            preshape_s: t[0],
            approach_s: t[1],
            squeeze_s: t[2],
            release_s: t[3],
        }
    }

    /// The four timeouts in the order of [`PhaseTimeouts::from_array`].
    pub const fn to_array(self) -> [f64; 4] {
        [
            self.preshape_s,
            self.approach_s,
            self.squeeze_s,
            self.release_s,
        ]
    }
}

impl Default for PhaseTimeouts {
    fn default() -> Self {
        Self::from_array([5.0, 5.0, 3.0, 5.0])
    }
}

/// What the safe state does.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SafeState {
    /// Hold the joints where they are, with torques bounded to `safe_effort_fraction` of the
    /// limits.
    #[default]
    HoldPosition,
    /// Back every fingertip away from the part along its normal by the stand-off (open the
    /// hand), torques bounded the same way.
    Open,
}

/// Configuration of the controller. All times are bus time (the feedback's stamps).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerConfig {
    /// Loop gains.
    pub gains: Gains,
    /// Joint friction interval of eq. (48), upper bound τ_fp per joint 2..5 (N·mm, N).
    pub friction_pos: Vec4,
    /// Joint friction interval of eq. (48), lower bound magnitude τ_fm per joint 2..5.
    pub friction_neg: Vec4,
    /// Bus period assumed at the first tick, s.
    pub nominal_period_s: f64,
    /// Feedback older than this (stamp to stamp) is stale, s.
    pub stale_timeout_s: f64,
    /// This many consecutive missed sequence numbers is a fault.
    pub max_sequence_gap: u64,
    /// Joint-limit tolerance of the revolute joints beyond their limits before a fault, rad;
    /// references are kept this far inside the limits.
    pub limit_margin_rad: f64,
    /// The same for the prismatic joints q1 and q5, mm.
    pub limit_margin_mm: f64,
    /// Stand-off of the preshape along each contact normal, mm.
    pub standoff_mm: f64,
    /// Approach speed along the normal, mm/s.
    pub approach_speed_mm_s: f64,
    /// Normal force that means "in contact" during Approach, N.
    pub contact_force_n: f64,
    /// How far past the planned contact a finger may go without feeling it, mm.
    pub max_overtravel_mm: f64,
    /// Joint speed of the preshape and release moves, rad/s (mm/s for q5 ×100).
    pub move_speed_rad_s: f64,
    /// Time to ramp the force references up (Squeeze) or down (Release), s.
    pub force_ramp_s: f64,
    /// Squeeze converges when the internal part of every finger's force error (what squeezing
    /// changes, `internal_part`) is within this fraction of its reference.
    pub converged_fraction: f64,
    /// Timeouts of Preshape, Approach, Squeeze and Release.
    pub phase_timeouts: PhaseTimeouts,
    /// Saturation lasting longer than this is a fault, s.
    pub saturation_timeout_s: f64,
    /// An estimated force this far outside its polyhedron (N) for longer than
    /// `margin_timeout_s` in Hold is a fault.
    pub margin_fault_n: f64,
    /// See `margin_fault_n`, s.
    pub margin_timeout_s: f64,
    /// Effort bound of the safe state, fraction of each joint's limit.
    pub safe_effort_fraction: f64,
    /// What the safe state does.
    pub safe_state: SafeState,
    /// Contact-orientation tolerance θ̄ for the preshape IK, rad.
    pub theta_bar: f64,
    /// Tracking tolerance of the revolute joints in a joint move, rad: see
    /// `tracking_timeout_s`.
    pub tracking_tolerance_rad: f64,
    /// The same for the prismatic joints q1 and q5, mm.
    pub tracking_tolerance_mm: f64,
    /// In a joint move (Preshape, Approach before contact, the opening of Release), a joint
    /// further than its tracking tolerance from its reference for longer than this is a
    /// fault (a frozen encoder, a blocked joint, a drive that does not act), s.
    pub tracking_timeout_s: f64,
    /// Normal stiffness of a urethane pad over its whole face, N/mm. A pad in contact is
    /// read as bearing at the centre of pressure that this stiffness, its planned normal
    /// force and its tilt against the planned contact normal give ([`ffkin::bearing_point`]),
    /// and eq. (47) uses the Jacobian of that point. 0: at the pad frame's origin, as the
    /// paper does.
    pub pad_stiffness_n_per_mm: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            gains: Gains::default(),
            // Placeholders until the real drives are identified (the paper prints none).
            friction_pos: Vec4::new(5.0, 10.0, 5.0, 0.2),
            friction_neg: Vec4::new(5.0, 10.0, 5.0, 0.2),
            nominal_period_s: 1e-3,
            stale_timeout_s: 0.02,
            max_sequence_gap: 10,
            limit_margin_rad: 0.02,
            limit_margin_mm: 1.0,
            standoff_mm: 15.0,
            approach_speed_mm_s: 10.0,
            contact_force_n: 2.0,
            max_overtravel_mm: 10.0,
            move_speed_rad_s: 1.0,
            force_ramp_s: 0.5,
            converged_fraction: 0.05,
            phase_timeouts: PhaseTimeouts::default(),
            saturation_timeout_s: 0.25,
            margin_fault_n: 2.0,
            margin_timeout_s: 0.25,
            safe_effort_fraction: 0.3,
            safe_state: SafeState::HoldPosition,
            theta_bar: ffkin::DEFAULT_THETA_BAR_RAD,
            tracking_tolerance_rad: 0.15,
            tracking_tolerance_mm: 3.0,
            tracking_timeout_s: 0.2,
            pad_stiffness_n_per_mm: 20.0,
        }
    }
}

impl ControllerConfig {
    /// The revision of how the force estimate reads the pads: 1, at the pad frame's origin
    /// (eq. 47 as printed, up to this change); 2, where a tilted pad bears
    /// (`pad_stiffness_n_per_mm`). A recording names the revision it ran under, so that
    /// `ffd replay` runs an older binary's recording as that binary did, bit for bit.
    pub const ESTIMATOR_REVISION: u32 = 2;

    /// This configuration as the estimator of revision `revision` ran it (1: the pads read
    /// at their origin, whatever their stiffness; 2: as configured); `None` for a revision
    /// this binary does not know.
    pub fn with_estimator_revision(self, revision: u32) -> Option<Self> {
        match revision {
            1 => Some(Self {
                pad_stiffness_n_per_mm: 0.0,
                ..self
            }),
            Self::ESTIMATOR_REVISION => Some(self),
            _ => None,
        }
    }
}

/// A configuration value out of range, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConfigError(pub &'static str);

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "controller configuration: {} is out of range", self.0)
    }
}

impl std::error::Error for ConfigError {}

impl ControllerConfig {
    /// The limit margin of one joint, in its unit.
    pub fn limit_margin(&self, joint: ffkin::Joint) -> f64 {
        if joint.is_prismatic() {
            self.limit_margin_mm
        } else {
            self.limit_margin_rad
        }
    }

    /// Checks every value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        let g = &self.gains;
        let checks: [(bool, &'static str); 24] = [
            (g.kp.iter().all(|v| nonneg(*v)), "gains.kp"),
            (g.kv.iter().all(|v| nonneg(*v)), "gains.kv"),
            (g.ki.iter().all(|v| nonneg(*v)), "gains.ki"),
            (
                (0.0..=1.0).contains(&g.integral_limit_fraction),
                "gains.integral_limit_fraction",
            ),
            (nonneg(g.kfp), "gains.kfp"),
            (nonneg(g.kfi), "gains.kfi"),
            (
                pos(g.max_offset_mm)
                    && pos(g.max_offset_rate_mm_s)
                    && nonneg(g.force_filter_s)
                    && nonneg(g.force_deadband_n)
                    && (0.0..=1.0).contains(&g.tangential_integral_fraction),
                "gains.max_offset_mm, max_offset_rate_mm_s, force_filter_s, force_deadband_n or tangential_integral_fraction",
            ),
            (self.friction_pos.iter().all(|v| nonneg(*v)), "friction_pos"),
            (self.friction_neg.iter().all(|v| nonneg(*v)), "friction_neg"),
            (pos(self.nominal_period_s), "nominal_period_s"),
            (pos(self.stale_timeout_s), "stale_timeout_s"),
            (self.max_sequence_gap > 0, "max_sequence_gap"),
            (
                nonneg(self.limit_margin_rad) && nonneg(self.limit_margin_mm),
                "limit_margin_rad or limit_margin_mm",
            ),
            (pos(self.standoff_mm), "standoff_mm"),
            (pos(self.approach_speed_mm_s), "approach_speed_mm_s"),
            (pos(self.contact_force_n), "contact_force_n"),
            (pos(self.max_overtravel_mm), "max_overtravel_mm"),
            (pos(self.move_speed_rad_s), "move_speed_rad_s"),
            (pos(self.force_ramp_s), "force_ramp_s"),
            (
                self.phase_timeouts.to_array().iter().all(|t| pos(*t)),
                "phase_timeouts",
            ),
            (
                (0.0..=1.0).contains(&self.safe_effort_fraction),
                "safe_effort_fraction",
            ),
            (
                pos(self.converged_fraction)
                    && pos(self.saturation_timeout_s)
                    && pos(self.margin_timeout_s)
                    && nonneg(self.margin_fault_n)
                    && (0.0..1.5).contains(&self.theta_bar),
                "converged_fraction, saturation_timeout_s, margin_timeout_s, margin_fault_n or theta_bar",
            ),
            (
                pos(self.tracking_tolerance_rad)
                    && pos(self.tracking_tolerance_mm)
                    && pos(self.tracking_timeout_s),
                "tracking_tolerance_rad, tracking_tolerance_mm or tracking_timeout_s",
            ),
            (
                nonneg(self.pad_stiffness_n_per_mm),
                "pad_stiffness_n_per_mm",
            ),
        ];
        for (ok, name) in checks {
            if !ok {
                return Err(ConfigError(name));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_pid_revisions_change_only_the_joint_pid_gains() {
        let mine = Gains {
            kfp: 0.05,
            ..Gains::default()
        };
        let today = mine
            .with_joint_pid_revision(Gains::JOINT_PID_REVISION)
            .unwrap();
        assert_eq!(today, mine);
        let first = mine.with_joint_pid_revision(1).unwrap();
        assert_eq!(first.kp, Vec4::new(50000.0, 50000.0, 50000.0, 20.0));
        assert_eq!(first.kv, Vec4::new(220.0, 1000.0, 450.0, 0.45));
        assert_eq!(first.ki, Vec4::new(250000.0, 250000.0, 250000.0, 100.0));
        assert_eq!(
            Gains {
                kp: mine.kp,
                kv: mine.kv,
                ki: mine.ki,
                ..first
            },
            mine,
            "the force loop's gains stay the configured ones"
        );
        assert_eq!(mine.with_joint_pid_revision(0), None);
        assert_eq!(
            mine.with_joint_pid_revision(Gains::JOINT_PID_REVISION + 1),
            None
        );
    }

    #[test]
    fn estimator_revision_1_reads_the_pads_at_their_origin() {
        let shipped = ControllerConfig::default();
        assert!(shipped.pad_stiffness_n_per_mm > 0.0);
        let today = shipped
            .with_estimator_revision(ControllerConfig::ESTIMATOR_REVISION)
            .unwrap();
        assert_eq!(today, shipped);
        let first = shipped.with_estimator_revision(1).unwrap();
        assert_eq!(first.pad_stiffness_n_per_mm, 0.0);
        assert_eq!(
            ControllerConfig {
                pad_stiffness_n_per_mm: shipped.pad_stiffness_n_per_mm,
                ..first
            },
            shipped
        );
        assert_eq!(shipped.with_estimator_revision(0), None);
        assert_eq!(
            shipped.with_estimator_revision(ControllerConfig::ESTIMATOR_REVISION + 1),
            None
        );
    }
}
