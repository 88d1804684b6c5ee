//! Cycle-approximate emulator of TMS320C40 nodes and the network between them.
#![warn(missing_docs)]
