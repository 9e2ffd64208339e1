//! What an episode takes in and gives back per frame, in domain terms: a frame whose
//! every detection has passed its checks, and the decision a decision frame yields.

use t2reward_affordance::{LabelTable, Rect, Slot};

/// How a checked detection names its object: by label, borrowed from the request, or by
/// its index in the episode's objects, already checked to be within them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectRef<'a> {
    Label(&'a str),
    Index(u32),
}

impl<'a> ObjectRef<'a> {
    /// The object's slot in `table`; `None` for a label that is not one of its objects.
    pub fn slot(self, table: &LabelTable) -> Option<Slot> {
        match self {
            Self::Label(label) => table.slot(label),
            Self::Index(index) => table.slot_at(index as usize),
        }
    }

    /// The object's label, looking an index up in `objects`.
    pub fn label<'o>(self, objects: &'o [String]) -> Option<&'o str>
    where
        'a: 'o,
    {
        match self {
            Self::Label(label) => Some(label),
            Self::Index(index) => objects.get(index as usize).map(String::as_str),
        }
    }
}

/// A detection that passed its checks: its object named by a non-empty label of
/// bounded length or by an index within the episode's objects, a score in `(0, 1]`
/// and a finite, ordered box not far outside the image. It borrows its label from the
/// request, so checking a frame copies no text.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckedDetection<'a> {
    pub object: ObjectRef<'a>,
    pub rect: Rect,
    pub score: f32,
}

impl CheckedDetection<'_> {
    /// The owned form the setup pipeline takes, labels looked up in `objects` (`None`
    /// for an index beyond them, which checking rules out).
    pub fn to_owned_detection(&self, objects: &[String]) -> Option<t2reward_affordance::Detection> {
        let label = self.object.label(objects)?;
        Some(t2reward_affordance::Detection::new(
            label.to_owned(),
            self.rect,
            self.score,
        ))
    }
}

impl<'a> From<&'a t2reward_affordance::Detection> for CheckedDetection<'a> {
    /// The view of a detection checked earlier and kept in owned form.
    fn from(d: &'a t2reward_affordance::Detection) -> Self {
        Self {
            object: ObjectRef::Label(&d.label),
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
