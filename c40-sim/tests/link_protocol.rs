//! The comm-port link protocol, state by state, with hand-computed times.
//!
//! Each section starts from a fixture that puts the link in one protocol state (token
//! owner idle, owner sending, requester waiting, handover pending, receiver full, halted,
//! unconnected) and checks the word completions and handovers against times worked out
//! from the rules in `c40_sim::commport` (W = 5 cycles per word, H = 2 cycles per
//! handover). Every case runs on both link models, so the reference is checked too.

use c40_sim::commport::signal::{Edge, Line, SignalLink};
use c40_sim::commport::word::WordLink;
use c40_sim::commport::{Action, End, HandoverEvent, LinkEvent, LinkTiming, WordEvent};

/// A scripted scenario: actions at cycles, run on both models through `until`.
struct Script {
    actions: Vec<(u64, End, Action)>,
    until: u64,
    absent: Option<End>,
}

impl Script {
    fn new(until: u64) -> Script {
        Script {
            actions: Vec::new(),
            until,
            absent: None,
        }
    }
    fn at(mut self, t: u64, e: End, a: Action) -> Script {
        self.actions.push((t, e, a));
        self
    }
    fn writes(mut self, t: u64, e: End, n: u32) -> Script {
        for i in 0..n {
            self.actions
                .push((t, e, Action::Write(0x1000 * (e.index() as u32 + 1) + i)));
        }
        self
    }
    fn absent(mut self, e: End) -> Script {
        self.absent = Some(e);
        self
    }

    /// Runs on both models; asserts they agree; returns the events.
    fn run(&self) -> Vec<LinkEvent> {
        let timing = LinkTiming::default();
        let mut w = WordLink::new(timing);
        let mut s = SignalLink::new(timing, true);
        if let Some(e) = self.absent {
            w.set_absent(e);
            s.set_absent(e);
        }
        let mut acts = self.actions.clone();
        acts.sort_by_key(|a| a.0);
        for (t, e, a) in acts {
            w.submit(e, t, a);
            s.submit(e, t, a);
        }
        w.process_through(self.until);
        s.process_through(self.until);
        assert_eq!(w.events(), s.events(), "the two models disagree");
        check_edges(s.edges());
        w.events().to_vec()
    }
}

/// The line-level order the protocol needs, on every byte and every grant.
fn check_edges(edges: &[Edge]) {
    let mut strobe_up: Option<u64> = None;
    let mut creq_up = false;
    for e in edges {
        match (e.line, e.value) {
            (Line::Cstrb, 1) => strobe_up = Some(e.tick),
            (Line::Crdy, 1) => {
                let s = strobe_up.expect("CRDY without CSTRB");
                assert!(s < e.tick, "CRDY at {} not after CSTRB at {s}", e.tick);
            }
            (Line::Creq, v) => creq_up = v == 1,
            (Line::Cack, 1) => assert!(creq_up, "CACK at {} without CREQ", e.tick),
            _ => {}
        }
    }
}

fn word(from: End, value: u32, start: u64, proceed: u64, complete: u64) -> LinkEvent {
    LinkEvent::Word(WordEvent {
        from,
        value,
        start,
        proceed,
        complete,
    })
}

fn handover(to: End, requested: u64, granted: u64) -> LinkEvent {
    LinkEvent::Handover(HandoverEvent {
        to,
        requested,
        granted,
        complete: granted + 2,
    })
}

const A1: u32 = 0x1000;
const B1: u32 = 0x2000;

mod owner_idle {
    use super::*;

    #[test]
    fn a_word_written_by_the_idle_owner_starts_at_once_and_takes_five_cycles() {
        let ev = Script::new(40).writes(10, End::A, 1).run();
        assert_eq!(ev, vec![word(End::A, A1, 10, 10, 15)]);
    }

