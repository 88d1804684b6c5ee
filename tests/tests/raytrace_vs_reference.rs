//! The firmware ray tracer (`ppds-raytrace`) against the host's reference renderer
//! (`ppds_host::reference`), on the project's scenes, with `f64` and the C40's own
//! arithmetic (`c40::F40`: 40-bit registers, single-precision memory), both metered as
//! the emulator meters them.
//!
//! Both renderers implement `docs/ray-tracer.md` independently; this measures how
//! closely they agree (PSNR of the 8-bit images, grey and RGB) and asserts bounds that
//! were measured (see `F64_MIN_DB`, `C40_MIN_DB`). It also measures the thesis's
//! `Trace_a_ray` shortcut on a partitioned scene, and shows that SPD balls at size
//! factor 4 needs more than one node's memory.
//!
//! Run with `--nocapture` to see the figures, the emulated cycles and the host time.

use c40::cost::Overhead;
use c40::memmap::{Addr, LOCAL_SRAM_BASE};
use c40::{Meter, Metered, Scalar, F40};
use ppds_host::image::{Image, PixelFormat as HostFormat};
use ppds_host::reference;
use ppds_host::scene::{Scene as HostScene, Shape as HostShape};
use ppds_raytrace as rt;
use rt::{Arena, Block, Hierarchy, NoObserver, Options, PixelFormat, Search, Vec3};
use std::time::Instant;

const W: u32 = 64;
const H: u32 = 48;

