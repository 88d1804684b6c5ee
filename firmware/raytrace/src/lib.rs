//! The MTV ray tracer the thesis ported, as firmware for the emulated C40.
//!
//! Mark VandeWettering's MTV ray tracer (1988; `anchors.md` §1) is what the thesis ran
//! on its PPDS (thesis §3.4–3.5, Appendix B). This crate is that ray tracer written for
//! this project's host-compiled firmware (architecture brief §2.1): generic over the
//! scalar type ([`c40::Scalar`]: the C40's own 40-bit arithmetic, `f32` or `f64`), with
//! the scene, the bounding-volume hierarchy and the pixel buffers in the node's emulated
//! memory, and every piece of control flow charged from the cost table
//! ([`c40::cost::Overhead`], entries `Rt…`, written out in `docs/cost-model.md`).
//! The image it computes is specified by `docs/ray-tracer.md`; the host's reference
//! renderer implements the same contract independently.
//!
//! | module | what | MTV |
//! |---|---|---|
//! | [`arena`] | bump allocation over a word range of node memory | `malloc` |
//! | [`layout`] | record layouts: word offsets and typed views | `defs.h` |
//! | [`footprint`] | words a scene will take, computed on the PC side | — |
//! | [`scene`] | the scene record: view, lights, surfaces, settings | `data.c`, `screen.c` |
//! | [`objects`] | object records with their slab extents | `Make*` in `sphere.c` … `tri.c` |
//! | [`bvh`] | the Kay–Kajiya hierarchy | `bound.c` |
//! | [`pager`] | pages of a hierarchy for the page-granular virtual memory | — |
//! | [`tracer`] | priority-queue search, shading, pixels, statistics | `intersec.c`, `pqueue.c`, `trace.c`, `shade.c` |
//!
//! A node's use, in short:
//!
//! ```text
//! let mut arena = Arena::new(base, words);
//! let scene = Scene::create::<S, _>(m, &mut arena, nlights, nsurfaces, MAX_LEVEL)?;
//! scene.set_view(m, &camera, width, height)?;  scene.set_light(m, 0, pos)?;  …
//! let obj = store_object(m, &mut arena, id, surface, &shape)?;  …
//! let h = build::<S, _>(m, &mut arena, list, count)?;
//! let stats = trace_block::<S, _, _>(m, &scene, &[h], block, out, Options::default(),
//!                                    &mut NoObserver)?;
//! ```
//!
//! Nothing here panics on bad data: every check fails with an [`Error`]. The code is
//! deterministic; a pixel's value depends on `(x, y)` and the scene only, not on the
//! block it is traced in, the node that traces it or the order of the hierarchies.
#![no_std]
#![warn(missing_docs)]
#![deny(unsafe_code)]
// `!(x > 0)` is deliberate throughout: it is also true for NaN, which must be rejected
// (the reference renderer does the same).
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod arena;
pub mod bvh;
pub mod error;
pub mod footprint;
pub mod layout;
pub mod objects;
pub mod pager;
mod pq;
mod prim;
pub mod scene;
pub mod tracer;
pub mod vec;

pub use arena::{Arena, ArenaError};
pub use bvh::{build, build_from_slice, check, Hierarchy, HierarchyInfo};
pub use error::Error;
pub use footprint::{footprint, scene_words, Footprint, ShapeSize};
pub use layout::{Kind, Surface, View};
pub use objects::{
    move_sphere, record_words, store_cone, store_object, store_patch, store_polygon, store_remote,
    store_sphere, Shape,
};
pub use pq::PQ_CAPACITY;
pub use prim::MAX_POLYGON_VERTICES;
pub use scene::{Camera, Scene, MAX_LEVEL, MAX_LIGHTS};
pub use tracer::{
    channel_to_u8, pixel_word, trace_block, Block, Hit, NoObserver, Observer, Options, Path,
    PixelFormat, Search, Stats, Tracer,
};
pub use vec::{Ray, Vec3};
