//! Run-time dispatch to code compiled for a wider instruction set (issue 15: no CPU-specific
//! build without runtime dispatch; the FMU runs on any x86-64). The one place with the
//! `unsafe` that calling a `#[target_feature]` function needs, next to the check that makes
//! it sound.

/// Runs `f`, compiled for AVX2 if `allowed` and the CPU has it (std caches the CPUID answer:
/// one load and a bit test per call), else as built for the baseline. `f` must be inlined
/// (`#[inline(always)]` on the closure) so that its body is compiled for the feature; the
/// results are those of the baseline where `f` does no fused multiply-add (FMA is not
/// enabled) and nothing that depends on the vector width.
#[inline(always)]
pub fn wide<R>(allowed: bool, f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if allowed && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU reports AVX2, the only feature `on_avx2` is compiled for.
        return unsafe { on_avx2(f) };
    }
    let _ = allowed;
    f()
}

/// `f()` with AVX2 enabled for the code inlined into it.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn on_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}
