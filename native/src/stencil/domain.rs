//! Topology of the voxel domain.
//!
//! Interior nodes (inside the cage) carry unknowns and are numbered 0..n; every vector over them has one
//! extra all-zero row n (the sentinel) that neighbour tables point at for non-interior neighbours, so the
//! hot loops never branch. The exterior layer = outside nodes with an interior node among their 26
//! neighbours: it carries boundary data (the compact stencil reads face and edge neighbours, trilinear
//! sampling reads corners). Grid lines: maximal runs of interior nodes along each axis, where the tridiagonal
//! Padé gradient relations live.

use crate::voxel::Grid;

pub const NONE: u32 = u32::MAX;
pub const EXT: u32 = 1 << 31;

/// Face neighbour offsets in the order -x, +x, -y, +y, -z, +z.
pub const FACES: [[i64; 3]; 6] = [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]];

/// The 12 edge neighbours.
pub const EDGES: [[i64; 3]; 12] = [
    [-1, -1, 0], [1, -1, 0], [-1, 1, 0], [1, 1, 0],
    [-1, 0, -1], [1, 0, -1], [-1, 0, 1], [1, 0, 1],
    [0, -1, -1], [0, 1, -1], [0, -1, 1], [0, 1, 1],
];

#[derive(Debug, Clone)]
pub struct Lines {
    /// Interior ids, segment after segment, each ordered along +axis.
    pub order: Vec<u32>,
    /// Segment s is order[starts[s]..starts[s+1]].
    pub starts: Vec<u32>,
    pub max_len: usize,
    /// Position of each interior node within its segment (entry n, the sentinel, is 0): the Thomas
    /// coefficients of a node depend on it alone, which lets a line solve run as sweeps in node order.
    pub pos: Vec<u16>,
}

impl Lines {
    /// The segments (maximal runs of interior nodes along the axis), each as its interior ids in order.
    pub fn runs(&self) -> impl Iterator<Item = &[u32]> {
        self.starts.windows(2).map(|w| &self.order[w[0] as usize..w[1] as usize])
    }
}

#[derive(Debug, Clone)]
pub struct Domain {
    pub grid: Grid,
    /// Box index of each interior node.
    pub interior: Vec<u32>,
    /// Box index of each exterior-layer node.
    pub exterior: Vec<u32>,
    /// Whether an exterior node is a face neighbour of an interior node: only there does the scheme read
    /// the gradient (edge and corner neighbours need the value alone).
    pub exterior_needs_gradient: Vec<bool>,
    /// Per box node: interior id, `EXT | exterior id`, or `NONE`.
    pub code: Vec<u32>,
    /// Face neighbours of each interior node (interior id or the sentinel `n`).
    pub faces: Vec<[u32; 6]>,
    pub edges: Vec<[u32; 12]>,
    pub lines: [Lines; 3],
    /// First interior id of every z plane that has one, then n: ids follow the box order, so a plane is
    /// one id range (`stencil::stokes` and the multigrid stream plane by plane).
    pub planes: Vec<u32>,
}

impl Domain {
    pub fn new(grid: Grid, inside: &[bool]) -> Domain {
        let [nx, ny, nz] = grid.dims;
        let mut code = vec![NONE; grid.len()];
        let mut interior = Vec::new();
        for (b, &ins) in inside.iter().enumerate() {
            if ins {
                let [i, j, k] = grid.coords(b);
                // Padding guarantees this; keep the invariant explicit since the stencils rely on it.
                assert!(i > 0 && j > 0 && k > 0 && i + 1 < nx && j + 1 < ny && k + 1 < nz);
                code[b] = interior.len() as u32;
                interior.push(b as u32);
            }
        }
        let mut exterior = Vec::new();
        for b in 0..grid.len() {
            if code[b] != NONE {
                continue;
            }
            let [i, j, k] = grid.coords(b).map(|c| c as i64);
            let mut near = false;
            'n: for dk in -1..=1 {
                for dj in -1..=1 {
                    for di in -1..=1 {
                        let (a, bb, c) = (i + di, j + dj, k + dk);
                        if a < 0 || bb < 0 || c < 0 || a >= nx as i64 || bb >= ny as i64 || c >= nz as i64 {
                            continue;
                        }
                        let nb = grid.index(a as usize, bb as usize, c as usize);
                        if inside[nb] {
                            near = true;
                            break 'n;
                        }
                    }
                }
            }
            if near {
                code[b] = EXT | exterior.len() as u32;
                exterior.push(b as u32);
            }
        }
        let exterior_needs_gradient = exterior
            .iter()
            .map(|&b| {
                let [i, j, k] = grid.coords(b as usize).map(|c| c as i64);
                FACES.iter().any(|d| {
                    let (a, bb, c) = (i + d[0], j + d[1], k + d[2]);
                    a >= 0 && bb >= 0 && c >= 0 && a < nx as i64 && bb < ny as i64 && c < nz as i64
                        && inside[grid.index(a as usize, bb as usize, c as usize)]
                })
            })
            .collect();
        let n = interior.len() as u32;
        let local = |b: usize, d: [i64; 3]| -> u32 {
            let [i, j, k] = grid.coords(b).map(|c| c as i64);
            let nb = grid.index((i + d[0]) as usize, (j + d[1]) as usize, (k + d[2]) as usize);
            let c = code[nb];
            if c & EXT == 0 && c != NONE { c } else { n }
        };
        let faces: Vec<[u32; 6]> =
            interior.iter().map(|&b| std::array::from_fn(|f| local(b as usize, FACES[f]))).collect();
        let edges: Vec<[u32; 12]> =
            interior.iter().map(|&b| std::array::from_fn(|e| local(b as usize, EDGES[e]))).collect();
        let lines = std::array::from_fn(|a| {
            let mut order = Vec::with_capacity(interior.len());
            let mut starts = vec![0u32];
            let mut max_len = 0;
            let mut pos = vec![0u16; interior.len() + 1];
            for id in 0..interior.len() {
                if faces[id][2 * a] != n {
                    continue; // not the first node of its run
                }
                let mut cur = id as u32;
                let begin = order.len();
                while cur != n {
                    // Grid axes are far below 65,536 nodes (the resolution is capped long before).
                    pos[cur as usize] = u16::try_from(order.len() - begin).expect("grid line longer than 65,535 nodes");
                    order.push(cur);
                    cur = faces[cur as usize][2 * a + 1];
                }
                max_len = max_len.max(order.len() - begin);
                starts.push(order.len() as u32);
            }
            Lines { order, starts, max_len, pos }
        });
        let mut planes: Vec<u32> = (0..interior.len())
            .filter(|&i| i == 0 || grid.coords(interior[i] as usize)[2] != grid.coords(interior[i - 1] as usize)[2])
            .map(|i| i as u32)
            .collect();
        planes.push(n);
        Domain { grid, interior, exterior, exterior_needs_gradient, code, faces, edges, lines, planes }
    }

    #[inline]
    pub fn n(&self) -> usize {
        self.interior.len()
    }

    /// Code of the node at box index `b` displaced by `d`.
    #[inline]
    pub fn code_at(&self, b: usize, d: [i64; 3]) -> u32 {
        let s = self.grid.strides();
        let nb = b as isize + d[0] as isize * s[0] + d[1] as isize * s[1] + d[2] as isize * s[2];
        self.code[nb as usize]
    }
}
