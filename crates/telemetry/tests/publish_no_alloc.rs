//! Allocator calls of the telemetry and command ports, measured with a
//! counting global allocator on the measuring thread only (the test harness
//! allocates on its own threads).
//!
//! The finding: iceoryx2 0.10's `Publisher::loan_uninit` allocates (and the
//! send frees) one `Rc` per sample, so `TelemetryPublisher::publish` is not
//! allocation-free, and a subscriber joining costs the next publish dozens
//! of allocator calls and system calls. The daemon therefore publishes from
//! a thread of its own, fed by the loop through a lock-free queue
//! (`bbr-daemon`'s `runtime::telemetry_port`). An idle
//! `CommandServer::receive` allocates nothing; receiving and answering a
//! request does (the daemon's command bridge runs off the loop too).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use bbr_telemetry::{
    Command, CommandClient, CommandServer, Mode, TelemetryPublisher, TelemetrySample,
    TelemetrySubscriber,
};

struct Counting;

thread_local! {
    /// Whether this thread counts, and what it counted (allocations,
    /// reallocations and frees alike: each may take the allocator's lock).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
    static FREES: Cell<u64> = const { Cell::new(0) };
}

/// Allocator calls counted on one thread.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Calls {
    /// Allocations and reallocations.
    allocs: u64,
    /// Frees.
    frees: u64,
}

impl std::ops::Add for Calls {
    type Output = Calls;
    fn add(self, o: Calls) -> Calls {
        Calls {
            allocs: self.allocs + o.allocs,
            frees: self.frees + o.frees,
        }
    }
}

