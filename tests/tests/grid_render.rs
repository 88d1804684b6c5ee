//! Networks larger than the PPDS (issue 5: "forwarding of messages not addressed to the
//! receiving node, so grids larger than the PPDS work"; issue 9 item 2).
//!
//! * The firmware's routing argument (`docs/protocol.md`, "Routing and flow control")
//!   rests on one property of the route tables: with the buffer classes of
//!   `ppds_protocol::mailbox::next_class`, no route needs a third class and the buffer
//!   dependencies (a message in a landing buffer of one link waiting for one of the next
//!   link, in its class) have no cycle. Checked here over the topologies the generators
//!   make, from the emulator's own route tables (`ppds_host::routes`, which `ppds run`
//!   also applies before a run: a ring is refused).
//! * thesis-20 rendered on the 27-node grid with the root in the centre (the grid whose
//!   routes are not monotone, and where most messages cross several nodes) is
//!   bit-identical to the PPDS's 3-worker image: pixels do not depend on which node
//!   traced them, nor on the way messages travelled.
//!
//! Run with `--nocapture` to see the figures.

use c40_sim::topology::{self, Topology};
use ppds_host::routes::{cycle, dependencies, Channel, Dependencies};
use ppds_host::run::{self, RunOptions, RunSummary, ScalarKind};
use std::collections::BTreeSet;
use std::path::PathBuf;

/// Tiny, so the test stays fast; every worker of the 27-node grid still gets pixels.
const W: u32 = 32;
const H: u32 = 24;

