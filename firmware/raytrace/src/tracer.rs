//! Tracing: the priority-queue search over several hierarchies, MTV's shading, and the
//! pixel loop.
//!
//! # Search (MTV `intersec.c`, `Intersect`)
//! Per ray: `num[i]` = origin component, `den[i] = 1/(1e-33 + D_i)` for the three axis
//! slabs. Each root is tested against the ray (`CheckAndEnqueue`): per slab the entry
//! and exit distances, clipped to the running interval that starts as
//! `(−FLT_MAX, maxdist)`; a volume is rejected when the interval is empty or ends
//! before ε, else queued keyed by its entry distance. Then pop the nearest entry; stop
//! when its key exceeds the best hit's `t` ("the nifty priority-queue search as
//! suggested by Kajiya"); a composite queues its children; a primitive is intersected
//! and kept if nearer — or as near with a lower object id, so that the answer does not
//! depend on the order of the hierarchies (`docs/ray-tracer.md`).
//!
//! All hierarchies go into one queue, so the search finds the true nearest hit across
//! a node's own objects and its cached copies of remote memories. [`Search::LocalFirst`]
//! reproduces the thesis's shortcut instead (`Trace_a_ray`, Appendix B: remote spaces
//! are searched only when the local one gives no hit).
//!
//! A remote space that is not in memory is a stand-in record ([`Kind::Remote`]); the
//! search hands it to a [`Pager`]: the thesis's whole-memory
//! virtual memory stops the search ([`Error::NeedSpace`]: the node fetches the memory
//! and traces the pixel again), the page-granular one fetches the page it stands for
//! and the search goes on in it (`crate::pager`).
//!
//! Shadow rays search every hierarchy and stop at the first object hit with
//! `ε < t < dist` (MTV's `Shadow` ran the nearest-hit search with `maxdist = dist`;
//! the answer, blocked or not, is the same).

use crate::bvh::Hierarchy;
use crate::error::Error;
use crate::layout::{self, at, composite, obj, Kind, Surface, View, BUNCHING_FACTOR, NSLABS};
use crate::objects::MAX;
use crate::pager::{NoPager, Pager};
use crate::pq::{Heap, Item};
use crate::prim;
use crate::scene::{Scene, Settings};
use crate::vec::{same, Ray, Vec3};
use c40::cost::Overhead;
use c40::memmap::Addr;
use c40::{rts, Machine, Scalar};

/// How the nearest hit is searched across several hierarchies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Search {
    /// The true nearest hit across all hierarchies (ties: lower object id).
    #[default]
    Nearest,
    /// The thesis's shortcut: search the first hierarchy (the node's own objects); only
    /// if it gives no hit, search the others. Faster, and wrong where a remote object is
    /// nearer than a local hit.
    LocalFirst,
}

/// What a pixel word holds (`docs/ray-tracer.md`, "Pixels").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum PixelFormat {
    /// `(77·r + 150·g + 29·b + 128) >> 8` on the 8-bit channels, as the thesis sent it.
    #[default]
    Grey,
    /// `r | g << 8 | b << 16`.
    Rgb,
}

/// Settings of a trace that are not part of the scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Options {
    /// Search across hierarchies.
    pub search: Search,
    /// Output format.
    pub format: PixelFormat,
    /// MTV's shadow cache: test the last blocker of each (light, level) first. It
    /// changes the cost, never the image.
    pub shadow_cache: bool,
}

impl Default for Options {
    /// True nearest hit, grey pixels, shadow cache on.
    fn default() -> Self {
        Options {
            search: Search::Nearest,
            format: PixelFormat::Grey,
            shadow_cache: true,
        }
    }
}

