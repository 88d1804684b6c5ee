//! RCPF and RSQRF seeds, and reciprocal, division and square root by Newton–Raphson, the
//! way the TI/GCC C40 runtime computed them (facts §5.4: GCC's `___divqf3` takes an RCPF
//! seed, two Newton–Raphson steps, "16 bits accuracy" then "32 bits accuracy", a multiply
//! by the dividend and RND; its inline square root does RSQRF, two steps, a multiply and
//! RND).
//!
//! # The seed model (UNCONFIRMED; facts §5.4 suggests it)
//! The C40's RCPF and RSQRF are single-cycle and about 8 bits accurate; their exact bit
//! algorithm is not public. The model here is the exact `1/x` (or `1/√x`) **truncated
//! to 8 fraction bits**: the two's-complement mantissa is floored to a multiple of 2^−8
//! and its low 23 mantissa bits are zero. So the seed `s` satisfies
//! `1 − 2^−8 < s·x ≤ 1` for `x > 0` and `1 ≤ s·x < 1 + 2^−8` for `x < 0` (RCPF), and
//! `1 − 2^−8 < s·√x ≤ 1` (RSQRF). Special cases, also choices:
//!
//! | operand | RCPF | RSQRF |
//! |---|---|---|
//! | zero | [`F40::MAX`], V, LV | [`F40::MAX`], V, LV |
//! | negative | `1/x` as above | zero (Z): so the square-root sequence gives 0 for a negative operand with no compare |
//! | `|x| > 2^127` (1/x below 2^−127) | zero, UF, LUF | — (never out of range) |
//!
//! # Cycle counts
//! Every instruction below is single-cycle (facts §6); `2.0`, `1.5` and `0.5` are short
//! immediates (no constant-pool load). The counts are
//! [`crate::cost::op::recip_cycles`], [`div_cycles`](crate::cost::op::div_cycles) and
//! [`sqrt_cycles`](crate::cost::op::sqrt_cycles); a test checks that the sequences
//! executed here have those lengths.

use super::extended::{make, parts, OVERFLOW};
use super::{Flags, F40};

/// 2.0, 1.5 and 0.5 (short immediates 0x1000, 0x0400, 0xF000).
const TWO: F40 = F40::from_parts(1, 0);
const THREE_HALVES: F40 = F40::from_parts(0, 0x4000_0000);
const HALF: F40 = F40::from_parts(-1, 0);

/// `floor(2^40 / d)` for `d ∈ [2^31, 2^32]`, by one `f64` division. Exact: the true
/// quotient lies in `[2^8, 2^9]`; when it is not an integer it is at least `1/d ≥
/// 2^−32` from the next one, and the correctly rounded `f64` quotient is within
/// 2^−44 of it, so truncation gives the floor. (`tests::seed_divisions_are_exact`
/// checks it against integer division.)
#[inline(always)]
fn floor_2_40_div(d: u64) -> u64 {
    ((1u64 << 40) as f64 / d as f64) as u64
}

/// `ceil(2^40 / d)` for `d ∈ [2^31, 2^32]`, by the same argument.
#[inline(always)]
fn ceil_2_40_div(d: u64) -> u64 {
    let q = (1u64 << 40) as f64 / d as f64;
    let t = q as u64;
    t + ((t as f64) < q) as u64
}

/// For `n ∈ [2^32, 2^34)` in bucket `i = (n >> 24) − 256`: `floor(√(2^50 / n))` at the
/// top of the bucket, a lower bound of the bucket's values. Across one bucket the value
/// changes by at most 1 (checked by `tests::rsqrf_table_needs_one_correction`).
const RSQRF_TABLE: [u16; 768] = {
    let mut t = [0u16; 768];
    let mut i = 0;
    while i < 768 {
        let top = ((257 + i as u64) << 24) - 1;
        t[i] = ((1u64 << 50) / top).isqrt() as u16;
        i += 1;
    }
    t
};

