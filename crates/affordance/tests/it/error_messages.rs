//! Compile errors name the position and the fix, so the VLM pipeline can send them back
//! as a repair prompt.

use crate::common;

use common::{Fixture, IMAGE};
use t2reward_affordance::{
    CompileContext, CompileError, CompileErrorKind as Kind, ImageSize, LabelTable, ProgramLimits,
    check, compile,
};

fn error(src: &str) -> CompileError {
    let f = Fixture::new(&["red cube", "red bowl"]);
    match f.try_compile(src, "red cube") {
        Ok(_) => panic!("compiled:\n{src}"),
        Err(e) => e,
    }
}

/// Asserts kind, position and that the message contains every fragment.
#[track_caller]
fn assert_error(src: &str, kind: Kind, line: u32, column: u32, fragments: &[&str]) {
    let e = error(src);
    let shown = e.to_string();
    assert_eq!((e.kind, e.line, e.column), (kind, line, column), "{shown}");
    assert!(shown.starts_with(&format!("{line}:{column}: ")), "{shown}");
    for f in fragments {
        assert!(shown.contains(f), "missing {f:?} in: {shown}");
    }
}

fn body(lines: &str) -> String {
    format!("def satisfied(boxes):\n{lines}\n")
}

#[test]
fn typo_in_a_function_name_lists_the_functions() {
    assert_error(
        &body("    bowl = boxes[\"red bowl\"]\n    return shirnk(bowl, 5, 5)"),
        Kind::UnknownFunction,
        3,
        12,
        &[
            "unknown function `shirnk` (did you mean `shrink`?)",
            "shrink(b, dx, dy) -> box",
            "workspace() -> box",
            "contains(r, p) -> bool",
        ],
    );
}

#[test]
fn wrong_argument_count_shows_the_signature() {
    assert_error(
        &body("    return shrink(boxes[\"red bowl\"], 5)"),
        Kind::ArgumentCount,
        2,
        12,
        &["`shrink(b, dx, dy) -> box` takes exactly 3 arguments, found 2"],
    );
    assert_error(
        &body("    return rect(0, 0, 1, 1) if min(1) > 0 else workspace()"),
        Kind::ArgumentCount,
        2,
        32,
        &["at least 2"],
    );
    assert_error(
        &body("    return workspace(1)"),
        Kind::ArgumentCount,
        2,
        12,
        &["exactly 0 arguments, found 1"],
    );
}

#[test]
fn wrong_argument_type_names_the_argument() {
    assert_error(
        &body("    b = boxes[\"red bowl\"]\n    return shrink(b, b, 5)"),
        Kind::Type,
        3,
        22,
        &["argument 2 of `shrink(b, dx, dy) -> box` must be a number, found box"],
    );
    assert_error(
        &body("    return shrink(workspace() - boxes[\"red bowl\"], 1, 1)"),
        Kind::Type,
        2,
        19,
        &["argument 1", "must be a box (or a point), found region"],
    );
}

#[test]
fn unknown_label_lists_the_labels() {
    assert_error(
        &body("    return boxes[\"red block\"]"),
        Kind::UnknownLabel,
        2,
        18,
        &[
            "unknown label \"red block\": the",
            "the known labels are \"red cube\", \"red bowl\"",
        ],
    );
    assert_error(
        &body("    return initial['Red Bowl']"),
        Kind::UnknownLabel,
        2,
        20,
        &["\"Red Bowl\" (did you mean \"red bowl\"?)"],
    );
    assert_error(
        &body("    label = 1\n    return boxes[label]"),
        Kind::Type,
        3,
        18,
        &["string literal", "boxes[\"red cube\"]"],
    );
}

#[test]
fn missing_return_says_how_to_end_the_body() {
    assert_error(
        &body("    bowl = boxes[\"red bowl\"]"),
        Kind::MissingReturn,
        1,
        1,
        &["`satisfied` has no `return`", "return <region>"],
    );
    assert_error(
        &body("    return"),
        Kind::Syntax,
        2,
        5,
        &["`return` needs a value"],
    );
}

#[test]
fn loops_are_refused() {
    assert_error(
        &body("    for label in [\"red bowl\"]:\n        pass\n    return workspace()"),
        Kind::Unsupported,
        2,
        5,
        &["loops are not supported", "union(a, b, ...)"],
    );
    assert_error(
        &body("    while True:\n        x = 1\n    return workspace()"),
        Kind::Unsupported,
        2,
        5,
        &["loops"],
    );
}

