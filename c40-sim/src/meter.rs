//! The meter that charges firmware arithmetic to the running node's clock.
//!
//! [`Metered<T, SimMeter>`](c40::Metered) scalars call [`SimMeter::charge`] once per
//! operation. The charge goes into a thread-local accumulator; the running node's machine
//! drains it into its clock at every machine call and before it yields. Only one node runs
//! on a thread at a time (its coroutine is resumed by the scheduler on that thread), so
//! the accumulator always belongs to the running node, and runs on other threads (a sweep
//! in parallel) have their own.

use c40::Meter;
use std::cell::Cell;

std::thread_local! {
    static PENDING: Cell<u64> = const { Cell::new(0) };
}

/// Charges arithmetic to the node that is running on this thread.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SimMeter;

impl Meter for SimMeter {
    #[inline(always)]
    fn charge(cycles: u32) {
        PENDING.with(|p| p.set(p.get() + cycles as u64));
    }
}

/// Takes the cycles charged since the last call.
#[inline(always)]
pub(crate) fn take_pending() -> u64 {
    PENDING.with(|p| p.replace(0))
}

/// The C40 scalar as timed firmware uses it: bit-exact 40-bit arithmetic, charged.
pub type C40 = c40::Metered<c40::F40, SimMeter>;
/// `f64` arithmetic charged as if the C40 did it (number-format comparison runs).
pub type TimedF64 = c40::Metered<f64, SimMeter>;
/// `f32` arithmetic charged as if the C40 did it.
pub type TimedF32 = c40::Metered<f32, SimMeter>;
