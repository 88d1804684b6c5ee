//! The hierarchy build: invariants, MTV's FindAxis quirk, determinism, the footprint
//! function, and errors.

mod common;

use c40::memmap::Addr;
use c40::{Scalar, F40};
use common::*;
use ppds_raytrace::layout::{self, composite, obj};
use ppds_raytrace::*;

/// Stores the objects of `ts` into a fresh arena and returns (arena, addresses).
fn store_all<S: Scalar>(m: &mut Flat, ts: &TScene) -> (Arena, Vec<Addr>) {
    let mut arena = m.arena();
    let addrs = ts
        .objects
        .iter()
        .enumerate()
        .map(|(i, (s, sh))| store_shape::<S>(m, &mut arena, i as u32 + 1, *s, sh).unwrap())
        .collect();
    (arena, addrs)
}

fn shapes(ts: &TScene) -> Vec<ShapeSize> {
    ts.objects
        .iter()
        .map(|(_, s)| match s {
            TShape::Sphere(..) => ShapeSize::Sphere,
            TShape::Cone(..) => ShapeSize::Cone,
            TShape::Poly(v) => ShapeSize::Polygon {
                vertices: v.len() as u32,
            },
            TShape::Patch(..) => ShapeSize::Patch,
        })
        .collect()
}

fn invariants<S: Scalar>() {
    for (n, seed) in [
        (0, 1),
        (1, 2),
        (2, 3),
        (4, 4),
        (5, 5),
        (9, 6),
        (17, 7),
        (100, 8),
        (700, 9),
    ] {
        let ts = random_scene(n, seed);
        let mut m = Flat::new(c40::memmap::LOCAL_SRAM_BASE, 1 << 18);
        let (mut arena, addrs) = store_all::<S>(&mut m, &ts);
        let before = arena.used();
        let fp = footprint(shapes(&ts), S::WORDS as u32);
        assert_eq!(
            before as u64,
            fp.object_words,
            "{} n={n}: object words",
            S::NAME
        );
        let h = build_from_slice::<S, _>(&mut m, &mut arena, &addrs).unwrap();
        assert_eq!(arena.scratch(), 0, "scratch given back");
        assert_eq!(
            (arena.used() - before) as u64,
            fp.hierarchy_words,
            "{} n={n}: hierarchy words",
            S::NAME
        );
        let mut seen = vec![0u32; n + 1];
        let info = check::<S, _>(&mut m, &h, |addr, id| {
            assert_eq!(addrs[id as usize - 1], addr);
            seen[id as usize] += 1;
        })
        .unwrap();
        assert!(
            seen[1..].iter().all(|&c| c == 1),
            "every object reached once"
        );
        assert_eq!(info.primitives as usize, n);
        assert_eq!(info.composites as u64, fp.composites, "n={n}");
        // Level by level with fan-out ≤ 4 and ≥ 2 below a split: depth ≈ log.
        let bound = if n <= 4 {
            1
        } else {
            1 + (n as f64).log2().ceil() as u32
        };
        assert!(info.depth <= bound, "n={n}: depth {}", info.depth);
    }
}

fn deterministic_and_order_independent<S: Scalar>() {
    let ts = random_scene(150, 42);
    let mut images = vec![];
    for shuffle in [None, Some(1u64), Some(2)] {
        let mut m = Flat::local();
        let (mut arena, mut addrs) = store_all::<S>(&mut m, &ts);
        let start = arena.used();
        if let Some(seed) = shuffle {
            let mut r = Rng(seed);
            for i in (1..addrs.len()).rev() {
                let j = r.below(i as u64 + 1) as usize;
                addrs.swap(i, j);
            }
        }
        let h = build_from_slice::<S, _>(&mut m, &mut arena, &addrs).unwrap();
        let words = m.words(arena.base() + start, (arena.used() - start) as usize);
        images.push((h, words));
    }
    assert_eq!(
        images[0], images[1],
        "the tree does not depend on the list order"
    );
    assert_eq!(images[0], images[2]);
}

fn find_axis_quirk<S: Scalar>() {
    // A: x [0, 1], y [5, 15]; B: x [0.5, 100], y [0, 10] (boxes as patches' bounds).
    // The true longest extent is x (100), but MTV's FindAxis compares B's minimum x
    // (0.5) with the running maximum (1), keeps 1, and sees an x extent of 1 against a
    // y extent of 15: it sorts by y, putting B (centre 5) before A (centre 10).
    let a = TShape::Patch(
        [[0.0, 5.0, 0.0], [1.0, 5.0, 0.0], [0.0, 15.0, 0.0]],
        [[0.0, 0.0, 1.0]; 3],
    );
    let b = TShape::Patch(
        [[0.5, 0.0, 0.0], [100.0, 0.0, 0.0], [0.5, 10.0, 0.0]],
        [[0.0, 0.0, 1.0]; 3],
    );
    let mut ts = TScene::new([0.0, 0.0, 10.0], [0.0; 3], 30.0);
    ts.objects = vec![(0, a), (0, b)];
    let mut m = Flat::local();
    let (mut arena, addrs) = store_all::<S>(&mut m, &ts);
    let h = build_from_slice::<S, _>(&mut m, &mut arena, &addrs).unwrap();
    let w = S::WORDS as u32;
    let root = h.root_addr();
    assert_eq!(m.read_word(root + obj::COUNT), 2);
    let first = h.base + m.read_word(root + composite::child(w, 0));
    assert_eq!(first, addrs[1], "sorted by y, as the quirk chooses");
    assert_eq!(
        m.read_word(root + obj::ID),
        1,
        "a composite's id word: smallest id below"
    );
}

