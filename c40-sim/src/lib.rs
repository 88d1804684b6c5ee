//! Cycle-approximate emulator of TMS320C40 nodes and the network between them.
//!
//! ```text
//!            ┌──────────── Network (run loop, scheduler) ────────────┐
//!            │  event queue (time, seq)    published node clocks     │
//!            │  shared: global SRAM, comm-port links, devices        │
//!            └───────┬───────────────────┬───────────────────┬───────┘
//!                    │ resume / suspend  │                   │
//!             ┌──────┴──────┐     ┌──────┴──────┐     ┌──────┴──────┐
//!             │ node 0      │     │ node 1      │     │ node 2 …    │
//!             │ coroutine:  │     │ firmware on │     │             │
//!             │ firmware on │     │ SimMachine  │     │             │
//!             │ SimMachine  │     │ (NodeCore:  │     │             │
//!             │             │     │ memory,     │     │             │
//!             │             │     │ registers,  │     │             │
//!             │             │     │ timers)     │     │             │
//!             └─────────────┘     └─────────────┘     └─────────────┘
//! ```
//!
//! Firmware is host-compiled Rust written against [`c40::Machine`] (architecture brief
//! §2.1). Each node runs it on its own coroutine with its own clock in H1 cycles; the
//! arithmetic it does through [`meter::C40`] (bit-exact 40-bit) is charged automatically,
//! memory accesses by region wait states, and control flow by the cost table of
//! [`c40::cost`]. The scheduler orders everything nodes share by (time, sequence) and
//! lets a node run ahead of the rest by at most the quantum ([`SimConfig::quantum`]).
//! Same inputs and settings give bit-identical results: the emulator never reads the
//! host's clock and runs on one host thread.
//!
//! Where to start: [`Network`] (build and run), [`Program`] (a firmware entry point),
//! [`SimMachine`] (what firmware runs against), [`functional`] (the untimed backend).
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod commport;
pub mod device;
pub mod error;
pub mod functional;
pub mod input;
pub mod interconnect;
pub mod memory;
pub mod meter;
pub mod network;
pub mod node;
pub mod sched;
pub mod time;
pub mod topology;
pub mod trace;

pub use error::{Fault, NodeId, SimError, WaitReason};
pub use meter::{SimMeter, C40};
pub use network::{LinkReport, Network, NodeReport, Program, RunOutcome};
pub use node::SimMachine;
pub use sched::{SimConfig, DEFAULT_QUANTUM, EXCHANGE_QUANTUM, WORD_TIME};
pub use time::Cycle;
