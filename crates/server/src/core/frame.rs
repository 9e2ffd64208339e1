//! What an episode takes in and gives back per frame, in domain terms: a frame whose
//! every detection has passed its checks, and the decision a decision frame yields.

use t2reward_affordance::Rect;

/// A detection that passed its checks: a non-empty label of bounded length, a score in
/// `(0, 1]` and a finite, ordered box not far outside the image. It borrows its label
/// from the request, so checking a frame copies no text.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckedDetection<'a> {
    pub label: &'a str,
    pub rect: Rect,
    pub score: f32,
}

impl CheckedDetection<'_> {
    /// The owned form the setup pipeline takes.
    pub fn to_owned_detection(&self) -> t2reward_affordance::Detection {
        t2reward_affordance::Detection::new(self.label.to_owned(), self.rect, self.score)
    }
}

impl<'a> From<&'a t2reward_affordance::Detection> for CheckedDetection<'a> {
    /// The view of a detection checked earlier and kept in owned form.
    fn from(d: &'a t2reward_affordance::Detection) -> Self {
        Self {
            label: &d.label,
            rect: d.rect,
            score: d.score,
        }
    }
}

/// A frame whose detections passed their checks (count included). Whether its index
/// follows the previous frame's is the episode's to decide.
#[derive(Debug, Clone, Copy)]
pub struct CheckedFrame<'a> {
    pub index: u64,
    pub decision: bool,
    pub detections: &'a [CheckedDetection<'a>],
}

/// What a decision frame yields: the reward and the state it was computed from. It
/// borrows the episode's buffers, so producing it allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision<'a> {
    pub frame_index: u64,
    /// Decisions so far in the episode, this one included.
    pub number: u64,
    pub reward: f64,
    pub h_hat: &'a [f64],
    pub delta: &'a [f64],
    /// Every subgoal above the completion threshold.
    pub done: bool,
}
