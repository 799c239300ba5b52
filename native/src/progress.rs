//! Progress reporting and cancellation shared by every stage. The callback may be called from any worker
//! thread, at most every `INTERVAL`; returning false cancels, and every stage polls `check()` often enough
//! to stop within a fraction of a second.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

const INTERVAL: Duration = Duration::from_millis(50);

pub type Callback<'a> = &'a (dyn Fn(f64) -> bool + Sync);

pub struct Progress<'a> {
    callback: Option<Callback<'a>>,
    cancelled: AtomicBool,
    last: Mutex<Option<Instant>>,
}

impl<'a> Progress<'a> {
    pub fn new(callback: Option<Callback<'a>>) -> Self {
        Progress { callback, cancelled: AtomicBool::new(false), last: Mutex::new(None) }
    }

    pub fn none() -> Progress<'static> {
        Progress::new(None)
    }

    /// Reports overall progress in [0, 1]; errors with `Cancelled` once the callback said stop.
    pub fn report(&self, fraction: f64) -> crate::Result<()> {
        self.check()?;
        let Some(cb) = self.callback else { return Ok(()) };
        // Only one thread talks to the callback at a time; the others just carry on.
        let Ok(mut last) = self.last.try_lock() else { return Ok(()) };
        let now = Instant::now();
        if fraction < 1.0 && last.is_some_and(|t| now - t < INTERVAL) {
            return Ok(());
        }
        *last = Some(now);
        if !cb(fraction.clamp(0.0, 1.0)) {
            self.cancelled.store(true, Ordering::SeqCst);
            return Err(crate::Error::Cancelled);
        }
        Ok(())
    }

    pub fn check(&self) -> crate::Result<()> {
        if self.cancelled.load(Ordering::Relaxed) { Err(crate::Error::Cancelled) } else { Ok(()) }
    }

    pub fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Relaxed)
    }
}
