//! The PC program behind the interface card: it sends the scene, assembles the frames
//! from the IMAGE blocks the root relays, hands finished frames to a writer thread, and
//! ends the run with STOP after the last frame (thesis §4.6; `docs/protocol.md`, "Root →
//! PC").
//!
//! It runs on the simulation thread, inside the card's [`PcSide`] calls, so everything it
//! does happens at an emulated cycle. What does not belong in emulated time — encoding
//! PNGs and writing files — goes to a [`FrameWriter`] thread over a bounded crossbeam
//! channel, so output never changes the run's timing or order.
//!
//! Words from the board are assembled into messages by their header's length. Anything
//! the protocol does not allow (a block outside the image, a length that does not match
//! the block, a message type the PC does not expect, a destination other than the PC) is
//! recorded as a [`PcResults::errors`] entry that names the message and the cycle, and the
//! program carries on: guest-controlled words never panic the host.

use super::card::PcSide;
use super::encode;
use crate::image::{Image, PixelFormat};
use c40_sim::time::{seconds, Cycle};
use crossbeam_channel::{bounded, Sender};
use ppds_protocol::{Header, MsgType, HEADER_WORDS, PC};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::Instant;

/// A finished frame, numbered from 1.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// The frame number, from 1.
    pub index: u32,
    /// The image.
    pub image: Image,
}

/// When a frame's messages reached the PC.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameTiming {
    /// The frame, from 1 (the PC's count of FRAMEDONE messages).
    pub frame: u32,
    /// The frame number the root's FRAMEDONE gave.
    pub root_frame: u32,
    /// Cycle the first word of the frame's first message arrived.
    pub first_message: Cycle,
    /// Cycle the frame's FRAMEDONE was complete.
    pub last_message: Cycle,
    /// Pixels the FRAMEDONE says the frame had.
    pub pixels_reported: u32,
    /// Pixels that arrived in IMAGE blocks.
    pub pixels_received: u64,
    /// IMAGE messages that arrived (a block forwarded through other nodes comes as several:
    /// `Report`'s `blocks_received`).
    pub blocks: u64,
    /// Host seconds from the start of the run to this frame's end.
    pub wall_seconds: f64,
}

/// The PC program's settings.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PcConfig {
    /// The root's node id (STOP goes there).
    pub root: u32,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Pixel format of the IMAGE blocks.
    pub format: PixelFormat,
    /// Frames to receive before STOP.
    pub frames: u32,
    /// Print a line on stderr per frame.
    pub progress: bool,
    /// Keep every frame in memory as well (tests, comparisons).
    pub keep_frames: bool,
}

/// What the PC program saw, taken after the run with [`PcProgram::take_results`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PcResults {
    /// One entry per finished frame.
    pub timings: Vec<FrameTiming>,
    /// The finished frames, when [`PcConfig::keep_frames`].
    pub frames: Vec<Frame>,
    /// Protocol violations, each naming the message and the cycle.
    pub errors: Vec<String>,
    /// Oddities that are not violations (a FRAMEDONE whose pixel count differs from what
    /// arrived, a frame writer that stopped).
    pub warnings: Vec<String>,
    /// Whether STOP was handed to the card.
    pub stop_sent: bool,
    /// Scene words sent (of the stream given).
    pub words_sent: usize,
    /// Words received.
    pub words_received: u64,
    /// IMAGE blocks received after the last FRAMEDONE (a frame cut short by an error).
    pub partial_blocks: u64,
}

/// Most problems recorded of each kind (a broken stream must not fill memory).
const MAX_PROBLEMS: usize = 100;

/// The largest payload the PC accepts: an IMAGE block of the whole image (plus its four
/// bounds); longer messages are skipped without storing them.
fn max_payload(cfg: &PcConfig) -> u64 {
    cfg.width as u64 * cfg.height as u64 + 4
}

