//! Traversal over several hierarchies, and pixel independence from blocks.

mod common;

use c40::memmap::{Addr, LOCAL_SRAM_BASE};
use c40::Scalar;
use common::*;
use ppds_raytrace::*;

/// A scene split over three "node" arenas by x (objects near a boundary go to both
/// sides, as the thesis's object partitioning does), the third one then copied to
/// another address as a remote node's memory would be; plus one hierarchy over all.
struct Split {
    m: Flat,
    scene: Scene,
    union: Hierarchy,
    parts: Vec<Hierarchy>,
}

fn split<S: Scalar>(n: usize, seed: u64, w: u32, h: u32) -> Split {
    let ts = random_scene(n, seed);
    let mut m = Flat::new(LOCAL_SRAM_BASE, 1 << 19);
    let mut top = m.arena();
    let scene = store_scene::<S>(&mut m, &mut top, &ts, w, h);
    let region = 1 << 16;
    let base0 = top.base() + top.used();
    let mut arenas: Vec<Arena> = (0..5)
        .map(|k| Arena::new(base0 + k * region, region))
        .collect();
    let centre_x = |s: &TShape| match s {
        TShape::Sphere(c, _) => c[0],
        TShape::Cone(b, _, a, _) => (b[0] + a[0]) / 2.0,
        TShape::Poly(v) => v.iter().map(|p| p[0]).sum::<f64>() / v.len() as f64,
        TShape::Patch(p, _) => (p[0][0] + p[1][0] + p[2][0]) / 3.0,
    };
    let mut lists: Vec<Vec<Addr>> = vec![vec![]; 4];
    for (i, (s, sh)) in ts.objects.iter().enumerate() {
        let id = i as u32 + 1;
        let x = centre_x(sh);
        let mut homes = vec![];
        if x < -2.0 {
            homes.push(0);
        }
        if (-3.0..3.0).contains(&x) {
            homes.push(1);
        }
        if x >= 2.0 {
            homes.push(2);
        }
        homes.push(3); // the union
        for k in homes {
            let a = store_shape::<S>(&mut m, &mut arenas[k], id, *s, sh).unwrap();
            lists[k].push(a);
        }
    }
    let mut hs = vec![];
    for k in 0..4 {
        hs.push(build_from_slice::<S, _>(&mut m, &mut arenas[k], &lists[k]).unwrap());
    }
    // Node 2's permanent memory "sent" to arena 4's place; the original wiped.
    let used = arenas[2].used() as usize;
    let from = (arenas[2].base() - m.base) as usize;
    let to = (arenas[4].base() - m.base) as usize;
    let words = m.mem[from..from + used].to_vec();
    m.mem[to..to + used].copy_from_slice(&words);
    m.mem[from..from + used].fill(0xDEAD_BEEF);
    let moved = hs[2].relocated(arenas[4].base());
    Split {
        m,
        scene,
        union: hs[3],
        parts: vec![hs[0], hs[1], moved],
    }
}

fn key<S: Scalar>(h: Option<Hit<S>>) -> Option<(u64, u32)> {
    h.map(|h| (h.t.to_f64().to_bits(), h.id))
}

fn nearest_across_hierarchies_is_the_union_answer<S: Scalar>() {
    let mut sp = split::<S>(120, 11, 40, 30);
    let hs_union = [sp.union];
    let parts = sp.parts.clone();
    let reversed: Vec<Hierarchy> = parts.iter().rev().copied().collect();
    let mut rng = Rng(5);
    let opts = Options::default();
    let mut tu = Tracer::<S>::new(&mut sp.m, &sp.scene, &hs_union, opts).unwrap();
    let mut tp = Tracer::<S>::new(&mut sp.m, &sp.scene, &parts, opts).unwrap();
    let mut tr = Tracer::<S>::new(&mut sp.m, &sp.scene, &reversed, opts).unwrap();
    let mut hits = 0;
    for i in 0..3000 {
        let ray = if i % 2 == 0 {
            tu.primary_ray(rng.below(40) as u32, rng.below(30) as u32)
        } else {
            let o = [
                rng.uniform(-9.0, 9.0),
                rng.uniform(-7.0, 7.0),
                rng.uniform(-6.0, 6.0),
            ];
            let d = [
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            ];
            Ray {
                origin: v::<S>(o),
                dir: v::<S>(d).normalize(),
            }
        };
        let a = key(tu.nearest(&mut sp.m, &ray).unwrap());
        let b = key(tp.nearest(&mut sp.m, &ray).unwrap());
        let c = key(tr.nearest(&mut sp.m, &ray).unwrap());
        assert_eq!(a, b, "{} ray {i}", S::NAME);
        assert_eq!(a, c, "{} ray {i} (hierarchies reversed)", S::NAME);
        hits += a.is_some() as u32;
        let dist = S::from_f64(rng.uniform(0.5, 20.0));
        let oa = tu.occluded(&mut sp.m, &ray, dist).unwrap().is_some();
        let ob = tp.occluded(&mut sp.m, &ray, dist).unwrap().is_some();
        assert_eq!(oa, ob, "{} shadow ray {i}", S::NAME);
    }
    assert!(hits > 800, "{hits}");
    // Whole images: identical words.
    let out = LOCAL_SRAM_BASE + (1 << 19) - 4096;
    let (iu, _) = render::<S>(&mut sp.m, &sp.scene, &hs_union, opts, out);
    let (ip, sp_stats) = render::<S>(&mut sp.m, &sp.scene, &parts, opts, out);
    assert_eq!(iu, ip);
    assert_eq!(sp_stats.remote_searches, 0);
    // The thesis's shortcut: differs where a remote object is nearer than a local hit.
    let short = Options {
        search: Search::LocalFirst,
        ..opts
    };
    let (is, st) = render::<S>(&mut sp.m, &sp.scene, &parts, short, out);
    let differ = iu.iter().zip(&is).filter(|(a, b)| a != b).count();
    assert!(st.remote_searches > 0);
    assert!(
        differ > 0,
        "the shortcut should cost something on this scene"
    );
    // With one hierarchy the shortcut is the full search.
    let (i1, _) = render::<S>(&mut sp.m, &sp.scene, &hs_union, short, out);
    assert_eq!(i1, iu);
}

