//! Exact reference: assemble the coupled SPD matrix M over all interior unknowns (φ, g_x, g_y, g_z) and
//! factor it once with faer's supernodal sparse Cholesky; every handle block is then one multi-column
//! back-substitution. Fill grows fast (about 3 GB at 64³), so this is for small grids and for checking the
//! iterative solver.

use crate::stencil::stokes::coupled_triplets;
use crate::stencil::{zeros, Domain, Row, LANES};
use faer::linalg::solvers::Solve;
use faer::Mat;
use faer::sparse::{SparseColMat, Triplet};
use faer::Side;

pub struct Direct {
    n: usize,
    llt: faer::sparse::linalg::solvers::Llt<usize, f64>,
}

impl Direct {
    pub fn factor(dom: &Domain) -> crate::Result<Direct> {
        let n = dom.n();
        let trip: Vec<Triplet<usize, usize, f64>> =
            coupled_triplets(dom).into_iter().map(|(r, c, v)| Triplet::new(r, c, v)).collect();
        let m = SparseColMat::<usize, f64>::try_new_from_triplets(4 * n, 4 * n, &trip)
            .map_err(|e| crate::Error::Internal(format!("sparse assembly failed: {e:?}")))?;
        let llt = m.sp_cholesky(Side::Lower).map_err(|e| {
            crate::Error::Internal(format!("Cholesky of the compact system failed ({e:?}); the matrix must be SPD"))
        })?;
        Ok(Direct { n, llt })
    }

    /// Solves one block: returns φ and g.
    pub fn solve(&self, bphi: &[Row], bg: &[Vec<Row>; 3]) -> (Vec<Row>, [Vec<Row>; 3]) {
        let n = self.n;
        let mut rhs = Mat::<f64>::from_fn(4 * n, LANES, |r, l| if r < n { bphi[r][l] } else { bg[r / n - 1][r % n][l] });
        self.llt.solve_in_place(rhs.as_mut());
        let mut phi = zeros(n);
        let mut g = [zeros(n), zeros(n), zeros(n)];
        for i in 0..n {
            for l in 0..LANES {
                phi[i][l] = rhs[(i, l)];
                for a in 0..3 {
                    g[a][i][l] = rhs[((1 + a) * n + i, l)];
                }
            }
        }
        (phi, g)
    }
}
