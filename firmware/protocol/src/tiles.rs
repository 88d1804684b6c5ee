//! The division of space and of the image among the nodes (thesis §4.4.2 Figure 19,
//! §4.4.3 Figure 20, §4.4.4).
//!
//! The scene's x–y extent is cut into a grid of `cols × rows` tiles, one per node of the
//! network, tile `t` for node `t`; row 0 is the top (largest y), as the image's row 0 is.
//! The root traces nothing, so its tile is *merged* into a neighbour's: the worker to its
//! right in the same row, else the one to its left, else the one below, else above (the
//! thesis: "objects which would have been assigned to the root are sent to the nearest
//! child, and pixels allocated for processing by the root will be dynamically allocated
//! to the child nodes"). On the PPDS this gives Figure 19's four quarters, the root's
//! quarter going to node 1.
//!
//! **Balanced split** (an option, not the thesis's: §4.4.2 accepts "an unbalanced
//! distribution of objects", since objects move between spaces during animation). With
//! [`Tiles::balanced`] the tile edges are not equal fractions of the scene's extent but
//! quantiles of the objects' centres: the rows are cut so that each row holds objects in
//! proportion to the workers it has (a tile shared by two tiles' owner counts half), and
//! each row is cut across so that each tile holds its share. Every worker then gets about
//! 1/W of the objects (plus those on its edges), however the scene is laid out. The tile
//! grid, ownership, neighbours and image tiles stay as they are; only the space each tile
//! covers changes. The PC computes the edges from the scene and burns them into the
//! root's configuration and the workers', as it does the grid: the root assigns the
//! objects by them, and a worker decides by them where a moved object goes.
//!
//! The image is cut into the same grid: image tile `t` is the part of the image that
//! tile `t` of space projects to for a camera looking down −z with +y up, as the thesis's
//! scenes do. It is each worker's static allocation (Figure 20); for other cameras it is
//! only a starting point, and dynamic allocation evens the load (Figure 21).

use crate::MAX_NODES;
use c40::Scalar;

/// The tile grid and which worker owns each tile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tiles {
    /// Tiles across.
    pub cols: u32,
    /// Tiles down.
    pub rows: u32,
    /// The worker owning tile `t` (row-major), for `t < cols·rows`.
    pub owner: [u8; MAX_NODES],
    /// The tile edges of a balanced split; `None`: the thesis's equal split.
    pub cuts: Option<Cuts>,
}

/// Most rows a tile grid has (√`MAX_NODES`, rounded down).
pub const MAX_ROWS: usize = 11;

/// The tile edges of a balanced split, in scene units (as `f32` bits: the configuration
/// stays comparable, and small enough to travel into the emulator's coroutine): `y[r]` is the edge between rows `r` and `r + 1`
/// (row 0 is the top), `x[t]` the edge between tile `t` and the next tile of its row.
/// The outer edges are open: a tile at the border reaches to infinity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cuts {
    /// Row edges, top to bottom (`rows − 1` used).
    pub y: [u32; MAX_ROWS],
    /// Column edges per tile (`cols − 1` per row used).
    pub x: [u32; MAX_NODES],
}

impl Tiles {
    /// The grid for a network of `nodes` nodes with the root at `root`: `rows` is the
    /// largest divisor of `nodes` not above √nodes (4 nodes: 2 × 2; 27: 9 × 3).
    pub fn for_network(nodes: u32, root: u32) -> Tiles {
        let n = nodes.clamp(1, MAX_NODES as u32);
        let mut rows = 1;
        let mut d = 1;
        while d * d <= n {
            if n.is_multiple_of(d) {
                rows = d;
            }
            d += 1;
        }
        let cols = n / rows;
        let mut owner = [0u8; MAX_NODES];
        for (t, o) in owner.iter_mut().enumerate().take(n as usize) {
            *o = t as u8;
        }
        if n > 1 && root < n {
            let (c, r) = (root % cols, root / cols);
            let merged = if c + 1 < cols {
                root + 1
            } else if c > 0 {
                root - 1
            } else if r + 1 < rows {
                root + cols
            } else {
                root - cols
            };
            owner[root as usize] = merged as u8;
        }
        Tiles {
            cols,
            rows,
            owner,
            cuts: None,
        }
    }