#[test]
fn the_generators_networks_need_two_buffer_classes_at_most_and_have_no_buffer_cycle() {
    for name in [
        "ppds",
        "line-5",
        "grid-3x2-corner",
        "grid-3x3-centre",
        "grid-3x3x3-corner",
        "grid-3x3x3-centre",
        "grid-4x4x4-corner",
        "grid-4x4x4-centre",
        "grid-5x5x5-centre",
    ] {
        let t = topology::generate(name).unwrap();
        // What `ppds run` applies before a run: dependencies, then a cycle search.
        ppds_host::routes::check(&t).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn the_cycle_check_finds_the_cycle_of_a_ring_and_of_the_centre_grid_without_classes() {
    // The check itself must be able to fail: shortest routes around a ring close a
    // circle in one class, and so do the centre grid's routes if every message stayed
    // in class 0 (the reason for the second class).
    let ring = topology::generate("ring-8").unwrap();
    assert!(cycle(&dependencies(&ring).unwrap()).is_some());
    let t = topology::generate("grid-3x3x3-centre").unwrap();
    let one_class: Dependencies = dependencies(&t)
        .unwrap()
        .into_iter()
        .map(|((a, p, _), s)| {
            (
                (a, p, 0),
                s.into_iter().map(|(b, q, _)| (b, q, 0)).collect(),
            )
        })
        .fold(
            Dependencies::new(),
            |mut m, (k, s): (Channel, BTreeSet<Channel>)| {
                m.entry(k).or_default().extend(s);
                m
            },
        );
    assert!(cycle(&one_class).is_some());
}

fn render(topology: Option<PathBuf>, workers: Option<u32>) -> RunSummary {
    let opts = RunOptions {
        scene: None,
        workers,
        topology: topology.clone(),
        frames: Some(1),
        size: Some((W, H)),
        scalar: ScalarKind::C40,
        keep_frames: true,
        ..RunOptions::default()
    };
    match run::run(&opts) {
        Ok(s) => s,
        Err(e) => panic!("{topology:?} / {workers:?}: {e}"),
    }
}

#[test]
fn thesis_20_on_the_3x3x3_grid_with_the_root_in_the_centre_is_the_ppds_image() {
    let t0 = std::time::Instant::now();
    let ppds = render(None, Some(3));
    let t1 = std::time::Instant::now();
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes/topologies/grid-3x3x3-centre.toml");
    let grid = render(Some(path), None);
    let t2 = std::time::Instant::now();
    let (a, b) = (&ppds.frames[0].image, &grid.frames[0].image);
    assert_eq!((b.width(), b.height()), (W, H));
    assert_eq!(grid.report.totals.pixels_received, Some((W * H) as u64));
    let traced: u64 = grid.report.totals.nodes.iter().map(|n| n.pixels).sum();
    assert_eq!(traced, (W * H) as u64, "every pixel traced once");
    let busy = grid
        .report
        .totals
        .nodes
        .iter()
        .filter(|n| n.pixels > 0)
        .count();
    assert!(busy > 20, "only {busy} of 26 workers traced");
    assert!(a == b, "the grid's frame differs from the PPDS's");
    eprintln!(
        "thesis-20 {W}x{H}: PPDS {:.3} ms emulated ({:.2} s wall), 3x3x3 centre {:.3} ms emulated ({:.2} s wall), {busy} workers traced",
        ppds.report.frames[0].seconds * 1e3,
        (t1 - t0).as_secs_f64(),
        grid.report.frames[0].seconds * 1e3,
        (t2 - t1).as_secs_f64(),
    );
}

/// Per-worker figures of a division of space: (node, objects, words needed, available).
fn needs(
    scene: &ppds_host::scene::Scene,
    topo: &Topology,
    tiles: &ppds_protocol::tiles::Tiles,
) -> Vec<(usize, u64, u64, u64, bool)> {
    run::worker_memory_on::<c40::F40>(scene, topo, tiles)
        .iter()
        .map(|w| (w.node, w.objects, w.needed(), w.available, w.fits))
        .collect()
}

#[test]
fn balls_4_under_the_equal_and_the_balanced_split() {
    // SPD balls at size factor 4 (7,381 spheres and a polygon): the thesis's equal split
    // piles the sphereflake's middle onto few workers; the balanced split evens the
    // counts. Whether the result fits is printed (and asserted for the PPDS: the
    // balanced split fits, the equal one does not; docs/raytrace-firmware.md gives the
    // figures).
    let scene = ppds_host::spd::balls(4).unwrap();
    for workers in [3u32, 8, 26] {
        let topo = run::topology_for_workers(workers).unwrap();
        let n = topo.node_count() as u32;
        let plain = ppds_protocol::tiles::Tiles::for_network(n, topo.root() as u32);
        let a = needs(&scene, &topo, &plain);
        let chosen = run::partition::<c40::F40>(&scene, &topo);
        let balanced = if chosen.cuts.is_some() {
            chosen
        } else {
            // Every worker fits the equal split: the run keeps it; measure the balanced
            // one anyway.
            let mut c: Vec<(f64, f64)> = scene
                .objects
                .iter()
                .map(|o| {
                    let b = o.shape.bounds();
                    ((b.min.x + b.max.x) / 2.0, (b.min.y + b.max.y) / 2.0)
                })
                .collect();
            ppds_protocol::tiles::Tiles::balanced(n, topo.root() as u32, &mut c)
        };
        let b = needs(&scene, &topo, &balanced);
        let max = |v: &[(usize, u64, u64, u64, bool)]| v.iter().map(|x| x.1).max().unwrap();
        let min = |v: &[(usize, u64, u64, u64, bool)]| v.iter().map(|x| x.1).min().unwrap();
        eprintln!(
            "balls-4 on {workers} workers: equal split objects {}..{} (fits: {}), balanced {}..{} (fits: {}), the run uses the {} split",
            min(&a),
            max(&a),
            a.iter().all(|x| x.4),
            min(&b),
            max(&b),
            b.iter().all(|x| x.4),
            if chosen.cuts.is_some() { "balanced" } else { "equal" }
        );
        for (x, y) in a.iter().zip(&b) {
            eprintln!(
                "  node {:2}: equal {:5} objects {:6} words, balanced {:5} objects {:6} words, of {}",
                x.0, x.1, x.2, y.1, y.2, x.3
            );
        }
        assert!(
            max(&b) < max(&a),
            "{workers} workers: balancing did not help"
        );
        if workers == 3 {
            assert!(
                chosen.cuts.is_some(),
                "the equal split cannot fit: balanced is chosen"
            );
            // Since sphere records keep no extents (8 words, not 14) the balanced split
            // fits every worker; the equal one still does not (docs/raytrace-firmware.md).
            assert!(
                b.iter().all(|x| x.4),
                "balls-4's balanced split no longer fits the PPDS: update the docs"
            );
            assert!(
                !a.iter().all(|x| x.4),
                "balls-4's equal split fits the PPDS"
            );
        }
    }
}
