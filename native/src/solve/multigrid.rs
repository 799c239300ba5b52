//! Geometric multigrid for the 7-point Laplacian on the voxel mask (homogeneous Dirichlet outside).
//!
//! Level 0 is the interior of the domain; a coarse node (I,J,K) sits at fine node (2I,2J,2K) and is
//! active when any fine node it prolongs to is active. Prolongation is trilinear onto active fine nodes,
//! restriction is its exact transpose, and the coarse operator is rediscretised with the Galerkin scale
//! (x2 per level in 3D). Smoothing is red-black Gauss-Seidel, red-black before the coarse correction and
//! black-red after, and the coarsest level gets symmetric sweeps: the V-cycle is a fixed symmetric
//! positive definite operator, as CG needs of a preconditioner.

use crate::stencil::domain::Domain;
use crate::stencil::stokes::{zeros, Row};
use crate::stencil::LANES;

pub struct Level {
    n: usize,
    nbr: Vec<[u32; 6]>,
    colors: [Vec<u32>; 2],
    scale: f64,
    /// Prolongation from level+1 into this level: up to 8 parents per active node (sentinel-padded).
    parents: Vec<[u32; 8]>,
    weights: Vec<[f64; 8]>,
}

pub struct Hierarchy {
    pub levels: Vec<Level>,
    pub pre: usize,
    pub post: usize,
    pub coarse_sweeps: usize,
    pub inner: usize,
}

/// Per-thread scratch, one set of vectors per level.
pub struct Workspace {
    u: Vec<Vec<Row>>,
    f: Vec<Vec<Row>>,
    r: Vec<Vec<Row>>,
}

impl Hierarchy {
    pub fn new(dom: &Domain) -> Hierarchy {
        let mut coords: Vec<[usize; 3]> = dom.interior.iter().map(|&b| dom.grid.coords(b as usize)).collect();
        let mut dims = dom.grid.dims;
        let mut levels = vec![Level {
            n: dom.n(),
            nbr: dom.faces.clone(),
            colors: colors(&coords),
            scale: 1.0,
            parents: Vec::new(),
            weights: Vec::new(),
        }];
        loop {
            let fine_n = coords.len();
            if fine_n <= 64 || dims.iter().all(|&d| d <= 3) || levels.len() >= 12 {
                break;
            }
            let cd = dims.map(|d| d / 2 + 1);
            let cidx = |c: [usize; 3]| c[0] + cd[0] * (c[1] + cd[1] * c[2]);
            let mut map = vec![u32::MAX; cd[0] * cd[1] * cd[2]];
            for c in &coords {
                for p in parent_coords(*c) {
                    map[cidx(p.0)] = 0;
                }
            }
            let mut ccoords = Vec::new();
            for k in 0..cd[2] {
                for j in 0..cd[1] {
                    for i in 0..cd[0] {
                        let b = cidx([i, j, k]);
                        if map[b] == 0 {
                            map[b] = ccoords.len() as u32;
                            ccoords.push([i, j, k]);
                        }
                    }
                }
            }
            let nc = ccoords.len() as u32;
            if nc as usize * 10 > fine_n * 9 {
                break; // coarsening no longer pays (very thin domain)
            }
            // Prolongation into the current finest-so-far level.
            let last = levels.last_mut().unwrap();
            for c in &coords {
                let mut p = [nc; 8];
                let mut w = [0.0; 8];
                for (q, (pc, pw)) in parent_coords(*c).into_iter().enumerate() {
                    p[q] = map[cidx(pc)];
                    w[q] = pw;
                }
                last.parents.push(p);
                last.weights.push(w);
            }
            let look = |c: [usize; 3], d: [i64; 3]| -> u32 {
                let q = [c[0] as i64 + d[0], c[1] as i64 + d[1], c[2] as i64 + d[2]];
                if q.iter().zip(cd.iter()).any(|(&v, &m)| v < 0 || v >= m as i64) {
                    return nc;
                }
                let id = map[cidx([q[0] as usize, q[1] as usize, q[2] as usize])];
                if id == u32::MAX { nc } else { id }
            };
            let nbr = ccoords
                .iter()
                .map(|c| std::array::from_fn(|f| look(*c, crate::stencil::domain::FACES[f])))
                .collect();
            let scale = last.scale * 2.0;
            levels.push(Level { n: nc as usize, nbr, colors: colors(&ccoords), scale, parents: Vec::new(), weights: Vec::new() });
            coords = ccoords;
            dims = cd;
        }
        // V(3,3): measured on the armadillo at 64, fewer sweeps cost more outer CG iterations than they save.
        Hierarchy { levels, pre: 3, post: 3, coarse_sweeps: 16, inner: 1 }
    }

    pub fn workspace(&self) -> Workspace {
        Workspace {
            u: self.levels.iter().map(|l| zeros(l.n)).collect(),
            f: self.levels.iter().map(|l| zeros(l.n)).collect(),
            r: self.levels.iter().map(|l| zeros(l.n)).collect(),
        }
    }

    /// Finest-level operator y = L x (scale 1: 6x − Σ_F x).
    pub fn apply(&self, x: &[Row], y: &mut [Row]) {
        residual(&self.levels[0], x, None, y);
    }

