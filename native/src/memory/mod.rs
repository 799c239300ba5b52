//! Memory: heap accounting for the report, and the estimate a bind is checked against before it allocates.
//!
//! [`Counting`] is a thin wrapper over the platform's allocator (`Heap` below) that keeps the current and peak number of live
//! bytes, so each stage can say how much memory it needed. The library does not install it (a Rust user
//! keeps their own allocator; the report's peaks then read 0); the Python module does, and so do the tests:
//!
//! ```no_run
//! #[global_allocator]
//! static ALLOC: stokes_cage::Counting = stokes_cage::Counting;
//! # fn main() {}
//! ```

mod system;
pub use system::{memory as system_memory, peak_resident, SystemMemory, SOURCE as SYSTEM_SOURCE};

use std::alloc::{GlobalAlloc, Layout};

/// The allocator under the counting one: the system's on Linux and macOS, whose malloc keeps freed large
/// blocks for reuse; mimalloc on Windows, whose process heap returns every block over about 0.5 MB to the
/// OS on free, so a solver that frees and allocates same-sized vectors block after block would fault in
/// fresh zeroed pages every time (native/Cargo.toml says what that cost).
#[cfg(not(windows))]
use std::alloc::System as Heap;
#[cfg(windows)]
use windows_heap::Heap;
use std::sync::atomic::{AtomicUsize, Ordering};

/// mimalloc with an arena reserved up front. Without one, mimalloc takes every block too large for its
/// pages (the solver's vectors: megabytes each) straight from the OS and hands it back on free, so each
/// block of handles faulted in fresh zeroed pages again: perf under Wine put a third of the bind's samples
/// in the kernel's page faults (clear_page, unmap_page_range, TLB shootdowns) against a tenth on Linux.
/// From an arena they are reused, and mimalloc still gives idle memory back to the OS after its purge
/// delay. The armadillo's bind at 64 went from 0.39 s to 0.23 s under Wine (Linux's: 0.22 s), at 128
/// from 3.1 s to 1.9 s (scripts/bench_platform_bind.py times it beside Linux's).
#[cfg(windows)]
mod windows_heap {
    use mimalloc::MiMalloc;
    use std::alloc::{GlobalAlloc, Layout};
    use std::sync::Once;

    /// Address space only (nothing committed until used, nothing counted against the commit limit):
    /// mimalloc takes more from the OS as before when a bind outgrows it.
    const ARENA_BYTES: usize = 4 << 30;

    extern "C" {
        // mimalloc.h: `int mi_reserve_os_memory(size_t size, bool commit, bool allow_large)`, in the
        // library the mimalloc crate links (its Rust declaration sits behind a feature the crate does not
        // forward). Returns 0, or an errno when the OS refuses, in which case nothing changes.
        fn mi_reserve_os_memory(size: usize, commit: bool, allow_large: bool) -> std::ffi::c_int;
    }

    static ARENA: Once = Once::new();

    fn arena() {
        // SAFETY: a plain call into mimalloc, which takes care of its own locking.
        ARENA.call_once(|| unsafe {
            mi_reserve_os_memory(ARENA_BYTES, false, false);
        });
    }

    pub struct Heap;

