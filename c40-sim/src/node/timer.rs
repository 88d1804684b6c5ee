//! Timers 0 and 1 (C4x User's Guide, timer chapter; `c40-facts.md` §6 "Timers").
//!
//! With the internal clock (CLKSRC = 1) the counter is incremented every H1/2, i.e. every
//! 2 H1 cycles. When it reaches the period register it resets to 0 and raises TINTn,
//! which sets the TINTn flag in IIF. Writing GO = 1 resets the counter to 0 and starts
//! it; HLD = 0 holds it. The model is lazy: it keeps the time the counter was last set
//! and computes the counter and the expiries from the current time, so a running timer
//! costs nothing between machine calls.
//!
//! Choices where the sources are silent (recorded in `docs/execution-model.md`):
//! * a period of 0 never expires (the counter would otherwise reset on every tick and
//!   flood the processor with interrupts, which no firmware relies on);
//! * the external clock (CLKSRC = 0) is not modelled: the counter does not move;
//! * TSTAT and the TCLK pin are not modelled (nothing on the PPDS is wired to them in
//!   the sources read).

use crate::time::{Cycle, NEVER};
use c40::periph::timer::{ctrl, H1_PER_TICK};

/// One timer.
#[derive(Clone, Debug)]
pub struct Timer {
    control: u32,
    period: u32,
    /// Counter value at `base_time`.
    base_count: u32,
    /// When the counter was last set (by GO or a counter write).
    base_time: Cycle,
    /// The next time the counter reaches the period, or NEVER.
    next_expiry: Cycle,
    /// Expiries so far (for tests and reports).
    pub expiries: u64,
}

impl Default for Timer {
    /// A timer in reset state: stopped.
    fn default() -> Self {
        Timer {
            control: 0,
            period: 0,
            base_count: 0,
            base_time: 0,
            next_expiry: NEVER,
            expiries: 0,
        }
    }
}

impl Timer {
    fn running(&self) -> bool {
        self.control & ctrl::RUNNING == ctrl::RUNNING && self.period != 0
    }

    fn count_at(&self, now: Cycle) -> u32 {
        if self.control & ctrl::RUNNING != ctrl::RUNNING {
            return self.base_count;
        }
        let ticks = (now.saturating_sub(self.base_time)) / H1_PER_TICK;
        if self.period == 0 {
            return self.base_count.wrapping_add(ticks as u32);
        }
        let total = self.base_count as u64 + ticks;
        if self.base_count < self.period {
            (total % self.period as u64) as u32
        } else {
            // A counter written above the period counts up and wraps at 2^32 before it
            // can meet the period.
            total as u32
        }
    }

    fn schedule(&mut self, now: Cycle) {
        self.next_expiry = if self.running() {
            let c = self.count_at(now);
            let to_go = if c < self.period {
                (self.period - c) as u64
            } else {
                (u32::MAX - c) as u64 + 1 + self.period as u64
            };
            // Align on the tick grid that started at base_time.
            let since = now.saturating_sub(self.base_time) % H1_PER_TICK;
            now - since + to_go * H1_PER_TICK
        } else {
            NEVER
        };
    }

    /// Brings the timer to `now`. Returns whether it expired at least once since the last
    /// call (the TINT flag is set then).
    pub fn advance(&mut self, now: Cycle) -> bool {
        if now < self.next_expiry {
            return false;
        }
        let interval = self.period as u64 * H1_PER_TICK;
        let n = (now - self.next_expiry) / interval + 1;
        self.expiries += n;
        // Re-base at the last expiry so the counter reads correctly afterwards.
        let last = self.next_expiry + (n - 1) * interval;
        self.base_time = last;
        self.base_count = 0;
        self.next_expiry = last + interval;
        true
    }

    /// The next time the timer will expire (NEVER if it is stopped).
    pub fn next_expiry(&self) -> Cycle {
        self.next_expiry
    }

    /// Reads a register at `now` (the caller has advanced the timer to `now`).
    pub fn read(&self, reg: c40::periph::timer::TimerReg, now: Cycle) -> u32 {
        use c40::periph::timer::TimerReg::*;
        match reg {
            // GO reads back as 0 (it is a strobe).
            Control => self.control & !ctrl::GO,
            Counter => self.count_at(now),
            Period => self.period,
        }
    }

    /// Writes a register at `now` (the caller has advanced the timer to `now`).
    pub fn write(&mut self, reg: c40::periph::timer::TimerReg, value: u32, now: Cycle) {
        use c40::periph::timer::TimerReg::*;
        match reg {
            Control => {
                let count = self.count_at(now);
                self.base_count = count;
                self.base_time = now;
                self.control = value & !ctrl::GO;
                if value & ctrl::GO != 0 {
                    self.base_count = 0;
                }
            }
            Counter => {
                self.base_count = value;
                self.base_time = now;
            }
            Period => {
                self.base_count = self.count_at(now);
                self.base_time = now;
                self.period = value;
            }
        }
        self.schedule(now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use c40::periph::timer::TimerReg;

    fn started(period: u32, at: Cycle) -> Timer {
        let mut t = Timer::default();
        t.write(TimerReg::Period, period, at);
        t.write(TimerReg::Control, ctrl::GO | ctrl::HLD | ctrl::CLKSRC, at);
        t
    }

    #[test]
    fn expires_every_period_ticks_of_two_cycles() {
        let mut t = started(10, 100);
        assert_eq!(t.next_expiry(), 120);
        assert!(!t.advance(119));
        assert_eq!(t.read(TimerReg::Counter, 119), 9);
        assert!(t.advance(120));
        assert_eq!(t.read(TimerReg::Counter, 120), 0);
        assert_eq!(t.next_expiry(), 140);
        // Several expiries at once collapse into one flag but are all counted.
        assert!(t.advance(200));
        assert_eq!(t.expiries, 5);
        assert_eq!(t.read(TimerReg::Counter, 201), 0);
        assert_eq!(t.read(TimerReg::Counter, 202), 1);
    }

    #[test]
    fn hold_stops_and_period_zero_never_expires() {
        let t = started(0, 0);
        assert_eq!(t.next_expiry(), NEVER);
        let mut t2 = started(4, 0);
        t2.write(TimerReg::Control, ctrl::CLKSRC, 3); // HLD = 0
        assert_eq!(t2.next_expiry(), NEVER);
        assert_eq!(t2.read(TimerReg::Counter, 50), 1);
        assert_eq!(t.read(TimerReg::Control, 0) & ctrl::GO, 0);
    }
}
