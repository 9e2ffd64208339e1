//! Every built-in function, attribute and operator, evaluated on hand-made boxes.

use crate::common;

use common::{Fixture, close, rect};
use t2reward_affordance::{
    Outcome, Point, ProgramLimits, Rect, SceneState, Scratch, UndefinedKind,
};

/// The bowl: 100 x 60, centre (150, 230). The cube sits at its centre.
const BOWL: (f64, f64, f64, f64) = (100.0, 200.0, 200.0, 260.0);

fn bowl() -> Rect {
    rect(BOWL.0, BOWL.1, BOWL.2, BOWL.3)
}

fn fixture() -> Fixture {
    let mut f = Fixture::demo();
    f.frame(&[
        ("red bowl", bowl()),
        ("red cube", rect(140.0, 220.0, 160.0, 240.0)),
    ]);
    f
}

fn with_bowl(expr: &str) -> String {
    format!("    b = boxes[\"red bowl\"]\n    w = b.width\n    return {expr}")
}

fn single(f: &mut Fixture, body: &str) -> Rect {
    let region = f.region_of(body);
    assert_eq!(region.rects().len(), 1, "{body}: {:?}", region.rects());
    region.rects()[0]
}

#[test]
fn workspace_rect_and_point() {
    let mut f = fixture();
    assert_eq!(
        single(&mut f, "    return workspace()"),
        rect(0.0, 0.0, 640.0, 480.0)
    );
    assert_eq!(
        single(&mut f, "    return rect(30, 40, 10, 20)"),
        rect(10.0, 20.0, 30.0, 40.0)
    );
    assert_eq!(
        single(&mut f, "    return point(5, 6)"),
        rect(5.0, 6.0, 5.0, 6.0)
    );
}

#[test]
fn box_functions() {
    let mut f = fixture();
    let cases = [
        ("shrink(b, 10, 5)", (110.0, 205.0, 190.0, 255.0)),
        ("shrink(b, 60, 5)", (150.0, 205.0, 150.0, 255.0)),
        ("shrink(b, -10, 0)", (90.0, 200.0, 210.0, 260.0)),
        ("expand(b, 10, 5)", (90.0, 195.0, 210.0, 265.0)),
        ("shift(b, -10, 20)", (90.0, 220.0, 190.0, 280.0)),
        ("above(b, 5, 20)", (100.0, 175.0, 200.0, 195.0)),
        ("below(b, 5, 20)", (100.0, 265.0, 200.0, 285.0)),
        ("left_of(b, 5, 30)", (65.0, 200.0, 95.0, 260.0)),
        ("right_of(b, 5, 30)", (205.0, 200.0, 235.0, 260.0)),
        ("above(b, 0, -5)", (100.0, 200.0, 200.0, 200.0)),
        ("expand(b.center, 10, 5)", (140.0, 225.0, 160.0, 235.0)),
        ("shrink(point(1, 2), 1, 1)", (1.0, 2.0, 1.0, 2.0)),
        ("shift(point(1, 2), 3, 4)", (4.0, 6.0, 4.0, 6.0)),
    ];
    for (expr, (x1, y1, x2, y2)) in cases {
        assert_eq!(
            single(&mut f, &with_bowl(expr)),
            rect(x1, y1, x2, y2),
            "{expr}"
        );
    }
}

#[test]
fn attributes_of_boxes_and_points() {
    let mut f = fixture();
    assert_eq!(
        single(&mut f, &with_bowl("rect(b.x1, b.y1, b.x2, b.y2)")),
        bowl()
    );
    assert_eq!(
        single(&mut f, &with_bowl("rect(0, 0, b.width, b.height)")),
        rect(0.0, 0.0, 100.0, 60.0)
    );
    assert_eq!(
        single(&mut f, &with_bowl("point(b.center.x, b.center.y)")),
        rect(150.0, 230.0, 150.0, 230.0)
    );
    assert_eq!(
        single(&mut f, &with_bowl("point(point(3, 4).x, point(3, 4).y)")),
        rect(3.0, 4.0, 3.0, 4.0)
    );
}

