//! The page-granular virtual memory (`docs/raytrace-firmware.md`, "Virtual memory";
//! `ppds_raytrace::pager`, `ppds_node::Worker::with_pages`) against the thesis's
//! whole-memory one (§4.4.2).
//!
//! * A pixel's value does not depend on which worker traced it nor on which pages were
//!   cached: balls-3 on the PPDS with pages (the default budget, and the smallest budget
//!   the scene allows, which needs many small pages) is
//!   bit-identical to whole memories and to one worker.
//! * The run's choice: whole memories unless a whole remote memory cannot fit a cache
//!   (balls-4 on the PPDS), what `--vm` forces, the budget's bounds.
//! * A page request the owner cannot serve is an error value naming what and where
//!   (the node turns it into a fault), never a panic.
//! * balls-4 renders on the PPDS (32×24; pages are evicted all along, pages of two
//!   budgets give the same pixels, a search needing more pages than the cache holds is
//!   a clean fault), within the project's PSNR bound of the reference renderer; 64×48 for the record with
//!   `cargo test --release -p ppds-integration --test vm_pages -- --ignored --nocapture`.
//!
//! Run with `--nocapture` to see the figures.

use c40::memmap::Addr;
use c40::{Machine, F40};
use c40_sim::topology;
use ppds_host::image::Image;
use ppds_host::pc::motion::{Motion, MotionScript};
use ppds_host::reference;
use ppds_host::run::{self, RunError, RunOptions, RunSummary, ScalarKind, Vm};
use ppds_raytrace::pager::{self, build_page, min_budget, stand_in, ROOT};
use ppds_raytrace::{build_from_slice, store_sphere, Arena, Error, Kind, Vec3};
use std::path::PathBuf;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenes")
        .join(name)
}

/// SPD balls at `size_factor`, written by the generator (`ppds_host::spd`) once.
fn balls_file(size_factor: u32) -> PathBuf {
    if size_factor == 2 {
        return scene_path("balls-2.nff");
    }
    let p = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("balls-{size_factor}.nff"));
    let text = ppds_host::spd::balls_nff(size_factor).unwrap();
    if std::fs::read_to_string(&p).ok().as_deref() != Some(text.as_str()) {
        std::fs::write(&p, text).unwrap();
    }
    p
}

fn render(
    scene: PathBuf,
    workers: u32,
    size: (u32, u32),
    vm: Option<Vm>,
    page_words: Option<u32>,
) -> RunSummary {
    let opts = RunOptions {
        scene: Some(scene),
        workers: Some(workers),
        frames: Some(1),
        size: Some(size),
        scalar: ScalarKind::C40,
        keep_frames: true,
        vm,
        page_words,
        ..RunOptions::default()
    };
    match run::run(&opts) {
        Ok(s) => s,
        Err(e) => panic!("{workers} workers, {vm:?} {page_words:?}: {e}"),
    }
}

/// (page requests, page words, memory requests, retraced) over the workers.
fn vm_figures(s: &RunSummary) -> (u64, u64, u64, u64) {
    let n = &s.report.totals.nodes;
    (
        n.iter().map(|n| n.page_requests).sum(),
        n.iter().map(|n| n.page_words).sum(),
        n.iter().map(|n| n.reqmem).sum(),
        n.iter().map(|n| n.retraced).sum(),
    )
}

#[test]
fn balls_3_with_pages_is_bit_identical_to_whole_memories_and_to_one_worker() {
    const SIZE: (u32, u32) = (32, 24);
    let scene = balls_file(3);
    let t0 = std::time::Instant::now();
    let one = render(scene.clone(), 1, SIZE, None, None);
    let whole = render(scene.clone(), 3, SIZE, Some(Vm::Whole), None);
    let pages = render(scene.clone(), 3, SIZE, Some(Vm::Pages), None);
    let parsed = ppds_host::nff::read_file(&scene).unwrap().scene;
    let least = min_budget(1, 23);
    assert!(parsed.objects.iter().all(|o| matches!(
        o.shape,
        ppds_host::scene::Shape::Sphere { .. } | ppds_host::scene::Shape::Polygon { .. }
    )));
    let tiny = render(scene.clone(), 3, SIZE, Some(Vm::Pages), Some(least));
    let wall = t0.elapsed().as_secs_f64();
    let frame = |s: &RunSummary| -> Image { s.frames[0].image.clone() };
    let reference = frame(&one);
    for (name, s) in [
        ("whole memories", &whole),
        ("pages", &pages),
        ("smallest pages", &tiny),
    ] {
        assert_eq!(
            s.report.totals.pixels_received,
            Some((SIZE.0 * SIZE.1) as u64)
        );
        assert!(
            frame(s) == reference,
            "balls-3, 3 workers with {name}: the frame differs from one worker's"
        );
    }
    let (pr, pw, rm, rt) = vm_figures(&whole);
    assert_eq!((pr, pw), (0, 0), "whole memories ask for no page");
    assert!(rm > 0, "the 3-worker run needs remote memories");
    let (pr1, pw1, rm1, rt1) = vm_figures(&pages);
    assert_eq!(rm1, 0, "pages ask for no whole memory");
    assert!(pr1 > 0 && pw1 > 0);
    let (pr2, pw2, _, rt2) = vm_figures(&tiny);
    assert!(pr2 > pr1, "smaller pages, more of them");
    assert_eq!(pages.report.run.vm, "pages");
    assert_eq!(pages.report.run.page_words, Some(run::DEFAULT_PAGE_WORDS));
    eprintln!(
        "balls-3 {}x{}: 1 worker {:.1} ms; 3 workers whole {:.1} ms ({rm} memories, {} words, {rt} retraced), pages of {} {:.1} ms ({pr1} pages, {pw1} words, {rt1} retraced), pages of {least} {:.1} ms ({pr2} pages, {pw2} words, {rt2} retraced); wall {wall:.1} s",
        SIZE.0,
        SIZE.1,
        one.report.frames[0].seconds * 1e3,
        whole.report.frames[0].seconds * 1e3,
        whole
            .report
            .totals
            .nodes
            .iter()
            .map(|n| n.memory_in_words)
            .sum::<u64>(),
        run::DEFAULT_PAGE_WORDS,
        pages.report.frames[0].seconds * 1e3,
        tiny.report.frames[0].seconds * 1e3,
    );
}