    /// [`Tiles::for_network`]'s grid with a balanced split of space: the edges are
    /// quantiles of the objects' x–y centres `centres` (sorted here, in place), weighted
    /// so that each worker's tiles hold about the same number of objects (see the module
    /// documentation). With no objects it is the equal split.
    pub fn balanced(nodes: u32, root: u32, centres: &mut [(f64, f64)]) -> Tiles {
        let mut t = Tiles::for_network(nodes, root);
        if centres.is_empty() || t.count() < 2 || t.rows as usize > MAX_ROWS {
            return t;
        }
        let n = t.count() as usize;
        // Each tile's share: 1 / the number of tiles its owner has.
        let mut tiles_of = [0u32; MAX_NODES];
        for k in 0..n {
            tiles_of[t.owner[k] as usize] += 1;
        }
        let share = |k: usize| 1.0 / tiles_of[t.owner[k] as usize].max(1) as f64;
        let total: f64 = (0..n).map(share).sum();
        let (cols, rows) = (t.cols as usize, t.rows as usize);
        let row_share = |r: usize| (0..cols).map(|c| share(r * cols + c)).sum::<f64>();
        let mut cuts = Cuts {
            y: [0; MAX_ROWS],
            x: [0; MAX_NODES],
        };
        // Rows, top (largest y) first.
        centres.sort_unstable_by(|a, b| b.1.total_cmp(&a.1).then(a.0.total_cmp(&b.0)));
        let count = centres.len();
        let edge = |i: usize, v: &dyn Fn(usize) -> f64| -> f64 {
            // Between element i−1 and element i of the sorted run (i in 1..len).
            (v(i - 1) + v(i)) / 2.0
        };
        let mut bounds = [0usize; MAX_ROWS + 1];
        let mut acc = 0.0;
        for r in 0..rows {
            acc += row_share(r);
            bounds[r + 1] = if r + 1 == rows {
                count
            } else {
                ((count as f64 * acc / total + 0.5) as usize).clamp(bounds[r], count)
            };
        }
        for r in 0..rows.saturating_sub(1) {
            let i = bounds[r + 1];
            let y = if i == 0 {
                centres[0].1
            } else if i >= count {
                centres[count - 1].1
            } else {
                edge(i, &|k| centres[k].1)
            };
            cuts.y[r] = (y as f32).to_bits();
        }
        // Within each row, columns left to right.
        for r in 0..rows {
            let run = &mut centres[bounds[r]..bounds[r + 1]];
            run.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
            let m = run.len();
            let rs = row_share(r);
            let mut acc = 0.0;
            let mut prev = 0usize;
            for c in 0..cols.saturating_sub(1) {
                acc += share(r * cols + c);
                let i = if rs > 0.0 {
                    ((m as f64 * acc / rs + 0.5) as usize).clamp(prev, m)
                } else {
                    prev
                };
                prev = i;
                let x = if m == 0 {
                    0.0
                } else if i == 0 {
                    run[0].0
                } else if i >= m {
                    run[m - 1].0
                } else {
                    edge(i, &|k| run[k].0)
                };
                cuts.x[r * cols + c] = (x as f32).to_bits();
            }
        }
        t.cuts = Some(cuts);
        t
    }

    /// Number of tiles.
    pub const fn count(&self) -> u32 {
        self.cols * self.rows
    }

    /// The tile of `worker` the root's static allocation starts it on: the first tile
    /// it owns (tile 0 when it owns none).
    pub fn home(&self, worker: u32) -> u32 {
        (0..self.count())
            .find(|&t| self.owner[t as usize] as u32 == worker)
            .unwrap_or(0)
    }

