//! Chip support for the TMS320C40 as host-compiled firmware sees it.
//!
//! This crate is what both sides of the project agree on (architecture brief §2.1): the
//! firmware in `firmware/` is written against it, and the emulator in `c40-sim`
//! implements it. It depends on nothing but `core`.
//!
//! | module | what |
//! |---|---|
//! | [`float`] | the three C40 floating-point formats, bit-exact arithmetic with the C40's flags, RCPF/RSQRF seeds and Newton–Raphson division and square root |
//! | [`scalar`] | the [`Scalar`](scalar::Scalar) trait firmware math is written against (C40, `f32`, `f64`) and the cycle [`Meter`](scalar::Meter) |
//! | [`rts`] | the compiler runtime-support math the ray tracer needs (`sin`, `cos`, `tan`, `exp`, `ln`, `pow`, `floor`), generic over [`Scalar`] |
//! | [`regs`] | the CPU register file and the typed control registers ST, IIE, IIF, DIE; interrupt sources and vectors |
//! | [`memmap`] | the C40 and PPDS memory map, wait states, decode errors |
//! | [`periph`] | register addresses and bit fields of the timers, comm ports and DMA channels |
//! | [`machine`] | the [`Machine`](machine::Machine) trait: memory, control registers, IDLE, interrupt handlers, faults |
//! | [`cost`] | the cycle cost of every operation and of control overhead, in one place |
//! | `testing` | (feature `testing`) a [`Machine`] over a flat word array, for firmware unit tests |
//!
//! Sources are cited in each module: the C4x User's Guide (SPRU063) as summarised in
//! `c40-facts.md`, and the thesis.
#![no_std]
#![warn(missing_docs)]
#![deny(unsafe_code)]

#[cfg(test)]
extern crate std;

#[cfg(feature = "testing")]
extern crate alloc;

pub mod cost;
pub mod float;
pub mod machine;
pub mod memmap;
pub mod periph;
pub mod regs;
pub mod rts;
pub mod scalar;
#[cfg(feature = "testing")]
pub mod testing;

pub use float::F40;
pub use machine::Machine;
pub use scalar::{Meter, Metered, NoMeter, Scalar};
