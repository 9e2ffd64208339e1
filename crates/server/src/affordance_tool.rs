//! `t2reward affordance check|eval`: compile an affordance program against labels and
//! an image size, or evaluate it on given boxes, for people writing or debugging
//! programs. The same compiler and evaluator as the server's frame path.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Subcommand};
use t2reward_affordance::{
    CompileContext, ImageSize, LabelTable, Outcome, ProgramLimits, Rect, Region, SceneState,
    Scratch,
};

#[derive(Debug, Subcommand)]
pub enum AffordanceCommand {
    /// Compile a program; print "ok", or the error as line:column: message (exit 1).
    Check(CheckArgs),
    /// Evaluate a program on boxes from a JSON file; print both regions and d1/d0.
    Eval(EvalArgs),
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The program's source file.
    pub file: PathBuf,
    /// The plan's object labels, comma-separated: "red cube,red bowl".
    #[arg(long)]
    pub labels: String,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = image_size)]
    pub image: ImageSize,
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The program's source file.
    pub file: PathBuf,
    /// JSON object of this frame's boxes: {"red cube": [x1, y1, x2, y2], ...}.
    #[arg(long)]
    pub boxes: PathBuf,
    /// JSON object of the first frame's boxes (what `initial[...]` reads); default: the
    /// same as --boxes.
    #[arg(long)]
    pub initial: Option<PathBuf>,
    /// The subgoal's target label.
    #[arg(long)]
    pub target: String,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, default_value = "640x480", value_parser = image_size)]
    pub image: ImageSize,
}

fn image_size(text: &str) -> Result<ImageSize, String> {
    let parsed = text.split_once(['x', 'X']).and_then(|(w, h)| {
        Some(ImageSize::new(
            w.trim().parse().ok()?,
            h.trim().parse().ok()?,
        ))
    });
    match parsed {
        Some(size) if size.is_valid() => Ok(size),
        _ => Err(format!(
            "expected WIDTHxHEIGHT with both above 0, e.g. 640x480; got {text:?}"
        )),
    }
}

/// Runs the subcommand; messages go to stdout, failures to stderr.
pub fn run(command: AffordanceCommand) -> ExitCode {
    let result = match command {
        AffordanceCommand::Check(args) => check(&args),
        AffordanceCommand::Eval(args) => eval(&args),
    };
    match result {
        Ok(report) => {
            print!("{report}");
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("{message}");
            ExitCode::FAILURE
        }
    }
}

/// The file's text, read no further than the program size limit allows: a path such
/// as /dev/zero must not be read whole.
fn read(path: &Path) -> Result<String, String> {
    use std::io::Read as _;
    let max = ProgramLimits::default().max_source_bytes;
    let fail = |e: std::io::Error| format!("{}: {e}", path.display());
    let file = std::fs::File::open(path).map_err(fail)?;
    let mut bytes = Vec::new();
    // One byte past the limit tells "too long" from "exactly at the limit".
    file.take(max as u64 + 1)
        .read_to_end(&mut bytes)
        .map_err(fail)?;
    if bytes.len() > max {
        return Err(format!(
            "{}: longer than {max} bytes, the most a program or box file may have",
            path.display()
        ));
    }
    String::from_utf8(bytes).map_err(|e| format!("{}: not UTF-8 text: {e}", path.display()))
}

/// `Ok("ok\n")` or every compile error found, one per line, each prefixed with the
/// file name.
pub fn check(args: &CheckArgs) -> Result<String, String> {
    let source = read(&args.file)?;
    let labels = LabelTable::new(
        args.labels
            .split(',')
            .map(str::trim)
            .filter(|l| !l.is_empty()),
    )
    .map_err(|e| format!("--labels: {e}"))?;
    let first =
        t2reward_affordance::check(&source, &labels, args.image, &ProgramLimits::default()).err();
    let Some(first) = first else {
        return Ok("ok\n".to_owned());
    };
    // Every mistake, as a repair prompt gets them; they do not depend on the target.
    let all = labels
        .labels()
        .first()
        .map(|target| {
            let context = t2reward_affordance::CompileContext::new(&labels, target, args.image);
            t2reward_affordance::diagnose(&source, &context)
        })
        .filter(|all| !all.is_empty())
        .unwrap_or_else(|| vec![first]);
    Err(all
        .iter()
        .map(|e| format!("{}:{e}", args.file.display()))
        .collect::<Vec<_>>()
        .join("\n"))
}