#[test]
fn the_run_picks_whole_memories_unless_one_cannot_fit_a_cache() {
    let ppds = topology::ppds();
    let opts = RunOptions::default();
    // balls-2: every memory fits every cache: the thesis's whole memories.
    let b2 = ppds_host::nff::read_file(&scene_path("balls-2.nff"))
        .unwrap()
        .scene;
    let plan = run::plan_vm::<F40>(&b2, &ppds, &opts).unwrap();
    assert_eq!((plan.vm, plan.page_words), (Vm::Whole, 0));
    // balls-4 (balanced split): a worker's memory is larger than the others' caches.
    let b4 = ppds_host::spd::balls(4).unwrap();
    let plan = run::plan_vm::<F40>(&b4, &ppds, &opts).unwrap();
    assert_eq!(plan.vm, Vm::Pages, "{}", plan.reason);
    assert_eq!(plan.page_words, run::DEFAULT_PAGE_WORDS);
    assert!(plan.reason.contains("cache"), "{}", plan.reason);
    let needs = run::worker_memory_vm::<F40>(
        &b4,
        &ppds,
        &run::partition::<F40>(&b4, &ppds),
        plan.page_words,
    );
    for n in &needs {
        assert!(n.fits, "node {} with pages: {n:?}", n.node);
        assert!(n.cache_words > 4 * plan.page_words as u64, "{n:?}");
        eprintln!(
            "balls-4 on the PPDS with pages: node {} holds {} objects, permanent {} words, page buffer {}, cache {} words",
            n.node, n.objects, n.permanent_words, n.page_buffer_words, n.cache_words
        );
    }
    eprintln!("balls-4: {}", plan.describe());
    // balls-4 on 8 workers (a 3×3 grid): each memory fits a cache, all of them do not.
    let grid = run::topology_for_workers(8).unwrap();
    let plan8 = run::plan_vm::<F40>(&b4, &grid, &opts).unwrap();
    assert_eq!(plan8.vm, Vm::Pages, "{}", plan8.reason);
    assert!(plan8.reason.contains("at once"), "{}", plan8.reason);
    eprintln!("balls-4 on 8 workers: {}", plan8.describe());
    // Forced either way.
    let whole = RunOptions {
        vm: Some(Vm::Whole),
        ..RunOptions::default()
    };
    assert_eq!(
        run::plan_vm::<F40>(&b4, &ppds, &whole).unwrap().vm,
        Vm::Whole
    );
    let pages = RunOptions {
        vm: Some(Vm::Pages),
        page_words: Some(300),
        ..RunOptions::default()
    };
    let p = run::plan_vm::<F40>(&b2, &ppds, &pages).unwrap();
    assert_eq!((p.vm, p.page_words), (Vm::Pages, 300));
    // The budget's bounds, and pages with coherence.
    let least = min_budget(1, 23);
    for (bad, what) in [
        (least - 1, "a composite with four"),
        (pager::MAX_PAGE_WORDS + 1, "at most"),
    ] {
        let o = RunOptions {
            vm: Some(Vm::Pages),
            page_words: Some(bad),
            ..RunOptions::default()
        };
        match run::plan_vm::<F40>(&b2, &ppds, &o) {
            Err(RunError::Options(e)) => assert!(e.contains(what), "{e}"),
            other => panic!("--page-words {bad}: {other:?}"),
        }
    }
    // A budget for a run that chooses whole memories would be silently unused.
    let unused = RunOptions {
        page_words: Some(300),
        ..RunOptions::default()
    };
    match run::plan_vm::<F40>(&b2, &ppds, &unused) {
        Err(RunError::Options(e)) => assert!(e.contains("add --vm pages"), "{e}"),
        other => panic!("--page-words with whole memories: {other:?}"),
    }
    let coh = RunOptions {
        vm: Some(Vm::Pages),
        coherence: true,
        ..RunOptions::default()
    };
    assert!(matches!(
        run::plan_vm::<F40>(&b2, &ppds, &coh),
        Err(RunError::Options(_))
    ));
}

/// A node's memory as a flat word array (no time, `c40::testing`): enough for the page
/// builder.
type Flat = c40::testing::FlatMachine;

/// 200 spheres on a line in an arena at `BASE`, their hierarchy, and room for a page.
const BASE: Addr = 0x1000;
const OUT: Addr = 0x9000;

fn owner_memory() -> (Flat, ppds_raytrace::Hierarchy, u32) {
    let mut m = Flat::new(BASE, 0x10000);
    let mut arena = Arena::new(BASE, 0x6000);
    let mut objs = Vec::new();
    for i in 0..200u32 {
        let c = Vec3 {
            x: F40::from_f64(i as f64 * 1.5),
            y: F40::from_f64((i % 7) as f64),
            z: F40::from_f64(0.0),
        };
        objs.push(store_sphere(&mut m, &mut arena, i + 1, 0, c, F40::from_f64(0.5)).unwrap());
    }
    let h = build_from_slice::<F40, Flat>(&mut m, &mut arena, &objs).unwrap();
    let used = arena.used();
    (m, h, used)
}