/// The message being received.
#[derive(Debug)]
enum Rx {
    /// Reading a header.
    Header {
        words: [u32; HEADER_WORDS],
        have: usize,
    },
    /// Reading a payload.
    Payload { header: Header, payload: Vec<u32> },
    /// Skipping a payload too long to keep.
    Skip { header: Header, left: u64 },
}

/// How often a long frame shows its progress (wall time).
pub const PROGRESS_EVERY: std::time::Duration = std::time::Duration::from_secs(2);

/// The frames a run has finished, shared with whoever watches it from another thread
/// (`ppds sweep` shows where its runs are): the PC program stores each frame's number
/// when the frame is complete.
#[derive(Clone, Debug, Default)]
pub struct FrameCount(pub std::sync::Arc<std::sync::atomic::AtomicU32>);

impl FrameCount {
    /// Frames finished so far.
    pub fn get(&self) -> u32 {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }
}

impl PartialEq for FrameCount {
    /// The same counter (not the same count).
    fn eq(&self, other: &FrameCount) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

/// The PC program.
pub struct PcProgram {
    cfg: PcConfig,
    out: Vec<u32>,
    cursor: usize,
    stop_queued: bool,
    rx: Rx,
    /// When the current message's first word arrived.
    msg_start: Cycle,
    image: Image,
    frame_first: Option<Cycle>,
    frame_blocks: u64,
    frame_pixels: u64,
    writer: Option<Sender<Frame>>,
    started: Instant,
    /// When progress was last shown (a frame's end, or a line within a long frame).
    shown: Instant,
    results: PcResults,
    /// `MOTION` messages, one per frame after the first (scripted motion).
    motion: Vec<Vec<u32>>,
    /// Where finished frames are counted for another thread.
    count: Option<FrameCount>,
}

impl PcProgram {
    /// A PC program that sends `stream` (the scene, from [`encode::encode_scene`]) and
    /// then receives `cfg.frames` frames. Finished frames go to `writer` if given.
    pub fn new(cfg: PcConfig, stream: Vec<u32>, writer: Option<Sender<Frame>>) -> PcProgram {
        let image = Image::new(cfg.format, cfg.width, cfg.height);
        PcProgram {
            cfg,
            out: stream,
            cursor: 0,
            stop_queued: false,
            rx: Rx::Header {
                words: [0; HEADER_WORDS],
                have: 0,
            },
            msg_start: 0,
            image,
            frame_first: None,
            frame_blocks: 0,
            frame_pixels: 0,
            writer,
            started: Instant::now(),
            shown: Instant::now(),
            results: PcResults::default(),
            motion: Vec::new(),
            count: None,
        }
    }

    /// Counts finished frames in `count` as well.
    pub fn with_frame_count(mut self, count: Option<FrameCount>) -> PcProgram {
        self.count = count;
        self
    }

    /// The PC moves the objects (scripted motion, `START` without the random-motion
    /// flag): `messages[k]` is the `MOTION` message of the frame after frame `k + 1`,
    /// sent as soon as frame `k + 1`'s `FRAMEDONE` has arrived — an interactive PC
    /// decides the next frame's motion once it has seen the frame (the root waits for
    /// it before moving anything).
    pub fn with_motion(mut self, messages: Vec<Vec<u32>>) -> PcProgram {
        self.motion = messages;
        self
    }

    /// Frames finished so far.
    pub fn frames_done(&self) -> u32 {
        self.results.timings.len() as u32
    }

    /// The results so far (see [`PcProgram::take_results`]).
    pub fn results(&self) -> &PcResults {
        &self.results
    }

    /// Takes the results, and drops the program's end of the writer channel (so the
    /// writer thread can finish).
    pub fn take_results(&mut self) -> PcResults {
        self.writer = None;
        let mut r = std::mem::take(&mut self.results);
        r.words_sent = self.cursor;
        r.partial_blocks = self.frame_blocks;
        r
    }

    fn error(&mut self, msg: String) {
        if self.results.errors.len() < MAX_PROBLEMS {
            self.results.errors.push(msg);
        }
    }

    fn warning(&mut self, msg: String) {
        if self.results.warnings.len() < MAX_PROBLEMS {
            self.results.warnings.push(msg);
        }
    }

