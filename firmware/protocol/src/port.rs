//! Polled message I/O over a comm port, as the thesis's `in_word`/`send`/`forward` do: one
//! FIFO access per word, the CPU stalling on an empty or full FIFO. The project's firmware
//! moves messages by DMA and interrupt (`crate::mailbox`); these loops serve the test
//! firmware of the host's tests (timing of a port, the report, the trace exports).

use crate::message::{Header, HEADER_WORDS};
use c40::cost::Overhead;
use c40::periph::commport::{input_fifo, output_fifo};
use c40::Machine;

/// Reads one word from a port's input FIFO (`in_word(port)`): one call, one FIFO read.
#[inline]
pub fn in_word<M: Machine>(m: &mut M, port: u8) -> u32 {
    m.charge(Overhead::Call);
    m.read(input_fifo(port))
}

/// Reads a message header.
pub fn read_header<M: Machine>(m: &mut M, port: u8) -> Header {
    let mut w = [0u32; HEADER_WORDS];
    for x in w.iter_mut() {
        *x = in_word(m, port);
    }
    Header::from_words(w)
}

/// Sends a header and a payload given as words (values the firmware holds in registers).
pub fn send_words<M: Machine>(m: &mut M, port: u8, header: Header, payload: &[u32]) {
    m.charge(Overhead::Call);
    for w in header.words() {
        m.write(output_fifo(port), w);
    }
    for &w in payload {
        m.write(output_fifo(port), w);
        m.charge(Overhead::LoopIteration);
    }
}

/// Forwards a message whose header has been read (`forward(dnode, port)`): the header,
/// then `length` payload words, from port `from` to port `to`.
pub fn forward<M: Machine>(m: &mut M, header: Header, from: u8, to: u8) {
    m.charge(Overhead::Call);
    for w in header.words() {
        m.write(output_fifo(to), w);
    }
    for _ in 0..header.length {
        let w = m.read(input_fifo(from));
        m.write(output_fifo(to), w);
        m.charge(Overhead::LoopIteration);
    }
}