std::thread_local! {
    static ARITH: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Charges the C40 arithmetic to a per-thread counter (as `c40_sim::SimMeter` charges
/// it to the running node).
#[derive(Clone, Copy, Debug, Default)]
struct ArithMeter;

impl Meter for ArithMeter {
    fn charge(cycles: u32) {
        ARITH.with(|a| a.set(a.get() + cycles as u64));
    }
}

fn arith() -> u64 {
    ARITH.with(|a| a.get())
}

/// The C40 as the emulator runs it: bit-exact 40-bit arithmetic, every operation
/// charged.
type C40 = Metered<F40, ArithMeter>;

/// `f64` arithmetic charged as if the C40 did it (the number-format comparison).
type F64 = Metered<f64, ArithMeter>;

/// IEEE single precision in registers and memory, charged as the C40.
type F32 = Metered<f32, ArithMeter>;

/// Emulated cycles of a render.
#[derive(Clone, Copy, Debug, Default)]
struct Cycles {
    /// Arithmetic, charged by the scalar type.
    arith: u64,
    /// Memory accesses and control overhead, charged by the machine.
    other: u64,
}

/// A node's memory as a flat word array, counting cycles (1 per access plus the
/// overhead entries; `c40::testing`). Accesses outside it fail the test.
type Flat = c40::testing::FlatMachine;

fn v<S: Scalar>(p: [f64; 3]) -> Vec3<S> {
    Vec3::from_f64(p[0], p[1], p[2])
}

/// The adapter: the host scene as firmware records. The scene record goes first, then
/// the objects of each hierarchy in their own arena (so each is position independent).
/// `parts` lists, per hierarchy, the ids of its objects (an object may be in several).
struct Loaded {
    m: Flat,
    scene: rt::Scene,
    hierarchies: Vec<Hierarchy>,
    out: Addr,
    w: u32,
    h: u32,
}

fn shape_size(s: &HostShape) -> rt::ShapeSize {
    match s {
        HostShape::Sphere { .. } => rt::ShapeSize::Sphere,
        HostShape::Cone { .. } => rt::ShapeSize::Cone,
        HostShape::Polygon { vertices } => rt::ShapeSize::Polygon {
            vertices: vertices.len() as u32,
        },
        HostShape::Patch { .. } => rt::ShapeSize::Patch,
    }
}

fn load<S: Scalar>(hs: &HostScene, parts: &[Vec<u32>], words: usize, w: u32, h: u32) -> Loaded {
    let mut m = Flat::new(LOCAL_SRAM_BASE, words);
    let mut arena = Arena::new(LOCAL_SRAM_BASE, words as u32);
    let nl = hs.lights.len() as u32;
    let ns = hs.surfaces.len() as u32;
    let scene = rt::Scene::create::<S, _>(&mut m, &mut arena, nl, ns, rt::MAX_LEVEL).unwrap();
    let cam = &hs.camera;
    scene
        .set_view(
            &mut m,
            &rt::Camera {
                from: v::<S>(cam.from.to_array()),
                at: v::<S>(cam.at.to_array()),
                up: v::<S>(cam.up.to_array()),
                angle: S::from_f64(cam.angle),
            },
            w,
            h,
        )
        .unwrap();
    scene.set_background(&mut m, v::<S>(hs.background.to_array()));
    for (i, l) in hs.lights.iter().enumerate() {
        scene
            .set_light(&mut m, i as u32, v::<S>(l.position.to_array()))
            .unwrap();
    }
    for (i, s) in hs.surfaces.iter().enumerate() {
        let surf = rt::Surface {
            color: v::<S>(s.color.to_array()),
            kd: S::from_f64(s.kd),
            ks: S::from_f64(s.ks),
            shine: S::from_f64(s.shine),
            kt: S::from_f64(s.kt),
            ior: S::from_f64(s.ior),
        };
        scene.set_surface(&mut m, i as u32, &surf).unwrap();
    }
    let out = arena.alloc(w * h).unwrap();
    let mut hierarchies = vec![];
    for ids in parts {
        // The PC side's check before sending: does this node's share fit?
        let objects: Vec<_> = ids.iter().map(|&id| hs.object(id).unwrap()).collect();
        let fp = rt::footprint(
            objects.iter().map(|o| shape_size(&o.shape)),
            S::WORDS as u32,
        );
        assert!(fp.peak() <= arena.available() as u64, "{fp:?} does not fit");
        let mut part = Arena::new(arena.base() + arena.used(), fp.peak() as u32);
        arena.alloc(fp.permanent() as u32).unwrap();
        let mut addrs = vec![];
        for o in objects {
            let (id, surface) = (o.id, o.surface as u32);
            let addr = match &o.shape {
                HostShape::Sphere { center, radius } => rt::store_sphere(
                    &mut m,
                    &mut part,
                    id,
                    surface,
                    v::<S>(center.to_array()),
                    S::from_f64(*radius),
                ),
                HostShape::Cone {
                    base,
                    base_radius,
                    apex,
                    apex_radius,
                } => rt::store_cone(
                    &mut m,
                    &mut part,
                    id,
                    surface,
                    v::<S>(base.to_array()),
                    S::from_f64(*base_radius),
                    v::<S>(apex.to_array()),
                    S::from_f64(*apex_radius),
                ),
                HostShape::Polygon { vertices } => {
                    let vs: Vec<Vec3<S>> = vertices.iter().map(|p| v::<S>(p.to_array())).collect();
                    let shape = rt::Shape::Polygon { vertices: &vs };
                    rt::store_object(&mut m, &mut part, id, surface, &shape)
                }
                HostShape::Patch { vertices, normals } => rt::store_patch(
                    &mut m,
                    &mut part,
                    id,
                    surface,
                    vertices.map(|p| v::<S>(p.to_array())),
                    normals.map(|p| v::<S>(p.to_array())),
                ),
            }
            .unwrap();
            addrs.push(addr);
        }
        let h = rt::build_from_slice::<S, _>(&mut m, &mut part, &addrs).unwrap();
        assert_eq!(part.used() as u64, fp.permanent(), "footprint is exact");
        hierarchies.push(h);
    }
    Loaded {
        m,
        scene,
        hierarchies,
        out,
        w,
        h,
    }
}

fn parse(name: &str) -> HostScene {
    let path = format!("{}/../scenes/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    ppds_host::nff::parse_str(&text, name).unwrap().scene
}

fn all_ids(hs: &HostScene) -> Vec<Vec<u32>> {
    vec![hs.objects.iter().map(|o| o.id).collect()]
}

/// Renders blocks (each traced with the hierarchies in the order given for it) into an
/// image; returns the image, the emulated cycles and the host time.
fn render<S: Scalar>(
    l: &mut Loaded,
    format: PixelFormat,
    search: Search,
    blocks: &[(Block, Vec<Hierarchy>)],
) -> (Image, rt::Stats, Cycles, f64) {
    let opts = Options {
        search,
        format,
        shadow_cache: true,
    };
    let (w, h) = (l.w, l.h);
    let mut words = vec![0u32; (w * h) as usize];
    let mut stats = rt::Stats::default();
    let c0 = l.m.cycles;
    let a0 = arith();
    let t0 = Instant::now();
    for (b, hs) in blocks {
        let s =
            rt::trace_block::<S, _, _>(&mut l.m, &l.scene, hs, *b, l.out, opts, &mut NoObserver)
                .unwrap();
        stats.add(&s);
        let bw = b.x1 - b.x0;
        for k in 0..b.pixels() as u32 {
            let (x, y) = (b.x0 + k % bw, b.y0 + k / bw);
            words[(y * w + x) as usize] = l.m.mem[(l.out - l.m.base + k) as usize];
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    let hf = match format {
        PixelFormat::Grey => HostFormat::Grey,
        PixelFormat::Rgb => HostFormat::Rgb,
    };
    let img = Image::from_words(hf, w, h, &words).unwrap();
    let cycles = Cycles {
        other: l.m.cycles - c0,
        arith: arith() - a0,
    };
    (img, stats, cycles, secs)
}

fn whole(l: &Loaded) -> Vec<(Block, Vec<Hierarchy>)> {
    vec![(
        Block {
            x0: 0,
            y0: 0,
            x1: l.w,
            y1: l.h,
        },
        l.hierarchies.clone(),
    )]
}

/// Renders `hs` at `w`×`h` in grey and RGB with the firmware and the reference, prints
/// the comparison and the costs, and returns the two PSNRs.
fn compare<S: Scalar>(name: &str, hs: &HostScene, w: u32, h: u32, words: usize) -> [f64; 2] {
    let t0 = Instant::now();
    let refs = [
        reference::render(hs, w, h, &reference::Options::default()),
        reference::render(
            hs,
            w,
            h,
            &reference::Options {
                format: HostFormat::Rgb,
                ..reference::Options::default()
            },
        ),
    ];
    let ref_secs = t0.elapsed().as_secs_f64() / 2.0;
    let mut psnr = [0.0; 2];
    for (k, format) in [PixelFormat::Grey, PixelFormat::Rgb]
        .into_iter()
        .enumerate()
    {
        let mut l = load::<S>(hs, &all_ids(hs), words, w, h);
        let blocks = whole(&l);
        let (img, stats, cycles, secs) = render::<S>(&mut l, format, Search::Nearest, &blocks);
        let cmp = img.compare(&refs[k]).unwrap();
        println!(
            "{name} {w}×{h} {} {format:?}: {cmp}; host {secs:.3} s (reference {ref_secs:.3} s); \
             emulated {} cycles = {:.1} ms at 40 ns ({} arithmetic, {} memory and control); \
             {} rays, {} shadow rays, {} slab tests, {} primitive tests, max queue {}",
            S::NAME,
            cycles.arith + cycles.other,
            (cycles.arith + cycles.other) as f64 * 40e-6,
            cycles.arith,
            cycles.other,
            stats.rays,
            stats.shadow_rays,
            stats.slab_tests,
            stats.primitive_tests,
            stats.max_queue,
        );
        if k == 0 {
            let mut by: Vec<(u64, Overhead)> = Overhead::ALL
                .iter()
                .map(|&o| (l.m.overhead_cycles(o), o))
                .filter(|&(c, _)| c > 0)
                .collect();
            by.sort_by(|a, b| b.0.cmp(&a.0));
            let top: Vec<String> = by
                .iter()
                .take(8)
                .map(|(c, o)| format!("{} {:.1}%", o.name(), 100.0 * *c as f64 / l.m.cycles as f64))
                .collect();
            println!(
                "    (whole run incl. set-up: {} cycles; memory accesses {:.1}%; {})",
                l.m.cycles,
                100.0 * l.m.accesses as f64 / l.m.cycles as f64,
                top.join(", ")
            );
        }
        psnr[k] = cmp.psnr;
    }
    psnr
}

/// Bounds, measured (run with `--nocapture`; `docs/raytrace-firmware.md` has the
/// figures): with `f64` the firmware computes the reference's bits (both images
/// identical, PSNR ∞); with the C40's arithmetic thesis-20 is identical and balls-2
/// has one pixel off by one level (83 dB grey, 88 dB RGB). The asserted bounds leave a
/// margin for a few pixels flipping across a rounding boundary after unrelated changes
/// (one pixel off by 45 levels at 64×48 is 52 dB), and stay above the project's 40 dB
/// target.
const F64_MIN_DB: f64 = 60.0;
const C40_MIN_DB: f64 = 50.0;

fn check(name: &str, psnr: [f64; 2], min: f64) {
    for (p, f) in psnr.iter().zip(["grey", "RGB"]) {
        assert!(*p >= min, "{name} {f}: PSNR {p:.2} dB below {min} dB");
    }
}

#[test]
fn thesis_20_f64() {
    let hs = parse("thesis-20.nff");
    check(
        "thesis-20 f64",
        compare::<F64>("thesis-20", &hs, W, H, 0x1_0000),
        F64_MIN_DB,
    );
}

#[test]
fn thesis_20_c40() {
    let hs = parse("thesis-20.nff");
    check(
        "thesis-20 c40",
        compare::<C40>("thesis-20", &hs, W, H, 0x1_0000),
        C40_MIN_DB,
    );
}

#[test]
fn balls_2_f64() {
    let hs = parse("balls-2.nff");
    check(
        "balls-2 f64",
        compare::<F64>("balls-2", &hs, W, H, 0x1_0000),
        F64_MIN_DB,
    );
}

#[test]
fn balls_2_c40() {
    let hs = parse("balls-2.nff");
    check(
        "balls-2 c40",
        compare::<C40>("balls-2", &hs, W, H, 0x1_0000),
        C40_MIN_DB,
    );
}

/// IEEE single precision everywhere, without the C40's 40-bit registers: measured for
/// the number-format comparison. The sphere test's `b² − a·(V·V − r²)` cancels about
/// 3600 against 3600 at thesis-20's distances; in 24-bit registers that leaves errors of
/// the order of 1e-3 in grazing hits' `t`, more than ε = 1e-4, and hit points shadow
/// themselves (shadow acne). Measured: thesis-20 27.2 dB grey (26.7 RGB), balls-2
/// (nearer) 53.7 dB; the bounds only catch a regression.
#[test]
fn f32_for_comparison() {
    for (name, min) in [("thesis-20", 24.0), ("balls-2", 40.0)] {
        let hs = parse(&format!("{name}.nff"));
        check(name, compare::<F32>(name, &hs, W, H, 0x1_0000), min);
    }
}

/// SPD balls at size factor 4 (7382 objects) does not fit one node's 64K words with the
/// C40's single-precision records (issue 5); in a larger flat memory it renders, and
/// the queue stays far below its capacity.
#[test]
fn balls_4_needs_more_than_one_node_and_renders_in_a_larger_memory() {
    let hs = ppds_host::spd::balls(4).unwrap();
    let fp = rt::footprint(hs.objects.iter().map(|o| shape_size(&o.shape)), 1);
    let scene = rt::scene_words(hs.lights.len() as u32, hs.surfaces.len() as u32, 5, 1);
    println!(
        "balls-4: {} objects, {} object words + {} hierarchy words + {} build scratch \
         + {} scene words, against 65536 words of local SRAM",
        fp.objects, fp.object_words, fp.hierarchy_words, fp.build_scratch_words, scene
    );
    assert!(fp.permanent() + scene > 65_536);
    let psnr = compare::<C40>("balls-4", &hs, 32, 24, 0x4_0000);
    check("balls-4 c40", psnr, C40_MIN_DB);
}

/// The thesis's object partitioning and its `Trace_a_ray` shortcut, measured: four
/// "node spaces" (quadrants of the scene by the sign of the object's centre in the two
/// image-plane axes, objects overlapping a boundary in both), four nodes each tracing a
/// quarter of the image with its own space first. The true nearest search gives the
/// single-hierarchy image exactly; the shortcut's error is reported.
fn partitioned<S: Scalar>(name: &str) -> (f64, f64) {
    let hs = parse(name);
    let cam = &hs.camera;
    let d = (cam.at - cam.from).normalize();
    let r = d.cross(cam.up).normalize();
    let u = r.cross(d);
    let mut parts = vec![vec![]; 4];
    for o in &hs.objects {
        let b = o.bounds();
        let (lo_r, hi_r) = ((b.min - cam.at).dot(r), (b.max - cam.at).dot(r));
        let (lo_u, hi_u) = ((b.min - cam.at).dot(u), (b.max - cam.at).dot(u));
        for (k, part) in parts.iter_mut().enumerate() {
            let right = k % 2 == 1;
            let top = k / 2 == 0;
            let in_r = if right {
                hi_r.max(lo_r) >= 0.0
            } else {
                lo_r.min(hi_r) <= 0.0
            };
            let in_u = if top {
                hi_u.max(lo_u) >= 0.0
            } else {
                lo_u.min(hi_u) <= 0.0
            };
            if in_r && in_u {
                part.push(o.id);
            }
        }
    }
    let mut single = load::<S>(&hs, &all_ids(&hs), 0x1_0000, W, H);
    let b = whole(&single);
    let (truth, _, _, _) = render::<S>(&mut single, PixelFormat::Grey, Search::Nearest, &b);
    let mut l = load::<S>(&hs, &parts, 0x2_0000, W, H);
    let quarter = |k: u32| Block {
        x0: (k % 2) * W / 2,
        y0: (k / 2) * H / 2,
        x1: (k % 2 + 1) * W / 2,
        y1: (k / 2 + 1) * H / 2,
    };
    let blocks: Vec<(Block, Vec<Hierarchy>)> = (0..4u32)
        .map(|k| {
            let mut order = vec![l.hierarchies[k as usize]];
            order.extend(
                (0..4)
                    .filter(|&j| j != k as usize)
                    .map(|j| l.hierarchies[j]),
            );
            (quarter(k), order)
        })
        .collect();
    let (full, _, _, _) = render::<S>(&mut l, PixelFormat::Grey, Search::Nearest, &blocks);
    assert_eq!(
        full.compare(&truth).unwrap().differing,
        0,
        "true nearest over 4 spaces"
    );
    let (short, st, _, _) = render::<S>(&mut l, PixelFormat::Grey, Search::LocalFirst, &blocks);
    let cmp = short.compare(&truth).unwrap();
    let reference = reference::render(&hs, W, H, &reference::Options::default());
    let vs_ref = short.compare(&reference).unwrap();
    println!(
        "{name} {} partitioned into {:?} objects: shortcut vs true nearest: {cmp}; \
         vs reference: {vs_ref}; {} remote searches",
        S::NAME,
        parts.iter().map(Vec::len).collect::<Vec<_>>(),
        st.remote_searches
    );
    (cmp.psnr, vs_ref.psnr)
}

#[test]
fn partitioned_shortcut_error_balls_2() {
    let (p, _) = partitioned::<F40>("balls-2.nff");
    // Measured, not a target: the shortcut loses reflections of remote spheres.
    assert!(p.is_finite(), "on balls-2 the shortcut changes some pixels");
}

#[test]
fn partitioned_shortcut_error_thesis_20() {
    let _ = partitioned::<F40>("thesis-20.nff");
}

/// The run report's ray-tracer counts (`work`: the workers' `note::RAYS`, `SHADOW_RAYS`,
/// `SLAB_TESTS`, `PRIMITIVE_TESTS` annotations) are the tracer's own: one emulated
/// worker tracing thesis-20 frame 1 builds the same hierarchy over the same objects as
/// this harness's single-hierarchy render and counts the same rays and tests — and
/// charges the same cycles for them.
#[test]
fn the_run_reports_the_tracers_counts() {
    let hs = parse("thesis-20.nff");
    let mut l = load::<C40>(&hs, &all_ids(&hs), 0x1_0000, W, H);
    let b = whole(&l);
    let (_, st, cycles, _) = render::<C40>(&mut l, PixelFormat::Grey, Search::Nearest, &b);
    let opts = ppds_host::run::RunOptions {
        scene: Some(format!("{}/../scenes/thesis-20.nff", env!("CARGO_MANIFEST_DIR")).into()),
        workers: Some(1),
        frames: Some(1),
        size: Some((W, H)),
        ..ppds_host::run::RunOptions::default()
    };
    let s = ppds_host::run::run(&opts).unwrap_or_else(|e| panic!("{e}"));
    let w = &s.report.frames[0].nodes[1];
    assert_eq!(w.pixels, (W * H) as u64);
    assert_eq!(
        (
            w.work.rays,
            w.work.shadow_rays,
            w.work.slab_tests,
            w.work.primitive_tests
        ),
        (st.rays, st.shadow_rays, st.slab_tests, st.primitive_tests),
        "the report's counts against the tracer's (rays, shadow rays, slab tests, primitive tests)"
    );
    assert!(
        st.slab_tests > st.rays,
        "a ray meets more than one bounding volume"
    );
    // And the worker charges what the tracer's own block loop charges for the same
    // pixels (`RtPixel` per pixel included: the worker charged only a loop iteration
    // until 2026-12-15, 4.5 % below this bound), plus loading the scene and building its
    // hierarchy (0.8 % more, measured).
    let traced = cycles.arith + cycles.other;
    let compute = s.report.totals.nodes[1].compute;
    assert!(
        compute >= traced && (compute as f64) < 1.03 * traced as f64,
        "the worker's compute {compute} cycles against {traced} for tracing the block"
    );
}
