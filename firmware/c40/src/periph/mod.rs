//! Register layouts of the on-chip peripherals: addresses and bit fields shared by the
//! firmware (which programs them) and the emulator (which models them).
//!
//! One file per hardware block, as the C4x User's Guide has one chapter per block:
//! [`commport`] (chapter 12, communication ports), [`dma`] (DMA coprocessor) and
//! [`timer`] (timers). Addresses from `c40-facts.md` §1.2.

pub mod commport;
pub mod dma;
pub mod timer;

use crate::memmap::Addr;

/// Global memory interface control register (GBCR). Its field layout is not in the
/// sources read (facts §1.2): the emulator keeps it as plain 32-bit storage.
pub const GBCR: Addr = 0x0010_0000;
/// Local memory interface control register (LBCR); see [`GBCR`].
pub const LBCR: Addr = 0x0010_0004;

/// What an on-chip peripheral address is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PeripheralReg {
    /// GBCR.
    Gbcr,
    /// LBCR.
    Lbcr,
    /// A timer register.
    Timer(u8, timer::TimerReg),
    /// A comm-port register.
    CommPort(u8, commport::PortReg),
    /// A DMA channel register.
    Dma(u8, dma::DmaReg),
}

impl PeripheralReg {
    /// Decodes a peripheral-space address, or `None` if no register is there.
    pub const fn decode(addr: Addr) -> Option<PeripheralReg> {
        if addr == GBCR {
            return Some(PeripheralReg::Gbcr);
        }
        if addr == LBCR {
            return Some(PeripheralReg::Lbcr);
        }
        if let Some((t, r)) = timer::decode(addr) {
            return Some(PeripheralReg::Timer(t, r));
        }
        if let Some((p, r)) = commport::decode(addr) {
            return Some(PeripheralReg::CommPort(p, r));
        }
        if let Some((c, r)) = dma::decode(addr) {
            return Some(PeripheralReg::Dma(c, r));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_documented_register_decodes_and_nothing_else() {
        let mut found = 0;
        for addr in crate::memmap::PERIPHERAL_BASE..crate::memmap::PERIPHERAL_BASE + 0x100 {
            if PeripheralReg::decode(addr).is_some() {
                found += 1;
            }
        }
        // 2 bus-control + 2 timers × 3 + 6 ports × 3 + 6 DMA channels × 9.
        assert_eq!(found, 2 + 6 + 18 + 54);
    }
}
