//! `ppds run` as a library (`ppds_host::run`) on a tiny fake firmware: the PC program,
//! the card, the report's figures and its JSON, frames on disk, a failing run that
//! keeps its frames, and the pre-flight memory check with the real firmware's layout.

use c40::memmap::MemoryMap;
use c40::{Machine, F40};
use c40_sim::node::NodeCore;
use c40_sim::topology;
use c40_sim::Network;
use ppds_host::image::Image;
use ppds_host::run::{self, worker_memory, Firmware, RunError, RunOptions};
use ppds_protocol::net::note;
use ppds_protocol::port::{forward, in_word, read_header, send_words};
use ppds_protocol::{Header, MsgType, NetConfig, PC};
use ppds_root::Tiles;
use std::path::PathBuf;

/// A stand-in for the root and workers: the root reads the scene, hands out one row per
/// block round robin, relays each IMAGE to the PC, sends FRAMEDONE; the workers "trace"
/// `(x + 2y + node) & 0xff`. With `fail_after`, the root faults after that many frames.
struct Fake {
    fail_after: Option<u32>,
}

fn pixel(x: u32, y: u32, node: u32) -> u32 {
    (x + 2 * y + node) & 0xff
}

fn fake_root<M: Machine>(m: &mut M, cfg: NetConfig, fail_after: Option<u32>) {
    let pc = cfg.pc_port;
    let (mut w, mut h, mut frames) = (0, 0, 1);
    loop {
        let hd = read_header(m, pc);
        let mut left = hd.length;
        match hd.msg_type() {
            Some(MsgType::Resolution) => {
                w = in_word(m, pc);
                h = in_word(m, pc);
                left -= 2;
            }
            Some(MsgType::Start) => {
                frames = in_word(m, pc);
                left -= 1;
            }
            _ => {}
        }
        for _ in 0..left {
            in_word(m, pc);
        }
        if hd.msg_type() == Some(MsgType::Start) {
            break;
        }
    }
    let workers: Vec<u32> = cfg.workers().collect();
    for f in 0..frames {
        if fail_after == Some(f) {
            // Long enough for the printer port to deliver what was sent.
            for _ in 0..500_000 {
                m.charge(c40::cost::Overhead::LoopIteration);
            }
            m.fault("the fake root gives up", f);
        }
        m.annotate(note::FRAME_START, f);
        for y in 0..h {
            let wk = workers[y as usize % workers.len()];
            let port = cfg.port_to(wk).unwrap();
            send_words(
                m,
                port,
                Header::new(wk, MsgType::Pack, cfg.me, 5),
                &[0, y, w - 1, y, 0],
            );
            let ih = read_header(m, port);
            forward(m, ih, port, pc);
        }
        send_words(
            m,
            pc,
            Header::new(PC, MsgType::FrameDone, cfg.me, 2),
            &[f, w * h],
        );
        m.annotate(note::FRAME_DONE, f);
    }
    let stop = read_header(m, pc);
    assert_eq!(stop.msg_type(), Some(MsgType::Stop));
    for wk in workers {
        send_words(
            m,
            cfg.port_to(wk).unwrap(),
            Header::new(wk, MsgType::Stop, cfg.me, 0),
            &[],
        );
    }
}

fn fake_worker<M: Machine>(m: &mut M, cfg: NetConfig) {
    m.annotate(note::MEMORY_USED, 1000 + cfg.me);
    let port = cfg.port_to(cfg.root).unwrap();
    loop {
        let hd = read_header(m, port);
        match hd.msg_type() {
            Some(MsgType::Stop) => return,
            Some(MsgType::Pack) => {
                let p: Vec<u32> = (0..5).map(|_| in_word(m, port)).collect();
                let mut out = vec![p[0], p[1], p[2], p[3]];
                for y in p[1]..=p[3] {
                    for x in p[0]..=p[2] {
                        m.charge(c40::cost::Overhead::LoopIteration);
                        out.push(pixel(x, y, cfg.me));
                    }
                }
                m.annotate(note::BLOCK_TRACED, (out.len() - 4) as u32);
                send_words(
                    m,
                    port,
                    Header::new(PC, MsgType::Image, cfg.me, out.len() as u32),
                    &out,
                );
            }
            other => panic!("fake worker got {other:?}"),
        }
    }
}

