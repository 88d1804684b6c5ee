//! A bounding-volume hierarchy over the primitives, used only to go faster.
//!
//! Median split on the longest axis of the primitives' box centres, at most
//! [`LEAF_SIZE`] primitives per leaf. Boxes are padded slightly so that rounding can
//! never cull a box whose primitive the primitive test would hit, and traversal only
//! prunes a box whose entry distance is *greater* than the best hit so far, so hits at
//! an equal distance are still compared by object id: the answer is the one a test of
//! every primitive gives (checked against [`super::Renderer::nearest_linear`] in tests).

use glam::DVec3;

use super::prim::Prim;
use crate::scene::Aabb;

/// Most primitives in a leaf.
pub const LEAF_SIZE: usize = 4;

#[derive(Debug, Clone)]
struct Node {
    bounds: Aabb,
    /// Leaf: first primitive index and count. Inner: `count == 0`, `first` is the right
    /// child (the left child is the next node).
    first: u32,
    count: u32,
}

/// The hierarchy: nodes in depth-first order, primitives reordered to match.
#[derive(Debug, Clone, Default)]
pub(crate) struct Bvh {
    nodes: Vec<Node>,
}

/// Padding of a box: relative to its size and position, far above rounding error.
fn pad(b: &Aabb) -> Aabb {
    if b.is_empty() {
        return *b;
    }
    let scale = b.min.abs().max(b.max.abs()).max_element().max(1.0);
    b.expanded(1e-9 * scale)
}

impl Bvh {
    /// Builds the hierarchy and reorders `prims` to leaf order.
    pub fn build(prims: &mut Vec<Prim>) -> Bvh {
        let mut bvh = Bvh { nodes: Vec::new() };
        if prims.is_empty() {
            return bvh;
        }
        let mut order: Vec<u32> = (0..prims.len() as u32).collect();
        let centres: Vec<DVec3> = prims.iter().map(|p| p.bounds.center()).collect();
        let boxes: Vec<Aabb> = prims.iter().map(|p| pad(&p.bounds)).collect();
        bvh.build_range(&mut order, 0, &centres, &boxes);
        let mut old: Vec<Option<Prim>> = prims.drain(..).map(Some).collect();
        for i in order {
            if let Some(p) = old[i as usize].take() {
                prims.push(p);
            }
        }
        bvh
    }

    fn build_range(&mut self, order: &mut [u32], first: usize, centres: &[DVec3], boxes: &[Aabb]) {
        let bounds = order
            .iter()
            .fold(Aabb::EMPTY, |b, &i| b.union(&boxes[i as usize]));
        let me = self.nodes.len();
        self.nodes.push(Node {
            bounds,
            first: first as u32,
            count: order.len() as u32,
        });
        if order.len() <= LEAF_SIZE {
            return;
        }
        let cb = Aabb::from_points(order.iter().map(|&i| centres[i as usize]));
        let ext = cb.size();
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        order.sort_by(|&a, &b| {
            centres[a as usize][axis]
                .total_cmp(&centres[b as usize][axis])
                .then(a.cmp(&b))
        });
        let mid = order.len() / 2;
        let (left, right) = order.split_at_mut(mid);
        self.build_range(left, first, centres, boxes);
        let right_index = self.nodes.len() as u32;
        self.build_range(right, first + mid, centres, boxes);
        self.nodes[me].first = right_index;
        self.nodes[me].count = 0;
    }

    /// Calls `visit(prim index)` for every primitive whose leaf box the ray enters before
    /// `limit()` (re-read as the search narrows); stops early when `visit` returns true.
    pub fn traverse(
        &self,
        o: DVec3,
        d: DVec3,
        mut limit: impl FnMut() -> f64,
        mut visit: impl FnMut(usize) -> bool,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let inv = DVec3::ONE / d;
        let mut stack: [(u32, f64); 128] = [(0, 0.0); 128];
        let mut sp = 0usize;
        if let Some(t) = box_entry(&self.nodes[0].bounds, o, d, inv, limit()) {
            stack[0] = (0, t);
            sp = 1;
        }
        while sp > 0 {
            sp -= 1;
            let (ni, entry) = stack[sp];
            let lim = limit();
            if entry > lim {
                continue;
            }
            let node = &self.nodes[ni as usize];
            if node.count > 0 {
                let start = node.first as usize;
                for i in start..start + node.count as usize {
                    if visit(i) {
                        return;
                    }
                }
                continue;
            }
            let (l, r) = (ni + 1, node.first);
            let tl = box_entry(&self.nodes[l as usize].bounds, o, d, inv, lim);
            let tr = box_entry(&self.nodes[r as usize].bounds, o, d, inv, lim);
            // Push the far child first so the near one is searched first. The depth of a
            // median-split tree is below 64, so the stack never overflows; should it, the
            // remaining boxes are searched without being skipped (never a wrong answer).
            let push = |n: u32, t: f64, stack: &mut [(u32, f64); 128], sp: &mut usize| {
                if *sp < stack.len() {
                    stack[*sp] = (n, t);
                    *sp += 1;
                }
            };
            match (tl, tr) {
                (Some(a), Some(b)) => {
                    if a <= b {
                        push(r, b, &mut stack, &mut sp);
                        push(l, a, &mut stack, &mut sp);
                    } else {
                        push(l, a, &mut stack, &mut sp);
                        push(r, b, &mut stack, &mut sp);
                    }
                }
                (Some(a), None) => push(l, a, &mut stack, &mut sp),
                (None, Some(b)) => push(r, b, &mut stack, &mut sp),
                (None, None) => {}
            }
        }
    }

    /// Number of nodes (for tests and statistics).
    #[allow(dead_code)]
    pub fn len(&self) -> usize {
        self.nodes.len()
    }
}

/// Entry distance of the ray into the box within `(-∞, tmax]`, or `None` if it misses
/// the box or the box lies wholly behind the origin.
fn box_entry(b: &Aabb, o: DVec3, d: DVec3, inv: DVec3, tmax: f64) -> Option<f64> {
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = tmax;
    for i in 0..3 {
        if d[i] == 0.0 {
            if o[i] < b.min[i] || o[i] > b.max[i] {
                return None;
            }
            continue;
        }
        let ta = (b.min[i] - o[i]) * inv[i];
        let tb = (b.max[i] - o[i]) * inv[i];
        let (lo, hi) = if ta <= tb { (ta, tb) } else { (tb, ta) };
        if lo > t0 {
            t0 = lo;
        }
        if hi < t1 {
            t1 = hi;
        }
        if t0 > t1 {
            return None;
        }
    }
    (t1 >= 0.0).then_some(t0)
}