#[test]
fn imports_are_refused() {
    assert_error(
        "import numpy as np\n\ndef satisfied(boxes):\n    return workspace()\n",
        Kind::Unsupported,
        1,
        1,
        &["imports are not supported", "shrink", "left_of"],
    );
    assert_error(
        &body("    from math import sqrt\n    return workspace()"),
        Kind::Unsupported,
        2,
        5,
        &["imports"],
    );
}

#[test]
fn other_python_gets_a_replacement() {
    let cases: &[(&str, Kind, u32, u32, &str)] = &[
        (
            "    if True:\n        return workspace()",
            Kind::Unsupported,
            2,
            5,
            "use a conditional expression",
        ),
        (
            "    return [boxes[\"red bowl\"]]",
            Kind::Unsupported,
            2,
            12,
            "union(a, b, ...)",
        ),
        (
            "    return workspace(), workspace()",
            Kind::Unsupported,
            2,
            23,
            "tuples",
        ),
        (
            "    return shrink(boxes[\"red bowl\"], dx=1, dy=2)",
            Kind::Unsupported,
            2,
            38,
            "keyword arguments",
        ),
        (
            "    return boxes[\"red bowl\"].shrink(1, 1)",
            Kind::Unsupported,
            2,
            30,
            "`shrink(b, dx, dy) -> box`",
        ),
        (
            "    x = 2 ** 3\n    return workspace()",
            Kind::Unsupported,
            2,
            11,
            "operator `**`",
        ),
        (
            "    x = 1\n    x += 1\n    return workspace()",
            Kind::Unsupported,
            3,
            7,
            "write `x = x + ...`",
        ),
        (
            "    return workspace() if None else workspace()",
            Kind::Unsupported,
            2,
            27,
            "`None`",
        ),
        (
            "    return lambda b: b",
            Kind::Unsupported,
            2,
            12,
            "`lambda`",
        ),
        (
            "    x = 1; return workspace()",
            Kind::Unsupported,
            2,
            10,
            "own line",
        ),
        (
            "    def helper(b):\n        return b\n    return workspace()",
            Kind::Unsupported,
            2,
            5,
            "nested functions",
        ),
        (
            "    return workspace() if 1 in 2 else workspace()",
            Kind::Unsupported,
            2,
            29,
            "contains(region, point)",
        ),
        (
            "    pass",
            Kind::Unsupported,
            2,
            5,
            "`pass` is not supported",
        ),
    ];
    for &(lines, kind, line, column, fragment) in cases {
        assert_error(&body(lines), kind, line, column, &[fragment]);
    }
}

#[test]
fn type_errors_explain_the_types() {
    let cases: &[(&str, u32, &str)] = &[
        (
            "    b = boxes[\"red bowl\"]\n    return b if b > 3 else b",
            3,
            "`>` compares two numbers, found box and number",
        ),
        (
            "    b = boxes[\"red bowl\"]\n    return b if b.width else b",
            3,
            "must be a bool",
        ),
        (
            "    b = boxes[\"red bowl\"]\n    return b if True else 3",
            3,
            "same type",
        ),
        (
            "    b = boxes[\"red bowl\"]\n    return b + b",
            3,
            "to join regions write `a | b`",
        ),
        ("    return 3", 2, "must return a region"),
        ("    return boxes", 2, "found the box table `boxes`"),
        (
            "    x = True | False\n    return workspace()",
            2,
            "for bools write `or`",
        ),
        ("    return workspace() - 3", 2, "found box and number"),
        ("    return -workspace()", 2, "unary `-` takes a number"),
        (
            "    return workspace() if not 3 else workspace()",
            2,
            "`not` takes a bool",
        ),
        (
            "    return workspace() if 1 < 2 and 3 else workspace()",
            2,
            "right operand of `and`",
        ),
        (
            "    return boxes[\"red bowl\"][\"red bowl\"]",
            2,
            "can be subscripted",
        ),
        (
            "    x = 1\n    return x(2)",
            3,
            "`x` is a number, not a function",
        ),
        ("    return shrink", 2, "is a function: call it"),
        (
            "    return workspace() if contains(workspace(), workspace()) else workspace()",
            2,
            "must be a point",
        ),
    ];
    for &(lines, line, fragment) in cases {
        let e = error(&body(lines));
        assert_eq!((e.kind, e.line), (Kind::Type, line), "{e}");
        assert!(
            e.to_string().contains(fragment),
            "missing {fragment:?} in: {e}"
        );
    }
}

