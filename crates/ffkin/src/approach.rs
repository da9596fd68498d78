//! The approach: from a stand-off behind the contact to the contact, on a straight line in
//! joint space. The controller drives it (`ffctl`), the planner checks it (`ffgrasp::approach`):
//! one definition of the stand-off for both.

use crate::jacobian::{force_lever_mm, joints_2_to_5};
use crate::joints::FingerJoints;
use crate::math::Vec3;
use crate::model::Finger;

/// Points checked on the approach's joint-space line from the stand-off to the contact.
pub const APPROACH_LEVER_SAMPLES: usize = 16;

/// The least force lever the approach keeps ([`Finger::keeps_force_lever`]), mm: a torque
/// error of 10 N·mm reads as at most 5 N.
pub const APPROACH_MIN_LEVER_MM: f64 = 2.0;

/// The point a fraction `s` (0..=1) of the way from `a` to `b` on the straight line in joint
/// space: the joint moves and the approach follow it.
pub fn joint_line(a: &FingerJoints, b: &FingerJoints, s: f64) -> FingerJoints {
    let (a, b) = (a.to_array(), b.to_array());
    FingerJoints::from_array(core::array::from_fn(|k| a[k] + (b[k] - a[k]) * s))
}

impl Finger {
    /// True when the approach from `standoff` to `contact` (a straight line in joint space)
    /// keeps the finger's force lever ([`force_lever_mm`]) at [`APPROACH_MIN_LEVER_MM`], or at
    /// half the contact's own where that is less. Where another IK branch puts the stand-off
    /// across the straight finger, the lever on the way falls to zero and eq. (47) turns the
    /// joints' tracking torques into tens of newtons: the contact test then fires in the air,
    /// and force control starts from a wrong p_0 on a wrong branch (BENCHMARKS.md, "The
    /// approach's straight finger").
    pub fn keeps_force_lever(&self, standoff: &FingerJoints, contact: &FingerJoints) -> bool {
        let lever = |q: &FingerJoints| force_lever_mm(&joints_2_to_5(&self.jacobian(q)));
        let least = APPROACH_MIN_LEVER_MM.min(0.5 * lever(contact));
        (0..=APPROACH_LEVER_SAMPLES).all(|k| {
            let s = k as f64 / APPROACH_LEVER_SAMPLES as f64;
            lever(&joint_line(standoff, contact, s)) >= least
        })
    }

    /// The approach's start for the contact posture `q_c` at the contact `p_c_hand` with the
    /// inward normal `n_hand` (hand frame, unit): `standoff_mm` behind the contact along the
    /// normal with q3 + q4 held (the pad keeps its orientation); shorter, halved down to 1 mm,
    /// where the finger cannot back off that far or the way from there would pass a straight
    /// finger ([`Finger::keeps_force_lever`]); the contact itself (0 mm) where no stand-off
    /// does. Returns the joints and the stand-off used, mm. Allocates nothing.
    pub fn approach_start(
        &self,
        q1: f64,
        p_c_hand: &Vec3,
        n_hand: &Vec3,
        q_c: &FingerJoints,
        standoff_mm: f64,
    ) -> (FingerJoints, f64) {
        let mut s = standoff_mm;
        loop {
            let p_pre = p_c_hand - n_hand * s;
            match self.ik_fixed_q34(q1, &self.point_to_base(&p_pre), q_c.q34(), q_c) {
                Ok(q) if self.keeps_force_lever(&q, q_c) => return (q, s),
                _ if s > 1.0 => s *= 0.5,
                _ => return (*q_c, 0.0),
            }
        }
    }
}