/// Walks a page as the search would (from its root, page-relative links below their
/// parents); returns (records, stand-ins, the remote offsets the stand-ins name).
fn walk(m: &mut Flat, root: u32) -> (u32, u32, Vec<u32>) {
    use ppds_raytrace::layout::{composite, obj};
    let (mut records, mut stand_ins, mut remote) = (0, 0, Vec::new());
    let mut todo = vec![root];
    while let Some(off) = todo.pop() {
        records += 1;
        let a = OUT + off;
        match m.read(a + obj::KIND) {
            k if k == Kind::Composite as u32 => {
                for i in 0..m.read(a + obj::COUNT) {
                    let c = m.read(a + composite::child(1, i));
                    assert!(c < off, "child {c} not below its parent {off}");
                    todo.push(c);
                }
            }
            k if k == Kind::Remote as u32 => {
                stand_ins += 1;
                assert_eq!(m.read(a + stand_in::base(1)), 0, "not resident");
                remote.push(m.read(a + stand_in::remote(1)));
            }
            k => assert_eq!(k, Kind::Sphere as u32),
        }
    }
    (records, stand_ins, remote)
}

#[test]
fn pages_cover_the_hierarchy_within_their_budget_and_bad_requests_are_errors() {
    let (mut m, h, used) = owner_memory();
    // Every page within the budget, and following the stand-ins from the root reaches
    // every one of the 200 spheres exactly once.
    for budget in [min_budget(1, 8), 128, 512, 2048] {
        let mut todo = vec![ROOT];
        let mut spheres = 0;
        let mut pages = 0;
        while let Some(off) = todo.pop() {
            let page = build_page::<F40, Flat>(&mut m, &h, used, off, budget, 2, OUT).unwrap();
            assert!(page.words <= budget, "{budget}: {page:?}");
            let (records, stand_ins, remote) = walk(&mut m, page.root);
            assert_eq!((records, stand_ins), (page.records, page.stand_ins));
            spheres += count_spheres(&mut m, page.root);
            todo.extend(remote);
            pages += 1;
        }
        assert_eq!(spheres, 200, "budget {budget}");
        eprintln!("200 spheres, budget {budget}: {pages} pages");
    }
    // Bad requests: errors naming the offset, never a panic.
    let bad = |m: &mut Flat, off: u32, budget: u32| {
        build_page::<F40, Flat>(m, &h, used, off, budget, 2, OUT).unwrap_err()
    };
    assert!(matches!(
        bad(&mut m, used + 5, 512),
        Error::BadPageRequest { offset, what } if offset == used + 5 && what.contains("outside")
    ));
    // Offset 0 is the first sphere, not a composite.
    assert!(matches!(
        bad(&mut m, 0, 512),
        Error::BadPageRequest { what, .. } if what.contains("not a composite")
    ));
    assert!(matches!(
        bad(&mut m, ROOT, pager::MAX_PAGE_WORDS + 1),
        Error::BadPageRequest { .. }
    ));
    assert!(matches!(
        bad(&mut m, ROOT, 20),
        Error::PageTooSmall { budget: 20, .. }
    ));
    // Corrupt records: a child link above its parent, a bad child count.
    let root = BASE + h.root;
    let saved = m.read(root + ppds_raytrace::layout::composite::child(1, 0));
    m.write(
        root + ppds_raytrace::layout::composite::child(1, 0),
        h.root + 1,
    );
    assert!(matches!(
        bad(&mut m, ROOT, 512),
        Error::BadPageRequest { what, .. } if what.contains("below its parent")
    ));
    m.write(root + ppds_raytrace::layout::composite::child(1, 0), saved);
    let count = m.read(root + ppds_raytrace::layout::obj::COUNT);
    m.write(root + ppds_raytrace::layout::obj::COUNT, 9);
    assert!(matches!(
        bad(&mut m, ROOT, 512),
        Error::BadPageRequest { what, .. } if what.contains("child count")
    ));
    m.write(root + ppds_raytrace::layout::obj::COUNT, count);
    assert!(build_page::<F40, Flat>(&mut m, &h, used, ROOT, 512, 2, OUT).is_ok());
    // Random words in the owner's memory never panic the builder.
    let mut x = 0x1234_5678u32;
    for _ in 0..2000 {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        let a = BASE + x % used;
        let old = m.read(a);
        m.write(a, x.rotate_left(7) % 64);
        let _ = build_page::<F40, Flat>(&mut m, &h, used, ROOT, 512, 2, OUT);
        let _ = build_page::<F40, Flat>(&mut m, &h, used, x % (used + 10), 512, 2, OUT);
        m.write(a, old);
    }
}

fn count_spheres(m: &mut Flat, root: u32) -> usize {
    use ppds_raytrace::layout::{composite, obj};
    let mut n = 0;
    let mut todo = vec![root];
    while let Some(off) = todo.pop() {
        let a = OUT + off;
        match m.read(a + obj::KIND) {
            k if k == Kind::Composite as u32 => {
                for i in 0..m.read(a + obj::COUNT) {
                    todo.push(m.read(a + composite::child(1, i)));
                }
            }
            k if k == Kind::Sphere as u32 => n += 1,
            _ => {}
        }
    }
    n
}

/// balls-4 on the PPDS at `size`: the run picks pages, and the frame is within the
/// project's bound of the f64 reference renderer.
fn balls_4_on_the_ppds(size: (u32, u32)) {
    let scene = balls_file(4);
    let t0 = std::time::Instant::now();
    let s = render(scene.clone(), 3, size, None, None);
    let wall = t0.elapsed().as_secs_f64();
    assert_eq!(s.report.run.vm, "pages", "{}", s.report.run.vm_reason);
    let parsed = ppds_host::nff::read_file(&scene).unwrap().scene;
    let reference = reference::render(&parsed, size.0, size.1, &reference::Options::default());
    let c = s.frames[0].image.compare(&reference).unwrap();
    let (pr, pw, _, rt) = vm_figures(&s);
    eprintln!(
        "balls-4 {}x{} on the PPDS with pages: {:.3} s emulated, wall {wall:.1} s, {pr} pages ({pw} words), {rt} retraced, vs reference {} of {} pixels differ (max {}), PSNR {:.1} dB",
        size.0,
        size.1,
        s.report.frames[0].seconds,
        c.differing,
        c.pixels,
        c.max_diff,
        c.psnr
    );
    assert!(c.psnr >= 40.0, "PSNR {:.1} dB", c.psnr);
}