    /// The workers owning a tile next to one of `worker`'s tiles, diagonals included
    /// (the thesis's `nearest_neighbors()`: the nodes an object can move to in one
    /// frame), as a bit mask over node ids, `worker` itself excluded.
    pub fn neighbours(&self, worker: u32) -> u128 {
        let mut mask = 0u128;
        for t in 0..self.count() {
            if self.owner[t as usize] as u32 != worker {
                continue;
            }
            let (c, r) = ((t % self.cols) as i64, (t / self.cols) as i64);
            for dr in -1..=1i64 {
                for dc in -1..=1i64 {
                    let (nc, nr) = (c + dc, r + dr);
                    if nc < 0 || nr < 0 || nc >= self.cols as i64 || nr >= self.rows as i64 {
                        continue;
                    }
                    let o = self.owner[(nr as u32 * self.cols + nc as u32) as usize] as u32;
                    if o != worker && (o as usize) < MAX_NODES {
                        mask |= 1u128 << o;
                    }
                }
            }
        }
        mask
    }

    /// The workers `worker` takes work from when its own job list is empty, in the
    /// order of the thesis's `pixhandler()`: for each of its tiles in order, the tile to
    /// the right, to the left, below and above. Written to `out`; returns how many
    /// (each worker once, `worker` itself never).
    pub fn helpers(&self, worker: u32, out: &mut [u32; MAX_NODES]) -> usize {
        let mut n = 0;
        for t in 0..self.count() {
            if self.owner[t as usize] as u32 != worker {
                continue;
            }
            let (c, r) = ((t % self.cols) as i64, (t / self.cols) as i64);
            for (dc, dr) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let (nc, nr) = (c + dc, r + dr);
                if nc < 0 || nr < 0 || nc >= self.cols as i64 || nr >= self.rows as i64 {
                    continue;
                }
                let o = self.owner[(nr as u32 * self.cols + nc as u32) as usize] as u32;
                if o != worker && !out[..n].contains(&o) && n < MAX_NODES {
                    out[n] = o;
                    n += 1;
                }
            }
        }
        n
    }

    /// The image rectangle of tile `t`: `[x0, x1) × [y0, y1)`.
    pub fn image_rect(&self, t: u32, width: u32, height: u32) -> (u32, u32, u32, u32) {
        let (c, r) = (t % self.cols, t / self.cols);
        let x0 = (width as u64 * c as u64 / self.cols as u64) as u32;
        let x1 = (width as u64 * (c as u64 + 1) / self.cols as u64) as u32;
        let y0 = (height as u64 * r as u64 / self.rows as u64) as u32;
        let y1 = (height as u64 * (r as u64 + 1) / self.rows as u64) as u32;
        (x0, x1, y0, y1)
    }
}

/// A box: `[min, max]` per axis.
pub type Bounds<S> = [[S; 2]; 3];

/// The workers that get an object whose box is `object`, given the scene's `bounds`:
/// every worker owning a tile the object's x–y extent overlaps (edges included), as a
/// bit mask over node ids. An object outside every tile (it cannot be, the PC sends the
/// scene's bounds, but rounding could put it a hair outside) goes to the tile nearest it.
///
/// The arithmetic is the firmware's own scalar, so the PC running this function with the
/// same scalar type predicts the root's decisions exactly.
pub fn assign<S: Scalar>(bounds: &Bounds<S>, tiles: &Tiles, object: &Bounds<S>) -> u128 {
    if let Some(cuts) = &tiles.cuts {
        return assign_cut(tiles, cuts, object);
    }
    let mut mask = 0u128;
    let cols = S::from_i32(tiles.cols as i32);
    let rows = S::from_i32(tiles.rows as i32);
    let dx = (bounds[0][1] - bounds[0][0]) / cols;
    let dy = (bounds[1][1] - bounds[1][0]) / rows;
    // Tile column and row ranges the object covers (rows count down from the top).
    let col = |x: S| {
        ((x - bounds[0][0]) / dx)
            .floor_to_i32()
            .clamp(0, tiles.cols as i32 - 1) as u32
    };
    let row = |y: S| {
        ((bounds[1][1] - y) / dy)
            .floor_to_i32()
            .clamp(0, tiles.rows as i32 - 1) as u32
    };
    let (c0, c1) = (col(object[0][0]), col(object[0][1]));
    let (r0, r1) = (row(object[1][1]), row(object[1][0]));
    for r in r0..=r1 {
        for c in c0..=c1 {
            let t = (r * tiles.cols + c) as usize;
            mask |= 1u128 << tiles.owner[t];
        }
    }
    mask
}

