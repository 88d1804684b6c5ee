//! Timers 0 and 1: register addresses and control bits.
//!
//! `c40-facts.md` §1.2 (addresses) and §6 "Timers" (control bits from Helios
//! `c40mmap.m`; counting behaviour from the C3x User's Guide, which the C4x shares).
//! With CLKSRC = 1 the counter is clocked at H1/2; when it reaches the period it resets
//! to 0 and raises TINTn.

use crate::memmap::Addr;

/// Number of timers.
pub const TIMERS: u8 = 2;
/// Timer 0 control register.
pub const TIMER0: Addr = 0x0010_0020;
/// Timer 1 control register.
pub const TIMER1: Addr = 0x0010_0030;

/// A timer's registers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TimerReg {
    /// Global control register.
    Control,
    /// Counter register.
    Counter,
    /// Period register.
    Period,
}

/// Address of timer `n`'s control register.
pub const fn control(n: u8) -> Addr {
    if n == 0 {
        TIMER0
    } else {
        TIMER1
    }
}
/// Address of timer `n`'s counter register.
pub const fn counter(n: u8) -> Addr {
    control(n) + 4
}
/// Address of timer `n`'s period register.
pub const fn period(n: u8) -> Addr {
    control(n) + 8
}

/// Decodes a timer register address.
pub const fn decode(addr: Addr) -> Option<(u8, TimerReg)> {
    let (n, off) = match addr {
        0x0010_0020..=0x0010_002F => (0, addr - TIMER0),
        0x0010_0030..=0x0010_003F => (1, addr - TIMER1),
        _ => return None,
    };
    match off {
        0 => Some((n, TimerReg::Control)),
        4 => Some((n, TimerReg::Counter)),
        8 => Some((n, TimerReg::Period)),
        _ => None,
    }
}

/// Timer global control register bits (facts §6).
pub mod ctrl {
    /// FUNC: 1 = TCLK pin is a timer pin, 0 = general-purpose I/O.
    pub const FUNC: u32 = 1 << 0;
    /// I/O: direction of TCLK in I/O mode.
    pub const IO: u32 = 1 << 1;
    /// DATOUT: data driven on TCLK.
    pub const DATOUT: u32 = 1 << 2;
    /// DATIN: data read from TCLK.
    pub const DATIN: u32 = 1 << 3;
    /// GO: writing 1 resets and starts the counter (reads back 0).
    pub const GO: u32 = 1 << 6;
    /// HLD (active low): 0 holds the counter.
    pub const HLD: u32 = 1 << 7;
    /// C/P: 1 = clock mode (50 % square wave), 0 = pulse mode.
    pub const CP: u32 = 1 << 8;
    /// CLKSRC: 1 = internal clock (H1/2).
    pub const CLKSRC: u32 = 1 << 9;
    /// INV: invert the output.
    pub const INV: u32 = 1 << 10;
    /// TSTAT: the timer output status.
    pub const TSTAT: u32 = 1 << 11;
    /// The counter runs when GO has been written and HLD is 1.
    pub const RUNNING: u32 = HLD | CLKSRC;
}

/// H1 cycles per counter increment with the internal clock (CLKSRC = 1): the counter is
/// clocked at H1/2 (facts §6, UG3 p. 386).
pub const H1_PER_TICK: u64 = 2;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_match_facts() {
        assert_eq!(
            (control(0), counter(0), period(0)),
            (0x100020, 0x100024, 0x100028)
        );
        assert_eq!(
            (control(1), counter(1), period(1)),
            (0x100030, 0x100034, 0x100038)
        );
        assert_eq!(decode(0x100034), Some((1, TimerReg::Counter)));
        assert_eq!(decode(0x100021), None);
    }
}
