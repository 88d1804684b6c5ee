//! Cost accounting: the documented sequences, the charges against the statistics, the
//! metered C40 scalar, and corrupt data that must never panic.

mod common;

use c40::cost::Overhead;
use c40::memmap::LOCAL_SRAM_BASE;
use c40::{Meter, Metered, Scalar, F40};
use common::*;
use ppds_raytrace::*;
use std::cell::Cell;

#[test]
fn cost_model_page_matches_the_table() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/cost-model.md");
    let text = std::fs::read_to_string(path).unwrap();
    let mut sections = std::collections::HashMap::new();
    let mut current: Option<(String, u32, u32, Option<u32>)> = None;
    let mut finish = |c: Option<(String, u32, u32, Option<u32>)>| {
        if let Some((name, claimed, sum, total)) = c {
            assert_eq!(total, Some(claimed), "{name}: table total vs heading");
            assert_eq!(sum, claimed, "{name}: rows add up to the total");
            sections.insert(name, claimed);
        }
    };
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("### `") {
            finish(current.take());
            let (name, tail) = rest.split_once('`').unwrap();
            let n: u32 = tail
                .trim_start_matches(" — ")
                .trim_end_matches(" cycles")
                .parse()
                .unwrap();
            current = Some((name.to_string(), n, 0, None));
        } else if line.starts_with("## ") {
            finish(current.take());
        } else if let Some(c) = current.as_mut() {
            if let Some(rest) = line.strip_prefix("| **total** | **") {
                let v = rest.split("**").next().unwrap();
                c.3 = Some(v.parse().unwrap());
            } else if line.starts_with("| `") {
                let cols: Vec<&str> = line.split(" | ").collect();
                c.2 += cols[1].trim().parse::<u32>().unwrap();
            }
        }
    }
    finish(current.take());
    for o in Overhead::ALL {
        let name = format!("{o:?}");
        assert_eq!(
            sections.get(&name),
            Some(&o.cycles()),
            "docs/cost-model.md section for {name}"
        );
    }
}

#[test]
fn charges_match_the_statistics() {
    let ts = random_scene(80, 9);
    let mut m = Flat::new(LOCAL_SRAM_BASE, 1 << 17);
    let (l, h) = load::<F40>(&mut m, &ts, 32, 24);
    let before: Vec<u64> = m.charges.clone();
    let out = out_addr(&m);
    let (_, s) = render::<F40>(&mut m, &l.scene, &[h], Options::default(), out);
    let n = |o: Overhead| {
        let i = Overhead::ALL.iter().position(|&x| x == o).unwrap();
        m.charges[i] - before[i]
    };
    assert_eq!(n(Overhead::RtPixel), s.pixels);
    assert_eq!(n(Overhead::RtTrace), s.rays);
    assert_eq!(n(Overhead::RtIntersect), s.searches);
    assert_eq!(n(Overhead::RtSlabTest), s.slab_tests);
    assert!(n(Overhead::RtSlabAxis) <= 3 * s.slab_tests);
    assert_eq!(n(Overhead::RtPqInsert), s.pq_pushes);
    assert_eq!(n(Overhead::RtBvVisit), s.bv_visits);
    assert_eq!(n(Overhead::RtPrimTest), s.primitive_tests);
    assert_eq!(n(Overhead::RtShadowRay), s.shadow_rays);
    assert_eq!(
        n(Overhead::RtShadowSearch),
        s.shadow_rays - s.shadow_cache_hits
    );
    assert_eq!(
        n(Overhead::RtSecondary),
        s.reflected_rays + s.refracted_rays
    );
    assert!(n(Overhead::RtPqDelete) <= s.pq_pushes);
    assert_eq!(s.searches, s.rays + s.shadow_rays - s.shadow_cache_hits);
    println!("{s:?}");
    println!("cycles per pixel: {}", m.cycles / s.pixels);
}

std::thread_local! {
    static CYCLES: Cell<u64> = const { Cell::new(0) };
}

#[derive(Clone, Copy, Debug, Default)]
struct TestMeter;
impl Meter for TestMeter {
    fn charge(c: u32) {
        CYCLES.with(|x| x.set(x.get() + c as u64));
    }
}

#[test]
fn metered_c40_computes_the_same_image_and_charges_arithmetic() {
    type C40 = Metered<F40, TestMeter>;
    let ts = random_scene(40, 4);
    let mut m = Flat::new(LOCAL_SRAM_BASE, 1 << 17);
    let (l, h) = load::<F40>(&mut m, &ts, 24, 18);
    let out = out_addr(&m);
    let (plain, _) = render::<F40>(&mut m, &l.scene, &[h], Options::default(), out);
    let mut m2 = Flat::new(LOCAL_SRAM_BASE, 1 << 17);
    CYCLES.with(|c| c.set(0));
    let (l2, h2) = load::<C40>(&mut m2, &ts, 24, 18);
    let build = CYCLES.with(|c| c.get());
    assert!(build > 0, "the build's arithmetic is charged");
    let (metered, s) = render::<C40>(&mut m2, &l2.scene, &[h2], Options::default(), out);
    let arith = CYCLES.with(|c| c.get()) - build;
    assert_eq!(plain, metered);
    println!(
        "arithmetic: {} cycles/pixel; memory and overhead: {} cycles/pixel",
        arith / s.pixels,
        m2.cycles / s.pixels
    );
    assert!(arith > 100 * s.pixels);
}

