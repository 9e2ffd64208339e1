//! The answers of a good VLM for the scene the script describes.

use crate::script::Script;
use crate::stage::FakeStage;

/// What a model that understood the question would say. `broken_sent` remembers the
/// targets that already got their one broken `satisfied` program.
pub(crate) fn answer(
    script: &Script,
    broken_sent: &mut Vec<String>,
    stage: FakeStage,
    user: &str,
) -> String {
    match stage {
        FakeStage::Caption => "Let's identify all the objects present:\n- Robot Arm.\n- Gray Tray with a red, a green and a blue cube.\n- A red bowl and a green bowl.".to_owned(),
        FakeStage::ObjectList => format!(
            "The task-related objects are:\n```json\n{}\n```",
            serde_json::Value::from(script.objects.clone())
        ),
        FakeStage::Subgoals => script
            .subgoals
            .iter()
            .enumerate()
            .map(|(i, s)| format!("{}. {s}", i + 1))
            .collect::<Vec<_>>()
            .join("\n"),
        FakeStage::Status => {
            let subgoal = user.split("Subgoal: ").nth(1).unwrap_or("");
            if subgoal.contains("gray tray") {
                "Yes.".to_owned()
            } else {
                "No, because the cube is still on the gray tray.".to_owned()
            }
        }
        FakeStage::BatchedStatus => {
            let mut verdicts: Vec<&str> = user
                .lines()
                .filter(|l| l.trim_start().chars().next().is_some_and(|c| c.is_ascii_digit()))
                .map(|l| if l.contains("gray tray") { "Yes" } else { "No" })
                .collect();
            if let Some(count) = script.batched_answers {
                verdicts.resize(count, "No");
            }
            verdicts
                .iter()
                .enumerate()
                .map(|(i, verdict)| format!("{}. {verdict}", i + 1))
                .collect::<Vec<_>>()
                .join("\n")
        }
        FakeStage::Satisfied => {
            let reference = reference_of(user);
            let target = target_of(user);
            if script.sloppy_satisfied && !broken_sent.contains(&target) {
                broken_sent.push(target);
                return format!(
                    "```python\ndef satisfied(boxes):\n    r = boxes[\"{reference}\"]\n    for b in boxes:\n        pass\n    area += 1\n    import numpy as np\n    return shrink(r, 0.2 * r.width, 0.2 * r.height)\n```"
                );
            }
            if script.broken_satisfied && !broken_sent.contains(&target) {
                broken_sent.push(target);
                return format!(
                    "```python\ndef satisfied(boxes):\n    r = boxes[\"{reference}\"]\n    return shrnk(r, 0.2 * r.width, 0.2 * r.height)\n```"
                );
            }
            format!("Here is the program:\n```python\n{}\n```", satisfied_program(&reference))
        }
        FakeStage::Unsatisfied => {
            let reference = reference_of(user);
            format!(
                "```python\ndef unsatisfied(boxes):\n    r = boxes[\"{reference}\"]\n    return workspace() - shrink(r, 0.2 * r.width, 0.2 * r.height)\n```"
            )
        }
        FakeStage::Repair => {
            let reference = user
                .split("boxes[\"")
                .nth(1)
                .and_then(|rest| rest.split('"').next())
                .unwrap_or("");
            format!("```python\n{}\n```", satisfied_program(reference))
        }
        FakeStage::Recheck => serde_json::Value::from(script.recheck_finds.clone()).to_string(),
        FakeStage::Unknown => "I do not understand the question.".to_owned(),
    }
}

/// Babble: what [`Fault::Garbage`](crate::Fault::Garbage) answers.
pub const GARBAGE: &str = "I am a teapot. ";

pub(crate) fn garbage() -> String {
    GARBAGE.repeat(40)
}

/// The `satisfied` program the fake writes: the target inside the reference's middle.
pub fn satisfied_program(reference: &str) -> String {
    format!(
        "def satisfied(boxes):\n    r = boxes[\"{reference}\"]\n    return shrink(r, 0.2 * r.width, 0.2 * r.height)"
    )
}

fn reference_of(user: &str) -> String {
    user.lines()
        .find_map(|line| line.strip_prefix("Reference objects: "))
        .and_then(|rest| rest.split('"').nth(1))
        .unwrap_or("")
        .to_owned()
}

fn target_of(user: &str) -> String {
    user.lines()
        .find_map(|line| line.strip_prefix("Target object (the one whose centre is checked): "))
        .unwrap_or("")
        .trim_matches('"')
        .to_owned()
}
