//! Cache hints for state read back long after it was written.
//!
//! A sweep steps many flights in lockstep: by the time a flight comes back to a record it wrote
//! a window ago (a tenth of a second of samples, every other flight's steps in between), or to
//! its own state after the other flights' steps, that memory has left the core's nearest
//! caches, and reading it stalls the step. Asked for ahead of its use, it is there when needed.
//! A hint changes no value.

/// Ask for the cache line at `p` ahead of its use.
#[inline(always)]
fn prefetch_ptr(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint: it loads nothing into the program and cannot fault, for any
    // address. SSE is part of every x86_64 target.
    unsafe {
        core::arch::x86_64::_mm_prefetch::<{ core::arch::x86_64::_MM_HINT_T0 }>(p.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// Ask for the cache line holding the start of `x` ahead of its use.
#[inline(always)]
pub fn prefetch<T>(x: &T) {
    prefetch_ptr((x as *const T).cast());
}

/// Ask for every cache line of `x` itself (not of what it points to) ahead of its use.
#[inline(always)]
pub fn prefetch_all<T>(x: &T) {
    let base = (x as *const T).cast::<u8>();
    for offset in (0..std::mem::size_of::<T>()).step_by(64) {
        prefetch_ptr(base.wrapping_add(offset));
    }
}
