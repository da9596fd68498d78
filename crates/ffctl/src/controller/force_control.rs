//! The force controller of eq. (50): a PI on the force error moves the fingertip reference,
//! IK with q3 + q4 held gives the joint reference (damped least squares near the IK's
//! singularity). In Hold the integral takes only the errors' internal part (the null space
//! of the grasp matrix, beyond the paper): see [`internal_part`].

use ffkin::{FingerJoints, Vec3, joints_2_to_5};
use nalgebra::{SMatrix, SVector};

use super::{Controller, clamp_inside};

/// An IK answer that moves a joint reference further than this in one tick is another
/// branch, not the continuation: the reference stays (rad for q2..q4, mm for q1 and q5).
const MAX_REF_STEP: [f64; 5] = [1.0, 0.3, 0.3, 0.3, 10.0];

/// Damping of the least-squares fallback of the force controller's IK, mm² (a step of the
/// singular direction costs as much as moving 1 mm).
const DLS_DAMPING_MM2: f64 = 1.0;

/// True when `b` continues `a` (no joint jumps by more than [`MAX_REF_STEP`]).
pub(super) fn continues(a: &FingerJoints, b: &FingerJoints) -> bool {
    let (a, b) = (a.to_array(), b.to_array());
    (0..5).all(|k| (a[k] - b[k]).abs() <= MAX_REF_STEP[k])
}

/// The internal part of the four fingers' force errors `errors` (hand frame, N), the
/// contacts at `points_mm` (hand frame, mm): the errors less their projection on the row
/// space of the grasp matrix G = [I … I; [r_0]× … [r_3]×] (6×12, the equilibrium map of
/// eq. 25–26 with r_i the contacts less their centroid), e − Gᵀ(G·Gᵀ)⁻¹·G·e.
///
/// The net force and moment of the errors (G·e) is no force the fingers can change: with the
/// part held, physics keeps the true net wrench at what gravity and the arm's motion need,
/// so a net error is the estimate's bias (the joint friction of eq. 48). Integrated, it moves
/// every finger the same way, and the held part walks across the hand (the simulated door
/// mirror 9.9 mm over the demo; a minute's Hold collapsed after 50 s). The internal part is
/// what squeezing changes. Contacts whose G·Gᵀ is singular (collinear) fall back to
/// removing the mean force only.
pub fn internal_part(errors: &[Vec3; 4], points_mm: &[Vec3; 4]) -> [Vec3; 4] {
    let centroid = points_mm.iter().sum::<Vec3>() / 4.0;
    let mut g = SMatrix::<f64, 6, 12>::zeros();
    let mut e = SVector::<f64, 12>::zeros();
    for i in 0..4 {
        let r = points_mm[i] - centroid;
        g.fixed_view_mut::<3, 3>(0, 3 * i)
            .copy_from(&nalgebra::Matrix3::identity());
        g.fixed_view_mut::<3, 3>(3, 3 * i)
            .copy_from(&r.cross_matrix());
        e.fixed_rows_mut::<3>(3 * i).copy_from(&errors[i]);
    }
    let projected = match (g * g.transpose()).try_inverse() {
        Some(inv) => e - g.transpose() * (inv * (g * e)),
        None => {
            let mean = errors.iter().sum::<Vec3>() / 4.0;
            let mut out = e;
            for i in 0..4 {
                let mut rows = out.fixed_rows_mut::<3>(3 * i);
                rows -= mean;
            }
            out
        }
    };
    core::array::from_fn(|i| projected.fixed_rows::<3>(3 * i).into_owned())
}

impl Controller {
    /// The force errors f̂ − f_ref of all four fingers, reduced to their internal part
    /// ([`internal_part`]) at the contacts' first-touch points p_0.
    pub(super) fn internal_errors(&self, f_ref: &[Vec3; 4]) -> [Vec3; 4] {
        let fingers = &self.state.fingers;
        let errors = core::array::from_fn(|i| fingers[i].force_filtered - f_ref[i]);
        internal_part(&errors, &core::array::from_fn(|i| fingers[i].p0_hand))
    }

