//! The PC side of the PPDS.
#![warn(missing_docs)]