#[test]
fn arithmetic_at_run_time_and_folded() {
    let mut f = fixture();
    let expected = rect(101.0, 99.0, 200.0, 125.0);
    assert_eq!(
        single(&mut f, &with_bowl("rect(w + 1, w - 1, w * 2, w / 4 + 100)")),
        expected
    );
    assert_eq!(
        single(
            &mut f,
            "    return rect(100 + 1, 100 - 1, 100 * 2, 100 / 4 + 100)"
        ),
        expected
    );
    assert_eq!(
        single(&mut f, &with_bowl("rect(0, 0, 2 + 3 * w, 1)")),
        rect(0.0, 0.0, 302.0, 1.0)
    );
    assert_eq!(
        single(&mut f, &with_bowl("rect(0, 0, (2 + 3) * w, 1)")),
        rect(0.0, 0.0, 500.0, 1.0)
    );
    assert_eq!(
        single(&mut f, &with_bowl("rect(-(-w), 0, w - -w, 1)")),
        rect(100.0, 0.0, 200.0, 1.0)
    );
    assert_eq!(
        single(
            &mut f,
            &with_bowl("rect(min(w, 3, 50), max(w, 3, 50), abs(-w) + abs(0 - 2), 0)")
        ),
        rect(3.0, 0.0, 102.0, 100.0)
    );
    assert_eq!(
        single(
            &mut f,
            "    return rect(min(7, 3, 5), max(7, 3, 5), abs(-2.5), 1e1)"
        ),
        rect(2.5, 7.0, 3.0, 10.0)
    );
}

#[test]
fn region_operators_and_union() {
    let mut f = fixture();
    let a = "rect(0, 0, 10, 10)";
    let c = "rect(5, 0, 15, 10)";
    let u = f.region_of(&format!("    return {a} | {c}"));
    assert!(u.contains(Point::new(2.0, 5.0)) && u.contains(Point::new(12.0, 5.0)));
    assert!(!u.contains(Point::new(20.0, 5.0)));
    assert_eq!(
        f.region_of(&format!("    return {a} & {c}")).rects(),
        &[rect(5.0, 0.0, 10.0, 10.0)]
    );
    assert_eq!(
        f.region_of(&format!("    return {a} - {c}")).rects(),
        &[rect(0.0, 0.0, 5.0, 10.0)]
    );
    let three = f.region_of(&format!("    return union({a}, {c}, point(20, 20))"));
    assert!(three.contains(Point::new(20.0, 20.0)) && three.contains(Point::new(1.0, 1.0)));
    assert_eq!(
        f.region_of(&format!("    return union({a})")).rects(),
        &[rect(0.0, 0.0, 10.0, 10.0)]
    );
    // A point is too thin to take anything away from a box.
    assert_eq!(
        f.region_of(&format!("    return {a} - point(5, 5)"))
            .rects(),
        &[rect(0.0, 0.0, 10.0, 10.0)]
    );
    // `-` binds tighter than `&`, which binds tighter than `|`.
    let mixed = f.region_of(&format!(
        "    return point(50, 50) | {a} & {c} - rect(7, 0, 8, 10)"
    ));
    assert!(mixed.contains(Point::new(50.0, 50.0)));
    assert!(mixed.contains(Point::new(6.0, 5.0)) && !mixed.contains(Point::new(7.5, 5.0)));
    assert!(!mixed.contains(Point::new(2.0, 5.0)));
    let frame = f.region_of(&with_bowl("b - shrink(b, 10, 10)"));
    assert_eq!(frame.rects().len(), 4);
    assert!(!frame.contains(Point::new(150.0, 230.0)) && frame.contains(Point::new(105.0, 230.0)));
}

fn truth(f: &mut Fixture, cond: &str) -> bool {
    let r = single(
        f,
        &with_bowl(&format!("rect(0, 0, 1, 1) if {cond} else rect(0, 0, 2, 2)")),
    );
    r == rect(0.0, 0.0, 1.0, 1.0)
}

#[test]
fn comparisons_logic_and_contains() {
    let mut f = fixture();
    let cases = [
        ("w < 101", true),
        ("w < 100", false),
        ("w <= 100", true),
        ("w > 100", false),
        ("w >= 100", true),
        ("w == 100", true),
        ("w != 100", false),
        ("0 < w < 200", true),
        ("0 < w < 50", false),
        ("200 > w > 0", true),
        ("0 < w <= 100 == w", true),
        ("not w > 100", true),
        ("not (w > 1 and w < 2)", true),
        ("w > 1 and w < 2", false),
        ("w > 1 or w < 2", true),
        ("w < 1 or w > 200", false),
        ("(w > 1) == True", true),
        ("(w > 1) != (w < 2)", true),
        ("1 < 2", true),
        ("contains(b, b.center)", true),
        ("contains(b, point(0, 0))", false),
        ("contains(b - shrink(b, 10, 10), b.center)", false),
        ("contains(b.center, b.center)", true),
    ];
    for (cond, expected) in cases {
        assert_eq!(truth(&mut f, cond), expected, "{cond}");
    }
}