    /// Force control of one finger in contact (eq. 50): Δp_d from a PI on the force error
    /// f̂ − f_ref whose integral accumulates `integrated` (the error itself, or its internal
    /// part), then q_d = g(p_0 + Δp_d) with q3 + q4 held at Q34(q2⁰).
    pub(super) fn force_control(
        &mut self,
        i: usize,
        f_ref: Vec3,
        integrated: Vec3,
        normal: Vec3,
        dt: f64,
    ) {
        let g = self.config.gains;
        let f = &self.fingers[i];
        let fs = &mut self.state.fingers[i];
        // The proportional term acts on the finger's own error in every phase, so that
        // switching the integral to the internal part (Hold) moves no reference.
        let error = fs.force_filtered - f_ref;
        let previous = fs.force_integral;
        // No integration inside the estimate's own uncertainty: chasing it only makes the
        // joints stick and slip. Along the surface only a fraction integrates (see
        // Gains::tangential_integral_fraction).
        if integrated.norm() > g.force_deadband_n {
            fs.force_integral += match normal.try_normalize(1e-12) {
                Some(n) => {
                    let normal_part = n * integrated.dot(&n);
                    normal_part + (integrated - normal_part) * g.tangential_integral_fraction
                }
                None => integrated,
            } * dt;
        }
        let mut target = -(error * g.kfp + fs.force_integral * g.kfi);
        if target.norm() > g.max_offset_mm {
            // Anti-windup: keep the integral where it was and bound the offset.
            fs.force_integral = previous;
            target = -(error * g.kfp + fs.force_integral * g.kfi);
            target *= g.max_offset_mm / target.norm().max(g.max_offset_mm);
        }
        // The fingertip reference moves at a bounded speed.
        let step = target - fs.offset;
        let max_step = g.max_offset_rate_mm_s * dt;
        fs.offset += if step.norm() > max_step {
            step * (max_step / step.norm())
        } else {
            step
        };
        let p_d = fs.p0_hand + fs.offset;
        // q1 as the reference holds it: q_s moved inside the joint-limit margins (a planned
        // q_s on its limit, as the door mirror's (0, 0), would otherwise make every IK
        // solution "jump" by the margin and be refused).
        let q1 = if i < 2 { fs.q_ref.q1 } else { 0.0 };
        let p_d_base = f.point_to_base(&p_d);
        match f.ik_fixed_q34(q1, &p_d_base, fs.q34_hold, &fs.q_ref) {
            Ok(q) if continues(&fs.q_ref, &q) => fs.q_ref = q,
            _ => {
                // No continuous solution with q3 + q4 held: the fingertip is near a
                // singularity of that IK (its distance from the q2 axis at the minimum |Z45|,
                // as the door mirror's finger 0). Step toward p_d by damped least squares on
                // q2..q5 instead, so the reference keeps following the force loop.
                let (pose, j) = f.fk_and_jacobian(&fs.q_ref);
                let j = joints_2_to_5(&j);
                let dp = p_d_base - pose.p;
                let jjt = j * j.transpose() + nalgebra::Matrix3::identity() * DLS_DAMPING_MM2;
                if let Some(inv) = jjt.try_inverse() {
                    let dq = j.transpose() * (inv * dp);
                    let mut q = fs.q_ref.to_array();
                    for k in 0..4 {
                        q[k + 1] += dq[k].clamp(-MAX_REF_STEP[k + 1], MAX_REF_STEP[k + 1]);
                    }
                    fs.q_ref = clamp_inside(f, &FingerJoints::from_array(q), &self.config);
                    fs.q34_hold = fs.q_ref.q34();
                }
            }
        }
        self.state.status.force_ref[i] = f_ref;
        self.state.fingers[i].force_ff = f_ref;
    }
}