impl Firmware for Fake {
    type Wire = f32;
    fn add_node(&self, net: &mut Network, cfg: NetConfig, _tiles: Tiles) {
        let fail = self.fail_after;
        if cfg.me == cfg.root {
            net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| {
                fake_root(m, cfg, fail)
            });
        } else {
            net.add_node_with(NodeCore::new(MemoryMap::PPDS), move |m| fake_worker(m, cfg));
        }
    }
}

const W: u32 = 12;
const H: u32 = 5;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ppds-run-report-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts(out: Option<PathBuf>) -> RunOptions {
    RunOptions {
        size: Some((W, H)),
        frames: Some(2),
        out,
        keep_frames: true,
        ..RunOptions::default()
    }
}

/// The frame the fake firmware makes on the PPDS (workers 1, 2, 3 take rows in turn).
fn expected() -> Image {
    let words: Vec<u32> = (0..H)
        .flat_map(|y| (0..W).map(move |x| pixel(x, y, 1 + y % 3)))
        .collect();
    Image::from_words(ppds_host::image::PixelFormat::Grey, W, H, &words).unwrap()
}

#[test]
fn a_fake_run_gives_frames_and_a_consistent_report() {
    let out = tmp("ok");
    let s = run::run_with(&opts(Some(out.clone())), &Fake { fail_after: None }).unwrap();
    let r = &s.report;
    assert!(r.outcome.ok && r.outcome.stop_sent, "{:?}", r.outcome);
    assert_eq!(r.outcome.frames_completed, 2);
    assert_eq!(r.frames.len(), 2);
    // Frames: in memory and on disk, the same.
    assert_eq!(s.frames.len(), 2);
    for f in &s.frames {
        assert_eq!(f.image, expected());
    }
    assert_eq!(
        s.written.paths,
        vec![out.join("frame-0001.png"), out.join("frame-0002.png")]
    );
    assert_eq!(Image::read_png(&s.written.paths[1]).unwrap(), expected());

    // Per frame: pixels per worker by the root's frames, the PC's timing, the split.
    let rows = |n: u32| (0..H).filter(|y| 1 + y % 3 == n).count() as u64 * W as u64;
    for (k, f) in r.frames.iter().enumerate() {
        assert_eq!(f.frame, Some(k as u32 + 1));
        assert_eq!(f.root_frame, Some(k as u32));
        let px: Vec<u64> = f.nodes.iter().map(|n| n.pixels).collect();
        assert_eq!(px, vec![0, rows(1), rows(2), rows(3)]);
        assert_eq!(f.pixels_received, Some((W * H) as u64));
        assert!(f.first_message.unwrap() >= f.start && f.last_message == Some(f.end));
        assert!(f.root_start.unwrap() < f.root_done.unwrap());
        for n in &f.nodes {
            assert_eq!(
                n.compute + n.wait + n.interrupt,
                f.cycles,
                "node {} is alive all frame",
                n.node
            );
        }
        // The printer port moves a byte every 25e6/166e3 cycles while it is busy.
        let p = &f.printer_port;
        assert!(
            p.busy_cycles as f64 >= p.bytes as f64 * 150.6 - 1.0
                && p.busy_cycles as f64 <= p.bytes as f64 * 150.61 + 8.0
        );
        assert!((p.busy_seconds - p.bytes_over_rate_seconds).abs() < 1e-6);
        assert!(f.split.printer_port <= f.cycles);
    }
    assert_eq!(r.frames[0].start, 0);
    assert_eq!(r.frames[1].start, r.frames[0].end);
    // The sink's totals agree with the emulator's own counts.
    for (n, t) in r.totals.nodes.iter().zip(&r.node_totals) {
        assert_eq!(
            (n.compute, n.wait, n.interrupt),
            (t.compute, t.wait, t.interrupt),
            "node {}",
            n.node
        );
    }
    // Words per message type: every IMAGE crosses a worker link and the card's link.
    let count = |t: &str| {
        r.totals
            .messages
            .iter()
            .find(|m| m.kind == t)
            .map(|m| (m.messages, m.words))
    };
    let block_words = 4 + 4 + W as u64;
    assert_eq!(
        count("IMAGE"),
        Some((2 * H as u64 * 2, 2 * H as u64 * 2 * block_words))
    );
    assert_eq!(count("PACK"), Some((2 * H as u64, 2 * H as u64 * 9)));
    assert_eq!(count("FRAMEDONE"), Some((2, 12)));
    assert_eq!(count("STOP"), Some((4, 16)));
    assert_eq!(count("START").unwrap().0, 1);
    // The card's link carries the PC's side of the traffic; its bytes are 4 per word.
    let card = r
        .totals
        .links
        .iter()
        .find(|l| l.ends[0].starts_with("card"))
        .unwrap();
    assert_eq!(r.card.bytes_to_pc, 4 * card.words_b_to_a);
    assert_eq!(r.card.bytes_to_board, 4 * card.words_a_to_b);
    assert_eq!(
        r.totals.printer_port.bytes,
        r.card.bytes_to_board + r.card.bytes_to_pc
    );
    assert_eq!(card.words_b_to_a, 2 * (H as u64 * block_words + 6));
    // Memory: the workers' MEMORY_USED annotations.
    let used: Vec<Option<u32>> = r.memory.iter().map(|m| m.scene_words).collect();
    assert_eq!(used, vec![None, Some(1001), Some(1002), Some(1003)]);
    assert_eq!(r.memory[1].words_total, 65_536);

    // JSON: parses, names its format, is the same for the same run but for `host`.
    let strip = |j: &str| {
        let mut v: serde_json::Value = serde_json::from_str(j).unwrap();
        v.as_object_mut().unwrap().remove("host");
        v
    };
    let j = r.to_json();
    let v: serde_json::Value = serde_json::from_str(&j).unwrap();
    assert_eq!(v["format"], "ppds-run-report");
    assert_eq!(v["frames"][0]["nodes"][1]["role"], "worker");
    assert!(v["frames"][0]["split"]["printer_port"].as_u64().unwrap() > 0);
    let again = run::run_with(&opts(None), &Fake { fail_after: None }).unwrap();
    assert_eq!(
        strip(&again.report.to_json()),
        strip(&j),
        "same inputs, same report"
    );
    // The table.
    let t = r.table();
    assert!(
        t.contains("pixels per worker") && t.contains("total") && t.contains("IMAGE"),
        "{t}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_failing_run_keeps_the_frames_it_finished() {
    let out = tmp("fail");
    let json = out.with_extension("json");
    let mut o = opts(Some(out.clone()));
    o.frames = Some(3);
    o.json = Some(json.clone());
    let e = run::run_with(
        &o,
        &Fake {
            fail_after: Some(1),
        },
    )
    .unwrap_err();
    let RunError::Failed(s) = &e else {
        panic!("{e}")
    };
    assert_eq!(s.report.outcome.frames_completed, 1);
    assert!(!s.report.outcome.ok);
    let msg = e.to_string();
    assert!(
        msg.contains("after 1 of 3 frames") && msg.contains("the fake root gives up"),
        "{msg}"
    );
    assert_eq!(s.written.paths, vec![out.join("frame-0001.png")]);
    assert!(out.join("frame-0001.png").exists());
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["outcome"]["frames_completed"], 1);
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&json);
}

