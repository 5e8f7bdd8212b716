//! `bbr replay FILE.mcap`: runs the estimator and the controller again on a
//! daemon log's sensor data and says whether the commands come out
//! identical (they must, for the same build and config).
//!
//! Exit status: 0 identical (and the whole file read: every count the file
//! carries matches what was read), 1 not (a field differs, or ticks are
//! missing), 2 the file cannot be replayed (unreadable, not a daemon log, a
//! header key or a message field missing: the error names the file and
//! what is missing), 3 not verified: what was read is identical but is not
//! the whole log (a chunk that does not read, a file cut short, counts that
//! differ from the file's summary or `bbr.log_stats`, no tick at all); the
//! output prints the ticks read and the ticks in the file. A file cut short
//! (a killed daemon) is replayed as far as its complete chunks go, and a
//! bad chunk is skipped; `--recovered OUT.mcap` also writes the ticks of
//! the chunks that read to a complete file (never over the log itself).

use crate::runtime::replay::{FileReplay, ReplayVerdict, replay_file};
use anyhow::{Context, Result};
use bbr_log::{LogFile, RecoverError, write_recovered};
use clap::Args;
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// The exit status of each verdict.
const fn exit_code(v: ReplayVerdict) -> u8 {
    match v {
        ReplayVerdict::Identical => 0,
        ReplayVerdict::Different => 1,
        ReplayVerdict::Unverified => 3,
    }
}

/// `bbr replay` arguments.
#[derive(Debug, Args)]
#[command(
    after_help = "Exit status: 0 identical, the whole file read (its summary's and \
bbr.log_stats' counts match what was read); 1 a tick differs or ticks are missing; 2 the file \
cannot be replayed (the error names the file and what is missing); 3 not verified: what was \
read is identical but is not the whole log (a bad chunk, a file cut short, counts that differ \
from the file's, no tick)."
)]
pub struct ReplayArgs {
    /// The daemon's MCAP log.
    pub file: PathBuf,
    /// Write the outcome as JSON to this file, or - for standard output.
    #[arg(long)]
    pub summary_json: Option<String>,
    /// Also write what the file holds to a new, complete MCAP file (for a
    /// log cut short by a kill or with a bad chunk: the ticks of every
    /// chunk that reads, with a summary and footer); never the log itself.
    #[arg(long, value_name = "OUT.mcap")]
    pub recovered: Option<PathBuf>,
}

/// The JSON summary.
#[derive(Debug, Serialize)]
struct Summary<'a> {
    file: String,
    identical: bool,
    verdict: ReplayVerdict,
    problems: Vec<String>,
    complete_file: bool,
    chunks: u64,
    chunks_in_file: Option<u64>,
    bad_chunks: u64,
    records: u64,
    records_in_file: Option<u64>,
    first_t_ns: Option<u64>,
    last_t_ns: Option<u64>,
    stopped_by: Option<&'a str>,
    bbr_version: &'a str,
    started_utc: &'a str,
    #[serde(flatten)]
    report: &'a crate::runtime::replay::ReplayReport,
}