    /// z ≈ L⁻¹ r by one V-cycle (z is overwritten).
    pub fn vcycle(&self, r: &[Row], z: &mut [Row], ws: &mut Workspace) {
        ws.f[0].copy_from_slice(r);
        self.cycle(0, ws);
        z.copy_from_slice(&ws.u[0]);
        // Further cycles as a stationary iteration z += V(r - L z): still symmetric, more accurate.
        for _ in 1..self.inner {
            residual(&self.levels[0], z, Some(r), &mut ws.f[0]);
            self.cycle(0, ws);
            for (zi, ui) in z.iter_mut().zip(&ws.u[0]) {
                for c in 0..LANES {
                    zi[c] += ui[c];
                }
            }
        }
    }

    fn cycle(&self, l: usize, ws: &mut Workspace) {
        let lev = &self.levels[l];
        ws.u[l].iter_mut().for_each(|v| *v = [0.0; LANES]);
        if l + 1 == self.levels.len() {
            for _ in 0..self.coarse_sweeps {
                gs(lev, &mut ws.u[l], &ws.f[l], 0);
                gs(lev, &mut ws.u[l], &ws.f[l], 1);
                gs(lev, &mut ws.u[l], &ws.f[l], 1);
                gs(lev, &mut ws.u[l], &ws.f[l], 0);
            }
            return;
        }
        for _ in 0..self.pre {
            gs(lev, &mut ws.u[l], &ws.f[l], 0);
            gs(lev, &mut ws.u[l], &ws.f[l], 1);
        }
        {
            let (u, f, r) = (&ws.u[l], &ws.f[l], &mut ws.r[l]);
            residual(lev, u, Some(f), r);
        }
        // Restrict (transpose of prolongation).
        {
            let (fine_r, coarse_f) = (&ws.r[l], &mut ws.f[l + 1]);
            coarse_f.iter_mut().for_each(|v| *v = [0.0; LANES]);
            for i in 0..lev.n {
                for q in 0..8 {
                    let p = lev.parents[i][q] as usize;
                    let w = lev.weights[i][q];
                    for c in 0..LANES {
                        coarse_f[p][c] += w * fine_r[i][c];
                    }
                }
            }
            let nc = coarse_f.len() - 1;
            coarse_f[nc] = [0.0; LANES];
        }
        self.cycle(l + 1, ws);
        {
            let (head, tail) = ws.u.split_at_mut(l + 1);
            let (u, uc) = (&mut head[l], &tail[0]);
            for i in 0..lev.n {
                for q in 0..8 {
                    let p = lev.parents[i][q] as usize;
                    let w = lev.weights[i][q];
                    for c in 0..LANES {
                        u[i][c] += w * uc[p][c];
                    }
                }
            }
        }
        for _ in 0..self.post {
            gs(lev, &mut ws.u[l], &ws.f[l], 1);
            gs(lev, &mut ws.u[l], &ws.f[l], 0);
        }
    }
}

fn colors(coords: &[[usize; 3]]) -> [Vec<u32>; 2] {
    let mut c = [Vec::new(), Vec::new()];
    for (i, x) in coords.iter().enumerate() {
        c[(x[0] + x[1] + x[2]) % 2].push(i as u32);
    }
    c
}

/// Coarse parents of fine node c with trilinear weights (1 per even axis, 1/2 + 1/2 per odd axis).
fn parent_coords(c: [usize; 3]) -> Vec<([usize; 3], f64)> {
    let axis = |v: usize| -> Vec<(usize, f64)> {
        if v % 2 == 0 { vec![(v / 2, 1.0)] } else { vec![((v - 1) / 2, 0.5), ((v + 1) / 2, 0.5)] }
    };
    let (a, b, d) = (axis(c[0]), axis(c[1]), axis(c[2]));
    let mut out = Vec::with_capacity(8);
    for &(k, wk) in &d {
        for &(j, wj) in &b {
            for &(i, wi) in &a {
                out.push(([i, j, k], wi * wj * wk));
            }
        }
    }
    out
}

/// One Gauss-Seidel pass over one colour.
#[inline]
fn gs(lev: &Level, u: &mut [Row], f: &[Row], color: usize) {
    let inv = 1.0 / lev.scale;
    for &i in &lev.colors[color] {
        let i = i as usize;
        let nb = &lev.nbr[i];
        let mut s = [0.0; LANES];
        for c in 0..LANES {
            s[c] = (f[i][c] * inv
                + u[nb[0] as usize][c] + u[nb[1] as usize][c] + u[nb[2] as usize][c]
                + u[nb[3] as usize][c] + u[nb[4] as usize][c] + u[nb[5] as usize][c])
                * (1.0 / 6.0);
        }
        u[i] = s;
    }
}

/// r = f − L u (or r = L u when f is None).
fn residual(lev: &Level, u: &[Row], f: Option<&[Row]>, r: &mut [Row]) {
    for i in 0..lev.n {
        let nb = &lev.nbr[i];
        for c in 0..LANES {
            let lu = lev.scale
                * (6.0 * u[i][c]
                    - (u[nb[0] as usize][c] + u[nb[1] as usize][c] + u[nb[2] as usize][c]
                        + u[nb[3] as usize][c] + u[nb[4] as usize][c] + u[nb[5] as usize][c]));
            r[i][c] = match f {
                Some(f) => f[i][c] - lu,
                None => lu,
            };
        }
    }
    let n = r.len() - 1;
    r[n] = [0.0; LANES];
}