#[test]
fn short_circuits_skip_what_they_do_not_need() {
    // "yellow cube" is never observed: reading it is undefined, unless skipped.
    let mut f = fixture();
    let never = "boxes[\"yellow cube\"].width";
    assert!(!truth(&mut f, &format!("False and {never} > 0")));
    assert!(truth(&mut f, &format!("True or {never} > 0")));
    assert!(!truth(&mut f, &format!("w < 0 < {never}")));
    assert_eq!(
        single(
            &mut f,
            "    return rect(0, 0, 1, 1) if True else boxes[\"yellow cube\"]"
        ),
        rect(0.0, 0.0, 1.0, 1.0)
    );
    let p = f.compile(
        "def satisfied(boxes):\n    return boxes[\"yellow cube\"] if True else workspace()\n",
        "red cube",
    );
    assert_eq!(
        f.eval(&p),
        Outcome::Undefined(UndefinedKind::LabelNeverSeen)
    );
}

#[test]
fn conditionals_widen_points_and_boxes_to_regions() {
    let mut f = fixture();
    assert_eq!(
        single(&mut f, &with_bowl("point(1, 2) if w > 0 else b")),
        rect(1.0, 2.0, 1.0, 2.0)
    );
    assert_eq!(
        single(&mut f, &with_bowl("point(1, 2) if w < 0 else b")),
        bowl()
    );
    let r = f.region_of(&with_bowl("b if w < 0 else b - shrink(b, 10, 10)"));
    assert_eq!(r.rects().len(), 4);
    let r = f.region_of(&with_bowl("b - shrink(b, 10, 10) if w < 0 else b"));
    assert_eq!(r.rects(), &[bowl()]);
    assert_eq!(
        single(&mut f, &with_bowl("rect(0, 0, 5 if w > 0 else 7, 1)")),
        rect(0.0, 0.0, 5.0, 1.0)
    );
    assert_eq!(
        single(&mut f, &with_bowl("rect(0, 0, 5 if w < 0 else w, 1)")),
        rect(0.0, 0.0, 100.0, 1.0)
    );
    let nested = "rect(0, 0, 1 if w < 0 else 2 if w < 50 else 3, 1)";
    assert_eq!(single(&mut f, &with_bowl(nested)), rect(0.0, 0.0, 3.0, 1.0));
}

#[test]
fn boxes_keeps_the_last_box_and_initial_the_first() {
    let mut f = Fixture::demo();
    let first = rect(10.0, 10.0, 50.0, 50.0);
    let second = rect(100.0, 10.0, 140.0, 50.0);
    f.frame(&[("drawer", first)]);
    f.frame(&[("drawer", second)]);
    f.frame(&[]);
    assert_eq!(single(&mut f, "    return initial[\"drawer\"]"), first);
    assert_eq!(single(&mut f, "    return boxes[\"drawer\"]"), second);
    let p = f.compile(
        "def satisfied(boxes, initial):\n    return initial['drawer']\n",
        "drawer",
    );
    assert!(matches!(f.explain(&p).regions, Ok(pair) if pair.satisfied.rects() == [first]));
}

#[test]
fn distances_are_from_the_target_centre_over_the_diagonal() {
    let mut f = fixture();
    // Target centre (150, 230).
    let p = f.compile(
        "def satisfied(boxes):\n    return rect(200, 230, 300, 300)\n",
        "red cube",
    );
    let Outcome::Observed { d0, d1 } = f.eval(&p) else {
        panic!()
    };
    assert!(close(d1, 50.0 / 800.0), "{d1}");
    assert_eq!(d0, 0.0);
    let p = f.compile(
        "def satisfied(boxes):\n    return point(180, 270)\n",
        "red cube",
    );
    let (d0, d1) = f.distances_px(&p);
    assert!(close(d1, 50.0) && d0 == 0.0, "{d0} {d1}");
    // On the edge counts as inside.
    let p = f.compile(
        "def satisfied(boxes):\n    return rect(150, 0, 300, 230)\n",
        "red cube",
    );
    assert_eq!(f.distances_px(&p).1, 0.0);
}

#[test]
fn default_unsatisfied_is_the_workspace_minus_satisfied() {
    let mut f = fixture();
    let sat = "def satisfied(boxes):\n    return shrink(boxes['red bowl'], 10, 10)\n";
    let implicit = f.compile(sat, "red cube");
    assert!(!implicit.defines_unsatisfied());
    // Satisfied [110, 210, 190, 250]; the centre (150, 230) is 20 px from its top edge.
    let (d0, d1) = f.distances_px(&implicit);
    assert_eq!(d1, 0.0);
    assert!(close(d0, 20.0), "{d0}");
    let pair = f.explain(&implicit).regions.unwrap();
    assert!(pair.unsatisfied.contains(Point::new(5.0, 5.0)));
    assert!(!pair.unsatisfied.contains(Point::new(150.0, 230.0)));

    let calling = f.compile(
        &format!("{sat}\ndef unsatisfied(boxes):\n    return workspace() - satisfied(boxes)\n"),
        "red cube",
    );
    assert!(calling.defines_unsatisfied());
    assert_eq!(f.eval(&calling), f.eval(&implicit));
    let explicit = f.compile(
        &format!("def unsatisfied(boxes):\n    return boxes['red bowl']\n{sat}"),
        "red cube",
    );
    let (d0, d1) = f.distances_px(&explicit);
    assert_eq!((d0, d1), (0.0, 0.0));
}

