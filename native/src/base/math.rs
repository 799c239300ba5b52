//! The transcendental functions the closed forms call (atan2, atan, ln), the same bits on every platform.
//!
//! `f64::atan2` and friends call the C library of the target, and each rounds its last bit its own way
//! (glibc on Linux, mingw-w64's and msvcrt's on Windows, libSystem on macOS). Green coordinates sum
//! hundreds of such terms with cancellation, so one ulp there became 6e-12 in a weight between the Linux
//! and the Windows module (tests/platforms/test_same_as_linux.py). These are the `libm` crate's, rust-lang's
//! port of musl's: correctly rounded or within an ulp as musl is, and one implementation wherever the core
//! is built, so a binding is bit for bit the same on every platform.

/// The angle of (x, y) in (−π, π].
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// The arc tangent, in (−π/2, π/2).
#[inline]
pub fn atan(x: f64) -> f64 {
    libm::atan(x)
}

/// The natural logarithm.
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn within_an_ulp_of_the_platforms_own() {
        // An independent computation: the C library's; the two may differ in the last bit, no more.
        let ulp = |a: f64, b: f64| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs();
        for i in 1..2000 {
            let x = (i as f64 * 0.37).sin() * 10f64.powi(i % 7 - 3);
            assert!(ulp(atan2(x, 0.3), x.atan2(0.3)) <= 1, "atan2({x}, 0.3)");
            assert!(ulp(atan(x), x.atan()) <= 1, "atan({x})");
            assert!(ulp(ln(x.abs()), x.abs().ln()) <= 1, "ln({})", x.abs());
        }
    }
}
