//! The daemon's warnings reach its MCAP log (issue 17): a `tracing`
//! warning from another thread (as bbr-io's serial threads give them: "serial
//! port lost") while the log thread writes is a `foxglove.Log` entry on
//! `/log`, level warning, with its fields, at the tick last written; an
//! error is an error entry. (A test binary of its own: the queue of
//! warnings is the process's.)

#[path = "log_common/mod.rs"]
mod log_common;

use bbr_daemon::logging::{LogLevel, install};
use bbr_daemon::runtime::log_thread::{DEFAULT_FLUSH_INTERVAL, LogThread};
use foxglove::messages::Log;
use foxglove::messages::log::Level;
use log_common::{SimLoop, out_dir};
use prost::Message as _;
use std::time::Duration;

#[test]
fn a_warning_while_logging_is_a_log_entry() {
    install(Some(LogLevel::Warn));
    let mut sim = SimLoop::new(bbr_robot::assemble::LoopChoices::default(), 3);
    let recs = sim.run(200);
    let path = out_dir("log_warnings").join("warned.mcap");
    let (thread, mut queue) =
        LogThread::start(&path, sim.header.clone(), 256, DEFAULT_FLUSH_INTERVAL).unwrap();
    for r in &recs[..100] {
        assert!(queue.push(r));
    }
    std::thread::sleep(Duration::from_millis(100));
    std::thread::spawn(|| {
        tracing::warn!(path = "/dev/ttyUSB0", "serial port lost");
        tracing::error!("the motor board restarted twice");
        tracing::info!("not for the log");
    })
    .join()
    .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    for r in &recs[100..] {
        assert!(queue.push(r));
    }
    thread.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let entries: Vec<(u32, Log)> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/log")
        .map(|m| (m.sequence, Log::decode(&m.data[..]).unwrap()))
        .collect();
    let find = |text: &str| {
        entries
            .iter()
            .find(|(_, l)| l.message.contains(text))
            .unwrap_or_else(|| panic!("no {text:?} in {entries:?}"))
    };
    let (tick, lost) = find("serial port lost");
    println!("tick {tick}: {}", lost.message);
    assert_eq!(lost.message, "serial port lost path=/dev/ttyUSB0");
    assert_eq!(lost.level, Level::Warning as i32);
    assert!(*tick >= 99 && *tick < 200, "at a tick of the run: {tick}");
    let (_, restarted) = find("restarted twice");
    assert_eq!(restarted.level, Level::Error as i32);
    assert!(
        entries
            .iter()
            .all(|(_, l)| !l.message.contains("not for the log"))
    );
}
