//! What the fake does with the next requests: its answers, and the faults it injects.

use std::collections::{HashMap, VecDeque};
use std::time::Duration;

use crate::scene;
use crate::stage::FakeStage;

/// One misbehaviour of a model server.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// Answer this HTTP status (with `Retry-After` when [`Script::retry_after`] is set).
    Status(u16),
    /// Wait this long, then answer normally.
    Slow(Duration),
    /// Send the headers and the first half of a good answer's body, then close the
    /// connection.
    CutShort,
    /// Answer 200 with an HTML page instead of JSON (a proxy's error page).
    NotJson,
    /// Answer well-formed JSON whose text is babble.
    Garbage,
    /// Answer 200 with a body of this many bytes, streamed without a declared length
    /// (an upstream gone wrong).
    Huge(usize),
    /// Answer 400 repeating the request's credentials (Authorization or x-api-key), as
    /// a carelessly logging proxy does.
    EchoCredentials,
    /// Answer 400 as vLLM does when the prompt and `max_tokens` exceed the model's
    /// context.
    ContextOverflow,
    /// Answer normally, but marked as cut at the token limit (`finish_reason:
    /// "length"`, `stop_reason: "max_tokens"`).
    Truncated,
}

/// The fake's behaviour; change it between calls with
/// [`FakeVlm::script`](crate::FakeVlm::script).
#[derive(Debug)]
pub struct Script {
    /// Delay before answering, per stage.
    pub delay: HashMap<FakeStage, Duration>,
    /// Faults for the next requests, one each, in order, before answering normally.
    pub faults: VecDeque<Fault>,
    /// A fault for every request while set (a dead or broken server); `faults` go first.
    pub outage: Option<Fault>,
    /// `Retry-After` seconds sent with a [`Fault::Status`].
    pub retry_after: Option<u32>,
    /// Stages whose answer is garbage.
    pub garbage: Vec<FakeStage>,
    /// Answer the first `satisfied` request of each subgoal with a broken program.
    pub broken_satisfied: bool,
    /// Answer the first `satisfied` request of each subgoal with sloppy code: three
    /// Python constructs the language lacks, one per line, as chatty models write.
    pub sloppy_satisfied: bool,
    /// Extra objects the re-check finds.
    pub recheck_finds: Vec<String>,
    /// Objects the scene holds (the object-list answer).
    pub objects: Vec<String>,
    /// Subgoal sentences (the subgoal answer); any number, to test plans of the wrong
    /// size.
    pub subgoals: Vec<String>,
    /// Lines of the batched initial-status answer; `None` answers one per subgoal asked.
    pub batched_answers: Option<usize>,
}

impl Default for Script {
    /// The PlaceSameColor answers, no faults.
    fn default() -> Self {
        Self {
            delay: HashMap::new(),
            faults: VecDeque::new(),
            outage: None,
            retry_after: None,
            garbage: Vec::new(),
            broken_satisfied: false,
            sloppy_satisfied: false,
            recheck_finds: Vec::new(),
            objects: scene::OBJECTS.map(String::from).to_vec(),
            subgoals: scene::SUBGOALS.map(String::from).to_vec(),
            batched_answers: None,
        }
    }
}

impl Script {
    /// The fault for the request being answered now, if any.
    pub(crate) fn next_fault(&mut self) -> Option<Fault> {
        self.faults.pop_front().or(self.outage)
    }
}