#[test]
fn unknown_names_and_attributes() {
    assert_error(
        &body("    b = boxes[\"red bowl\"]\n    return shrink(bowl, 1, 1)"),
        Kind::UnknownName,
        3,
        19,
        &["unknown name `bowl`", "names assigned before this point: b"],
    );
    assert_error(
        &body("    return workspace() if true else workspace()"),
        Kind::UnknownName,
        2,
        27,
        &["write `True`"],
    );
    assert_error(
        &body("    return point(boxes[\"red bowl\"].cx, 1)"),
        Kind::UnknownAttribute,
        2,
        36,
        &[
            "no attribute `cx`",
            "x1, y1, x2, y2, width, height",
            "center",
        ],
    );
    assert_error(
        &body("    return point(point(1, 2).z, 1)"),
        Kind::UnknownAttribute,
        2,
        30,
        &["x and y"],
    );
    assert_error(
        &body("    return (workspace() | workspace()).x1"),
        Kind::UnknownAttribute,
        2,
        40,
        &["a region has no attribute"],
    );
}

#[test]
fn near_misses_get_a_suggestion() {
    let cases: &[(&str, &str)] = &[
        (
            "    return point(boxes['red bowl'].widht, 1)",
            "did you mean `width`?",
        ),
        (
            "    bowl = boxes['red bowl']\n    return bwol",
            "did you mean `bowl`?",
        ),
        ("    return boxe['red bowl']", "did you mean `boxes`?"),
        (
            "    return left_off(boxes['red bowl'], 1, 1)",
            "did you mean `left_of`?",
        ),
        ("    return boxes['red cub']", "did you mean \"red cube\"?"),
    ];
    for &(lines, fragment) in cases {
        let e = error(&body(lines));
        assert!(
            e.to_string().contains(fragment),
            "missing {fragment:?} in: {e}"
        );
    }
    assert!(
        !error(&body("    return grow(boxes['red bowl'])"))
            .message
            .contains("did you mean")
    );
}

#[test]
fn structure_errors() {
    assert_error(
        "",
        Kind::Structure,
        1,
        1,
        &["missing `def satisfied(boxes):`"],
    );
    assert_error(
        "def unsatisfied(boxes):\n    return workspace()\n",
        Kind::Structure,
        1,
        1,
        &["missing `def satisfied"],
    );
    assert_error(
        "def f(boxes):\n    return workspace()\n",
        Kind::Structure,
        1,
        5,
        &["unknown function name `f`"],
    );
    assert_error(
        "def satisfied(boxes):\n    return workspace()\ndef satisfied(boxes):\n    return workspace()\n",
        Kind::Structure,
        3,
        5,
        &["defined twice"],
    );
    assert_error(
        "def satisfied(b):\n    return workspace()\n",
        Kind::Structure,
        1,
        15,
        &["def satisfied(boxes):"],
    );
    assert_error(
        &body("    return workspace()\n    x = 1"),
        Kind::Structure,
        3,
        5,
        &["code after `return` never runs"],
    );
    assert_error(
        &body("    boxes = 1\n    return workspace()"),
        Kind::Structure,
        2,
        5,
        &["cannot be assigned"],
    );
    assert_error(
        &body("    return satisfied(boxes)"),
        Kind::Structure,
        2,
        12,
        &["cannot call itself"],
    );
    assert_error(
        &body("    workspace()\n    return workspace()"),
        Kind::Structure,
        2,
        5,
        &["not used"],
    );
    assert_error(
        "x = 1\n",
        Kind::Structure,
        1,
        1,
        &["expected `def satisfied(boxes):`"],
    );
}

#[test]
fn syntax_errors() {
    assert_error(
        &body("    return boxes[\"red bowl]"),
        Kind::Syntax,
        2,
        18,
        &["string literal is not closed"],
    );
    assert_error(
        &body("    return shrink(boxes[\"red bowl\"], 1, 1"),
        Kind::Syntax,
        3,
        1,
        &["`,` or `)`"],
    );
    assert_error(
        "def satisfied(boxes):\nreturn workspace()\n",
        Kind::Syntax,
        2,
        1,
        &["indented body", "4 spaces"],
    );
    assert_error(
        &body("    b = boxes[\"red bowl\"]\n      return b"),
        Kind::Syntax,
        3,
        7,
        &["inconsistent indentation: expected 4"],
    );
    assert_error(
        "```python\ndef satisfied(boxes):\n    return workspace()\n```\n",
        Kind::Syntax,
        1,
        1,
        &["code fences"],
    );
    assert_error(
        &body("    return workspace() $"),
        Kind::Syntax,
        2,
        24,
        &["unexpected character '$'"],
    );
    assert_error(
        &body("    return workspace() if 1 < 2"),
        Kind::Syntax,
        2,
        32,
        &["`else`"],
    );
    assert_error(
        &body("    return rect(1e999, 0, 1, 1)"),
        Kind::Syntax,
        2,
        17,
        &["number out of range"],
    );
    assert_error(
        "  def satisfied(boxes):\n    return workspace()\n",
        Kind::Syntax,
        1,
        3,
        &["unexpected indentation"],
    );
    assert_error(
        "def satisfied(boxes) -> Region:\n    return workspace()\n",
        Kind::Unsupported,
        1,
        22,
        &["annotations"],
    );
    // Columns count characters, not bytes.
    assert_error(
        &body("    return boxes[\"caf\u{e9}\"] $"),
        Kind::Syntax,
        2,
        26,
        &["'$'"],
    );
}

