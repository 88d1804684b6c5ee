//! The root and worker firmware on the emulated PPDS with a minimal stand-in for the PC
//! (no printer-port timing): a small scene renders completely, and the same frame comes
//! out on 1, 2 and 3 workers.

mod pc_port;

use c40::{Machine, Scalar, F40};
use c40_sim::device::{Device, DevicePort, Next};
use c40_sim::meter::C40;
use c40_sim::topology::{self, Port, Topology};
use c40_sim::{Network, Program, SimConfig};
use ppds_node::{Worker, WorkerConfig};
use ppds_protocol::{Header, MsgType, NetConfig, PC};
use ppds_root::{Root, RootConfig, Tiles};
use std::collections::VecDeque;

struct RootProg(RootConfig);
impl Program for RootProg {
    fn run<M: Machine>(self, m: &mut M) {
        Root::<C40>::new(self.0).run(m)
    }
}
struct WorkerProg(WorkerConfig);
impl Program for WorkerProg {
    fn run<M: Machine>(self, m: &mut M) {
        Worker::<C40>::new(self.0).run(m)
    }
}

fn s(x: f64) -> u32 {
    F40::from_f64(x).to_words()[0]
}

/// The scene as the PC sends it: 3 spheres, 1 light, 2 surfaces.
fn scene_words(w: u32, h: u32) -> Vec<u32> {
    let mut out = Vec::new();
    let mut msg = |t: MsgType, p: Vec<u32>| {
        out.extend(Header::new(0, t, PC, p.len() as u32).words());
        out.extend(p);
    };
    msg(MsgType::From, vec![s(0.0), s(0.0), s(10.0)]);
    msg(MsgType::At, vec![s(0.0), s(0.0), s(0.0)]);
    msg(MsgType::Up, vec![s(0.0), s(1.0), s(0.0)]);
    msg(MsgType::Angle, vec![s(40.0)]);
    msg(MsgType::Resolution, vec![w, h]);
    msg(MsgType::Background, vec![s(0.1), s(0.1), s(0.2)]);
    msg(MsgType::Light, vec![s(-10.0), s(10.0), s(10.0)]);
    msg(
        MsgType::Surface,
        vec![
            s(1.0),
            s(0.5),
            s(0.5),
            s(0.8),
            s(0.0),
            s(20.0),
            s(0.0),
            s(1.0),
        ],
    );
    msg(
        MsgType::Surface,
        vec![
            s(0.5),
            s(0.5),
            s(1.0),
            s(0.5),
            s(0.5),
            s(30.0),
            s(0.0),
            s(1.0),
        ],
    );
    msg(
        MsgType::Bounds,
        vec![s(-3.0), s(-3.0), s(-1.0), s(3.0), s(3.0), s(1.0)],
    );
    msg(MsgType::Sphere, vec![1, 0, s(-1.5), s(1.0), s(0.0), s(1.0)]);
    msg(MsgType::Sphere, vec![2, 1, s(1.5), s(-1.0), s(0.0), s(1.2)]);
    msg(MsgType::Sphere, vec![3, 0, s(0.0), s(0.0), s(-1.0), s(0.8)]);
    msg(MsgType::Start, vec![1, 0, 4, 256, s(1e-4), 0, s(1.0)]);
    out
}

/// A PC that pushes its words as fast as the card's FIFO takes them and collects IMAGE
/// blocks; it sends STOP after FRAMEDONE.
struct FastPc {
    out: VecDeque<u32>,
    inbox: Vec<u32>,
    frame: Vec<u32>,
    width: u32,
    frames_done: u32,
}

