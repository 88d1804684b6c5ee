//! Messages rebuilt from the words on each link direction.
//!
//! Every message of the protocol (`ppds_protocol`) is a four-word header — destination,
//! type, source, length — then `length` payload words, sent word by word through one
//! comm port. So the words one end of a link sends, taken in order, split into messages:
//! four words of header, then as many as its length says, then the next header. Words
//! that are not protocol traffic (a DMA autoinit block, raw test words) decode as
//! messages all the same; their types and lengths then mean nothing, and a huge length
//! makes one long unfinished message of the rest of that direction.

use c40_sim::commport::{End, WordEvent};
use c40_sim::Cycle;
use ppds_protocol::{Header, HEADER_WORDS};

/// One message on one link direction (or the part of it the trace holds).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Message {
    /// The link.
    pub link: usize,
    /// The sending end.
    pub from: End,
    /// Its position among the messages of this link direction, from 0.
    pub index: u64,
    /// The header, once its four words have crossed.
    pub header: Option<Header>,
    /// Words that crossed (header included).
    pub words: u64,
    /// Whether all `4 + length` words crossed.
    pub complete: bool,
    /// When its first word started (byte 0 strobed).
    pub start: Cycle,
    /// When its first word entered the receiver's input FIFO.
    pub first_arrival: Cycle,
    /// When its last word (so far) entered the receiver's input FIFO.
    pub end: Cycle,
    /// Cycles its words occupied the bus: Σ (complete − start).
    pub busy: Cycle,
    /// Cycles its words waited for the receiver: Σ (proceed − start).
    pub stall: Cycle,
}

impl Message {
    /// Words the header announces (header included), once known.
    pub fn expected_words(&self) -> Option<u64> {
        self.header.map(|h| HEADER_WORDS as u64 + h.length as u64)
    }

    /// The type's name, `?` before the header is complete.
    pub fn type_name(&self) -> String {
        match self.header {
            Some(h) => super::type_label(h.kind),
            None => "?".to_string(),
        }
    }
}

#[derive(Clone, Debug, Default)]
struct Partial {
    next_index: u64,
    header: [u32; HEADER_WORDS],
    current: Option<Message>,
}

/// Splits each link direction's words into messages, one word at a time.
#[derive(Clone, Debug, Default)]
pub struct Assembler {
    dirs: Vec<[Partial; 2]>,
}

impl Assembler {
    /// An assembler for `links` links.
    pub fn new(links: usize) -> Assembler {
        Assembler {
            dirs: vec![Default::default(); links],
        }
    }

    /// Takes the next word of `link` in the sender's order; returns the message it
    /// completes, if it does.
    pub fn word(&mut self, link: usize, w: &WordEvent) -> Option<Message> {
        if link >= self.dirs.len() {
            self.dirs.resize(link + 1, Default::default());
        }
        let p = &mut self.dirs[link][w.from.index()];
        let m = p.current.get_or_insert(Message {
            link,
            from: w.from,
            index: p.next_index,
            header: None,
            words: 0,
            complete: false,
            start: w.start,
            first_arrival: w.complete,
            end: w.complete,
            busy: 0,
            stall: 0,
        });
        if m.words < HEADER_WORDS as u64 {
            p.header[m.words as usize] = w.value;
        }
        m.words += 1;
        m.end = w.complete;
        m.busy = m.busy.saturating_add(w.complete.saturating_sub(w.start));
        m.stall = m.stall.saturating_add(w.proceed.saturating_sub(w.start));
        if m.words == HEADER_WORDS as u64 {
            m.header = Some(Header::from_words(p.header));
        }
        if m.expected_words() == Some(m.words) {
            m.complete = true;
            let done = *m;
            p.current = None;
            p.next_index += 1;
            return Some(done);
        }
        None
    }

    /// The unfinished messages at the end of the trace, in link and end order.
    pub fn finish(self) -> Vec<Message> {
        self.dirs
            .into_iter()
            .flat_map(|d| d.into_iter().filter_map(|p| p.current))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w(from: End, value: u32, t: Cycle) -> WordEvent {
        WordEvent {
            from,
            value,
            start: t,
            proceed: t + 1,
            complete: t + 6,
        }
    }

    #[test]
    fn words_split_into_messages_per_direction() {
        let mut a = Assembler::new(1);
        let mut done = Vec::new();
        // A sends a 1-word-payload message, B a 0-word one interleaved, then A a partial one.
        for (i, (from, v)) in [
            (End::A, 2),
            (End::A, 0x206),
            (End::B, 0),
            (End::A, 0),
            (End::B, 0x300),
            (End::A, 1),
            (End::B, 2),
            (End::A, 77),
            (End::B, 0),
            (End::A, 5),
        ]
        .into_iter()
        .enumerate()
        {
            done.extend(a.word(0, &w(from, v, 10 * i as u64)));
        }
        assert_eq!(done.len(), 2);
        let m = done[0];
        assert_eq!(
            (m.from, m.words, m.type_name()),
            (End::A, 5, "PACK".to_string())
        );
        assert_eq!(
            (m.start, m.first_arrival, m.end, m.busy, m.stall),
            (0, 6, 76, 30, 5)
        );
        let m = done[1];
        assert_eq!(
            (m.from, m.words, m.complete, m.start, m.end),
            (End::B, 4, true, 20, 86)
        );
        assert_eq!(m.type_name(), "GO");
        let rest = a.finish();
        assert_eq!(rest.len(), 1);
        assert_eq!((rest[0].words, rest[0].header, rest[0].index), (1, None, 1));
    }
}
