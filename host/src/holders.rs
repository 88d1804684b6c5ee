//! Who holds each moving sphere, frame by frame, replayed on the PC before a run.
//!
//! An animation changes which worker holds which object (thesis §4.5.1, `next_scene()`,
//! `still_contained()`; `docs/coherence.md`): the root sends each moved sphere's new
//! centre to the workers it believes hold it (MOVEDATA, its holder bits), each holder
//! transfers the sphere to every neighbour whose space the sphere now overlaps and did
//! not (XFER), drops it once it has left its own space for a neighbour's, and tells the
//! root (UPDATE). Every step is decided in the firmware's scalar from values the PC can
//! reproduce: the motion (`pc::motion`, bit for bit), the spheres' slabs
//! (`ppds_raytrace::objects::sphere_slab`, as the worker computes them from its record)
//! and the division of space (`ppds_root::assign` over the run's tiles). So the PC can
//! replay the bookkeeping of every frame before the run and refuse an animation whose
//! tables overflow in frame 7 instead of stopping it there: a worker's MOVEDATA table
//! (`ppds_node::layout::MAX_MOVED` entries a frame), its XFER inbox (`MAX_XFER`) and
//! the memory its rebuilt hierarchy needs.
//!
//! The replay follows `ppds_root` (`forward_object`, `set_center`, `send_moves`, the
//! UPDATE handler) and `ppds_node::anim::next_scene` step by step; the tests compare its
//! counts with the MOVEDATA and XFER messages of emulated runs.

use crate::pc::motion::{movers, FrameMoves};
use crate::run::{shape_size, stored};
use crate::scene::{Scene, Shape};
use c40::Scalar;
use c40_sim::topology::Topology;
use ppds_raytrace::footprint::{footprint, Footprint, ShapeSize};
use ppds_root::{assign, Bounds, Tiles};
use std::collections::{BTreeMap, BTreeSet};

/// What one frame of an animation does to the workers' holdings.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameHolders {
    /// The frame, as the report and the PNG files count (2 is the first that moves).
    pub frame: u32,
    /// Spheres whose centre changed this frame.
    pub moved_total: u32,
    /// Per node id: MOVEDATA entries the root sends it (moved spheres it holds).
    pub moved: Vec<u32>,
    /// Per node id: XFER messages it receives (one per sender and sphere).
    pub transfers_in: Vec<u32>,
    /// Per node id: spheres it drops (they left its space for a neighbour's).
    pub dropped: Vec<u32>,
    /// Per node id: spheres it takes in (transfers of spheres it did not hold).
    pub added: Vec<u32>,
    /// Per node id: the objects it holds after the frame, as the memory sees them
    /// (`None` for the root).
    pub held: Vec<Option<Footprint>>,
}

/// A sphere's slabs as a worker computes them from its record (centre and radius, each
/// loaded from memory).
fn worker_slabs<W: Scalar>(center: [W; 3], radius: W) -> Bounds<W> {
    center.map(|c| ppds_raytrace::objects::sphere_slab(c, radius))
}

