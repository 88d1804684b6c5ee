//! The harness of the coherence tests: the root and worker firmware on an emulated
//! network with a fast stand-in for the PC (as `firmware_smoke.rs`), running an
//! animation, and the host-side ground truth — every frame's object positions reproduced
//! with `ppds_protocol::motion` and rendered by the reference renderer.
#![allow(dead_code)]

#[path = "../pc_port/mod.rs"]
mod pc_port;

use c40::{Machine, Scalar, F40};
use c40_sim::device::{Device, DevicePort, Next};
use c40_sim::topology::{self, Port, RootAt, Topology};
use c40_sim::{Network, Program, SimConfig};
use glam::DVec3;
use ppds_host::image::{Image, PixelFormat};
use ppds_host::pc::encode::{self, EncodeOptions, StartParams};
use ppds_host::scene::{Scene, Shape};
use ppds_node::{Worker, WorkerConfig};
use ppds_protocol::motion::{stored, RandomMotion, MAX_MOVERS};
use ppds_protocol::{Header, MsgType, NetConfig, PC};
use ppds_root::{Root, RootConfig, Tiles};
use std::collections::VecDeque;

/// The firmware's scalar: the C40's, metered.
type S = c40_sim::meter::C40;

struct RootProg(RootConfig);
impl Program for RootProg {
    fn run<M: Machine>(self, m: &mut M) {
        Root::<S>::new(self.0).run(m)
    }
}
struct WorkerProg(WorkerConfig);
impl Program for WorkerProg {
    fn run<M: Machine>(self, m: &mut M) {
        Worker::<S>::new(self.0).run(m)
    }
}

/// A scalar as the PC sends it.
pub fn s(x: f64) -> u32 {
    // The wire's conversion (`Scalar::from_f64`, the nearest single, as `pc::encode`
    // writes every scalar), not the inherent `F40::from_f64` (the nearest extended).
    <F40 as Scalar>::from_f64(x).to_words()[0]
}

/// A value as the firmware holds it after the PC sent it.
pub fn f40(x: f64) -> f64 {
    stored(<F40 as Scalar>::from_f64(x)).to_f64()
}

/// How the objects move.
#[derive(Clone, Debug)]
pub enum Motion {
    /// The root's random motion: seed, speed, spheres that move (0 = all).
    Random { seed: u32, speed: f64, moving: u32 },
    /// The PC's MOTION messages: for frame k ≥ 1, entry k − 1 lists (id, new centre).
    Script(Vec<Vec<(u32, [f64; 3])>>),
}

/// One run.
#[derive(Clone, Debug)]
pub struct Config {
    /// The scene (its camera's resolution is not used).
    pub scene: Scene,
    pub width: u32,
    pub height: u32,
    /// The network.
    pub topology: Topology,
    pub frames: u32,
    pub coherence: bool,
    pub motion: Motion,
    /// The illumination nets' threshold (`None`: the root's default).
    pub threshold: Option<f64>,
    /// START's max pixels.
    pub max_pixels: u32,
    /// The thesis's local-first search (START flag bit 1).
    pub local_first: bool,
    /// The scheduler's quantum (`None`: the build's default). A run whose pixels depend
    /// on which node traced a block (the local-first search) depends on the timing of
    /// the job requests, and so on the quantum.
    pub quantum: Option<u64>,
}

impl Config {
    pub fn new(
        scene: Scene,
        width: u32,
        height: u32,
        frames: u32,
        coherence: bool,
        motion: Motion,
    ) -> Config {
        Config {
            scene,
            width,
            height,
            topology: ppds_with(3),
            frames,
            coherence,
            motion,
            threshold: None,
            max_pixels: 256,
            local_first: false,
            quantum: None,
        }
    }
}

/// What a run produced.
#[derive(Debug)]
pub struct Run {
    /// The PC's image after each FRAMEDONE (grey words).
    pub frames: Vec<Vec<u32>>,
    /// The pixels that arrived in each frame.
    pub received: Vec<Vec<bool>>,
    /// Pixels each FRAMEDONE reported.
    pub reported: Vec<u32>,
    /// Emulated cycle of each FRAMEDONE at the PC.
    pub done_at: Vec<u64>,
    /// Each node's annotations: (cycle, tag, value).
    pub notes: Vec<Vec<(u64, u32, u32)>>,
}

