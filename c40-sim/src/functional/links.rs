//! Comm-port links without time: two bounded word queues per link.
//!
//! A timed link (commport::word) moves each word from the sender's 8-word output FIFO
//! across the byte-wide port into the receiver's 8-word input FIFO, one direction at a
//! time under the token protocol. Without a clock, only *what* arrives and in which
//! order matters, so a link here is two queues, one per direction, each holding at most
//! the sixteen words the two FIFOs of a real link hold together. That bound keeps the
//! flow control of the hardware: a firmware that would fill both FIFOs and stall on the
//! real board stalls here too, instead of running on with an unbounded buffer.
//!
//! What each end sees (its [`PortView`]): the input level is the first eight words of
//! the queue towards it; the output level the words beyond eight in the queue away from
//! it (those that would still sit in its own output FIFO). The token is with the end
//! that wrote last (end `A`, the port 0–2 end, at reset); it only shows in CPCR's PORT
//! DIR bit, since two queues never contend.

use crate::commport::{End, PortView, FIFO_WORDS};
use crate::interconnect::Attach;
use std::collections::VecDeque;

/// Words one direction of a link holds: the sender's output FIFO and the receiver's
/// input FIFO.
pub const LINK_WORDS: usize = 2 * FIFO_WORDS;

/// One untimed link.
#[derive(Debug)]
pub struct UntimedLink {
    /// What sits at each end.
    pub(crate) ends: [Attach; 2],
    /// `queue[e]`: the words travelling towards end `e`, oldest first.
    queue: [VecDeque<u32>; 2],
    /// The end that wrote last (PORT DIR in CPCR).
    token: End,
    /// Words that crossed towards each end.
    pub(crate) delivered: [u64; 2],
}

impl UntimedLink {
    pub(crate) fn new(a: Attach, b: Attach) -> UntimedLink {
        UntimedLink {
            ends: [a, b],
            queue: [
                VecDeque::with_capacity(LINK_WORDS),
                VecDeque::with_capacity(LINK_WORDS),
            ],
            token: End::A,
            delivered: [0; 2],
        }
    }

    /// What end `e` sees.
    pub fn view(&self, e: End) -> PortView {
        let toward = self.queue[e.index()].len();
        let away = self.queue[e.other().index()].len();
        PortView {
            input: toward.min(FIFO_WORDS),
            output: away.saturating_sub(FIFO_WORDS),
            token: self.token == e,
            input_halted: false,
            output_halted: false,
        }
    }

    /// Whether end `e` has a word to read.
    #[inline]
    pub fn can_read(&self, e: End) -> bool {
        !self.queue[e.index()].is_empty()
    }

    /// Whether end `e` can write a word.
    #[inline]
    pub fn can_write(&self, e: End) -> bool {
        self.queue[e.other().index()].len() < LINK_WORDS
    }

    /// End `e` takes its next input word.
    #[inline]
    pub fn read(&mut self, e: End) -> Option<u32> {
        let w = self.queue[e.index()].pop_front()?;
        self.delivered[e.index()] += 1;
        Some(w)
    }

    /// End `e` writes a word; false when the direction is full.
    #[inline]
    pub fn write(&mut self, e: End, w: u32) -> bool {
        if !self.can_write(e) {
            return false;
        }
        self.queue[e.other().index()].push_back(w);
        self.token = e;
        true
    }

    /// Words still on their way towards each end when the run ended.
    pub fn in_flight(&self) -> [usize; 2] {
        [self.queue[0].len(), self.queue[1].len()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_split_the_queue_between_the_two_fifos() {
        let mut l = UntimedLink::new(Attach::Absent, Attach::Absent);
        for w in 0..LINK_WORDS as u32 {
            assert!(l.write(End::A, w));
        }
        assert!(!l.write(End::A, 99), "sixteen words fill both FIFOs");
        assert_eq!(l.view(End::A).output, FIFO_WORDS);
        assert_eq!(l.view(End::B).input, FIFO_WORDS);
        assert_eq!(l.view(End::B).output, 0);
        assert!(l.view(End::A).token);
        assert_eq!(l.read(End::B), Some(0));
        assert_eq!(l.view(End::A).output, FIFO_WORDS - 1);
        assert!(l.write(End::B, 7));
        assert!(l.view(End::B).token && !l.view(End::A).token);
        assert_eq!(l.read(End::A), Some(7));
        assert_eq!(l.read(End::A), None);
    }
}
