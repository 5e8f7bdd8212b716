//! The command bridge and the telemetry port between a (fake) 200 Hz loop
//! and other processes' iceoryx2 clients and subscribers; the loop's side
//! allocation-free (a counting allocator, on the loop's thread only).

use std::fmt::Write as _;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use bbr_daemon::runtime::command_bridge::{CommandBridge, LoopCommands, Reason, Verdict};
use bbr_daemon::runtime::telemetry_port::{TelemetryPort, set_fault};
use bbr_robot::safety::FaultReason;
use bbr_telemetry::{
    Command, CommandClient, CommandError, CommandRequest, CommandResponse, Mode, TelemetrySample,
    TelemetrySubscriber,
};

mod alloc_common;
use alloc_common::counted;

#[global_allocator]
static ALLOCATOR: alloc_common::Counting = alloc_common::Counting;

#[test]
fn the_counter_counts() {
    let mut n = 0;
    let v = counted(&mut n, || vec![0u8; 10]);
    drop(v);
    assert_eq!(n, 1);
}

fn instance(test: &str) -> String {
    format!("test-bridge-{test}-{}", std::process::id())
}

/// A fake 200 Hz loop: each tick it polls every command and decides like
/// the safety state machine would (arm refused while in fault, reset leaves
/// fault, goto refused beyond 1 m with a composed reason). Returns the
/// allocator calls its poll/answer calls made, and the ticks run.
fn fake_loop(
    mut commands: LoopCommands,
    stop: Arc<AtomicBool>,
    tick_now: Arc<AtomicU64>,
    start_in_fault: bool,
) -> (u64, u64) {
    let mut allocs = 0;
    let mut in_fault = start_in_fault;
    let mut tick = 0;
    let period = Duration::from_millis(5);
    let mut next = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        counted(&mut allocs, || {
            while let Some(p) = commands.poll() {
                let verdict = match p.command {
                    Command::Arm if in_fault => Verdict::Refused("not while in fault: reset first"),
                    Command::Reset => {
                        in_fault = false;
                        Verdict::Accepted
                    }
                    Command::Goto { x_m, y_m } if x_m.hypot(y_m) > 1.0 => {
                        let mut why = Reason::new();
                        let _ = write!(why, "target {:.2} m away, at most 1.00 m", x_m.hypot(y_m));
                        Verdict::RefusedWith(why)
                    }
                    _ => Verdict::Accepted,
                };
                commands.answer(p.id, tick, verdict).expect("answer queue");
            }
        });
        tick += 1;
        tick_now.store(tick, Ordering::Relaxed);
        next += period;
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    (allocs, tick)
}

#[test]
fn clients_get_the_loops_verdicts_and_the_loop_allocates_nothing() {
    let name = instance("verdicts");
    let (bridge, commands) = CommandBridge::start(&name).expect("bridge");
    assert_eq!(bridge.service(), format!("bbr/{name}/command"));
    let stop = Arc::new(AtomicBool::new(false));
    let tick_now = Arc::new(AtomicU64::new(0));
    let fake = {
        let (stop, tick_now) = (stop.clone(), tick_now.clone());
        std::thread::spawn(move || fake_loop(commands, stop, tick_now, true))
    };

    let client = CommandClient::create(&name).expect("client");
    let timeout = Duration::from_secs(2);
    let ask = |c: Command| -> (CommandResponse, u64) {
        let before = tick_now.load(Ordering::Relaxed);
        let r = client.request(&c, timeout).expect("answer");
        (r, before)
    };

    let (r, _) = ask(Command::Arm);
    assert!(!r.is_accepted());
    assert_eq!(r.reason_str(), "not while in fault: reset first");
    assert_ne!(r.tick, CommandResponse::NOT_DECIDED_BY_LOOP);

    let (r, before) = ask(Command::Reset);
    assert!(r.is_accepted(), "{:?}", r.reason_str());
    eprintln!(
        "reset sent at loop tick {before}, decided at tick {} ({} tick(s) later)",
        r.tick,
        r.tick - before
    );
    // At 200 Hz the loop sees the command at its next tick; allow for a
    // loaded test machine.
    assert!(
        r.tick >= before && r.tick <= before + 20,
        "{before} → {}",
        r.tick
    );

    let (r, _) = ask(Command::Arm);
    assert!(r.is_accepted());
    let (r, _) = ask(Command::Goto { x_m: 3.0, y_m: 4.0 });
    assert_eq!(r.reason_str(), "target 5.00 m away, at most 1.00 m");
    let (r, _) = ask(Command::Goto { x_m: 0.3, y_m: 0.4 });
    assert!(r.is_accepted());

    // An invalid request is refused by the bridge, not the loop.
    let mut bad = CommandRequest::ZERO;
    bad.kind = 200;
    let r = client
        .send_request(&bad)
        .expect("send")
        .wait_response(timeout)
        .expect("answer");
    assert!(!r.is_accepted());
    assert_eq!(r.tick, CommandResponse::NOT_DECIDED_BY_LOOP);
    assert!(r.reason_str().contains("kind"), "{}", r.reason_str());

    stop.store(true, Ordering::Relaxed);
    let (allocs, ticks) = fake.join().expect("fake loop");
    let stats = bridge.stop().expect("bridge stats");
    eprintln!("bridge: {stats:?}; fake loop: {ticks} ticks");
    assert_eq!(allocs, 0, "allocator calls in the loop's poll/answer");
    assert_eq!(stats.received, 6);
    assert_eq!(stats.forwarded, 5);
    assert_eq!(stats.answered, 5);
    assert_eq!(stats.refused_by_bridge, 1);
    assert_eq!(stats.errors, 0, "{:?}", stats.first_error);
}