/// [`assign`] for a balanced split: every tile whose space (edges included) the object's
/// x–y extent overlaps. The edges are converted to the firmware's scalar, so the PC
/// predicts the root exactly here too.
fn assign_cut<S: Scalar>(tiles: &Tiles, cuts: &Cuts, object: &Bounds<S>) -> u128 {
    let (cols, rows) = (tiles.cols as usize, tiles.rows as usize);
    let y = |r: usize| S::from_f64(f32::from_bits(cuts.y[r]) as f64);
    let x = |t: usize| S::from_f64(f32::from_bits(cuts.x[t]) as f64);
    let mut mask = 0u128;
    for r in 0..rows {
        // Row r spans [y(r), y(r − 1)]; the top row has no upper edge, the bottom no
        // lower one.
        if r > 0 && object[1][0] > y(r - 1) {
            continue;
        }
        if r + 1 < rows && object[1][1] < y(r) {
            continue;
        }
        for c in 0..cols {
            let t = r * cols + c;
            if c > 0 && object[0][1] < x(t - 1) {
                continue;
            }
            if c + 1 < cols && object[0][0] > x(t) {
                continue;
            }
            mask |= 1u128 << tiles.owner[t];
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;

    #[test]
    fn the_ppds_is_four_quarters_with_the_root_quarter_on_node_1() {
        let t = Tiles::for_network(4, 0);
        assert_eq!((t.cols, t.rows), (2, 2));
        assert_eq!(&t.owner[..4], &[1, 1, 2, 3]);
        let t = Tiles::for_network(27, 13);
        assert_eq!((t.cols, t.rows), (9, 3));
        assert_eq!(t.owner[13], 14);
        assert_eq!(Tiles::for_network(3, 0).owner[..3], [1, 1, 2]);
        assert_eq!(
            (Tiles::for_network(2, 0).cols, Tiles::for_network(2, 0).rows),
            (2, 1)
        );
    }

    #[test]
    fn objects_go_to_every_tile_they_overlap() {
        let t = Tiles::for_network(4, 0);
        let b: Bounds<f64> = [[-10.0, 10.0], [-10.0, 10.0], [-1.0, 1.0]];
        // Top-left quarter is tile 0 (the root's, merged into node 1).
        assert_eq!(
            assign(&b, &t, &[[-9.0, -8.0], [8.0, 9.0], [0.0, 0.0]]),
            1 << 1
        );
        // Bottom-right: tile 3.
        assert_eq!(
            assign(&b, &t, &[[8.0, 9.0], [-9.0, -8.0], [0.0, 0.0]]),
            1 << 3
        );
        // Straddling the middle: all three workers.
        assert_eq!(
            assign(&b, &t, &[[-1.0, 1.0], [-1.0, 1.0], [0.0, 0.0]]),
            (1 << 1) | (1 << 2) | (1 << 3)
        );
        // Outside the bounds: the nearest tile.
        assert_eq!(
            assign(&b, &t, &[[30.0, 31.0], [-30.0, -29.0], [0.0, 0.0]]),
            1 << 3
        );
    }

    #[test]
    fn neighbours_include_diagonals_and_helpers_follow_pixhandler_order() {
        // The PPDS: every worker is next to every other.
        let t = Tiles::for_network(4, 0);
        assert_eq!(t.neighbours(1), (1 << 2) | (1 << 3));
        assert_eq!(t.neighbours(2), (1 << 1) | (1 << 3));
        let mut h = [0u32; MAX_NODES];
        let n = t.helpers(2, &mut h);
        assert_eq!(&h[..n], &[3, 1]);
        // 6 nodes: 3 × 2 tiles, root 0's tile merged into node 1.
        let t = Tiles::for_network(6, 0);
        assert_eq!((t.cols, t.rows), (3, 2));
        assert_eq!(&t.owner[..6], &[1, 1, 2, 3, 4, 5]);
        // Node 2 (top right) and node 3 (bottom left) are not neighbours.
        assert_eq!(t.neighbours(2) & (1 << 3), 0);
        assert_eq!(t.neighbours(3), (1 << 1) | (1 << 4));
        assert_eq!(t.neighbours(4), (1 << 1) | (1 << 2) | (1 << 3) | (1 << 5));
        assert_eq!(t.home(1), 0);
        let n = t.helpers(4, &mut h);
        assert_eq!(&h[..n], &[5, 3, 1]);
    }

    #[test]
    fn a_balanced_split_gives_each_ppds_worker_a_third_of_a_lopsided_scene() {
        // 300 points crowded into the top-left quarter (the root's, merged into node 1)
        // and 30 elsewhere: the equal split gives node 1 most of them, the balanced
        // split about a third each.
        let mut pts = std::vec::Vec::new();
        for i in 0..300 {
            pts.push((-9.0 + (i % 17) as f64 * 0.5, 1.0 + (i / 17) as f64 * 0.45));
        }
        for i in 0..30 {
            pts.push((-9.0 + i as f64 * 0.6, -9.0 + (i % 7) as f64 * 2.5));
        }
        let b: Bounds<f64> = [[-10.0, 10.0], [-10.0, 10.0], [-1.0, 1.0]];
        let count = |t: &Tiles| {
            let mut n = [0u32; 4];
            for &(x, y) in &pts {
                let m = assign(&b, t, &[[x, x], [y, y], [0.0, 0.0]]);
                for (w, c) in n.iter_mut().enumerate() {
                    if m & (1 << w) != 0 {
                        *c += 1;
                    }
                }
            }
            n
        };
        let plain = count(&Tiles::for_network(4, 0));
        assert!(plain[1] >= 300, "{plain:?}");
        let mut c = pts.clone();
        let t = Tiles::balanced(4, 0, &mut c);
        let n = count(&t);
        assert_eq!(n[0], 0);
        // A third is 110; points on the 0.5-spaced columns that an edge goes through
        // count on both sides.
        for w in 1..4 {
            assert!((100..=135).contains(&n[w]), "{n:?}");
        }
        // Points on an edge go to both sides, as objects on an edge do.
        let y = f32::from_bits(t.cuts.unwrap().y[0]) as f64;
        let m = assign(&b, &t, &[[0.0, 0.0], [y, y], [0.0, 0.0]]);
        assert_eq!(m.count_ones(), 2, "{m:b}");
        // No objects: the equal split.
        assert_eq!(Tiles::balanced(4, 0, &mut []), Tiles::for_network(4, 0));
    }

    #[test]
    fn image_tiles_cover_the_image_exactly() {
        let t = Tiles::for_network(4, 0);
        let mut covered = 0u64;
        for i in 0..t.count() {
            let (x0, x1, y0, y1) = t.image_rect(i, 641, 479);
            covered += ((x1 - x0) * (y1 - y0)) as u64;
        }
        assert_eq!(covered, 641 * 479);
    }
}