impl Device for FastPc {
    fn run(&mut self, port: &mut DevicePort<'_>) -> Next {
        pc_port::send(port, &mut self.out);
        for (h, body) in pc_port::receive(port, &mut self.inbox) {
            match h.msg_type() {
                Some(MsgType::Image) => {
                    let (x0, y0, x1, y1) = (body[0], body[1], body[2], body[3]);
                    let mut i = 4;
                    for y in y0..=y1 {
                        for x in x0..=x1 {
                            self.frame[(y * self.width + x) as usize] = body[i];
                            i += 1;
                        }
                    }
                }
                Some(MsgType::FrameDone) => {
                    self.frames_done += 1;
                    self.out
                        .extend(Header::new(0, MsgType::Stop, PC, 0).words());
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

fn render(topo: &Topology, w: u32, h: u32) -> Vec<u32> {
    let mut net = Network::new(SimConfig::default().without_link_events());
    let tiles = Tiles::for_network(topo.node_count() as u32, topo.root() as u32);
    for node in 0..topo.node_count() {
        let cfg = net_config(topo, node);
        let map = c40::memmap::MemoryMap::PPDS;
        if node == topo.root() {
            net.add_node(map, RootProg(RootConfig { net: cfg, tiles }));
        } else {
            net.add_node(map, WorkerProg(WorkerConfig { net: cfg, tiles }));
        }
    }
    net.wire(topo, Default::default()).unwrap();
    let pc = topo.printer_port();
    let dev = FastPc {
        out: scene_words(w, h).into(),
        inbox: vec![],
        frame: vec![0xDEAD; (w * h) as usize],
        width: w,
        frames_done: 0,
    };
    net.attach_device(pc.node, pc.port.number(), Box::new(dev))
        .unwrap();
    let mut out = net.run();
    if let Err(e) = &out.result {
        panic!("{e}");
    }
    let pc = out.devices[0].as_any().downcast_mut::<FastPc>().unwrap();
    assert_eq!(pc.frames_done, 1);
    std::mem::take(&mut pc.frame)
}

/// The same network on the functional backend (no time): the ground truth of what the
/// firmware computes.
fn render_functional(topo: &Topology, w: u32, h: u32) -> Vec<u32> {
    let mut net = c40_sim::functional::FunctionalNetwork::new();
    let tiles = Tiles::for_network(topo.node_count() as u32, topo.root() as u32);
    for node in 0..topo.node_count() {
        let cfg = net_config(topo, node);
        let map = c40::memmap::MemoryMap::PPDS;
        if node == topo.root() {
            net.add_node(map, RootProg(RootConfig { net: cfg, tiles }));
        } else {
            net.add_node(map, WorkerProg(WorkerConfig { net: cfg, tiles }));
        }
    }
    net.wire(topo).unwrap();
    let pc = topo.printer_port();
    let dev = FastPc {
        out: scene_words(w, h).into(),
        inbox: vec![],
        frame: vec![0xDEAD; (w * h) as usize],
        width: w,
        frames_done: 0,
    };
    net.attach_device(pc.node, pc.port.number(), Box::new(dev))
        .unwrap();
    let mut out = net.run();
    if let Err(e) = &out.result {
        panic!("{e}");
    }
    let pc = out.devices[0].as_any().downcast_mut::<FastPc>().unwrap();
    assert_eq!(pc.frames_done, 1);
    std::mem::take(&mut pc.frame)
}

#[test]
fn the_functional_backend_renders_the_same_frame_as_the_timed_emulator() {
    let (w, h) = (24, 16);
    let timed = render(&ppds_with(3), w, h);
    let untimed = render_functional(&ppds_with(3), w, h);
    assert!(untimed.iter().all(|&p| p <= 255), "every pixel written");
    assert_eq!(timed, untimed);
}

/// The PPDS with only the first `workers + 1` nodes.
fn ppds_with(workers: usize) -> Topology {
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

#[test]
fn a_small_scene_renders_and_is_the_same_on_one_two_and_three_workers() {
    let (w, h) = (24, 16);
    let three = render(&ppds_with(3), w, h);
    assert!(
        three.iter().all(|&p| p <= 255),
        "every pixel written with a grey value"
    );
    let distinct: std::collections::BTreeSet<u32> = three.iter().copied().collect();
    assert!(
        distinct.len() > 5,
        "an image, not a flat colour: {distinct:?}"
    );
    let two = render(&ppds_with(2), w, h);
    let one = render(&ppds_with(1), w, h);
    assert_eq!(three, two);
    assert_eq!(three, one);
}

#[test]
fn the_emulated_frame_matches_the_reference_renderer() {
    let (w, h) = (24, 16);
    let frame = render(&ppds_with(3), w, h);
    let nff = "v\nfrom 0 0 10\nat 0 0 0\nup 0 1 0\nangle 40\nhither 1\nresolution 24 16\n\
               b 0.1 0.1 0.2\nl -10 10 10\n\
               f 1 0.5 0.5 0.8 0 20 0 1\ns -1.5 1 0 1\n\
               f 0.5 0.5 1 0.5 0.5 30 0 1\ns 1.5 -1 0 1.2\n\
               f 1 0.5 0.5 0.8 0 20 0 1\ns 0 0 -1 0.8\n";
    let scene = ppds_host::nff::parse_str(nff, "smoke.nff").unwrap().scene;
    let reference =
        ppds_host::reference::render(&scene, w, h, &ppds_host::reference::Options::default());
    let emulated =
        ppds_host::image::Image::from_words(ppds_host::image::PixelFormat::Grey, w, h, &frame)
            .unwrap();
    let c = emulated.compare(&reference).unwrap();
    assert!(
        c.psnr >= 40.0,
        "PSNR {} dB, {} pixels differ, max {}",
        c.psnr,
        c.differing,
        c.max_diff
    );
}

#[test]
#[ignore = "timing run: cargo test --release -p ppds-integration --test firmware_smoke -- --ignored --nocapture"]
fn timing_run() {
    let q: u64 = std::env::var("Q")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    for (w, h) in [(64, 48), (160, 120)] {
        let t0 = std::time::Instant::now();
        let topo = ppds_with(3);
        let mut net = Network::new(SimConfig::default().with_quantum(q).without_link_events());
        let tiles = Tiles::for_network(topo.node_count() as u32, topo.root() as u32);
        for node in 0..topo.node_count() {
            let cfg = net_config(&topo, node);
            let map = c40::memmap::MemoryMap::PPDS;
            if node == topo.root() {
                net.add_node(map, RootProg(RootConfig { net: cfg, tiles }));
            } else {
                net.add_node(map, WorkerProg(WorkerConfig { net: cfg, tiles }));
            }
        }
        net.wire(&topo, Default::default()).unwrap();
        let pc = topo.printer_port();
        let dev = FastPc {
            out: scene_words(w, h).into(),
            inbox: vec![],
            frame: vec![0; (w * h) as usize],
            width: w,
            frames_done: 0,
        };
        net.attach_device(pc.node, pc.port.number(), Box::new(dev))
            .unwrap();
        let out = net.run();
        let wall = t0.elapsed().as_secs_f64();
        let emu = c40_sim::time::seconds(out.end_time());
        eprintln!(
            "{w}x{h}: emulated {emu:.4} s, wall {wall:.4} s, RTF {:.2}",
            emu / wall
        );
        for n in &out.nodes {
            eprintln!("  {:?}", n.stats());
        }
    }
}
