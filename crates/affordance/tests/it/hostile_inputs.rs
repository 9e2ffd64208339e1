//! Hostile programs are rejected early, on a small stack, without crashing; programs
//! that compile but blow up regions hit the rectangle cap instead of growing memory.
//!
//! "Early" is shown by where the error points: the parser gives up within the first
//! `max_depth` links of a chain, however long the chain is.

use crate::common;

use common::Fixture;
use t2reward_affordance::{
    CompileError, CompileErrorKind, Outcome, ProgramLimits, Scratch, UndefinedKind,
};

/// Compiles on a thread with a 512 KiB stack, a quarter of a test thread's default; an
/// unoptimised build needs most of it at the default depth bound.
fn compile_on_small_stack(src: String, limits: ProgramLimits) -> Result<(), CompileError> {
    compile_on_stack(512, src, limits)
}

fn compile_on_stack(kib: usize, src: String, limits: ProgramLimits) -> Result<(), CompileError> {
    std::thread::Builder::new()
        .stack_size(kib * 1024)
        .spawn(move || {
            let mut f = Fixture::new(&["red cube", "red bowl"]);
            f.limits = limits;
            f.try_compile(&src, "red cube").map(|_| ())
        })
        .unwrap()
        .join()
        .expect("compiling must not crash the thread")
}

fn roomy() -> ProgramLimits {
    ProgramLimits {
        max_source_bytes: 4 << 20,
        ..ProgramLimits::default()
    }
}

fn program(expr: &str) -> String {
    format!("def satisfied(boxes):\n    x = {expr}\n    return workspace()\n")
}

/// Rejected for a limit, at line 2 within the first `within` columns.
#[track_caller]
fn rejected_early(src: String, within: u32) {
    let e = compile_on_small_stack(src, roomy()).unwrap_err();
    assert_eq!(e.kind, CompileErrorKind::Limit, "{e}");
    assert!(e.line == 2 && e.column <= within, "{e}");
}

fn repeat(s: &str, n: usize) -> String {
    s.repeat(n)
}

#[test]
fn long_sources_are_refused_before_parsing() {
    let mega = program(&format!("1{}", repeat("+1", 600_000)));
    assert!(mega.len() > 1 << 20);
    let e = compile_on_small_stack(mega, ProgramLimits::default()).unwrap_err();
    assert_eq!((e.kind, e.line, e.column), (CompileErrorKind::Limit, 1, 1));
    assert!(e.message.contains("program too long"), "{e}");
    // A megabyte of comments is still too long.
    let e = compile_on_small_stack(
        format!("# {}\n", "x".repeat(1 << 20)),
        ProgramLimits::default(),
    )
    .unwrap_err();
    assert_eq!(e.kind, CompileErrorKind::Limit);
}

#[test]
fn a_hundred_thousand_term_sum() {
    rejected_early(program(&format!("1{}", repeat("+1", 100_000))), 12 + 2 * 66);
    rejected_early(
        program(&format!("1{}", repeat(" * 1", 100_000))),
        12 + 4 * 66,
    );
    // Under the default limits it is simply too long.
    let e = compile_on_small_stack(
        program(&format!("1{}", repeat("+1", 100_000))),
        ProgramLimits::default(),
    );
    assert_eq!(e.unwrap_err().kind, CompileErrorKind::Limit);
}

#[test]
fn ten_thousand_nested_parentheses() {
    rejected_early(
        program(&format!("{}1{}", repeat("(", 10_000), repeat(")", 10_000))),
        12 + 66,
    );
}

#[test]
fn ten_thousand_chained_attributes_and_subscripts() {
    rejected_early(
        program(&format!("boxes[\"red bowl\"]{}", repeat(".x1", 10_000))),
        30 + 3 * 66,
    );
    rejected_early(
        program(&format!(
            "{}\"red bowl\"{}",
            repeat("boxes[", 10_000),
            repeat("]", 10_000)
        )),
        12 + 6 * 66,
    );
    rejected_early(
        program(&format!("workspace{}", repeat("()", 10_000))),
        21 + 2 * 66,
    );
}

#[test]
fn deeply_nested_calls_and_prefix_operators() {
    rejected_early(
        program(&format!(
            "{}1{}",
            repeat("abs(", 10_000),
            repeat(")", 10_000)
        )),
        12 + 4 * 66,
    );
    rejected_early(
        program(&format!(
            "{}1{}",
            repeat("min(1, ", 10_000),
            repeat(")", 10_000)
        )),
        12 + 7 * 66,
    );
    rejected_early(
        program(&format!("{}True", repeat("not ", 10_000))),
        12 + 4 * 66,
    );
    rejected_early(program(&format!("{}1", repeat("-", 10_000))), 12 + 66);
    rejected_early(
        program(&format!("{}1", repeat("1 if True else ", 10_000))),
        12 + 15 * 66,
    );
    rejected_early(
        program(&format!("{}1", repeat("1 < ", 100_000))),
        12 + 4 * 2048,
    );
}