/// A run whose emulation ends cleanly but whose output cannot all be written (here a
/// directory where frame 2 goes; a full disk fails every frame the same way) is a failed
/// run: the error names the frame and its file, the report says not ok, and the frames
/// that could be written are (the writer goes on after a frame it cannot write).
#[test]
fn a_run_whose_frames_cannot_be_written_fails_and_names_them() {
    let out = tmp("unwritable");
    let json = out.with_extension("json");
    std::fs::create_dir_all(out.join("frame-0002.png")).unwrap();
    let mut o = opts(Some(out.clone()));
    o.frames = Some(3);
    o.json = Some(json.clone());
    let e = run::run_with(&o, &Fake { fail_after: None }).unwrap_err();
    let RunError::Failed(s) = &e else {
        panic!("{e}")
    };
    assert_eq!(
        s.report.outcome.frames_completed, 3,
        "the emulation finished"
    );
    assert!(!s.report.outcome.ok);
    let msg = e.to_string();
    assert!(
        msg.contains("its output could not be written: writing frames: frame 2: ")
            && msg.contains("frame-0002.png"),
        "{msg}"
    );
    assert_eq!(
        s.written.paths,
        vec![out.join("frame-0001.png"), out.join("frame-0003.png")]
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["outcome"]["ok"], false);
    assert!(v["outcome"]["error"].as_str().unwrap().contains("frame 2"));
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_file(&json);
}

