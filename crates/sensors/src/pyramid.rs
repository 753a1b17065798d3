//! A min/max mip pyramid over heightfield cells, for empty-space skipping in the
//! ray marcher: a ray segment that stays above a node's maximum (or below its
//! minimum) over the node's footprint cannot cross the surface inside it.

/// One level: node `(r, c)` covers cells `[r·2^k, (r+1)·2^k) × [c·2^k, (c+1)·2^k)`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Level {
    /// Nodes along x (columns).
    pub cols: usize,
    /// Nodes along y (rows).
    pub rows: usize,
    /// `[min, max]` height of every node, row-major.
    pub bounds: Vec<[f32; 2]>,
}

/// Levels from the cells (level 0) up to a single node covering the whole grid.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct MinMaxPyramid {
    pub levels: Vec<Level>,
}

impl MinMaxPyramid {
    /// Builds the pyramid of a row-major `rows × cols` sample grid.
    pub fn new(rows: usize, cols: usize, heights: &[f32]) -> Self {
        let (cr, cc) = (rows - 1, cols - 1);
        let mut bounds = Vec::with_capacity(cr * cc);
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
                bounds.push([lo, hi]);
            }
        }
        let mut levels = vec![Level { cols: cc, rows: cr, bounds }];
        while levels.last().is_some_and(|l| l.cols > 1 || l.rows > 1) {
            let below = levels.last().unwrap();
            let (rows, cols) = (below.rows.div_ceil(2), below.cols.div_ceil(2));
            let mut bounds = vec![[f32::INFINITY, f32::NEG_INFINITY]; rows * cols];
            for r in 0..below.rows {
                for c in 0..below.cols {
                    let [lo, hi] = below.bounds[r * below.cols + c];
                    let b = &mut bounds[(r / 2) * cols + c / 2];
                    b[0] = b[0].min(lo);
                    b[1] = b[1].max(hi);
                }
            }
            levels.push(Level { cols, rows, bounds });
        }
        Self { levels }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_node_holds_global_bounds() {
        // 4×5 samples → 3×4 cells → 2×2 → 1×1.
        let h: Vec<f32> = (0..20).map(|i| (i as f32 * 1.7).sin()).collect();
        let p = MinMaxPyramid::new(4, 5, &h);
        assert_eq!(p.levels.len(), 3);
        let top = p.levels[2].bounds[0];
        let lo = h.iter().copied().fold(f32::INFINITY, f32::min);
        let hi = h.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        assert_eq!(top, [lo, hi]);
        // Cell (1, 2) spans samples rows 1–2, cols 2–3.
        let cell = p.levels[0].bounds[4 + 2];
        let four = [h[7], h[8], h[12], h[13]];
        assert_eq!(cell[1], four.iter().copied().fold(f32::NEG_INFINITY, f32::max));
    }
}
