//! A uniform hash grid of boxes (mesh points or cage faces), for neighbourhood queries during decimation.

use glam::DVec3;
use std::collections::HashMap;

pub(super) struct Buckets {
    cell: f64,
    map: HashMap<(i64, i64, i64), Vec<u32>>,
}

impl Buckets {
    pub(super) fn new(cell: f64) -> Self {
        Buckets { cell, map: HashMap::new() }
    }
    fn key(&self, p: DVec3) -> (i64, i64, i64) {
        let g = p / self.cell;
        (g.x.floor() as i64, g.y.floor() as i64, g.z.floor() as i64)
    }
    pub(super) fn insert(&mut self, lo: DVec3, hi: DVec3, id: u32) {
        let (a, b) = (self.key(lo), self.key(hi));
        for i in a.0..=b.0 {
            for j in a.1..=b.1 {
                for k in a.2..=b.2 {
                    self.map.entry((i, j, k)).or_default().push(id);
                }
            }
        }
    }
    pub(super) fn query(&self, lo: DVec3, hi: DVec3, out: &mut Vec<u32>) {
        let (a, b) = (self.key(lo), self.key(hi));
        for i in a.0..=b.0 {
            for j in a.1..=b.1 {
                for k in a.2..=b.2 {
                    if let Some(v) = self.map.get(&(i, j, k)) {
                        out.extend_from_slice(v);
                    }
                }
            }
        }
    }
}
