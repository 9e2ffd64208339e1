//! The language reference (`language-reference.md`, which the VLM prompt includes)
//! stays true to the implementation: its examples compile, it documents every built-in,
//! and its limits are the defaults.

use crate::common;

use common::Fixture;
use t2reward_affordance::{ProgramLimits, builtin_signatures};

pub fn reference() -> String {
    t2reward_affordance::LANGUAGE_REFERENCE.to_owned()
}

/// The ```python blocks of the reference.
fn python_blocks(doc: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in doc.lines() {
        match (&mut current, line.trim_end()) {
            (None, "```python") => current = Some(String::new()),
            (Some(_), "```") => blocks.extend(current.take()),
            (Some(block), _) => {
                block.push_str(line);
                block.push('\n');
            }
            (None, _) => {}
        }
    }
    blocks
}

#[test]
fn every_python_block_compiles() {
    let doc = reference();
    let blocks = python_blocks(&doc);
    assert!(blocks.len() >= 6, "found {} blocks", blocks.len());
    let f = Fixture::demo();
    for block in &blocks {
        f.compile(block, "red cube");
    }
}

#[test]
fn every_builtin_is_documented_with_its_signature() {
    let doc = reference();
    let mut count = 0;
    for sig in builtin_signatures() {
        assert!(
            doc.contains(&format!("| `{sig}` |")),
            "{sig} is not in the reference"
        );
        count += 1;
    }
    assert_eq!(count, 15);
}

#[test]
fn the_compact_reference_names_every_builtin_and_its_example_compiles() {
    let doc = t2reward_affordance::LANGUAGE_REFERENCE_COMPACT;
    for sig in builtin_signatures() {
        let call = sig.split(" ->").next().unwrap();
        assert!(
            doc.contains(&format!("`{call}`")),
            "{call} is not in the compact reference"
        );
    }
    let blocks = python_blocks(doc);
    assert_eq!(blocks.len(), 1);
    Fixture::demo().compile(&blocks[0], "red cube");
    assert!(
        doc.len() * 5 < reference().len(),
        "compact: {} bytes",
        doc.len()
    );
}

#[test]
fn documented_limits_are_the_defaults() {
    let doc = reference();
    let l = ProgramLimits::default();
    for (name, value) in [
        ("max_source_bytes", l.max_source_bytes),
        ("max_depth", l.max_depth),
        ("max_nodes", l.max_nodes),
        ("max_region_rects", l.max_region_rects),
        ("max_evaluation_rects", l.max_evaluation_rects),
    ] {
        assert!(
            doc.contains(&format!("| `{name}` | {value} |")),
            "{name} = {value}"
        );
    }
}
