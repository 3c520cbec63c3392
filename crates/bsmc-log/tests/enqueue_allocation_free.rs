//! The control thread's side of the [`BackgroundLogger`] allocates nothing
//! in steady state: queuing a step's records (the four controller records as
//! one command, and the plant's) only copies them into the queue's slots,
//! which were allocated when the logger was created. The writer thread's
//! allocations (encoding, compression) are not the control thread's and are
//! not counted. The same holds for the live view's `LiveServer` (feature
//! `live`), whose publisher thread does the encoding and sending.

// A global allocator is an `unsafe impl`: the one unsafe block of the test
// suite, forwarding to the system allocator.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::io::Cursor;

use bsmc_log::{
    BackgroundLogger, ControlRecord, EstimatesRecord, LogOptions, LogSink, MeasurementRecord,
    PlantRecord, PublishTime, ReferenceRecord, StepRecords, QUEUE_CAPACITY,
};

/// Counts the allocations of the threads that switched counting on, each
/// thread its own (the tests run in parallel).
struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
    }
}

/// Runs `f` with this thread's allocations counted, and returns how many.
fn allocations_in(f: impl FnOnce()) -> usize {
    ALLOCATIONS.with(|n| n.set(0));
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// One step: the four controller records and the plant's, as two calls
/// (`combined` false) or as one (`log_step_and_plant`, one command).
fn step_as(log: &mut impl LogSink, k: usize, combined: bool) {
    let t = k as f64 * 0.002;
    let reference = ReferenceRecord {
        y_d: t.sin(),
        ..Default::default()
    };
    let measurement = MeasurementRecord { y: t.cos() };
    let control = ControlRecord {
        voltage: t,
        w3: Some(t),
        ..Default::default()
    };
    let estimates = EstimatesRecord {
        x1_hat: t,
        theta1_norm: Some(1.0),
        ..Default::default()
    };
    let plant = PlantRecord {
        q: t,
        ..Default::default()
    };
    if combined {
        let r = StepRecords {
            reference,
            measurement,
            control,
            estimates,
            plant,
        };
        log.log_step_and_plant(t, &r).expect("queued");
    } else {
        log.log_step_records(t, reference, measurement, control, estimates)
            .expect("queued");
        log.log_any(t, &plant.into()).expect("queued");
    }
}

#[test]
fn queuing_a_step_allocates_nothing_on_the_control_thread() {
    for (publish, combined) in [
        (PublishTime::LogTime, false),
        (PublishTime::WallClock, false),
        (PublishTime::LogTime, true),
    ] {
        let mut log = BackgroundLogger::new(
            Cursor::new(Vec::new()),
            LogOptions::new().publish_time(publish),
        )
        .expect("logger");
        // warm up: the first records register the channels (on the writer thread)
        for k in 0..100 {
            step_as(&mut log, k, combined);
        }
        log.flush().expect("flush");
        // fewer commands (two a step, or one) than the queue holds, so the
        // loop never waits for the writer (a blocked sender may allocate to park)
        let steps = QUEUE_CAPACITY / 2 - 10;
        let allocations = allocations_in(|| {
            for k in 100..100 + steps {
                step_as(&mut log, k, combined);
            }
        });
        assert_eq!(
            allocations, 0,
            "{publish:?}, combined {combined}: {allocations} allocations in {steps} steps"
        );
        let bytes = log.finish().expect("finish").into_inner();
        let messages = mcap::MessageStream::new(&bytes)
            .expect("stream")
            .filter(Result::is_ok)
            .count();
        assert_eq!(messages, 5 * (100 + steps), "every record was written");
    }
}

#[cfg(feature = "live")]
#[test]
fn queuing_a_step_for_the_live_view_allocates_nothing_on_the_control_thread() {
    use bsmc_log::{LiveServer, LogStart, LIVE_QUEUE_CAPACITY};
    let addr = "127.0.0.1:0".parse().expect("addr");
    let mut live = LiveServer::start(addr, LogStart::UnixNs(0)).expect("server");
    for k in 0..100 {
        step_as(&mut live, k, false);
    }
    // two queue items a step (the controller's four records, the plant's):
    // with the warm-up, fewer than the queue holds even if the publisher
    // never ran, so none is dropped
    let steps = LIVE_QUEUE_CAPACITY / 2 - 150;
    let allocations = allocations_in(|| {
        for k in 100..100 + steps {
            step_as(&mut live, k, false);
        }
    });
    assert_eq!(allocations, 0, "{allocations} allocations in {steps} steps");
    assert_eq!(live.dropped(), 0);

    // a viewer that cannot keep up: the queue fills, records are dropped
    // from the view, and the loop still neither allocates nor waits
    let mut k = 100 + steps;
    let limit = k + 100 * LIVE_QUEUE_CAPACITY;
    let allocations = allocations_in(|| {
        while live.dropped() == 0 && k < limit {
            step_as(&mut live, k, false);
            k += 1;
        }
    });
    assert!(live.dropped() > 0, "the queue never filled");
    assert_eq!(
        allocations, 0,
        "{allocations} allocations with the queue full"
    );
    live.stop();
}

#[test]
fn the_counter_sees_an_allocation() {
    // the test above could not fail if counting did not work
    let mut v = Vec::new();
    let n = allocations_in(|| v = std::hint::black_box(Vec::<u64>::with_capacity(8)));
    drop(v);
    assert!(n >= 1);
}
