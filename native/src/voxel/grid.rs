//! Regular node grid around the cage.
//!
//! `resolution` = cells across the cage's longest bounding-box extent, so h = longest extent / resolution.
//! Two padding nodes on every side hold the exterior layer the compact stencil and trilinear sampling read.
//! Node (i, j, k) sits at origin + h (i, j, k); box index = i + nx (j + ny k).

use glam::DVec3;

pub const PAD: usize = 2;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Grid {
    pub origin: [f64; 3],
    pub h: f64,
    pub dims: [usize; 3],
}

impl Grid {
    pub fn around(lo: DVec3, hi: DVec3, resolution: usize) -> Grid {
        let ext = hi - lo;
        let h = ext.max_element() / resolution as f64;
        let mut dims = [0; 3];
        let mut origin = [0.0; 3];
        for a in 0..3 {
            // At least half a cell more than the extent, centred: the box's faces then sit between a quarter
            // and three quarters of a cell from the nodes, so no node lies on an axis-aligned cage face
            // (flat bottoms, box cages), where a 1e-8 move of the cage would flip a whole plane of nodes
            // between inside and outside and the weights with it.
            let cells = (ext[a] / h + 0.5 - 1e-9).ceil().max(1.0) as usize;
            dims[a] = cells + 1 + 2 * PAD;
            // Centre the cage in the box so both sides get the same clearance.
            let span = (dims[a] - 1) as f64 * h;
            origin[a] = lo[a] - 0.5 * (span - ext[a]);
        }
        Grid { origin, h, dims }
    }

    /// The grid every grid method binds `cage_vertices` on at `resolution` (the cage's bounding box, as
    /// [`Grid::around`]): what a caller needs to know which cells its points fall in before binding them
    /// (a deformation field keeps the rows of the cells its geometry touches).
    pub fn for_cage(cage_vertices: &[DVec3], resolution: usize) -> crate::Result<Grid> {
        use crate::options::{DEFAULT_RESOLUTION, MAX_RESOLUTION, MIN_RESOLUTION};
        if !(MIN_RESOLUTION..=MAX_RESOLUTION).contains(&resolution) {
            return Err(crate::Error::OutOfRange(crate::Limit::Resolution {
                value: resolution,
                min: MIN_RESOLUTION,
                max: MAX_RESOLUTION,
                default: DEFAULT_RESOLUTION,
            }));
        }
        let (lo, hi) = crate::base::bbox(cage_vertices);
        if !(hi - lo).is_finite() || (hi - lo).max_element() <= 0.0 {
            return Err(crate::Error::NoVolume { flat: crate::Flatness::Point });
        }
        Ok(Grid::around(lo, hi, resolution))
    }

    #[inline]
    pub fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    #[inline]
    pub fn index(&self, i: usize, j: usize, k: usize) -> usize {
        i + self.dims[0] * (j + self.dims[1] * k)
    }

    #[inline]
    pub fn coords(&self, idx: usize) -> [usize; 3] {
        let i = idx % self.dims[0];
        let j = (idx / self.dims[0]) % self.dims[1];
        let k = idx / (self.dims[0] * self.dims[1]);
        [i, j, k]
    }

    #[inline]
    pub fn position(&self, i: i64, j: i64, k: i64) -> DVec3 {
        DVec3::new(
            self.origin[0] + self.h * i as f64,
            self.origin[1] + self.h * j as f64,
            self.origin[2] + self.h * k as f64,
        )
    }

    /// Box-index stride of each axis.
    #[inline]
    pub fn strides(&self) -> [isize; 3] {
        [1, self.dims[0] as isize, (self.dims[0] * self.dims[1]) as isize]
    }

    /// The 8 corners of the cell holding x, as grid coordinates that may lie outside the box, each with its
    /// trilinear weight; corner c is offset by (c & 1, c >> 1 & 1, c >> 2 & 1).
    pub fn cell_corners(&self, x: DVec3) -> [([i64; 3], f64); 8] {
        let t = [0, 1, 2].map(|a| (x[a] - self.origin[a]) / self.h);
        let base = t.map(|v| v.floor() as i64);
        let fr = [0, 1, 2].map(|a| t[a] - base[a] as f64);
        std::array::from_fn(|c| {
            let o = [c & 1, (c >> 1) & 1, (c >> 2) & 1];
            let w: f64 = (0..3).map(|a| if o[a] == 1 { fr[a] } else { 1.0 - fr[a] }).product();
            ([0, 1, 2].map(|a| base[a] + o[a] as i64), w)
        })
    }

    /// Box index of grid coordinates q, or `None` outside the box.
    #[inline]
    pub fn box_index(&self, q: [i64; 3]) -> Option<usize> {
        (0..3)
            .all(|a| q[a] >= 0 && (q[a] as usize) < self.dims[a])
            .then(|| self.index(q[0] as usize, q[1] as usize, q[2] as usize))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_of_size_extent_over_resolution_with_the_box_off_the_nodes() {
        let g = Grid::around(DVec3::ZERO, DVec3::new(2.0, 1.0, 0.5), 16);
        // Each extent is a whole number of cells here (16, 8, 4): one more cell, so its faces sit half a cell
        // from the nodes on both sides.
        assert_eq!(g.dims, [17 + 1 + 2 * PAD, 9 + 1 + 2 * PAD, 5 + 1 + 2 * PAD]);
        assert!((g.h - 0.125).abs() < 1e-15);
        let p = g.position(PAD as i64, PAD as i64, PAD as i64);
        assert!((p - DVec3::splat(-0.0625)).length() < 1e-12);
        assert_eq!(g.coords(g.index(3, 4, 5)), [3, 4, 5]);
        // Any extent: both faces between a quarter and three quarters of a cell from the nearest node.
        for ext in [0.3, 0.77, 1.0, 1.5, 1.9, 2.0] {
            let g = Grid::around(DVec3::ZERO, DVec3::new(2.0, ext, 0.1), 16);
            for face in [0.0, ext] {
                let f = (face - g.origin[1]) / g.h;
                let off = (f - f.round()).abs();
                assert!((0.25 - 1e-9..=0.5).contains(&off), "extent {ext}, face {face}: {off} of a cell");
            }
        }
    }
}
