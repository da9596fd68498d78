//! The simulator's edge: the one place that maps its per-finger drives to the bus frames'
//! 18 axes and back (the layout is ffipc's `axis_index` / `axis_joint`). Inside, the
//! simulator is per finger and joint; a cycle crosses this edge twice, once per frame.

use ffipc::{AXES, AxisFeedback, BusCommand, axis_index, axis_joint};

use crate::world::DriveInput;

/// Per finger (0..4) and joint q1..q5 (index joint − 1); fingers 2 and 3 have no q1, whose
/// entry is unused.
pub type PerJoint<T> = [[T; 5]; 4];

/// Every drive of the hand as (finger, joint 1..=5), in bus axis order.
pub fn drives() -> impl Iterator<Item = (usize, usize)> {
    (0..AXES).filter_map(axis_joint)
}

/// The bus axis of a drive (faults are configured by axis, as an operator names them).
pub fn axis(finger: usize, joint: usize) -> usize {
    axis_index(finger, joint).unwrap_or(AXES)
}

/// A command's set-points into the drives' inputs (whether a motor is dead is the
/// simulator's own).
pub fn take_set_points(command: &BusCommand, inputs: &mut PerJoint<DriveInput>) {
    for (a, c) in command.axes.iter().enumerate() {
        if let Some((i, joint)) = axis_joint(a) {
            let d = &mut inputs[i][joint - 1];
            d.mode = c.mode;
            d.position = c.position;
            d.effort = c.effort;
        }
    }
}

/// A feedback frame's axes from the drives' readings.
pub fn frame_axes(readings: &PerJoint<AxisFeedback>) -> [AxisFeedback; AXES] {
    let mut axes = [AxisFeedback::default(); AXES];
    for (a, axis) in axes.iter_mut().enumerate() {
        if let Some((i, joint)) = axis_joint(a) {
            *axis = readings[i][joint - 1];
        }
    }
    axes
}

/// One value per bus axis from per-finger values.
pub fn per_axis(values: &PerJoint<f64>) -> [f64; AXES] {
    let mut out = [0.0; AXES];
    for (a, v) in out.iter_mut().enumerate() {
        if let Some((i, joint)) = axis_joint(a) {
            *v = values[i][joint - 1];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_axis_is_one_drive_and_back() {
        let all: Vec<_> = drives().collect();
        assert_eq!(all.len(), AXES);
        for (a, (i, joint)) in all.iter().enumerate() {
            assert_eq!(axis(*i, *joint), a);
        }
        // Fingers 2 and 3 have no q1.
        assert!(!all.contains(&(2, 1)) && !all.contains(&(3, 1)));
        let mut values = [[0.0; 5]; 4];
        for (i, joint) in drives() {
            values[i][joint - 1] = (10 * i + joint) as f64;
        }
        let flat = per_axis(&values);
        for (a, (i, joint)) in all.iter().enumerate() {
            assert_eq!(flat[a], (10 * i + joint) as f64);
        }
    }
}
