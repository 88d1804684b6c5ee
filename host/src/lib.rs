//! The PC side of the PPDS.
#![warn(missing_docs)]

pub mod bench;
pub mod chart;
pub mod holders;
pub mod image;
pub mod model;
pub mod nff;
pub mod pc;
pub mod reference;
pub mod report;
pub mod routes;
pub mod run;
pub mod scene;
pub mod spd;
pub mod sweep;
pub mod trace;
