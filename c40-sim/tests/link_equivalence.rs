//! The word-level link model against the signal-level reference (target
//! `link-equivalence`), and the word model's lazy processing against lockstep.
//!
//! `cargo test` runs a few hundred generated cases of each property; the measurement
//! command `cargo run --release -p c40-sim --example link_equivalence -- 10000` runs the
//! benchmark configuration and prints the count.

use c40_sim::commport::traffic::{
    first_difference, run_signal, run_word, run_word_decoupled, EndBehaviour, Traffic,
};
use c40_sim::commport::LinkTiming;
use proptest::prelude::*;

fn behaviour() -> impl Strategy<Value = EndBehaviour> {
    (0u32..1000, 0u32..1000, prop_oneof![Just(0u32), 0u32..30])
        .prop_map(|(write, read, halt)| EndBehaviour { write, read, halt })
}

fn traffic() -> impl Strategy<Value = Traffic> {
    (
        any::<u64>(),
        50u64..400,
        5u64..9,
        1u64..5,
        behaviour(),
        behaviour(),
    )
        .prop_map(|(seed, cycles, w, h, a, b)| Traffic {
            seed,
            cycles,
            timing: LinkTiming {
                word_cycles: w,
                handover_cycles: h,
            },
            a,
            b,
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn word_model_matches_the_signal_reference(t in traffic()) {
        let w = run_word(&t);
        let s = run_signal(&t);
        prop_assert!(first_difference(&w, &s).is_none(), "{:?}: {}", t, first_difference(&w, &s).unwrap());
    }

    #[test]
    fn running_ahead_by_one_word_time_changes_nothing(t in traffic()) {
        // The token bit (CPCR PORT DIR) changes a handover time after the grant, which can
        // be less than a word time: the emulator makes a CPCR read wait until the peer has
        // caught up, so it is left out of this comparison.
        let untoken = |mut tr: c40_sim::commport::traffic::Trace| {
            for v in tr.views.iter_mut() {
                v[0].token = false;
                v[1].token = false;
            }
            tr
        };
        let lock = untoken(run_word(&t));
        let lazy = untoken(run_word_decoupled(&t, t.timing.word_cycles));
        prop_assert!(first_difference(&lock, &lazy).is_none(), "{:?}: {}", t, first_difference(&lock, &lazy).unwrap());
    }
}

#[test]
fn the_generated_traffic_exercises_every_situation() {
    // Over a fixed set of cases, each protocol situation must occur, or the property above
    // proves less than it claims.
    let mut handovers = 0;
    let mut stalled = 0;
    let mut both_ways = 0;
    for seed in 0..200u64 {
        let t = Traffic {
            seed,
            cycles: 300,
            timing: LinkTiming::default(),
            a: EndBehaviour {
                write: 400,
                read: 60,
                halt: 10,
            },
            b: EndBehaviour {
                write: 300,
                read: 50,
                halt: 10,
            },
        };
        let tr = run_word(&t);
        let mut dirs = [false; 2];
        for e in &tr.events {
            match e {
                c40_sim::commport::LinkEvent::Word(w) => {
                    dirs[w.from.index()] = true;
                    if w.proceed > w.start {
                        stalled += 1;
                    }
                }
                c40_sim::commport::LinkEvent::Handover(_) => handovers += 1,
            }
        }
        if dirs[0] && dirs[1] {
            both_ways += 1;
        }
    }
    eprintln!("handovers {handovers}, stalled {stalled}, both ways {both_ways}");
    assert!(handovers > 1000, "handovers {handovers}");
    assert!(stalled > 100, "stalled words {stalled}");
    assert!(both_ways > 150, "cases with traffic both ways {both_ways}");
}

#[test]
fn running_ahead_by_more_than_a_word_time_is_not_exact() {
    // The other side of the property: the lookahead is one word time and no more, so the
    // decoupled run must differ from lockstep somewhere once the lead is larger. (If it
    // never did, the property above would not be testing anything.)
    let mut differ = 0;
    for seed in 0..200u64 {
        let t = Traffic {
            seed,
            cycles: 300,
            timing: LinkTiming::default(),
            a: EndBehaviour {
                write: 500,
                read: 300,
                halt: 0,
            },
            b: EndBehaviour {
                write: 500,
                read: 300,
                halt: 0,
            },
        };
        let mut lock = run_word(&t);
        let mut lazy = run_word_decoupled(&t, 4 * t.timing.word_cycles);
        for v in lock.views.iter_mut().chain(lazy.views.iter_mut()) {
            v[0].token = false;
            v[1].token = false;
        }
        if first_difference(&lock, &lazy).is_some() {
            differ += 1;
        }
    }
    assert!(
        differ > 20,
        "only {differ} of 200 cases differ with a lead of 4 word times"
    );
}
