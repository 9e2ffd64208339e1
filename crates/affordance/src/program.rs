//! A compiled affordance program: compile once per episode, evaluate every frame.

use crate::error::{CompileError, CompileErrorKind, Diag};
use crate::evaluation::{Evaluation, RegionPair};
use crate::evaluator::{self, Frame};
use crate::geometry::{ImageSize, Rect, Region, algebra};
use crate::instruction::Instr;
use crate::labels::{LabelTable, Slot};
use crate::language::{compiler, parser};
use crate::limits::ProgramLimits;
use crate::outcome::{Outcome, UndefinedKind};
use crate::scene::SceneState;
use crate::scratch::{Layout, Scratch};

/// What a program is compiled against: the plan's labels, the subgoal's target and the
/// image size.
#[derive(Clone, Copy, Debug)]
pub struct CompileContext<'a> {
    /// The plan's object labels; `boxes["..."]` must name one of them.
    pub labels: &'a LabelTable,
    /// The subgoal's target object, whose box centre the distances are measured from.
    pub target: &'a str,
    /// The camera image size: `workspace()` and the distance unit (its diagonal).
    pub image: ImageSize,
    /// The hard bounds.
    pub limits: ProgramLimits,
}

impl<'a> CompileContext<'a> {
    /// A context with the default [`ProgramLimits`].
    pub fn new(labels: &'a LabelTable, target: &'a str, image: ImageSize) -> Self {
        Self {
            labels,
            target,
            image,
            limits: ProgramLimits::default(),
        }
    }

    /// The same context with other limits.
    pub fn with_limits(self, limits: ProgramLimits) -> Self {
        Self { limits, ..self }
    }
}

/// One subgoal's compiled affordance pair: the `satisfied` region (f1) and the
/// `unsatisfied` region (f0), and the target whose distance to them is measured.
///
/// Immutable and `Send + Sync`; evaluation takes the scene and a [`Scratch`] and never
/// allocates, loops or panics.
#[derive(Clone, Debug)]
pub struct AffordanceProgram {
    code: Box<[Instr]>,
    satisfied: u32,
    unsatisfied: u32,
    unsatisfied_given: bool,
    layout: Layout,
    slots_read: usize,
    worst_case_cost: u64,
    target: Slot,
    image: ImageSize,
    workspace: Rect,
    inv_diagonal: f64,
}

fn context_error(message: String) -> CompileError {
    CompileError {
        kind: CompileErrorKind::Context,
        line: 1,
        column: 1,
        message,
    }
}

fn known_labels(labels: &LabelTable) -> String {
    let quoted: Vec<String> = labels.labels().iter().map(|l| format!("{l:?}")).collect();
    if quoted.is_empty() {
        "none".into()
    } else {
        quoted.join(", ")
    }
}

/// Parses and compiles `source` against the labels and image size, without a target:
/// what `affordance check` needs. Returns the compiled form for [`compile`] to finish.
fn build(
    source: &str,
    labels: &LabelTable,
    image: ImageSize,
    limits: &ProgramLimits,
) -> Result<compiler::Compiled, CompileError> {
    build_all(source, labels, image, limits).map_err(|mut errors| errors.swap_remove(0))
}

/// [`build`] with every error it finds, in source order (never an empty list).
fn build_all(
    source: &str,
    labels: &LabelTable,
    image: ImageSize,
    limits: &ProgramLimits,
) -> Result<compiler::Compiled, Vec<CompileError>> {
    if !image.is_valid() {
        return Err(vec![context_error(format!(
            "image size must be at least 1x1 pixels, found {}x{}",
            image.width, image.height
        ))]);
    }
    if source.len() > limits.max_source_bytes {
        return Err(vec![CompileError {
            kind: CompileErrorKind::Limit,
            line: 1,
            column: 1,
            message: format!(
                "program too long: {} bytes, at most {}; a program is a few lines per function",
                source.len(),
                limits.max_source_bytes
            ),
        }]);
    }
    let locate = |diags: Vec<Diag>| -> Vec<CompileError> {
        let mut errors: Vec<CompileError> = diags.into_iter().map(|d| d.locate(source)).collect();
        errors.sort_by_key(|e| (e.line, e.column));
        errors
    };
    let ast = parser::parse(source, limits).map_err(locate)?;
    compiler::compile_ast(source, &ast, labels, limits).map_err(locate)
}