/// MTV's statistics counters (`data.c`), and a few of this port's.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Stats {
    /// Pixels traced.
    pub pixels: u64,
    /// Rays traced below the depth limit: eye, reflected and refracted (`nRays`).
    pub rays: u64,
    /// Shadow rays (`nShadows`).
    pub shadow_rays: u64,
    /// Shadow rays answered by the cached blocker (`nShadowCacheHits`).
    pub shadow_cache_hits: u64,
    /// Reflected rays (`nReflected`).
    pub reflected_rays: u64,
    /// Transmitted rays (`nRefracted`; total internal reflection spawns none).
    pub refracted_rays: u64,
    /// Bounding-volume slab tests (`nChecked`).
    pub slab_tests: u64,
    /// Priority-queue insertions (`totalQueues`, `nEnqueued`).
    pub pq_pushes: u64,
    /// Searches started, each with a queue reset (`totalQueueResets`).
    pub searches: u64,
    /// Largest queue size (`maxQueueSize`).
    pub max_queue: u64,
    /// Composites taken from the queue.
    pub bv_visits: u64,
    /// Primitive intersection tests.
    pub primitive_tests: u64,
    /// [`Search::LocalFirst`] searches that went on to the other hierarchies.
    pub remote_searches: u64,
}

impl Stats {
    /// Adds `other` (the maximum for `max_queue`).
    pub fn add(&mut self, other: &Stats) {
        self.pixels += other.pixels;
        self.rays += other.rays;
        self.shadow_rays += other.shadow_rays;
        self.shadow_cache_hits += other.shadow_cache_hits;
        self.reflected_rays += other.reflected_rays;
        self.refracted_rays += other.refracted_rays;
        self.slab_tests += other.slab_tests;
        self.pq_pushes += other.pq_pushes;
        self.searches += other.searches;
        self.max_queue = self.max_queue.max(other.max_queue);
        self.bv_visits += other.bv_visits;
        self.primitive_tests += other.primitive_tests;
        self.remote_searches += other.remote_searches;
    }
}

/// How one object's colour reached another.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Path {
    /// Along a mirror-reflected ray.
    Reflection,
    /// Along a transmitted (refracted) ray.
    Refraction,
}

/// Called while shading, for the coherence code to build shadow and illumination nets
/// (thesis §1.3, §5.2.2; issue 6). Every method does nothing by default. Object ids are
/// the scene's 1-based ids; lights are 0-based indices into the light table.
pub trait Observer<S> {
    /// Pixel `(x, y)` is about to be traced.
    fn pixel(&mut self, _x: u32, _y: u32) {}
    /// A ray at recursion `level` (0 = eye ray) hit `object`.
    fn hit(&mut self, _level: u32, _object: u32) {}
    /// `blocker` shadows `object` from `light`: the shadow ray from a point of `object`
    /// to the light was blocked by it (one blocker per shadow ray: the cached one if it
    /// still blocks, else the first the search found).
    fn shadowed(&mut self, _object: u32, _light: u32, _blocker: u32) {}
    /// `source`'s colour reached `object` along `path`, weighted by `weight` (the
    /// secondary ray's weight, `ks·w` or `kt·w`): the ray spawned at `object` hit
    /// `source`.
    fn reached(&mut self, _object: u32, _source: u32, _path: Path, _weight: S) {}
    /// [`Observer::shadowed`] with the address of the blocker's record, which tells in
    /// which memory (a node's own, or a cached copy of another node's) it was found.
    /// The tracer calls this one; by default it calls [`Observer::shadowed`].
    fn shadowed_at(&mut self, object: u32, light: u32, blocker: u32, _blocker_addr: Addr) {
        self.shadowed(object, light, blocker)
    }
    /// [`Observer::reached`] with the address of the source's record (see
    /// [`Observer::shadowed_at`]). The tracer calls this one; by default it calls
    /// [`Observer::reached`].
    fn reached_at(&mut self, object: u32, source: u32, _source_addr: Addr, path: Path, weight: S) {
        self.reached(object, source, path, weight)
    }
}

/// An observer that ignores everything.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoObserver;

impl<S> Observer<S> for NoObserver {}

/// A rectangle of pixels `[x0, x1) × [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Block {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// One past the last column.
    pub x1: u32,
    /// One past the last row.
    pub y1: u32,
}

impl Block {
    /// Pixels in the block (0 when empty or inverted).
    pub const fn pixels(&self) -> u64 {
        self.x1.saturating_sub(self.x0) as u64 * self.y1.saturating_sub(self.y0) as u64
    }
}

/// The nearest (or a blocking) hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit<S> {
    /// Distance along the ray.
    pub t: S,
    /// Address of the primitive's record.
    pub addr: Addr,
    /// Its object id.
    pub id: u32,
    /// Its kind word.
    pub kind: u32,
}