fn footprint_is_the_exact_threshold<S: Scalar>() {
    for n in [0usize, 1, 3, 7, 40] {
        let ts = random_scene(n, 77 + n as u64);
        let fp = footprint(shapes(&ts), S::WORDS as u32);
        for spare in [0u64, 1] {
            // An arena with exactly the peak (or one word less).
            let words = (fp.peak() - if spare == 1 { 1 } else { 0 }) as u32;
            let mut m = Flat::local();
            let mut arena = Arena::new(m.base, words);
            let mut addrs = vec![];
            let mut err = None;
            for (i, (s, sh)) in ts.objects.iter().enumerate() {
                match store_shape::<S>(&mut m, &mut arena, i as u32 + 1, *s, sh) {
                    Ok(a) => addrs.push(a),
                    Err(e) => {
                        err = Some(e);
                        break;
                    }
                }
            }
            let r = match err {
                Some(e) => Err(e),
                None => build_from_slice::<S, _>(&mut m, &mut arena, &addrs),
            };
            if spare == 0 {
                assert!(r.is_ok(), "n={n}: fits in exactly fp.peak() words: {r:?}");
                assert_eq!(arena.used() as u64, fp.permanent());
            } else {
                match r {
                    Err(Error::OutOfMemory(e)) => {
                        assert!(e.needed > e.available, "{e}");
                    }
                    other => panic!("n={n}: one word short must fail, got {other:?}"),
                }
            }
        }
    }
}

macro_rules! for_scalars {
    ($($name:ident),*) => {
        mod f64_ { $( #[test] fn $name() { super::$name::<f64>(); } )* }
        mod f32_ { $( #[test] fn $name() { super::$name::<f32>(); } )* }
        mod c40_ { use c40::F40; $( #[test] fn $name() { super::$name::<F40>(); } )* }
    };
}

for_scalars!(
    invariants,
    deterministic_and_order_independent,
    find_axis_quirk,
    footprint_is_the_exact_threshold
);

trait ReadWord {
    fn read_word(&mut self, a: Addr) -> u32;
}
impl ReadWord for Flat {
    fn read_word(&mut self, a: Addr) -> u32 {
        self.mem[(a - self.base) as usize]
    }
}

#[test]
fn composite_counts_match_mtv_recursion() {
    // The footprint's closed count against a direct recursion of SortAndSplit.
    fn groups(c: u64) -> u64 {
        if c <= 4 {
            1
        } else {
            groups(c / 2) + groups(c - c / 2)
        }
    }
    fn levels(n: u64) -> u64 {
        let mut c = n;
        let mut total = 0;
        loop {
            let g = groups(c);
            total += g;
            if c <= 4 {
                return total;
            }
            c = g;
        }
    }
    for n in (0..2000).chain([7381, 65_536, 100_001]) {
        assert_eq!(
            ppds_raytrace::footprint::hierarchy_words(n, 1).0,
            levels(n),
            "n={n}"
        );
        assert_eq!(ppds_raytrace::footprint::composites_for(n), groups(n));
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let ts = random_scene(10, 3);
    let mut m = Flat::local();
    let (mut arena, mut addrs) = store_all::<F40>(&mut m, &ts);
    // An object outside the arena.
    let mut outside = addrs.clone();
    outside.push(arena.base() + arena.size() - 10);
    assert!(matches!(
        build_from_slice::<F40, _>(&mut m, &mut arena, &outside),
        Err(Error::OutsideArena { .. })
    ));
    // A record whose kind word is not a primitive.
    let bad = addrs[3];
    let i = (bad - m.base) as usize;
    m.mem[i] = 9;
    assert!(matches!(
        build_from_slice::<F40, _>(&mut m, &mut arena, &addrs),
        Err(Error::BadRecord { .. })
    ));
    m.mem[i] = 1;
    // The failed builds gave their scratch back.
    assert_eq!(arena.scratch(), 0);
    // Geometry checks.
    let mut a2 = Arena::new(m.base, 1000);
    let z = Vec3::<F40>::zero();
    assert!(store_sphere(&mut m, &mut a2, 1, 0, z, F40::ZERO).is_err());
    assert!(store_sphere(&mut m, &mut a2, 0, 0, z, F40::ONE).is_err());
    assert!(store_cone(&mut m, &mut a2, 1, 0, z, F40::ONE, z, F40::ONE).is_err());
    assert!(store_polygon(&mut m, &mut a2, 1, 0, 2, |_, _| z).is_err());
    // Out of memory carries the figures.
    let mut tiny = Arena::new(m.base, 5);
    match store_sphere(&mut m, &mut tiny, 1, 0, z, F40::ONE) {
        Err(Error::OutOfMemory(e)) => assert_eq!((e.needed, e.available), (8, 5)),
        other => panic!("{other:?}"),
    }
    addrs.truncate(0);
}

#[test]
fn layout_sizes() {
    // Word counts of the records for the three scalar widths (docs/raytrace-firmware.md).
    assert_eq!(layout::obj::header(1), 9);
    assert_eq!(layout::sphere::words(1), 8);
    assert_eq!(layout::sphere::words(2), 13);
    assert_eq!(layout::cone::words(1), 18);
    assert_eq!(layout::polygon::words(1, 4), 9 + 4 + 2 + 8);
    assert_eq!(layout::patch::words(1), 31);
    assert_eq!(layout::composite::words(1, 4), 13);
    assert_eq!(layout::view::words(1), 17);
    assert_eq!(layout::scene::words(1), 16);
    assert_eq!(layout::surface::words(2), 16);
}
