//! `t2reward relabel`, the real binary on JSON Lines files: the rewards a recorded
//! trajectory gets offline are the ones it gets streamed, runs are deterministic, bad
//! lines stop the run or are skipped, and a run cut short resumes.

use std::path::Path;
use std::process::Command;

use serde_json::{Value, json};
use t2reward_proto::v1 as pb;

use crate::common;

const BINARY: &str = env!("CARGO_BIN_EXE_t2reward");

fn detection_json(d: &pb::Detection) -> Value {
    let b = d.r#box.unwrap();
    json!({"label": d.label, "box": [b.x1, b.y1, b.x2, b.y2], "score": d.score})
}

/// The inside episode of the server tests, with `frames` of the moving cube, as a line.
fn episode_line(id: &str, seed: Option<u64>, frames: u64) -> Value {
    let open = common::inside_episode(0);
    let plan = open.plan.unwrap();
    let mut line = json!({
        "id": id,
        "task": open.task,
        "image_size": {"width": 640, "height": 480},
        "plan": {
            "objects": plan.objects,
            "subgoals": plan.subgoals.iter().map(|s| json!({
                "text": s.text, "target": s.target, "references": s.references
            })).collect::<Vec<_>>(),
            "initial_status": plan.initial_status,
            "affordances": plan.affordances,
        },
        "initial_detections": open.initial_detections.iter().map(detection_json).collect::<Vec<_>>(),
        "frames": (0..frames).map(|i| {
            let f = common::moving_frame(i);
            json!({"index": f.index, "decision": f.decision,
                   "detections": f.detections.iter().map(detection_json).collect::<Vec<_>>()})
        }).collect::<Vec<_>>(),
    });
    if let Some(seed) = seed {
        line["filter"] = json!({"seed": seed});
    }
    line
}

fn write_lines(path: &Path, lines: &[String]) {
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

fn relabel(input: &Path, output: &Path, flags: &[&str]) -> std::process::Output {
    Command::new(BINARY)
        .arg("relabel")
        .arg("--input")
        .arg(input)
        .arg("--output")
        .arg(output)
        .args(flags)
        .output()
        .unwrap()
}

fn output_lines(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[tokio::test]
async fn offline_rewards_are_the_streamed_ones() {
    let dir = tempdir("same");
    let (input, output) = (dir.path().join("in.jsonl"), dir.path().join("out.jsonl"));
    write_lines(&input, &[episode_line("a", Some(11), 60).to_string()]);
    let run = relabel(&input, &output, &[]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );

    let server = common::start().await;
    let mut client = common::client(&server).await;
    let opened = common::open(&mut client, common::inside_episode(11)).await;
    let streamed = common::stream_all(
        &mut client,
        common::moving_frame_requests(&opened.episode_id, 60),
    )
    .await;

    let lines = output_lines(&output);
    assert_eq!(lines.len(), 1);
    let episode = &lines[0]["episode"];
    assert_eq!(lines[0]["id"], "a");
    assert_eq!(episode["seed"], 11);
    let frames = episode["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 60, "h_hat after every frame");
    let decisions: Vec<&Value> = frames
        .iter()
        .filter(|f| f.get("reward").is_some())
        .collect();
    assert_eq!(decisions.len(), streamed.len());
    for (offline, online) in decisions.iter().zip(&streamed) {
        assert_eq!(offline["index"], online.frame_index);
        assert_eq!(
            offline["reward"].as_f64().unwrap(),
            online.reward,
            "bit for bit"
        );
        assert_eq!(offline["h_hat"][0].as_f64().unwrap(), online.h_hat[0]);
    }
    server.shutdown().await;
}

#[test]
fn runs_are_deterministic_whatever_the_parallelism() {
    let dir = tempdir("deterministic");
    let input = dir.path().join("in.jsonl");
    // No seed given: each line's comes from --seed and its line number.
    let lines: Vec<String> = (0..6)
        .map(|i| episode_line(&format!("e{i}"), None, 30).to_string())
        .collect();
    write_lines(&input, &lines);
    let one = dir.path().join("one.jsonl");
    let two = dir.path().join("two.jsonl");
    for (out, jobs) in [(&one, "1"), (&two, "2")] {
        let run = relabel(&input, out, &["--jobs", jobs, "--seed", "100"]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    assert_eq!(std::fs::read(&one).unwrap(), std::fs::read(&two).unwrap());
    let seeds: Vec<u64> = output_lines(&one)
        .iter()
        .map(|l| l["episode"]["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds, [101, 102, 103, 104, 105, 106]);
}

#[test]
fn a_bad_line_stops_the_run_or_is_skipped_with_its_line_number() {
    let dir = tempdir("bad");
    let input = dir.path().join("in.jsonl");
    let mut swapped = episode_line("swapped", Some(1), 10);
    swapped["frames"][3]["detections"][0]["box"] = json!([5, 5, 1, 1]);
    write_lines(
        &input,
        &[
            episode_line("good", Some(1), 10).to_string(),
            swapped.to_string(),
            "{not json".into(),
            episode_line("after", Some(1), 10).to_string(),
        ],
    );
    let failed = dir.path().join("failed.jsonl");
    let run = relabel(&input, &failed, &[]);
    assert_eq!(run.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("line 2: frame 3: detections[0].box"),
        "{stderr}"
    );
    let written = output_lines(&failed);
    assert_eq!(written.len(), 1, "only the lines before the bad one");
    assert_eq!(written[0]["id"], "good");

    let skipped = dir.path().join("skipped.jsonl");
    let run = relabel(&input, &skipped, &["--on-error", "skip"]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let written = output_lines(&skipped);
    let kinds: Vec<(u64, &str)> = written
        .iter()
        .map(|l| {
            let kind = l["error"]["kind"].as_str().unwrap_or("ok");
            (l["line"].as_u64().unwrap(), kind)
        })
        .collect();
    assert_eq!(
        kinds,
        [
            (1, "ok"),
            (2, "invalid_frame"),
            (3, "unreadable_line"),
            (4, "ok")
        ]
    );

    // An existing output is neither overwritten nor appended to unless asked.
    let run = relabel(&input, &skipped, &["--on-error", "skip"]);
    assert_eq!(run.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&run.stderr).contains("--resume"),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

#[test]
fn a_run_cut_short_resumes_after_its_last_complete_line() {
    let dir = tempdir("resume");
    let input = dir.path().join("in.jsonl");
    let lines: Vec<String> = (0..4)
        .map(|i| episode_line(&format!("e{i}"), Some(i), 20).to_string())
        .collect();
    write_lines(&input, &lines);
    let full = dir.path().join("full.jsonl");
    assert!(relabel(&input, &full, &[]).status.success());
    let whole = std::fs::read_to_string(&full).unwrap();

    // As a crash would leave it: two lines, then half of the third.
    let cut = dir.path().join("cut.jsonl");
    let ends: Vec<usize> = whole.match_indices('\n').map(|(i, _)| i + 1).collect();
    std::fs::write(&cut, &whole[..ends[1] + (ends[2] - ends[1]) / 2]).unwrap();
    let run = relabel(&input, &cut, &["--resume"]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        String::from_utf8_lossy(&run.stderr).contains("2 lines kept"),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert_eq!(std::fs::read_to_string(&cut).unwrap(), whole);
}

/// A fresh directory for one test's files, removed when the test ends (also when it
/// fails).
fn tempdir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("t2reward-relabel-{name}-"))
        .tempdir()
        .unwrap()
}