/// An object hit: its id and the address of its record.
type HitId = (u32, Addr);

/// A ray tracer over one scene and a list of hierarchies, with its per-ray scratch.
pub struct Tracer<'h, S: Scalar> {
    scene: Scene,
    view: View<S>,
    settings: Settings<S>,
    hierarchies: &'h [Hierarchy],
    opts: Options,
    heap: Heap<S>,
    stats: Stats,
}

/// `if`: charge the branch that tests `cond`, and pass it on.
#[inline(always)]
fn test<M: Machine>(m: &mut M, cond: bool) -> bool {
    m.charge(Overhead::Branch);
    cond
}

impl<'h, S: Scalar> Tracer<'h, S> {
    /// Loads the scene's view and settings (into host locals, as `Raytrace()` keeps its
    /// camera in locals) for tracing against `hierarchies`: the node's own first, then
    /// any cached remote memories.
    pub fn new<M: Machine>(
        m: &mut M,
        scene: &Scene,
        hierarchies: &'h [Hierarchy],
        opts: Options,
    ) -> Result<Self, Error> {
        if !scene.has_view(m) {
            return Err(Error::NoView);
        }
        let view = View::load(m, scene.view);
        if view.width == 0 || view.height == 0 {
            return Err(Error::NoView);
        }
        Ok(Tracer {
            scene: *scene,
            view,
            settings: Settings::load(m, scene),
            hierarchies,
            opts,
            heap: Heap::new(),
            stats: Stats::default(),
        })
    }

    /// Statistics since creation (or the last [`Tracer::take_stats`]).
    pub fn stats(&self) -> Stats {
        let mut s = self.stats;
        s.max_queue = self.heap.max as u64;
        s
    }

    /// Returns the statistics and resets them.
    pub fn take_stats(&mut self) -> Stats {
        let s = self.stats();
        self.stats = Stats::default();
        self.heap.max = 0;
        s
    }

    /// The view loaded from the scene.
    pub fn view(&self) -> &View<S> {
        &self.view
    }

    /// The eye ray through the centre of pixel `(x, y)`, computed from `(x, y)` alone:
    /// `normalize(d + px·r + py·u)` with `px = (x + 0.5 − width/2)·pitch`,
    /// `py = (height/2 − y − 0.5)·pitch`. Never stepped from a neighbour (the thesis's
    /// `Raytrace()` steps `xr -= x_step`, which makes a pixel depend on where its block
    /// starts).
    pub fn primary_ray(&self, x: u32, y: u32) -> Ray<S> {
        let v = &self.view;
        let px = (S::from_i32(x.min(i32::MAX as u32) as i32) + v.x_offset) * v.pitch;
        let py = (v.y_offset - S::from_i32(y.min(i32::MAX as u32) as i32)) * v.pitch;
        Ray {
            origin: v.from,
            dir: (v.dir + v.right * px + v.up * py).normalize(),
        }
    }

    /// Slab test of one record, queued if the ray passes through its volume within
    /// `maxdist` (MTV `CheckAndEnqueue`).
    fn enqueue<M: Machine>(
        &mut self,
        m: &mut M,
        item: Item,
        num: &[S; NSLABS],
        den: &[S; NSLABS],
        maxdist: S,
    ) -> Result<(), Error> {
        self.stats.slab_tests += 1;
        m.charge(Overhead::RtSlabTest);
        let mut dmin = S::from_f64(-MAX);
        let mut dmax = maxdist;
        let radius = layout::slab_source::<S, M>(m, item.addr);
        for i in 0..NSLABS {
            m.charge(Overhead::RtSlabAxis);
            let [lo, hi] = layout::slab(m, item.addr, radius, i as u32);
            let mut tmin = (lo - num[i]) * den[i];
            let mut tmax = (hi - num[i]) * den[i];
            if tmin > tmax {
                m.charge(Overhead::Bookkeeping);
                core::mem::swap(&mut tmin, &mut tmax);
            }
            if tmax < dmax {
                dmax = tmax;
            }
            if tmin > dmin {
                dmin = tmin;
            }
            if dmin > dmax || dmax < self.settings.epsilon {
                return Ok(());
            }
        }
        self.stats.pq_pushes += 1;
        self.heap.push(m, dmin, item)
    }

