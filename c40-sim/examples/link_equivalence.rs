//! Measurement command for target `link-equivalence`: runs N generated traffic cases
//! (default 10 000) on the word-level link model and on the signal-level reference, and
//! on the word model with the ends running up to one word time apart, and reports how
//! many agree exactly (per-word timestamps, handovers, views, words read).
//!
//! `cargo run --release -p c40-sim --example link_equivalence -- [CASES]`

use c40_sim::commport::traffic::{
    first_difference, run_signal, run_word, run_word_decoupled, EndBehaviour, Rng, Traffic,
};
use c40_sim::commport::{LinkEvent, LinkTiming};

fn case(i: u64) -> Traffic {
    let mut r = Rng::new(i);
    let b = |r: &mut Rng| EndBehaviour {
        write: (r.next_u64() % 1000) as u32,
        read: (r.next_u64() % 1000) as u32,
        halt: if r.chance(300) {
            (r.next_u64() % 30) as u32
        } else {
            0
        },
    };
    let a = b(&mut r);
    let bb = b(&mut r);
    Traffic {
        seed: r.next_u64(),
        cycles: 100 + r.next_u64() % 900,
        timing: LinkTiming {
            word_cycles: 5 + r.next_u64() % 4,
            handover_cycles: 1 + r.next_u64() % 4,
        },
        a,
        b: bb,
    }
}

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000);
    let (mut agree, mut lazy_agree) = (0u64, 0u64);
    let (mut words, mut handovers, mut stalls) = (0u64, 0u64, 0u64);
    let started = std::time::Instant::now();
    for i in 0..n {
        let t = case(i);
        let w = run_word(&t);
        let s = run_signal(&t);
        match first_difference(&w, &s) {
            None => agree += 1,
            Some(d) => eprintln!("case {i} {t:?}: signal vs word: {d}"),
        }
        let mut l = run_word_decoupled(&t, t.timing.word_cycles);
        let mut w2 = w.clone();
        for v in l.views.iter_mut().chain(w2.views.iter_mut()) {
            v[0].token = false;
            v[1].token = false;
        }
        match first_difference(&w2, &l) {
            None => lazy_agree += 1,
            Some(d) => eprintln!("case {i} {t:?}: decoupled vs lockstep: {d}"),
        }
        for e in &w.events {
            match e {
                LinkEvent::Word(x) => {
                    words += 1;
                    if x.proceed > x.start {
                        stalls += 1;
                    }
                }
                LinkEvent::Handover(_) => handovers += 1,
            }
        }
    }
    println!(
        "link-equivalence: {agree}/{n} cases identical (word-level vs signal-level reference)"
    );
    println!(
        "lazy processing:  {lazy_agree}/{n} cases identical (ends one word time apart vs lockstep)"
    );
    println!("covered: {words} words, {handovers} token handovers, {stalls} words stalled by a full or halted receiver");
    println!("host time {:.2} s", started.elapsed().as_secs_f64());
    if agree != n || lazy_agree != n {
        std::process::exit(1);
    }
}
