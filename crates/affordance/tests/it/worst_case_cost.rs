//! A program's worst-case cost, which the server holds plans to, follows the static
//! rectangle bounds: region work dominates it, identical operations are counted once,
//! and a lower rectangle cap lowers it.

use crate::common;

use common::Fixture;
use t2reward_affordance::{Outcome, ProgramLimits};

const COSTLY: &str = include_str!("../../fixtures/costly.py");

#[test]
fn a_program_without_region_work_costs_its_instructions_and_two_distances() {
    let f = Fixture::demo();
    let p = f.compile(
        "def satisfied(boxes):\n    return boxes[\"red bowl\"]\n\ndef unsatisfied(boxes):\n    return workspace()\n",
        "red cube",
    );
    // Each return is one box widened to a region of one rectangle.
    assert_eq!(p.worst_case_cost(), p.instruction_count() as u64 + 2);
}

#[test]
fn set_operations_cost_the_product_of_their_bounds_and_repeats_count_once() {
    let f = Fixture::demo();
    let three = "a = union(boxes[\"red bowl\"], boxes[\"gray tray\"], boxes[\"drawer\"])";
    let unsatisfied = "def unsatisfied(boxes):\n    return workspace()\n";
    let once = f.compile(
        &format!("def satisfied(boxes):\n    {three}\n    return a & a\n{unsatisfied}"),
        "red cube",
    );
    let twice = f.compile(
        &format!(
            "def satisfied(boxes):\n    {three}\n    b = a & a\n    c = a & a\n    return b | c\n{unsatisfied}"
        ),
        "red cube",
    );
    // The unions compare 1 x 1 and 2 x 1 rectangles and `a & a` 3 x 3; the distances
    // read the 9 rectangles of the result and the workspace's one.
    let n = |p: &t2reward_affordance::AffordanceProgram| p.instruction_count() as u64;
    assert_eq!(once.worst_case_cost(), n(&once) + 1 + 2 + 9 + (9 + 1));
    // `c` is `b` again, so one instruction more: `b | b`, 9 x 9, bounded by 18.
    assert_eq!(n(&twice), n(&once) + 1);
    assert_eq!(
        twice.worst_case_cost(),
        n(&twice) + 1 + 2 + 9 + 81 + (18 + 1)
    );
}

#[test]
fn the_costly_fixture_compiles_evaluates_and_dwarfs_the_demo_relations() {
    let mut f = Fixture::demo();
    let costly = f.compile(COSTLY, "red cube");
    let relation = f.compile(
        "def satisfied(boxes):\n    bowl = boxes[\"red bowl\"]\n    return shrink(bowl, 0.2 * bowl.width, 0.2 * bowl.height)\n",
        "red cube",
    );
    assert!(
        costly.worst_case_cost() > 1000 * relation.worst_case_cost(),
        "{} vs {}",
        costly.worst_case_cost(),
        relation.worst_case_cost()
    );
    f.frame(&[("red cube", common::rect(100.0, 100.0, 120.0, 120.0))]);
    // Its regions stay within the caps, so the whole program runs on every frame.
    assert!(matches!(f.eval(&costly), Outcome::Observed { .. }));
}

#[test]
fn a_lower_rectangle_cap_lowers_the_cost() {
    let mut f = Fixture::demo();
    let full = f.compile(COSTLY, "red cube").worst_case_cost();
    f.limits = ProgramLimits {
        max_region_rects: 8,
        ..ProgramLimits::default()
    };
    let capped = f.compile(COSTLY, "red cube").worst_case_cost();
    assert!(capped * 16 < full, "{capped} vs {full}");
}