#[test]
fn balls_4_renders_on_the_ppds_with_pages() {
    balls_4_on_the_ppds((32, 24));
}

#[test]
fn balls_4_with_pages_of_two_budgets_gives_the_same_pixels_through_many_evictions() {
    // A PPDS worker's cache holds 11,294-11,902 words with balls-4 (29-30 slots of
    // 384-word pages, 85-90 of 128): every worker receives more page words than its
    // cache holds (each page takes a slot at least its size), so slots were reused —
    // pages evicted — and no pixel is traced again.
    const SIZE: (u32, u32) = (16, 12);
    const LARGEST_CACHE: u64 = 11_902;
    let scene = balls_file(4);
    let a = render(scene.clone(), 3, SIZE, Some(Vm::Pages), Some(128));
    let b = render(scene, 3, SIZE, Some(Vm::Pages), Some(384));
    let (pa, _, _, ra) = vm_figures(&a);
    let (pb, _, _, rb) = vm_figures(&b);
    assert_eq!(
        (ra, rb),
        (0, 0),
        "pixels traced again: evictions need no restart"
    );
    for (s, words) in [(&a, 128u64), (&b, 384)] {
        // A slot is the page budget plus its header: the most pages a cache holds.
        let most_resident = LARGEST_CACHE / (words + pager::slot::HEADER as u64);
        for n in s.report.totals.nodes.iter().filter(|n| n.pixels > 0) {
            assert!(
                n.page_words > LARGEST_CACHE,
                "a worker received {} page words: too few to have evicted",
                n.page_words
            );
            // The report's evictions (`note::PAGE_EVICT`): the cache starts empty, so
            // what was requested and not evicted is resident at the end, and no more
            // than the slots can be.
            assert!(
                n.page_evictions > 0 && n.page_evictions <= n.page_requests,
                "node {}: {} evictions for {} requests",
                n.node,
                n.page_evictions,
                n.page_requests
            );
            assert!(
                n.page_requests - n.page_evictions <= most_resident,
                "node {}: {} requested, {} evicted: more resident than {most_resident} slots",
                n.node,
                n.page_requests,
                n.page_evictions
            );
        }
    }
    assert!(pa > pb);
    assert!(
        a.frames[0].image == b.frames[0].image,
        "pages of 128 and 384 words give different pixels"
    );
    eprintln!("balls-4 {}x{}: pages of 128 words {pa} requests, of 384 {pb} requests, no pixel retraced: same frame", SIZE.0, SIZE.1);
}

#[test]
fn a_search_that_needs_more_pages_than_the_cache_holds_is_a_clean_fault() {
    // Pages in use by the search being traced are never evicted; with 1024-word pages
    // (10-11 slots) some search of balls-4 needs more, and the worker stops with the
    // fault naming it instead of evicting a page the search still holds.
    let opts = RunOptions {
        scene: Some(balls_file(4)),
        workers: Some(3),
        frames: Some(1),
        size: Some((16, 12)),
        scalar: ScalarKind::C40,
        vm: Some(Vm::Pages),
        page_words: Some(1024),
        ..RunOptions::default()
    };
    let err = run::run(&opts)
        .err()
        .expect("the run must fail")
        .to_string();
    assert!(
        err.contains("the cache cannot hold the pages one search needs"),
        "{err}"
    );
}

/// `PPDS_VM_SIZE=WxH` renders another size (the docs' larger figures).
#[test]
#[ignore = "the figures of docs/raytrace-firmware.md: a few seconds in a release build"]
fn balls_4_at_64x48_on_the_ppds_with_pages() {
    let size = std::env::var("PPDS_VM_SIZE")
        .ok()
        .and_then(|v| {
            let (w, h) = v.split_once('x')?;
            Some((w.parse().ok()?, h.parse().ok()?))
        })
        .unwrap_or((64, 48));
    balls_4_on_the_ppds(size);
}

#[test]
fn pages_stream_across_multi_hop_routes_and_give_the_ppds_frame_on_8_workers() {
    // balls-4 on 8 workers (a 3×3 grid, root in a corner): pages cross up to three
    // nodes in landing-buffer packets; the frame is the PPDS's.
    const SIZE: (u32, u32) = (16, 12);
    let scene = balls_file(4);
    let ppds = render(scene.clone(), 3, SIZE, Some(Vm::Pages), None);
    let grid = render(scene, 8, SIZE, None, None);
    assert_eq!(grid.report.run.vm, "pages", "{}", grid.report.run.vm_reason);
    let busy = grid
        .report
        .totals
        .nodes
        .iter()
        .filter(|n| n.pixels > 0)
        .count();
    assert!(busy >= 6, "only {busy} of 8 workers traced");
    assert!(
        ppds.frames[0].image == grid.frames[0].image,
        "8 workers with pages give another frame than the PPDS"
    );
    let (pr, pw, _, rt) = vm_figures(&grid);
    eprintln!(
        "balls-4 {}x{} on 8 workers: {:.3} s emulated, {pr} pages ({pw} words), {rt} retraced; the PPDS's frame",
        SIZE.0,
        SIZE.1,
        grid.report.frames[0].seconds
    );
}

