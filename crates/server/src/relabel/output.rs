//! The output file: one line per input line, in input order, each flushed as it is
//! written, so a run that stops loses nothing written, and a later run can resume
//! after the last complete line.

use std::collections::HashSet;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Seek, SeekFrom, Write};
use std::path::Path;

use anyhow::Context;

use crate::relabel::format::RelabelledLine;

#[derive(Debug)]
pub struct OutputFile {
    writer: BufWriter<File>,
}

impl OutputFile {
    /// A new output file; an existing one is an error unless `overwrite`.
    pub fn create(path: &Path, overwrite: bool) -> anyhow::Result<Self> {
        let mut options = OpenOptions::new();
        options.write(true);
        if overwrite {
            options.create(true).truncate(true);
        } else {
            options.create_new(true);
        }
        let file = options.open(path).with_context(|| {
            if path.exists() && !overwrite {
                format!(
                    "{} exists: pass --resume to carry on after its last complete line, or \
                     --overwrite to start over",
                    path.display()
                )
            } else {
                format!("creating {}", path.display())
            }
        })?;
        Ok(Self {
            writer: BufWriter::new(file),
        })
    }

    /// Opens an earlier run's output to carry on: the input lines it already holds, and
    /// the file cut back to its last complete line (a line cut short by a crash goes).
    pub fn resume(path: &Path) -> anyhow::Result<(Self, HashSet<u64>)> {
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .with_context(|| format!("opening {} to resume", path.display()))?;
        let mut done = HashSet::new();
        let mut complete = 0u64;
        let mut reader = BufReader::new(&mut file);
        let mut text = String::new();
        loop {
            text.clear();
            let read = reader
                .read_line(&mut text)
                .with_context(|| format!("reading {}", path.display()))?;
            if read == 0 || !text.ends_with('\n') {
                break;
            }
            match serde_json::from_str::<RelabelledLine>(&text) {
                Ok(line) => {
                    done.insert(line.line);
                    complete += read as u64;
                }
                // A complete line that does not parse was not written by this tool.
                Err(error) => anyhow::bail!(
                    "{} is not a relabel output: {error} after {complete} bytes",
                    path.display()
                ),
            }
        }
        drop(reader);
        file.set_len(complete)?;
        file.seek(SeekFrom::End(0))?;
        Ok((
            Self {
                writer: BufWriter::new(file),
            },
            done,
        ))
    }

    /// Writes one line and hands it to the OS.
    pub fn write(&mut self, line: &RelabelledLine) -> anyhow::Result<()> {
        serde_json::to_writer(&mut self.writer, line)?;
        self.writer.write_all(b"\n")?;
        self.writer.flush()?;
        Ok(())
    }

    /// Flushes and syncs to the disk.
    pub fn finish(mut self) -> anyhow::Result<()> {
        self.writer.flush()?;
        self.writer.get_ref().sync_all()?;
        Ok(())
    }
}