impl Run {
    /// Emulated seconds of frame k: from the previous FRAMEDONE (the start for frame 0).
    pub fn frame_seconds(&self, k: usize) -> f64 {
        let start = if k == 0 { 0 } else { self.done_at[k - 1] };
        c40_sim::time::seconds(self.done_at[k] - start)
    }
    /// Pixels re-traced in frame k.
    pub fn retraced(&self, k: usize) -> usize {
        self.received[k].iter().filter(|&&b| b).count()
    }
    /// Annotations with `tag` on every node: (node, cycle, value).
    pub fn notes_with(&self, tag: u32) -> Vec<(usize, u64, u32)> {
        let mut v = Vec::new();
        for (n, notes) in self.notes.iter().enumerate() {
            for &(c, t, val) in notes {
                if t == tag {
                    v.push((n, c, val));
                }
            }
        }
        v
    }
}

/// The PC: pushes the start-up stream, collects IMAGE blocks into its persistent frame,
/// snapshots it at each FRAMEDONE, sends the next frame's MOTION (scripted motion) and
/// STOP after the last frame.
struct Pc {
    out: VecDeque<u32>,
    inbox: Vec<u32>,
    frame: Vec<u32>,
    width: u32,
    frames: u32,
    script: Option<Vec<Vec<(u32, [f64; 3])>>>,
    cur_received: Vec<bool>,
    run: Run,
}

impl Pc {
    fn motion_message(&self, frame: u32) -> Vec<u32> {
        let list = self
            .script
            .as_ref()
            .and_then(|s| s.get(frame as usize - 1))
            .cloned()
            .unwrap_or_default();
        let mut p = vec![frame, list.len() as u32];
        for (id, c) in list {
            p.push(id);
            p.extend(c.iter().map(|&v| s(v)));
        }
        let mut v = Header::new(0, MsgType::Motion, PC, p.len() as u32)
            .words()
            .to_vec();
        v.extend(p);
        v
    }
}

impl Device for Pc {
    fn run(&mut self, port: &mut DevicePort<'_>) -> Next {
        pc_port::send(port, &mut self.out);
        for (h, body) in pc_port::receive(port, &mut self.inbox) {
            match h.msg_type() {
                Some(MsgType::Image) => {
                    let (x0, y0, x1, y1) = (body[0], body[1], body[2], body[3]);
                    let mut i = 4;
                    for y in y0..=y1 {
                        for x in x0..=x1 {
                            let k = (y * self.width + x) as usize;
                            assert!(
                                !self.cur_received[k],
                                "pixel ({x}, {y}) arrived twice in a frame"
                            );
                            self.cur_received[k] = true;
                            self.frame[k] = body[i];
                            i += 1;
                        }
                    }
                }
                Some(MsgType::FrameDone) => {
                    let k = self.run.frames.len() as u32;
                    assert_eq!(body[0], k, "FRAMEDONE for frame {k}");
                    self.run.frames.push(self.frame.clone());
                    self.run.received.push(std::mem::replace(
                        &mut self.cur_received,
                        vec![false; self.frame.len()],
                    ));
                    self.run.reported.push(body[1]);
                    self.run.done_at.push(port.now());
                    if k + 1 < self.frames {
                        if self.script.is_some() {
                            let m = self.motion_message(k + 1);
                            self.out.extend(m);
                        }
                    } else {
                        self.out
                            .extend(Header::new(0, MsgType::Stop, PC, 0).words());
                    }
                }
                other => panic!("the PC got {other:?}"),
            }
        }
        pc_port::next(port, &self.out, c40_sim::time::NEVER)
    }
    fn as_any(&mut self) -> &mut dyn std::any::Any {
        self
    }
}

fn net_config(t: &Topology, me: usize) -> NetConfig {
    // The host's own route tables, as `ppds run` gives them to the firmware.
    ppds_host::run::net_configs(t).expect("a topology the firmware takes")[me]
}

/// The PPDS with only the first `workers + 1` nodes.
pub fn ppds_with(workers: usize) -> Topology {
    let full = topology::ppds();
    if workers == 3 {
        return full;
    }
    let mut spec = full.spec().clone();
    spec.nodes = workers + 1;
    spec.links
        .retain(|l| l.a.node <= workers && l.b.node <= workers);
    let _ = Port::new(0);
    Topology::new(spec).unwrap()
}

