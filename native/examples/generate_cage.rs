//! Generates a cage for an OBJ mesh and writes it as OBJ:
//! `cargo run --release --example generate_cage -- mesh.obj cage_out.obj [target_vertices] [offset]`
use stokes_cage::{generate_cage, CageOptions};
use stokes_cage::Progress;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: generate_cage MESH.obj OUT.obj [target_vertices] [offset]");
        std::process::exit(2);
    }
    let m = stokes_cage::read_obj(std::path::Path::new(&args[1])).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1)
    });
    let opts = CageOptions {
        target_vertices: args.get(3).map_or(100, |s| s.parse().expect("target vertices: a number")),
        offset: args.get(4).map(|s| s.parse().expect("offset: a number")),
        ..Default::default()
    };
    let faces: Vec<Vec<u32>> = m.faces.iter().map(|f| f.iter().map(|&i| i as u32).collect()).collect();
    match generate_cage(&m.vertices, &faces, &opts, &Progress::none()) {
        Ok(g) => {
            let mut s = String::new();
            for v in &g.vertices {
                s += &format!("v {} {} {}\n", v[0], v[1], v[2]);
            }
            for f in &g.faces {
                s += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
            }
            std::fs::write(&args[2], s).expect("write the cage");
            println!("{}", serde_json::to_string_pretty(&g.report).unwrap());
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1)
        }
    }
}
