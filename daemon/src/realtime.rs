//! What a realtime daemon does to its process once at start.

/// Locks the process's current and future pages in memory (`mlockall`), so a realtime loop never
/// waits for a page fault. Fails when the memory-lock limit is too low (under systemd:
/// `LimitMEMLOCK=infinity`).
pub fn lock_memory() -> std::io::Result<()> {
    // SAFETY: mlockall takes flags only and touches no memory of ours.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        Ok(())
    } else {
        let err = std::io::Error::last_os_error();
        Err(std::io::Error::new(
            err.kind(),
            format!("mlockall failed: {err} (raise the memory-lock limit, e.g. LimitMEMLOCK=infinity)"),
        ))
    }
}
