//! The firmware's checks of what it receives, on the emulated PPDS: malformed and
//! out-of-order messages make the root or a worker stop with its own
//! `SimError::Fault { fault: Fault::Firmware { reason, value }, .. }` — the right node,
//! reason and value — and not a firmware panic, a deadlock or a hang; the outcome keeps
//! what the run produced before (every node's report, the PC's frames).
//!
//! **How the messages get there.** The network is the PPDS (root 0 and workers 1–3, each
//! one hop from the others) with a scripted stand-in for the PC on the root's printer
//! port, built as in `firmware_smoke.rs`. Each test sends a correct prefix of the PC's
//! stream (`docs/protocol.md`, "Start-up: PC → root"; the order `host/src/pc/encode.rs`
//! writes) and then one bad message:
//! * to the root (destination 0): the root's own checks (`ppds_root`, `RootRx::place`,
//!   `root_message`, `scripted_motion`);
//! * to a worker (destination 1–3): the root's link layer stores and forwards every
//!   message that is not for itself, whatever its type (`docs/protocol.md`: "A node that
//!   receives a message addressed to another node stores it and sends it on";
//!   `ppds_protocol::mailbox::header_in` and `finish`), so the PC reaches a worker's
//!   checks (`ppds_node`, `handle`, `receive_object`, `place_memory`, `place_page`) with
//!   any message a worker can receive, its source word as the PC wrote it. That is the
//!   simplest honest route: the worker sees exactly what a faulty or hostile neighbour
//!   would send, through the real link protocol, with no test code on a comm port but
//!   the PC. The object checks the root's own relaying reaches (a sphere of radius 0)
//!   go the normal way, as `SPHRE` to the root, which forwards it as `OBJ`; a malformed
//!   object the root itself refuses first (a POLY whose vertex count does not match its
//!   length) is sent to the worker as `OBJ`.
//!
//! The PC's printer port gives no credits (`Mailbox::credited`): a message the root
//! forwards holds one of that port's two landing buffers until it has gone on, so the
//! script leaves a gap between the messages it sends to workers (three in a burst are
//! the root's clean "a message came without a free landing buffer (credit lost)",
//! `root_rejects_a_burst_of_messages_to_forward_from_the_pc`).
//!
//! Every message of a fixed or computable length is checked against it before its
//! payload is read (section "message lengths": each type, short or long). Malformed
//! input that once panicked the firmware (an unchecked sum of message words overflowed)
//! or that no check caught has its tests in the section before the last; they found the
//! checks the firmware lacked. The checks no message can reach are listed at the end.

mod pc_port;

use c40::{Machine, Scalar, F40};
use c40_sim::device::{Device, DevicePort, Next};
use c40_sim::time::NEVER;
use c40_sim::topology::{self, Topology};
use c40_sim::{Cycle, Fault, Network, Program, RunOutcome, SimConfig, SimError};
use ppds_node::{Worker, WorkerConfig};
use ppds_protocol::{Header, MsgType, NetConfig, MAX_NODES, PC};
use ppds_root::{Root, RootConfig, Tiles};
use std::collections::VecDeque;

/// The firmware's scalar: the C40's (one word per scalar on the wire).
type S = c40_sim::meter::C40;

struct RootProg(RootConfig);
impl Program for RootProg {
    fn run<M: Machine>(self, m: &mut M) {
        Root::<S>::new(self.0).run(m)
    }
}

/// A worker; `pages` 0 is the thesis's whole-memory virtual memory, else the page budget
/// (`Worker::with_pages`).
struct WorkerProg(WorkerConfig, u32);
impl Program for WorkerProg {
    fn run<M: Machine>(self, m: &mut M) {
        Worker::<S>::new(self.0).with_pages(self.1).run(m)
    }
}

/// The image size of every test.
const W: u32 = 16;
const H: u32 = 12;
/// Cycles the PC waits between the messages it sends for a worker (2 ms at 25 MHz: far
/// more than one forward takes, see the module doc).
const GAP: Cycle = 50_000;
/// Page budget of the paged workers (as `ppds run --vm pages` uses).
const PAGE_WORDS: u32 = 512;

/// A scalar as the PC sends it (`Scalar::from_f64`, as `pc::encode` writes every one).
fn s(x: f64) -> u32 {
    <F40 as Scalar>::from_f64(x).to_words()[0]
}

/// A message from the PC to `dest` (0 is the root).
fn msg(dest: u32, kind: MsgType, payload: &[u32]) -> Vec<u32> {
    raw(dest, kind as u32, payload.len() as u32, payload)
}

/// A message with any type code and length word (the payload sent is `payload`,
/// whatever `length` says).
fn raw(dest: u32, code: u32, length: u32, payload: &[u32]) -> Vec<u32> {
    let h = Header {
        destination: dest,
        kind: code,
        source: PC,
        length,
        route: 0,
    };
    let mut v = h.words().to_vec();
    v.extend_from_slice(payload);
    v
}

/// The view, the light, the surfaces and the bounds: everything the root needs before
/// it sends VIEW (it does on BOUNDS, `Root::run` step 1). `docs/protocol.md`,
/// "Start-up"; the scene of `firmware_smoke.rs`.
fn view() -> Vec<u32> {
    let mut v = Vec::new();
    v.extend(msg(0, MsgType::From, &[s(0.0), s(0.0), s(10.0)]));
    v.extend(msg(0, MsgType::At, &[s(0.0), s(0.0), s(0.0)]));
    v.extend(msg(0, MsgType::Up, &[s(0.0), s(1.0), s(0.0)]));
    v.extend(msg(0, MsgType::Angle, &[s(40.0)]));
    v.extend(msg(0, MsgType::Resolution, &[W, H]));
    v.extend(msg(0, MsgType::Background, &[s(0.1), s(0.1), s(0.2)]));
    v.extend(light());
    v.extend(surface());
    v.extend(surface());
    v.extend(msg(0, MsgType::Bounds, &BOUNDS.map(s)));
    v
}

/// The scene's bounding box: min x, y, z, max x, y, z.
const BOUNDS: [f64; 6] = [-3.0, -3.0, -1.0, 3.0, 3.0, 1.0];

fn light() -> Vec<u32> {
    msg(0, MsgType::Light, &[s(-10.0), s(10.0), s(10.0)])
}

fn surface() -> Vec<u32> {
    let f = [1.0, 0.5, 0.5, 0.8, 0.0, 20.0, 0.0, 1.0];
    msg(0, MsgType::Surface, &f.map(s))
}

/// The three spheres (ids 1–3: the ones a MOTION may move).
fn spheres() -> Vec<u32> {
    let mut v = Vec::new();
    v.extend(msg(
        0,
        MsgType::Sphere,
        &[1, 0, s(-1.5), s(1.0), s(0.0), s(1.0)],
    ));
    v.extend(msg(
        0,
        MsgType::Sphere,
        &[2, 1, s(1.5), s(-1.0), s(0.0), s(1.2)],
    ));
    v.extend(msg(
        0,
        MsgType::Sphere,
        &[3, 0, s(0.0), s(0.0), s(-1.0), s(0.8)],
    ));
    v
}

/// START: `frames`, grey pixels, no coherence, scripted motion (flags 0), 4 rows per
/// first block, 256 pixels per block, ε, seed, speed.
fn start(frames: u32) -> Vec<u32> {
    msg(0, MsgType::Start, &[frames, 0, 4, 256, s(1e-4), 0, s(1.0)])
}

/// The whole start-up stream of a correct run of `frames` frames.
fn scene(frames: u32) -> Vec<u32> {
    let mut v = view();
    v.extend(spheres());
    v.extend(start(frames));
    v
}

fn stop() -> Vec<u32> {
    msg(0, MsgType::Stop, &[])
}

/// MOTION (`docs/protocol.md`; the root's `scripted_motion`): for `frame`, each sphere
/// `id` to a new centre.
fn motion(frame: u32, moves: &[(u32, [f64; 3])]) -> Vec<u32> {
    let mut p = vec![frame, moves.len() as u32];
    for (id, c) in moves {
        p.push(*id);
        p.extend(c.map(s));
    }
    msg(0, MsgType::Motion, &p)
}

/// One step of the PC's script: its words go out once `after_frames` FRAMEDONEs have
/// come and `gap` cycles have passed since the previous step's last word went out.
struct Step {
    after_frames: u32,
    gap: Cycle,
    words: Vec<u32>,
}

/// A step sent as soon as the previous one has gone (no gap).
fn now(words: Vec<u32>) -> Step {
    Step {
        after_frames: 0,
        gap: 0,
        words,
    }
}

/// A step after the gap a forwarded message needs.
fn later(words: Vec<u32>) -> Step {
    Step {
        after_frames: 0,
        gap: GAP,
        words,
    }
}

/// A step once `frames` FRAMEDONEs have come.
fn after(frames: u32, words: Vec<u32>) -> Step {
    Step {
        after_frames: frames,
        gap: GAP,
        words,
    }
}