fn note(counter: &'static std::thread::LocalKey<Cell<u64>>) {
    // `try_with`: the thread-locals may be gone while a thread exits.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = counter.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: forwards every call to `System` unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(&ALLOCS);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(&ALLOCS);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(&ALLOCS);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note(&FREES);
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Runs `f` on this thread and returns its result and how many allocator
/// calls it made.
fn counted<T>(f: impl FnOnce() -> T) -> (T, Calls) {
    ALLOCS.with(|c| c.set(0));
    FREES.with(|c| c.set(0));
    COUNTING.with(|on| on.set(true));
    let out = f();
    COUNTING.with(|on| on.set(false));
    let calls = Calls {
        allocs: ALLOCS.with(Cell::get),
        frees: FREES.with(Cell::get),
    };
    (out, calls)
}

fn instance(test: &str) -> String {
    format!("test-noalloc-{test}-{}", std::process::id())
}

fn sample(tick: u64) -> TelemetrySample {
    let mut s = TelemetrySample::ZERO;
    s.tick = tick;
    s.mode = Mode::Balancing.code();
    s
}

#[test]
fn the_counter_counts() {
    let (v, n) = counted(|| vec![1u8; 100]);
    assert_eq!(v.len(), 100);
    assert_eq!(
        n,
        Calls {
            allocs: 1,
            frees: 0
        }
    );
    let ((), n) = counted(|| drop(v));
    assert_eq!(
        n,
        Calls {
            allocs: 0,
            frees: 1
        }
    );
}

/// Asserts that `calls` allocator calls over `n` publishes are what
/// iceoryx2 0.10 does: one allocation and its free per publish (the `Rc` of
/// the loaned sample's shared state, `ChunkMutSharedState::new`), nothing
/// more. If this fails with fewer calls, iceoryx2 became allocation-free:
/// the daemon could then publish from the loop's thread directly.
fn assert_one_rc_per_publish(calls: Calls, n: u64, what: &str) {
    assert_eq!(
        calls,
        Calls {
            allocs: n,
            frees: n
        },
        "{what}"
    );
}

#[test]
fn publishing_allocates_one_short_lived_rc_per_sample_in_steady_state() {
    let name = instance("publish");
    let mut publisher = TelemetryPublisher::create(&name).expect("publisher");
    let subscriber = TelemetrySubscriber::create(&name).expect("subscriber");

    // Warm-up: the first publishes connect the subscriber.
    let mut tick = 0;
    for _ in 0..10 {
        publisher.publish(&sample(tick)).expect("publish");
        tick += 1;
    }
    while subscriber.receive().expect("receive").is_some() {}

    // 10 000 publishes, the subscriber draining every 100 (outside the count).
    let mut total = Calls::default();
    let mut received = 0;
    for i in 0..10_000 {
        let (r, n) = counted(|| publisher.publish(&sample(tick)));
        r.expect("publish");
        total = total + n;
        tick += 1;
        if i % 100 == 99 {
            while subscriber.receive().expect("receive").is_some() {
                received += 1;
            }
        }
    }
    assert_eq!(received, 10_000, "the subscriber missed samples");
    eprintln!("allocator calls in 10 000 publishes: {total:?}");
    assert_one_rc_per_publish(total, 10_000, "10 000 publishes");

    // And when the subscriber's queue overflows (it stops reading): the
    // publisher overwrites the oldest sample, with no more allocation.
    let ((), n) = counted(|| {
        for _ in 0..10_000 {
            publisher.publish(&sample(tick)).expect("publish");
            tick += 1;
        }
    });
    assert_one_rc_per_publish(n, 10_000, "10 000 publishes into a full queue");
    let first = subscriber.receive().expect("receive").expect("a sample");
    assert_eq!(
        first.tick,
        tick - bbr_telemetry::TELEMETRY_BUFFER_SAMPLES as u64,
        "the queue keeps the newest samples"
    );
}

#[test]
fn publishing_without_subscribers_allocates_the_same() {
    let name = instance("nosub");
    let mut publisher = TelemetryPublisher::create(&name).expect("publisher");
    for tick in 0..10 {
        publisher.publish(&sample(tick)).expect("publish");
    }
    let ((), n) = counted(|| {
        for tick in 10..10_010 {
            publisher.publish(&sample(tick)).expect("publish");
        }
    });
    assert_one_rc_per_publish(n, 10_000, "10 000 publishes, no subscriber");
}

/// A subscriber that connects (or leaves) makes the publisher map (or
/// unmap) its connection in the next publish, which allocates more (and
/// makes system calls). Printed; the publishes after it are back to the
/// steady state.
#[test]
fn a_joining_subscriber_costs_one_publish_then_steady_state_again() {
    let name = instance("join");
    let mut publisher = TelemetryPublisher::create(&name).expect("publisher");
    for tick in 0..10 {
        publisher.publish(&sample(tick)).expect("publish");
    }
    let subscriber = TelemetrySubscriber::create(&name).expect("subscriber");
    let (r, on_join) = counted(|| publisher.publish(&sample(10)));
    r.expect("publish");
    let ((), after) = counted(|| {
        for tick in 11..1011 {
            publisher.publish(&sample(tick)).expect("publish");
        }
    });
    drop(subscriber);
    let (r, on_leave) = counted(|| publisher.publish(&sample(1011)));
    r.expect("publish");
    let ((), after_leave) = counted(|| {
        for tick in 1012..2012 {
            publisher.publish(&sample(tick)).expect("publish");
        }
    });
    eprintln!(
        "allocator calls: publish as a subscriber joins {on_join:?}, next 1000 publishes {after:?}, \
         publish as it leaves {on_leave:?}, next 1000 {after_leave:?}"
    );
    assert!(on_join.allocs > 1, "joining: {on_join:?}");
    assert_one_rc_per_publish(after, 1000, "after the join");
    assert_one_rc_per_publish(after_leave, 1000, "after the leave");
}

#[test]
fn an_idle_command_server_receive_allocates_nothing() {
    let name = instance("server");
    let server = CommandServer::create(&name).expect("server");
    let client = CommandClient::create(&name).expect("client");
    // Warm-up with one request, answered, so that the client is connected.
    let pending = client.send(&Command::Arm).expect("send");
    let incoming = server.receive().expect("receive").expect("request");
    incoming
        .respond(&bbr_telemetry::CommandResponse::accepted(0))
        .expect("respond");
    pending
        .wait_response(std::time::Duration::from_secs(1))
        .expect("answer");
    drop(pending);
    for _ in 0..10 {
        assert!(server.receive().expect("receive").is_none());
    }

    let ((), n) = counted(|| {
        for _ in 0..10_000 {
            assert!(server.receive().expect("receive").is_none());
        }
    });
    assert_eq!(
        n,
        Calls::default(),
        "allocator calls in 10 000 idle receives"
    );

    // With a request pending, receiving it allocates (iceoryx2 makes an
    // `Arc` for the answer's loans): printed, not asserted.
    let pending = client.send(&Command::Disarm).expect("send");
    let (incoming, on_request) = counted(|| server.receive().expect("receive"));
    let incoming = incoming.expect("request");
    let (r, on_respond) =
        counted(|| incoming.respond(&bbr_telemetry::CommandResponse::accepted(1)));
    r.expect("respond");
    eprintln!("allocator calls: receive of a request {on_request:?}, its answer {on_respond:?}");
    assert!(
        pending
            .wait_response(std::time::Duration::from_secs(1))
            .expect("answer")
            .is_accepted()
    );
}
