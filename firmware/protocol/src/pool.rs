//! A pool of message buffers in node memory, and sending a message through the mailbox.
//!
//! Each buffer starts with a *done* word: 1 when the buffer is free (or its message has
//! been sent), 0 while its message waits in a DMA queue. [`Pool::send`] takes a free
//! buffer, writes the header and the payload after the done word, and queues it; the
//! mailbox's DMA completion sets the done word back to 1. When every buffer is busy the
//! caller waits in IDLE (interrupts — the DMA completions among them — keep coming).

use crate::mailbox::Mailbox;
use crate::message::{Header, MsgType, HEADER_WORDS};
use crate::net::NetConfig;
use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::Machine;

/// Message buffers at a fixed place in memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pool {
    /// First buffer.
    pub base: Addr,
    /// Number of buffers.
    pub count: u32,
    /// Words per buffer, the done word included.
    pub size: u32,
}

impl Pool {
    /// Words the pool takes.
    pub const fn words(&self) -> u32 {
        self.count * self.size
    }

    /// Marks every buffer free.
    pub fn init<M: Machine>(&self, m: &mut M) {
        for i in 0..self.count {
            m.write(self.base + i * self.size, 1);
        }
    }

    /// A free buffer (its done word cleared), waiting in IDLE until one is free.
    /// Returns the address of its first message word.
    pub fn take<M: Machine>(&self, m: &mut M) -> Addr {
        let mut got = 0;
        crate::mailbox::wait_until(m, |m| {
            for i in 0..self.count {
                m.charge(Overhead::LoopIteration);
                let b = self.base + i * self.size;
                if m.read(b) == 1 {
                    m.write(b, 0);
                    got = b + 1;
                    return true;
                }
            }
            false
        });
        got
    }

    /// A free buffer (its done word cleared), if there is one now: never waits (for
    /// interrupt routines). Returns the address of its first message word.
    pub fn try_take<M: Machine>(&self, m: &mut M) -> Option<Addr> {
        m.critical(|m| {
            for i in 0..self.count {
                m.charge(Overhead::LoopIteration);
                let b = self.base + i * self.size;
                if m.read(b) == 1 {
                    m.write(b, 0);
                    return Some(b + 1);
                }
            }
            None
        })
    }

    /// Sends a message to node `dest` (or the PC) whose payload words come from
    /// `payload(i)`. The payload must fit the buffer.
    // The arguments are the message's header fields and where it goes: bundling them
    // into a struct would only move the list.
    #[allow(clippy::too_many_arguments)]
    pub fn send<M: Machine>(
        &self,
        m: &mut M,
        net: &NetConfig,
        mailbox: &Mailbox,
        dest: u32,
        kind: MsgType,
        len: u32,
        mut payload: impl FnMut(&mut M, u32) -> u32,
    ) {
        let Some(port) = net.port_to(dest) else {
            m.fault("no route to the message's destination", dest);
        };
        if len + HEADER_WORDS as u32 + 1 > self.size {
            m.fault("message longer than a buffer", len);
        }
        let buf = self.take(m);
        let h = Header::new(dest, kind, net.me, len);
        for (i, w) in h.words().into_iter().enumerate() {
            m.write(buf + i as u32, w);
        }
        for i in 0..len {
            let w = payload(m, i);
            m.write(buf + HEADER_WORDS as u32 + i, w);
        }
        crate::mailbox::wait_until(m, |m| {
            mailbox.send(m, port, buf, HEADER_WORDS as u32 + len, buf - 1)
        });
    }
}
