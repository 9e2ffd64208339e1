//! The `t2reward relabel` command: read, relabel in parallel, write in order.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Args, ValueEnum};
use futures::StreamExt as _;
use indicatif::{ProgressBar, ProgressStyle};

use crate::config::{Config, FlagOverrides};
use crate::planners::Planners;
use crate::relabel::episode_run::{RunContext, relabel_line};
use crate::relabel::output::OutputFile;

#[derive(Debug, Clone, Args)]
pub struct RelabelArgs {
    /// Trajectories, JSON Lines, one episode per line (docs/relabel.md).
    #[arg(long, value_name = "FILE")]
    pub input: PathBuf,
    /// Where the rewards go, JSON Lines, one line per input line in input order.
    #[arg(long, value_name = "FILE")]
    pub output: PathBuf,
    /// Carry on an earlier run: keep the output's complete lines and relabel only the
    /// input lines it lacks.
    #[arg(long, conflicts_with = "overwrite")]
    pub resume: bool,
    /// Replace an existing output file.
    #[arg(long)]
    pub overwrite: bool,
    /// What a line that cannot be relabelled does: `fail` stops the run at it (exit
    /// 1, everything before it written); `skip` writes its error in its place and goes on.
    #[arg(long, value_enum, default_value = "fail")]
    pub on_error: OnError,
    /// Episodes relabelled at once (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Episodes whose filter settings give no seed use this plus their line number.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// TOML configuration: the planner (`[vlm]`), `[limits]` and `[filter]` defaults,
    /// as for `serve`.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnError {
    Fail,
    Skip,
}

/// Runs the command; the exit code is 0 when every line was relabelled (or skipped
/// with `--on-error skip`), 1 when a line or the files failed, 2 for bad arguments.
pub fn relabel(args: &RelabelArgs) -> ExitCode {
    let config = match Config::load(args.config.as_deref(), &FlagOverrides::default()) {
        Ok(config) => config,
        Err(error) => {
            eprintln!("t2reward relabel: {error}");
            return ExitCode::from(2);
        }
    };
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get))
        .max(1);
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(jobs)
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("t2reward relabel: cannot start the runtime: {error}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(args, &config, jobs)) {
        Ok(summary) => {
            eprintln!("{summary}");
            if summary.failed_at.is_some() {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(error) => {
            eprintln!("t2reward relabel: {error:#}");
            ExitCode::FAILURE
        }
    }
}

/// What a run did.
#[derive(Debug, Default)]
pub struct RelabelSummary {
    pub episodes: u64,
    pub frames: u64,
    /// Lines written with their error (`--on-error skip`).
    pub skipped: u64,
    /// Lines an earlier run had written (`--resume`).
    pub resumed: u64,
    /// The line that stopped the run (`--on-error fail`), with its error.
    pub failed_at: Option<(u64, String)>,
    pub seconds: f64,
}

impl std::fmt::Display for RelabelSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "relabelled {} episodes, {} frames in {:.2} s ({:.0} frames/s)",
            self.episodes,
            self.frames,
            self.seconds,
            self.frames as f64 / self.seconds.max(f64::MIN_POSITIVE)
        )?;
        if self.resumed > 0 {
            write!(f, "; {} lines kept from the earlier run", self.resumed)?;
        }
        if self.skipped > 0 {
            write!(
                f,
                "; {} lines skipped (their errors are in the output)",
                self.skipped
            )?;
        }
        if let Some((line, error)) = &self.failed_at {
            write!(
                f,
                "\nline {line}: {error}\nstopped there; the lines before it are written"
            )?;
        }
        Ok(())
    }
}

/// Lines of `path` worth relabelling: (line number from 1, text), blank lines left out.
fn input_lines(
    path: &Path,
) -> anyhow::Result<impl Iterator<Item = std::io::Result<(u64, String)>>> {
    let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    Ok(BufReader::new(file)
        .lines()
        .enumerate()
        .filter_map(|(i, line)| match line {
            Ok(text) if text.trim().is_empty() => None,
            Ok(text) => Some(Ok((i as u64 + 1, text))),
            Err(error) => Some(Err(error)),
        }))
}

pub async fn run(
    args: &RelabelArgs,
    config: &Config,
    jobs: usize,
) -> anyhow::Result<RelabelSummary> {
    let started = Instant::now();
    let context = Arc::new(RunContext {
        planners: Planners::new(&config.vlm).context("building the planner")?,
        limits: config.limits.clone(),
        filter_defaults: config.filter,
        setup_timeout: config.episodes.setup_timeout,
        base_seed: args.seed,
    });
    let (mut output, done) = if args.resume {
        OutputFile::resume(&args.output)?
    } else {
        (
            OutputFile::create(&args.output, args.overwrite)?,
            Default::default(),
        )
    };
    let total = input_lines(&args.input)?.count() as u64;
    let progress = ProgressBar::new(total).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} episodes  {msg}  {elapsed} (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress.enable_steady_tick(Duration::from_millis(250));
    let mut summary = RelabelSummary::default();
    let mut pending = Vec::new();
    for line in input_lines(&args.input)? {
        let (number, text) = line.with_context(|| format!("reading {}", args.input.display()))?;
        if done.contains(&number) {
            summary.resumed += 1;
            progress.inc(1);
        } else {
            pending.push((number, text));
        }
    }
    // Spawned so that episodes run on every worker; `buffered` hands them back in
    // input order, at most a few per worker ahead of the writer.
    let mut results = futures::stream::iter(pending)
        .map(|(number, text)| {
            let context = Arc::clone(&context);
            tokio::spawn(async move { relabel_line(&context, number, &text).await })
        })
        .buffered(2 * jobs);
    while let Some(result) = results.next().await {
        let line = result.context("an episode's task failed")?;
        if let Some(error) = &line.error {
            if args.on_error == OnError::Fail {
                summary.failed_at =
                    Some((line.line, format!("{} ({})", error.message, error.kind)));
                break;
            }
            summary.skipped += 1;
            progress.println(format!(
                "line {}: {} ({})",
                line.line, error.message, error.kind
            ));
        } else if let Some(episode) = &line.episode {
            summary.episodes += 1;
            summary.frames += episode.frames.len() as u64;
        }
        output.write(&line)?;
        progress.inc(1);
        let seconds = started.elapsed().as_secs_f64().max(f64::MIN_POSITIVE);
        progress.set_message(format!("{:.0} frames/s", summary.frames as f64 / seconds));
    }
    progress.finish_and_clear();
    output.finish()?;
    summary.seconds = started.elapsed().as_secs_f64();
    Ok(summary)
}