/// A 3 × 2 grid of six nodes (root in the corner, five workers): the root's tiles are
/// 3 × 2, so the left and right columns are not neighbours.
pub fn grid_3x2() -> Topology {
    topology::grid2d(3, 2, RootAt::Corner).unwrap()
}

/// The PC's start-up stream, START with the optional words for the moving spheres and
/// the threshold.
fn stream(cfg: &Config) -> Vec<u32> {
    let mut flags = 0;
    let (seed, speed, moving) = match &cfg.motion {
        Motion::Random {
            seed,
            speed,
            moving,
        } => {
            flags |= encode::flags::RANDOM_MOTION;
            (*seed, *speed, *moving)
        }
        Motion::Script(_) => (0, 0.0, 0),
    };
    if cfg.coherence {
        flags |= encode::flags::COHERENCE;
    }
    if cfg.local_first {
        flags |= encode::flags::LOCAL_FIRST;
    }
    let start = StartParams {
        frames: cfg.frames,
        flags,
        block_rows: 4,
        max_pixels: cfg.max_pixels,
        epsilon: 1e-4,
        seed,
        speed,
        // START's optional words: the moving count, then the threshold.
        moving: Some(moving),
        net_threshold: cfg.threshold,
    };
    let opts = EncodeOptions {
        root: 0,
        size: Some((cfg.width, cfg.height)),
        start,
    };
    encode::encode_scene::<F40>(&cfg.scene, &opts).unwrap()
}

/// Runs the animation on the emulator.
pub fn run(cfg: &Config) -> Run {
    let topo = &cfg.topology;
    let mut sim = SimConfig::default().without_link_events();
    if let Some(q) = cfg.quantum {
        sim = sim.with_quantum(q);
    }
    let mut net = Network::new(sim);
    let tiles = Tiles::for_network(topo.node_count() as u32, topo.root() as u32);
    for node in 0..topo.node_count() {
        let nc = net_config(topo, node);
        let map = c40::memmap::MemoryMap::PPDS;
        if node == topo.root() {
            net.add_node(map, RootProg(RootConfig { net: nc, tiles }));
        } else {
            net.add_node(map, WorkerProg(WorkerConfig { net: nc, tiles }));
        }
    }
    net.wire(topo, Default::default()).unwrap();
    let pc = topo.printer_port();
    let n = (cfg.width * cfg.height) as usize;
    let dev = Pc {
        out: stream(cfg).into(),
        inbox: vec![],
        frame: vec![0xDEAD; n],
        width: cfg.width,
        frames: cfg.frames,
        script: match &cfg.motion {
            Motion::Script(s) => Some(s.clone()),
            _ => None,
        },
        cur_received: vec![false; n],
        run: Run {
            frames: vec![],
            received: vec![],
            reported: vec![],
            done_at: vec![],
            notes: vec![],
        },
    };
    net.attach_device(pc.node, pc.port.number(), Box::new(dev))
        .unwrap();
    let mut out = net.run();
    if let Err(e) = &out.result {
        if std::env::var("COH_DEBUG").is_ok() {
            for (i, n) in out.nodes.iter().enumerate() {
                eprintln!("node {i}: {:?}", n.core.annotations);
                let g: Vec<u32> = (0..40)
                    .map(|k| n.core.memory.peek(0x30_2040 + k).unwrap_or(0))
                    .collect();
                eprintln!("  G: {g:?}");
                let mb = if i == 0 {
                    0x30_2040 + 0x100
                } else {
                    0x30_2040 + 64 + 132
                };
                let q: Vec<(u32, u32)> = (0..6)
                    .map(|p| {
                        (
                            n.core.memory.peek(mb + p * 130).unwrap_or(0),
                            n.core.memory.peek(mb + p * 130 + 1).unwrap_or(0),
                        )
                    })
                    .collect();
                eprintln!("  queues: {q:?}");
                eprintln!("  dma: {:?}", n.core.dma);
                // The queue entries in flight: (src, len, done, from).
                for (p, (h, t)) in q.iter().enumerate() {
                    for e in *h..*t {
                        let a = mb + p as u32 * 130 + 2 + (e % 32) * 4;
                        let w: Vec<u32> = (0..4)
                            .map(|k| n.core.memory.peek(a + k).unwrap_or(0))
                            .collect();
                        eprintln!("  port {p} entry {e}: {w:?}");
                    }
                }
            }
            let pc = out.devices[0].as_any().downcast_mut::<Pc>().unwrap();
            eprintln!(
                "pc: {} frames, {} words left to send",
                pc.run.frames.len(),
                pc.out.len()
            );
        }
        panic!("{e}");
    }
    let notes = out
        .nodes
        .iter()
        .map(|n| n.core.annotations.clone())
        .collect();
    let pc = out.devices[0].as_any().downcast_mut::<Pc>().unwrap();
    let mut run = std::mem::replace(
        &mut pc.run,
        Run {
            frames: vec![],
            received: vec![],
            reported: vec![],
            done_at: vec![],
            notes: vec![],
        },
    );
    run.notes = notes;
    assert_eq!(run.frames.len(), cfg.frames as usize, "every frame arrived");
    run
}

