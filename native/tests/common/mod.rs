//! Shared helpers for the integration tests.
#![allow(dead_code)]
use std::path::PathBuf;

/// The reason every test that needs the shipped models carries: `#[ignore = "needs ../shared/data"]` shows
/// in cargo's output as `ignored, needs ../shared/data`, and scripts/test.sh runs them (`--include-ignored`)
/// when the data are there, as in CI.
pub const NEEDS_DATA: &str = "needs ../shared/data";

/// `../shared/data` from the project root. Only tests marked `#[ignore = "needs ../shared/data"]` call it, so
/// it runs only when asked for; then a missing folder is a failure that says where it was looked for.
pub fn data_dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    assert!(
        d.join("MANIFEST.json").exists(),
        "../shared/data not found at {}: this test checks the shipped models; put the data beside the project \
         (scripts/test.sh then runs it) or leave it ignored",
        d.display()
    );
    d
}

pub fn load(dir: &std::path::Path, name: &str) -> (Vec<[f64; 3]>, Vec<Vec<i64>>) {
    let m = stokes_cage::read_obj(&dir.join(name)).unwrap();
    let f = m.faces.iter().map(|f| f.iter().map(|&i| i as i64).collect()).collect();
    (m.vertices, f)
}

pub fn cube() -> (Vec<[f64; 3]>, Vec<Vec<i64>>) {
    let v = (0..8).map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64]).collect();
    let f = vec![vec![0, 2, 3, 1], vec![4, 5, 7, 6], vec![0, 1, 5, 4], vec![2, 6, 7, 3], vec![0, 4, 6, 2], vec![1, 3, 7, 5]];
    (v, f)
}

pub fn diag(points: &[[f64; 3]]) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    ((0..3).map(|a| (hi[a] - lo[a]).powi(2)).sum::<f64>()).sqrt()
}

/// max_i |Σ_l w_il c_l − p_i| / diag(points)
pub fn linear_precision_error(w: &ndarray::Array2<f64>, cage: &[[f64; 3]], points: &[[f64; 3]]) -> f64 {
    let c = ndarray::Array2::from_shape_fn((cage.len(), 3), |(i, a)| cage[i][a]);
    let p = w.dot(&c);
    let mut e: f64 = 0.0;
    for (i, q) in points.iter().enumerate() {
        for a in 0..3 {
            e = e.max((p[(i, a)] - q[a]).abs());
        }
    }
    e / diag(points)
}

/// A unit icosphere subdivided `levels` times (each triangle into four, midpoints pushed to the sphere),
/// scaled by `radius` about `centre`: a closed, outward triangle cage of 10·4^levels + 2 vertices.
pub fn icosphere(levels: usize, radius: f64, centre: [f64; 3]) -> (Vec<[f64; 3]>, Vec<Vec<i64>>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<[f64; 3]> = vec![
        [-1.0, t, 0.0], [1.0, t, 0.0], [-1.0, -t, 0.0], [1.0, -t, 0.0], [0.0, -1.0, t], [0.0, 1.0, t],
        [0.0, -1.0, -t], [0.0, 1.0, -t], [t, 0.0, -1.0], [t, 0.0, 1.0], [-t, 0.0, -1.0], [-t, 0.0, 1.0],
    ];
    let unit = |p: [f64; 3]| {
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        [p[0] / n, p[1] / n, p[2] / n]
    };
    v.iter_mut().for_each(|p| *p = unit(*p));
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6],
        [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
        [8, 6, 7], [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mids = std::collections::HashMap::new();
        let mut mid = |a: usize, b: usize, v: &mut Vec<[f64; 3]>| {
            *mids.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(unit(std::array::from_fn(|k| v[a][k] + v[b][k])));
                v.len() - 1
            })
        };
        f = f
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (mid(a, b, &mut v), mid(b, c, &mut v), mid(c, a, &mut v));
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    let v = v.iter().map(|p| std::array::from_fn(|k| centre[k] + radius * p[k])).collect();
    (v, f.iter().map(|t| t.iter().map(|&i| i as i64).collect()).collect())
}

/// The generated stand-in for a shipped model: a bumpy, slightly stretched blob (an icosphere of
/// `levels` subdivisions, 0.55 to 0.8 from the centre) inside an icosphere cage of radius 1 with 42
/// vertices, off-centre so that nothing is symmetric about the grid. Returns (cage vertices, cage faces,
/// mesh vertices).
pub fn blob_in_cage(levels: usize) -> (Vec<[f64; 3]>, Vec<Vec<i64>>, Vec<[f64; 3]>) {
    let (cv, cf) = icosphere(1, 1.0, [0.03, -0.02, 0.01]);
    let (u, _) = icosphere(levels, 1.0, [0.0; 3]);
    let mv = u
        .iter()
        .map(|p| {
            let r = 0.62 + 0.08 * (5.0 * p[0]).sin() * (4.0 * p[1]).cos() + 0.05 * (7.0 * p[2]).sin();
            [r * p[0] * 1.1, r * p[1] * 0.95, r * p[2]]
        })
        .collect();
    (cv, cf, mv)
}