#[test]
fn context_errors() {
    let labels = LabelTable::new(["red cube"]).unwrap();
    let src = "def satisfied(boxes):\n    return workspace()\n";
    let e = compile(src, &CompileContext::new(&labels, "blue cube", IMAGE)).unwrap_err();
    assert_eq!((e.kind, e.line, e.column), (Kind::Context, 1, 1));
    assert!(
        e.message.contains("unknown target label \"blue cube\""),
        "{e}"
    );
    let e = compile(
        src,
        &CompileContext::new(&labels, "red cube", ImageSize::new(0, 480)),
    )
    .unwrap_err();
    assert_eq!(e.kind, Kind::Context);
    // `check` needs no target.
    assert!(check(src, &labels, IMAGE, &ProgramLimits::default()).is_ok());
    let e = check(
        &body("    return boxes['x']"),
        &labels,
        IMAGE,
        &ProgramLimits::default(),
    )
    .unwrap_err();
    assert_eq!(e.kind, Kind::UnknownLabel);
}

#[test]
fn kinds_have_stable_names() {
    assert_eq!(Kind::UnknownFunction.as_str(), "unknown_function");
    assert_eq!(Kind::Limit.as_str(), "limit");
}

#[test]
fn diagnose_reports_every_mistake_at_once_in_source_order() {
    use t2reward_affordance::diagnose;
    let labels = LabelTable::new(["red cube", "red bowl"]).unwrap();
    let context = CompileContext::new(&labels, "red cube", IMAGE);
    // Three Python-isms a VLM writes, one per line, and a sound line between them.
    let sloppy = "import numpy as np\n\
                  def satisfied(boxes):\n    \
                  bowl = boxes[\"red bowl\"]\n    \
                  for b in boxes:\n        \
                  pass\n    \
                  area += 1\n    \
                  return shrink(bowl, 5, 5)\n";
    let errors = diagnose(sloppy, &context);
    let found: Vec<(u32, u32, Kind)> = errors.iter().map(|e| (e.line, e.column, e.kind)).collect();
    assert_eq!(
        found,
        [
            (1, 1, Kind::Unsupported),
            (4, 5, Kind::Unsupported),
            (6, 10, Kind::Unsupported)
        ],
        "{errors:#?}"
    );
    assert!(
        errors[1].message.contains("loops are not supported"),
        "{}",
        errors[1]
    );
    // compile reports the first of them, as before.
    assert_eq!(compile(sloppy, &context).err(), Some(errors[0].clone()));

    // Past the syntax, each function's first mistake: both functions here.
    let two = "def satisfied(boxes):\n    return shirnk(boxes[\"red bowl\"], 5, 5)\n\n\
               def unsatisfied(boxes):\n    return boxes[\"blue bowl\"]\n";
    let errors = diagnose(two, &context);
    assert_eq!(
        errors.iter().map(|e| (e.line, e.kind)).collect::<Vec<_>>(),
        [(2, Kind::UnknownFunction), (5, Kind::UnknownLabel)],
        "{errors:#?}"
    );
    // An `unsatisfied` built on the failed `satisfied` adds nothing of its own.
    let built_on = "def satisfied(boxes):\n    return shirnk(boxes[\"red bowl\"], 5, 5)\n\n\
                    def unsatisfied(boxes):\n    return workspace() - satisfied(boxes)\n";
    assert_eq!(diagnose(built_on, &context).len(), 1);
    let sound = "def satisfied(boxes):\n    return boxes[\"red bowl\"]\n";
    assert!(diagnose(sound, &context).is_empty());
}