/// A run asked to stop (the CLI's Ctrl-C sets `RunOptions::stop`) ends like a failed one:
/// the error says it was interrupted, and the report is written, not ok.
#[test]
fn an_interrupted_run_keeps_its_report() {
    let json = tmp("interrupted").with_extension("json");
    let stop = run::StopFlag::default();
    stop.0.store(true, std::sync::atomic::Ordering::Relaxed);
    let mut o = opts(None);
    o.frames = Some(3);
    o.json = Some(json.clone());
    o.stop = Some(stop);
    let e = run::run_with(&o, &Fake { fail_after: None }).unwrap_err();
    let RunError::Failed(s) = &e else {
        panic!("{e}")
    };
    assert!(e.to_string().contains("interrupted at cycle"), "{e}");
    assert!(!s.report.outcome.ok);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(v["outcome"]["error"]
        .as_str()
        .unwrap()
        .starts_with("interrupted"));
    let _ = std::fs::remove_file(&json);
}

/// Frame files past this run's from an earlier, longer run into the same directory are
/// named in a warning (and left alone).
#[test]
fn frames_of_an_earlier_longer_run_are_named() {
    let out = tmp("stale");
    std::fs::create_dir_all(&out).unwrap();
    for k in 1..=5 {
        std::fs::write(out.join(format!("frame-{k:04}.png")), b"old").unwrap();
    }
    let mut o = opts(Some(out.clone()));
    o.frames = Some(2);
    let s = run::run_with(&o, &Fake { fail_after: None }).unwrap();
    let w: Vec<&String> = s
        .scene_warnings
        .iter()
        .filter(|w| w.contains("earlier run"))
        .collect();
    assert_eq!(w.len(), 1, "{:?}", s.scene_warnings);
    assert!(
        w[0].contains("3 frame file(s)") && w[0].contains("frame-0003.png … frame-0005.png"),
        "{}",
        w[0]
    );
    assert_eq!(std::fs::read(out.join("frame-0005.png")).unwrap(), b"old");
    let _ = std::fs::remove_dir_all(&out);
}

/// The trace's header names the settings that make two runs differ, animation included
/// (found by the black-box test: traces of different animations looked alike).
#[test]
fn the_trace_header_names_the_animation() {
    let trace = tmp("header").with_extension("trace");
    let mut o = opts(None);
    o.trace = Some(trace.clone());
    o.speed = 5.0;
    o.moving = Some(1);
    run::run_with(&o, &Fake { fail_after: None }).unwrap();
    let r = ppds_host::trace::TraceReader::open(&trace).unwrap();
    let config = &r.header().config;
    let get = |k: &str| {
        config
            .iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.as_str())
    };
    assert_eq!(get("speed"), Some("5"));
    assert_eq!(get("moving"), Some("1"));
    assert_eq!(get("coherence"), Some("false"));
    assert_eq!(get("motion"), Some("random"));
    assert_eq!(get("epsilon"), Some("0.0001"));
    assert!(get("vm").is_some(), "{config:?}");
    drop(r);
    let _ = std::fs::remove_file(&trace);
}

#[test]
fn bad_options_are_errors_before_anything_runs() {
    let f = Fake { fail_after: None };
    let e = |o: RunOptions| run::run_with(&o, &f).unwrap_err().to_string();
    // An output that is an input, or two outputs that are one file (found by a black-box
    // test: `--json mine.nff` overwrote the scene, `--json x --trace x` lost the trace).
    let scene = tmp("paths").with_extension("nff");
    std::fs::write(&scene, "keep me").unwrap();
    let msg = e(RunOptions {
        scene: Some(scene.clone()),
        json: Some(
            scene
                .parent()
                .unwrap()
                .join(".")
                .join(scene.file_name().unwrap()),
        ),
        ..opts(None)
    });
    assert!(msg.contains("is the scene file"), "{msg}");
    assert_eq!(std::fs::read_to_string(&scene).unwrap(), "keep me");
    let same = tmp("paths-out");
    let msg = e(RunOptions {
        json: Some(same.clone()),
        trace: Some(same.clone()),
        ..opts(None)
    });
    assert!(
        msg.contains("--json and --trace name the same file"),
        "{msg}"
    );
    assert!(!same.exists());
    let _ = std::fs::remove_file(&scene);
    assert!(e(RunOptions {
        size: Some((0, 4)),
        ..opts(None)
    })
    .contains("image size 0x4"));
    assert!(e(RunOptions {
        frames: Some(0),
        ..opts(None)
    })
    .contains("--frames"));
    assert!(e(RunOptions {
        workers: Some(0),
        ..opts(None)
    })
    .contains("at least 1"));
    assert!(e(RunOptions {
        workers: Some(200),
        ..opts(None)
    })
    .contains("at most 127 workers"));
    assert!(e(RunOptions {
        printer_rate: 0,
        ..opts(None)
    })
    .contains("printer-port rate"));
    let missing = e(RunOptions {
        scene: Some("no/such.nff".into()),
        ..opts(None)
    });
    assert!(missing.starts_with("no/such.nff"), "{missing}");
    let topo = e(RunOptions {
        topology: Some("no/such.toml".into()),
        ..opts(None)
    });
    assert!(topo.contains("no/such.toml"), "{topo}");
    // A scene file with an error names its line.
    let bad = std::env::temp_dir().join(format!("ppds-bad-{}.nff", std::process::id()));
    std::fs::write(
        &bad,
        "v\nfrom 0 0 1\nat 0 0 0\nup 0 1 0\nangle 30\nhither 1\nresolution 8 8\ns 0 0 zero 1\n",
    )
    .unwrap();
    let m = e(RunOptions {
        scene: Some(bad.clone()),
        ..opts(None)
    });
    assert!(m.contains(":8:"), "{m}");
    let _ = std::fs::remove_file(&bad);
}