fn block_independence<S: Scalar>() {
    let ts = random_scene(60, 21);
    let (w, h) = (37, 23);
    let mut m = Flat::new(LOCAL_SRAM_BASE, 1 << 17);
    let (l, hier) = load::<S>(&mut m, &ts, w, h);
    let hs = [hier];
    let out = out_addr(&m);
    let (full, stats_on) = render::<S>(&mut m, &l.scene, &hs, Options::default(), out);
    // No shadow cache: same image, no cache hits.
    let off = Options {
        shadow_cache: false,
        ..Options::default()
    };
    let (nocache, stats_off) = render::<S>(&mut m, &l.scene, &hs, off, out);
    assert_eq!(
        full, nocache,
        "the shadow cache changes cost, not the image"
    );
    assert!(stats_on.shadow_cache_hits > 0);
    assert_eq!(stats_off.shadow_cache_hits, 0);
    assert_eq!(stats_on.shadow_rays, stats_off.shadow_rays);
    eprintln!(
        "{}: shadow cache on: {:?}\n      off: {:?}",
        S::NAME,
        stats_on,
        stats_off
    );
    assert!(
        stats_on.slab_tests < stats_off.slab_tests,
        "a cache hit skips a search"
    );
    // Random tilings, traced in a random order, each block into its own buffer.
    for seed in 0..4u64 {
        let mut rng = Rng(seed);
        let mut blocks = vec![];
        let mut y = 0;
        while y < h {
            let bh = (1 + rng.below(9) as u32).min(h - y);
            let mut x = 0;
            while x < w {
                let bw = (1 + rng.below(13) as u32).min(w - x);
                blocks.push(Block {
                    x0: x,
                    y0: y,
                    x1: x + bw,
                    y1: y + bh,
                });
                x += bw;
            }
            y += bh;
        }
        for i in (1..blocks.len()).rev() {
            blocks.swap(i, rng.below(i as u64 + 1) as usize);
        }
        let mut img = vec![u32::MAX; (w * h) as usize];
        let mut t = Tracer::<S>::new(&mut m, &l.scene, &hs, Options::default()).unwrap();
        for b in &blocks {
            t.trace_block(&mut m, *b, out, &mut NoObserver).unwrap();
            let words = m.words(out, b.pixels() as usize);
            let bw = b.x1 - b.x0;
            for (k, word) in words.iter().enumerate() {
                let (x, y) = (b.x0 + k as u32 % bw, b.y0 + k as u32 / bw);
                img[(y * w + x) as usize] = *word;
            }
        }
        assert_eq!(img, full, "{} tiling {seed}", S::NAME);
    }
    // Errors: a block outside the image.
    let mut t = Tracer::<S>::new(&mut m, &l.scene, &hs, Options::default()).unwrap();
    let bad = Block {
        x0: 0,
        y0: 0,
        x1: w + 1,
        y1: 1,
    };
    assert!(matches!(
        t.trace_block(&mut m, bad, out, &mut NoObserver),
        Err(Error::BadBlock { .. })
    ));
    let empty = Block {
        x0: 3,
        y0: 3,
        x1: 3,
        y1: 7,
    };
    t.trace_block(&mut m, empty, out, &mut NoObserver).unwrap();
}

macro_rules! for_scalars {
    ($($name:ident),*) => {
        mod f64_ { $( #[test] fn $name() { super::$name::<f64>(); } )* }
        mod f32_ { $( #[test] fn $name() { super::$name::<f32>(); } )* }
        mod c40_ { use c40::F40; $( #[test] fn $name() { super::$name::<F40>(); } )* }
    };
}

for_scalars!(
    nearest_across_hierarchies_is_the_union_answer,
    block_independence
);
