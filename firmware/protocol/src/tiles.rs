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
}

impl Tiles {
    /// The grid for a network of `nodes` nodes with the root at `root`: `rows` is the
    /// largest divisor of `nodes` not above √nodes (4 nodes: 2 × 2; 27: 9 × 3).
    pub fn for_network(nodes: u32, root: u32) -> Tiles {
        let n = nodes.clamp(1, MAX_NODES as u32);
        let mut rows = 1;
        let mut d = 1;
        while d * d <= n {
            if n % d == 0 {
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
        Tiles { cols, rows, owner }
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

#[cfg(test)]
mod tests {
    use super::*;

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