#[test]
fn an_animation_with_pages_gives_the_frames_of_whole_memories() {
    // The caches are emptied between frames (the hierarchies are rebuilt); the page
    // buffer stays at the top of the permanent arena with the animation tables.
    let run3 = |vm| {
        let opts = RunOptions {
            scene: Some(scene_path("balls-2.nff")),
            frames: Some(3),
            size: Some((32, 24)),
            keep_frames: true,
            vm: Some(vm),
            ..RunOptions::default()
        };
        run::run(&opts).unwrap_or_else(|e| panic!("{vm}: {e}"))
    };
    let (w, p) = (run3(Vm::Whole), run3(Vm::Pages));
    assert_eq!(p.frames.len(), 3);
    for (a, b) in w.frames.iter().zip(&p.frames) {
        assert!(a.image == b.image, "frame {} differs", a.index);
    }
    assert!(vm_figures(&p).0 > 0);
}

/// The thesis firmware without the PC's check before the run, to see what the workers do
/// with what the check would refuse.
struct Unchecked(run::Thesis<F40>);

impl run::Firmware for Unchecked {
    type Wire = F40;
    fn add_node(
        &self,
        net: &mut c40_sim::Network,
        cfg: ppds_protocol::NetConfig,
        tiles: ppds_root::Tiles,
    ) {
        self.0.add_node(net, cfg, tiles)
    }
    fn add_functional_node(
        &self,
        net: &mut c40_sim::functional::FunctionalNetwork,
        cfg: ppds_protocol::NetConfig,
        tiles: ppds_root::Tiles,
    ) -> Result<(), RunError> {
        self.0.add_functional_node(net, cfg, tiles)
    }
    fn reserved_words(&self) -> (u32, u32) {
        self.0.reserved_words()
    }
    fn add_node_vm(
        &self,
        net: &mut c40_sim::Network,
        cfg: ppds_protocol::NetConfig,
        tiles: ppds_root::Tiles,
        vm: &run::VmPlan,
    ) {
        self.0.add_node_vm(net, cfg, tiles, vm)
    }
    fn add_functional_node_vm(
        &self,
        net: &mut c40_sim::functional::FunctionalNetwork,
        cfg: ppds_protocol::NetConfig,
        tiles: ppds_root::Tiles,
        vm: &run::VmPlan,
    ) -> Result<(), RunError> {
        self.0.add_functional_node_vm(net, cfg, tiles, vm)
    }
    fn plan_vm(
        &self,
        scene: &ppds_host::scene::Scene,
        topology: &c40_sim::topology::Topology,
        opts: &RunOptions,
    ) -> Result<run::VmPlan, RunError> {
        self.0.plan_vm(scene, topology, opts)
    }
    fn preflight_vm(
        &self,
        _: &ppds_host::scene::Scene,
        _: &c40_sim::topology::Topology,
        _: &run::VmPlan,
        _: run::Frames,
    ) -> Result<(), RunError> {
        Ok(())
    }
}

/// An animated worker keeps its animation tables and page buffer for good and builds its
/// hierarchy below them, so a share of balls-4 that fits one frame on the PPDS does not
/// fit an animation. The check before the run says so, naming the worker the firmware
/// itself stops on when the check is left out (found by running `ppds run balls-4.nff
/// --frames 2`, which failed at run time: "the worker's memory is full").
#[test]
fn an_animation_that_a_worker_cannot_hold_is_refused_before_the_run() {
    use run::Frames;
    let ppds = topology::ppds();
    let b4 = ppds_host::spd::balls(4).unwrap();
    let tiles = run::partition::<F40>(&b4, &ppds);
    let words = run::DEFAULT_PAGE_WORDS;
    let one = run::worker_memory_run::<F40>(&b4, &ppds, &tiles, words, Frames::One);
    assert!(one.iter().all(|n| n.fits && !n.animated), "{one:?}");
    let anim = Frames::Animated { coherence: false };
    let two = run::worker_memory_run::<F40>(&b4, &ppds, &tiles, words, anim);
    let short: Vec<usize> = two.iter().filter(|n| !n.fits).map(|n| n.node).collect();
    assert!(!short.is_empty(), "{two:?}");
    for n in &two {
        assert!(n.animated && n.animation_words > 0, "{n:?}");
        assert_eq!(n.fits, n.needed() <= n.available, "{n:?}");
    }
    // Twenty moving spheres: few enough for every worker's MOVEDATA table (a check of
    // its own, below), so that memory alone decides.
    let opts = RunOptions {
        scene: Some(balls_file(4)),
        frames: Some(2),
        size: Some((16, 12)),
        moving: Some(20),
        progress: false,
        ..RunOptions::default()
    };
    match run::run(&opts) {
        Err(RunError::Memory(e)) => {
            assert_eq!(e.node, short[0], "{e}");
            let text = e.to_string();
            assert!(text.contains("animation tables"), "{text}");
            assert!(text.contains("or render one frame"), "{text}");
        }
        other => panic!(
            "balls-4, 2 frames: {:?}",
            other.map(|s| s.report.frames.len())
        ),
    }
    // Without the check, the firmware runs out on that worker while it builds.
    match run::run_with(&opts, &Unchecked(run::Thesis::new())) {
        Err(e) => {
            let text = e.to_string();
            assert!(text.contains("the worker's memory is full"), "{text}");
            assert!(text.contains(&format!("node {}", short[0])), "{text}");
        }
        Ok(s) => panic!(
            "balls-4, 2 frames, unchecked: {} frames",
            s.report.frames.len()
        ),
    }
}

/// A worker takes at most `MAX_MOVED` (256) moved spheres a frame. balls-3 with every
/// sphere moving gives node 1 440 of them in frame 2, which stopped the run at run time
/// ("more moved objects in a frame than the worker's buffer", on node 1); the check
/// before the run says so, naming the worker. Fewer moving spheres run both frames.
#[test]
fn more_moved_spheres_than_a_worker_takes_are_refused_before_the_run() {
    let opts = |moving: Option<u32>| RunOptions {
        scene: Some(balls_file(3)),
        frames: Some(2),
        size: Some((16, 12)),
        moving,
        progress: false,
        ..RunOptions::default()
    };
    match run::run(&opts(None)) {
        Err(RunError::Options(e)) => {
            assert!(e.contains("node 1 holds 440"), "{e}");
            assert!(e.contains("MOVEDATA"), "{e}");
        }
        other => panic!(
            "balls-3, every sphere moving: {:?}",
            other.map(|s| s.report.frames.len())
        ),
    }
    let s = run::run(&opts(Some(50))).unwrap();
    assert_eq!(s.report.frames.len(), 2);
}

