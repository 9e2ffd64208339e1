//! Shared fixtures: a 640 x 480 image (diagonal 800 px) and a scene built from boxes.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use t2reward_affordance::{
    AffordanceProgram, CompileContext, CompileError, Evaluation, ImageSize, LabelTable, Outcome,
    ProgramLimits, Rect, Region, SceneState, Scratch, compile,
};

pub const IMAGE: ImageSize = ImageSize::new(640, 480);
pub const DIAGONAL: f64 = 800.0;

pub fn rect(x1: f64, y1: f64, x2: f64, y2: f64) -> Rect {
    Rect::new(x1, y1, x2, y2).unwrap()
}

/// A box of `w` x `h` centred on `(cx, cy)`.
pub fn centred(cx: f64, cy: f64, w: f64, h: f64) -> Rect {
    rect(cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0)
}

pub struct Fixture {
    pub labels: LabelTable,
    pub scene: SceneState,
    pub scratch: Scratch,
    pub limits: ProgramLimits,
}

impl Fixture {
    pub fn new(labels: &[&str]) -> Self {
        let labels = LabelTable::new(labels.iter().copied()).unwrap();
        let scene = SceneState::for_labels(&labels);
        Self {
            labels,
            scene,
            scratch: Scratch::new(),
            limits: ProgramLimits::default(),
        }
    }

    /// The labels of the demo scenes used across the tests.
    pub fn demo() -> Self {
        Self::new(&[
            "red cube",
            "red bowl",
            "green cube",
            "blue cube",
            "gray tray",
            "drawer",
            "yellow cube",
        ])
    }

    /// Starts a frame and observes `boxes`.
    pub fn frame(&mut self, boxes: &[(&str, Rect)]) {
        self.scene.begin_frame();
        for (label, r) in boxes {
            let slot = self.labels.slot(label).expect("label in the fixture");
            self.scene.observe(slot, *r).unwrap();
        }
    }

    pub fn try_compile(&self, src: &str, target: &str) -> Result<AffordanceProgram, CompileError> {
        compile(
            src,
            &CompileContext::new(&self.labels, target, IMAGE).with_limits(self.limits),
        )
    }

    pub fn compile(&self, src: &str, target: &str) -> AffordanceProgram {
        match self.try_compile(src, target) {
            Ok(p) => p,
            Err(e) => panic!("does not compile: {e}\n{src}"),
        }
    }

    pub fn eval(&mut self, p: &AffordanceProgram) -> Outcome {
        p.evaluate(&self.scene, &mut self.scratch)
    }

    pub fn explain(&mut self, p: &AffordanceProgram) -> Evaluation {
        p.explain(&self.scene, &mut self.scratch)
    }

    /// The satisfied region of a `satisfied` body (indented lines) evaluated now.
    pub fn region_of(&mut self, body: &str) -> Region {
        let src = format!("def satisfied(boxes):\n{body}\n");
        let p = self.compile(&src, "red cube");
        match self.explain(&p).regions {
            Ok(pair) => pair.satisfied,
            Err(kind) => panic!("undefined ({kind}) for\n{src}"),
        }
    }

    /// `(d0, d1)` in pixels.
    pub fn distances_px(&mut self, p: &AffordanceProgram) -> (f64, f64) {
        match self.eval(p) {
            Outcome::Observed { d0, d1 } => (d0 * DIAGONAL, d1 * DIAGONAL),
            other => panic!("expected an observed outcome, got {other:?}"),
        }
    }
}

/// Compares within a rounding tolerance.
pub fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9 * (1.0 + a.abs().max(b.abs()))
}