    #[test]
    fn the_receiver_sees_the_word_the_cycle_after_it_completes() {
        let mut w = WordLink::new(LinkTiming::default());
        w.submit(End::A, 10, Action::Write(7));
        w.process_through(15);
        assert_eq!(w.view(End::B, 15).input, 1);
        let mut w2 = WordLink::new(LinkTiming::default());
        w2.submit(End::A, 10, Action::Write(7));
        w2.process_through(14);
        // Projected from the frontier: the word in flight completes at 15, so an action at
        // 15 does not see it yet and one at 16 does.
        assert_eq!(w2.view(End::B, 15).input, 0);
        assert_eq!(w2.view(End::B, 16).input, 1);
        assert_eq!(w2.next_input(End::B, 16), Some(7));
    }
}

mod owner_sending {
    use super::*;

    #[test]
    fn back_to_back_words_run_at_the_peak_rate_of_20_mb_per_s() {
        let ev = Script::new(60).writes(0, End::A, 3).run();
        assert_eq!(
            ev,
            vec![
                word(End::A, A1, 0, 0, 5),
                word(End::A, A1 + 1, 5, 5, 10),
                word(End::A, A1 + 2, 10, 10, 15)
            ]
        );
        // 4 bytes every 5 cycles of 40 ns: 4 / 200 ns = 20 MB/s.
    }

    #[test]
    fn a_request_before_the_last_byte_is_granted_after_the_current_word() {
        // A sends two words from 0; B asks at 4, before the last byte's CRDY (sampled at
        // proceed + 4 = 4): A releases when its first word completes at 5; the token is B's
        // at 7; B's word runs 7–12; A asks again from 7 and gets the token back at 12 + 2.
        let ev = Script::new(60)
            .writes(0, End::A, 2)
            .writes(4, End::B, 1)
            .run();
        assert_eq!(
            ev,
            vec![
                word(End::A, A1, 0, 0, 5),
                handover(End::B, 4, 5),
                word(End::B, B1, 7, 7, 12),
                handover(End::A, 7, 12),
                word(End::A, A1 + 1, 14, 14, 19),
            ]
        );
    }

    #[test]
    fn a_request_after_the_last_byte_waits_for_the_next_word() {
        // B asks at 5, after the sample at 4: A sends its second word first (5–10), then
        // grants at 10.
        let ev = Script::new(60)
            .writes(0, End::A, 2)
            .writes(5, End::B, 1)
            .run();
        assert_eq!(
            ev,
            vec![
                word(End::A, A1, 0, 0, 5),
                word(End::A, A1 + 1, 5, 5, 10),
                handover(End::B, 5, 10),
                word(End::B, B1, 12, 12, 17),
            ]
        );
    }
}

mod requester_waiting {
    use super::*;

    #[test]
    fn an_idle_owner_grants_at_once_and_the_token_arrives_after_the_handover_time() {
        let ev = Script::new(40).writes(3, End::B, 1).run();
        assert_eq!(ev, vec![handover(End::B, 3, 3), word(End::B, B1, 5, 5, 10)]);
    }

    #[test]
    fn data_and_a_request_in_the_same_cycle_let_the_owner_send_first() {
        let ev = Script::new(40)
            .writes(3, End::A, 1)
            .writes(3, End::B, 1)
            .run();
        assert_eq!(
            ev,
            vec![
                word(End::A, A1, 3, 3, 8),
                handover(End::B, 3, 8),
                word(End::B, B1, 10, 10, 15)
            ]
        );
    }
}

mod handover_pending {
    use super::*;

    #[test]
    fn words_written_during_a_handover_wait_for_it() {
        // The grant at 3 moves the token at 5; the owner's own word written at 4 must wait
        // for the token to come back after B's word.
        let ev = Script::new(60)
            .writes(3, End::B, 1)
            .writes(4, End::A, 1)
            .run();
        assert_eq!(
            ev,
            vec![
                handover(End::B, 3, 3),
                word(End::B, B1, 5, 5, 10),
                handover(End::A, 5, 10),
                word(End::A, A1, 12, 12, 17)
            ]
        );
    }

