//! Random traffic on one link, for the equivalence of the two link models (target
//! `link-equivalence`) and for exercising the word model's lazy processing.
//!
//! Two ends act every cycle from their own seeded generators: write a word when the
//! output FIFO has room, read one when the input FIFO has one, and now and then set or
//! clear their halt bits — so both directions, token contention, full FIFOs and halts all
//! occur. Each end only acts on what its own view shows, as firmware would.

use super::signal::SignalLink;
use super::word::WordLink;
use super::{Action, End, LinkEvent, LinkTiming, PortView, FIFO_WORDS};
use crate::time::Cycle;

/// A small deterministic generator (xorshift64*), so traffic depends only on the seed.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed (any value; 0 is remapped).
    pub fn new(seed: u64) -> Rng {
        // SplitMix64 of the seed, so nearby seeds give unrelated streams.
        let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        Rng((z ^ (z >> 31)) | 1)
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// True with probability `per_mille`/1000.
    pub fn chance(&mut self, per_mille: u32) -> bool {
        (self.next_u64() % 1000) < per_mille as u64
    }
}

/// What one end does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EndBehaviour {
    /// Chance per cycle of writing a word (when there is room), in ‰.
    pub write: u32,
    /// Chance per cycle of reading a word (when there is one), in ‰.
    pub read: u32,
    /// Chance per cycle of changing the halt bits, in ‰.
    pub halt: u32,
}

/// A traffic case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Traffic {
    /// Seed of both ends' generators.
    pub seed: u64,
    /// Cycles to run.
    pub cycles: Cycle,
    /// Link timing.
    pub timing: LinkTiming,
    /// End A's behaviour.
    pub a: EndBehaviour,
    /// End B's behaviour.
    pub b: EndBehaviour,
}

/// One end's decision procedure.
#[derive(Clone, Debug)]
struct Driver {
    rng: Rng,
    behaviour: EndBehaviour,
    next_word: u32,
    halts: (bool, bool),
}

impl Driver {
    fn new(seed: u64, end: End, behaviour: EndBehaviour) -> Driver {
        Driver {
            rng: Rng::new(seed.wrapping_mul(2).wrapping_add(end.index() as u64)),
            behaviour,
            next_word: (end.index() as u32) << 28,
            halts: (false, false),
        }
    }

    /// The actions for this cycle, given the end's view. The generator is consumed the
    /// same way whatever the view, so two models that disagree diverge only there.
    fn decide(&mut self, view: PortView) -> Vec<Action> {
        let mut out = Vec::new();
        let w = self.rng.chance(self.behaviour.write);
        let r = self.rng.chance(self.behaviour.read);
        let h = self.rng.chance(self.behaviour.halt);
        let which = self.rng.next_u64();
        if h {
            // Mostly clear halts; set one now and then.
            self.halts = match which % 4 {
                0 => (true, self.halts.1),
                1 => (self.halts.0, true),
                _ => (false, false),
            };
            out.push(Action::Halt {
                input: self.halts.0,
                output: self.halts.1,
            });
        }
        if w && view.output < FIFO_WORDS {
            self.next_word = self
                .next_word
                .wrapping_add(0x0101_0101 ^ (which as u32 & 0xFF));
            out.push(Action::Write(self.next_word));
        }
        if r && view.input > 0 {
            out.push(Action::Read);
        }
        out
    }
}

/// What a run produced: the link's events and each cycle's views.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Trace {
    /// Word completions and handovers in order.
    pub events: Vec<LinkEvent>,
    /// Each end's view at each cycle (before its actions).
    pub views: Vec<[PortView; 2]>,
    /// The words each end read, in order.
    pub reads: [Vec<u32>; 2],
}

/// Runs the traffic on the word-level model, both ends in lockstep.
pub fn run_word(t: &Traffic) -> Trace {
    let mut link = WordLink::new(t.timing);
    let mut d = [
        Driver::new(t.seed, End::A, t.a),
        Driver::new(t.seed, End::B, t.b),
    ];
    let mut trace = Trace {
        events: Vec::new(),
        views: Vec::new(),
        reads: [Vec::new(), Vec::new()],
    };
    for c in 0..t.cycles {
        let views = [link.view(End::A, c), link.view(End::B, c)];
        trace.views.push(views);
        for e in [End::A, End::B] {
            for a in d[e.index()].decide(views[e.index()]) {
                if a == Action::Read {
                    trace.reads[e.index()].push(link.next_input(e, c).unwrap_or(0));
                }
                link.submit(e, c, a);
            }
        }
        link.process_through(c);
    }
    trace.events = link.events().to_vec();
    trace
}

