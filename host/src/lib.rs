//! The PC side of the PPDS.
#![warn(missing_docs)]

pub mod image;
pub mod nff;
pub mod reference;
pub mod scene;
pub mod spd;
pub mod trace;