#[test]
fn when_the_loop_is_gone_commands_are_refused() {
    let name = instance("gone");
    let (bridge, commands) = CommandBridge::start(&name).expect("bridge");
    drop(commands);
    let client = CommandClient::create(&name).expect("client");
    let r = client
        .request(&Command::Arm, Duration::from_secs(2))
        .expect("answer");
    assert!(!r.is_accepted());
    assert_eq!(r.reason_str(), "the loop has stopped");
    drop(bridge);
    // The server is gone with the bridge.
    let err = client.send(&Command::Arm).expect_err("no server");
    assert!(matches!(err, CommandError::NoServer { .. }), "{err}");
}

#[test]
fn a_second_bridge_on_the_same_instance_fails_to_start() {
    let name = instance("second");
    let (_bridge, _commands) = CommandBridge::start(&name).expect("bridge");
    let err = CommandBridge::start(&name).expect_err("a second server");
    assert!(format!("{err:#}").contains("server"), "{err:#}");
}

fn sample(tick: u64) -> TelemetrySample {
    let mut s = TelemetrySample::ZERO;
    s.tick = tick;
    s.t_ns = tick * 5_000_000;
    s.mode = Mode::Balancing.code();
    s
}

#[test]
fn every_pushed_sample_reaches_a_subscriber_and_the_push_allocates_nothing() {
    let name = instance("telemetry");
    let early = TelemetrySubscriber::create(&name).expect("subscriber");
    let (port, mut telemetry) = TelemetryPort::start(&name).expect("telemetry port");
    assert_eq!(port.service(), format!("bbr/{name}/telemetry"));
    const N: u64 = 2000;
    // The loop, at 1 kHz; a second subscriber joins half-way (the
    // publishing thread pays for the connection, not the loop).
    let loop_thread = std::thread::spawn(move || {
        let mut allocs = 0;
        let mut next = Instant::now();
        for tick in 0..N {
            let s = sample(tick);
            let mut s = s;
            let queued = counted(&mut allocs, || {
                // Filling the fault text from the safety state machine's
                // reason is part of the tick too.
                if tick % 100 == 7 {
                    let reason = FaultReason::CurrentMismatch {
                        wheel: 1,
                        commanded_a: 1.5,
                        measured_a: -0.25,
                    };
                    set_fault(&mut s, Some(&reason));
                } else {
                    set_fault(&mut s, None);
                }
                telemetry.push(&s)
            });
            assert!(queued, "queue full at tick {tick}");
            next += Duration::from_millis(1);
            if let Some(d) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
        }
        (allocs, telemetry.dropped())
    });
    let mut got = Vec::new();
    let mut late: Option<TelemetrySubscriber> = None;
    let mut late_got = Vec::new();
    let start = Instant::now();
    while (got.len() as u64) < N {
        while let Some(s) = early.receive().expect("receive") {
            got.push(s.tick);
        }
        if late.is_none() && got.len() as u64 > N / 2 {
            late = Some(TelemetrySubscriber::create(&name).expect("late subscriber"));
        }
        if let Some(l) = &late {
            while let Some(s) = l.receive().expect("receive") {
                late_got.push(s.tick);
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "{} samples",
            got.len()
        );
        std::thread::sleep(Duration::from_millis(3));
    }
    let (allocs, dropped) = loop_thread.join().expect("loop");
    let stats = port.stop().expect("stop");
    assert_eq!(got, (0..N).collect::<Vec<_>>(), "gaps or reordering");
    assert_eq!(
        (allocs, dropped),
        (0, 0),
        "allocator calls, dropped samples"
    );
    assert_eq!(stats.published, N);
    assert_eq!(stats.errors, 0, "{:?}", stats.first_error);
    // The late subscriber got its history and everything after, in order.
    let l = late.expect("late subscriber");
    while let Some(s) = l.receive().expect("receive") {
        late_got.push(s.tick);
    }
    assert!(!late_got.is_empty());
    let first = late_got[0];
    assert_eq!(late_got, (first..N).collect::<Vec<_>>());
}

#[test]
fn samples_queued_before_stop_are_still_published() {
    let name = instance("drain");
    let subscriber = TelemetrySubscriber::create(&name).expect("subscriber");
    let (port, mut telemetry) = TelemetryPort::start(&name).expect("telemetry port");
    // A subscriber that has received once is connected (its side of the
    // connection is mapped when it receives): what reaches its queue then
    // stays readable after the publisher has gone. (One that never
    // received before the publisher went would find nothing.)
    assert!(telemetry.push(&sample(0)));
    let start = Instant::now();
    let first = loop {
        if let Some(s) = subscriber.receive().expect("receive") {
            break s;
        }
        assert!(start.elapsed() < Duration::from_secs(10), "no first sample");
        std::thread::sleep(Duration::from_millis(1));
    };
    assert_eq!(first.tick, 0);
    for tick in 1..500 {
        assert!(telemetry.push(&sample(tick)));
    }
    let stats = port.stop().expect("stop");
    assert_eq!(stats.published, 500);
    // Delivered before the publisher went away: still there to read.
    let mut ticks = vec![0];
    while let Some(s) = subscriber.receive().expect("receive") {
        ticks.push(s.tick);
    }
    assert_eq!(ticks, (0..500).collect::<Vec<_>>());
    // With the thread gone the queue fills, and the loop drops and counts.
    let mut dropped = 0;
    for tick in 500..(500 + 2 * bbr_daemon::runtime::telemetry_port::QUEUE_LEN as u64) {
        if !telemetry.push(&sample(tick)) {
            dropped += 1;
        }
    }
    assert_eq!(
        dropped,
        bbr_daemon::runtime::telemetry_port::QUEUE_LEN as u64
    );
    assert_eq!(telemetry.dropped(), dropped);
}
