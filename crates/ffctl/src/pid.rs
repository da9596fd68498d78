//! The joint PID of eq. (49), with its terms visible.

/// One joint's PID state: the integral of the position error.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointPid {
    /// ∫(q_d − q) dt, rad·s or mm·s.
    pub integral: f64,
}

/// The parts of one PID output, N·mm or N.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PidTerms {
    /// K_p·(q_d − q).
    pub p: f64,
    /// K_i·∫(q_d − q) dt.
    pub i: f64,
    /// −K_v·q̇: derivative on the measurement, so a step of q_d gives no kick.
    pub d: f64,
    /// The clamped total (with the feedforward).
    pub output: f64,
    /// True when the total hit the effort limit.
    pub saturated: bool,
}

/// One joint's gains and bounds for a tick: N·mm/rad (q2..q4) or N/mm (q5) and their
/// derivative and integral counterparts, efforts in N·mm or N.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidGains {
    /// K_p.
    pub kp: f64,
    /// K_v, on the measured velocity.
    pub kv: f64,
    /// K_i.
    pub ki: f64,
    /// The output is clamped to ±this.
    pub effort_limit: f64,
    /// The integral term is bounded to ±this (anti-windup).
    pub integral_limit: f64,
}

/// What one joint's PID acts on in a tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidInput {
    /// The reference q_d: rad or mm.
    pub q_d: f64,
    /// The measured position q.
    pub q: f64,
    /// The measured velocity q̇: rad/s or mm/s.
    pub q_dot: f64,
    /// Added to the output before the clamp (gravity and Jᵀf of eq. 49), N·mm or N.
    pub feedforward: f64,
}

impl JointPid {
    /// τ = K_p·(q_d − q) − K_v·q̇ + K_i·∫(q_d − q) + feedforward (eq. 49 with q̇_d = 0),
    /// clamped to ±`effort_limit`. Anti-windup: the integral term is bounded to
    /// ±`integral_limit`, and does not grow while the output is saturated in its direction.
    pub fn step(&mut self, gains: &PidGains, input: PidInput, dt_s: f64) -> PidTerms {
        let PidGains {
            kp,
            kv,
            ki,
            effort_limit: limit,
            integral_limit,
        } = *gains;
        let PidInput {
            q_d,
            q,
            q_dot,
            feedforward,
        } = input;
        let e = q_d - q;
        let p = kp * e;
        let d = -kv * q_dot;
        let i_now = ki * self.integral;
        let unclamped = p + d + i_now + feedforward;
        let saturated = unclamped.abs() > limit;
        // Integrate only while that does not push further into saturation.
        if !(saturated && e.signum() == unclamped.signum()) && ki > 0.0 {
            self.integral += e * dt_s;
            let bound = integral_limit / ki;
            self.integral = self.integral.clamp(-bound, bound);
        }
        let i = ki * self.integral;
        let output = (p + d + i + feedforward).clamp(-limit, limit);
        PidTerms {
            p,
            i,
            d,
            output,
            saturated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GAINS: PidGains = PidGains {
        kp: 10.0,
        kv: 1.0,
        ki: 100.0,
        effort_limit: 5.0,
        integral_limit: 2.0,
    };

    #[test]
    fn the_terms_add_up_and_the_output_is_clamped() {
        let mut pid = JointPid::default();
        let t = pid.step(
            &GAINS,
            PidInput {
                q_d: 0.1,
                q: 0.0,
                q_dot: 0.5,
                feedforward: 0.25,
            },
            1e-3,
        );
        assert_eq!(t.p, 1.0);
        assert_eq!(t.d, -0.5);
        assert!((t.i - 100.0 * 0.1 * 1e-3).abs() < 1e-12);
        assert!((t.output - (t.p + t.d + t.i + 0.25)).abs() < 1e-12);
        assert!(!t.saturated);
        let big = PidInput {
            q_d: 10.0,
            q: 0.0,
            q_dot: 0.0,
            feedforward: 0.0,
        };
        let t = pid.step(&GAINS, big, 1e-3);
        assert!(t.saturated);
        assert_eq!(t.output, 5.0);
    }

    #[test]
    fn the_integral_neither_winds_into_saturation_nor_past_its_bound() {
        let mut pid = JointPid::default();
        let saturating = PidInput {
            q_d: 10.0,
            q: 0.0,
            q_dot: 0.0,
            feedforward: 0.0,
        };
        for _ in 0..1000 {
            pid.step(&GAINS, saturating, 1e-3);
        }
        assert_eq!(pid.integral, 0.0, "saturated in the error's direction");
        let small = PidInput {
            q_d: 0.1,
            ..saturating
        };
        // p = 1 N·mm, so the output stays below the limit; the integral term stops at 2.
        for _ in 0..10_000 {
            pid.step(&GAINS, small, 1e-3);
        }
        assert!((GAINS.ki * pid.integral - GAINS.integral_limit).abs() < 1e-12);
    }
}