/// Every error [`compile`] can tell apart in `source`, in source order; empty when it
/// compiles. Syntax errors are found statement by statement, past the first; the
/// compiler's checks then run per function. For a repair prompt that names every
/// mistake at once instead of one per round.
pub fn diagnose(source: &str, context: &CompileContext<'_>) -> Vec<CompileError> {
    match build_all(source, context.labels, context.image, &context.limits) {
        Err(errors) => errors,
        Ok(_) => compile(source, context).err().into_iter().collect(),
    }
}

/// Checks `source` against the labels and image size: `Ok` if it would compile for any
/// target among the labels.
pub fn check(
    source: &str,
    labels: &LabelTable,
    image: ImageSize,
    limits: &ProgramLimits,
) -> Result<(), CompileError> {
    build(source, labels, image, limits).map(|_| ())
}

/// Compiles one subgoal's affordance program. Done once per episode and subgoal; the
/// error, displayed, reads `line:column: what was wrong, what was expected`.
pub fn compile(
    source: &str,
    context: &CompileContext<'_>,
) -> Result<AffordanceProgram, CompileError> {
    let compiled = build(source, context.labels, context.image, &context.limits)?;
    let target = context.labels.slot(context.target).ok_or_else(|| {
        context_error(format!(
            "unknown target label {:?}: the known labels are {}",
            context.target,
            known_labels(context.labels)
        ))
    })?;
    let (w, h) = (
        f64::from(context.image.width),
        f64::from(context.image.height),
    );
    Ok(AffordanceProgram {
        code: compiled.code.into_boxed_slice(),
        satisfied: compiled.satisfied,
        unsatisfied: compiled.unsatisfied,
        unsatisfied_given: compiled.unsatisfied_given,
        layout: compiled.layout,
        slots_read: compiled.slots_read.max(target.index() + 1),
        worst_case_cost: compiled.worst_case_cost,
        target,
        image: context.image,
        workspace: Rect::raw(0.0, 0.0, w, h),
        inv_diagonal: 1.0 / context.image.diagonal(),
    })
}

impl AffordanceProgram {
    /// The target's slot.
    pub fn target(&self) -> Slot {
        self.target
    }

    /// The image size the program was compiled for.
    pub fn image(&self) -> ImageSize {
        self.image
    }

    /// Whether the source defines `unsatisfied`; if not, it is `workspace() - satisfied`.
    pub fn defines_unsatisfied(&self) -> bool {
        self.unsatisfied_given
    }

    /// Number of compiled instructions (both functions together).
    pub fn instruction_count(&self) -> usize {
        self.code.len()
    }

    /// The most work one evaluation can take, in rectangle operations, from the static
    /// rectangle bound of every region: a union or intersection compares every pair of
    /// its operands' rectangles, a difference subtracts each rectangle from every piece,
    /// a containment test reads its region, and any other instruction is one operation.
    /// Jumps only go forward, so each instruction runs at most once. Hosts hold a plan's
    /// per-frame cost to a budget with it before accepting the plan.
    pub fn worst_case_cost(&self) -> u64 {
        self.worst_case_cost
    }

    pub(crate) fn layout(&self) -> &Layout {
        &self.layout
    }