/// Runs the traffic on the signal-level model, both ends in lockstep.
pub fn run_signal(t: &Traffic) -> Trace {
    let mut link = SignalLink::new(t.timing, false);
    let mut d = [
        Driver::new(t.seed, End::A, t.a),
        Driver::new(t.seed, End::B, t.b),
    ];
    let mut trace = Trace {
        events: Vec::new(),
        views: Vec::new(),
        reads: [Vec::new(), Vec::new()],
    };
    for c in 0..t.cycles {
        let views = [link.view(End::A), link.view(End::B)];
        trace.views.push(views);
        for e in [End::A, End::B] {
            for a in d[e.index()].decide(views[e.index()]) {
                if a == Action::Read {
                    trace.reads[e.index()].push(link.next_input(e).unwrap_or(0));
                }
                link.submit(e, c, a);
            }
        }
        link.process_through(c);
    }
    trace.events = link.events().to_vec();
    trace
}

/// Runs the traffic on the word-level model with the two ends out of step, as nodes
/// running ahead of each other under temporal decoupling: at every step the end that is
/// behind, or (by the seed) the other one if it is less than `lead` cycles ahead, does its
/// next cycle. The link is processed only through cycles both ends have passed, and each
/// end decides on its projected view. With `lead` at most one word time this must give
/// exactly the lockstep result.
pub fn run_word_decoupled(t: &Traffic, lead: Cycle) -> Trace {
    let mut link = WordLink::new(t.timing);
    let mut d = [
        Driver::new(t.seed, End::A, t.a),
        Driver::new(t.seed, End::B, t.b),
    ];
    let mut order = Rng::new(t.seed ^ 0x5555);
    let mut at = [0 as Cycle; 2];
    let mut views: Vec<[Option<PortView>; 2]> = vec![[None, None]; t.cycles as usize];
    let mut reads = [Vec::new(), Vec::new()];
    while at[0] < t.cycles || at[1] < t.cycles {
        let e = if at[0] >= t.cycles {
            End::B
        } else if at[1] >= t.cycles {
            End::A
        } else {
            let (behind, ahead) = if at[0] <= at[1] {
                (End::A, End::B)
            } else {
                (End::B, End::A)
            };
            if at[ahead.index()] - at[behind.index()] < lead && order.chance(500) {
                ahead
            } else {
                behind
            }
        };
        let c = at[e.index()];
        // Process what both ends have passed.
        let both = at[0].min(at[1]);
        if both > 0 {
            link.process_through(both - 1);
        }
        let v = link.view(e, c);
        views[c as usize][e.index()] = Some(v);
        for a in d[e.index()].decide(v) {
            if a == Action::Read {
                reads[e.index()].push(link.next_input(e, c).unwrap_or(0));
            }
            link.submit(e, c, a);
        }
        at[e.index()] += 1;
    }
    link.process_through(t.cycles.saturating_sub(1));
    Trace {
        events: link.events().to_vec(),
        views: views
            .into_iter()
            .map(|[a, b]| [a.unwrap_or_default(), b.unwrap_or_default()])
            .collect(),
        reads,
    }
}

/// The first cycle at which two traces' views differ, for failure reports.
pub fn first_difference(x: &Trace, y: &Trace) -> Option<String> {
    for (c, (a, b)) in x.views.iter().zip(&y.views).enumerate() {
        if a != b {
            return Some(format!("cycle {c}: views {a:?} vs {b:?}"));
        }
    }
    for (i, (a, b)) in x.events.iter().zip(&y.events).enumerate() {
        if a != b {
            return Some(format!("event {i}: {a:?} vs {b:?}"));
        }
    }
    if x.events.len() != y.events.len() {
        return Some(format!("{} events vs {}", x.events.len(), y.events.len()));
    }
    if x.reads != y.reads {
        return Some("different words read".into());
    }
    None
}
