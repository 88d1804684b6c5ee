//! Communication ports: register addresses and the CPCR bit layout.
//!
//! C4x User's Guide chapter 12 as summarised in `c40-facts.md` §2.1: each of the six
//! ports has a control register (CPCR) and an input and an output FIFO of 8 words each,
//! at `0x100040 + 0x10·n` (CPCR), `+1` (input FIFO, read) and `+2` (output FIFO, write).

use crate::memmap::Addr;

/// Number of comm ports.
pub const PORTS: u8 = 6;
/// Depth of each input and each output FIFO, in words (facts §2.1, UG4-dp 363).
pub const FIFO_WORDS: u32 = 8;

/// Base of comm port 0's register block.
pub const BASE: Addr = 0x0010_0040;
/// Distance between two ports' register blocks.
pub const STRIDE: Addr = 0x10;

/// A comm port's registers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum PortReg {
    /// Port control register.
    Cpcr,
    /// Input FIFO (reading pops a word).
    InputFifo,
    /// Output FIFO (writing pushes a word).
    OutputFifo,
}

/// Address of port `n`'s control register.
pub const fn cpcr(n: u8) -> Addr {
    BASE + STRIDE * n as Addr
}
/// Address of port `n`'s input FIFO.
pub const fn input_fifo(n: u8) -> Addr {
    cpcr(n) + 1
}
/// Address of port `n`'s output FIFO.
pub const fn output_fifo(n: u8) -> Addr {
    cpcr(n) + 2
}

/// Decodes a comm-port register address.
pub const fn decode(addr: Addr) -> Option<(u8, PortReg)> {
    let off = addr.wrapping_sub(BASE);
    if off >= STRIDE * PORTS as Addr {
        return None;
    }
    let port = (off / STRIDE) as u8;
    match off % STRIDE {
        0 => Some((port, PortReg::Cpcr)),
        1 => Some((port, PortReg::InputFifo)),
        2 => Some((port, PortReg::OutputFifo)),
        _ => None,
    }
}

/// CPCR bit layout (facts §2.1, from Helios `c40mmap.m` and UG4-hk 366).
pub mod cpcr {
    /// PORT DIR: 0 = this end owns the token (output), 1 = input (no token).
    pub const PORT_DIR: u32 = 1 << 2;
    /// ICH: input channel halt (write 1 to halt input).
    pub const ICH: u32 = 1 << 3;
    /// OCH: output channel halt.
    pub const OCH: u32 = 1 << 4;
    /// OUTPUT LEVEL field shift.
    pub const OUTPUT_LEVEL_SHIFT: u32 = 5;
    /// INPUT LEVEL field shift.
    pub const INPUT_LEVEL_SHIFT: u32 = 9;
    /// OUTPUT LEVEL field mask.
    pub const OUTPUT_LEVEL: u32 = 0xF << OUTPUT_LEVEL_SHIFT;
    /// INPUT LEVEL field mask.
    pub const INPUT_LEVEL: u32 = 0xF << INPUT_LEVEL_SHIFT;
    /// Bits the firmware may write (the halt bits); the others are status.
    pub const WRITABLE: u32 = ICH | OCH;

    /// Encodes a FIFO level: 0000 empty, 0001–0111 for 1–7 words, 1111 full (8 words).
    /// UG4-hk 366. So the top bit of the field is set exactly when the FIFO is full.
    pub const fn encode_level(words: u32) -> u32 {
        if words >= super::FIFO_WORDS {
            0xF
        } else {
            words
        }
    }

    /// Decodes a level field back to a word count.
    pub const fn decode_level(field: u32) -> u32 {
        if field == 0xF {
            super::FIFO_WORDS
        } else {
            field & 0x7
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_match_facts() {
        assert_eq!(cpcr(0), 0x100040);
        assert_eq!(input_fifo(0), 0x100041);
        assert_eq!(output_fifo(5), 0x100092);
        assert_eq!(decode(0x100071), Some((3, PortReg::InputFifo)));
        assert_eq!(decode(0x100043), None);
        assert_eq!(decode(0x1000A0), None);
    }

    #[test]
    fn level_encoding_sets_the_top_bit_only_when_full() {
        for w in 0..=8 {
            let f = cpcr::encode_level(w);
            assert_eq!(cpcr::decode_level(f), w);
            assert_eq!(f & 0x8 != 0, w == 8);
        }
        // HEL-HYDRA tests CPCR & 0x100 for "output FIFO full".
        assert_eq!(
            cpcr::encode_level(8) << cpcr::OUTPUT_LEVEL_SHIFT & 0x100,
            0x100
        );
    }
}
