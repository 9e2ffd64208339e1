//! Whether each subgoal's evidence has just been moving: what the regime switch of
//! [`crate::MotionModel::Switching`] conditions on.
//!
//! A subgoal's status changes when the objects it relates move: a cube is carried into
//! a bowl, a drawer slides open. So a change is likely right after frames in which the
//! subgoal's margin `d0 - d1` moved, or in which its target was out of sight (carried
//! in the gripper, occluded), and on the first frame of an action (the frame after a
//! decision, or after the episode opened); it is unlikely while everything stood still.
//! A tracker's lone wrong box in a still scene then meets low prior odds and is not
//! believed, while the frame that ends a motion, where the status really changes,
//! meets high ones and is followed at once. The test looks back, never at the frame
//! being weighed (the margin's changes between the frames before it), so a wrong box
//! cannot open the gate for itself; and it remembers a motion for two frames, because
//! a carried object often pauses for a frame (or jitters by less than the threshold)
//! just before the frame where it lands.

use crate::observation::Observation;
use crate::subgoal_origin::SubgoalOrigin;

/// Per subgoal: the last observed margin, and for how many more frames the evidence
/// counts as moving.
#[derive(Debug, Clone, PartialEq)]
pub struct EvidenceActivity {
    threshold: f64,
    last_margin: Vec<Option<f64>>,
    moving: Vec<u8>,
}

/// How many frames a subgoal counts as moving after its evidence last moved (chosen on
/// the tuning split with the other defaults, docs/benchmarks.md).
const MEMORY: u8 = 2;

impl EvidenceActivity {
    /// `threshold`: the change of `d0 - d1` between two frames (image diagonals) above
    /// which a subgoal counts as moving. Everything starts at rest, unobserved.
    pub fn new(threshold: f64, n_subgoals: usize) -> Self {
        Self {
            threshold,
            last_margin: vec![None; n_subgoals],
            moving: vec![0; n_subgoals],
        }
    }

    /// Whether subgoal `i`'s evidence moved in one of the last two recorded frames.
    pub fn moving(&self, i: usize) -> bool {
        self.moving.get(i).is_some_and(|&frames| frames > 0)
    }

    /// Records a frame: a subgoal is moving for the two frames after one in which its
    /// margin changed by more than the threshold, in which it was not observed, or
    /// which followed an unobserved one.
    pub fn record(&mut self, observation: &Observation) {
        let entries = observation.entries();
        for ((entry, last), moving) in entries
            .iter()
            .zip(&mut self.last_margin)
            .zip(&mut self.moving)
        {
            let margin = entry.map(|d| d.d0 - d.d1);
            let moved = match (margin, *last) {
                (Some(now), Some(before)) => (now - before).abs() > self.threshold,
                _ => true,
            };
            *moving = if moved {
                MEMORY
            } else {
                moving.saturating_sub(1)
            };
            *last = margin;
        }
    }

    /// Takes `observation` as the scene the episode opens on: the margins it shows,
    /// nothing moving yet.
    pub fn settle(&mut self, observation: &Observation) {
        for ((entry, last), moving) in observation
            .entries()
            .iter()
            .zip(&mut self.last_margin)
            .zip(&mut self.moving)
        {
            *last = entry.map(|d| d.d0 - d.d1);
            *moving = 0;
        }
    }

    /// An action starts with the next frame (a decision was just made, or the episode
    /// opened): every subgoal may change in it.
    pub fn start_action(&mut self) {
        self.moving.fill(MEMORY);
    }

    /// The activity of a revised plan: kept subgoals carry theirs, fresh ones start at
    /// rest and unobserved. Kept indices must be in range.
    pub fn remap(&self, origins: &[SubgoalOrigin]) -> Self {
        let carried = |i: usize| (self.last_margin[i], self.moving[i]);
        let (last_margin, moving) = origins
            .iter()
            .map(|o| match *o {
                SubgoalOrigin::Keep(i) if i < self.moving.len() => carried(i),
                _ => (None, 0),
            })
            .unzip();
        Self {
            threshold: self.threshold,
            last_margin,
            moving,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(entries: &[Option<(f64, f64)>]) -> Observation {
        let mut o = Observation::new(entries.len());
        for (i, e) in entries.iter().enumerate() {
            if let Some((d0, d1)) = e {
                o.set(i, *d0, *d1).unwrap();
            }
        }
        o
    }

    #[test]
    fn a_margin_that_moves_past_the_threshold_or_a_hidden_target_counts_as_moving() {
        let mut activity = EvidenceActivity::new(0.01, 3);
        activity.settle(&obs(&[Some((0.0, 0.2)), Some((0.0, 0.2)), None]));
        assert!(!activity.moving(0) && !activity.moving(1) && !activity.moving(2));
        activity.record(&obs(&[
            Some((0.0, 0.195)),
            Some((0.0, 0.1)),
            Some((0.0, 0.1)),
        ]));
        // 0.005 is jitter; 0.1 is a carry; subgoal 2 comes into view.
        assert_eq!(
            [activity.moving(0), activity.moving(1), activity.moving(2)],
            [false, true, true]
        );
        // A motion is remembered for one more frame: 1 and 2 still count as moving.
        activity.record(&obs(&[None, Some((0.0, 0.1)), Some((0.0, 0.1))]));
        assert_eq!(
            [activity.moving(0), activity.moving(1), activity.moving(2)],
            [true, true, true]
        );
        // Back in view: the frame after a hidden one counts as moving; 1 and 2 rest.
        let still = obs(&[Some((0.0, 0.195)), Some((0.0, 0.1)), Some((0.0, 0.1))]);
        activity.record(&still);
        assert_eq!(
            [activity.moving(0), activity.moving(1), activity.moving(2)],
            [true, false, false]
        );
        activity.record(&still);
        assert!(activity.moving(0));
        activity.record(&still);
        assert!(!activity.moving(0));
        assert!(!activity.moving(7), "out of range is at rest");
        activity.start_action();
        assert!(activity.moving(0) && activity.moving(1) && activity.moving(2));
    }

    #[test]
    fn remap_carries_kept_subgoals_and_starts_fresh_ones_at_rest() {
        let mut activity = EvidenceActivity::new(0.01, 2);
        activity.record(&obs(&[Some((0.0, 0.1)), None]));
        let remapped = activity.remap(&[SubgoalOrigin::Keep(1), SubgoalOrigin::Fresh(true)]);
        assert!(remapped.moving(0));
        assert!(!remapped.moving(1));
        assert_eq!(remapped.last_margin, vec![None, None]);
    }
}