#[test]
fn worker_counts_pick_the_ppds_or_a_grid() {
    let t = |n| run::topology_for_workers(n).unwrap();
    assert_eq!(t(3), topology::ppds());
    assert_eq!((t(1).node_count(), t(1).links().len()), (2, 1));
    assert_eq!((t(2).node_count(), t(2).links().len()), (3, 3));
    assert_eq!(t(7).name(), "grid-2x2x2-corner");
    assert_eq!(t(26).name(), "grid-3x3x3-corner");
    assert_eq!(t(5).name(), "grid-3x2-corner");
    assert_eq!(t(4).node_count(), 5);
    for n in 1..=40 {
        let topo = t(n);
        assert_eq!(topo.node_count(), n as usize + 1);
        let cfgs = run::net_configs(&topo).unwrap();
        assert_eq!(cfgs[topo.root()].pc_port, topo.printer_port().port.number());
    }
}

#[test]
fn balls_4_fails_before_rendering_on_one_worker() {
    let balls = ppds_host::spd::balls(4).unwrap();
    // One worker: everything on node 1, which cannot hold it.
    let one = worker_memory::<F40>(&balls, &run::topology_for_workers(1).unwrap());
    assert_eq!(one.len(), 1);
    let n = balls.objects.len() as u64; // 7381 spheres and the ground polygon
    assert_eq!(one[0].objects, n);
    assert!(
        !one[0].fits && one[0].needed() > one[0].available,
        "{:?}",
        one[0]
    );
    // The PPDS: objects on a tile boundary go to every worker whose tile they overlap.
    let three = worker_memory::<F40>(&balls, &topology::ppds());
    assert_eq!(three.len(), 3);
    assert!(three.iter().map(|w| w.objects).sum::<u64>() >= n);
    for w in &three {
        eprintln!(
            "balls-4 on the PPDS, node {}: {} objects, {} of {} words (fits: {})",
            w.node,
            w.objects,
            w.needed(),
            w.available,
            w.fits
        );
    }
    // Through `run`: the message names the node, the words needed and available, and
    // nothing is written.
    let dir = tmp("balls4");
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("balls-4.nff");
    std::fs::write(&scene, ppds_host::spd::balls_nff(4).unwrap()).unwrap();
    let out = dir.join("out");
    let o = RunOptions {
        scene: Some(scene),
        workers: Some(1),
        size: Some((8, 6)),
        out: Some(out.clone()),
        ..RunOptions::default()
    };
    let e = run::run(&o).unwrap_err();
    let RunError::Memory(m) = &e else {
        panic!("{e}")
    };
    assert_eq!((m.node, m.objects), (1, n));
    let msg = e.to_string();
    assert!(
        msg.contains(&format!(
            "node 1 needs {} words for its {n} objects but has {} available",
            m.needed, m.available
        )),
        "{msg}"
    );
    assert!(!out.exists(), "no output before the check");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_image_whose_tiles_are_wider_than_a_block_is_refused_before_the_run() {
    // Three workers' tiles of 5000 / 2 columns (the PPDS tiling: `Tiles::for_network`):
    // a block is whole rows of a tile, at most ppds_root::MAX_BLOCK = 2048 pixels.
    let out = tmp("wide");
    let o = RunOptions {
        size: Some((5000, 2)),
        frames: Some(1),
        out: Some(out.clone()),
        ..RunOptions::default()
    };
    let e = run::run(&o).unwrap_err();
    let RunError::SceneLimit(msg) = &e else {
        panic!("{e}")
    };
    assert!(msg.contains("5000 pixels wide"), "{msg}");
    assert!(msg.contains("at most 2048 pixels"), "{msg}");
    assert!(!out.exists(), "no output before the check");
    // 2048 columns a tile is the most a block takes: 4096 wide passes on the PPDS.
    let mut scene = run::load_scene(None).unwrap().0;
    scene.camera.resolution = (4096, 1);
    let topology = run::topology_for_workers(3).unwrap();
    let tiles = run::partition::<c40::F40>(&scene, &topology);
    run::check_tile_widths(&scene, &tiles).unwrap();
}

/// Values the NFF reader takes in f64 but the firmware's scalar makes degenerate are
/// refused before the run, naming the object and the scalar, by the firmware's own
/// checks in its own arithmetic (found by the black-box test: they stopped a worker at
/// run time). A radius of 1e-39 is 0 as a C40 float but an f32 denormal, which the
/// firmware takes: the check follows the arithmetic, not a threshold.
#[test]
fn a_scene_degenerate_in_the_firmware_scalar_is_refused_before_the_run() {
    let scene = |view: &str, object: &str| {
        let text = format!(
            "v\nfrom 0 0 10\nat {view}\nup 0 1 0\nangle 40\nhither 1\nresolution 32 24\n\
             b 0 0 0\nl 2 2 5\nf 1 0 0 1 0 0 0 1\n{object}\n"
        );
        ppds_host::nff::parse_str(&text, "d.nff").unwrap().scene
    };
    let tiny = scene("0 0 0", "s 0 0 0 1e-39");
    let e = run::check_root_limits::<c40::F40>(&tiny)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("object 1 (a sphere) has radius 1e-39") && e.contains("c40 arithmetic"),
        "{e}"
    );
    run::check_root_limits::<f32>(&tiny).unwrap();
    run::check_root_limits::<f64>(&tiny).unwrap();
    let close = scene("0 0 9.99999999", "s 0 0 0 1");
    for e in [
        run::check_root_limits::<c40::F40>(&close)
            .unwrap_err()
            .to_string(),
        run::check_root_limits::<f32>(&close)
            .unwrap_err()
            .to_string(),
    ] {
        assert!(
            e.contains("from [0, 0, 10] and at [0, 0, 9.99999999] coincide"),
            "{e}"
        );
    }
    run::check_root_limits::<f64>(&close).unwrap();
    let flat = scene("0 0 0", "c\n0 0 0 1e-39\n0 0 1 1e-39");
    let e = run::check_root_limits::<c40::F40>(&flat)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("(a cone) has radii 1e-39 and 1e-39, both 0"),
        "{e}"
    );
    let point = scene("0 0 0", "c\n0 0 0 1\n0 0 1e-39 0");
    let e = run::check_root_limits::<c40::F40>(&point)
        .unwrap_err()
        .to_string();
    assert!(e.contains("(a cone) has its base"), "{e}");
}

