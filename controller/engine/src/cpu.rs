//! Run-time detection of the CPU features the fast kernel needs, without `std`.

/// Whether the CPU and the operating system support AVX2, FMA and F16C.
#[cfg(target_arch = "x86_64")]
pub fn avx2_fma_f16c() -> bool {
    use core::arch::x86_64::{__cpuid, __cpuid_count};
    // `cpuid` exists on every x86-64 CPU.
    #[allow(unused_unsafe)]
    let (max_leaf, leaf1) = unsafe { (__cpuid(0).eax, __cpuid(1)) };
    if max_leaf < 7 {
        return false;
    }
    let bit = |reg: u32, n: u32| reg & (1 << n) != 0;
    let (fma, osxsave, avx, f16c) = (bit(leaf1.ecx, 12), bit(leaf1.ecx, 27), bit(leaf1.ecx, 28), bit(leaf1.ecx, 29));
    if !(fma && osxsave && avx && f16c) {
        return false;
    }
    // The OS must save the YMM registers on a context switch (XCR0 bits 1 and 2).
    // SAFETY: OSXSAVE is set, so `xgetbv` is available.
    let xcr0 = unsafe { xcr0() };
    if xcr0 & 0b110 != 0b110 {
        return false;
    }
    #[allow(unused_unsafe)]
    let leaf7 = unsafe { __cpuid_count(7, 0) };
    bit(leaf7.ebx, 5)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "xsave")]
unsafe fn xcr0() -> u64 {
    // SAFETY: the caller checked OSXSAVE.
    unsafe { core::arch::x86_64::_xgetbv(0) }
}

/// No other architecture has the AVX2 kernel.
#[cfg(not(target_arch = "x86_64"))]
pub fn avx2_fma_f16c() -> bool {
    false
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    extern crate std;

    #[test]
    fn agrees_with_std_detection() {
        let expected = std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("f16c");
        assert_eq!(super::avx2_fma_f16c(), expected);
    }
}
