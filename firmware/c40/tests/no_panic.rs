//! No operation panics, whatever its operands (architecture brief §3; the `Scalar`
//! contract). Integration tests build with overflow checks on, so any unintended
//! arithmetic overflow in the implementation would panic here.

mod common;

use c40::float::Flags;
use c40::{Scalar, F40};
use common::*;
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]

    #[test]
    fn every_operation_accepts_every_operand(a in any_f40(), b in any_f40(), i in any::<i32>(),
                                             w in any::<u32>(), h in any::<u16>(), steps in 0u32..4) {
        let st = c40::regs::St(w);
        let mut acc = Flags::default().apply(st);
        for (_, f) in [
            a.addf_flags(b), a.subf_flags(b), a.mpyf_flags(b), a.negf_flags(), a.absf_flags(),
            a.norm_flags(), a.rnd_flags(), a.rcpf_flags(), a.rsqrf_flags(),
            F40::float_flags(i), F40::frieee_flags(w), F40::from_single_flags(w),
        ] {
            acc = f.apply(acc);
        }
        acc = a.cmpf_flags(b).apply(acc);
        acc = a.fix_flags().1.apply(acc);
        acc = a.toieee_flags().1.apply(acc);
        let _ = acc;
        let _ = (a.div_nr(b, steps), a.sqrt_nr(steps), a.recip_nr(steps));
        let _ = (a / b, a.sqrt_nr(2), <F40 as Scalar>::sqrt(a), <F40 as Scalar>::recip(a));
        let _ = (a.to_f64(), F40::from_f64(a.to_f64() * 3.0), <F40 as Scalar>::from_f64(b.to_f64() / 7.0));
        let _ = (a.to_single(), a.to_ieee(), F40::from_short(h), a.to_short(), a.partial_cmp(&b));
        let _ = (a < b, <F40 as Scalar>::min(a, b), <F40 as Scalar>::max(a, b), <F40 as Scalar>::floor_to_i32(a));
        let _ = format!("{a:?}");
    }

    #[test]
    fn from_f64_accepts_every_f64(bits in any::<u64>()) {
        let x = f64::from_bits(bits);
        let _ = (F40::from_f64(x), <F40 as Scalar>::from_f64(x), F40::from_f64_single(x));
    }
}
