//! A global allocator that counts the calls made on the threads that ask
//! for it (the test harness allocates on others), for the tests that show
//! the loop's side allocates nothing. A test file installs it with
//! `#[global_allocator] static A: alloc_common::Counting = alloc_common::Counting;`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The counting allocator.
pub struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static CALLS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = CALLS.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: forwards every call to `System` unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's contract.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's contract.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: the caller's contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note();
        // SAFETY: the caller's contract.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Counts this thread's allocator calls from now on (`false`: stops).
#[allow(dead_code)] // each test file uses what it needs
pub fn count(on: bool) {
    COUNTING.with(|c| c.set(on));
}

/// This thread's calls counted so far.
#[allow(dead_code)]
pub fn calls() -> u64 {
    CALLS.with(Cell::get)
}

/// Runs `f` counting this thread's allocator calls into `total`.
#[allow(dead_code)]
pub fn counted<T>(total: &mut u64, f: impl FnOnce() -> T) -> T {
    CALLS.with(|c| c.set(0));
    count(true);
    let out = f();
    count(false);
    *total += calls();
    out
}