    #[test]
    fn traffic_both_ways_alternates_the_token_every_word() {
        let ev = Script::new(200)
            .writes(0, End::A, 3)
            .writes(0, End::B, 3)
            .run();
        let froms: Vec<End> = ev
            .iter()
            .filter_map(|e| match e {
                LinkEvent::Word(w) => Some(w.from),
                _ => None,
            })
            .collect();
        assert_eq!(froms, vec![End::A, End::B, End::A, End::B, End::A, End::B]);
        let handovers = ev
            .iter()
            .filter(|e| matches!(e, LinkEvent::Handover(_)))
            .count();
        assert_eq!(handovers, 5);
        // Throughput with a handover per word: 4 bytes per 7 cycles (5 + 2) = 14.3 MB/s.
        let last = match ev.last() {
            Some(LinkEvent::Word(w)) => w.complete,
            _ => unreachable!("the last event is a word"),
        };
        assert_eq!(last, 6 * 5 + 5 * 2);
    }
}

mod receiver_full {
    use super::*;

    #[test]
    fn the_ninth_word_stalls_until_the_receiver_reads() {
        let ev = Script::new(200)
            .writes(0, End::A, 9)
            .at(100, End::B, Action::Read)
            .run();
        assert_eq!(ev.len(), 9);
        for (i, e) in ev.iter().take(8).enumerate() {
            let t = 5 * i as u64;
            assert_eq!(*e, word(End::A, A1 + i as u32, t, t, t + 5));
        }
        // Byte 0 of the ninth word is strobed at 40 and acknowledged when the read at 100
        // makes room.
        assert_eq!(ev[8], word(End::A, A1 + 8, 40, 100, 105));
    }
}

mod halted {
    use super::*;

    #[test]
    fn an_input_halt_holds_byte_0_until_it_is_cleared() {
        let ev = Script::new(60)
            .at(
                0,
                End::B,
                Action::Halt {
                    input: true,
                    output: false,
                },
            )
            .writes(1, End::A, 1)
            .at(
                20,
                End::B,
                Action::Halt {
                    input: false,
                    output: false,
                },
            )
            .run();
        assert_eq!(ev, vec![word(End::A, A1, 1, 20, 25)]);
    }

    #[test]
    fn an_output_halt_keeps_words_in_the_fifo() {
        let ev = Script::new(60)
            .at(
                0,
                End::A,
                Action::Halt {
                    input: false,
                    output: true,
                },
            )
            .writes(1, End::A, 1)
            .at(
                30,
                End::A,
                Action::Halt {
                    input: false,
                    output: false,
                },
            )
            .run();
        assert_eq!(ev, vec![word(End::A, A1, 30, 30, 35)]);
    }
}

mod unconnected {
    use super::*;

    #[test]
    fn a_word_to_nowhere_never_completes_and_a_request_to_nowhere_is_never_granted() {
        assert!(Script::new(100)
            .writes(0, End::A, 1)
            .absent(End::B)
            .run()
            .is_empty());
        assert!(Script::new(100)
            .writes(0, End::B, 1)
            .absent(End::A)
            .run()
            .is_empty());
    }
}

mod cpcr {
    use super::*;
    use c40::periph::commport::cpcr;

    #[test]
    fn the_control_register_shows_levels_direction_and_halts() {
        let mut w = WordLink::new(LinkTiming::default());
        for i in 0..8 {
            w.submit(End::A, 0, Action::Write(i));
        }
        w.submit(
            End::B,
            0,
            Action::Halt {
                input: true,
                output: false,
            },
        );
        let a = w.view(End::A, 0).cpcr();
        assert_eq!(a & cpcr::PORT_DIR, 0, "A owns the token");
        assert_eq!(
            cpcr::decode_level((a & cpcr::OUTPUT_LEVEL) >> cpcr::OUTPUT_LEVEL_SHIFT),
            8
        );
        assert_eq!(a & 0x100, 0x100, "output full: the bit HEL-HYDRA tests");
        let b = w.view(End::B, 0).cpcr();
        assert_eq!(b & cpcr::PORT_DIR, cpcr::PORT_DIR);
        assert_eq!(b & cpcr::ICH, cpcr::ICH);
    }
}