    unsafe impl GlobalAlloc for Heap {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            arena();
            unsafe { MiMalloc.alloc(layout) }
        }
        unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
            arena();
            unsafe { MiMalloc.alloc_zeroed(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { MiMalloc.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            arena();
            unsafe { MiMalloc.realloc(ptr, layout, new_size) }
        }
    }
}

pub struct Counting;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { Heap.alloc(layout) };
        if !p.is_null() {
            let now = CURRENT.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    // Forwarded, not left to the default (alloc, then memset): the system's calloc maps fresh zero pages
    // for a large block without touching them, so `vec![0.0; n]` costs no serial memset of memory that
    // is about to be written anyway (a million points' weights: see `populated_zeros`).
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { Heap.alloc_zeroed(layout) };
        if !p.is_null() {
            let now = CURRENT.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { Heap.dealloc(ptr, layout) };
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { Heap.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size > layout.size() {
                let now = CURRENT.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size - layout.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                CURRENT.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

/// Live heap bytes allocated through Rust.
pub fn current() -> usize {
    CURRENT.load(Ordering::Relaxed)
}

/// Peak live bytes since the last `reset_peak`.
pub fn peak() -> usize {
    PEAK.load(Ordering::Relaxed)
}

pub fn reset_peak() {
    PEAK.store(current(), Ordering::Relaxed);
}

/// Calibration of [`estimate_bytes`] against the report's measured peaks (849 MB measured for 1.2x less
/// estimated at resolution 128 on the armadillo).
const SAFETY: f64 = 1.2;
/// Per interior node: the domain (with its line positions) and the multigrid hierarchy.
const NODE_BYTES: usize = 206;
/// Per interior node and solving thread: a block of CG and V-cycle vectors, and the line sweeps' one.
const NODE_THREAD_BYTES: usize = 944;
/// Per exterior node and handle: boundary value and gradient (4 f64).
const EXTERIOR_HANDLE_BYTES: usize = 32;
/// Per point and handle: the weight and its sampling (3 f64); per point: the sample plan.
const POINT_HANDLE_BYTES: usize = 24;
const POINT_BYTES: usize = 200;
/// The suggested resolution is taken this much below the exact fit, for the rounding of the grid.
const SUGGESTION_SLACK: f64 = 0.97;

/// Peak memory of a bind, from the sizes it works on: (interior part, exterior-layer part, part set by
/// the points and handles), bytes.
pub fn estimate_bytes(interior: usize, exterior: usize, handles: usize, points: usize) -> (usize, usize, usize) {
    let threads = rayon::current_num_threads().min(handles.div_ceil(crate::stencil::LANES)).max(1);
    let f = |b: usize| (b as f64 * SAFETY) as usize;
    (
        f(interior * (NODE_BYTES + threads * NODE_THREAD_BYTES)),
        f(exterior * handles * EXTERIOR_HANDLE_BYTES),
        f(points * (handles * POINT_HANDLE_BYTES + POINT_BYTES)),
    )
}

/// How a bind's memory grows with its resolution, from what was estimated at the one asked for: what
/// [`check_budget`] needs to name the largest resolution that fits.
pub(crate) enum Growth<'a> {
    /// Parts growing like resolution^power (interior storage like resolution³, the exterior layer's like
    /// resolution², a sparse Cholesky factor's fill like resolution⁴) and a fixed part (the points').
    Powers(&'a [(usize, i32)], usize),
    /// The estimate at any resolution, computed (Green coordinates through the grid: the nodes the
    /// points' cells use), tried every 4 resolutions down from the one asked for.
    Computed(&'a dyn Fn(usize) -> usize),
}

/// The one memory check of every bind, before anything large is allocated: the estimate at `resolution`
/// (bytes) against the budget (`None`: [`default_budget`]). Returns (estimate, budget), or
/// [`Error::TooBig`](crate::Error::TooBig) naming the largest resolution that fits (0: none does).
pub(crate) fn check_budget(budget: Option<usize>, resolution: usize, estimate: usize, growth: Growth) -> crate::Result<(usize, usize)> {
    let budget = budget.unwrap_or_else(default_budget);
    if estimate <= budget {
        return Ok((estimate, budget));
    }
    let min = crate::options::MIN_RESOLUTION;
    let max_resolution = match growth {
        Growth::Powers(parts, fixed) => fit_resolution(budget, parts, fixed, resolution, min),
        Growth::Computed(at) => (min..resolution).rev().step_by(4).find(|r| at(*r) <= budget).unwrap_or(0),
    };
    Err(crate::Error::TooBig { resolution, estimated: estimate, budget, max_resolution })
}

/// The largest scale s with Σ part·s^power within the room the fixed part leaves (by bisection), as a
/// resolution, or 0 below `min_resolution`.
fn fit_resolution(budget: usize, parts: &[(usize, i32)], fixed: usize, resolution: usize, min_resolution: usize) -> usize {
    let room = budget.saturating_sub(fixed) as f64;
    let need = |s: f64| parts.iter().map(|&(bytes, power)| bytes as f64 * s.powi(power)).sum::<f64>();
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..60 {
        let s = 0.5 * (lo + hi);
        if need(s) <= room { lo = s } else { hi = s }
    }
    let fit = (resolution as f64 * lo * SUGGESTION_SLACK).floor() as usize;
    if fit >= min_resolution { fit } else { 0 }
}

/// Half the machine's physical memory as the operating system reports it ([`system::memory`]), or 8 GiB
/// where it cannot be read.
pub fn default_budget() -> usize {
    system::memory().map_or(16 << 30, |m| m.physical) / 2
}

/// A zeroed vector of `len` values, its pages mapped up front where that is cheaper than faulting them
/// in one by one: Linux ≥ 5.14 `madvise(MADV_POPULATE_WRITE)`, in parallel chunks. Windows and macOS
/// have no such call for a heap block (their calloc hands out demand-zero pages too), so there, as where
/// the kernel declines, the pages are mapped on first write.
pub fn populated_zeros(len: usize) -> Vec<f64> {
    #[cfg_attr(not(target_os = "linux"), allow(unused_mut))]
    let mut v = vec![0.0f64; len];
    #[cfg(target_os = "linux")]
    populate(&mut v);
    v
}

#[cfg(target_os = "linux")]
fn populate(v: &mut [f64]) {
    use rayon::prelude::*;
    /// Below this, populating up front is not worth a system call.
    const POPULATE_MIN_BYTES: usize = 64 << 20;
    /// Populated in chunks of this size, in parallel.
    const POPULATE_CHUNK: usize = 32 << 20;
    const PAGE: usize = 4096;
    if v.len() * 8 < POPULATE_MIN_BYTES {
        return;
    }
    v.par_chunks_mut(POPULATE_CHUNK / 8).for_each(|c| {
        let (start, end) = (c.as_mut_ptr() as usize, c.as_mut_ptr() as usize + c.len() * 8);
        let (lo, hi) = (start.next_multiple_of(PAGE), end / PAGE * PAGE);
        if hi > lo {
            // A hint: if the kernel declines (EINVAL before 5.14), the first writes map the pages.
            unsafe { libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_POPULATE_WRITE) };
        }
    });
}
