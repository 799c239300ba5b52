//! Shared helpers for the integration tests.
#![allow(dead_code)]
use std::path::PathBuf;

/// `../shared/data` from the project root, or None (with a printed reason) when absent. With
/// STOKES_REQUIRE_DATA=1 (set by .ci/run) absence is a failure instead.
pub fn data_dir() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    if d.join("MANIFEST.json").exists() {
        return Some(d);
    }
    if std::env::var("STOKES_REQUIRE_DATA").is_ok_and(|v| v == "1") {
        panic!("../shared/data is required (STOKES_REQUIRE_DATA=1) but missing at {}", d.display());
    }
    eprintln!("SKIPPED: ../shared/data not found at {}; data-dependent test not run", d.display());
    None
}

pub fn load(dir: &std::path::Path, name: &str) -> (Vec<[f64; 3]>, Vec<Vec<i64>>) {
    let m = stokes_cage::mesh::read_obj(&dir.join(name)).unwrap();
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
