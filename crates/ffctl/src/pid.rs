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

impl JointPid {
    /// τ = K_p·(q_d − q) − K_v·q̇ + K_i·∫(q_d − q) + feedforward (eq. 49 with q̇_d = 0),
    /// clamped to ±`limit`. Anti-windup: the integral is bounded to ±`integral_limit` in
    /// effort units, and does not grow while the output is saturated in its direction.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        q_d: f64,
        q: f64,
        q_dot: f64,
        feedforward: f64,
        (kp, kv, ki): (f64, f64, f64),
        limit: f64,
        integral_limit: f64,
        dt_s: f64,
    ) -> PidTerms {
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
