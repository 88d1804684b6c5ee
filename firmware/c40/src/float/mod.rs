//! The C40 floating-point formats (C4x User's Guide, "Data formats"; `c40-facts.md` §5).
//!
//! Three formats share one idea: the value is `01.f × 2^e` for sign 0 and `10.f × 2^e`
//! for sign 1 (a two's-complement mantissa with an implied bit), and zero is the most
//! negative exponent, −128.

mod extended;

pub use extended::F40;