    /// One priority-queue search over `roots`: the nearest hit (ties to the lower id)
    /// with `t < maxdist`, or with `any`, the first hit found with `t < maxdist`. A
    /// stand-in for a remote space or page ([`Kind::Remote`]) goes to `pager`, and the
    /// search follows the hierarchy it answers with (`crate::pager`).
    fn search<M: Machine, P: Pager<M>>(
        &mut self,
        m: &mut M,
        pager: &mut P,
        roots: &[Hierarchy],
        ray: &Ray<S>,
        maxdist: S,
        any: bool,
    ) -> Result<Option<Hit<S>>, Error> {
        let w = layout::w::<S>();
        self.stats.searches += 1;
        m.charge(Overhead::RtIntersect);
        // The pages this search enters stay resident until it ends (`crate::pager`).
        pager.search_begins(m);
        let num = [ray.origin.x, ray.origin.y, ray.origin.z];
        let tiny = S::from_f64(1e-33);
        let one = S::one();
        let den = [
            one / (tiny + ray.dir.x),
            one / (tiny + ray.dir.y),
            one / (tiny + ray.dir.z),
        ];
        self.heap.clear();
        for h in roots {
            m.charge(Overhead::LoopIteration);
            let item = Item {
                addr: h.root_addr(),
                base: h.base,
            };
            self.enqueue(m, item, &num, &den, maxdist)?;
        }
        let eps = self.settings.epsilon;
        let mut best: Option<Hit<S>> = None;
        while let Some((key, mut item)) = self.heap.pop(m) {
            if let Some(b) = &best {
                if key > b.t {
                    break;
                }
            }
            let mut kind = m.read(at(item.addr, obj::KIND));
            if kind == Kind::Remote as u32 {
                // A remote space (or page) reached before any nearer hit: its objects
                // may matter. The whole-memory pager stops the search (NeedSpace); the
                // page pager gives the page, whose root is taken as popped with this
                // key (the stand-in has the extents of the composite it stands for).
                let page = pager.page(m, item.addr)?;
                item = Item {
                    addr: page.root_addr(),
                    base: page.base,
                };
                kind = m.read(at(item.addr, obj::KIND));
                if kind == Kind::Remote as u32 {
                    return Err(Error::BadRecord {
                        addr: item.addr,
                        word: kind,
                        what: "a page's root is a stand-in",
                    });
                }
            }
            if kind == Kind::Composite as u32 {
                self.stats.bv_visits += 1;
                m.charge(Overhead::RtBvVisit);
                let n = m.read(at(item.addr, obj::COUNT));
                if n > BUNCHING_FACTOR {
                    return Err(Error::BadRecord {
                        addr: item.addr,
                        word: n,
                        what: "composite with more than BUNCHINGFACTOR children",
                    });
                }
                let parent = item.addr.wrapping_sub(item.base);
                for k in 0..n {
                    m.charge(Overhead::LoopIteration);
                    let off = m.read(at(item.addr, composite::child(w, k)));
                    if off >= parent {
                        return Err(Error::BadRecord {
                            addr: item.addr,
                            word: off,
                            what: "child link not below its parent",
                        });
                    }
                    let child = Item {
                        addr: item.base.wrapping_add(off),
                        base: item.base,
                    };
                    self.enqueue(m, child, &num, &den, maxdist)?;
                }
                continue;
            }
            self.stats.primitive_tests += 1;
            m.charge(Overhead::RtPrimTest);
            let Some(t) = prim::intersect(m, item.addr, kind, ray, eps)? else {
                continue;
            };
            if any {
                if test(m, t < maxdist) {
                    let id = prim::object_id(m, item.addr);
                    return Ok(Some(Hit {
                        t,
                        addr: item.addr,
                        id,
                        kind,
                    }));
                }
                continue;
            }
            m.charge(Overhead::Branch);
            let id = prim::object_id(m, item.addr);
            let better = match &best {
                None => t < maxdist,
                Some(b) => t < b.t || (same(t, b.t) && id < b.id),
            };
            if better {
                m.charge(Overhead::RtHitUpdate);
                best = Some(Hit {
                    t,
                    addr: item.addr,
                    id,
                    kind,
                });
            }
        }
        Ok(best)
    }