    /// A whole message has arrived at `now`.
    fn message(&mut self, header: Header, payload: Vec<u32>, now: Cycle) {
        let at = format!("cycle {now}");
        let name = encode::type_name(header.kind);
        if header.destination != PC {
            self.error(format!(
                "{at}: a {name} message from node {} for node {} reached the PC",
                header.source, header.destination
            ));
            return;
        }
        if self.frame_first.is_none() {
            self.frame_first = Some(self.msg_start);
        }
        match header.msg_type() {
            Some(MsgType::Image) => self.image_block(&payload, header.source, now),
            Some(MsgType::FrameDone) => self.frame_done(&payload, now),
            _ => self.error(format!(
                "{at}: unexpected {name} message from node {} ({} words)",
                header.source, header.length
            )),
        }
    }

    fn image_block(&mut self, p: &[u32], source: u32, now: Cycle) {
        let (w, h) = (self.cfg.width, self.cfg.height);
        let what = |p: &[u32]| {
            format!(
                "cycle {now}: IMAGE from node {source} {:?}",
                &p[..p.len().min(4)]
            )
        };
        if p.len() < 4 {
            let m = format!("{}: {} words, fewer than the 4 bounds", what(p), p.len());
            self.error(m);
            return;
        }
        let (x0, y0, x1, y1) = (p[0], p[1], p[2], p[3]);
        if x0 > x1 || y0 > y1 || x1 >= w || y1 >= h {
            let m = format!(
                "{}: block ({x0},{y0})–({x1},{y1}) is not inside the {w}x{h} image",
                what(p)
            );
            self.error(m);
            return;
        }
        let n = (x1 - x0 + 1) as u64 * (y1 - y0 + 1) as u64;
        if p.len() as u64 != 4 + n {
            let m = format!(
                "{}: {} pixel words for a block of {n} pixels",
                what(p),
                p.len() - 4
            );
            self.error(m);
            return;
        }
        let mask = match self.cfg.format {
            PixelFormat::Grey => 0xff,
            PixelFormat::Rgb => 0xff_ffff,
        };
        let mut bad = 0u64;
        let mut i = 4;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let v = p[i];
                i += 1;
                if v & !mask != 0 {
                    bad += 1;
                }
                match self.cfg.format {
                    PixelFormat::Grey => self.image.set_grey(x, y, v as u8),
                    PixelFormat::Rgb => self.image.set_rgb(x, y, crate::image::unpack_rgb(v)),
                }
            }
        }
        if bad > 0 {
            let m = format!(
                "{}: {bad} pixel words have bits set outside a {} pixel",
                what(p),
                self.cfg.format
            );
            self.error(m);
        }
        self.frame_blocks += 1;
        self.frame_pixels += n;
        self.progress_within_frame(now);
    }

    /// A frame that takes long (balls-4 at 640×480: minutes) shows how far it has got,
    /// at most every [`PROGRESS_EVERY`] of wall time: the pixels received so far, as a
    /// share of the whole image (a coherent frame re-traces only part of it, so there
    /// the share understates how far the frame has got).
    fn progress_within_frame(&mut self, now: Cycle) {
        if !self.cfg.progress || self.shown.elapsed() < PROGRESS_EVERY {
            return;
        }
        self.shown = Instant::now();
        let frame = self.frames_done() + 1;
        let all = self.cfg.width as u64 * self.cfg.height as u64;
        let wall = self.started.elapsed().as_secs_f64();
        eprintln!(
            "ppds: frame {frame}/{}: {} of {all} pixels ({:.0} %) · emulated {:.3} s · wall {wall:.1} s",
            self.cfg.frames,
            self.frame_pixels,
            100.0 * self.frame_pixels as f64 / all.max(1) as f64,
            seconds(now),
        );
    }

    fn frame_done(&mut self, p: &[u32], now: Cycle) {
        let frame = self.frames_done() + 1;
        if p.len() != 2 {
            self.error(format!(
                "cycle {now}: FRAMEDONE with {} words (expected frame, pixels)",
                p.len()
            ));
        }
        let root_frame = p.first().copied().unwrap_or(0);
        let pixels_reported = p.get(1).copied().unwrap_or(0);
        if frame > self.cfg.frames {
            self.error(format!(
                "cycle {now}: FRAMEDONE {root_frame} after the last of {} frames",
                self.cfg.frames
            ));
            return;
        }
        if pixels_reported as u64 != self.frame_pixels {
            self.warning(format!(
                "frame {frame}: FRAMEDONE says {pixels_reported} pixels, {} arrived in {} blocks",
                self.frame_pixels, self.frame_blocks
            ));
        }
        let wall = self.started.elapsed().as_secs_f64();
        self.results.timings.push(FrameTiming {
            frame,
            root_frame,
            first_message: self.frame_first.unwrap_or(now),
            last_message: now,
            pixels_reported,
            pixels_received: self.frame_pixels,
            blocks: self.frame_blocks,
            wall_seconds: wall,
        });
        self.frame_first = None;
        self.frame_blocks = 0;
        self.frame_pixels = 0;
        // The image stays: with coherence the next frame only re-traces what changed.
        let f = Frame {
            index: frame,
            image: self.image.clone(),
        };
        if self.cfg.keep_frames {
            self.results.frames.push(f.clone());
        }
        if let Some(tx) = &self.writer {
            if tx.send(f).is_err() {
                self.writer = None;
                self.warning(format!(
                    "frame {frame}: the frame writer has stopped; later frames are not written"
                ));
            }
        }
        if let Some(c) = &self.count {
            c.0.store(frame, std::sync::atomic::Ordering::Relaxed);
        }
        if self.cfg.progress {
            self.shown = Instant::now();
            let emu = seconds(now);
            let rate = if wall > 0.0 { emu / wall } else { 0.0 };
            eprintln!(
                "ppds: frame {frame}/{} done · emulated {emu:.3} s · wall {wall:.1} s · {rate:.2}× real time",
                self.cfg.frames
            );
        }
        if frame < self.cfg.frames {
            if let Some(m) = self.motion.get(frame as usize - 1) {
                self.out.extend_from_slice(m);
            }
        }
        if frame == self.cfg.frames && !self.stop_queued {
            self.stop_queued = true;
            self.out.extend_from_slice(&encode::stop(self.cfg.root));
        }
    }
}

