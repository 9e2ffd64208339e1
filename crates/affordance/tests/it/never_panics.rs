//! Any input either compiles or returns an error, and whatever compiles evaluates on any
//! scene without panicking, to finite, non-negative distances that match its regions.

use crate::common;

use common::{DIAGONAL, IMAGE, close};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use t2reward_affordance::{
    AffordanceProgram, CompileContext, CompileError, LabelTable, Outcome, Rect, SceneState,
    Scratch, compile,
};

fn labels() -> LabelTable {
    LabelTable::new(["a", "b", "c"]).unwrap()
}

fn try_compile(src: &str) -> Result<AffordanceProgram, CompileError> {
    compile(src, &CompileContext::new(&labels(), "a", IMAGE))
}

/// An error points inside the source (or just past its end).
fn assert_positioned(src: &str, e: &CompileError) {
    let lines = src.split('\n').count() as u32;
    assert!(e.line >= 1 && e.line <= lines.max(1), "{e} for {src:?}");
    assert!(e.column >= 1 && !e.message.is_empty(), "{e}");
    assert!(
        e.to_string()
            .starts_with(&format!("{}:{}: ", e.line, e.column))
    );
}

/// Builds a scene from optional boxes, over two frames so `initial` may differ.
fn scene(first: &[Option<Rect>], now: &[Option<Rect>]) -> SceneState {
    let table = labels();
    let mut scene = SceneState::for_labels(&table);
    for frame in [first, now] {
        scene.begin_frame();
        for ((slot, _), r) in table.iter().zip(frame) {
            if let Some(r) = r {
                scene.observe(slot, *r).unwrap();
            }
        }
    }
    scene
}

fn check_evaluation(p: &AffordanceProgram, scene: &SceneState) {
    let mut scratch = Scratch::new();
    let outcome = p.evaluate(scene, &mut scratch);
    let explained = p.explain(scene, &mut scratch);
    assert_eq!(explained.outcome, outcome);
    if let Outcome::Observed { d0, d1 } = outcome {
        assert!(d0.is_finite() && d1.is_finite() && d0 >= 0.0 && d1 >= 0.0);
        let c = explained.target_center.unwrap();
        let pair = explained.regions.unwrap();
        assert!(close(pair.satisfied.distance(c).unwrap() / DIAGONAL, d1));
        assert!(close(pair.unsatisfied.distance(c).unwrap() / DIAGONAL, d0));
    }
}

const TOKENS: &[&str] = &[
    "def ",
    "satisfied",
    "unsatisfied",
    "(",
    ")",
    "boxes",
    "initial",
    "[",
    "]",
    "\"a\"",
    "'b'",
    "\"zz\"",
    ":",
    "\n",
    "    ",
    "return ",
    "=",
    "+",
    "-",
    "*",
    "/",
    "|",
    "&",
    "<",
    "<=",
    ">",
    ">=",
    "==",
    "!=",
    " and ",
    " or ",
    "not ",
    " if ",
    " else ",
    "True",
    "False",
    ",",
    ".",
    "x1",
    "y2",
    "width",
    "center",
    "x",
    "0",
    "1",
    "2.5",
    "1e308",
    "-1",
    "workspace",
    "rect",
    "point",
    "shrink",
    "expand",
    "shift",
    "above",
    "below",
    "left_of",
    "right_of",
    "union",
    "min",
    "max",
    "abs",
    "contains",
    "v",
    "for ",
    "import ",
    "#",
    "\\\n",
    "\"\"\"",
    "**",
    "%",
    "@",
    "\t",
    "é",
];

fn rect_strategy() -> impl Strategy<Value = Option<Rect>> {
    prop::option::of((
        -100.0..700.0f64,
        -100.0..600.0f64,
        0.0..300.0f64,
        0.0..300.0f64,
    ))
    .prop_map(|o| o.map(|(x, y, w, h)| Rect::new(x, y, x + w, y + h).unwrap()))
}

fn scene_strategy() -> impl Strategy<Value = (Vec<Option<Rect>>, Vec<Option<Rect>>)> {
    (
        prop::collection::vec(rect_strategy(), 3),
        prop::collection::vec(rect_strategy(), 3),
    )
}

/// Typed expression generators, one per type, for one nesting level.
#[derive(Clone)]
struct Exprs {
    num: BoxedStrategy<String>,
    boolean: BoxedStrategy<String>,
    boxy: BoxedStrategy<String>,
    shape: BoxedStrategy<String>,
}

fn leaves() -> Exprs {
    let boxy = prop::sample::select(vec![
        "boxes[\"a\"]",
        "boxes['b']",
        "initial[\"c\"]",
        "workspace()",
        "point(3, 4)",
    ])
    .prop_map(str::to_string)
    .boxed();
    Exprs {
        num: prop_oneof![
            (-50.0..700.0f64).prop_map(|v| format!("{v:.1}")),
            Just("0".to_string()),
            Just("1e300".to_string()),
            Just("boxes['b'].width".to_string()),
            Just("initial['c'].y2".to_string()),
        ]
        .boxed(),
        boolean: prop::sample::select(vec!["True", "False"])
            .prop_map(str::to_string)
            .boxed(),
        shape: boxy.clone(),
        boxy,
    }
}

