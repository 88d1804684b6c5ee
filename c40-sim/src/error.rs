//! What can stop a run, and how it is reported.
//!
//! Every error names *what* went wrong, *where* (the node, and the address, vector or
//! port) and *when* (the node's emulated time, in cycles and microseconds). A run that
//! stops on an error still returns what it produced so far (see
//! [`RunOutcome`](crate::network::RunOutcome)).
//!
//! All variants are fatal for the run: the emulated machine has done something the real
//! board would hang or misbehave on, and continuing would report figures that mean
//! nothing.

use crate::time::{micros, Cycle};
use c40::memmap::{Addr, MapError};
use c40::regs::Interrupt;
use std::fmt;

/// A node's index in the network (node 0 is the root on the PPDS).
pub type NodeId = usize;

/// Which way a faulting memory access went.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// A read.
    Read,
    /// A write.
    Write,
}

impl fmt::Display for Access {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Access::Read => "read",
            Access::Write => "write",
        })
    }
}

/// Something the firmware did that the machine cannot complete.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Fault {
    /// An access to an address nothing is decoded at, or a write to a read-only region.
    Memory {
        /// Read or write.
        access: Access,
        /// The decode error.
        error: MapError,
    },
    /// An access in the peripheral window where no register is.
    NoRegister {
        /// Read or write.
        access: Access,
        /// The address.
        addr: Addr,
    },
    /// IVTP or TVTP written with a value that is not 512-word aligned (facts §4.5).
    MisalignedVectorTable {
        /// "IVTP" or "TVTP".
        register: &'static str,
        /// The value written.
        value: u32,
    },
    /// An interrupt was taken and its vector-table entry does not point at an installed
    /// handler.
    BadVector {
        /// The interrupt taken.
        irq: Interrupt,
        /// Where the vector was read (IVTP + offset).
        vector_addr: Addr,
        /// What the vector held.
        target: u32,
    },
    /// The firmware stopped itself on a check it could not pass (the thesis's `while(1);`).
    Firmware {
        /// What the firmware checked.
        reason: &'static str,
        /// The offending value.
        value: u32,
    },
    /// A peripheral was programmed in a way the model does not support (the facts file
    /// leaves the behaviour undefined, so the emulator refuses rather than guesses).
    Unsupported {
        /// The peripheral and setting.
        what: String,
    },
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::Memory { access, error } => write!(f, "{access}: {error}"),
            Fault::NoRegister { access, addr } => {
                write!(
                    f,
                    "{access}: no peripheral register at address {addr:#010x}"
                )
            }
            Fault::MisalignedVectorTable { register, value } => {
                write!(
                    f,
                    "{register} set to {value:#010x}, which is not 512-word aligned"
                )
            }
            Fault::BadVector {
                irq,
                vector_addr,
                target,
            } => write!(
                f,
                "{irq} taken but its vector at {vector_addr:#010x} holds {target:#010x}, \
                 which is not an installed handler"
            ),
            Fault::Firmware { reason, value } => {
                write!(
                    f,
                    "firmware check failed: {reason} (value {value} = {value:#x})"
                )
            }
            Fault::Unsupported { what } => write!(f, "unsupported by the model: {what}"),
        }
    }
}

/// Why a node is not running.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum WaitReason {
    /// In IDLE, waiting for an interrupt; lists the enabled sources.
    Idle {
        /// The interrupts that could wake it.
        enabled: Vec<Interrupt>,
        /// Whether ST.GIE is set.
        gie: bool,
    },
    /// Reading an empty input FIFO.
    InputFifo {
        /// The comm port.
        port: u8,
    },
    /// Writing a full output FIFO.
    OutputFifo {
        /// The comm port.
        port: u8,
    },
    /// The firmware returned: the node has finished.
    Finished,
}

impl fmt::Display for WaitReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WaitReason::Idle { enabled, gie } => {
                write!(
                    f,
                    "IDLE waiting for an interrupt (GIE {})",
                    if *gie { 1 } else { 0 }
                )?;
                if enabled.is_empty() {
                    write!(f, ", but no interrupt is enabled")
                } else {
                    write!(f, ", enabled:")?;
                    for irq in enabled {
                        write!(f, " {irq}")?;
                    }
                    Ok(())
                }
            }
            WaitReason::InputFifo { port } => {
                write!(f, "reading comm port {port}'s input FIFO, which is empty")
            }
            WaitReason::OutputFifo { port } => {
                write!(f, "writing comm port {port}'s output FIFO, which is full")
            }
            WaitReason::Finished => write!(f, "finished"),
        }
    }
}

/// A node that was blocked when a deadlock was found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Blocked {
    /// The node.
    pub node: NodeId,
    /// Its emulated time when it blocked.
    pub time: Cycle,
    /// What it waits for.
    pub reason: WaitReason,
}

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum SimError {
    /// A node's firmware did something the machine cannot complete.
    Fault {
        /// The node.
        node: NodeId,
        /// The node's emulated time.
        time: Cycle,
        /// What happened.
        fault: Fault,
    },
    /// A node's firmware panicked (a bug in the firmware source).
    FirmwarePanic {
        /// The node.
        node: NodeId,
        /// The node's emulated time.
        time: Cycle,
        /// The panic message.
        message: String,
    },
    /// A node ran past the configured cycle limit.
    Runaway {
        /// The node.
        node: NodeId,
        /// The node's emulated time.
        time: Cycle,
        /// The limit.
        limit: Cycle,
    },
    /// Every node is blocked and no event is pending: nothing can ever happen again.
    Deadlock {
        /// The latest time any node reached.
        time: Cycle,
        /// Each blocked node and what it waits for.
        blocked: Vec<Blocked>,
    },
    /// The run was asked to stop from outside (the user's Ctrl-C, through
    /// `Network::set_stop`): what it produced so far is kept like after any other error.
    Interrupted {
        /// The scheduler's time when it noticed (the earliest pending activity).
        time: Cycle,
    },
    /// The network or a device was configured in a way that cannot run.
    Config(String),
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let at = |f: &mut fmt::Formatter<'_>, node: &NodeId, time: &Cycle| {
            write!(f, "node {node} at cycle {time} ({:.3} µs)", micros(*time))
        };
        match self {
            SimError::Fault { node, time, fault } => {
                at(f, node, time)?;
                write!(f, ": {fault}")
            }
            SimError::FirmwarePanic {
                node,
                time,
                message,
            } => {
                at(f, node, time)?;
                write!(f, ": firmware panicked: {message}")
            }
            SimError::Interrupted { time } => {
                write!(f, "interrupted at cycle {time} ({:.3} µs)", micros(*time))
            }
            SimError::Runaway { node, time, limit } => {
                at(f, node, time)?;
                write!(f, ": ran past the cycle limit of {limit} cycles")
            }
            SimError::Deadlock { time, blocked } => {
                write!(
                    f,
                    "deadlock at cycle {time} ({:.3} µs): every node is blocked",
                    micros(*time)
                )?;
                for b in blocked {
                    write!(
                        f,
                        "\n  node {} (since cycle {}): {}",
                        b.node, b.time, b.reason
                    )?;
                }
                Ok(())
            }
            SimError::Config(msg) => write!(f, "configuration: {msg}"),
        }
    }
}

impl std::error::Error for SimError {}