impl PcSide for PcProgram {
    fn next_word(&mut self, _now: Cycle) -> Option<u32> {
        let w = self.out.get(self.cursor).copied()?;
        self.cursor += 1;
        if self.stop_queued && self.cursor == self.out.len() {
            self.results.stop_sent = true;
        }
        Some(w)
    }

    fn receive(&mut self, word: u32, now: Cycle) {
        self.results.words_received += 1;
        let rx = std::mem::replace(
            &mut self.rx,
            Rx::Header {
                words: [0; HEADER_WORDS],
                have: 0,
            },
        );
        self.rx = match rx {
            Rx::Header { mut words, have } => {
                if have == 0 {
                    self.msg_start = now;
                }
                words[have] = word;
                if have + 1 < HEADER_WORDS {
                    Rx::Header {
                        words,
                        have: have + 1,
                    }
                } else {
                    let header = Header::from_words(words);
                    let len = header.length as u64;
                    if len == 0 {
                        self.message(header, Vec::new(), now);
                        Rx::Header {
                            words: [0; HEADER_WORDS],
                            have: 0,
                        }
                    } else if len > max_payload(&self.cfg) {
                        self.error(format!(
                            "cycle {now}: a {} message from node {} claims {len} payload words, more than the {} the PC accepts; skipped",
                            encode::type_name(header.kind),
                            header.source,
                            max_payload(&self.cfg)
                        ));
                        Rx::Skip { header, left: len }
                    } else {
                        Rx::Payload {
                            header,
                            payload: Vec::with_capacity(len as usize),
                        }
                    }
                }
            }
            Rx::Payload {
                header,
                mut payload,
            } => {
                payload.push(word);
                if payload.len() as u64 == header.length as u64 {
                    self.message(header, payload, now);
                    Rx::Header {
                        words: [0; HEADER_WORDS],
                        have: 0,
                    }
                } else {
                    Rx::Payload { header, payload }
                }
            }
            Rx::Skip { header, left } => {
                if left <= 1 {
                    Rx::Header {
                        words: [0; HEADER_WORDS],
                        have: 0,
                    }
                } else {
                    Rx::Skip {
                        header,
                        left: left - 1,
                    }
                }
            }
        };
    }
}

