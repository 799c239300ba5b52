//! Bounded-time mutation fuzzer for the OBJ reader and the whole bind (cargo-fuzz needs a nightly
//! toolchain, which this project's machines do not have). Starts from a valid cube cage, mutates its
//! text (byte flips, deleted, duplicated and swapped lines, perturbed numbers, random indices), parses
//! it, and binds whatever parses. Any panic is a bug: it is caught, printed with its input, and the
//! process exits non-zero.
//!
//! `cargo run --release --example fuzz -- SECONDS [SEED]` (scripts/fuzz.sh)
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};
use stokes_cage::{bind, parse_obj, Progress, Options};

const SEED_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1\n\
f 1 3 4 2\nf 5 6 8 7\nf 1 2 6 5\nf 3 7 8 4\nf 1 5 7 3\nf 2 4 8 6\n";

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(rng: &mut Rng, text: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for _ in 0..1 + rng.below(4) {
        let n = lines.len().max(1);
        match rng.below(7) {
            0 if !lines.is_empty() => {
                lines.remove(rng.below(n));
            }
            1 if !lines.is_empty() => {
                let l = lines[rng.below(n)].clone();
                lines.insert(rng.below(n), l);
            }
            2 if lines.len() > 1 => {
                let (a, b) = (rng.below(n), rng.below(n));
                lines.swap(a, b);
            }
            3 if !lines.is_empty() => {
                let i = rng.below(n);
                let mut bytes = lines[i].clone().into_bytes();
                if !bytes.is_empty() {
                    let j = rng.below(bytes.len());
                    let alphabet = b" 0123456789-./vfe\tnaNinf";
                    bytes[j] = alphabet[rng.below(alphabet.len())];
                }
                lines[i] = String::from_utf8_lossy(&bytes).into_owned();
            }
            4 => {
                let vals = ["0", "1", "-1", "1e308", "-1e-308", "nan", "inf", "0.5", "1e-13", "3"];
                lines.push(format!("v {} {} {}", vals[rng.below(10)], vals[rng.below(10)], vals[rng.below(10)]));
            }
            5 => {
                let k = 3 + rng.below(3);
                let idx: Vec<String> = (0..k).map(|_| format!("{}", rng.below(12) as i64 - 2)).collect();
                lines.push(format!("f {}", idx.join(" ")));
            }
            _ => {
                let i = rng.below(n);
                if let Some(l) = lines.get_mut(i) {
                    l.push_str(&format!(" {}", rng.below(9)));
                }
            }
        }
    }
    lines.join("\n")
}

fn main() {
    let secs: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(30);
    let seed: u64 = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(0x9E3779B97F4A7C15);
    let mut rng = Rng(seed | 1);
    let deadline = Instant::now() + Duration::from_secs(secs);
    let (mut runs, mut parsed, mut bound, mut errors) = (0u64, 0u64, 0u64, 0u64);
    let opts = Options { resolution: 16, ..Options::default() };
    let points = [[0.5, 0.5, 0.5], [0.2, 0.7, 0.4], [3.0, 0.0, 0.0]];
    while Instant::now() < deadline {
        let text = mutate(&mut rng, SEED_OBJ);
        runs += 1;
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let Ok(m) = parse_obj(&text) else { return (false, false) };
            let faces: Vec<Vec<i64>> = m.faces.iter().map(|f| f.iter().map(|&i| i as i64).collect()).collect();
            (true, bind(&m.vertices, &faces, &points, &opts, &Progress::none()).is_ok())
        }));
        match outcome {
            Ok((p, b)) => {
                parsed += p as u64;
                bound += b as u64;
                errors += (p && !b) as u64;
            }
            Err(_) => {
                eprintln!("PANIC on input:\n{text}\n---");
                std::process::exit(1);
            }
        }
    }
    println!("fuzz: {runs} inputs in {secs} s: {parsed} parsed, {bound} bound, {errors} refused with an error, 0 panics");
}
