//! The time base of every `stamp_ns` field.

/// CLOCK_MONOTONIC now, in nanoseconds: the clock every `stamp_ns` in the messages uses.
///
/// Code that decides by time takes its clock as a parameter; this is what the production clock
/// reads. It never fails on Linux; if the call did fail it would return 0, which no real
/// stamp is.
pub fn monotonic_now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the call.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64).wrapping_mul(1_000_000_000).wrapping_add(ts.tv_nsec as u64)
}

#[cfg(test)]
mod tests {
    #[test]
    fn monotonic_does_not_go_back() {
        let a = super::monotonic_now_ns();
        let b = super::monotonic_now_ns();
        assert!(a > 0 && b >= a);
    }
}