/// With coherence an animated worker halves its net table (1024 slots down to 256) until
/// the table and a rebuild fit what its arena has free once its objects are in. The
/// check before the run sizes the table by the same rule on the same free words, so the
/// largest scene it accepts on one worker (thesis-N, N found by the check's own figures)
/// fits only with a halved table, and runs. (Sized from the free words before the
/// objects, as at first, the check kept all 1024 slots there and refused it.)
#[test]
fn the_largest_coherent_animation_the_check_accepts_needs_a_halved_net_table_and_runs() {
    use ppds_node::layout::{anim_words, NET_SLOTS};
    use run::Frames;
    let one = run::topology_for_workers(1).unwrap();
    let anim = Frames::Animated { coherence: true };
    let need = |n: u32| {
        let scene = ppds_host::nff::parse_str(&ppds_host::sweep::scenes::thesis_n(n), "t.nff")
            .unwrap()
            .scene;
        let tiles = run::partition::<F40>(&scene, &one);
        run::worker_memory_run::<F40>(&scene, &one, &tiles, 0, anim).remove(0)
    };
    let full = anim_words(NET_SLOTS) as u64;
    // The largest N that fits, by halves.
    let (mut lo, mut hi) = (20u32, 8000u32);
    assert!(need(lo).fits, "{:?}", need(lo));
    assert!(!need(hi).fits, "{:?}", need(hi));
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if need(mid).fits {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let n = need(lo);
    eprintln!(
        "thesis-{lo} on one worker: {} objects, animation tables {} words ({full} with all slots), needs {} of {}",
        n.objects,
        n.animation_words,
        n.needed(),
        n.available
    );
    assert!(n.animation_words < full, "thesis-{lo}: {n:?}");
    assert!(
        n.needed() - n.animation_words + full > n.available,
        "thesis-{lo} would fit with every slot: {n:?}"
    );
    // Two coherent frames of thesis-`k` on one worker, one sphere moving.
    let two_frames = |k: u32| {
        let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("thesis-{k}.nff"));
        std::fs::write(&path, ppds_host::sweep::scenes::thesis_n(k)).unwrap();
        RunOptions {
            scene: Some(path),
            workers: Some(1),
            frames: Some(2),
            size: Some((16, 12)),
            coherence: true,
            moving: Some(1),
            progress: false,
            ..RunOptions::default()
        }
    };
    let s = run::run(&two_frames(lo))
        .unwrap_or_else(|e| panic!("thesis-{lo}, 2 coherent frames on one worker: {e}"));
    assert_eq!(s.report.frames.len(), 2);
    // One sphere more, which the check refuses: without the check the worker runs out.
    let more = two_frames(hi);
    assert!(matches!(run::run(&more), Err(RunError::Memory(_))));
    match run::run_with(&more, &Unchecked(run::Thesis::new())) {
        Err(e) => assert!(e.to_string().contains("the worker's memory is full"), "{e}"),
        Ok(_) => panic!("thesis-{hi} ran, though the check refuses it"),
    }
}

/// Messages of type `kind` over the run's links: (messages, words) by sender and
/// receiver (node ids of the PPDS; the card's link is left out).
fn flows(s: &RunSummary, kind: &str) -> [[(u64, u64); 4]; 4] {
    let node = |end: &str| {
        end.strip_prefix("node ")
            .and_then(|r| r.split(' ').next())
            .and_then(|n| n.parse::<usize>().ok())
    };
    let mut v = [[(0, 0); 4]; 4];
    for l in &s.report.totals.links {
        let (Some(a), Some(b)) = (node(&l.ends[0]), node(&l.ends[1])) else {
            continue;
        };
        for (from, to, msgs) in [(a, b, &l.messages_a_to_b), (b, a, &l.messages_b_to_a)] {
            for m in msgs.iter().filter(|m| m.kind == kind) {
                v[from][to].0 += m.messages;
                v[from][to].1 += m.words;
            }
        }
    }
    v
}

/// [`flows`] summed by receiver.
fn received(s: &RunSummary, kind: &str) -> Vec<(u64, u64)> {
    let f = flows(s, kind);
    (0..4)
        .map(|to| {
            (0..4).fold((0, 0), |(m, w), from| {
                (m + f[from][to].0, w + f[from][to].1)
            })
        })
        .collect()
}