    /// The nearest hit of `ray` at `t > ε` across the hierarchies, as
    /// [`Options::search`] says.
    pub fn nearest<M: Machine>(
        &mut self,
        m: &mut M,
        ray: &Ray<S>,
    ) -> Result<Option<Hit<S>>, Error> {
        self.nearest_paged(m, &mut NoPager, ray)
    }

    fn nearest_paged<M: Machine, P: Pager<M>>(
        &mut self,
        m: &mut M,
        pager: &mut P,
        ray: &Ray<S>,
    ) -> Result<Option<Hit<S>>, Error> {
        let all = self.hierarchies;
        let max = S::from_f64(MAX);
        match self.opts.search {
            Search::Nearest => self.search(m, pager, all, ray, max, false),
            Search::LocalFirst => {
                let (local, remote) = all.split_at(all.len().min(1));
                let hit = self.search(m, pager, local, ray, max, false)?;
                if hit.is_some() || remote.is_empty() {
                    return Ok(hit);
                }
                self.stats.remote_searches += 1;
                self.search(m, pager, remote, ray, max, false)
            }
        }
    }

    /// An object of any hierarchy hit by `ray` at `ε < t < dist`, if there is one
    /// (the first the search finds, not necessarily the nearest).
    pub fn occluded<M: Machine>(
        &mut self,
        m: &mut M,
        ray: &Ray<S>,
        dist: S,
    ) -> Result<Option<Hit<S>>, Error> {
        self.occluded_paged(m, &mut NoPager, ray, dist)
    }

    fn occluded_paged<M: Machine, P: Pager<M>>(
        &mut self,
        m: &mut M,
        pager: &mut P,
        ray: &Ray<S>,
        dist: S,
    ) -> Result<Option<Hit<S>>, Error> {
        let all = self.hierarchies;
        self.search(m, pager, all, ray, dist, true)
    }

    /// The shadow test for light `light` at recursion `level`, with MTV's shadow cache
    /// (`shade.c`): the object that blocked this light at this level last time is tested
    /// first; otherwise the full search, whose blocker (or none) is cached. Returns the
    /// blocker's object id and record address.
    fn shadow<M: Machine, P: Pager<M>>(
        &mut self,
        m: &mut M,
        pager: &mut P,
        light: u32,
        level: u32,
        ray: &Ray<S>,
        dist: S,
    ) -> Result<Option<(u32, Addr)>, Error> {
        self.stats.shadow_rays += 1;
        m.charge(Overhead::RtShadowRay);
        let cache = self.opts.shadow_cache && level < self.scene.max_level;
        let slot = at(
            self.scene.cache,
            light.wrapping_mul(self.scene.max_level).wrapping_add(level),
        );
        if cache {
            let cached = m.read(slot);
            if cached != 0 {
                self.stats.primitive_tests += 1;
                m.charge(Overhead::RtPrimTest);
                let kind = m.read(at(cached, obj::KIND));
                let eps = self.settings.epsilon;
                if let Some(t) = prim::intersect(m, cached, kind, ray, eps)? {
                    if test(m, t < dist) {
                        self.stats.shadow_cache_hits += 1;
                        m.charge(Overhead::Bookkeeping);
                        return Ok(Some((prim::object_id(m, cached), cached)));
                    }
                }
            }
        }
        m.charge(Overhead::RtShadowSearch);
        let found = self.occluded_paged(m, pager, ray, dist)?;
        if cache {
            m.write(slot, found.map_or(0, |h| h.addr));
        }
        Ok(found.map(|h| (h.id, h.addr)))
    }

    /// `trace(ray, level, weight)` of `docs/ray-tracer.md` (MTV `Trace` and `Shade`):
    /// the colour and the object hit (if any).
    pub fn trace_ray<M: Machine, O: Observer<S>>(
        &mut self,
        m: &mut M,
        obs: &mut O,
        ray: &Ray<S>,
        level: u32,
        weight: S,
    ) -> Result<(Vec3<S>, Option<u32>), Error> {
        let (c, hit) = self.trace_hit(m, obs, &mut NoPager, ray, level, weight)?;
        Ok((c, hit.map(|(id, _)| id)))
    }