#[test]
fn the_deepest_accepted_program_compiles_and_runs_on_the_small_stack() {
    // `abs(` nested 63 times under the assignment is 64 levels deep: the bound.
    let deepest = |n: usize| program(&format!("{}-1{}", repeat("abs(", n), repeat(")", n)));
    assert!(compile_on_small_stack(deepest(62), ProgramLimits::default()).is_ok());
    let e = compile_on_small_stack(deepest(63), ProgramLimits::default()).unwrap_err();
    assert_eq!(e.kind, CompileErrorKind::Limit, "{e}");
    let region = format!(
        "{}boxes[\"red bowl\"]{}",
        repeat("shift(", 62),
        repeat(", 1, 0)", 62)
    );
    let src = format!("def satisfied(boxes):\n    return {region}\n");
    let outcome = std::thread::Builder::new()
        .stack_size(512 * 1024)
        .spawn(move || {
            let mut f = Fixture::new(&["red cube", "red bowl"]);
            let p = f.compile(&src, "red cube");
            f.frame(&[
                ("red cube", common::rect(0.0, 0.0, 2.0, 2.0)),
                ("red bowl", common::rect(0.0, 0.0, 10.0, 10.0)),
            ]);
            f.distances_px(&p)
        })
        .unwrap()
        .join()
        .unwrap();
    // The bowl shifted 62 px right: its left edge is 61 px from the cube's centre.
    assert!(common::close(outcome.1, 61.0), "{outcome:?}");
}

#[test]
fn wide_programs_hit_the_node_bound() {
    let args = vec!["point(1, 1)"; 100_000].join(", ");
    let e = compile_on_small_stack(program(&format!("union({args})")), roomy()).unwrap_err();
    assert_eq!(e.kind, CompileErrorKind::Limit);
    assert!(e.message.contains("2048 expression nodes"), "{e}");
    let many = format!(
        "def satisfied(boxes):\n{}    return workspace()\n",
        repeat("    x = 1\n", 100_000)
    );
    let e = compile_on_small_stack(many, roomy()).unwrap_err();
    assert_eq!(e.kind, CompileErrorKind::Limit);
    assert!(e.line < 2100, "{e}");
}

#[test]
fn depth_above_the_hard_ceiling_is_capped() {
    let limits = ProgramLimits {
        max_depth: usize::MAX,
        ..roomy()
    };
    // The ceiling's 128 levels need about 600 KiB unoptimised.
    let e = compile_on_stack(
        1024,
        program(&format!("{}1{}", repeat("(", 10_000), repeat(")", 10_000))),
        limits,
    )
    .unwrap_err();
    assert_eq!(e.kind, CompileErrorKind::Limit);
    assert!(
        e.column <= 12 + ProgramLimits::HARD_MAX_DEPTH as u32 + 1,
        "{e}"
    );
}

#[test]
fn region_blow_ups_stop_at_the_rectangle_cap() {
    let mut f = Fixture::new(&["red cube", "red bowl"]);
    f.frame(&[("red cube", common::rect(1.0, 1.0, 3.0, 3.0))]);
    // Each small hole splits the remaining pieces: more than 64 rectangles soon.
    let holes: String = (0..40)
        .map(|i| format!(" - rect({0}, {0}, {1}, {1})", 10 + 12 * i, 15 + 12 * i))
        .collect();
    let diff = f.compile(
        &format!("def satisfied(boxes):\n    return workspace(){holes}\n"),
        "red cube",
    );
    assert_eq!(f.eval(&diff), Outcome::Undefined(UndefinedKind::RectCap));
    // 10 x 10 pairwise intersections.
    let strips = |vertical: bool| -> String {
        (0..10)
            .map(|i| {
                let a = 20 * i;
                if vertical {
                    format!("rect({a}, 0, {}, 480)", a + 10)
                } else {
                    format!("rect(0, {a}, 640, {})", a + 10)
                }
            })
            .collect::<Vec<_>>()
            .join(" | ")
    };
    let grid = f.compile(
        &format!(
            "def satisfied(boxes):\n    return ({}) & ({})\n",
            strips(true),
            strips(false)
        ),
        "red cube",
    );
    assert_eq!(f.eval(&grid), Outcome::Undefined(UndefinedKind::RectCap));
    // Memory stays bounded by the limits whatever the program asks for.
    let scratch = Scratch::for_programs([&diff, &grid]);
    let l = ProgramLimits::default();
    assert!(
        scratch.size_bytes()
            <= (l.max_evaluation_rects + 2 * l.max_region_rects) * 32 + 64 * l.max_nodes * 32
    );
}

#[test]
fn huge_configured_caps_do_not_size_the_scratch() {
    let mut f = Fixture::new(&["red cube", "red bowl"]);
    f.limits = ProgramLimits {
        max_region_rects: usize::MAX,
        max_evaluation_rects: usize::MAX,
        ..ProgramLimits::default()
    };
    let p = f.compile(
        "def satisfied(boxes):\n    return workspace() - boxes['red bowl']\n",
        "red cube",
    );
    f.frame(&[
        ("red cube", common::rect(1.0, 1.0, 3.0, 3.0)),
        ("red bowl", common::rect(100.0, 100.0, 200.0, 200.0)),
    ]);
    assert!(matches!(f.eval(&p), Outcome::Observed { .. }));
    // Sized by the static bound of the program (under 300 rectangles), not by the caps.
    assert!(Scratch::for_program(&p).size_bytes() < 64 * 1024);
}