/// The PC: plays its script as fast as the card's FIFO takes the words, and keeps
/// everything the root sends it.
struct Pc {
    steps: VecDeque<Step>,
    out: VecDeque<u32>,
    /// When the last word of the previous step went into the FIFO.
    sent_at: Cycle,
    inbox: Vec<u32>,
    /// The image, as the IMAGE blocks have filled it (`None`: no pixel yet).
    frame: Vec<Option<u32>>,
    /// Pixels of IMAGE blocks that fell outside the image.
    outside: u64,
    /// FRAMEDONE payloads: (frame, pixels).
    frames_done: Vec<(u32, u32)>,
    /// Any other message.
    other: Vec<Header>,
}

impl Pc {
    fn new(steps: Vec<Step>) -> Pc {
        Pc {
            steps: steps.into(),
            out: VecDeque::new(),
            sent_at: 0,
            inbox: Vec::new(),
            frame: vec![None; (W * H) as usize],
            outside: 0,
            frames_done: Vec::new(),
            other: Vec::new(),
        }
    }

    fn ready(&self, now: Cycle) -> Option<Cycle> {
        let s = self.steps.front()?;
        if self.frames_done.len() < s.after_frames as usize {
            return None;
        }
        Some((self.sent_at + s.gap).max(now))
    }

    fn image(&mut self, body: &[u32]) {
        let [x0, y0, x1, y1] = [body[0], body[1], body[2], body[3]];
        let mut i = 4;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let px = body.get(i).copied();
                i += 1;
                if x < W && y < H {
                    self.frame[(y * W + x) as usize] = px;
                } else {
                    self.outside += 1;
                }
            }
        }
    }
}