#[test]
fn a_polygon_too_large_for_the_root_is_refused_before_the_run() {
    // The root keeps each object message from the PC in a 260-word ring slot (kind,
    // message, length: 258 message words); a POLY is id, surface, count and the
    // vertices, 3 + 3nw words: 85 vertices with one-word C40 scalars, 42 with f64. (It
    // forwards a long one to the workers in OBJP parts: `e2e_render.rs` renders one.)
    let scene = |n: usize| {
        let mut text = String::from(
            "v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 40\nhither 1\nresolution 32 24\n\
             b 0 0 0\nl 2 2 5\nf 1 0 0 1 0 0 0 1\n",
        );
        text.push_str(&format!("p {n}\n"));
        for k in 0..n {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            text.push_str(&format!("{:.4} {:.4} 0\n", a.cos(), a.sin()));
        }
        ppds_host::nff::parse_str(&text, "poly.nff").unwrap().scene
    };
    run::check_root_limits::<c40::F40>(&scene(85)).unwrap();
    let e = run::check_root_limits::<c40::F40>(&scene(86)).unwrap_err();
    let RunError::SceneLimit(msg) = &e else {
        panic!("{e}")
    };
    assert!(msg.contains("a polygon of 86 vertices"), "{msg}");
    assert!(msg.contains("261 words"), "{msg}");
    assert!(msg.contains("at most 85 vertices"), "{msg}");
    let e = run::check_root_limits::<f64>(&scene(43)).unwrap_err();
    assert!(e.to_string().contains("at most 42 vertices"), "{e}");
    run::check_root_limits::<f64>(&scene(42)).unwrap();
}