fn read_boxes(path: &Path) -> Result<BTreeMap<String, Rect>, String> {
    let text = read(path)?;
    let raw: BTreeMap<String, [f64; 4]> = serde_json::from_str(&text).map_err(|e| {
        format!(
            "{}: expected {{\"label\": [x1, y1, x2, y2], ...}}: {e}",
            path.display()
        )
    })?;
    raw.into_iter()
        .map(|(label, [x1, y1, x2, y2])| {
            Rect::new(x1, y1, x2, y2)
                .map(|rect| (label.clone(), rect))
                .map_err(|e| format!("{}: {label:?}: {e}", path.display()))
        })
        .collect()
}

/// The regions and distances of the program on the given boxes.
pub fn eval(args: &EvalArgs) -> Result<String, String> {
    let source = read(&args.file)?;
    let boxes = read_boxes(&args.boxes)?;
    let initial = match &args.initial {
        Some(path) => read_boxes(path)?,
        None => boxes.clone(),
    };
    let mut names: Vec<&String> = boxes.keys().chain(initial.keys()).collect();
    names.sort();
    names.dedup();
    let labels = LabelTable::new(names.iter().map(|s| s.as_str())).map_err(|e| e.to_string())?;
    let context = CompileContext::new(&labels, &args.target, args.image);
    let program = t2reward_affordance::compile(&source, &context)
        .map_err(|e| format!("{}:{e}", args.file.display()))?;

    // Two frames: the first sets the initial boxes, the second the current ones.
    let mut scene = SceneState::for_labels(&labels);
    for frame in [&initial, &boxes] {
        scene.begin_frame();
        for (label, rect) in frame {
            if let Some(slot) = labels.slot(label) {
                let _ = scene.observe(slot, *rect);
            }
        }
    }
    let mut scratch = Scratch::for_program(&program);
    let evaluation = program.explain(&scene, &mut scratch);

    let mut out = String::new();
    match &evaluation.regions {
        Ok(pair) => {
            write_region(&mut out, "satisfied (f1)", &pair.satisfied);
            write_region(&mut out, "unsatisfied (f0)", &pair.unsatisfied);
        }
        Err(kind) => {
            let _ = writeln!(out, "regions: undefined ({}: {kind})", kind.as_str());
        }
    }
    if let Some(c) = evaluation.target_center {
        let _ = writeln!(
            out,
            "target {:?} centre ({:.1}, {:.1})",
            args.target, c.x, c.y
        );
    }
    let diagonal = args.image.diagonal();
    match evaluation.outcome {
        Outcome::Observed { d0, d1 } => {
            let _ = writeln!(
                out,
                "d1 = {d1:.6}  d0 = {d0:.6}  (in image diagonals of {diagonal:.1} px: d1 = {:.1} px, d0 = {:.1} px)",
                d1 * diagonal,
                d0 * diagonal
            );
        }
        Outcome::NotObserved => {
            let _ = writeln!(out, "not observed: {:?} has no box in --boxes", args.target);
        }
        Outcome::Undefined(kind) => {
            let _ = writeln!(out, "undefined: {} ({kind})", kind.as_str());
        }
    }
    Ok(out)
}

