//! The message protocol of the thesis's parallel ray tracer (thesis §4.4.1, Appendix B
//! `cpuint()`), shared by the root and node firmware, the PC program and the trace
//! inspector.
//!
//! Every message starts with a four-word header — destination node, type, source node,
//! payload length — followed by `length` payload words, all sent word by word through a
//! comm port:
//!
//! ```text
//!  word 0        1      2        3        4 …
//!  ┌───────────┬──────┬────────┬────────┬──────────────────┐
//!  │destination│ type │ source │ length │ payload (length) │
//!  └───────────┴──────┴────────┴────────┴──────────────────┘
//! ```
//!
//! "The source and destination node ID are unnecessary due to the direct connectivity
//! of every processor, but allow for easier porting to a larger network" (§4.4.1): a
//! node that receives a message for another node forwards it, header and payload, on the
//! port its route table gives (`cpuint` calls `forward(dnode, port)`).
//!
//! The thesis does not give the numeric codes of its message types; they are assigned
//! here, once. The PC's scene commands keep the characters the thesis's root parses
//! (`c_parse(len, port, 'F')` …).
#![no_std]
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod mailbox;
pub mod message;
pub mod motion;
pub mod net;
pub mod pool;
pub mod port;
pub mod tiles;

pub use message::{Header, MsgType, HEADER_WORDS, OBJ_PART_WORDS, PC};
pub use net::{NetConfig, MAX_NODES, NO_ROUTE};