/// The spheres' ids and centres, in id order (the root's mover table).
pub fn spheres(scene: &Scene) -> Vec<(u32, DVec3)> {
    scene
        .objects
        .iter()
        .filter_map(|o| match o.shape {
            Shape::Sphere { center, .. } => Some((o.id, center)),
            _ => None,
        })
        .take(MAX_MOVERS as usize)
        .collect()
}

/// Every frame's scene as the firmware has it: the centres the root computes (random
/// motion, reproduced bit for bit with the firmware's scalar) or the PC sends, stored
/// as C40 singles.
pub fn frame_scenes(cfg: &Config) -> Vec<Scene> {
    let mut scene = cfg.scene.clone();
    // The firmware holds every coordinate as the C40 single the PC sent.
    for o in scene.objects.iter_mut() {
        if let Shape::Sphere { center, radius } = &mut o.shape {
            *center = DVec3::new(f40(center.x), f40(center.y), f40(center.z));
            *radius = f40(*radius);
        }
    }
    let mut out = vec![scene.clone()];
    let movers = spheres(&scene);
    match &cfg.motion {
        Motion::Random {
            seed,
            speed,
            moving,
        } => {
            let n = if *moving == 0 {
                movers.len()
            } else {
                (*moving as usize).min(movers.len())
            };
            let mut motion = RandomMotion::<F40>::new(*seed, <F40 as Scalar>::from_f64(*speed));
            let mut centers: Vec<[F40; 3]> = movers[..n]
                .iter()
                .map(|(_, c)| [c.x, c.y, c.z].map(|v| stored(<F40 as Scalar>::from_f64(v))))
                .collect();
            for _ in 1..cfg.frames {
                motion.advance(&mut centers);
                for (k, c) in centers.iter().enumerate() {
                    let id = movers[k].0;
                    let p = DVec3::new(c[0].to_f64(), c[1].to_f64(), c[2].to_f64());
                    scene.set_object_center(id, p).unwrap();
                }
                out.push(scene.clone());
            }
        }
        Motion::Script(frames) => {
            for k in 1..cfg.frames as usize {
                for &(id, c) in frames.get(k - 1).map(|v| v.as_slice()).unwrap_or(&[]) {
                    scene
                        .set_object_center(id, DVec3::new(f40(c[0]), f40(c[1]), f40(c[2])))
                        .unwrap();
                }
                out.push(scene.clone());
            }
        }
    }
    out
}

/// The reference renderer's frame (grey).
pub fn reference(scene: &Scene, w: u32, h: u32) -> Image {
    ppds_host::reference::render(scene, w, h, &ppds_host::reference::Options::default())
}

/// The emulated frame as an image.
pub fn image(words: &[u32], w: u32, h: u32) -> Image {
    Image::from_words(PixelFormat::Grey, w, h, words).unwrap()
}

/// Pixel error of a frame against a reference: (pixels that differ, largest difference,
/// PSNR in dB).
pub fn error(words: &[u32], reference: &Image, w: u32, h: u32) -> (usize, u8, f64) {
    let c = image(words, w, h).compare(reference).unwrap();
    (c.differing, c.max_diff, c.psnr)
}

/// Parses NFF text.
pub fn nff(text: &str) -> Scene {
    ppds_host::nff::parse_str(text, "test.nff").unwrap().scene
}

/// The thesis-20 scene.
pub fn thesis20() -> Scene {
    nff(include_str!("../../../scenes/thesis-20.nff"))
}

/// A scene of `scenes/`.
pub fn scene_file(name: &str) -> Scene {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name);
    ppds_host::nff::read_file(path).unwrap().scene
}

/// Pixels that differ between two frames.
pub fn differ(a: &[u32], b: &[u32]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}
