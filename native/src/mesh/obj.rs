//! Minimal Wavefront OBJ reader: `v` and `f` lines; `vt`, `vn`, `o`, `g`, `s`, `mtllib`, `usemtl` are
//! skipped. Face corners may be written `a`, `a/t`, `a//n` or `a/t/n`; negative (relative) indices work.
//!
//! Output: vertices (N x 3, f64) and polygons as index lists (0-based).

use crate::{Error, Result};

#[derive(Debug, Clone, Default)]
pub struct ObjMesh {
    pub vertices: Vec<[f64; 3]>,
    pub faces: Vec<Vec<u32>>,
}

/// Reads an OBJ file from disk.
pub fn read_obj(path: &std::path::Path) -> Result<ObjMesh> {
    let text = std::fs::read(path)
        .map_err(|e| Error::Io(format!("cannot read {}: {e}", path.display())))?;
    parse_obj(&String::from_utf8_lossy(&text))
}

/// Parses OBJ text.
///
/// ```
/// let m = stokes_cage::parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/2 -1\n").unwrap();
/// assert_eq!(m.faces, vec![vec![0, 1, 2]]);
/// ```
pub fn parse_obj(text: &str) -> Result<ObjMesh> {
    let mut mesh = ObjMesh::default();
    for (lineno, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        let mut it = line.split_ascii_whitespace();
        match it.next() {
            Some("v") => {
                let mut p = [0.0; 3];
                for c in p.iter_mut() {
                    let tok = it.next().ok_or_else(|| Error::Parse {
                        line: lineno + 1,
                        message: "vertex needs 3 coordinates".into(),
                    })?;
                    *c = tok.parse::<f64>().map_err(|_| Error::Parse {
                        line: lineno + 1,
                        message: format!("'{tok}' is not a number"),
                    })?;
                }
                mesh.vertices.push(p);
            }
            Some("f") => {
                let mut face = Vec::with_capacity(4);
                for tok in it {
                    let first = tok.split('/').next().unwrap_or("");
                    let idx: i64 = first.parse().map_err(|_| Error::Parse {
                        line: lineno + 1,
                        message: format!("'{tok}' is not a face corner"),
                    })?;
                    let n = mesh.vertices.len() as i64;
                    let zero_based = if idx > 0 { idx - 1 } else if idx < 0 { n + idx } else { -1 };
                    if zero_based < 0 || zero_based >= n {
                        return Err(Error::Parse {
                            line: lineno + 1,
                            message: format!("face index {idx} refers to a vertex that is not defined yet ({n} so far)"),
                        });
                    }
                    face.push(zero_based as u32);
                }
                if face.len() < 3 {
                    return Err(Error::Parse { line: lineno + 1, message: "a face needs at least 3 corners".into() });
                }
                mesh.faces.push(face);
            }
            _ => {}
        }
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_all_corner_forms_and_skips_other_lines() {
        let m = parse_obj(
            "mtllib a.mtl\no x\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvt 0 0\nvn 0 0 1\ns off\n\
             f 1 2 3\nf 1/1 2/1 4/1\nf 1//1 3//1 4//1\nf 2/1/1 3/1/1 4/1/1 1/1/1\n",
        )
        .unwrap();
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.faces, vec![vec![0, 1, 2], vec![0, 1, 3], vec![0, 2, 3], vec![1, 2, 3, 0]]);
    }

    #[test]
    fn rejects_bad_lines_with_line_numbers() {
        assert!(matches!(parse_obj("v 0 0\n"), Err(Error::Parse { line: 1, .. })));
        assert!(matches!(parse_obj("v 0 0 0\nf 1 2 3\n"), Err(Error::Parse { line: 2, .. })));
        assert!(matches!(parse_obj("v 0 0 0\nv 0 0 0\nf 1 2\n"), Err(Error::Parse { line: 3, .. })));
    }
}