/// Corrupt words anywhere in the scene's memory: tracing returns Ok or an error, never
/// panics, and terminates.
fn corruption<S: Scalar>() {
    let ts = random_scene(30, 8);
    for seed in 0..60u64 {
        let mut m = Flat::new(LOCAL_SRAM_BASE, 1 << 16);
        let (l, h) = load::<S>(&mut m, &ts, 8, 6);
        let mut r = Rng(seed);
        let used = (l.arena.base() + l.arena.used() - m.base) as u64;
        for _ in 0..1 + r.below(20) {
            let i = r.below(used) as usize;
            m.mem[i] = match r.below(4) {
                0 => r.next_u64() as u32,
                1 => m.mem[i] ^ (1 << r.below(32)),
                2 => 0xFFFF_FFFF,
                _ => 0,
            };
        }
        m.lenient = true;
        let out = out_addr(&m);
        let block = Block {
            x0: 0,
            y0: 0,
            x1: 8,
            y1: 6,
        };
        let _ = Scene::open::<S, _>(&mut m, l.scene.addr).and_then(|scene| {
            trace_block::<S, _, _>(
                &mut m,
                &scene,
                &[h],
                block,
                out,
                Options::default(),
                &mut NoObserver,
            )
        });
        let _ = check::<S, _>(&mut m, &h, |_, _| {});
    }
}

#[test]
fn corrupt_memory_never_panics_f64() {
    corruption::<f64>();
}
#[test]
fn corrupt_memory_never_panics_f32() {
    corruption::<f32>();
}
#[test]
fn corrupt_memory_never_panics_c40() {
    corruption::<F40>();
}

#[test]
fn scene_setup_errors() {
    let mut m = Flat::local();
    let mut a = m.arena();
    let scene = Scene::create::<F40, _>(&mut m, &mut a, 2, 1, MAX_LEVEL).unwrap();
    let z = Vec3::<F40>::zero();
    assert!(matches!(
        scene.set_light(&mut m, 2, z),
        Err(Error::BadIndex { what: "light", .. })
    ));
    let cam = Camera {
        from: z,
        at: z,
        up: Vec3::from_f64(0.0, 1.0, 0.0),
        angle: F40::from_f64(30.0),
    };
    assert!(scene.set_view(&mut m, &cam, 10, 10).is_err());
    let cam = Camera {
        at: Vec3::from_f64(0.0, 1.0, 0.0),
        ..cam
    };
    assert!(
        scene.set_view(&mut m, &cam, 10, 10).is_err(),
        "up parallel to the view"
    );
    // No view yet: tracing is refused.
    assert!(matches!(
        Tracer::<F40>::new(&mut m, &scene, &[], Options::default()),
        Err(Error::NoView)
    ));
    assert!(matches!(
        Scene::open::<f64, _>(&mut m, scene.addr),
        Err(Error::NotAScene { .. })
    ));
    assert_eq!(Scene::open::<F40, _>(&mut m, scene.addr).unwrap(), scene);
    let mut tiny = Arena::new(m.base, 10);
    assert!(matches!(
        Scene::create::<F40, _>(&mut m, &mut tiny, 1, 1, MAX_LEVEL),
        Err(Error::OutOfMemory(_))
    ));
    assert_eq!(
        a.used() as u64,
        scene_words(2, 1, MAX_LEVEL, 1),
        "scene_words is what create allocates"
    );
}

#[test]
fn a_surface_index_out_of_range_is_an_error() {
    let mut ts = random_scene(5, 1);
    ts.objects[0].0 = 7;
    for o in ts.objects.iter_mut() {
        o.0 = 7;
    }
    let mut m = Flat::local();
    let (l, h) = load::<f64>(&mut m, &ts, 8, 8);
    let out = out_addr(&m);
    let r = trace_block::<f64, _, _>(
        &mut m,
        &l.scene,
        &[h],
        Block {
            x0: 0,
            y0: 0,
            x1: 8,
            y1: 8,
        },
        out,
        Options::default(),
        &mut NoObserver,
    );
    assert!(
        matches!(
            r,
            Err(Error::BadIndex {
                what: "surface",
                ..
            })
        ),
        "{r:?}"
    );
}
