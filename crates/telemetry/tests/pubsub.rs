//! Telemetry publish-subscribe round trips: in one process, and from a
//! child process to this one.

use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};

use bbr_telemetry::{
    FaultCode, Mode, TELEMETRY_HISTORY_SAMPLES, TelemetryPublisher, TelemetrySample,
    TelemetrySubscriber,
};

/// A unique instance name per test and process.
fn instance(test: &str) -> String {
    format!("test-{test}-{}", std::process::id())
}

fn sample(tick: u64) -> TelemetrySample {
    let mut s = TelemetrySample::ZERO;
    s.tick = tick;
    s.t_ns = tick * 5_000_000;
    s.mode = Mode::Balancing.code();
    s.estimate[2] = tick as f64 * 1e-3;
    s.wheel_command_nm = [0.1, -0.2, tick as f64];
    s
}

/// Receives everything pending, checking that ticks follow `next` without
/// gap; returns the next expected tick.
fn drain(sub: &TelemetrySubscriber, mut next: u64) -> u64 {
    while let Some(s) = sub.receive().expect("receive") {
        assert_eq!(s.tick, next, "gap or reordering in the tick numbers");
        assert_eq!(s, sample(next), "payload changed in transit");
        next += 1;
    }
    next
}

#[test]
fn five_thousand_samples_arrive_in_order_without_a_gap() {
    let name = instance("roundtrip");
    let mut publisher = TelemetryPublisher::create(&name).expect("publisher");
    let subscriber = TelemetrySubscriber::create(&name).expect("subscriber");
    assert_eq!(publisher.service(), format!("bbr/{name}/telemetry"));
    let mut next = 0;
    for tick in 0..5000 {
        publisher.publish(&sample(tick)).expect("publish");
        // Poll now and then, as a tool does every few milliseconds.
        if tick % 97 == 0 {
            next = drain(&subscriber, next);
        }
    }
    next = drain(&subscriber, next);
    assert_eq!(next, 5000);
}

#[test]
fn a_subscriber_may_start_before_the_publisher_and_a_late_one_starts_at_the_newest_sample() {
    let name = instance("order");
    let early = TelemetrySubscriber::create(&name).expect("early subscriber");
    let mut publisher = TelemetryPublisher::create(&name).expect("publisher");
    let total = TELEMETRY_HISTORY_SAMPLES as u64 + 100;
    for tick in 0..total {
        publisher.publish(&sample(tick)).expect("publish");
    }
    assert_eq!(drain(&early, 0), total);

    let late = TelemetrySubscriber::create(&name).expect("late subscriber");
    publisher.publish(&sample(total)).expect("publish");
    let first = late.receive().expect("receive").expect("history sample");
    // The history (the newest sample before it joined), then the new one.
    assert_eq!(TELEMETRY_HISTORY_SAMPLES, 1);
    assert_eq!(first.tick, total - 1);
    assert_eq!(drain(&late, first.tick + 1), total + 1);
}

#[test]
fn a_second_publisher_on_the_same_instance_is_refused() {
    let name = instance("second");
    let _first = TelemetryPublisher::create(&name).expect("publisher");
    let err = TelemetryPublisher::create(&name).expect_err("a second publisher");
    let text = err.to_string();
    assert!(text.contains(&format!("bbr/{name}/telemetry")), "{text}");
    assert!(text.contains("publisher"), "{text}");
}

#[test]
fn invalid_instance_names_are_refused() {
    for bad in ["", "a/b", "sp ace", &"x".repeat(65)] {
        let err = TelemetryPublisher::create(bad).expect_err(bad);
        assert!(
            matches!(err.source, bbr_telemetry::CreateFailure::Instance(_)),
            "{err}"
        );
        let inner = std::error::Error::source(&err).map(ToString::to_string);
        assert!(
            inner.is_some_and(|t| t.contains("invalid instance name")),
            "{err}"
        );
    }
}

#[test]
fn fault_text_crosses_intact() {
    let name = instance("fault");
    let mut publisher = TelemetryPublisher::create(&name).expect("publisher");
    let subscriber = TelemetrySubscriber::create(&name).expect("subscriber");
    let mut s = sample(0);
    s.mode = Mode::Fault.code();
    s.set_fault(FaultCode::SensorSilent, "the imu link is silent");
    publisher.publish(&s).expect("publish");
    let got = subscriber.receive().expect("receive").expect("a sample");
    assert_eq!(got.fault(), Ok(FaultCode::SensorSilent));
    assert_eq!(got.fault_detail_str(), "the imu link is silent");
    assert_eq!(subscriber.receive().expect("receive"), None);
}

const CHILD_ENV: &str = "BBR_TELEMETRY_TEST_PUBLISHER";
const CHILD_SAMPLES: u64 = 2000;

/// In the child: publish `CHILD_SAMPLES` at 1 kHz on the instance named by
/// the environment, after waiting for a subscriber's "go" on stdin.
#[test]
fn child_publisher() {
    let Ok(name) = std::env::var(CHILD_ENV) else {
        return; // not the child
    };
    let mut publisher = TelemetryPublisher::create(&name).expect("child publisher");
    // The harness prints "test child_publisher ... " without a newline first.
    println!("CHILD-READY");
    let mut line = String::new();
    std::io::stdin().read_line(&mut line).expect("go");
    for tick in 0..CHILD_SAMPLES {
        publisher.publish(&sample(tick)).expect("publish");
        std::thread::sleep(Duration::from_millis(1));
    }
    // Stay until the parent has read everything (it closes stdin).
    line.clear();
    let _ = std::io::stdin().read_line(&mut line);
}

#[test]
fn another_process_receives_every_sample() {
    use std::io::{BufRead, BufReader, Write};

    let name = instance("process");
    let mut child = Process::new(std::env::current_exe().expect("test binary"))
        .args([
            "--exact",
            "child_publisher",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &name)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("child");
    let mut stdin = child.stdin.take().expect("stdin");
    let mut stdout = BufReader::new(child.stdout.take().expect("stdout"));
    let mut line = String::new();
    loop {
        line.clear();
        assert!(
            stdout.read_line(&mut line).expect("child output") > 0,
            "child ended"
        );
        if line.trim_end().ends_with("CHILD-READY") {
            break;
        }
    }
    let subscriber = TelemetrySubscriber::create(&name).expect("subscriber");
    writeln!(stdin, "go").expect("go");
    let start = Instant::now();
    let mut next = 0;
    while next < CHILD_SAMPLES {
        next = drain(&subscriber, next);
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "only {next} samples"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    drop(stdin);
    assert!(child.wait().expect("child exit").success());
}