    /// [`Tracer::trace_ray`], with the object hit as its id and record address.
    fn trace_hit<M: Machine, O: Observer<S>, P: Pager<M>>(
        &mut self,
        m: &mut M,
        obs: &mut O,
        pager: &mut P,
        ray: &Ray<S>,
        level: u32,
        weight: S,
    ) -> Result<(Vec3<S>, Option<HitId>), Error> {
        if level >= self.scene.max_level {
            // MTV's Trace is called and returns black at once.
            m.charge(Overhead::Call);
            m.charge(Overhead::Branch);
            return Ok((Vec3::zero(), None));
        }
        self.stats.rays += 1;
        m.charge(Overhead::RtTrace);
        let Some(hit) = self.nearest_paged(m, pager, ray)? else {
            return Ok((self.settings.background, None));
        };
        obs.hit(level, hit.id);
        m.charge(Overhead::RtShade);
        let d = ray.dir;
        let p = ray.at(hit.t);
        let n0 = prim::normal(m, hit.addr, hit.kind, p)?;
        let nd0 = n0.dot(d);
        let entering = nd0 < S::zero();
        let n = if nd0 > S::zero() { -n0 } else { n0 };
        let index = m.read(at(hit.addr, obj::SURFACE));
        if index >= self.scene.nsurfaces {
            return Err(Error::BadIndex {
                what: "surface",
                index,
                count: self.scene.nsurfaces,
            });
        }
        let s = Surface::<S>::load(m, self.scene.surface_addr::<S>(index));
        let two = S::from_f64(2.0);
        let r = d - n * (two * n.dot(d));
        let brightness = self.settings.brightness;
        let tiny = S::from_f64(1e-6);
        let zero = S::zero();
        let mut col = Vec3::zero();
        for li in 0..self.scene.nlights {
            m.charge(Overhead::RtLight);
            let lp = Vec3::<S>::load(m, self.scene.light_addr::<S>(li));
            let lv = lp - p;
            let dist = lv.length();
            if !(dist > zero) {
                continue;
            }
            let l = lv / dist;
            let nl = n.dot(l);
            if !(nl > zero) {
                continue;
            }
            let shadow_ray = Ray { origin: p, dir: l };
            if let Some((blocker, addr)) = self.shadow(m, pager, li, level, &shadow_ray, dist)? {
                obs.shadowed_at(hit.id, li, blocker, addr);
                continue;
            }
            m.charge(Overhead::RtLit);
            col = col + s.color * (s.kd * nl * brightness);
            let spec = r.dot(l);
            if s.shine > tiny && spec > tiny {
                m.charge(Overhead::RtHighlight);
                col = col + Vec3::splat(rts::pow(spec, s.shine) * brightness);
            }
        }
        let min_weight = self.settings.min_weight;
        let wr = s.ks * weight;
        if wr > min_weight {
            self.stats.reflected_rays += 1;
            m.charge(Overhead::RtSecondary);
            let refl = Ray { origin: p, dir: r };
            let (c, source) = self.trace_hit(m, obs, pager, &refl, level + 1, wr)?;
            if let Some((source, addr)) = source {
                obs.reached_at(hit.id, source, addr, Path::Reflection, wr);
            }
            col = col + c * s.ks;
        }
        let wt = s.kt * weight;
        if wt > min_weight {
            let one = S::one();
            let (n1, n2) = if entering { (one, s.ior) } else { (s.ior, one) };
            let eta = n1 / n2;
            let c1 = -n.dot(d);
            let c2sq = one - eta * eta * (one - c1 * c1);
            if test(m, c2sq >= zero) {
                self.stats.refracted_rays += 1;
                m.charge(Overhead::RtSecondary);
                let dir = d * eta + n * (eta * c1 - c2sq.sqrt());
                let refr = Ray { origin: p, dir };
                let (c, source) = self.trace_hit(m, obs, pager, &refr, level + 1, wt)?;
                if let Some((source, addr)) = source {
                    obs.reached_at(hit.id, source, addr, Path::Refraction, wt);
                }
                col = col + c * s.kt;
            }
        }
        Ok((col, Some((hit.id, hit.addr))))
    }

