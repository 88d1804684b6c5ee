//! A flat-memory test machine and a small scene description for the crate's tests.
#![allow(dead_code)]

use c40::memmap::Addr;
use c40::Scalar;
use ppds_raytrace::*;

/// Memory as a `Vec<u32>` from `base`; every charge counted per entry.
/// The tests' machine: `c40::testing`'s flat word array, with cycle and overhead
/// counters.
pub use c40::testing::FlatMachine as Flat;

/// What the ray tracer's tests add to the flat machine.
pub trait FlatExt {
    /// The node's local SRAM (64K words).
    fn local() -> Self;
    /// An arena over the whole memory.
    fn arena(&self) -> Arena;
}

impl FlatExt for Flat {
    fn local() -> Flat {
        Flat::local_sram()
    }
    fn arena(&self) -> Arena {
        Arena::new(self.base, self.mem.len() as u32)
    }
}

pub type P = [f64; 3];

pub fn v<S: Scalar>(p: P) -> Vec3<S> {
    Vec3::from_f64(p[0], p[1], p[2])
}

#[derive(Clone, Debug)]
pub enum TShape {
    Sphere(P, f64),
    Cone(P, f64, P, f64),
    Poly(Vec<P>),
    Patch([P; 3], [P; 3]),
}

#[derive(Clone, Copy, Debug)]
pub struct TSurf {
    pub color: P,
    pub kd: f64,
    pub ks: f64,
    pub shine: f64,
    pub kt: f64,
    pub ior: f64,
}

impl TSurf {
    pub fn diffuse(color: P, kd: f64) -> TSurf {
        TSurf {
            color,
            kd,
            ks: 0.0,
            shine: 0.0,
            kt: 0.0,
            ior: 1.0,
        }
    }
}

#[derive(Clone, Debug)]
pub struct TScene {
    pub from: P,
    pub at: P,
    pub up: P,
    pub angle: f64,
    pub background: P,
    pub lights: Vec<P>,
    pub surfaces: Vec<TSurf>,
    /// (surface index, shape); ids are positions + 1.
    pub objects: Vec<(u32, TShape)>,
}

impl TScene {
    pub fn new(from: P, at: P, angle: f64) -> TScene {
        TScene {
            from,
            at,
            up: [0.0, 1.0, 0.0],
            angle,
            background: [0.0, 0.0, 0.0],
            lights: vec![],
            surfaces: vec![],
            objects: vec![],
        }
    }
}

/// A scene stored in a machine: the scene record and the object records.
pub struct Loaded {
    pub scene: Scene,
    pub objects: Vec<Addr>,
    pub arena: Arena,
}

/// Stores the scene record (in `arena`) and the objects listed in `which` (all when
/// `None`) into `objects_arena`.
pub fn store_scene<S: Scalar>(
    m: &mut Flat,
    arena: &mut Arena,
    ts: &TScene,
    w: u32,
    h: u32,
) -> Scene {
    let scene = Scene::create::<S, _>(
        m,
        arena,
        ts.lights.len() as u32,
        ts.surfaces.len() as u32,
        MAX_LEVEL,
    )
    .unwrap();
    scene
        .set_view(
            m,
            &Camera {
                from: v::<S>(ts.from),
                at: v::<S>(ts.at),
                up: v::<S>(ts.up),
                angle: S::from_f64(ts.angle),
            },
            w,
            h,
        )
        .unwrap();
    scene.set_background(m, v::<S>(ts.background));
    for (i, l) in ts.lights.iter().enumerate() {
        scene.set_light(m, i as u32, v::<S>(*l)).unwrap();
    }
    for (i, s) in ts.surfaces.iter().enumerate() {
        scene
            .set_surface(
                m,
                i as u32,
                &Surface {
                    color: v::<S>(s.color),
                    kd: S::from_f64(s.kd),
                    ks: S::from_f64(s.ks),
                    shine: S::from_f64(s.shine),
                    kt: S::from_f64(s.kt),
                    ior: S::from_f64(s.ior),
                },
            )
            .unwrap();
    }
    scene
}

pub fn store_shape<S: Scalar>(
    m: &mut Flat,
    arena: &mut Arena,
    id: u32,
    surface: u32,
    shape: &TShape,
) -> Result<Addr, Error> {
    match shape {
        TShape::Sphere(c, r) => store_sphere(m, arena, id, surface, v::<S>(*c), S::from_f64(*r)),
        TShape::Cone(b, rb, a, ra) => store_cone(
            m,
            arena,
            id,
            surface,
            v::<S>(*b),
            S::from_f64(*rb),
            v::<S>(*a),
            S::from_f64(*ra),
        ),
        TShape::Poly(vs) => {
            let vs: Vec<Vec3<S>> = vs.iter().map(|p| v::<S>(*p)).collect();
            store_object(m, arena, id, surface, &Shape::Polygon { vertices: &vs })
        }
        TShape::Patch(p, n) => store_patch(
            m,
            arena,
            id,
            surface,
            [v::<S>(p[0]), v::<S>(p[1]), v::<S>(p[2])],
            [v::<S>(n[0]), v::<S>(n[1]), v::<S>(n[2])],
        ),
    }
}