/// Replays frames 2 … of an animation on `topology` with the division of space `tiles`
/// (the run's, `run::partition`): `bounds` are the root's scene bounds
/// (`run::root_bounds`), `initial` each object's holder mask as the root assigns it
/// (`run`'s `root_box` through `assign`), in the order of `scene.objects`, `moves` the
/// motion (`Motion::frame_moves`).
pub fn replay<W: Scalar>(
    scene: &Scene,
    topology: &Topology,
    tiles: &Tiles,
    bounds: &Bounds<W>,
    initial: &[u128],
    moves: &FrameMoves,
) -> Vec<FrameHolders> {
    let n = topology.node_count().min(ppds_protocol::MAX_NODES);
    let root = topology.root();
    let w = W::WORDS as u32;
    let workers: Vec<usize> = (0..n).filter(|&k| k != root).collect();
    let sizes: BTreeMap<u32, ShapeSize> = scene
        .objects
        .iter()
        .map(|o| (o.id, shape_size(&o.shape)))
        .collect();
    let mut held: Vec<BTreeSet<u32>> = vec![BTreeSet::new(); n];
    for (o, &mask) in scene.objects.iter().zip(initial) {
        for &k in &workers {
            if mask & (1u128 << k) != 0 {
                held[k].insert(o.id);
            }
        }
    }
    // The root's mover table: id, centre and radius as the firmware holds them, and the
    // holder bits (`forward_object`).
    let radius: BTreeMap<u32, W> = scene
        .objects
        .iter()
        .filter_map(|o| match o.shape {
            Shape::Sphere { radius, .. } => Some((o.id, stored::<W>(radius))),
            _ => None,
        })
        .collect();
    let table = movers(scene);
    let index: BTreeMap<u32, usize> = table
        .iter()
        .enumerate()
        .map(|(i, &(id, _))| (id, i))
        .collect();
    let mut centre: Vec<[W; 3]> = table
        .iter()
        .map(|&(_, c)| [c.x, c.y, c.z].map(stored::<W>))
        .collect();
    let first: BTreeMap<u32, u128> = scene
        .objects
        .iter()
        .zip(initial)
        .map(|(o, &mask)| (o.id, mask))
        .collect();
    let mut holders: Vec<u128> = table.iter().map(|&(id, _)| first[&id]).collect();

    let mut out = Vec::with_capacity(moves.len());
    for (k, frame_moves) in moves.iter().enumerate() {
        // `set_center`: a sphere moved when a word of its centre changed.
        let mut moved = vec![false; table.len()];
        let mut next = centre.clone();
        for &(id, c) in frame_moves {
            if let Some(&i) = index.get(&id) {
                let c = [c.x, c.y, c.z].map(stored::<W>);
                if c.iter()
                    .zip(&centre[i])
                    .any(|(a, b)| a.to_words() != b.to_words())
                {
                    moved[i] = true;
                }
                next[i] = c;
            }
        }
        let mut f = FrameHolders {
            frame: k as u32 + 2,
            moved_total: moved.iter().filter(|&&m| m).count() as u32,
            moved: vec![0; n],
            transfers_in: vec![0; n],
            dropped: vec![0; n],
            added: vec![0; n],
            held: vec![None; n],
        };
        let mut arrivals: Vec<Vec<u32>> = vec![Vec::new(); n];
        let mut drops: Vec<Vec<u32>> = vec![Vec::new(); n];
        for &me in &workers {
            let me_bit = 1u128 << me;
            let neighbours = tiles.neighbours(me as u32);
            // `next_scene` step 1, over MOVEDATA in mover order (`send_moves`).
            let mut remaining = held[me].len() as u64;
            for i in (0..table.len()).filter(|&i| moved[i] && holders[i] & me_bit != 0) {
                f.moved[me] += 1;
                let id = table[i].0;
                if !held[me].contains(&id) {
                    continue; // ABSENT: the root's bits and the list disagree.
                }
                let r = radius[&id];
                let was = assign(bounds, tiles, &worker_slabs(centre[i], r));
                let now = assign(bounds, tiles, &worker_slabs(next[i], r));
                let targets = now & neighbours & !was & !me_bit;
                for t in (0..n).filter(|&t| targets & (1u128 << t) != 0) {
                    f.transfers_in[t] += 1;
                    arrivals[t].push(id);
                }
                if now & me_bit == 0 && now & neighbours & !me_bit != 0 && remaining > 1 {
                    drops[me].push(id);
                    remaining -= 1;
                }
            }
        }
        // Step 5 on every worker (drops, then the transfers it did not hold), and the
        // root's UPDATE handler.
        for &me in &workers {
            for id in &drops[me] {
                held[me].remove(id);
                holders[index[id]] &= !(1u128 << me);
                f.dropped[me] += 1;
            }
            for id in &arrivals[me] {
                if held[me].insert(*id) {
                    holders[index[id]] |= 1u128 << me;
                    f.added[me] += 1;
                }
            }
            f.held[me] = Some(footprint(held[me].iter().map(|id| sizes[id]), w));
        }
        centre = next;
        out.push(f);
    }
    out
}
