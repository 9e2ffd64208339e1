//! The affordance language: small, safe programs that a VLM writes per subgoal and
//! the server evaluates per frame, giving the regions where the target object can be
//! when the subgoal holds and when it does not (paper Section 3.2, f1 and f0).
//!
//! A program is a Python subset, one or two functions over the current boxes:
//!
//! ```
//! use t2reward_affordance::{
//!     compile, CompileContext, ImageSize, LabelTable, Outcome, Rect, SceneState, Scratch,
//! };
//!
//! let labels = LabelTable::new(["red cube", "red bowl"]).unwrap();
//! let source = r#"
//! def satisfied(boxes):
//!     bowl = boxes["red bowl"]
//!     return shrink(bowl, 0.25 * bowl.width, 0.25 * bowl.height)
//! "#;
//! let context = CompileContext::new(&labels, "red cube", ImageSize::new(640, 480));
//! let program = compile(source, &context).unwrap(); // once per episode
//!
//! let mut scene = SceneState::for_labels(&labels);
//! let mut scratch = Scratch::for_program(&program);
//! scene.begin_frame(); // every frame
//! scene.observe(labels.slot("red bowl").unwrap(), Rect::new(300.0, 200.0, 380.0, 260.0).unwrap()).unwrap();
//! scene.observe(labels.slot("red cube").unwrap(), Rect::new(330.0, 220.0, 350.0, 240.0).unwrap()).unwrap();
//! match program.evaluate(&scene, &mut scratch) {
//!     Outcome::Observed { d0, d1 } => assert!(d1 == 0.0 && d0 > 0.0),
//!     other => panic!("{other:?}"),
//! }
//! ```
//!
//! - [`compile`] parses, type-checks and compiles a program against the plan's
//!   [`LabelTable`], the subgoal's target and the [`ImageSize`], within [`ProgramLimits`]; a
//!   [`CompileError`] reads `line:column: message`. [`check`] does the same without a
//!   target.
//! - [`AffordanceProgram::evaluate`] reads a [`SceneState`] (per slot: the current box,
//!   whether it was seen this frame, the initial box) and writes into a [`Scratch`],
//!   returning an [`Outcome`]: `d0`/`d1` over the image diagonal, not observed, or
//!   undefined with an [`UndefinedKind`]. It allocates nothing, cannot loop and never
//!   panics. [`AffordanceProgram::explain`] also returns both regions, for tools, and
//!   [`AffordanceProgram::worst_case_cost`] bounds an evaluation's work from the static
//!   rectangle bounds, so a host can refuse a costly plan before its first frame
//!   (`fixtures/costly.py` is the costliest kind of program).
//! - [`geometry`] holds the value types: [`Point`], [`Rect`], [`ImageSize`] and
//!   [`Region`], a union of rectangles with union, intersection, difference and
//!   point distance.
//!
//! The language reference, which the VLM prompt includes verbatim, is
//! [`LANGUAGE_REFERENCE`] (`language-reference.md` in this crate).

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod detection;
mod error;
mod evaluation;
mod evaluator;
pub mod geometry;
mod instruction;
mod labels;
mod language;
mod limits;
mod outcome;
mod program;
mod scene;
mod scratch;

pub use detection::Detection;

/// The language reference in Markdown: what a program may say, with examples. The VLM
/// prompt embeds it verbatim, and this crate's tests compile its examples.
pub const LANGUAGE_REFERENCE: &str = include_str!("../language-reference.md");
/// The reference in about a tenth of the words, for VLMs with small contexts
/// (`language-reference-compact.md` in this crate): every built-in and rule, fewer
/// explanations and examples.
pub const LANGUAGE_REFERENCE_COMPACT: &str = include_str!("../language-reference-compact.md");
pub use error::{CompileError, CompileErrorKind};
pub use evaluation::{Evaluation, RegionPair};
pub use geometry::{ImageSize, Point, Rect, RectCapExceeded, RectError, Region};
pub use labels::{LabelError, LabelTable, Slot};
pub use limits::ProgramLimits;
pub use outcome::{Outcome, UndefinedKind};
pub use program::{AffordanceProgram, CompileContext, check, compile, diagnose};
pub use scene::{FrameCounts, SceneState, UnknownSlot};
pub use scratch::Scratch;

/// The signatures of the built-in functions, as the language reference lists them.
pub fn builtin_signatures() -> impl Iterator<Item = &'static str> {
    language::builtins::BUILTINS.iter().map(|s| s.text)
}