    fn frame(&self) -> Frame<'_> {
        Frame {
            code: &self.code,
            layout: &self.layout,
            workspace: self.workspace,
        }
    }

    /// Runs both functions on `scene`, leaving their regions in `scratch`.
    fn run(&self, scene: &SceneState, scratch: &mut Scratch) -> Result<(), UndefinedKind> {
        if scene.len() < self.slots_read {
            return Err(UndefinedKind::SceneMismatch);
        }
        scratch.fit(&self.layout);
        evaluator::run(&self.frame(), scene, scratch)
    }

    /// The per-frame path: `d0` and `d1`, the distances from the centre of the target's
    /// box to the unsatisfied and satisfied regions over the image diagonal; or that the
    /// target was not detected in this frame; or why the program has no value in it.
    /// Allocation-free once `scratch` fits the program.
    pub fn evaluate(&self, scene: &SceneState, scratch: &mut Scratch) -> Outcome {
        if scene.len() < self.slots_read {
            return Outcome::Undefined(UndefinedKind::SceneMismatch);
        }
        let Some(target) = scene.seen_box_at(self.target.index()) else {
            return Outcome::NotObserved;
        };
        if let Err(kind) = self.run(scene, scratch) {
            return Outcome::Undefined(kind);
        }
        let c = target.center();
        let d1 = algebra::distance(evaluator::region(scratch, self.satisfied), c);
        let d0 = algebra::distance(evaluator::region(scratch, self.unsatisfied), c);
        match (d0, d1) {
            (Some(d0), Some(d1)) => {
                let (d0, d1) = (d0 * self.inv_diagonal, d1 * self.inv_diagonal);
                // A region far beyond the image can put a distance past f64's range.
                if d0.is_finite() && d1.is_finite() {
                    Outcome::Observed { d0, d1 }
                } else {
                    Outcome::Undefined(UndefinedKind::NonFinite)
                }
            }
            _ => Outcome::Undefined(UndefinedKind::EmptyRegion),
        }
    }

    /// Like [`evaluate`](Self::evaluate), and also returns both regions as rectangles
    /// (computed even when the target is missing) and the target's centre. Allocates:
    /// for tools, not for the frame path.
    pub fn explain(&self, scene: &SceneState, scratch: &mut Scratch) -> Evaluation {
        let cap = self.layout.region_cap;
        let regions = self.run(scene, scratch).and_then(|()| {
            let copy = |r| {
                Region::from_rects(evaluator::region(scratch, r), cap)
                    .map_err(|_| UndefinedKind::RectCap)
            };
            Ok(RegionPair {
                satisfied: copy(self.satisfied)?,
                unsatisfied: copy(self.unsatisfied)?,
            })
        });
        let target_center = scene.seen_box_at(self.target.index()).map(|b| b.center());
        Evaluation {
            regions,
            target_center,
            outcome: self.evaluate(scene, scratch),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn compile_src(src: &str) -> AffordanceProgram {
        let labels = LabelTable::new(["cube", "bowl"]).unwrap();
        compile(
            src,
            &CompileContext::new(&labels, "cube", ImageSize::new(640, 480)),
        )
        .unwrap()
    }

    #[test]
    fn jumps_only_go_forward() {
        let p = compile_src(
            "def satisfied(boxes):\n    b = boxes['bowl']\n    w = b.width if b.width > 0 and 1 < b.height < 500 else 1\n    return shrink(b, w / 4, 1) if contains(b, b.center) or False else b\n",
        );
        let mut jumps = 0;
        for (i, instr) in p.code.iter().enumerate() {
            if let Instr::Jump { to } | Instr::JumpIf { to, .. } = instr {
                jumps += 1;
                assert!(
                    *to as usize > i && *to as usize <= p.code.len(),
                    "jump at {i} to {to}"
                );
            }
        }
        assert!(jumps >= 5);
    }

    #[test]
    fn constants_fold() {
        let p = compile_src(
            "def satisfied(boxes):\n    return rect(0, 0, 2 * 3 + 4, max(1, 2, abs(-5)))\n",
        );
        // 0 is loaded once and reused; 10 and 5 are folded.
        let loads: Vec<f64> = p
            .code
            .iter()
            .filter_map(|i| match i {
                Instr::LoadNum { value, .. } => Some(*value),
                _ => None,
            })
            .collect();
        assert_eq!(loads, [0.0, 10.0, 5.0]);
        assert!(
            !p.code
                .iter()
                .any(|i| matches!(i, Instr::Arith { .. } | Instr::Abs { .. }))
        );
    }

    #[test]
    fn identical_values_are_computed_once_unless_a_branch_may_skip_them() {
        let p = compile_src(
            "def satisfied(boxes):\n    b = boxes['bowl']\n    return shrink(b, 0.2 * boxes['bowl'].width, 0.2 * b.width)\n\ndef unsatisfied(boxes):\n    return workspace() - shrink(boxes['bowl'], 0.2 * boxes['bowl'].width, 0.2 * boxes['bowl'].width)\n",
        );
        let count = |f: fn(&Instr) -> bool| p.code.iter().filter(|i| f(i)).count();
        assert_eq!(count(|i| matches!(i, Instr::Current { .. })), 1);
        assert_eq!(count(|i| matches!(i, Instr::ArithImm { .. })), 1);
        assert_eq!(count(|i| matches!(i, Instr::Adjust { .. })), 1);
        // A read inside a branch is not reused after it.
        let p = compile_src(
            "def satisfied(boxes):\n    w = boxes['bowl'].width if True else 0\n    return rect(0, 0, w, boxes['bowl'].width)\n",
        );
        let reads = p
            .code
            .iter()
            .filter(|i| matches!(i, Instr::Current { .. }))
            .count();
        assert_eq!(reads, 2);
    }
}