/// `floor(√(2^50 / n)) = floor(2^25/√n)` for `n ∈ [2^32, 2^34)`: the table's lower
/// bound, plus one if `(y + 1)²·n ≤ 2^50` (exact integer check; the product is below
/// 2^53).
#[inline(always)]
fn rsqrt_2_25(n: u64) -> u64 {
    let i = ((n >> 24) as usize).wrapping_sub(256).min(767);
    let y = RSQRF_TABLE[i] as u64;
    y + ((y + 1) * (y + 1) * n <= 1 << 50) as u64
}

#[inline(always)]
fn rcpf_core(x: F40) -> (F40, u32) {
    if x.is_zero() {
        return (F40::MAX, OVERFLOW);
    }
    let (m, e) = parts(x);
    // x = m·2^(e−31). 1/x = (2^40/m)/2^8 · 2^(−e−1): the quotient, floored to an integer,
    // is the mantissa with 8 fraction bits (the 31-bit working mantissa is it << 23).
    let y = if m > 0 {
        floor_2_40_div(m as u64) as i64 // ∈ (2^8, 2^9]
    } else {
        // Floor of a negative quotient: −ceil(2^40 / |m|) ∈ [−2^9, −2^8], |m| ∈ (2^31, 2^32].
        -(ceil_2_40_div(m.unsigned_abs()) as i64)
    };
    make(y << 23, -e - 1)
}

#[inline(always)]
fn rsqrf_core(x: F40) -> (F40, u32) {
    if x.is_zero() {
        return (F40::MAX, OVERFLOW);
    }
    if x.is_negative() {
        return (F40::ZERO, 0);
    }
    let (m, e) = parts(x);
    // Make the exponent even: x = m'·2^(e'−31), m' ∈ [2^31, 2^33).
    let (m, e) = if e & 1 != 0 { (m << 1, e - 1) } else { (m, e) };
    // x = n·2^(e'−32) with n = 2m' ∈ [2^32, 2^34), so 1/√x = (2^25/√n)·2^(−25 − (e'−32)/2).
    // y = floor(2^25/√n) ∈ [2^8, 2^9] is the mantissa with 8 fraction bits at exponent
    // −1 − e'/2.
    let y = rsqrt_2_25((m as u64) << 1) as i64;
    make(y << 23, -1 - e / 2)
}

impl F40 {
    /// RCPF: the reciprocal seed, about 8 bits (see the module notes for the model and
    /// its special cases). One cycle.
    #[inline]
    pub fn rcpf(self) -> F40 {
        rcpf_core(self).0
    }
    /// RCPF with flags: N, Z; V, LV for a zero operand; UF, LUF when `1/x` is below the
    /// range.
    #[inline]
    pub fn rcpf_flags(self) -> (F40, Flags) {
        let (r, f) = rcpf_core(self);
        (r, Flags::of(r, f))
    }
    /// RSQRF: the reciprocal-square-root seed, about 8 bits. One cycle.
    #[inline]
    pub fn rsqrf(self) -> F40 {
        rsqrf_core(self).0
    }
    /// RSQRF with flags: Z for a negative operand; V, LV for zero.
    #[inline]
    pub fn rsqrf_flags(self) -> (F40, Flags) {
        let (r, f) = rsqrf_core(self);
        (r, Flags::of(r, f))
    }

    /// `1/b` by Newton–Raphson from an RCPF seed, `steps` steps, then RND.
    ///
    /// ```text
    ///         RCPF   R0, R1        ; x0 ≈ 1/b                           1
    /// step:   MPYF3  R0, R1, R2    ; b·x                                 1
    ///         SUBRF  2.0, R2       ; 2 − b·x                             1
    ///         MPYF   R2, R1        ; x·(2 − b·x)                         1
    ///         RND    R1            ; to single precision                 1
    /// ```
    /// `1 + 3·steps + 1` cycles, inline ([`crate::cost::op::recip_cycles`]). Each step
    /// squares the relative error (8 → 16 → ~31 bits, then MPYF's truncation limits it);
    /// the measured errors are in `docs/number-formats.md`. Zero gives the single
    /// maximum (RND of the saturated seed).
    #[inline]
    pub fn recip_nr(self, steps: u32) -> F40 {
        recip_seq(&mut Fast, self, steps)
    }