/// The whole scene in one machine: scene record first, then all objects and one
/// hierarchy over them in the rest of memory.
pub fn load<S: Scalar>(m: &mut Flat, ts: &TScene, w: u32, h: u32) -> (Loaded, Hierarchy) {
    let mut arena = m.arena();
    let scene = store_scene::<S>(m, &mut arena, ts, w, h);
    // Objects in their own arena, so that the hierarchy is position independent.
    let mut objs = Arena::new(arena.base() + arena.used(), arena.available() - OUT_WORDS);
    let mut addrs = vec![];
    for (i, (surf, shape)) in ts.objects.iter().enumerate() {
        addrs.push(store_shape::<S>(m, &mut objs, i as u32 + 1, *surf, shape).unwrap());
    }
    let h = build_from_slice::<S, _>(m, &mut objs, &addrs).unwrap();
    (
        Loaded {
            scene,
            objects: addrs,
            arena: objs,
        },
        h,
    )
}

/// Words kept free at the top of memory for pixel output.
pub const OUT_WORDS: u32 = 16_384;

/// Where [`load`] leaves room for pixels.
pub fn out_addr(m: &Flat) -> Addr {
    m.base + m.mem.len() as u32 - OUT_WORDS
}

/// Renders the whole image in one block, returning the words.
pub fn render<S: Scalar>(
    m: &mut Flat,
    scene: &Scene,
    hs: &[Hierarchy],
    opts: Options,
    out: Addr,
) -> (Vec<u32>, Stats) {
    let view = View::<S>::load(m, scene.view);
    let block = Block {
        x0: 0,
        y0: 0,
        x1: view.width,
        y1: view.height,
    };
    let stats = trace_block::<S, _, _>(m, scene, hs, block, out, opts, &mut NoObserver).unwrap();
    (m.words(out, block.pixels() as usize), stats)
}

/// A deterministic generator (SplitMix64).
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
}

/// A random scene of `n` mixed objects in a box, seen from outside, two lights,
/// reflective and transparent surfaces among them.
pub fn random_scene(n: usize, seed: u64) -> TScene {
    let mut r = Rng(seed);
    let mut ts = TScene::new([0.0, 2.0, 30.0], [0.0, 0.0, 0.0], 40.0);
    ts.background = [0.1, 0.2, 0.3];
    ts.lights = vec![[-20.0, 30.0, 40.0], [25.0, 10.0, 20.0]];
    ts.surfaces = vec![
        TSurf::diffuse([0.9, 0.3, 0.2], 0.8),
        TSurf {
            color: [0.8, 0.8, 0.6],
            kd: 0.5,
            ks: 0.5,
            shine: 20.0,
            kt: 0.0,
            ior: 1.0,
        },
        TSurf {
            color: [0.3, 0.6, 0.9],
            kd: 0.2,
            ks: 0.1,
            shine: 50.0,
            kt: 0.7,
            ior: 1.5,
        },
    ];
    for _ in 0..n {
        let c = [
            r.uniform(-8.0, 8.0),
            r.uniform(-6.0, 6.0),
            r.uniform(-5.0, 5.0),
        ];
        let s = r.below(3) as u32;
        let shape = match r.below(4) {
            0 => TShape::Sphere(c, r.uniform(0.3, 1.5)),
            1 => {
                let a = [
                    c[0] + r.uniform(-1.5, 1.5),
                    c[1] + r.uniform(-1.5, 1.5),
                    c[2] + r.uniform(-1.5, 1.5),
                ];
                TShape::Cone(c, r.uniform(0.2, 1.0), a, r.uniform(0.0, 0.6))
            }
            2 => {
                let k = 3 + r.below(4) as usize;
                let rad = r.uniform(0.5, 2.0);
                let tilt = r.uniform(-0.5, 0.5);
                let verts = (0..k)
                    .map(|i| {
                        let a = i as f64 / k as f64 * std::f64::consts::TAU;
                        [
                            c[0] + rad * a.cos(),
                            c[1] + rad * a.sin(),
                            c[2] + tilt * a.cos(),
                        ]
                    })
                    .collect();
                TShape::Poly(verts)
            }
            _ => {
                let p = [
                    c,
                    [
                        c[0] + r.uniform(0.5, 2.0),
                        c[1] + r.uniform(-0.5, 0.5),
                        c[2],
                    ],
                    [
                        c[0] + r.uniform(-0.5, 0.5),
                        c[1] + r.uniform(0.5, 2.0),
                        c[2] + 0.3,
                    ],
                ];
                let nrm = [
                    [r.uniform(-0.3, 0.3), r.uniform(-0.3, 0.3), 1.0],
                    [r.uniform(-0.3, 0.3), r.uniform(-0.3, 0.3), 1.0],
                    [r.uniform(-0.3, 0.3), r.uniform(-0.3, 0.3), 1.0],
                ];
                TShape::Patch(p, nrm)
            }
        };
        ts.objects.push((s, shape));
    }
    ts
}