fn print(args: &ReplayArgs, r: &FileReplay) {
    let file = args.file.display();
    let rec = &r.recovery;
    let rep = &r.report;
    println!(
        "bbr replay: {file}: logged by bbr {} ({}), {} with the {} estimator",
        r.header.bbr_version,
        r.header.started_utc,
        r.header.choices.controller.name(),
        r.header.choices.estimator.name()
    );
    if rec.complete {
        println!("  file:      complete, {} chunks read", rec.chunks);
    } else {
        println!(
            "  file:      cut short (no footer): recovered {} complete chunks, {} messages, {} ticks{}",
            rec.chunks,
            rec.messages,
            rec.records,
            rec.stopped_by
                .as_deref()
                .map(|s| format!("; reading stopped at: {s}"))
                .unwrap_or_default()
        );
    }
    if let (Some(a), Some(b)) = (rec.first_t_ns, rec.last_t_ns) {
        println!(
            "  time:      {:.3} s to {:.3} s on the loop's clock",
            a as f64 * 1e-9,
            b as f64 * 1e-9
        );
    }
    println!(
        "  compared:  {} ticks, {} controller switches",
        rep.ticks_compared, rep.controller_switches
    );
    if let Some(g) = &rep.gap {
        println!(
            "  gap:       tick {} expected, tick {} found (records missing: dropped by the log's queue?); not compared past it",
            g.expected, g.found
        );
    }
    let in_file = rec.in_file.as_ref();
    println!(
        "  read:      {} ticks of {} in the file, {} chunks of {}, {} messages of {}",
        rec.records,
        in_file
            .and_then(|c| c.records)
            .map_or_else(|| "an unknown number".to_string(), |n| n.to_string()),
        rec.chunks,
        in_file.map_or_else(|| "?".to_string(), |c| c.chunks.to_string()),
        rec.messages,
        in_file.map_or_else(|| "?".to_string(), |c| c.messages.to_string()),
    );
    let problems = r.problems();
    for p in &problems {
        println!("  NOT WHOLE: {p}");
    }
    match &rep.first_mismatch {
        None if !problems.is_empty() => println!(
            "  result:    NOT VERIFIED: the {} ticks read are identical, but they are not the whole log",
            rep.ticks_compared
        ),
        None if rep.gap.is_none() => println!("  result:    identical"),
        None => println!("  result:    identical up to the gap"),
        Some(m) => {
            println!(
                "  result:    DIFFERENT in {} ticks; first at tick {}: {} logged {} replayed {}",
                rep.ticks_mismatched, m.tick, m.field, m.logged, m.replayed
            );
        }
    }
}

fn write_json(args: &ReplayArgs, r: &FileReplay) -> Result<()> {
    let Some(dest) = &args.summary_json else {
        return Ok(());
    };
    let s = Summary {
        file: args.file.display().to_string(),
        identical: r.verdict() == ReplayVerdict::Identical,
        verdict: r.verdict(),
        problems: r.problems(),
        complete_file: r.recovery.complete,
        chunks: r.recovery.chunks,
        chunks_in_file: r.recovery.in_file.as_ref().map(|c| c.chunks),
        bad_chunks: r.recovery.bad_chunks.len() as u64,
        records: r.recovery.records,
        records_in_file: r.recovery.in_file.as_ref().and_then(|c| c.records),
        first_t_ns: r.recovery.first_t_ns,
        last_t_ns: r.recovery.last_t_ns,
        stopped_by: r.recovery.stopped_by.as_deref(),
        bbr_version: &r.header.bbr_version,
        started_utc: &r.header.started_utc,
        report: &r.report,
    };
    let text = serde_json::to_string_pretty(&s)? + "\n";
    if dest == "-" {
        std::io::stdout().write_all(text.as_bytes())?;
    } else {
        std::fs::write(dest, text).with_context(|| format!("cannot write {dest}"))?;
    }
    Ok(())
}

/// Runs `bbr replay`.
pub fn run(args: &ReplayArgs) -> Result<ExitCode> {
    if let Some(out) = &args.recovered {
        let log = match LogFile::open(&args.file) {
            Ok(l) => l,
            Err(e) => {
                eprintln!("bbr replay: error: {e}");
                return Ok(ExitCode::from(2));
            }
        };
        match write_recovered(&log, out) {
            Ok(r) => eprintln!(
                "bbr replay: wrote {} ticks ({} chunks of {} that read, {} skipped) to {}",
                r.records,
                r.chunks,
                args.file.display(),
                r.bad_chunks.len(),
                out.display()
            ),
            Err(e @ RecoverError::SameFile { .. }) => {
                eprintln!("bbr replay: error: --recovered: {e}");
                return Ok(ExitCode::from(2));
            }
            Err(RecoverError::Read(e)) => {
                eprintln!("bbr replay: error: {e}");
                return Ok(ExitCode::from(2));
            }
            Err(e) => return Err(e.into()),
        }
    }
    let r = match replay_file(&args.file) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("bbr replay: error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    if args.summary_json.as_deref() != Some("-") {
        print(args, &r);
    }
    write_json(args, &r)?;
    Ok(ExitCode::from(exit_code(r.verdict())))
}