    /// `a / b` as the C40 runtime's division routine: RCPF seed of `b`, `steps`
    /// Newton–Raphson steps, a multiply by `a`, RND.
    ///
    /// ```text
    ///         CALL   DIVF          ; a in R0, b in R1 (the call and return are 4 + 4)
    ///         RCPF   R1, R2        ; x0 ≈ 1/b                           1
    /// step:   MPYF3  R1, R2, R3    ; b·x                                 1
    ///         SUBRF  2.0, R3       ; 2 − b·x                             1
    ///         MPYF   R3, R2        ; x·(2 − b·x)                         1
    ///         MPYF   R2, R0        ; a·(1/b)                             1
    ///         RND    R0            ;                                     1
    ///         RETS
    /// ```
    /// `1 + 3·steps + 1 + 1 + 8` cycles ([`crate::cost::op::div_cycles`]; 17 for the
    /// runtime's two steps). Division by zero gives `a × MAX` (saturating: ±MAX for
    /// `|a| ≥ 1`, 0 for `a = 0`), never a panic.
    #[inline]
    pub fn div_nr(self, b: F40, steps: u32) -> F40 {
        div_seq(&mut Fast, self, b, steps)
    }

    /// `√v` as the C40 runtime computed it: the RSQRF seed `y ≈ 1/√v`, `steps`
    /// Newton–Raphson steps `y ← y·(1.5 − (v/2)·y²)`, then `v·y` and RND.
    ///
    /// ```text
    ///         CALL   SQRTF         ; v in R0 (the call and return are 4 + 4)
    ///         RSQRF  R0, R1        ; y0 ≈ 1/√v                          1
    ///         MPYF3  0.5, R0, R2   ; h = v/2                             1
    /// step:   MPYF3  R1, R1, R3    ; y²                                  1
    ///         MPYF   R2, R3        ; h·y²                                1
    ///         SUBRF  1.5, R3       ; 1.5 − h·y²                          1
    ///         MPYF   R3, R1        ; y·(1.5 − h·y²)                      1
    ///         MPYF   R1, R0        ; √v = v·y                            1
    ///         RND    R0            ;                                     1
    ///         RETS
    /// ```
    /// `1 + 1 + 4·steps + 1 + 1 + 8` cycles ([`crate::cost::op::sqrt_cycles`]; 20 for two
    /// steps). Zero gives zero (the saturated seed times 0) and a negative operand gives
    /// zero (RSQRF's zero seed), without a compare.
    #[inline]
    pub fn sqrt_nr(self, steps: u32) -> F40 {
        sqrt_seq(&mut Fast, self, steps)
    }
}

/// The instructions the runtime sequences are made of. [`Fast`] executes them; the
/// tests count them, so the documented cycle counts are checked against the code.
trait Exec {
    fn rcpf(&mut self, x: F40) -> F40;
    fn rsqrf(&mut self, x: F40) -> F40;
    fn mpyf(&mut self, a: F40, b: F40) -> F40;
    /// SUBRF `a − b`.
    fn subf(&mut self, a: F40, b: F40) -> F40;
    fn rnd(&mut self, x: F40) -> F40;
}

/// Plain execution (the sequences compile to straight calls of the fast paths).
struct Fast;

impl Exec for Fast {
    #[inline(always)]
    fn rcpf(&mut self, x: F40) -> F40 {
        x.rcpf()
    }
    #[inline(always)]
    fn rsqrf(&mut self, x: F40) -> F40 {
        x.rsqrf()
    }
    #[inline(always)]
    fn mpyf(&mut self, a: F40, b: F40) -> F40 {
        a.mpyf(b)
    }
    #[inline(always)]
    fn subf(&mut self, a: F40, b: F40) -> F40 {
        a.subf(b)
    }
    #[inline(always)]
    fn rnd(&mut self, x: F40) -> F40 {
        x.rnd()
    }
}

