//! Binds an OBJ mesh to an OBJ cage and prints the report and a linear-precision check:
//! `cargo run --release --example bind_obj -- ../shared/data/sphere 32 stokes mvc multigrid`
use stokes_cage::{bind, read_obj, Progress, Options};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(&args[1]);
    let mut opts = Options::default();
    if let Some(r) = args.get(2) { opts.resolution = r.parse().unwrap(); }
    if let Some(m) = args.get(3) { opts.method = m.parse().unwrap(); }
    if let Some(b) = args.get(4) { opts.boundary = b.parse().unwrap(); }
    if let Some(s) = args.get(5) { opts.solver = s.parse().unwrap(); }
    let mesh = read_obj(&dir.join("mesh.obj")).unwrap();
    let cage = read_obj(&dir.join("cage.obj")).unwrap();
    let faces: Vec<Vec<i64>> = cage.faces.iter().map(|f| f.iter().map(|&i| i as i64).collect()).collect();
    let b = bind(&cage.vertices, &faces, &mesh.vertices, &opts, &Progress::none()).unwrap();
    let mut r = b.report.clone();
    r.blocks.truncate(3);
    println!("{}", serde_json::to_string_pretty(&r).unwrap());
    let c = ndarray::Array2::from_shape_fn((cage.vertices.len(), 3), |(i, a)| cage.vertices[i][a]);
    let p = b.weights.dot(&c);
    let mut maxe: f64 = 0.0;
    for (i, v) in mesh.vertices.iter().enumerate() {
        for a in 0..3 { maxe = maxe.max((p[(i, a)] - v[a]).abs()); }
    }
    let (lo, hi) = stokes_cage::bbox(&mesh.vertices.iter().map(|v| glam::DVec3::from_array(*v)).collect::<Vec<_>>());
    println!("linear precision max |p - Wc| / diag = {:.3e}", maxe / (hi - lo).length());
}