/// What the writer thread wrote.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Written {
    /// The PNG files, in frame order.
    pub paths: Vec<PathBuf>,
    /// The frames that could not be written, each with its file and why, in frame order
    /// (the writer goes on with the next frame: a full disk fails them all, one file that
    /// cannot be replaced only its own frame).
    pub errors: Vec<String>,
}

impl Written {
    /// The frames that could not be written, as one line: the first error and how many
    /// more; `None` when every frame was written.
    pub fn error(&self) -> Option<String> {
        let first = self.errors.first()?;
        Some(match self.errors.len() {
            1 => first.clone(),
            n => format!("{first} (and {} more frames)", n - 1),
        })
    }
}

/// A thread that encodes frames as PNG files `frame-0001.png`, `frame-0002.png`, … in a
/// directory, fed over a bounded channel.
pub struct FrameWriter {
    tx: Option<Sender<Frame>>,
    handle: Option<JoinHandle<Written>>,
}

/// Frames the channel holds before the simulation thread waits for the writer (bounds
/// memory: a 640×480 grey frame is 300 KB).
const WRITER_QUEUE: usize = 4;

/// The file name of frame `index`.
pub fn frame_file_name(index: u32) -> String {
    format!("frame-{index:04}.png")
}

impl FrameWriter {
    /// Creates `dir` if needed and starts the thread.
    ///
    /// # Errors
    /// When the directory cannot be created (the message names it).
    pub fn spawn(dir: impl AsRef<Path>) -> Result<FrameWriter, String> {
        let dir = dir.as_ref().to_path_buf();
        std::fs::create_dir_all(&dir)
            .map_err(|e| format!("{}: cannot create the output directory: {e}", dir.display()))?;
        let (tx, rx) = bounded::<Frame>(WRITER_QUEUE);
        let handle = std::thread::Builder::new()
            .name("ppds-frame-writer".into())
            .spawn(move || {
                let mut w = Written::default();
                for f in rx {
                    let path = dir.join(frame_file_name(f.index));
                    match f.image.write_png(&path) {
                        Ok(()) => w.paths.push(path),
                        Err(e) => {
                            w.errors.push(format!("frame {}: {e}", f.index));
                            // A file cut short (a full disk) is no frame: do not leave it
                            // to be taken for one. Best effort: it may not exist at all.
                            let _ = std::fs::remove_file(&path);
                        }
                    }
                }
                w
            })
            .map_err(|e| format!("cannot start the frame writer thread: {e}"))?;
        Ok(FrameWriter {
            tx: Some(tx),
            handle: Some(handle),
        })
    }

    /// A sender for the PC program.
    pub fn sender(&self) -> Option<Sender<Frame>> {
        self.tx.clone()
    }

    /// Waits for every frame sent so far to be written (every sender must have been
    /// dropped, see [`PcProgram::take_results`]).
    pub fn finish(mut self) -> Written {
        self.tx = None;
        match self.handle.take().map(JoinHandle::join) {
            Some(Ok(w)) => w,
            Some(Err(_)) => Written {
                paths: Vec::new(),
                errors: vec!["the frame writer thread panicked".into()],
            },
            None => Written::default(),
        }
    }
}

impl Drop for FrameWriter {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> PcConfig {
        PcConfig {
            root: 0,
            width: 4,
            height: 2,
            format: PixelFormat::Grey,
            frames: 2,
            progress: false,
            keep_frames: true,
        }
    }

