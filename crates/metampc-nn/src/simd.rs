//! The instruction set of the kernels, chosen at run time: [`metampc_core::simd`] (re-exported
//! here, with the paths, their detection and [`force_path`]), plus the flop counter of this
//! crate's dense products, which the benchmarks turn into GFLOP/s.

pub use metampc_core::simd::*;

/// Runs `f` and returns its result with the flops of the dense products it ran on this thread
/// (`2 m n k` per product; the elementwise work of activations, losses and optimizers is not
/// counted, so GFLOP/s derived from it are a lower bound). Work `f` hands to other threads is
/// not seen: count with one thread.
pub fn count_gemm_flops<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = GEMM_FLOPS.with(|c| c.get());
    let result = f();
    let after = GEMM_FLOPS.with(|c| c.get());
    (result, after - before)
}

thread_local! {
    /// Flops of the products this thread has run (`2 m n k` each), read by
    /// [`count_gemm_flops`] to report GFLOP/s without hand-counted formulas.
    static GEMM_FLOPS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// Adds the `2 m n k` flops of one `(m x k) (k x n)` product to this thread's count.
#[inline]
pub(crate) fn count_flops(m: usize, n: usize, k: usize) {
    GEMM_FLOPS.with(|count| count.set(count.get() + 2 * (m * n * k) as u64));
}
