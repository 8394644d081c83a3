//! Counts heap allocations made on the in-process router's threads (the tokio workers mark
//! themselves when they start), so the report can say how many a forwarded frame costs. Also
//! the counter of router/tests/routing_allocations.rs (which marks its test thread).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

/// The system allocator, counting the allocations of marked threads.
pub struct Counting;

static ROUTER_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static MARKED: Cell<bool> = const { Cell::new(false) };
}

/// Counts this thread's allocations from now on (tokio's `on_thread_start`).
pub fn mark_this_thread() {
    MARKED.with(|m| m.set(true));
}

/// Allocations on marked threads so far.
pub fn router_allocations() -> u64 {
    ROUTER_ALLOCATIONS.load(Ordering::Relaxed)
}

fn count() {
    // try_with: a thread being torn down has no thread-locals left; it is not counted.
    if MARKED.try_with(Cell::get).unwrap_or(false) {
        ROUTER_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// A global allocator is unsafe by definition; this one only forwards to the system allocator.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        System.alloc(layout)
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        System.realloc(ptr, layout, new_size)
    }
}