    fn feed(p: &mut PcProgram, words: &[u32], t: &mut Cycle) {
        for &w in words {
            *t += 10;
            p.receive(w, *t);
        }
    }

    fn msg(kind: MsgType, payload: &[u32]) -> Vec<u32> {
        let mut v = Header::new(PC, kind, 0, payload.len() as u32)
            .words()
            .to_vec();
        v.extend_from_slice(payload);
        v
    }

    #[test]
    fn assembles_frames_and_stops_after_the_last() {
        let mut p = PcProgram::new(cfg(), vec![1, 2, 3], None);
        assert_eq!(
            (
                p.next_word(0),
                p.next_word(0),
                p.next_word(0),
                p.next_word(0)
            ),
            (Some(1), Some(2), Some(3), None)
        );
        let mut t = 100;
        feed(
            &mut p,
            &msg(MsgType::Image, &[0, 0, 3, 0, 1, 2, 3, 4]),
            &mut t,
        );
        feed(&mut p, &msg(MsgType::Image, &[1, 1, 2, 1, 9, 8]), &mut t);
        feed(&mut p, &msg(MsgType::FrameDone, &[0, 6]), &mut t);
        assert_eq!(p.frames_done(), 1);
        assert_eq!(p.next_word(t), None, "no STOP before the last frame");
        feed(&mut p, &msg(MsgType::Image, &[0, 1, 0, 1, 7]), &mut t);
        feed(&mut p, &msg(MsgType::FrameDone, &[1, 1]), &mut t);
        let stop: Vec<u32> = std::iter::from_fn(|| p.next_word(t)).collect();
        assert_eq!(stop, encode::stop(0).to_vec());
        let r = p.take_results();
        assert!(
            r.stop_sent && r.errors.is_empty() && r.warnings.is_empty(),
            "{r:?}"
        );
        assert_eq!(r.frames.len(), 2);
        assert_eq!(r.frames[0].image.data(), &[1, 2, 3, 4, 0, 9, 8, 0]);
        assert_eq!(
            r.frames[1].image.data(),
            &[1, 2, 3, 4, 7, 9, 8, 0],
            "frame 2 starts from frame 1"
        );
        let t0 = r.timings[0];
        assert_eq!(
            (t0.frame, t0.blocks, t0.pixels_received, t0.first_message),
            (1, 2, 6, 110)
        );
        assert_eq!(t0.last_message, 110 + 10 * (12 + 10 + 6 - 1));
        assert_eq!(r.timings[1].root_frame, 1);
    }

    #[test]
    fn motion_goes_out_after_each_frame_but_the_last() {
        let m1 = vec![11, 12];
        let m2 = vec![21];
        let mut p = PcProgram::new(PcConfig { frames: 3, ..cfg() }, vec![1], None)
            .with_motion(vec![m1.clone(), m2.clone()]);
        let drain = |p: &mut PcProgram| std::iter::from_fn(|| p.next_word(0)).collect::<Vec<_>>();
        assert_eq!(drain(&mut p), vec![1], "no motion before frame 1 is done");
        let mut t = 0;
        feed(&mut p, &msg(MsgType::FrameDone, &[0, 0]), &mut t);
        assert_eq!(drain(&mut p), m1);
        feed(&mut p, &msg(MsgType::FrameDone, &[1, 0]), &mut t);
        assert_eq!(drain(&mut p), m2);
        feed(&mut p, &msg(MsgType::FrameDone, &[2, 0]), &mut t);
        assert_eq!(
            drain(&mut p),
            encode::stop(0).to_vec(),
            "STOP, no motion, after the last"
        );
        assert!(p.take_results().stop_sent);
    }

