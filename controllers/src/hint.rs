//! A cache hint for records read back long after they were written.
//!
//! A sweep steps many flights in lockstep: by the time a flight comes back to a record it wrote
//! a window ago (a tenth of a second of samples, every other flight's steps in between), that
//! memory has left the core's nearest caches, and reading it stalls the step. Asked for ahead
//! of its use, it is there when needed. A hint changes no value.

/// Ask for the cache line holding the start of `x` ahead of its use.
#[inline(always)]
pub fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint: it loads nothing into the program and cannot fault, for any
    // address. SSE is part of every x86_64 target.
    unsafe {
        core::arch::x86_64::_mm_prefetch::<{ core::arch::x86_64::_MM_HINT_T0 }>(
            (x as *const T).cast(),
        );
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}
