//! Per-frame cost of the affordance programs: the four demo relations of the language
//! reference (inside, on top of, left of, opened), each a satisfied/unsatisfied pair,
//! evaluated together as one frame of a four-subgoal episode; and the costliest program
//! of `fixtures/costly.py`, whose time over its worst-case cost calibrates the server's
//! per-frame cost limit.

#![allow(clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use t2reward_affordance::{
    AffordanceProgram, CompileContext, ImageSize, LabelTable, Rect, SceneState, Scratch, compile,
};

const REFERENCE: &str = t2reward_affordance::LANGUAGE_REFERENCE;

/// The program marked `# example: NAME` in the reference.
fn example(name: &str) -> &'static str {
    let marker = format!("# example: {name}\n");
    let start = REFERENCE.find(&marker).expect("example in the reference");
    let body = &REFERENCE[start..];
    &body[..body.find("```").expect("end of the example")]
}

const LABELS: [&str; 6] = [
    "red cube",
    "red bowl",
    "yellow cube",
    "green cube",
    "drawer",
    "blue cube",
];

/// (example, target) for the four subgoals.
const SUBGOALS: [(&str, &str); 4] = [
    ("inside", "red cube"),
    ("on top of", "yellow cube"),
    ("left of", "blue cube"),
    ("opened", "drawer"),
];

fn rect(x1: f64, y1: f64, x2: f64, y2: f64) -> Rect {
    Rect::new(x1, y1, x2, y2).expect("valid box")
}

fn setup() -> (LabelTable, Vec<AffordanceProgram>, SceneState) {
    let labels = LabelTable::new(LABELS).expect("labels");
    let image = ImageSize::new(640, 480);
    let programs = SUBGOALS
        .iter()
        .map(|(name, target)| {
            let source = example(name).replace("green cube", "red cube");
            compile(&source, &CompileContext::new(&labels, target, image)).expect("compiles")
        })
        .collect();
    let mut scene = SceneState::for_labels(&labels);
    let boxes = [
        rect(300.0, 300.0, 330.0, 330.0),
        rect(280.0, 200.0, 360.0, 260.0),
        rect(300.0, 272.0, 330.0, 302.0),
        rect(420.0, 300.0, 440.0, 320.0),
        rect(200.0, 340.0, 400.0, 440.0),
        rect(270.0, 305.0, 290.0, 325.0),
    ];
    scene.begin_frame();
    for ((slot, _), b) in labels.iter().zip(boxes) {
        scene.observe(slot, b).expect("slot");
    }
    (labels, programs, scene)
}

fn bench_frame(c: &mut Criterion) {
    let (labels, programs, scene) = setup();
    let mut scratch = Scratch::for_programs(&programs);
    c.bench_function("frame/4 subgoals (8 regions)", |b| {
        b.iter(|| {
            for p in &programs {
                black_box(p.evaluate(black_box(&scene), &mut scratch));
            }
        })
    });
    for ((name, _), p) in SUBGOALS.iter().zip(&programs) {
        c.bench_function(&format!("subgoal/{name}"), |b| {
            b.iter(|| black_box(p.evaluate(black_box(&scene), &mut scratch)))
        });
    }
    let image = ImageSize::new(640, 480);
    let costly = compile(
        include_str!("../fixtures/costly.py"),
        &CompileContext::new(&labels, "red cube", image),
    )
    .expect("the costly fixture compiles");
    let mut costly_scratch = Scratch::for_programs(std::slice::from_ref(&costly));
    c.bench_function(
        &format!("subgoal/costly ({} operations)", costly.worst_case_cost()),
        |b| b.iter(|| black_box(costly.evaluate(black_box(&scene), &mut costly_scratch))),
    );
    c.bench_function("compile/inside", |b| {
        let source = example("inside");
        b.iter(|| {
            compile(
                black_box(source),
                &CompileContext::new(&labels, "red cube", image),
            )
        })
    });
}

criterion_group!(benches, bench_frame);
criterion_main!(benches);