    #[test]
    fn bad_messages_are_errors_not_panics() {
        let mut p = PcProgram::new(cfg(), vec![], None);
        let mut t = 0;
        feed(
            &mut p,
            &msg(MsgType::Image, &[0, 0, 4, 0, 1, 2, 3, 4, 5]),
            &mut t,
        ); // outside
        feed(&mut p, &msg(MsgType::Image, &[0, 0, 1, 0, 1]), &mut t); // short
        feed(&mut p, &msg(MsgType::Image, &[0, 0, 0, 0, 0x100]), &mut t); // bad pixel
        feed(&mut p, &msg(MsgType::Image, &[2]), &mut t);
        feed(&mut p, &msg(MsgType::Pack, &[]), &mut t);
        let mut long = Header::new(PC, MsgType::Image, 3, 1000).words().to_vec();
        long.extend(std::iter::repeat_n(0, 1000));
        feed(&mut p, &long, &mut t);
        let mut other = Header::new(2, MsgType::FrameDone, 1, 2).words().to_vec();
        other.extend([0, 0]);
        feed(&mut p, &other, &mut t);
        feed(&mut p, &msg(MsgType::FrameDone, &[0, 1]), &mut t);
        let r = p.take_results();
        assert_eq!(r.errors.len(), 7, "{:#?}", r.errors);
        assert!(
            r.errors[0].contains("not inside the 4x2 image"),
            "{}",
            r.errors[0]
        );
        assert!(
            r.errors[1].contains("1 pixel words for a block of 2"),
            "{}",
            r.errors[1]
        );
        assert!(
            r.errors[2].contains("outside a grey pixel"),
            "{}",
            r.errors[2]
        );
        assert!(r.errors[4].contains("unexpected PACK"), "{}", r.errors[4]);
        assert!(
            r.errors[5].contains("claims 1000 payload words"),
            "{}",
            r.errors[5]
        );
        assert!(
            r.errors[6].contains("for node 2 reached the PC"),
            "{}",
            r.errors[6]
        );
        assert_eq!(
            r.timings.len(),
            1,
            "the stream stays in step after a skipped message"
        );
        assert!(r.warnings.is_empty(), "1 pixel arrived: {:?}", r.warnings);
    }

    #[test]
    fn writer_writes_pngs_off_thread() {
        let dir = std::env::temp_dir().join(format!("ppds-writer-{}", std::process::id()));
        let w = FrameWriter::spawn(&dir).unwrap();
        let mut p = PcProgram::new(
            PcConfig {
                frames: 1,
                keep_frames: false,
                ..cfg()
            },
            vec![],
            w.sender(),
        );
        let mut t = 0;
        feed(&mut p, &msg(MsgType::Image, &[0, 0, 0, 0, 200]), &mut t);
        feed(&mut p, &msg(MsgType::FrameDone, &[0, 1]), &mut t);
        let _ = p.take_results();
        let written = w.finish();
        assert_eq!(written.error(), None);
        assert_eq!(written.paths, vec![dir.join("frame-0001.png")]);
        let img = Image::read_png(&written.paths[0]).unwrap();
        assert_eq!(img.grey(0, 0), Some(200));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_writer_goes_on_after_a_frame_it_cannot_write() {
        let dir = std::env::temp_dir().join(format!("ppds-writer-bad-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        // A directory where frame 1 goes: no PNG can be written there (even by root).
        std::fs::create_dir_all(dir.join("frame-0001.png")).unwrap();
        let w = FrameWriter::spawn(&dir).unwrap();
        let mut p = PcProgram::new(
            PcConfig {
                frames: 2,
                keep_frames: false,
                ..cfg()
            },
            vec![],
            w.sender(),
        );
        let mut t = 0;
        for frame in 1..=2 {
            feed(&mut p, &msg(MsgType::Image, &[0, 0, 0, 0, 200]), &mut t);
            feed(&mut p, &msg(MsgType::FrameDone, &[frame - 1, 1]), &mut t);
        }
        let _ = p.take_results();
        let written = w.finish();
        assert_eq!(written.paths, vec![dir.join("frame-0002.png")]);
        assert_eq!(written.errors.len(), 1, "{:?}", written.errors);
        let e = written.error().unwrap();
        assert!(
            e.starts_with("frame 1: ") && e.contains("frame-0001.png"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
