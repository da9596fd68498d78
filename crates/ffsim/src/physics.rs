//! The physics under the bus: ffsim's own [`World`] or MuJoCo's ([`MujocoWorld`]). The bus,
//! the sensors, the faults and the scenario ([`crate::sim`]) are the same over both.

use ffkin::Vec3;
use nalgebra::UnitQuaternion;

use crate::mujoco::{MujocoError, MujocoWorld};
use crate::world::{DriveInput, FingerBody, PadContact, World};

/// The physics a simulator runs on.
#[derive(Debug)]
pub enum Physics {
    /// ffsim's world, in process.
    Ffsim(Box<World>),
    /// MuJoCo, in a child process.
    Mujoco(Box<MujocoWorld>),
}

impl Physics {
    /// The fingers' joints and applied efforts.
    pub fn fingers(&self) -> &[FingerBody; 4] {
        match self {
            Self::Ffsim(w) => &w.fingers,
            Self::Mujoco(w) => &w.fingers,
        }
    }

    /// The pads' contacts.
    pub fn pads(&self) -> &[PadContact; 4] {
        match self {
            Self::Ffsim(w) => &w.pads,
            Self::Mujoco(w) => &w.pads,
        }
    }

    /// The part's frame origin in Σh (mm) and Σh ← part.
    pub fn part_pose(&self) -> (Vec3, UnitQuaternion<f64>) {
        match self {
            Self::Ffsim(w) => w.part_pose(),
            Self::Mujoco(w) => w.part,
        }
    }

    /// The seat's force on the part, N (0: lifted off).
    pub fn seat_force_n(&self) -> f64 {
        match self {
            Self::Ffsim(w) => w.seat_force_n,
            Self::Mujoco(w) => w.seat_force_n,
        }
    }

    /// True once the part is in the hand.
    pub fn seated(&self) -> bool {
        match self {
            Self::Ffsim(w) => w.seated,
            Self::Mujoco(w) => w.seated,
        }
    }

    /// Seats the part at rest at `pose` (origin in Σh, Σh ← part).
    pub fn seat_part(&mut self, pose: (Vec3, UnitQuaternion<f64>)) -> Result<(), MujocoError> {
        match self {
            Self::Ffsim(w) => {
                w.seat_part(pose);
                Ok(())
            }
            Self::Mujoco(w) => w.seat(pose, true),
        }
    }

    /// One bus cycle of `period_s` (ffsim: in `substeps` equal steps; MuJoCo: in its own
    /// time steps) under gravity `gravity_hand_mps2`, the seat `seat_offset_mm` below its rest.
    pub fn cycle(
        &mut self,
        inputs: &[[DriveInput; 5]; 4],
        gravity_hand_mps2: Vec3,
        seat_offset_mm: f64,
        period_s: f64,
        substeps: usize,
    ) -> Result<(), MujocoError> {
        match self {
            Self::Ffsim(w) => {
                w.gravity_hand_mps2 = gravity_hand_mps2;
                w.seat.offset_mm = seat_offset_mm;
                let dt = period_s / substeps as f64;
                for _ in 0..substeps {
                    w.step(inputs, dt);
                }
                Ok(())
            }
            Self::Mujoco(w) => w.cycle(inputs, gravity_hand_mps2, seat_offset_mm, period_s),
        }
    }
}
