//! Emulated time.
//!
//! The unit is the H1 cycle of a 'C40-50: 40 ns, the thesis's "40-ns instruction cycle"
//! (thesis §2.1.1; facts §6 "Clocks": H1 = CLKIN/2, 50 MHz CLKIN). Every clock in the
//! emulator counts whole cycles; rates that are not whole cycles (the 166 KB/s printer
//! port) are derived from exact rational arithmetic so that they do not drift.

/// A point in emulated time or a duration, in H1 cycles.
pub type Cycle = u64;

/// Nanoseconds per H1 cycle of a 'C40-50.
pub const NS_PER_CYCLE: u64 = 40;

/// H1 cycles per second (25 MHz).
pub const CYCLES_PER_SECOND: u64 = 1_000_000_000 / NS_PER_CYCLE;

/// Emulated seconds of a cycle count.
#[inline]
pub fn seconds(c: Cycle) -> f64 {
    c as f64 / CYCLES_PER_SECOND as f64
}

/// Emulated microseconds of a cycle count.
#[inline]
pub fn micros(c: Cycle) -> f64 {
    c as f64 * NS_PER_CYCLE as f64 / 1000.0
}

/// A time "never": later than any event of a run.
pub const NEVER: Cycle = Cycle::MAX;

/// The time of the `n`-th event of a periodic process with a period of `num/den` cycles,
/// rounded up to a whole cycle: `ceil(n·num/den)`. Computing each event from `n`, not by
/// adding a rounded period, keeps long runs from drifting. In 64 bits while `n·num` fits
/// (the printer-port card asks for one on every byte), in 128 beyond.
#[inline]
pub const fn rational_tick(n: u64, num: u64, den: u64) -> Cycle {
    match n.checked_mul(num) {
        Some(p) => p.div_ceil(den),
        None => (n as u128 * num as u128).div_ceil(den as u128) as Cycle,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_64_bit_path_is_the_128_bit_formula() {
        // Both sides of the point where n·25e6 stops fitting in 64 bits, and the
        // ordinary range, at the thesis's printer-port rate and at awkward ones.
        let wide =
            |n: u64, num: u64, den: u64| (n as u128 * num as u128).div_ceil(den as u128) as Cycle;
        let edge = u64::MAX / CYCLES_PER_SECOND;
        for den in [1, 7, 166_000, 166_667, CYCLES_PER_SECOND] {
            for n in (0..2_000).chain([edge - 1, edge, edge + 1, u64::MAX / 2, u64::MAX]) {
                assert_eq!(
                    rational_tick(n, CYCLES_PER_SECOND, den),
                    wide(n, CYCLES_PER_SECOND, den),
                    "rate {den}, byte {n}"
                );
            }
        }
    }

    #[test]
    fn rational_ticks_do_not_drift() {
        // 166 000 bytes/s at 25 MHz: 25e6/166e3 = 150.602… cycles per byte.
        let (num, den) = (CYCLES_PER_SECOND, 166_000);
        assert_eq!(rational_tick(166_000, num, den), CYCLES_PER_SECOND);
        assert_eq!(rational_tick(1, num, den), 151);
        assert_eq!(rational_tick(0, num, den), 0);
        assert!((micros(25) - 1.0).abs() < 1e-12);
    }
}