fn deeper(e: &Exprs) -> Exprs {
    let (n, b, x, s) = (
        e.num.clone(),
        e.boolean.clone(),
        e.boxy.clone(),
        e.shape.clone(),
    );
    let arith = prop::sample::select(vec!["+", "-", "*", "/"]);
    let cmp = prop::sample::select(vec!["<", "<=", ">", ">=", "==", "!="]);
    let attr = prop::sample::select(vec![
        "x1", "y1", "x2", "y2", "width", "height", "center.x", "center.y",
    ]);
    let adjust = prop::sample::select(vec![
        "shrink", "expand", "shift", "above", "below", "left_of", "right_of",
    ]);
    let set = prop::sample::select(vec!["|", "&", "-"]);
    Exprs {
        num: prop_oneof![
            n.clone(),
            (n.clone(), arith, n.clone()).prop_map(|(a, op, c)| format!("({a} {op} {c})")),
            (n.clone(), b.clone(), n.clone())
                .prop_map(|(a, c, d)| format!("({a} if {c} else {d})")),
            (x.clone(), attr).prop_map(|(x, a)| format!("{x}.{a}")),
            (n.clone(), n.clone()).prop_map(|(a, c)| format!("min({a}, {c})")),
            (n.clone(), n.clone()).prop_map(|(a, c)| format!("max({a}, {c}, 1)")),
            n.clone().prop_map(|a| format!("abs({a})")),
            n.clone().prop_map(|a| format!("-{a}")),
        ]
        .boxed(),
        boolean: prop_oneof![
            b.clone(),
            (n.clone(), cmp.clone(), n.clone()).prop_map(|(a, op, c)| format!("({a} {op} {c})")),
            (n.clone(), n.clone(), n.clone()).prop_map(|(a, c, d)| format!("({a} < {c} <= {d})")),
            (
                b.clone(),
                prop::sample::select(vec!["and", "or", "=="]),
                b.clone()
            )
                .prop_map(|(a, op, c)| format!("({a} {op} {c})")),
            b.clone().prop_map(|a| format!("(not {a})")),
            (s.clone(), n.clone(), n.clone())
                .prop_map(|(r, a, c)| format!("contains({r}, point({a}, {c}))")),
        ]
        .boxed(),
        boxy: prop_oneof![
            x.clone(),
            (adjust, x.clone(), n.clone(), n.clone())
                .prop_map(|(f, a, c, d)| format!("{f}({a}, {c}, {d})")),
            (n.clone(), n.clone(), n.clone(), n.clone())
                .prop_map(|(a, c, d, e)| format!("rect({a}, {c}, {d}, {e})")),
            (n.clone(), n.clone()).prop_map(|(a, c)| format!("point({a}, {c})")),
            (x.clone(), b.clone(), x.clone())
                .prop_map(|(a, c, d)| format!("({a} if {c} else {d})")),
            x.clone().prop_map(|a| format!("{a}.center")),
        ]
        .boxed(),
        shape: prop_oneof![
            s.clone(),
            x,
            (s.clone(), set, s.clone()).prop_map(|(a, op, c)| format!("({a} {op} {c})")),
            (s.clone(), s.clone()).prop_map(|(a, c)| format!("union({a}, {c})")),
            (s.clone(), b, s).prop_map(|(a, c, d)| format!("({a} if {c} else {d})")),
        ]
        .boxed(),
    }
}

/// Well-typed region expressions, up to four levels of nesting.
fn shape_strategy() -> BoxedStrategy<String> {
    let mut e = leaves();
    for _ in 0..4 {
        e = deeper(&e);
    }
    e.shape
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn any_bytes_compile_or_fail_with_a_position(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let src = String::from_utf8_lossy(&bytes);
        if let Err(e) = try_compile(&src) {
            assert_positioned(&src, &e);
        }
    }

    #[test]
    fn token_soup_compiles_or_fails(tokens in prop::collection::vec(prop::sample::select(TOKENS), 0..60)) {
        let src = tokens.concat();
        match try_compile(&src) {
            Ok(p) => check_evaluation(&p, &scene(&[None; 3], &[None; 3])),
            Err(e) => assert_positioned(&src, &e),
        }
    }

    #[test]
    fn expression_soup_in_a_function(tokens in prop::collection::vec(prop::sample::select(TOKENS), 0..40), boxes in scene_strategy()) {
        let src = format!("def satisfied(boxes):\n    v = boxes['b']\n    return {}\n", tokens.concat());
        match try_compile(&src) {
            Ok(p) => check_evaluation(&p, &scene(&boxes.0, &boxes.1)),
            Err(e) => assert_positioned(&src, &e),
        }
    }

    #[test]
    fn generated_programs_evaluate_safely(sat in shape_strategy(), unsat in shape_strategy(), with_unsat in any::<bool>(), boxes in scene_strategy()) {
        let mut src = format!("def satisfied(boxes):\n    return {sat}\n");
        if with_unsat {
            src += &format!("\ndef unsatisfied(boxes):\n    return {unsat}\n");
        }
        match try_compile(&src) {
            Ok(p) => check_evaluation(&p, &scene(&boxes.0, &boxes.1)),
            Err(e) => assert_positioned(&src, &e),
        }
    }
}

#[test]
fn generated_programs_do_compile_often_enough_to_matter() {
    // Guards the property above against testing only the error path.
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let strategy = shape_strategy();
    let mut compiled = 0;
    for _ in 0..300 {
        let expr = strategy.new_tree(&mut runner).unwrap().current();
        if try_compile(&format!("def satisfied(boxes):\n    return {expr}\n")).is_ok() {
            compiled += 1;
        }
    }
    assert!(compiled >= 150, "only {compiled} of 300 compiled");
}