/// RCPF and the Newton–Raphson steps `x ← x·(2 − b·x)`.
#[inline(always)]
fn newton_recip<E: Exec>(ex: &mut E, b: F40, steps: u32) -> F40 {
    let mut x = ex.rcpf(b);
    for _ in 0..steps {
        let t = ex.mpyf(b, x);
        let t = ex.subf(TWO, t);
        x = ex.mpyf(x, t);
    }
    x
}

#[inline(always)]
fn recip_seq<E: Exec>(ex: &mut E, b: F40, steps: u32) -> F40 {
    let x = newton_recip(ex, b, steps);
    ex.rnd(x)
}

#[inline(always)]
fn div_seq<E: Exec>(ex: &mut E, a: F40, b: F40, steps: u32) -> F40 {
    let x = newton_recip(ex, b, steps);
    let q = ex.mpyf(a, x);
    ex.rnd(q)
}

#[inline(always)]
fn sqrt_seq<E: Exec>(ex: &mut E, v: F40, steps: u32) -> F40 {
    let mut y = ex.rsqrf(v);
    let h = ex.mpyf(HALF, v);
    for _ in 0..steps {
        let t = ex.mpyf(y, y);
        let t = ex.mpyf(h, t);
        let t = ex.subf(THREE_HALVES, t);
        y = ex.mpyf(y, t);
    }
    let r = ex.mpyf(v, y);
    ex.rnd(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_of_simple_values() {
        assert_eq!(F40::ONE.rcpf(), F40::ONE);
        assert_eq!(F40::from_f64(2.0).rcpf().to_f64(), 0.5);
        assert_eq!(F40::MINUS_ONE.rcpf(), F40::MINUS_ONE);
        assert_eq!(F40::from_f64(-2.0).rcpf().to_f64(), -0.5);
        assert_eq!(F40::from_f64(3.0).rcpf().to_f64(), 341.0 / 1024.0); // 1/3 = 1.333…·2^−2
        assert_eq!(F40::from_f64(-3.0).rcpf().to_f64(), -342.0 / 1024.0); // floored: away from 0
        assert_eq!(F40::ONE.rsqrf(), F40::ONE);
        assert_eq!(F40::from_f64(4.0).rsqrf().to_f64(), 0.5);
        assert_eq!(F40::from_f64(2.0).rsqrf().to_f64(), 362.0 / 512.0);
        assert_eq!(F40::from_f64(-4.0).rsqrf(), F40::ZERO);
        let (r, f) = F40::ZERO.rcpf_flags();
        assert_eq!(r, F40::MAX);
        assert!(f.v());
        let (r, f) = F40::MAX.rcpf_flags();
        assert_eq!(r, F40::ZERO);
        assert!(f.uf());
        assert_eq!(
            F40::from_f64(2f64.powi(127)).rcpf().to_f64(),
            2f64.powi(-127)
        );
        assert_eq!(F40::MIN_POSITIVE.rcpf().to_f64(), 2f64.powi(127));
    }

    #[test]
    fn runtime_routines_on_simple_values() {
        let f = F40::from_f64;
        assert_eq!(f(1.0).div_nr(f(4.0), 2).to_f64(), 0.25);
        assert_eq!(f(6.0).div_nr(f(-3.0), 2).to_f64(), -2.0);
        assert_eq!(f(9.0).sqrt_nr(2).to_f64(), 3.0);
        assert_eq!(
            f(2.0).sqrt_nr(2),
            F40::from_f64_single(core::f64::consts::SQRT_2)
        );
        assert_eq!(f(0.0).sqrt_nr(2), F40::ZERO);
        assert_eq!(f(-9.0).sqrt_nr(2), F40::ZERO);
        assert_eq!(
            f(3.0).div_nr(F40::ZERO, 2).to_f64(),
            F40::from_single(0x7F7F_FFFF).to_f64()
        );
        assert_eq!(F40::ZERO.div_nr(F40::ZERO, 2), F40::ZERO);
    }

    /// Executes like [`Fast`] and counts the instructions.
    struct Count(u32);
    impl Exec for Count {
        fn rcpf(&mut self, x: F40) -> F40 {
            self.0 += 1;
            x.rcpf()
        }
        fn rsqrf(&mut self, x: F40) -> F40 {
            self.0 += 1;
            x.rsqrf()
        }
        fn mpyf(&mut self, a: F40, b: F40) -> F40 {
            self.0 += 1;
            a.mpyf(b)
        }
        fn subf(&mut self, a: F40, b: F40) -> F40 {
            self.0 += 1;
            a.subf(b)
        }
        fn rnd(&mut self, x: F40) -> F40 {
            self.0 += 1;
            x.rnd()
        }
    }

    #[test]
    fn sequences_take_the_cycles_of_the_cost_table() {
        use crate::cost::op;
        let (a, b) = (F40::from_f64(3.0), F40::from_f64(7.0));
        for steps in 0..5 {
            let mut c = Count(0);
            assert_eq!(recip_seq(&mut c, b, steps), b.recip_nr(steps));
            assert_eq!(c.0, op::recip_cycles(steps), "recip, {steps} steps");
            let mut c = Count(0);
            assert_eq!(div_seq(&mut c, a, b, steps), a.div_nr(b, steps));
            assert_eq!(
                c.0 + op::CALL_RETURN,
                op::div_cycles(steps),
                "div, {steps} steps"
            );
            let mut c = Count(0);
            assert_eq!(sqrt_seq(&mut c, b, steps), b.sqrt_nr(steps));
            assert_eq!(
                c.0 + op::CALL_RETURN,
                op::sqrt_cycles(steps),
                "sqrt, {steps} steps"
            );
        }
        assert_eq!(op::DIV, op::div_cycles(op::RUNTIME_NR_STEPS));
        assert_eq!(op::SQRT, op::sqrt_cycles(op::RUNTIME_NR_STEPS));
        assert_eq!(op::RECIP, op::recip_cycles(op::RUNTIME_NR_STEPS));
    }

    #[test]
    fn seed_divisions_are_exact() {
        let mut r: u64 = 0x1234_5678_9ABC_DEF0;
        let check = |d: u64| {
            assert_eq!(floor_2_40_div(d), (1u64 << 40) / d, "floor {d:#x}");
            assert_eq!(ceil_2_40_div(d), (1u64 << 40).div_ceil(d), "ceil {d:#x}");
        };
        for k in 0..=(1u64 << 12) {
            // Every 2^19-wide step of the range, its neighbours, and a random point.
            let d = (1u64 << 31) + (k << 19);
            for dd in [d.saturating_sub(1), d, d + 1] {
                if (1u64 << 31..=1u64 << 32).contains(&dd) {
                    check(dd);
                }
            }
            r = r
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            check((1u64 << 31) + (r >> 33));
        }
        // The divisors of 2^40 in range (exact quotients) and their neighbours.
        for p in 31..=32 {
            check(1u64 << p);
            check((1u64 << p) - 1);
        }
        for q in 256u64..=512 {
            let d = (1u64 << 40) / q;
            for dd in [d - 1, d, d + 1] {
                if (1u64 << 31..=1u64 << 32).contains(&dd) {
                    check(dd);
                }
            }
        }
    }

    #[test]
    fn rsqrf_table_needs_one_correction() {
        for i in 0..768u64 {
            let lo = (256 + i) << 24;
            let hi = ((257 + i) << 24) - 1;
            for n in [lo, lo + 1, (lo + hi) / 2, hi - 1, hi] {
                assert_eq!(rsqrt_2_25(n), ((1u64 << 50) / n).isqrt(), "n = {n:#x}");
            }
            let (ymax, ymin) = (((1u64 << 50) / lo).isqrt(), ((1u64 << 50) / hi).isqrt());
            assert!(ymax - ymin <= 1, "bucket {i}");
        }
        // Where the exact value steps: n just below and above (y+1)²·n = 2^50.
        for y in 256u64..=512 {
            let n = (1u64 << 50) / (y * y);
            for nn in [n - 1, n, n + 1] {
                if (1u64 << 32..1u64 << 34).contains(&nn) {
                    assert_eq!(rsqrt_2_25(nn), ((1u64 << 50) / nn).isqrt(), "n = {nn:#x}");
                }
            }
        }
    }
}