impl Device for Pc {
    fn run(&mut self, port: &mut DevicePort<'_>) -> Next {
        let t = port.now();
        loop {
            if self.out.is_empty() {
                match self.ready(t) {
                    Some(at) if at <= t => {
                        let s = self.steps.pop_front().unwrap();
                        self.out.extend(s.words);
                    }
                    _ => break,
                }
            }
            if !pc_port::send(port, &mut self.out) {
                break;
            }
            self.sent_at = t;
        }
        for (h, body) in pc_port::receive(port, &mut self.inbox) {
            match h.msg_type() {
                Some(MsgType::Image) if body.len() >= 4 => self.image(&body),
                Some(MsgType::FrameDone) if body.len() == 2 => {
                    self.frames_done.push((body[0], body[1]))
                }
                _ => self.other.push(h),
            }
        }
        // Idle: at the next scripted step's time.
        pc_port::next(port, &self.out, self.ready(t + 1).unwrap_or(NEVER))
    }
    fn as_any(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

fn net_config(t: &Topology, me: usize) -> NetConfig {
    // The host's own route tables, as `ppds run` gives them to the firmware.
    ppds_host::run::net_configs(t).expect("a topology the firmware takes")[me]
}

/// What a run left: the outcome and the PC.
struct Run {
    out: RunOutcome,
    pc: Pc,
}

/// Runs the PPDS (whole-memory workers, or paged with `pages`) with the PC playing
/// `steps`. The quantum is the one for exchanges answered by interrupt routines (every
/// forward here is one); the cycle limit turns a firmware that spins into a `Runaway`
/// after 2 emulated seconds instead of a hung test.
fn run_with(steps: Vec<Step>, pages: u32) -> Run {
    let topo = topology::ppds();
    let cfg = SimConfig::default()
        .with_quantum(c40_sim::EXCHANGE_QUANTUM)
        .without_link_events()
        .with_cycle_limit(50_000_000);
    let mut net = Network::new(cfg);
    let tiles = Tiles::for_network(topo.node_count() as u32, topo.root() as u32);
    for node in 0..topo.node_count() {
        let cfg = net_config(&topo, node);
        let map = c40::memmap::MemoryMap::PPDS;
        if node == topo.root() {
            net.add_node(map, RootProg(RootConfig { net: cfg, tiles }));
        } else {
            net.add_node(map, WorkerProg(WorkerConfig { net: cfg, tiles }, pages));
        }
    }
    net.wire(&topo, Default::default()).unwrap();
    let at = topo.printer_port();
    net.attach_device(at.node, at.port.number(), Box::new(Pc::new(steps)))
        .unwrap();
    let mut out = net.run();
    let pc = out
        .devices
        .pop()
        .and_then(|mut d| d.as_any().downcast_mut::<Pc>().map(take))
        .expect("the PC is handed back");
    Run { out, pc }
}

fn take(p: &mut Pc) -> Pc {
    std::mem::replace(p, Pc::new(Vec::new()))
}

fn run(steps: Vec<Step>) -> Run {
    run_with(steps, 0)
}

impl Run {
    /// Asserts the run stopped on `node`'s firmware check `reason` with `value`, and
    /// that the outcome still holds every node's report, the faulting node's at the
    /// fault's time.
    fn expect_fault(&self, node: usize, reason: &str, value: u32) {
        match &self.out.result {
            Err(SimError::Fault {
                node: n,
                time,
                fault:
                    Fault::Firmware {
                        reason: r,
                        value: v,
                    },
            }) => {
                assert_eq!(
                    (*n, *r, *v),
                    (node, reason, value),
                    "the fault (node, reason, value)"
                );
                assert_eq!(self.out.nodes.len(), 4, "every node's report is kept");
                assert_eq!(
                    self.out.nodes[node].time, *time,
                    "the faulting node's clock"
                );
                assert!(*time > 0 && *time <= self.out.end_time());
                assert!(
                    self.out.nodes.iter().all(|r| !r.finished),
                    "no node returned: the fault stopped the run"
                );
                for (i, r) in self.out.nodes.iter().enumerate() {
                    assert!(r.stats().compute > 0, "node {i} ran and its stats are kept");
                }
            }
            other => panic!(
                "expected node {node} to fault with {reason:?} ({value}), got {}",
                match other {
                    Ok(()) => "a clean run".to_string(),
                    Err(e) => e.to_string(),
                }
            ),
        }
        assert!(self.pc.other.is_empty(), "the PC got {:?}", self.pc.other);
    }

    /// Asserts the run ended cleanly, every frame complete.
    fn expect_clean(&self, frames: u32) {
        if let Err(e) = &self.out.result {
            panic!("expected a clean run, got {e}");
        }
        assert_eq!(self.pc.frames_done.len(), frames as usize);
        self.expect_frame_complete();
    }

    /// The PC got the first frame whole before the fault.
    fn expect_frame_complete(&self) {
        assert_eq!(
            self.pc.frames_done.first(),
            Some(&(0, W * H)),
            "FRAMEDONE 0"
        );
        assert!(
            self.pc
                .frame
                .iter()
                .all(|p| matches!(p, Some(v) if *v <= 255)),
            "every pixel of the frame arrived with a grey value"
        );
    }

    /// Annotations of `tag` a node left (kept in its report).
    fn notes(&self, node: usize, tag: u32) -> usize {
        self.out.nodes[node]
            .core
            .annotations
            .iter()
            .filter(|a| a.1 == tag)
            .count()
    }
}

/// A correct run of `frames` frames, then `bad` (steps after the first frame), with STOP
/// never sent: the run can only end on a fault.
fn after_first_frame(frames: u32, bad: Vec<Step>) -> Vec<Step> {
    let mut steps = vec![now(scene(frames))];
    steps.extend(bad);
    steps
}

// ---- the reference: the script itself runs cleanly ----------------------------------

#[test]
fn the_correct_stream_renders_cleanly() {
    let r = run(vec![now(scene(1)), after(1, stop())]);
    r.expect_clean(1);
    assert!(r.out.nodes.iter().all(|n| n.finished));
}

// ---- the root's checks (PC → root) ---------------------------------------------------

/// `root_message`'s last arm: a type the root has no use for, here a PACK (root →
/// worker) sent to the root as the very first message.
#[test]
fn root_rejects_a_message_it_does_not_handle() {
    let r = run(vec![now(msg(0, MsgType::Pack, &[0, 0, 1, 1, 0]))]);
    r.expect_fault(
        0,
        "the root received a message it does not handle",
        MsgType::Pack as u32,
    );
}

/// An unknown type code (a corrupted type word) goes the same way: the root keeps the
/// code, without the stamp half of the word.
#[test]
fn root_rejects_an_unknown_type_code() {
    let mut steps = vec![now(view())];
    steps.push(later(raw(0, 0x0777, 1, &[0])));
    let r = run(steps);
    r.expect_fault(0, "the root received a message it does not handle", 0x0777);
}

/// `root_message`, LITE: the root keeps at most `MAX_LIGHTS` (64) lights until BOUNDS.
#[test]
fn root_rejects_more_lights_than_it_holds() {
    let mut v = Vec::new();
    for _ in 0..ppds_root::MAX_LIGHTS + 1 {
        v.extend(light());
    }
    let r = run(vec![now(v)]);
    r.expect_fault(
        0,
        "more lights than the root holds",
        ppds_root::MAX_LIGHTS + 1,
    );
}

/// `root_message`, SURF: at most `MAX_SURFACES` (64).
#[test]
fn root_rejects_more_surfaces_than_it_holds() {
    let mut v = Vec::new();
    for _ in 0..ppds_root::MAX_SURFACES + 1 {
        v.extend(surface());
    }
    let r = run(vec![now(v)]);
    r.expect_fault(
        0,
        "more surfaces than the root holds",
        ppds_root::MAX_SURFACES + 1,
    );
}

/// `RootRx::place`: an object is placed whole in a ring slot of `MAX_OBJECT_WORDS`
/// words (kind word, payload, length word), so a SPHRE whose length word says 259 is
/// refused at its header, before its payload comes.
#[test]
fn root_rejects_an_object_longer_than_its_buffer() {
    // One word too many, and a length word that the check must not overflow on.
    for len in [ppds_root::MAX_OBJECT_WORDS - 1, u32::MAX] {
        let r = run(vec![
            now(view()),
            later(raw(0, MsgType::Sphere as u32, len, &[])),
        ]);
        r.expect_fault(0, "object message longer than the root's buffer", len);
    }
}

/// `RootRx::place`: an IMAGE (which the root relays, `relay_image`) longer than a relay
/// buffer (4 corners and `MAX_BLOCK` pixels), from the PC.
#[test]
fn root_rejects_an_image_larger_than_its_relay_buffer() {
    let len = 4 + ppds_root::MAX_BLOCK + 1;
    let r = run(vec![
        now(scene(1)),
        after(1, raw(0, MsgType::Image as u32, len, &[])),
    ]);
    r.expect_fault(0, "IMAGE block larger than the root's relay buffer", len);
    r.expect_frame_complete();
}

/// `RootRx::place`: MOTION is `frame, n, n × (id, centre)`, so fewer than 2 words cannot
/// hold its count, and more than a ring slot holds cannot be placed; both are refused at
/// the header, each with its own reason (value: the length word).
#[test]
fn root_rejects_a_motion_too_short_or_too_long() {
    for len in [0, 1] {
        let r = run(vec![
            now(scene(2)),
            after(1, raw(0, MsgType::Motion as u32, len, &[1][..len as usize])),
        ]);
        r.expect_fault(0, "MOTION too short to hold its frame and count", len);
        r.expect_frame_complete();
    }
    let long = 2 + ppds_root::MAX_MOTION * 7 + 1;
    let r = run(vec![
        now(view()),
        later(raw(0, MsgType::Motion as u32, long, &[])),
    ]);
    r.expect_fault(0, "MOTION message longer than the root's buffer", long);
}

/// `root_message`, MOTION: with one-word scalars an entry is 4 words, so a MOTION that
/// says 2 objects and carries 1 is refused as it arrives (value: the count it claims).
#[test]
fn root_rejects_a_motion_whose_length_does_not_match_its_count() {
    let mut bad = motion(1, &[(1, [-1.0, 1.0, 0.0])]);
    bad[5] = 2; // n: the word after the header and the frame
    let r = run(vec![now(scene(2)), after(1, bad)]);
    r.expect_fault(0, "MOTION length does not match its object count", 2);
    r.expect_frame_complete();
}

/// `scripted_motion`: before frame 1 the root takes the next MOTION and it must be for
/// frame 1. The same stream with the right frame number runs both frames cleanly, so
/// the fault is the frame number's doing.
#[test]
fn root_rejects_a_motion_for_another_frame() {
    let moves = [(1, [-1.4, 1.0, 0.0])];
    let good = run(vec![
        now(scene(2)),
        after(1, motion(1, &moves)),
        after(2, stop()),
    ]);
    good.expect_clean(2);
    assert_eq!(good.pc.frames_done, [(0, W * H), (1, W * H)]);

    let r = run(vec![now(scene(2)), after(1, motion(2, &moves))]);
    r.expect_fault(0, "MOTION for another frame than the next", 2);
    r.expect_frame_complete();
    assert_eq!(r.pc.frames_done.len(), 1, "frame 1 never started");
}

/// `scripted_motion` / `find_mover`: only the spheres the root forwarded can move; id 9
/// is not one of them (the scene has spheres 1–3).
#[test]
fn root_rejects_a_motion_of_an_object_that_cannot_move() {
    let r = run(vec![
        now(scene(2)),
        after(1, motion(1, &[(2, [1.5, -1.0, 0.0]), (9, [0.0, 0.0, 0.0])])),
    ]);
    r.expect_fault(
        0,
        "MOTION names an object that cannot move (not one of the spheres)",
        9,
    );
    r.expect_frame_complete();
}

/// The root's link layer (`mailbox::finish`): a message for a node the network does not
/// have (node 9 of 4) has no route.
#[test]
fn root_rejects_a_message_for_a_node_with_no_route() {
    let r = run(vec![now(view()), later(msg(9, MsgType::Wait, &[]))]);
    r.expect_fault(0, "message for a node with no route", 9);
}

/// The root's link layer (`mailbox::header_in`): a message to forward must fit a landing
/// buffer (43 payload words).
#[test]
fn root_rejects_a_message_to_forward_longer_than_a_landing_buffer() {
    let len = ppds_protocol::mailbox::LANDING_PAYLOAD + 1;
    let r = run(vec![
        now(view()),
        later(raw(1, MsgType::Wait as u32, len, &[])),
    ]);
    r.expect_fault(
        0,
        "a message to forward is longer than a landing buffer",
        len,
    );
}

/// `Pool::send` (the root's small messages): an RQ (worker → root) whose source word is
/// no node of the network; the root answers it with a PACK to that node, for which it
/// has no route.
#[test]
fn root_rejects_a_work_request_from_a_node_it_cannot_reach() {
    let mut rq = msg(0, MsgType::Rq, &[]);
    rq[2] = 9; // the source word
    let r = run(vec![now(scene(1)), now(rq)]);
    r.expect_fault(0, "no route to the message's destination", 9);
}

/// The root's link layer (`mailbox::decide`/`header_in`): the printer port is not
/// credited, so the PC must not send more messages for other nodes than the port's two
/// class-0 landing buffers hold before the root has sent them on; the third of a burst
/// finds none (value: the port, 3 on the PPDS). This is why the script paces its
/// messages to workers (`GAP`).
#[test]
fn root_rejects_a_burst_of_messages_to_forward_from_the_pc() {
    let mut v = view();
    for _ in 0..3 {
        v.extend(msg(1, MsgType::Wait, &[]));
    }
    let r = run(vec![now(v)]);
    let pc_port = topology::ppds().printer_port().port.number() as u32;
    r.expect_fault(
        0,
        "a message came without a free landing buffer (credit lost)",
        pc_port,
    );
}

// ---- the workers' checks (PC → root → worker) ------------------------------------------

/// `handle`'s last arm: FROM is a PC → root message; a worker does not handle it.
#[test]
fn worker_rejects_a_message_it_does_not_handle() {
    let r = run(vec![now(view()), later(msg(2, MsgType::From, &[0, 0, 0]))]);
    r.expect_fault(
        2,
        "the worker received a message it does not handle",
        MsgType::From as u32,
    );
}

/// `open_scene`: a worker's lights, surfaces and run parameters go into the scene VIEW
/// creates, so a LITE before any VIEW (the PC's stream has not even begun) is refused.
#[test]
fn worker_rejects_scene_data_before_the_view() {
    let r = run(vec![now(msg(
        3,
        MsgType::NodeLight,
        &[0, s(1.0), s(1.0), s(1.0)],
    ))]);
    r.expect_fault(3, "scene data before the VIEW message", 0);
}

/// `handle`, BV: the node it names must be another node of the network (here 9, and the
/// receiver itself).
#[test]
fn worker_rejects_a_bv_from_an_unknown_node() {
    let bv = |node: u32| {
        let mut p = vec![node];
        p.extend([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0].map(s));
        msg(1, MsgType::Bv, &p)
    };
    let r = run(vec![now(view()), later(bv(9))]);
    r.expect_fault(1, "BV from an unknown node", 9);
    let r = run(vec![now(view()), later(bv(1))]);
    r.expect_fault(1, "BV from an unknown node", 1);
}

/// `handle`, BV before VIEW: a worker keeps up to `MAX_NODES` (128) early BVs, a
/// multi-hop network's overtaking ones; the 129th is refused (a BV from a valid node,
/// before BOUNDS, so before VIEW).
#[test]
fn worker_rejects_more_early_bvs_than_it_keeps() {
    let mut p = vec![2];
    p.extend([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0].map(s));
    let steps = (0..MAX_NODES + 1)
        .map(|_| later(msg(1, MsgType::Bv, &p)))
        .collect();
    let r = run(steps);
    r.expect_fault(
        1,
        "more BVs before VIEW than the worker keeps",
        MAX_NODES as u32,
    );
}

/// `receive_object`: OBJ's first word is the object's kind, one of the PC's four; 0x55
/// is none of them.
#[test]
fn worker_rejects_an_object_of_an_unknown_kind() {
    let obj = msg(
        2,
        MsgType::Object,
        &[0x55, 1, 0, s(0.0), s(0.0), s(0.0), s(1.0)],
    );
    let r = run(vec![now(view()), later(obj)]);
    r.expect_fault(2, "object of an unknown kind", 0x55);
}

/// The polygon of the next tests: id 4, surface 1, `n` as its count, three vertices.
fn polygon(n: u32) -> Vec<u32> {
    let mut p = vec![4, 1, n];
    for v in [[2.0, 2.0, 0.0], [2.8, 2.0, 0.0], [2.4, 2.8, 0.0]] {
        p.extend(v.map(s));
    }
    p
}

/// `object_box`: a POLY from the PC whose vertex count (2) does not match the vertices
/// it carries (3) is refused by the root, which reads the count for the polygon's box
/// (the box of 2 of its vertices, or of stale ring words for a count too large, would
/// send it to the wrong workers, or to none). The same POLY with the right count renders
/// cleanly.
#[test]
fn root_rejects_a_polygon_whose_length_does_not_match_its_vertex_count() {
    let stream = |n: u32| {
        let mut v = view();
        v.extend(spheres());
        v.extend(msg(0, MsgType::Polygon, &polygon(n)));
        v.extend(start(1));
        v
    };
    let good = run(vec![now(stream(3)), after(1, stop())]);
    good.expect_clean(1);

    let r = run(vec![now(stream(2))]);
    r.expect_fault(0, "POLY length does not match its vertex count", 2);
}

/// An OBJP (a piece of an OBJ longer than a landing buffer, `object_part`): offset, the
/// OBJ's length `total`, then `n` of its words (zeros: these tests stop before the whole
/// is taken).
fn objp(off: u32, total: u32, n: u32) -> Vec<u32> {
    let mut p = vec![off, total];
    p.resize(2 + n as usize, 0);
    msg(2, MsgType::ObjectPart, &p)
}

/// `object_part`: the parts of an OBJ come in order along the root's route, each naming
/// the same whole, and none past its end. A first part that does not start at 0, a second
/// that names another length or does not follow on, and one that runs past the end are
/// each refused with the offset.
#[test]
fn worker_rejects_obj_parts_out_of_order_or_past_the_end() {
    let full = ppds_protocol::OBJ_PART_WORDS;
    let cases: [(Vec<Step>, &str, u32); 4] = [
        (vec![later(objp(5, 100, full))], "OBJP out of order", 5),
        (
            vec![later(objp(0, 100, full)), later(objp(full, 101, full))],
            "OBJP out of order",
            full,
        ),
        (
            vec![later(objp(0, 100, full)), later(objp(full + 1, 100, full))],
            "OBJP out of order",
            full + 1,
        ),
        (
            vec![later(objp(0, 50, full)), later(objp(full, 50, full))],
            "OBJP past its object's end",
            full,
        ),
    ];
    for (steps, reason, value) in cases {
        let mut all = vec![now(view())];
        all.extend(steps);
        run(all).expect_fault(2, reason, value);
    }
}

/// `object_part`: an object's parts end before the next object's first, and before LOBJ
/// (the root sends every part of an object before anything else on that route): an object
/// left half in is refused, naming the new object's length or the words in so far, not
/// dropped silently. The first part of a 44-word object (one more than a landing buffer)
/// is taken.
#[test]
fn worker_rejects_an_object_left_half_in_parts() {
    let full = ppds_protocol::OBJ_PART_WORDS;
    let r = run(vec![
        now(view()),
        later(objp(0, 100, full)),
        later(objp(0, 44, full)),
    ]);
    r.expect_fault(
        2,
        "OBJP begins an object while another is still in parts",
        44,
    );
    let mut rest = spheres();
    rest.extend(start(1));
    let r = run(vec![now(view()), later(objp(0, 44, full)), later(rest)]);
    r.expect_fault(2, "LOBJ while an object is still in parts", full);
}

/// `object_part`: a part holds 1 to `OBJ_PART_WORDS` words (a longer one cannot arrive:
/// it would not fit a landing buffer, which the link layer refuses first, see the end of
/// the file); the whole is longer than one
/// part (else the root sends an OBJ) and fits the stage (the worker's first IMAGE buffer,
/// `layout::OBJ_STAGE_WORDS`).
#[test]
fn worker_rejects_obj_parts_of_the_wrong_length_or_size() {
    let full = ppds_protocol::OBJ_PART_WORDS;
    let stage = ppds_node::layout::OBJ_STAGE_WORDS;
    let landing = ppds_protocol::mailbox::LANDING_PAYLOAD;
    let cases = [
        (objp(0, 100, 0), "OBJP of the wrong length", 2),
        // The root sends an OBJ of up to a landing buffer's words whole.
        (
            objp(0, landing, full),
            "OBJP of an object that fits one OBJ",
            landing,
        ),
        (
            objp(0, stage + 1, full),
            "OBJP of an object longer than the stage",
            stage + 1,
        ),
    ];
    for (m, reason, value) in cases {
        run(vec![now(view()), later(m)]).expect_fault(2, reason, value);
    }
}

/// `object_part`: the stage is the first IMAGE buffer once the worker traces, so a part
/// after LOBJ (the end of the scene) is refused.
#[test]
fn worker_rejects_an_obj_part_after_the_scene() {
    let r = run(after_first_frame(2, vec![after(1, objp(0, 100, 10))]));
    r.expect_fault(2, "OBJP after LOBJ", 12);
    r.expect_frame_complete();
}

/// `receive_object`: the same polygon as an OBJ to a worker (kind word first, as the root
/// forwards it) is refused by the worker too.
#[test]
fn worker_rejects_a_polygon_whose_length_does_not_match_its_vertex_count() {
    let mut obj = vec![MsgType::Polygon as u32];
    obj.extend(polygon(2));
    let r = run(vec![now(view()), later(msg(2, MsgType::Object, &obj))]);
    r.expect_fault(
        2,
        "polygon message length does not match its vertex count",
        2,
    );
}

/// The one worker whose tile (`Tiles::for_network`, the root's division of the scene's
/// x–y extent) a box overlaps, as the root's `forward_object` computes it
/// (`ppds_root::assign`): the worker an object in that box goes to.
fn owner_of(lo: [f64; 3], hi: [f64; 3]) -> usize {
    let tiles = Tiles::for_network(4, 0);
    let f = |x: f64| <F40 as Scalar>::from_f64(x);
    let b = |lo: [f64; 3], hi: [f64; 3]| [0, 1, 2].map(|k| [f(lo[k]), f(hi[k])]);
    let scene_box = b(
        [BOUNDS[0], BOUNDS[1], BOUNDS[2]],
        [BOUNDS[3], BOUNDS[4], BOUNDS[5]],
    );
    let mask = ppds_root::assign(&scene_box, &tiles, &b(lo, hi));
    assert_eq!(mask.count_ones(), 1, "one worker's tile: {mask:#x}");
    mask.trailing_zeros() as usize
}

/// The ray tracer's own checks of an object (`ppds_raytrace::store_sphere`, reported by
/// the worker's `fail`) reached the normal way: a SPHRE from the PC with radius 0,
/// forwarded by the root to the one worker whose tile holds it (value: the object id).
#[test]
fn worker_rejects_a_sphere_of_radius_zero_from_the_pc() {
    let owner = owner_of([2.2, 2.2, -0.3], [2.8, 2.8, 0.3]);
    let mut v = view();
    v.extend(spheres());
    v.extend(msg(
        0,
        MsgType::Sphere,
        &[4, 0, s(2.5), s(2.5), s(0.0), s(0.0)],
    ));
    v.extend(start(1));
    let r = run(vec![now(v)]);
    r.expect_fault(owner, "sphere radius must be > 0", 4);
}

/// `handle`, NODE LITE / NODE SURF after VIEW: the index must be below the counts VIEW
/// gave (1 light, 2 surfaces; `Scene::set_light`, `Scene::set_surface`).
#[test]
fn worker_rejects_a_light_or_surface_index_beyond_its_view() {
    let lite = msg(1, MsgType::NodeLight, &[99, s(1.0), s(1.0), s(1.0)]);
    let r = run(vec![now(view()), later(lite)]);
    r.expect_fault(1, "light", 99);
    let mut p = vec![2];
    p.extend([1.0, 0.5, 0.5, 0.8, 0.0, 20.0, 0.0, 1.0].map(s));
    let r = run(vec![now(view()), later(msg(1, MsgType::NodeSurface, &p))]);
    r.expect_fault(1, "surface", 2);
}

/// `place_memory`: an OBJR packet (owner, root offset, n, offset, words) whose words go
/// past the n it announces, or whose owner is no node id, is refused once its prefix is
/// in, before a word lands in the cache (value: the owner).
#[test]
fn worker_rejects_a_malformed_memory_transfer() {
    let objr = |p: &[u32]| msg(1, MsgType::RemoteObject, p);
    let r = run(vec![now(view()), later(objr(&[2, 0, 2, 0, 7, 7, 7]))]);
    r.expect_fault(1, "malformed memory transfer", 2);
    let r = run(vec![now(view()), later(objr(&[200, 0, 1, 0, 7]))]);
    r.expect_fault(1, "malformed memory transfer", 200);
}

/// `place_memory`: a well-formed first OBJR packet of a memory larger than the whole
/// cache (after the first frame, so the cache is the memory the hierarchy left).
#[test]
fn worker_rejects_a_remote_memory_larger_than_its_cache() {
    let n = 0x0010_0000;
    let r = run(after_first_frame(
        1,
        vec![after(1, msg(3, MsgType::RemoteObject, &[2, 0, n, 0, 7]))],
    ));
    r.expect_fault(3, "a remote memory is larger than the cache", n);
    r.expect_frame_complete();
}

/// `handle`, REQPAGE: requester and offset, exactly 2 words.
#[test]
fn worker_rejects_a_reqpage_of_the_wrong_length() {
    let r = run(vec![
        now(view()),
        later(msg(1, MsgType::ReqPage, &[2, 0, 0])),
    ]);
    r.expect_fault(1, "REQPAGE of the wrong length", 3);
}

/// `handle`, REQPAGE: a worker with whole memories has no pages to serve.
#[test]
fn worker_rejects_a_reqpage_when_it_serves_whole_memories() {
    let r = run(vec![now(view()), later(msg(1, MsgType::ReqPage, &[2, 0]))]);
    r.expect_fault(
        1,
        "REQPAGE to a worker that serves whole memories (every worker must use pages)",
        2,
    );
}

/// `handle`, REQPAGE (paged workers): the requester must be another worker — not the
/// root, not the receiver itself, not beyond the network.
#[test]
fn worker_rejects_a_reqpage_from_a_node_that_is_not_another_worker() {
    for requester in [0, 2, 4] {
        let r = run_with(
            vec![
                now(view()),
                later(msg(2, MsgType::ReqPage, &[requester, 0])),
            ],
            PAGE_WORDS,
        );
        r.expect_fault(
            2,
            "REQPAGE from a node that is not another worker",
            requester,
        );
    }
}

/// `handle`, REQPAGE (paged workers): one request per requester at a time. Before its
/// hierarchy is built a worker keeps the first (served once built, `serve_pages`); a
/// second from the same requester is refused.
#[test]
fn worker_rejects_a_second_reqpage_before_the_first_is_served() {
    let req = || msg(1, MsgType::ReqPage, &[3, 0]);
    let r = run_with(vec![now(view()), later(req()), later(req())], PAGE_WORDS);
    r.expect_fault(
        1,
        "REQPAGE from a node whose last page request is not served yet",
        3,
    );
}

/// `place_page`: a PAGE that no search of the receiver asked for (paged workers, before
/// any tracing), refused at its prefix (value: the owner it claims).
#[test]
fn worker_rejects_a_page_it_did_not_ask_for() {
    let page = msg(3, MsgType::Page, &[1, 0, 1, 0, 7]);
    let r = run_with(vec![now(view()), later(page)], PAGE_WORDS);
    r.expect_fault(3, "a PAGE that was not asked for (from node)", 1);
}

/// `handle`, MOVEDATA: only an animated run (frames > 1) has the tables MOVEDATA goes
/// into; a one-frame run refuses it (value: its length).
#[test]
fn worker_rejects_movedata_without_animation_tables() {
    let mv = msg(1, MsgType::MoveData, &[1, s(0.0), s(0.0), s(0.0)]);
    let r = run(after_first_frame(1, vec![after(1, mv)]));
    r.expect_fault(1, "MOVEDATA without animation tables, or malformed", 4);
    r.expect_frame_complete();
}

/// `handle`, MOVEDATA: with the tables, the length must be whole (id, centre) entries.
#[test]
fn worker_rejects_movedata_of_a_broken_length() {
    let mv = msg(2, MsgType::MoveData, &[1, s(0.0), s(0.0)]);
    let r = run(after_first_frame(2, vec![after(1, mv)]));
    r.expect_fault(2, "MOVEDATA without animation tables, or malformed", 3);
    r.expect_frame_complete();
}

/// `handle`, MOVEDATA: a frame brings at most `MAX_MOVED` (256) moved objects. After
/// frame 0 of an animated run the root waits for the PC's MOTION, so the worker's inbox
/// is not emptied while 26 MOVEDATAs of 10 entries arrive; entry 257 is refused.
#[test]
fn worker_rejects_more_moved_objects_than_its_buffer() {
    let mut p = Vec::new();
    for id in 0..10 {
        p.extend([id, s(0.0), s(0.0), s(0.0)]);
    }
    let bad = (0..ppds_node::layout::MAX_MOVED / 10 + 1)
        .map(|_| after(1, msg(1, MsgType::MoveData, &p)))
        .collect();
    let r = run(after_first_frame(2, bad));
    r.expect_fault(
        1,
        "more moved objects in a frame than the worker's buffer",
        ppds_node::layout::MAX_MOVED,
    );
    r.expect_frame_complete();
}

/// `handle`, XFER: the inbox exists only when animating, and a slot holds a record of at
/// most 25 words (value: the length).
#[test]
fn worker_rejects_a_transfer_without_tables_or_too_long() {
    let r = run(after_first_frame(
        1,
        vec![after(1, msg(1, MsgType::Transfer, &[7; 5]))],
    ));
    r.expect_fault(1, "XFER inbox full (or the record too long)", 5);
    let r = run(after_first_frame(
        2,
        vec![after(1, msg(1, MsgType::Transfer, &[7; 26]))],
    ));
    r.expect_fault(1, "XFER inbox full (or the record too long)", 26);
    r.expect_frame_complete();
}

/// `handle`, XFER: `MAX_XFER` (32) records a frame; the 33rd is refused.
#[test]
fn worker_rejects_more_transfers_than_its_inbox() {
    let bad = (0..ppds_node::layout::MAX_XFER + 1)
        .map(|_| after(1, msg(2, MsgType::Transfer, &sphere_record())))
        .collect();
    let r = run(after_first_frame(2, bad));
    r.expect_fault(2, "XFER inbox full (or the record too long)", 8);
    r.expect_frame_complete();
}

/// `handle`, NETMAP: no tables in a one-frame run (value: the length).
#[test]
fn worker_rejects_a_netmap_without_animation_tables() {
    let r = run(after_first_frame(
        1,
        vec![after(1, msg(3, MsgType::NetMap, &[1, 5, 6]))],
    ));
    r.expect_fault(3, "NETMAP without animation tables", 3);
    r.expect_frame_complete();
}

/// `handle`, NETMAP: a frame's NETMAPs name at most `MAX_NETMAP` (512) ids; the 513th
/// (id 1512 of ids counted from 1000) is refused.
#[test]
fn worker_rejects_more_netmap_ids_than_its_inbox() {
    let max = ppds_node::layout::MAX_NETMAP;
    let mut id = 1000;
    let mut bad = Vec::new();
    while id <= 1000 + max {
        let mut p = vec![0];
        for _ in 0..42 {
            p.push(id);
            id += 1;
        }
        bad.push(after(1, msg(3, MsgType::NetMap, &p)));
    }
    let r = run(after_first_frame(2, bad));
    r.expect_fault(3, "NETMAP inbox full", 1000 + max);
    r.expect_frame_complete();
}

/// `handle`, PACK: a worker queues at most 8 blocks; blocks sent before the scene (so
/// none is traced yet) overflow the ring at the 9th.
#[test]
fn worker_rejects_more_blocks_than_it_queues() {
    let steps = (0..9)
        .map(|_| later(msg(1, MsgType::Pack, &[0, 0, 1, 1, 0])))
        .collect();
    let r = run(steps);
    r.expect_fault(1, "more blocks queued than the worker holds", 8);
}

/// `serve` (REQMEM): after the first frame, with its hierarchy built, a worker answers a
/// REQMEM at once, and a requester it has no route to (node 9 of 4) is refused. The frame
/// traced before is the PC's, and the workers' annotations of it are kept.
#[test]
fn worker_rejects_a_reqmem_from_a_node_with_no_route() {
    let r = run(after_first_frame(
        1,
        vec![after(1, msg(2, MsgType::ReqMem, &[9]))],
    ));
    r.expect_fault(2, "REQMEM from a node with no route", 9);
    r.expect_frame_complete();
    let traced: usize = (1..4)
        .map(|n| r.notes(n, ppds_protocol::net::note::BLOCK_TRACED))
        .sum();
    assert!(traced > 0, "the workers' BLOCK_TRACED annotations are kept");
}

/// The workers' link layer (`mailbox::decide`): PAGE and OBJR start with a 4-word prefix
/// (`NodeRx::place`), so one shorter than 4 words is refused there. This is why
/// `place_page`'s "PAGE shorter than its prefix" cannot be reached: the link layer
/// reads the prefix only when the length holds it.
#[test]
fn worker_rejects_a_page_shorter_than_its_prefix_in_the_link_layer() {
    let r = run_with(
        vec![now(view()), later(msg(1, MsgType::Page, &[2, 0, 1]))],
        PAGE_WORDS,
    );
    r.expect_fault(1, "a message's prefix does not fit its length", 4);
}

// ---- message lengths ------------------------------------------------------------------
//
// `root_message` and the worker's `handle` / `receive_object` check every message whose
// length its type fixes (`docs/protocol.md`; with one-word scalars here, w = 1) before
// they read its payload. Until then a short PACK, OBJ, LOBJ, BV, … took the stale words
// of an earlier message in its landing buffer (or ring slot) as its own, and a long one
// left words unread, silently. Each test sends one message of the wrong length, short or
// long, its words otherwise right (`sized`), and expects the receiver's own reason with
// the length word as the value.

/// `payload` cut to `len` words, or padded with zero words to it: a message of the wrong
/// length whose words are right as far as they go.
fn sized(payload: &[u32], len: usize) -> Vec<u32> {
    let mut p = payload.to_vec();
    p.resize(len, 0);
    p
}

/// A run whose PC sends `bad` to the root as its first message.
fn root_first(kind: MsgType, payload: &[u32], len: usize) -> Run {
    run(vec![now(msg(0, kind, &sized(payload, len)))])
}

/// FROM, AT, UP: a v3 (3 words).
#[test]
fn root_rejects_a_from_of_the_wrong_length() {
    let r = root_first(MsgType::From, &[s(0.0), s(0.0), s(10.0)], 2);
    r.expect_fault(0, "FROM of the wrong length", 2);
}

#[test]
fn root_rejects_an_at_of_the_wrong_length() {
    let r = root_first(MsgType::At, &[s(0.0), s(0.0), s(0.0)], 4);
    r.expect_fault(0, "AT of the wrong length", 4);
}

#[test]
fn root_rejects_an_up_of_the_wrong_length() {
    let r = root_first(MsgType::Up, &[s(0.0), s(1.0), s(0.0)], 1);
    r.expect_fault(0, "UP of the wrong length", 1);
}

/// ANGLE: one scalar.
#[test]
fn root_rejects_an_angle_of_the_wrong_length() {
    let r = root_first(MsgType::Angle, &[s(40.0)], 2);
    r.expect_fault(0, "ANGLE of the wrong length", 2);
}

/// RES: width, height.
#[test]
fn root_rejects_a_resolution_of_the_wrong_length() {
    let r = root_first(MsgType::Resolution, &[W, H], 1);
    r.expect_fault(0, "RES of the wrong length", 1);
}

/// BKGND: an rgb (3 words).
#[test]
fn root_rejects_a_background_of_the_wrong_length() {
    let r = root_first(MsgType::Background, &[s(0.1), s(0.1), s(0.2)], 4);
    r.expect_fault(0, "BKGND of the wrong length", 4);
}

/// LITE: a v3.
#[test]
fn root_rejects_a_light_of_the_wrong_length() {
    let r = root_first(MsgType::Light, &[s(-10.0), s(10.0), s(10.0)], 2);
    r.expect_fault(0, "LITE of the wrong length", 2);
}

/// SURF: rgb, kd, ks, shine, kt, ior (8 words).
#[test]
fn root_rejects_a_surface_of_the_wrong_length() {
    let f = [1.0, 0.5, 0.5, 0.8, 0.0, 20.0, 0.0, 1.0].map(s);
    let r = root_first(MsgType::Surface, &f, 7);
    r.expect_fault(0, "SURF of the wrong length", 7);
}

/// BOUNDS: min v3, max v3 (6 words).
#[test]
fn root_rejects_bounds_of_the_wrong_length() {
    let r = root_first(MsgType::Bounds, &BOUNDS.map(s), 7);
    r.expect_fault(0, "BOUNDS of the wrong length", 7);
}

/// A run whose PC sends the view and then `bad` to the root.
fn root_after_view(kind: MsgType, payload: &[u32], len: usize) -> Run {
    run(vec![now(view()), now(msg(0, kind, &sized(payload, len)))])
}

/// SPHRE: id, surface, centre v3, radius (6 words).
#[test]
fn root_rejects_a_sphere_of_the_wrong_length() {
    let p = [1, 0, s(-1.5), s(1.0), s(0.0), s(1.0)];
    let r = root_after_view(MsgType::Sphere, &p, 5);
    r.expect_fault(0, "SPHRE of the wrong length", 5);
}

/// CON: id, surface, base v3, base radius, apex v3, apex radius (10 words).
#[test]
fn root_rejects_a_cone_of_the_wrong_length() {
    let p = [
        1,
        0,
        s(0.0),
        s(0.0),
        s(0.0),
        s(0.5),
        s(0.0),
        s(1.0),
        s(0.0),
        s(0.5),
    ];
    let r = root_after_view(MsgType::Cone, &p, 11);
    r.expect_fault(0, "CON of the wrong length", 11);
}

/// PATCH: id, surface, 3 × (vertex v3, normal v3) (20 words).
#[test]
fn root_rejects_a_patch_of_the_wrong_length() {
    let mut p = vec![1, 0];
    for v in [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        p.extend(v.map(s));
        p.extend([0.0, 0.0, 1.0].map(s));
    }
    let r = root_after_view(MsgType::Patch, &p, 19);
    r.expect_fault(0, "PATCH of the wrong length", 19);
}

/// POLY: id, surface and n must be there before the count can be compared with the
/// vertices (`root_rejects_a_polygon_whose_length_does_not_match_its_vertex_count`).
#[test]
fn root_rejects_a_polygon_too_short_to_hold_its_count() {
    let r = root_after_view(MsgType::Polygon, &polygon(3), 2);
    r.expect_fault(0, "POLY too short to hold its vertex count", 2);
}

/// START: frames, flags, block rows, max pixels, ε, seed, speed (7 words), then
/// optionally the moving count (8) and the nets' threshold (9); 6 and 10 are neither.
#[test]
fn root_rejects_a_start_of_the_wrong_length() {
    let p = [1, 0, 4, 256, s(1e-4), 0, s(1.0), 0, s(0.01)];
    for len in [6, 10] {
        let mut v = view();
        v.extend(spheres());
        v.extend(msg(0, MsgType::Start, &sized(&p, len)));
        let r = run(vec![now(v)]);
        r.expect_fault(0, "START of the wrong length", len as u32);
    }
}

/// STOP (PC → root): no payload; here after the first frame, in place of the PC's STOP.
#[test]
fn root_rejects_a_stop_of_the_wrong_length() {
    let r = run(after_first_frame(
        1,
        vec![after(1, msg(0, MsgType::Stop, &sized(&[], 1)))],
    ));
    r.expect_fault(0, "STOP of the wrong length", 1);
    r.expect_frame_complete();
}

/// GO, BYE, RQ (workers → root, here from the PC): no payload.
#[test]
fn root_rejects_a_go_of_the_wrong_length() {
    let r = root_first(MsgType::Go, &[], 1);
    r.expect_fault(0, "GO of the wrong length", 1);
}

#[test]
fn root_rejects_a_bye_of_the_wrong_length() {
    let r = root_first(MsgType::Bye, &[], 2);
    r.expect_fault(0, "BYE of the wrong length", 2);
}

#[test]
fn root_rejects_an_rq_of_the_wrong_length() {
    let r = root_first(MsgType::Rq, &[], 1);
    r.expect_fault(0, "RQ of the wrong length", 1);
}

/// UPDATE: whole (id, holds) pairs.
#[test]
fn root_rejects_an_update_of_the_wrong_length() {
    let r = root_first(MsgType::Update, &[1, 1], 3);
    r.expect_fault(0, "UPDATE of the wrong length (not whole pairs)", 3);
}

/// PIXLIST: whole (x0, y0, x1, y1) rectangles.
#[test]
fn root_rejects_a_pixlist_of_the_wrong_length() {
    let r = root_first(MsgType::PixList, &[0, 0, 1, 1], 3);
    r.expect_fault(0, "PIXLIST of the wrong length (not whole rectangles)", 3);
}

/// IMAGE: the four corners, then one pixel per pixel of the rectangle; fewer than 4
/// words, or pixels that do not fill the rectangle (a 2 × 2 block with 3 pixels, or 5),
/// are refused before the root relays the block.
#[test]
fn root_rejects_an_image_of_the_wrong_length() {
    let block = [0, 0, 1, 1, 9, 9, 9, 9];
    for (len, reason) in [
        (3, "IMAGE too short to hold its corners"),
        (7, "IMAGE length does not match its corners"),
        (9, "IMAGE length does not match its corners"),
    ] {
        let r = run(after_first_frame(
            1,
            vec![after(1, msg(0, MsgType::Image, &sized(&block, len)))],
        ));
        r.expect_fault(0, reason, len as u32);
        r.expect_frame_complete();
    }
    // Corners whose area overflows even 64 bits (2^32 × 2^32): a mismatch, not a panic.
    let huge = [0, 0, u32::MAX, u32::MAX, 9, 9, 9, 9];
    let r = run(after_first_frame(
        1,
        vec![after(1, msg(0, MsgType::Image, &huge))],
    ));
    r.expect_fault(0, "IMAGE length does not match its corners", 8);
}

/// A run whose PC sends the view and, once the root has sent its own, `bad` to worker
/// `node`.
fn worker_after_view(node: u32, kind: MsgType, payload: &[u32], len: usize) -> Run {
    run(vec![
        now(view()),
        later(msg(node, kind, &sized(payload, len))),
    ])
}

/// VIEW: from, at, up, angle, width, height, background, lights, surfaces, worker index,
/// workers (19 words), here one short, before the root's own VIEW.
#[test]
fn worker_rejects_a_view_of_the_wrong_length() {
    let mut p: Vec<u32> = [0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 40.0]
        .map(s)
        .to_vec();
    p.extend([W, H]);
    p.extend([0.1, 0.1, 0.2].map(s));
    p.extend([1, 2, 0, 3]);
    let r = run(vec![now(msg(1, MsgType::View, &sized(&p, 18)))]);
    r.expect_fault(1, "VIEW of the wrong length", 18);
}

/// LITE (root → worker): index, v3.
#[test]
fn worker_rejects_a_light_of_the_wrong_length() {
    let r = worker_after_view(3, MsgType::NodeLight, &[0, s(1.0), s(1.0), s(1.0)], 3);
    r.expect_fault(3, "LITE of the wrong length", 3);
}

/// SURF (root → worker): index, rgb, kd, ks, shine, kt, ior.
#[test]
fn worker_rejects_a_surface_of_the_wrong_length() {
    let mut p = vec![0];
    p.extend([1.0, 0.5, 0.5, 0.8, 0.0, 20.0, 0.0, 1.0].map(s));
    let r = worker_after_view(2, MsgType::NodeSurface, &p, 10);
    r.expect_fault(2, "SURF of the wrong length", 10);
}

/// OBJ: kind, id and surface come first, whatever the kind.
#[test]
fn worker_rejects_an_object_too_short_to_hold_its_kind_id_and_surface() {
    let r = worker_after_view(1, MsgType::Object, &[MsgType::Sphere as u32, 1, 0], 2);
    r.expect_fault(1, "OBJ too short to hold its kind, id and surface", 2);
}

/// OBJ (sphere): kind, id, surface, centre v3, radius (7 words).
#[test]
fn worker_rejects_a_sphere_object_of_the_wrong_length() {
    let p = [MsgType::Sphere as u32, 1, 0, s(2.5), s(2.5), s(0.0), s(0.3)];
    let r = worker_after_view(2, MsgType::Object, &p, 6);
    r.expect_fault(2, "OBJ (sphere) of the wrong length", 6);
}

/// OBJ (cone): kind, id, surface, base v3, base radius, apex v3, apex radius (11).
#[test]
fn worker_rejects_a_cone_object_of_the_wrong_length() {
    let mut p = vec![MsgType::Cone as u32, 1, 0];
    p.extend([0.0, 0.0, 0.0, 0.5, 0.0, 1.0, 0.0, 0.5].map(s));
    let r = worker_after_view(3, MsgType::Object, &p, 12);
    r.expect_fault(3, "OBJ (cone) of the wrong length", 12);
}

/// OBJ (polygon): kind, id, surface and the count before the count can be compared.
#[test]
fn worker_rejects_a_polygon_object_too_short_to_hold_its_count() {
    let mut p = vec![MsgType::Polygon as u32];
    p.extend(polygon(3));
    let r = worker_after_view(1, MsgType::Object, &p, 3);
    r.expect_fault(1, "OBJ (polygon) too short to hold its vertex count", 3);
}

/// OBJ (patch): kind, id, surface, 3 × (vertex v3, normal v3) (21 words).
#[test]
fn worker_rejects_a_patch_object_of_the_wrong_length() {
    let mut p = vec![MsgType::Patch as u32, 1, 0];
    for v in [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        p.extend(v.map(s));
        p.extend([0.0, 0.0, 1.0].map(s));
    }
    let r = worker_after_view(2, MsgType::Object, &p, 20);
    r.expect_fault(2, "OBJ (patch) of the wrong length", 20);
}

/// LOBJ: flags, frames, ε, bounds (6), threshold (10 words); the 3 words of flags,
/// frames and ε alone would leave the worker's space and threshold stale.
#[test]
fn worker_rejects_a_last_object_of_the_wrong_length() {
    let mut p = vec![0, 1, s(1e-4)];
    p.extend(BOUNDS.map(s));
    p.push(s(0.01));
    let r = worker_after_view(1, MsgType::LastObject, &p, 3);
    r.expect_fault(1, "LOBJ of the wrong length", 3);
}

/// BV: node, min v3, max v3 (7 words).
#[test]
fn worker_rejects_a_bv_of_the_wrong_length() {
    let mut p = vec![2];
    p.extend([-1.0, -1.0, -1.0, 1.0, 1.0, 1.0].map(s));
    let r = worker_after_view(1, MsgType::Bv, &p, 6);
    r.expect_fault(1, "BV of the wrong length", 6);
}

/// PACK: xmin, ymin, xmax, ymax, tile (5 words), after the first frame.
#[test]
fn worker_rejects_a_pack_of_the_wrong_length() {
    let r = run(after_first_frame(
        1,
        vec![after(1, msg(1, MsgType::Pack, &sized(&[0, 0, 1, 1, 1], 4)))],
    ));
    r.expect_fault(1, "PACK of the wrong length", 4);
    r.expect_frame_complete();
}

/// WAIT and STOP (root → worker): no payload.
#[test]
fn worker_rejects_a_wait_of_the_wrong_length() {
    let r = worker_after_view(2, MsgType::Wait, &[], 1);
    r.expect_fault(2, "WAIT of the wrong length", 1);
}

#[test]
fn worker_rejects_a_stop_of_the_wrong_length() {
    let r = worker_after_view(3, MsgType::Stop, &[], 1);
    r.expect_fault(3, "STOP of the wrong length", 1);
}

/// REQMEM: the requester (1 word).
#[test]
fn worker_rejects_a_reqmem_of_the_wrong_length() {
    let r = worker_after_view(2, MsgType::ReqMem, &[3], 2);
    r.expect_fault(2, "REQMEM of the wrong length", 2);
}

/// NFRAME: the frame (1 word).
#[test]
fn worker_rejects_an_nframe_of_the_wrong_length() {
    let r = worker_after_view(1, MsgType::NFrame, &[1], 2);
    r.expect_fault(1, "NFRAME of the wrong length", 2);
}

/// FLASH: no payload.
#[test]
fn worker_rejects_a_flash_of_the_wrong_length() {
    let r = worker_after_view(3, MsgType::Flash, &[], 1);
    r.expect_fault(3, "FLASH of the wrong length", 1);
}

/// NETMAP: the last flag, then ids; an empty one has no flag.
#[test]
fn worker_rejects_a_netmap_too_short_to_hold_its_last_flag() {
    let r = worker_after_view(3, MsgType::NetMap, &[1], 0);
    r.expect_fault(3, "NETMAP too short to hold its last flag", 0);
}

/// LUXES and SHADOWS: (object, related object), 2 words.
#[test]
fn worker_rejects_a_luxes_of_the_wrong_length() {
    let r = worker_after_view(1, MsgType::Luxes, &[1, 2], 1);
    r.expect_fault(1, "LUXES of the wrong length", 1);
}

#[test]
fn worker_rejects_a_shadows_of_the_wrong_length() {
    let r = worker_after_view(2, MsgType::Shadows, &[1, 2], 3);
    r.expect_fault(2, "SHADOWS of the wrong length", 3);
}

/// An XFER record: a sphere (kind 1, id 1, surface 0, centre, radius, radius²), the
/// 3 + 5w words of `ppds_raytrace::layout::sphere::words`.
fn sphere_record() -> Vec<u32> {
    let mut p = vec![1, 1, 0];
    p.extend([0.0, 0.0, 0.0, 0.5, 0.25].map(s));
    p
}

/// XFER: the record's length is its kind's (`record_words`); a sphere record one word
/// short, or one of no known kind, is refused (in an animated run, after frame 0, so the
/// worker has its XFER inbox).
#[test]
fn worker_rejects_a_transfer_of_the_wrong_length_for_its_kind() {
    let mut unknown = sphere_record();
    unknown[0] = 9;
    // An empty XFER has no kind word at all: no record of no kind has a right length.
    for (rec, len) in [(sphere_record(), 7), (unknown, 8), (vec![], 0)] {
        let r = run(after_first_frame(
            2,
            vec![after(1, msg(2, MsgType::Transfer, &sized(&rec, len)))],
        ));
        r.expect_fault(
            2,
            "XFER record of the wrong length for its kind",
            len as u32,
        );
        r.expect_frame_complete();
    }
}

/// The link layer's own messages are header-only (`ppds_protocol::mailbox::header_in`):
/// an ACK or HELLO with a length word would leave its payload to be read as the next
/// header. Sent by the PC to the root (the link layer takes both at their header,
/// whatever their destination), the PC's first words.
#[test]
fn root_rejects_an_ack_or_hello_with_a_payload() {
    for (kind, reason) in [
        (MsgType::Ack, "ACK with a payload"),
        (MsgType::Hello, "HELLO with a payload"),
    ] {
        let r = run(vec![now(msg(0, kind, &[7, 7, 7]))]);
        r.expect_fault(0, reason, 3);
    }
}

/// A HELLO names the neighbour on that port (`Mailbox::neighbour`): an id no network can
/// have is refused with the id.
#[test]
fn root_rejects_a_hello_from_an_unknown_node() {
    let mut h = msg(0, MsgType::Hello, &[]);
    h[2] = MAX_NODES as u32; // the source word
    let r = run(vec![now(h)]);
    r.expect_fault(0, "HELLO from an unknown node", MAX_NODES as u32);
}

/// An ACK gives back a landing buffer the receiver of the ACK took on its neighbour. The
/// PC's port is never credited (the root sends the PC nothing that needs a landing
/// buffer), so every ACK on it returns a buffer that was not taken: one more credit than
/// there are buffers, which would later let a message arrive with none free. Refused
/// at once, naming the port (the root's printer port, 3 on the PPDS wiring).
#[test]
fn root_rejects_an_ack_for_a_buffer_it_did_not_take() {
    let pc_port = topology::ppds().printer_port().port.number() as u32;
    // Both buffer classes (2 landing buffers of class 0, 1 of class 1): the class is the
    // stamp's bit 3, which the PC's raw header can set.
    for class in 0..2 {
        let mut ack = msg(0, MsgType::Ack, &[]);
        ack[1] |= ppds_protocol::message::stamp::new(0, class, 0) << 16;
        let r = run(vec![now(ack)]);
        r.expect_fault(0, "ACK for a landing buffer that was not taken", pc_port);
    }
}

// ---- malformed input that once panicked the firmware, or passed unchecked -------------
//
// The dev profile keeps overflow checks on (`Cargo.toml`: "a wrap that the hardware does
// must be written as `wrapping_*`"), so an unchecked sum or product of message words is
// a `SimError::FirmwarePanic`, not the firmware's own fault. (In a release build the
// same sums wrap silently.) Each test asserts the clean fault the check is there to
// give.

/// `root_message`, MOTION: `2 + n * (1 + 3 * w)` with the count word n = 2^30 overflowed
/// (firmware/root/src/lib.rs, the MOTION arm) before the length comparison it feeds, a
/// panic until the check was made with checked arithmetic.
#[test]
fn root_rejects_a_motion_with_a_huge_count() {
    let r = run(vec![
        now(scene(2)),
        after(1, msg(0, MsgType::Motion, &[1, 0x4000_0000])),
    ]);
    r.expect_fault(
        0,
        "MOTION length does not match its object count",
        0x4000_0000,
    );
}

/// `receive_object`, POLY: `4 + n * 3 * w` with n = 0x5555_5556 overflowed (firmware/
/// node/src/lib.rs, `receive_object`) before the length comparison, a panic until the
/// check was made with checked arithmetic. (The root, which once forwarded such a POLY
/// from the PC unchanged, its box clamping the count, now makes the same checked
/// comparison first: the second run.)
#[test]
fn worker_rejects_a_polygon_with_a_huge_vertex_count() {
    let mut obj = vec![MsgType::Polygon as u32];
    obj.extend(polygon(0x5555_5556));
    let r = run(vec![now(view()), later(msg(1, MsgType::Object, &obj))]);
    r.expect_fault(
        1,
        "polygon message length does not match its vertex count",
        0x5555_5556,
    );
    let mut v = view();
    v.extend(msg(0, MsgType::Polygon, &polygon(0x5555_5556)));
    v.extend(start(1));
    let r = run(vec![now(v)]);
    r.expect_fault(
        0,
        "POLY length does not match its vertex count",
        0x5555_5556,
    );
}

/// `place_memory`: `top + n > end` with an OBJR's n = 0xFFFF_FF00 overflowed (firmware/
/// node/src/lib.rs, `place_memory`, a panic) where it should find the memory larger than
/// the cache (`worker_rejects_a_remote_memory_larger_than_its_cache` is the same with
/// 2^20); the check is now `n > end − top`.
#[test]
fn worker_rejects_a_remote_memory_of_a_huge_size() {
    let n = 0xFFFF_FF00;
    let r = run(after_first_frame(
        1,
        vec![after(1, msg(3, MsgType::RemoteObject, &[2, 0, n, 0, 7]))],
    ));
    r.expect_fault(3, "a remote memory is larger than the cache", n);
}

/// The worker's `trace_block`: `x1 - x0 + 1` and `y1 - y0 + 1` of a PACK whose corners
/// are the wrong way round underflowed (firmware/node/src/lib.rs, a panic) until the
/// worker checked a PACK's block before using it.
#[test]
fn worker_rejects_a_pack_with_its_corners_reversed() {
    for block in [[5, 0, 2, 0, 0], [0, 5, 3, 2, 0]] {
        let r = run(after_first_frame(
            1,
            vec![after(1, msg(1, MsgType::Pack, &block))],
        ));
        r.expect_fault(1, "a PACK block with its corners the wrong way round", 5);
    }
}

/// Until the worker checked a PACK's block, one outside the 16 × 12 image was traced and
/// its 1,079 out-of-image pixels went to the PC, and one of more than `MAX_BLOCK` pixels
/// was written past the worker's IMAGE buffer (into the second buffer and the scene)
/// before the root refused the IMAGE. The worker refuses both now, before tracing.
#[test]
fn worker_rejects_a_pack_outside_the_image_or_larger_than_a_block() {
    for (block, reason, value) in [
        // 41 × 31 pixels fit a block but reach past the 16 × 12 image.
        ([0, 0, 40, 30, 0], "a PACK block outside the image", 40),
        // 100 × 100 pixels do not fit the IMAGE buffer (MAX_BLOCK, 2048).
        (
            [0, 0, 99, 99, 0],
            "a PACK block larger than the IMAGE buffer",
            100,
        ),
        // A corner at u32::MAX: its width, 2^32, must not overflow (the value saturates).
        (
            [0, 0, u32::MAX, 0, 0],
            "a PACK block larger than the IMAGE buffer",
            u32::MAX,
        ),
    ] {
        let r = run(after_first_frame(
            1,
            vec![after(1, msg(1, MsgType::Pack, &block)), after(1, stop())],
        ));
        r.expect_fault(1, reason, value);
        assert_eq!(r.pc.outside, 0, "no pixel outside the image reached the PC");
    }
}

/// With RES 5000 × 1 a worker's image tile is 2,500 pixels wide, and the root's
/// `hand_out` gave it a one-row block of all 2,500 (`block_rows.min(MAX_BLOCK /
/// width).max(1)` rows), more than the worker's IMAGE buffer and the root's own relay
/// buffer hold: the worker traced it past its buffer's end before the root refused the
/// IMAGE. `hand_out` now refuses a tile wider than a block (and `ppds run` refuses such
/// an image before it starts: `run::check_tile_widths`).
#[test]
fn root_rejects_a_resolution_whose_rows_exceed_a_block() {
    let mut v = view();
    let res = v
        .windows(4)
        .position(|h| h[0] == 0 && h[1] == MsgType::Resolution as u32)
        .unwrap();
    v[res + 4] = 5000;
    v[res + 5] = 1;
    v.extend(spheres());
    v.extend(start(1));
    let r = run(vec![now(v), after(1, stop())]);
    // Two workers' tiles of 2 500 columns each.
    // The root itself, before any worker traced the block (not "IMAGE block larger").
    r.expect_fault(0, "an image tile wider than the largest block", 2500);
}

// ---- checks no message can reach ------------------------------------------------------
//
// * root, `object_box`: "object of unknown kind in the root's ring" — only
//   `root_message` writes the ring's kind word, and only for SPHRE, CON, POLY and PATCH.
// * root, `relay_image`: "the printer-port queue is full" — at most `RELAY.count` (6)
//   IMAGEs are queued at once (a seventh holds its port until a relay buffer is free),
//   against a 32-entry queue.
// * worker, `place_page`: "PAGE shorter than its prefix" — the link layer reads a 4-word
//   prefix only from a message of at least 4 words (`mailbox::decide`), and refuses a
//   shorter one first (`worker_rejects_a_page_shorter_than_its_prefix_in_the_link_layer`).
// * worker, `serve_pages`: "REQPAGE from a node with no route" — REQPAGE's requester is
//   already checked to be another worker of the network, which on a connected topology
//   has a route.
// * worker, main loop: "no route to the root" — the route table is the configuration's,
//   not a message's.
// * worker, `object_part`: "OBJP of the wrong length" for a part longer than
//   `OBJ_PART_WORDS` — its message would not fit a landing buffer, which the link layer
//   of the root (forwarding, `root_rejects_a_message_to_forward_longer_than_a_landing_buffer`)
//   or of the worker refuses first.
// Reachable only in states a script cannot time (not covered): "malformed PAGE (words)"
// (a PAGE of the right owner while a search of the receiver waits for one); the cache
// and page-budget checks ("the cache cannot hold the remote memories one pixel needs",
// "the cache is smaller than one page", "the cache cannot hold the pages one search
// needs", "a page stand-in the page cache did not answer"), which depend on the scene's
// size against a node's memory; and `anim.rs`'s "more objects on the moved objects' nets
// than a NETMAP set holds" and "no room for an object transferred from a neighbour",
// met while a frame's update is applied.