    /// The colour of pixel `(x, y)` before clamping and conversion.
    pub fn trace_pixel<M: Machine, O: Observer<S>>(
        &mut self,
        m: &mut M,
        obs: &mut O,
        x: u32,
        y: u32,
    ) -> Result<Vec3<S>, Error> {
        self.trace_pixel_paged(m, obs, &mut NoPager, x, y)
    }

    /// [`Tracer::trace_pixel`] with `pager` answering for the stand-ins the searches pop
    /// (the page-granular virtual memory, `crate::pager`).
    pub fn trace_pixel_paged<M: Machine, O: Observer<S>, P: Pager<M>>(
        &mut self,
        m: &mut M,
        obs: &mut O,
        pager: &mut P,
        x: u32,
        y: u32,
    ) -> Result<Vec3<S>, Error> {
        let ray = self.primary_ray(x, y);
        Ok(self.trace_hit(m, obs, pager, &ray, 0, S::one())?.0)
    }

    /// The image's width and height in pixels, as the view record gives them.
    pub fn image_size(&self) -> (u32, u32) {
        (self.view.width, self.view.height)
    }

    /// Traces the pixels of `block`, row by row, and writes one word per pixel from
    /// `out` on (`block.pixels()` words, rows of `x1 − x0` words), in the format of the
    /// options. The shadow cache is cleared first, so that it only ever holds objects
    /// of the current hierarchies.
    pub fn trace_block<M: Machine, O: Observer<S>>(
        &mut self,
        m: &mut M,
        block: Block,
        out: Addr,
        obs: &mut O,
    ) -> Result<(), Error> {
        let Block { x0, y0, x1, y1 } = block;
        let (width, height) = (self.view.width, self.view.height);
        if x0 > x1 || y0 > y1 || x1 > width || y1 > height {
            return Err(Error::BadBlock {
                x0,
                y0,
                x1,
                y1,
                width,
                height,
            });
        }
        if self.opts.shadow_cache {
            for i in 0..self.scene.nlights.wrapping_mul(self.scene.max_level) {
                m.write(at(self.scene.cache, i), 0);
            }
        }
        let mut a = out;
        for y in y0..y1 {
            m.charge(Overhead::LoopIteration);
            for x in x0..x1 {
                m.charge(Overhead::RtPixel);
                self.stats.pixels += 1;
                obs.pixel(x, y);
                let c = self.trace_pixel(m, obs, x, y)?;
                m.write(a, pixel_word(c, self.opts.format));
                a = a.wrapping_add(1);
            }
        }
        Ok(())
    }
}

/// One colour channel to 8 bits: `floor(255·clamp(c, 0, 1) + 0.5)` (NaN → 0).
pub fn channel_to_u8<S: Scalar>(c: S) -> u32 {
    let (zero, one) = (S::zero(), S::one());
    let c = if c > one {
        one
    } else if c > zero {
        c
    } else {
        zero
    };
    let v = (S::from_f64(255.0) * c + S::from_f64(0.5)).floor_to_i32();
    v.clamp(0, 255) as u32
}

/// The pixel word of a colour (`docs/ray-tracer.md`, "Pixels").
pub fn pixel_word<S: Scalar>(c: Vec3<S>, format: PixelFormat) -> u32 {
    let (r, g, b) = (channel_to_u8(c.x), channel_to_u8(c.y), channel_to_u8(c.z));
    match format {
        PixelFormat::Grey => (77 * r + 150 * g + 29 * b + 128) >> 8,
        PixelFormat::Rgb => r | g << 8 | b << 16,
    }
}

/// Traces `block` of `scene` against `hierarchies` into the words at `out` (see
/// [`Tracer::trace_block`]) and returns the statistics.
pub fn trace_block<S: Scalar, M: Machine, O: Observer<S>>(
    m: &mut M,
    scene: &Scene,
    hierarchies: &[Hierarchy],
    block: Block,
    out: Addr,
    opts: Options,
    obs: &mut O,
) -> Result<Stats, Error> {
    let mut t = Tracer::<S>::new(m, scene, hierarchies, opts)?;
    t.trace_block(m, block, out, obs)?;
    Ok(t.stats())
}
