//! The DMA coprocessor: channel register addresses and the channel control register.
//!
//! `c40-facts.md` §1.2 (channel blocks of nine registers at `0x1000A0 + 0x10·n`) and
//! §3.1 (control register fields, from Helios `c40mmap.m`, `cats_c40.h` and the C4x
//! User's Guide tables UG4-hk 313/315).

use crate::memmap::Addr;

/// Number of DMA channels.
pub const CHANNELS: u8 = 6;
/// Base of channel 0's register block.
pub const BASE: Addr = 0x0010_00A0;
/// Distance between two channels' register blocks.
pub const STRIDE: Addr = 0x10;

/// The nine registers of a channel, in address order (facts §1.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum DmaReg {
    /// Channel control register.
    Control = 0,
    /// Source address.
    Source = 1,
    /// Source address index.
    SourceIndex = 2,
    /// Transfer counter.
    Count = 3,
    /// Destination address.
    Destination = 4,
    /// Destination address index.
    DestinationIndex = 5,
    /// Link pointer (autoinitialisation).
    Link = 6,
    /// Auxiliary transfer counter (split mode).
    AuxCount = 7,
    /// Auxiliary link pointer (split mode).
    AuxLink = 8,
}

impl DmaReg {
    /// All nine registers in address order.
    pub const ALL: [DmaReg; 9] = [
        DmaReg::Control,
        DmaReg::Source,
        DmaReg::SourceIndex,
        DmaReg::Count,
        DmaReg::Destination,
        DmaReg::DestinationIndex,
        DmaReg::Link,
        DmaReg::AuxCount,
        DmaReg::AuxLink,
    ];
}

/// Address of register `reg` of channel `ch`.
pub const fn reg(ch: u8, reg: DmaReg) -> Addr {
    BASE + STRIDE * ch as Addr + reg as Addr
}

/// Decodes a DMA register address.
pub const fn decode(addr: Addr) -> Option<(u8, DmaReg)> {
    let off = addr.wrapping_sub(BASE);
    if off >= STRIDE * CHANNELS as Addr {
        return None;
    }
    let i = (off % STRIDE) as usize;
    if i >= 9 {
        return None;
    }
    Some(((off / STRIDE) as u8, DmaReg::ALL[i]))
}

/// Channel control register fields (facts §3.1).
pub mod ctrl {
    /// DMA PRI (bits 0–1): CPU/DMA priority. 00 CPU, 01 rotating, 11 DMA.
    pub const PRI: (u32, u32) = (0, 2);
    /// TRANSFER MODE (bits 2–3).
    pub const TRANSFER_MODE: (u32, u32) = (2, 2);
    /// AUX TRANSFER MODE (bits 4–5).
    pub const AUX_TRANSFER_MODE: (u32, u32) = (4, 2);
    /// SYNCH MODE bit 6: source (read) synchronisation.
    pub const READ_SYNC: u32 = 1 << 6;
    /// SYNCH MODE bit 7: destination (write) synchronisation.
    pub const WRITE_SYNC: u32 = 1 << 7;
    /// AUTOINIT STATIC: the link pointer is not incremented during autoinitialisation.
    pub const AUTOINIT_STATIC: u32 = 1 << 8;
    /// AUX AUTOINIT STATIC.
    pub const AUX_AUTOINIT_STATIC: u32 = 1 << 9;
    /// AUTOINIT SYNCH: autoinitialisation reads wait on the same sync interrupt.
    pub const AUTOINIT_SYNC: u32 = 1 << 10;
    /// AUX AUTOINIT SYNCH.
    pub const AUX_AUTOINIT_SYNC: u32 = 1 << 11;
    /// READ BIT REV: bit-reversed source addressing.
    pub const READ_BIT_REV: u32 = 1 << 12;
    /// WRITE BIT REV: bit-reversed destination addressing.
    pub const WRITE_BIT_REV: u32 = 1 << 13;
    /// SPLIT MODE: primary half transmits to, auxiliary half receives from, COM PORT.
    pub const SPLIT_MODE: u32 = 1 << 14;
    /// COM PORT (bits 15–17): the port used in split mode (3 bits; facts §3.1 notes a
    /// Helios macro that wrongly masks it to 2 bits).
    pub const COM_PORT: (u32, u32) = (15, 3);
    /// TCC: raise TCINT when the transfer counter reaches 0.
    pub const TCC: u32 = 1 << 18;
    /// AUX TCC.
    pub const AUX_TCC: u32 = 1 << 19;
    /// TCINT flag.
    pub const TCINT: u32 = 1 << 20;
    /// AUX TCINT flag.
    pub const AUX_TCINT: u32 = 1 << 21;
    /// START (bits 22–23).
    pub const START: (u32, u32) = (22, 2);
    /// AUX START (bits 24–25).
    pub const AUX_START: (u32, u32) = (24, 2);
    /// STATUS (bits 26–27, read only).
    pub const STATUS: (u32, u32) = (26, 2);
    /// AUX STATUS (bits 28–29, read only).
    pub const AUX_STATUS: (u32, u32) = (28, 2);
    /// PRIORITY MODE (bit 30, channel 0 only).
    pub const PRIORITY_MODE: u32 = 1 << 30;

    /// Extracts a `(lsb, width)` field.
    pub const fn get(word: u32, (lsb, width): (u32, u32)) -> u32 {
        (word >> lsb) & ((1 << width) - 1)
    }
    /// Replaces a `(lsb, width)` field.
    pub const fn set(word: u32, (lsb, width): (u32, u32), value: u32) -> u32 {
        let mask = ((1 << width) - 1) << lsb;
        (word & !mask) | ((value << lsb) & mask)
    }

    /// START / STATUS values (UG4-hk 315).
    pub mod start {
        /// Reset or abort.
        pub const RESET: u32 = 0b00;
        /// Halt at the next read or write boundary.
        pub const HALT_RW: u32 = 0b01;
        /// Halt at a transfer boundary (also the state after a mode-01 completion).
        pub const HALT_TRANSFER: u32 = 0b10;
        /// Start or continue.
        pub const RUN: u32 = 0b11;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_match_facts() {
        assert_eq!(reg(0, DmaReg::Control), 0x1000A0);
        assert_eq!(reg(5, DmaReg::AuxLink), 0x1000F8);
        assert_eq!(decode(0x1000B6), Some((1, DmaReg::Link)));
        assert_eq!(decode(0x1000A9), None);
    }

    #[test]
    fn app_note_control_words_decode_as_facts_say() {
        // Facts §3.2: 0x0004054B = PRI 11, TRANSFER MODE 10, read sync, AUTOINIT STATIC,
        // AUTOINIT SYNCH, TCC, START 00. 0x00C4054B is the same with START = 11.
        let w = 0x0004_054B;
        assert_eq!(ctrl::get(w, ctrl::PRI), 0b11);
        assert_eq!(ctrl::get(w, ctrl::TRANSFER_MODE), 0b10);
        assert!(w & ctrl::READ_SYNC != 0 && w & ctrl::WRITE_SYNC == 0);
        assert!(w & ctrl::AUTOINIT_STATIC != 0 && w & ctrl::AUTOINIT_SYNC != 0);
        assert!(w & ctrl::TCC != 0);
        assert_eq!(ctrl::get(w, ctrl::START), ctrl::start::RESET);
        assert_eq!(ctrl::set(w, ctrl::START, ctrl::start::RUN), 0x00C4_054B);
        let stop = 0x00C4_0047;
        assert_eq!(ctrl::get(stop, ctrl::TRANSFER_MODE), 0b01);
    }
}