/// Runs `opts` on the PPDS and checks that the PC's replay of who holds each moving
/// sphere (`run::animation_holders`, what the check before the run counts) gives, per
/// node, the MOVEDATA entries, XFER transfers and UPDATE pairs the emulated run sent
/// (summed over the run: a report frame ends when the PC has the frame, and the root
/// sends the next frame's MOVEDATA before that). Returns the run and the transfers.
fn replay_agrees(opts: &RunOptions, motion: &Motion) -> (RunSummary, u64) {
    use ppds_protocol::HEADER_WORDS;
    let s = run::run(opts).unwrap_or_else(|e| panic!("{:?}: {e}", opts.scene));
    let (scene, _, _) = run::load_scene(opts.scene.as_deref()).unwrap();
    let frames = opts.frames.unwrap();
    let h =
        run::animation_holders::<F40>(&scene, &topology::ppds(), motion, frames, opts.coherence)
            .unwrap();
    assert_eq!(h.len() as u32, frames - 1);
    let h_words = HEADER_WORDS as u64;
    let per = 1 + 3 * <F40 as c40::Scalar>::WORDS as u64; // id and centre
    let (md, xf, up) = (
        received(&s, "MOVEDATA"),
        received(&s, "XFER"),
        flows(&s, "UPDATE"),
    );
    let sum = |f: fn(&ppds_host::holders::FrameHolders, usize) -> u32, node: usize| -> u64 {
        h.iter().map(|fr| f(fr, node) as u64).sum()
    };
    for node in 1..4 {
        let entries = (md[node].1 - h_words * md[node].0) / per;
        assert_eq!(
            entries,
            sum(|f, n| f.moved[n], node),
            "node {node} MOVEDATA"
        );
        assert_eq!(
            xf[node].0,
            sum(|f, n| f.transfers_in[n], node),
            "node {node} XFER"
        );
    }
    // Each worker's UPDATEs to the root: a pair per sphere dropped or taken in.
    let mut pairs = 0;
    for node in 1..4 {
        let (m, w) = up[node][0];
        let p = (w - h_words * m) / 2;
        assert_eq!(
            p,
            sum(|f, n| f.dropped[n] + f.added[n], node),
            "node {node} UPDATE pairs (drops and takes)"
        );
        pairs += p;
    }
    let transfers = (1..4).map(|n| xf[n].0).sum();
    eprintln!(
        "{:?}: {} frames, MOVEDATA entries {:?}, transfers {transfers}, UPDATE pairs {pairs}",
        opts.scene
            .as_ref()
            .map(|p| p.file_name().unwrap().to_owned()),
        frames,
        (1..4)
            .map(|n| (md[n].1 - h_words * md[n].0) / per)
            .collect::<Vec<_>>()
    );
    (s, transfers)
}

/// thesis-20 at speed 5 over ten frames and balls-3 with 60 spheres at speed 2: the
/// PC's replay counts what the workers and the root do, frame by frame, so the check
/// before the run refuses exactly the animations whose tables would overflow.
#[test]
fn the_pcs_replay_of_who_holds_each_moving_sphere_counts_what_the_run_sends() {
    let thesis = RunOptions {
        frames: Some(10),
        size: Some((32, 24)),
        speed: 5.0,
        progress: false,
        ..RunOptions::default()
    };
    let balls = RunOptions {
        scene: Some(balls_file(3)),
        frames: Some(5),
        size: Some((16, 12)),
        moving: Some(60),
        speed: 2.0,
        progress: false,
        ..RunOptions::default()
    };
    for opts in [thesis, balls] {
        let motion = Motion::Random {
            seed: opts.seed,
            speed: opts.speed,
            moving: opts.moving,
        };
        let (_, transfers) = replay_agrees(&opts, &motion);
        assert!(transfers > 0, "{:?}: no sphere changed hands", opts.scene);
    }
    // 200 of balls-3's spheres at speed 1: 51 transfers into node 3 in frame 2 stopped
    // the run there ("XFER inbox full"); now refused before it, naming frame and node.
    let many = RunOptions {
        scene: Some(balls_file(3)),
        frames: Some(2),
        size: Some((16, 12)),
        moving: Some(200),
        progress: false,
        ..RunOptions::default()
    };
    match run::run(&many) {
        Err(RunError::Options(e)) => {
            assert!(e.contains("in frame 2, node 3 would receive 51"), "{e}");
            assert!(e.contains("XFER inbox"), "{e}");
        }
        other => panic!(
            "balls-3, 200 moving: {:?}",
            other.map(|s| s.report.frames.len())
        ),
    }
}

/// `n` spheres in one corner of the scene's bounds (x from 0 to 1.5 of a scene 10.5
/// wide: the equal split gives them all to two workers), the first 40 larger (0.25) and
/// moved by `shift` along x, the rest small (0.02), and one sphere far off.
fn corner_scene(n: usize, shift: f64) -> String {
    let mut t = String::from(
        "v\nfrom 5 3 20\nat 5 0 0\nup 0 1 0\nangle 40\nhither 1\nresolution 32 24\n\
         b 0.1 0.1 0.1\nl 5 10 10\nf 0.8 0.6 0.2 0.7 0.3 10 0 1\n",
    );
    let mut x = 12345u64;
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    for i in 0..n {
        let p = [1.5 * next(), 4.0 * next() - 2.0, 4.0 * next() - 2.0];
        let (dx, r) = if i < 40 { (shift, 0.25) } else { (0.0, 0.02) };
        t += &format!("s {:.3} {:.3} {:.3} {r}\n", p[0] + dx, p[1], p[2]);
    }
    t + "s 10 0 0 0.5\n"
}

/// A scene the equal split cannot hold (6000 small spheres in one corner of its bounds)
/// gets the balanced split, whose edges the root burns in. The workers decide where a
/// moved sphere goes by the same edges (`WorkerConfig::tiles`). Before they did, they
/// used the equal split's: node 3 dropped the moved spheres of its own tile, taking them
/// for node 2's, node 2 did not take them, and frame 2 lost them. Here 40 larger spheres
/// move by a script, those of node 2's tile into node 3's: the replay counts the
/// messages the run sends (with the equal split's edges node 3 got 0 of 9 transfers),
/// and frame 2 is the one-frame render of the moved scene (with those edges it was not).
#[test]
fn a_balanced_split_moves_spheres_by_its_own_edges() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let (path, moved) = (
        dir.join("corner-6000.nff"),
        dir.join("corner-6000-moved.nff"),
    );
    std::fs::write(&path, corner_scene(6000, 0.0)).unwrap();
    std::fs::write(&moved, corner_scene(6000, 3.0)).unwrap();
    let script = dir.join("corner-6000-motion.txt");
    let lines: String = (1..=40).map(|id| format!("2 {id} by 3 0 0\n")).collect();
    std::fs::write(&script, lines).unwrap();

    let (scene, _, _) = run::load_scene(Some(&path)).unwrap();
    let tiles = run::partition::<F40>(&scene, &topology::ppds());
    assert!(
        tiles.cuts.is_some(),
        "the corner scene should need the balanced split"
    );
    let opts = RunOptions {
        scene: Some(path),
        frames: Some(2),
        size: Some((32, 24)),
        motion: Some(script.clone()),
        keep_frames: true,
        progress: false,
        ..RunOptions::default()
    };
    let motion = Motion::Script(MotionScript::read_file(&script).unwrap());
    let (s, transfers) = replay_agrees(&opts, &motion);
    assert!(transfers > 0, "no sphere changed hands");
    let fresh = render(moved, 3, (32, 24), None, None);
    assert!(
        s.frames[1].image == fresh.frames[0].image,
        "frame 2 differs from a render of the moved scene"
    );
}

