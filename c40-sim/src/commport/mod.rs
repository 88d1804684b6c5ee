//! Communication ports and the link between two of them: the CREQ/CACK token protocol and
//! the CSTRB/CRDY byte handshake (C4x User's Guide chapter 12; `c40-facts.md` §2).
//!
//! A *link* joins two comm-port ends. Each end has an 8-word output FIFO and an 8-word
//! input FIFO. The byte-wide bus between them is half-duplex: the end holding the *token*
//! drives it. A word goes over as four bytes, least significant first; each byte is
//! strobed by the sender (CSTRB) and acknowledged by the receiver (CRDY). The end without
//! the token asks for it with CREQ; the owner answers CACK at a word boundary and the
//! token passes.
//!
//! Two models of the same link are here, and they must agree exactly on when every word
//! completes and when every token handover happens (target `link-equivalence`):
//!
//! * [`word::WordLink`] — the default. Event-driven at word granularity: it jumps from one
//!   interesting cycle to the next and computes word and handover times in closed form.
//! * [`signal::SignalLink`] — the reference. It steps the handshake tick by tick (a tick
//!   is a quarter H1 cycle, 10 ns) with explicit CREQ, CACK, CSTRB, CRDY and data lines,
//!   and is what the edge-level waveforms come from.
//!
//! # The protocol as modelled (`docs/comm-ports.md` has the timing diagram)
//! Time is in H1 cycles; end actions (a CPU or DMA writing the output FIFO, reading the
//! input FIFO, or setting the halt bits) happen at whole cycles. Within a cycle, the
//! ends' actions come first, then the link reacts. An action at cycle `t` sees the
//! link as it was after the link's reaction at `t − 1`.
//!
//! 1. The owner *starts* a word at a cycle when the bus is free, its output FIFO holds a
//!    word and its output is not halted (OCH): it strobes byte 0.
//! 2. The receiver acknowledges byte 0 at the first cycle `p` (≥ the start) at which its
//!    input FIFO has room and its input is not halted (ICH). This is the model's flow
//!    control (the sources say only that the sender stalls when the receiver is full).
//!    From `p`, the four bytes take `W` cycles (default 5: 20 MB/s at 25 MHz H1, facts
//!    §2.4): the word completes at `p + W`, entering the receiver's input FIFO and leaving
//!    the sender's output FIFO at that cycle.
//! 3. The non-owner raises CREQ from the cycle its output FIFO holds a word it may send.
//!    The owner samples CREQ at the acknowledgement of the last byte of each word (facts
//!    §2.3: "if CREQ arrives before the CRDY of the last byte … the token is released after
//!    the current word; otherwise after the next one"). A captured request makes the
//!    owner release the token when the word completes; an idle owner with nothing to send
//!    grants a pending request at once; an owner that gets data and a request in the same
//!    cycle sends its own word first.
//! 4. A grant at cycle `g` moves the token at `g + H` (default 2 cycles, UNCONFIRMED
//!    "token-handover latency", facts §2.4); the new owner can start a word at `g + H`.
//! 5. Ports 0–2 own the token at reset (facts §2.3), so the end on port 0–2 is end `A`.

pub mod signal;
pub mod traffic;
pub mod word;

use crate::time::Cycle;
use std::fmt;

/// Words in each input and each output FIFO (facts §2.1).
pub const FIFO_WORDS: usize = 8;

/// One end of a link.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum End {
    /// The end that owns the token at reset (a port 0–2 end).
    A,
    /// The other end.
    B,
}

impl End {
    /// The other end.
    #[inline]
    pub const fn other(self) -> End {
        match self {
            End::A => End::B,
            End::B => End::A,
        }
    }
    /// 0 for `A`, 1 for `B`.
    #[inline]
    pub const fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for End {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            End::A => "A",
            End::B => "B",
        })
    }
}

/// Timing parameters of a link, in H1 cycles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LinkTiming {
    /// Cycles for the four bytes of a word once the receiver acknowledges byte 0. At
    /// least 5: the modelled handshake needs 5 ticks (1¼ cycles) per byte.
    pub word_cycles: Cycle,
    /// Cycles from the owner's grant (CACK) to the new owner being able to send.
    pub handover_cycles: Cycle,
}

impl Default for LinkTiming {
    /// 20 MB/s per port on a 'C40-50 (facts §2.4, DERIVED): 5 cycles per word; a token
    /// handover of 2 cycles (UNCONFIRMED; facts §2.4 suggests 2–4).
    fn default() -> Self {
        LinkTiming {
            word_cycles: 5,
            handover_cycles: 2,
        }
    }
}