#[test]
fn a_target_missing_from_the_frame_is_not_observed() {
    let mut f = fixture();
    let p = f.compile(
        "def satisfied(boxes):\n    return boxes['red bowl']\n",
        "red cube",
    );
    f.frame(&[("red bowl", bowl())]);
    assert_eq!(f.eval(&p), Outcome::NotObserved);
    let e = f.explain(&p);
    assert_eq!(e.outcome, Outcome::NotObserved);
    assert_eq!(e.target_center, None);
    assert_eq!(e.regions.unwrap().satisfied.rects(), &[bowl()]);
}

#[test]
fn undefined_values_are_reported_by_kind() {
    let mut f = fixture();
    let cases = [
        (
            "    return boxes['yellow cube']",
            UndefinedKind::LabelNeverSeen,
        ),
        (
            "    return initial['yellow cube']",
            UndefinedKind::LabelNeverSeen,
        ),
        (
            &with_bowl("rect(0, 0, w / (w - 100), 1)") as &str,
            UndefinedKind::DivisionByZero,
        ),
        (
            "    return rect(0, 0, 1 / 0, 1)",
            UndefinedKind::DivisionByZero,
        ),
        (
            &with_bowl("rect(0, 0, w * 1e308, 1)"),
            UndefinedKind::NonFinite,
        ),
        (
            &with_bowl("shift(b, 1e308, 0) | shift(b, 1e308 * 10, 0)"),
            UndefinedKind::NonFinite,
        ),
        (
            "    return rect(0, 0, 10, 10) & rect(20, 20, 30, 30)",
            UndefinedKind::EmptyRegion,
        ),
        (
            "    return rect(0, 0, 10, 10) - workspace()",
            UndefinedKind::EmptyRegion,
        ),
        // Finite coordinates whose distance overflows.
        (
            "    return point(1e300, 0) | point(0, 1e300)",
            UndefinedKind::NonFinite,
        ),
    ];
    for (body, kind) in cases {
        let p = f.compile(&format!("def satisfied(boxes):\n{body}\n"), "red cube");
        assert_eq!(f.eval(&p), Outcome::Undefined(kind), "{body}");
        let e = f.explain(&p);
        assert_eq!(e.outcome, Outcome::Undefined(kind));
    }

    let p = f.compile(
        "def satisfied(boxes):\n    return boxes['red bowl']\n",
        "red cube",
    );
    let small = SceneState::new(1);
    assert_eq!(
        p.evaluate(&small, &mut Scratch::new()),
        Outcome::Undefined(UndefinedKind::SceneMismatch)
    );

    f.limits = ProgramLimits {
        max_region_rects: 3,
        ..ProgramLimits::default()
    };
    let p = f.compile(
        "def satisfied(boxes):\n    return workspace() - boxes['red bowl']\n",
        "red cube",
    );
    assert_eq!(f.eval(&p), Outcome::Undefined(UndefinedKind::RectCap));
}

#[test]
fn one_scratch_serves_many_programs_with_the_same_results() {
    let mut f = Fixture::demo();
    let sources = [
        (
            "def satisfied(boxes):\n    return shrink(boxes['red bowl'], 5, 5)\n",
            "red cube",
        ),
        (
            "def satisfied(boxes):\n    a = boxes['red bowl']\n    return union(a - shrink(a, 2, 2), point(1, 1), left_of(a, 3, 40))\n",
            "green cube",
        ),
        (
            "def satisfied(boxes):\n    return workspace() - initial['drawer'] if boxes['drawer'].x1 > 300 else boxes['drawer']\n",
            "drawer",
        ),
    ];
    let programs: Vec<_> = sources.iter().map(|(s, t)| f.compile(s, t)).collect();
    let mut shared = Scratch::for_programs(&programs);
    for step in 0..6 {
        let x = 20.0 + 60.0 * f64::from(step);
        f.frame(&[
            ("red bowl", rect(x, 100.0, x + 80.0, 160.0)),
            (
                "red cube",
                rect(x + 30.0, 120.0 + f64::from(step), x + 50.0, 140.0),
            ),
            (
                "green cube",
                rect(400.0 - x / 2.0, 300.0, 420.0 - x / 2.0, 320.0),
            ),
            ("drawer", rect(x * 1.5, 350.0, x * 1.5 + 100.0, 420.0)),
        ]);
        for p in &programs {
            let alone = p.evaluate(&f.scene, &mut Scratch::new());
            assert_eq!(p.evaluate(&f.scene, &mut shared), alone);
            assert!(matches!(alone, Outcome::Observed { .. }), "{alone:?}");
        }
    }
}
