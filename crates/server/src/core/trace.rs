//! The recent h_hat rows of an episode, for GetEpisode and plots.
//!
//! A ring of fixed capacity in flat arrays: one row is the frame index, the reward
//! (NaN when the frame was no decision) and N values of h_hat stored as `f32`, which is
//! ample for plotting. It grows with the frames up to its capacity and never after, so
//! a short episode costs little and a long one stops allocating.

/// One row of the trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow<'a> {
    pub frame_index: u64,
    pub h_hat: &'a [f32],
    /// The reward, when the frame was a decision.
    pub reward: Option<f32>,
}

#[derive(Debug, Clone)]
pub struct Trace {
    subgoals: usize,
    capacity: usize,
    /// Index of the oldest row once the ring is full.
    head: usize,
    frames: Vec<u64>,
    rewards: Vec<f32>,
    h_hat: Vec<f32>,
}

impl Trace {
    /// An empty trace of at most `capacity` rows of `subgoals` values.
    pub fn new(subgoals: usize, capacity: usize) -> Self {
        Self {
            subgoals,
            capacity,
            head: 0,
            frames: Vec::new(),
            rewards: Vec::new(),
            h_hat: Vec::new(),
        }
    }

    /// Rows held.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Appends a row, dropping the oldest when full. `h_hat` must have one value per
    /// subgoal (a row of another length is ignored: the plan changed, see `reset`).
    pub fn push(&mut self, frame: u64, h_hat: &[f64], reward: Option<f64>) {
        if self.capacity == 0 || h_hat.len() != self.subgoals {
            return;
        }
        let reward = reward.map_or(f32::NAN, |r| r as f32);
        if self.frames.len() < self.capacity {
            self.frames.push(frame);
            self.rewards.push(reward);
            self.h_hat.extend(h_hat.iter().map(|&h| h as f32));
            return;
        }
        let row = self.head;
        self.frames[row] = frame;
        self.rewards[row] = reward;
        let start = row * self.subgoals;
        for (slot, &h) in self.h_hat[start..start + self.subgoals]
            .iter_mut()
            .zip(h_hat)
        {
            *slot = h as f32;
        }
        self.head = (self.head + 1) % self.capacity;
    }

    /// Starts over with rows of `subgoals` values (after the plan changed).
    pub fn reset(&mut self, subgoals: usize) {
        self.subgoals = subgoals;
        self.head = 0;
        self.frames.clear();
        self.rewards.clear();
        self.h_hat.clear();
    }

    /// The rows, oldest first.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = TraceRow<'_>> {
        let n = self.frames.len();
        (0..n)
            .map(move |i| (self.head + i) % n)
            .map(move |row| TraceRow {
                frame_index: self.frames[row],
                h_hat: &self.h_hat[row * self.subgoals..(row + 1) * self.subgoals],
                reward: Some(self.rewards[row]).filter(|r| !r.is_nan()),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_newest_rows_in_order() {
        let mut trace = Trace::new(2, 3);
        for frame in 0..5u64 {
            let h = frame as f64 / 10.0;
            trace.push(frame, &[h, 1.0 - h], (frame % 2 == 0).then_some(h));
        }
        let rows: Vec<TraceRow<'_>> = trace.rows().collect();
        assert_eq!(
            rows.iter().map(|r| r.frame_index).collect::<Vec<_>>(),
            [2, 3, 4]
        );
        assert!((rows[0].h_hat[0] - 0.2).abs() < 1e-6);
        assert!((rows[2].h_hat[1] - 0.6).abs() < 1e-6);
        assert_eq!(rows[1].reward, None);
        assert!((rows[2].reward.unwrap_or_default() - 0.4).abs() < 1e-6);
    }

    #[test]
    fn zero_capacity_keeps_nothing_and_reset_changes_width() {
        let mut none = Trace::new(1, 0);
        none.push(1, &[0.5], None);
        assert!(none.is_empty());

        let mut trace = Trace::new(1, 4);
        trace.push(1, &[0.5], None);
        trace.push(2, &[0.5, 0.5], None);
        assert_eq!(trace.len(), 1, "a row of the wrong width is ignored");
        trace.reset(2);
        trace.push(3, &[0.1, 0.2], None);
        assert_eq!(trace.rows().next().map(|r| r.h_hat.len()), Some(2));
    }
}