impl LinkTiming {
    /// Checks the parameters.
    ///
    /// # Errors
    /// When the word time is below 5 cycles or the handover time is 0.
    pub fn validate(&self) -> Result<(), String> {
        if self.word_cycles < 5 {
            return Err(format!(
                "a comm-port word time of {} cycles is too short: the modelled byte handshake needs at least 5 cycles per word",
                self.word_cycles
            ));
        }
        if self.handover_cycles == 0 {
            return Err(
                "a token handover of 0 cycles is not possible: CACK takes at least one cycle"
                    .into(),
            );
        }
        Ok(())
    }

    /// The cycle, relative to the acknowledgement of byte 0, whose actions are the last
    /// the owner's CREQ sample sees. The sample is taken at the last byte's CRDY, tick
    /// `3·W + 2` after byte 0's acknowledgement began (ticks are quarter cycles, a byte
    /// takes `W` ticks); an action at cycle `c` happens at tick `4c`, and only actions
    /// strictly before the sample count.
    #[inline]
    pub const fn creq_sample_offset(&self) -> Cycle {
        (3 * self.word_cycles + 1) / 4
    }
}

/// What an end does to its comm port.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Action {
    /// Push a word into the output FIFO (the caller checked there is room).
    Write(u32),
    /// Pop a word from the input FIFO (the caller checked there is one).
    Read,
    /// Set the halt bits: ICH halts input, OCH halts output.
    Halt {
        /// ICH.
        input: bool,
        /// OCH.
        output: bool,
    },
}

/// A word that crossed the link.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct WordEvent {
    /// The sending end.
    pub from: End,
    /// The word.
    pub value: u32,
    /// Cycle byte 0 was strobed.
    pub start: Cycle,
    /// Cycle the receiver acknowledged byte 0 (later than `start` when it was full or
    /// halted).
    pub proceed: Cycle,
    /// Cycle the word entered the receiver's input FIFO.
    pub complete: Cycle,
}

/// A token handover.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct HandoverEvent {
    /// The end receiving the token.
    pub to: End,
    /// Cycle the requester raised CREQ.
    pub requested: Cycle,
    /// Cycle the owner granted (CACK).
    pub granted: Cycle,
    /// Cycle the token arrived.
    pub complete: Cycle,
}

/// Something a link did, in the order it happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LinkEvent {
    /// A word crossed.
    Word(WordEvent),
    /// The token moved.
    Handover(HandoverEvent),
}

/// What an end sees of its port at a cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PortView {
    /// Words in the input FIFO.
    pub input: usize,
    /// Words in the output FIFO.
    pub output: usize,
    /// Whether this end holds the token.
    pub token: bool,
    /// ICH.
    pub input_halted: bool,
    /// OCH.
    pub output_halted: bool,
}

impl PortView {
    /// The comm-port interrupt these FIFO levels raise among those `bits` enables (the
    /// port's four IIE bits: ICFULL, ICRDY, OCRDY, OCEMPTY, in vector order; facts §2.1:
    /// levels, not latched flags). The first enabled level that is on wins: its vector
    /// is the port's lowest that can fire.
    pub(crate) fn level_interrupt(&self, port: u8, bits: u32) -> Option<c40::regs::Interrupt> {
        use c40::regs::Interrupt;
        let levels = [
            (Interrupt::IcFull(port), self.input >= FIFO_WORDS),
            (Interrupt::IcRdy(port), self.input > 0),
            (Interrupt::OcRdy(port), self.output < FIFO_WORDS),
            (Interrupt::OcEmpty(port), self.output == 0),
        ];
        levels
            .into_iter()
            .enumerate()
            .find(|&(i, (_, on))| bits & (1 << i) != 0 && on)
            .map(|(_, (irq, _))| irq)
    }
}

impl PortView {
    /// The CPCR value of this view (facts §2.1: PORT DIR, ICH, OCH, levels).
    pub fn cpcr(&self) -> u32 {
        use c40::periph::commport::cpcr;
        let mut v = 0;
        if !self.token {
            v |= cpcr::PORT_DIR;
        }
        if self.input_halted {
            v |= cpcr::ICH;
        }
        if self.output_halted {
            v |= cpcr::OCH;
        }
        v |= cpcr::encode_level(self.output as u32) << cpcr::OUTPUT_LEVEL_SHIFT;
        v |= cpcr::encode_level(self.input as u32) << cpcr::INPUT_LEVEL_SHIFT;
        v
    }
}