fn write_region(out: &mut String, name: &str, region: &Region) {
    let rects = region.rects();
    let _ = writeln!(
        out,
        "{name}: {} rectangle{}",
        rects.len(),
        if rects.len() == 1 { "" } else { "s" }
    );
    for r in rects {
        let _ = writeln!(
            out,
            "  [{:.1}, {:.1}, {:.1}, {:.1}]",
            r.x1(),
            r.y1(),
            r.x2(),
            r.y2()
        );
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;

    fn file(dir: &Path, name: &str, text: &str) -> PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    fn temp_dir(name: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("t2reward-affordance-tool-{name}-"))
            .tempdir()
            .unwrap()
    }

    const INSIDE: &str = "def satisfied(boxes):\n    bowl = boxes[\"red bowl\"]\n    return shrink(bowl, 0.2 * bowl.width, 0.2 * bowl.height)\n";

    #[test]
    fn check_says_ok_or_where_the_error_is() {
        let dir = temp_dir("check");
        let dir = dir.path();
        let good = file(dir, "good.py", INSIDE);
        let args = CheckArgs {
            file: good,
            labels: "red cube, red bowl".into(),
            image: ImageSize::new(640, 480),
        };
        assert_eq!(check(&args).unwrap(), "ok\n");

        let bad = file(dir, "bad.py", &INSIDE.replace("red bowl", "blue bowl"));
        let args = CheckArgs {
            file: bad.clone(),
            labels: "red cube,red bowl".into(),
            image: ImageSize::new(640, 480),
        };
        let error = check(&args).unwrap_err();
        assert!(
            error.starts_with(&format!("{}:2:", bad.display())),
            "{error}"
        );
        assert!(error.contains("\"blue bowl\""), "{error}");

        // Two mistakes on two lines: a loop, and an augmented assignment.
        let sloppy = file(
            dir,
            "sloppy.py",
            "def satisfied(boxes):\n    for b in boxes:\n        pass\n    \
             return boxes[\"red bowl\"]\n\ndef unsatisfied(boxes):\n    \
             n += 1\n    return workspace()\n",
        );
        let args = CheckArgs {
            file: sloppy.clone(),
            ..args
        };
        let error = check(&args).unwrap_err();
        assert_eq!(
            error.lines().count(),
            2,
            "every mistake, one per line: {error}"
        );
        assert!(
            error
                .lines()
                .all(|l| l.starts_with(&format!("{}:", sloppy.display()))),
            "{error}"
        );
    }

    #[test]
    fn an_endless_file_is_read_only_up_to_the_program_limit() {
        let args = CheckArgs {
            file: PathBuf::from("/dev/zero"),
            labels: "red cube".into(),
            image: ImageSize::new(640, 480),
        };
        let error = check(&args).unwrap_err();
        assert!(
            error.starts_with("/dev/zero: longer than 16384 bytes"),
            "{error}"
        );
    }

    #[test]
    fn eval_prints_regions_and_distances() {
        let dir = temp_dir("eval");
        let dir = dir.path();
        let program = file(dir, "inside.py", INSIDE);
        let boxes = file(
            dir,
            "boxes.json",
            r#"{"red cube": [440, 280, 460, 300], "red bowl": [400, 250, 500, 330]}"#,
        );
        let args = EvalArgs {
            file: program,
            boxes,
            initial: None,
            target: "red cube".into(),
            image: ImageSize::new(640, 480),
        };
        let out = eval(&args).unwrap();
        assert!(
            out.contains("satisfied (f1): 1 rectangle\n  [420.0, 266.0, 480.0, 314.0]"),
            "{out}"
        );
        assert!(
            out.contains("target \"red cube\" centre (450.0, 290.0)"),
            "{out}"
        );
        assert!(out.contains("d1 = 0.000000"), "{out}");
        // The centre is 24 px from the inner box's top and bottom edges, 30 px from its
        // sides: the nearest point outside it is 24 px away.
        assert!(out.contains("d0 = 0.030000"), "{out}");
    }

    #[test]
    fn image_sizes_parse() {
        assert_eq!(image_size("640x480").unwrap(), ImageSize::new(640, 480));
        assert!(image_size("640").is_err());
        assert!(image_size("0x480").is_err());
    }
}