/// The split is chosen for the run's frames (`run::partition_run`): 5000 corner spheres
/// fit the equal split for one frame, but not with the animation tables an animation
/// keeps, while the balanced split holds them. Until 2026-12-15 the split was
/// chosen by one frame's fit, and the animation was refused ("the scene does not fit").
#[test]
fn an_animation_gets_the_balanced_split_when_the_equal_one_cannot_hold_its_tables() {
    use run::Frames;
    let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("corner-5000.nff");
    std::fs::write(&path, corner_scene(5000, 0.0)).unwrap();
    let (scene, _, _) = run::load_scene(Some(&path)).unwrap();
    let ppds = topology::ppds();
    let anim = Frames::Animated { coherence: false };
    assert!(run::partition::<F40>(&scene, &ppds).cuts.is_none());
    let plain = ppds_root::Tiles::for_network(4, 0);
    let equal = run::worker_memory_run::<F40>(&scene, &ppds, &plain, 0, anim);
    assert!(equal.iter().any(|n| !n.fits), "{equal:?}");
    let tiles = run::partition_run::<F40>(&scene, &ppds, anim);
    assert!(tiles.cuts.is_some());
    let opts = RunOptions {
        scene: Some(path),
        frames: Some(2),
        size: Some((16, 12)),
        moving: Some(2),
        progress: false,
        ..RunOptions::default()
    };
    let s = run::run(&opts).unwrap_or_else(|e| panic!("corner-5000, 2 frames: {e}"));
    assert_eq!(s.report.frames.len(), 2);
}

/// 32 spheres in node 2's tile (listed first, so that they can move) and `n3` small ones
/// in node 3's, on the equal split of the PPDS (two spheres mark the corners of the
/// bounds).
fn crowded_scene(n3: usize) -> String {
    let mut t = String::from(
        "v\nfrom 5 0 20\nat 5 0 0\nup 0 1 0\nangle 40\nhither 1\nresolution 16 12\n\
         b 0.1 0.1 0.1\nl 5 10 10\nf 0.8 0.6 0.2 0.7 0.3 10 0 1\n",
    );
    let mut x = 777u64;
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut sphere = |x0: f64, r: f64| {
        let p = [x0 + 3.0 * next(), -1.0 - 3.0 * next(), 4.0 * next() - 2.0];
        format!("s {:.3} {:.3} {:.3} {r}\n", p[0], p[1], p[2])
    };
    for _ in 0..32 {
        t += &sphere(1.0, 0.05);
    }
    for _ in 0..n3 {
        t += &sphere(6.0, 0.02);
    }
    t + "s 0.5 4.5 0 0.1\ns 9.5 -4.5 0 0.1\n"
}

/// The check of later frames' memory is exact at its boundary. Node 3 of the crowded
/// scene (2451 objects) fits an animation's first frame; a script moves `m` of node 2's
/// spheres into its space in frame 2, so it rebuilds over 2451 + `m` objects. The check
/// (`WorkerNeed::holding`) accepts 14, which run both frames; it refuses 15, naming
/// frame 2 and node 3, and without the check (`Unchecked`) the firmware stops there.
#[test]
fn the_check_of_later_frames_memory_is_exact_where_a_rebuild_stops_fitting() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join("crowded-2450.nff");
    std::fs::write(&path, crowded_scene(2450)).unwrap();
    let opts = |m: u32| {
        let script = dir.join(format!("crowded-2450-move-{m}.txt"));
        let lines: String = (1..=m).map(|id| format!("2 {id} by 5 0 0\n")).collect();
        std::fs::write(&script, lines).unwrap();
        RunOptions {
            scene: Some(path.clone()),
            frames: Some(2),
            size: Some((16, 12)),
            motion: Some(script),
            vm: Some(Vm::Whole),
            progress: false,
            ..RunOptions::default()
        }
    };
    let s = run::run(&opts(14)).unwrap_or_else(|e| panic!("14 spheres in: {e}"));
    assert_eq!(s.report.frames.len(), 2);
    let s = run::run_with(&opts(14), &Unchecked(run::Thesis::new())).unwrap();
    assert_eq!(s.report.frames.len(), 2);
    match run::run(&opts(15)) {
        Err(RunError::Memory(e)) => {
            assert_eq!(e.node, 3, "{e}");
            assert_eq!(e.objects, 2466, "{e}");
            assert!(
                e.detail
                    .starts_with("in frame 2, when it holds 2466 objects"),
                "{e}"
            );
        }
        other => panic!("15 spheres in: {:?}", other.map(|s| s.report.frames.len())),
    }
    match run::run_with(&opts(15), &Unchecked(run::Thesis::new())) {
        Err(e) => {
            let text = e.to_string();
            assert!(text.contains("after 1 of 2 frames: node 3"), "{text}");
            assert!(text.contains("the worker's memory is full"), "{text}");
            eprintln!("15 spheres in, unchecked: {text}");
        }
        Ok(s) => panic!("15 spheres in, unchecked: {} frames", s.report.frames.len()),
    }
}
