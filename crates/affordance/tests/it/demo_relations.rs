//! The reference's programs for the four demo relations (inside, on top of, left of,
//! opened), evaluated on hand-made boxes of the 640 x 480 demo image.

use crate::common;

use common::{Fixture, centred, close, rect};
use t2reward_affordance::{AffordanceProgram, Outcome};

/// The program marked `# example: NAME` in the reference.
fn example(name: &str) -> String {
    let doc = t2reward_affordance::LANGUAGE_REFERENCE;
    let marker = format!("# example: {name}\n");
    let start = doc
        .find(&marker)
        .unwrap_or_else(|| panic!("no example {name}"));
    let body = &doc[start..];
    body[..body.find("```").unwrap()].to_string()
}

fn program(f: &Fixture, name: &str, target: &str) -> AffordanceProgram {
    f.compile(&example(name), target)
}

/// Asserts the subgoal holds: the target is in the satisfied region only.
fn holds(f: &mut Fixture, p: &AffordanceProgram) -> f64 {
    let (d0, d1) = f.distances_px(p);
    assert_eq!(d1, 0.0, "d1 should be 0 (d0 = {d0})");
    assert!(d0 > 0.0, "d0 should be positive");
    d0
}

/// Asserts the subgoal does not hold: the target is in the unsatisfied region only.
fn fails(f: &mut Fixture, p: &AffordanceProgram) -> f64 {
    let (d0, d1) = f.distances_px(p);
    assert_eq!(d0, 0.0, "d0 should be 0 (d1 = {d1})");
    assert!(d1 > 0.0, "d1 should be positive");
    d1
}

#[test]
fn inside_the_bowl() {
    let mut f = Fixture::demo();
    let p = program(&f, "inside", "red cube");
    let bowl = rect(280.0, 200.0, 360.0, 260.0);
    // In the middle of the bowl: 18 px from the inner region's top edge.
    f.frame(&[
        ("red bowl", bowl),
        ("red cube", centred(320.0, 230.0, 20.0, 20.0)),
    ]);
    assert!(close(holds(&mut f, &p), 18.0));
    // On the rim: in the bowl's box, outside its inner part.
    f.frame(&[
        ("red bowl", bowl),
        ("red cube", centred(285.0, 230.0, 20.0, 20.0)),
    ]);
    assert!(close(fails(&mut f, &p), 11.0));
    // On the table, far away.
    f.frame(&[
        ("red bowl", bowl),
        ("red cube", centred(100.0, 400.0, 20.0, 20.0)),
    ]);
    fails(&mut f, &p);
    // The bowl moved under the cube; the last bowl box is used while it is hidden.
    f.frame(&[
        ("red bowl", rect(60.0, 370.0, 140.0, 430.0)),
        ("red cube", centred(100.0, 400.0, 20.0, 20.0)),
    ]);
    holds(&mut f, &p);
    f.frame(&[("red cube", centred(100.0, 400.0, 20.0, 20.0))]);
    holds(&mut f, &p);
}

#[test]
fn on_a_flat_tray_is_inside_its_box() {
    let mut f = Fixture::demo();
    let p = f.compile(
        &example("inside").replace("red bowl", "gray tray"),
        "blue cube",
    );
    let tray = rect(100.0, 300.0, 260.0, 420.0);
    f.frame(&[
        ("gray tray", tray),
        ("blue cube", centred(170.0, 350.0, 20.0, 20.0)),
    ]);
    holds(&mut f, &p);
    f.frame(&[
        ("gray tray", tray),
        ("blue cube", centred(400.0, 350.0, 20.0, 20.0)),
    ]);
    fails(&mut f, &p);
}

#[test]
fn on_top_of_a_cube() {
    let mut f = Fixture::demo();
    let p = program(&f, "on top of", "yellow cube");
    assert!(!p.defines_unsatisfied());
    let base = rect(300.0, 300.0, 330.0, 330.0);
    // Stacked: seen from the front and above, the top cube overlaps the base's top.
    f.frame(&[
        ("red cube", base),
        ("yellow cube", rect(300.0, 272.0, 330.0, 302.0)),
    ]);
    holds(&mut f, &p);
    // Stacked but shifted sideways by a few pixels still counts.
    f.frame(&[
        ("red cube", base),
        ("yellow cube", rect(305.0, 272.0, 335.0, 302.0)),
    ]);
    holds(&mut f, &p);
    // Beside the base on the table.
    f.frame(&[
        ("red cube", base),
        ("yellow cube", rect(340.0, 300.0, 370.0, 330.0)),
    ]);
    fails(&mut f, &p);
    // Far above it, not touching.
    f.frame(&[
        ("red cube", base),
        ("yellow cube", rect(300.0, 150.0, 330.0, 180.0)),
    ]);
    fails(&mut f, &p);
}

#[test]
fn left_of_on_a_line() {
    let mut f = Fixture::demo();
    let p = program(&f, "left of", "red cube");
    let green = rect(320.0, 240.0, 340.0, 260.0);
    // Touching its left side, level with it.
    f.frame(&[
        ("green cube", green),
        ("red cube", centred(308.0, 250.0, 20.0, 20.0)),
    ]);
    holds(&mut f, &p);
    // One cube width of gap.
    f.frame(&[
        ("green cube", green),
        ("red cube", centred(290.0, 250.0, 20.0, 20.0)),
    ]);
    holds(&mut f, &p);
    // On the right.
    f.frame(&[
        ("green cube", green),
        ("red cube", centred(355.0, 250.0, 20.0, 20.0)),
    ]);
    fails(&mut f, &p);
    // Left but far away: 200 - 285 = 85 px short of the band.
    f.frame(&[
        ("green cube", green),
        ("red cube", centred(200.0, 250.0, 20.0, 20.0)),
    ]);
    assert!(close(fails(&mut f, &p), 85.0));
    // Left but not on the line.
    f.frame(&[
        ("green cube", green),
        ("red cube", centred(308.0, 200.0, 20.0, 20.0)),
    ]);
    assert!(close(fails(&mut f, &p), 45.0));
}

#[test]
fn drawer_opened() {
    let mut f = Fixture::demo();
    let p = program(&f, "opened", "drawer");
    // Closed where it started: 15 px from the edge of the "still closed" box.
    f.frame(&[("drawer", rect(200.0, 300.0, 400.0, 400.0))]);
    assert!(close(fails(&mut f, &p), 15.0));
    // Pulled out towards the camera: its box moved down 40 px.
    f.frame(&[("drawer", rect(200.0, 340.0, 400.0, 440.0))]);
    assert!(close(holds(&mut f, &p), 25.0));
    // Pushed back in.
    f.frame(&[("drawer", rect(200.0, 305.0, 400.0, 405.0))]);
    fails(&mut f, &p);
    // Not visible in this frame.
    f.frame(&[]);
    assert_eq!(f.eval(&p), Outcome::NotObserved);
}

#[test]
fn cubes_inside_the_open_drawer() {
    let mut f = Fixture::demo();
    let p = f.compile(
        &example("inside").replace("red bowl", "drawer"),
        "blue cube",
    );
    f.frame(&[
        ("drawer", rect(200.0, 340.0, 400.0, 440.0)),
        ("blue cube", centred(300.0, 390.0, 20.0, 20.0)),
    ]);
    holds(&mut f, &p);
    f.frame(&[
        ("drawer", rect(200.0, 340.0, 400.0, 440.0)),
        ("blue cube", centred(500.0, 100.0, 20.0, 20.0)),
    ]);
    fails(&mut f, &p);
}
