//! What the test PCs share: moving words through the printer-port card's comm port and
//! cutting what arrives into messages (docs/protocol.md: a 4-word header, then `length`
//! payload words). Each test PC keeps its own queue and inbox and decides what to do
//! with each message.

use c40_sim::device::{DevicePort, Next};
use c40_sim::Cycle;
use ppds_protocol::Header;
use std::collections::VecDeque;

/// Writes words from the front of `out` while the port's output FIFO takes them; true
/// when `out` is empty.
pub fn send(port: &mut DevicePort<'_>, out: &mut VecDeque<u32>) -> bool {
    while let Some(&w) = out.front() {
        if !port.write(w) {
            return false;
        }
        out.pop_front();
    }
    true
}

/// Reads every word the port holds into `inbox`, then takes the whole messages from its
/// front, in order: each header with its payload. A message still arriving stays.
pub fn receive(port: &mut DevicePort<'_>, inbox: &mut Vec<u32>) -> Vec<(Header, Vec<u32>)> {
    while let Some(w) = port.read() {
        inbox.push(w);
    }
    let mut messages = Vec::new();
    while inbox.len() >= 4 {
        let h = Header::from_words([inbox[0], inbox[1], inbox[2], inbox[3]]);
        let len = h.length as usize;
        if inbox.len() < 4 + len {
            break;
        }
        let body: Vec<u32> = inbox.drain(..4 + len).skip(4).collect();
        messages.push((h, body));
    }
    messages
}

/// When the PC runs next: the next cycle while words wait in `out` (the FIFO had no room
/// for them), else at `idle_at` (`NEVER`: only when a word comes); always on a word, and on
/// room while `out` waits.
pub fn next(port: &DevicePort<'_>, out: &VecDeque<u32>, idle_at: Cycle) -> Next {
    Next {
        at: if out.is_empty() {
            idle_at
        } else {
            port.now() + 1
        },
        on_input: true,
        on_output: !out.is_empty(),
    }
}
