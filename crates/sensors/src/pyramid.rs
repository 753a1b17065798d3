//! A min/max mip pyramid over heightfield cells, for empty-space skipping in the
//! ray marcher: a ray segment that stays above a node's maximum (or below its
//! minimum) over the node's footprint cannot cross the surface inside it.

/// Most levels a pyramid can have (a grid of 2^31 cells a side).
const MAX_LEVELS: usize = 32;

/// Levels from the cells (level 0) up to a single node covering the whole grid;
/// node `(r, c)` of level `k` covers cells `[r·2^k, (r+1)·2^k) × [c·2^k, (c+1)·2^k)`.
/// All levels live in one array so a lookup is one offset and one load.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct MinMaxPyramid {
    /// `[min − slack, max + slack]` of every node, level by level, row-major.
    bounds: Vec<[f32; 2]>,
    /// Per level: offset into `bounds`, nodes along x, nodes along y.
    info: [[usize; 3]; MAX_LEVELS],
    levels: usize,
    /// Grid constants the marcher needs per ray, precomputed.
    pub grid: GridConsts,
}

/// Per-grid constants of the ray marcher (grid units: 1 = one cell).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct GridConsts {
    /// 1 / cell size (1/m).
    pub inv_cell: f32,
    /// World (x, y) of sample (0, 0), in metres.
    pub min_x: f32,
    pub min_y: f32,
    /// Last column and row index as floats: the grid spans u ∈ [0, max_u], v ∈ [0, max_v].
    pub max_u: f32,
    pub max_v: f32,
    /// Height range of the whole grid, with slack (metres).
    pub z_lo: f32,
    pub z_hi: f32,
}

impl MinMaxPyramid {
    /// Builds the pyramid of a row-major `rows × cols` sample grid. Bounds are
    /// widened by `slack` metres so rounding never skips a node a ray touches.
    pub fn new(rows: usize, cols: usize, cell: f32, heights: &[f32], slack: f32) -> Self {
        let (mut cr, mut cc) = (rows - 1, cols - 1);
        let mut bounds = Vec::with_capacity(cr * cc * 4 / 3 + 64);
        for r in 0..cr {
            for c in 0..cc {
                let h = [
                    heights[r * cols + c],
                    heights[r * cols + c + 1],
                    heights[(r + 1) * cols + c],
                    heights[(r + 1) * cols + c + 1],
                ];
                let lo = h.iter().copied().fold(f32::INFINITY, f32::min);
                let hi = h.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                bounds.push([lo - slack, hi + slack]);
            }
        }
        let lo = heights.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = heights.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let grid = GridConsts {
            inv_cell: 1.0 / cell,
            min_x: -0.5 * cc as f32 * cell,
            min_y: -0.5 * cr as f32 * cell,
            max_u: cc as f32,
            max_v: cr as f32,
            z_lo: lo - slack,
            z_hi: hi + slack,
        };
        let mut p = Self {
            bounds,
            info: [[0; 3]; MAX_LEVELS],
            levels: 1,
            grid,
        };
        p.info[0] = [0, cc, cr];
        while cc > 1 || cr > 1 {
            let (below, bc, br) = (p.info[p.levels - 1][0], cc, cr);
            (cc, cr) = (cc.div_ceil(2), cr.div_ceil(2));
            let start = p.bounds.len();
            p.bounds
                .resize(start + cc * cr, [f32::INFINITY, f32::NEG_INFINITY]);
            for r in 0..br {
                for c in 0..bc {
                    let [lo, hi] = p.bounds[below + r * bc + c];
                    let b = &mut p.bounds[start + (r / 2) * cc + c / 2];
                    b[0] = b[0].min(lo);
                    b[1] = b[1].max(hi);
                }
            }
            p.info[p.levels] = [start, cc, cr];
            p.levels += 1;
        }
        p
    }

    /// Number of levels (the top one has a single node).
    #[inline(always)]
    pub fn levels(&self) -> usize {
        self.levels
    }

    /// Nodes along x and y at level `k`.
    #[inline(always)]
    pub fn dims(&self, k: usize) -> (usize, usize) {
        (self.info[k][1], self.info[k][2])
    }

    /// Level 0 (the cells) as a slice, with its columns and rows.
    #[inline(always)]
    pub fn cells(&self) -> (&[[f32; 2]], usize, usize) {
        let [_, cols, rows] = self.info[0];
        (&self.bounds[..cols * rows], cols, rows)
    }

    /// `[min, max]` (with slack) of node (row `j`, col `i`) at level `k`.
    #[inline(always)]
    pub fn node(&self, k: usize, i: usize, j: usize) -> [f32; 2] {
        let [offset, cols, _] = self.info[k];
        self.bounds[offset + j * cols + i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_node_holds_global_bounds() {
        // 4×5 samples → 3×4 cells → 2×2 → 1×1.
        let h: Vec<f32> = (0..20).map(|i| (i as f32 * 1.7).sin()).collect();
        let p = MinMaxPyramid::new(4, 5, 1.0, &h, 0.0);
        assert_eq!(p.levels(), 3);
        assert_eq!(p.dims(1), (2, 2));
        let lo = h.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = h.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        assert_eq!(p.node(2, 0, 0), [lo, hi]);
        // Cell (row 1, col 2) spans samples rows 1–2, cols 2–3.
        let four = [h[7], h[8], h[12], h[13]];
        assert_eq!(
            p.node(0, 2, 1)[1],
            four.iter().copied().fold(f32::NEG_INFINITY, f32::max)
        );
        // Node (row 0, col 1) of level 1 covers cells rows 0–1, cols 2–3.
        let mut hi = f32::NEG_INFINITY;
        for r in 0..2 {
            for c in 2..4 {
                hi = hi.max(p.node(0, c, r)[1]);
            }
        }
        assert_eq!(p.node(1, 1, 0)[1], hi);
    }
}
