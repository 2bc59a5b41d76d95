//! The instruction set the kernels run on, chosen at run time.
//!
//! The library is built for baseline x86-64 (so one binary or wheel runs on any x86-64 CPU), and
//! the hot kernels (the network's GEMM tiles and Adam update in `metampc-nn`, the Riccati
//! interior-point method in `metampc-mpc`) are compiled three times: for AVX-512 (`x86-64-v4`:
//! 512-bit FMA), for AVX2 + FMA (`x86-64-v3`) and for the baseline. The first call picks the best path the CPU
//! has, through [`pulp`]'s feature detection, which also holds the one `unsafe` call a
//! target-feature function needs. Register tiles are sized per path (32 columns with 32 vector
//! registers, 8 with 16).
//!
//! A kernel must give the same bits on every path: each output computed with the same sequence
//! of operations (the network's tiles only change which outputs are computed together, never
//! the order of one output's sum), fused multiply-adds only where written as `mul_add`. On a CPU
//! without FMA the baseline's `mul_add` is the correctly rounded software routine: slow, but
//! still identical.
//!
//! The environment variable `METAMPC_SIMD` (`avx512`, `avx2`, `baseline`) or [`force_path`]
//! pins a path, for benchmarks and for the tests that compare the paths.

use std::sync::atomic::{AtomicU8, Ordering};

/// An instruction set the kernels are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SimdPath {
    /// AVX-512F/BW/CD/DQ/VL (`x86-64-v4`): 8 doubles per vector, 32 vector registers.
    Avx512,
    /// AVX2 and FMA (`x86-64-v3`): 4 doubles per vector, 16 vector registers.
    Avx2Fma,
    /// Whatever the build target guarantees (SSE2 on x86-64); the only path off x86-64.
    Baseline,
}

impl SimdPath {
    /// Every path, fastest first.
    pub const ALL: [SimdPath; 3] = [SimdPath::Avx512, SimdPath::Avx2Fma, SimdPath::Baseline];

    /// Whether this CPU can run the path.
    pub fn is_available(self) -> bool {
        match self {
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            SimdPath::Avx512 => pulp::x86::V4::is_available(),
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            SimdPath::Avx2Fma => pulp::x86::V3::is_available(),
            #[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
            SimdPath::Avx512 | SimdPath::Avx2Fma => false,
            SimdPath::Baseline => true,
        }
    }

    /// The fastest path this CPU can run.
    pub fn detected() -> SimdPath {
        Self::ALL.into_iter().find(|p| p.is_available()).unwrap_or(SimdPath::Baseline)
    }

    /// The name `METAMPC_SIMD` takes: `avx512`, `avx2`, `baseline`.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Avx512 => "avx512",
            SimdPath::Avx2Fma => "avx2",
            SimdPath::Baseline => "baseline",
        }
    }

    /// Parses a [`SimdPath::name`].
    pub fn from_name(name: &str) -> Option<SimdPath> {
        Self::ALL.into_iter().find(|p| p.name() == name.trim().to_ascii_lowercase())
    }

    /// Doubles per vector register.
    pub fn f64_lanes(self) -> usize {
        match self {
            SimdPath::Avx512 => 8,
            SimdPath::Avx2Fma => 4,
            SimdPath::Baseline => 2,
        }
    }

    fn code(self) -> u8 {
        match self {
            SimdPath::Avx512 => 1,
            SimdPath::Avx2Fma => 2,
            SimdPath::Baseline => 3,
        }
    }

    fn from_code(code: u8) -> Option<SimdPath> {
        Self::ALL.into_iter().find(|p| p.code() == code)
    }
}

impl std::fmt::Display for SimdPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// 0: not chosen yet; otherwise a [`SimdPath::code`].
static ACTIVE: AtomicU8 = AtomicU8::new(0);

/// The path the kernels use: the one pinned by [`force_path`], else the one `METAMPC_SIMD`
/// names (when this CPU has it), else [`SimdPath::detected`].
#[inline]
pub fn active_path() -> SimdPath {
    match SimdPath::from_code(ACTIVE.load(Ordering::Relaxed)) {
        Some(path) => path,
        None => {
            let from_env = std::env::var("METAMPC_SIMD").ok().and_then(|v| SimdPath::from_name(&v));
            let path = from_env.filter(|p| p.is_available()).unwrap_or_else(SimdPath::detected);
            // A concurrent first call stores the same value.
            ACTIVE.store(path.code(), Ordering::Relaxed);
            path
        }
    }
}

/// A kernel path this CPU cannot run was requested.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the {path} kernels need an instruction set this CPU lacks (best available: {detected})")]
pub struct UnsupportedSimd {
    /// The path requested.
    pub path: SimdPath,
    /// The best path this CPU has.
    pub detected: SimdPath,
}

/// Pins the kernels of this process to `path` (`None`: back to the automatic choice).
///
/// Results do not depend on the path (module docs); this exists to measure and test each one.
/// Refuses a path this CPU cannot run.
pub fn force_path(path: Option<SimdPath>) -> Result<(), UnsupportedSimd> {
    match path {
        Some(p) if !p.is_available() => Err(UnsupportedSimd { path: p, detected: SimdPath::detected() }),
        Some(p) => {
            ACTIVE.store(p.code(), Ordering::Relaxed);
            Ok(())
        }
        None => {
            ACTIVE.store(0, Ordering::Relaxed);
            Ok(())
        }
    }
}

/// A piece of work to compile per instruction set: `run` must be `#[inline(always)]`, and so
/// must everything it calls that should use the wider instructions (code that is not inlined
/// into the dispatched function is compiled for the baseline; a closure would not be inlined).
pub trait Kernel {
    /// What the work returns.
    type Output;
    /// Does the work.
    fn run(self) -> Self::Output;
}

/// Adapts a [`Kernel`] to what `pulp` vectorizes, keeping the call inlined.
struct Inlined<K>(K);

impl<K: Kernel> pulp::NullaryFnOnce for Inlined<K> {
    type Output = K::Output;
    #[inline(always)]
    fn call(self) -> K::Output {
        self.0.run()
    }
}

/// Runs `kernel` compiled for `path`'s instruction set (the baseline if this CPU lacks it;
/// callers pass [`active_path`] or a path they checked).
#[inline(always)]
pub fn run_on<K: Kernel>(path: SimdPath, kernel: K) -> K::Output {
    match path {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        SimdPath::Avx512 => match pulp::x86::V4::try_new() {
            Some(simd) => simd.vectorize(Inlined(kernel)),
            None => kernel.run(),
        },
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        SimdPath::Avx2Fma => match pulp::x86::V3::try_new() {
            Some(simd) => simd.vectorize(Inlined(kernel)),
            None => kernel.run(),
        },
        _ => kernel.run(),
    }
}

/// Runs `kernel` with `path`'s vector type: `pulp::x86::V4` (8 doubles), `V3` (4) or
/// `pulp::Scalar` (1) for the baseline and for a path this CPU lacks. For kernels written with
/// explicit vectors, which do not depend on what the autovectorizer makes of a loop; `with_simd`
/// must be `#[inline(always)]`, like [`Kernel::run`].
#[inline(always)]
pub fn run_simd_on<K: pulp::WithSimd>(path: SimdPath, kernel: K) -> K::Output {
    use pulp::Simd;
    // `V3` and `V4` have an inherent `vectorize` (for closures) that shadows the trait's.
    match path {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        SimdPath::Avx512 => match pulp::x86::V4::try_new() {
            Some(simd) => Simd::vectorize(simd, kernel),
            None => Simd::vectorize(pulp::Scalar::new(), kernel),
        },
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        SimdPath::Avx2Fma => match pulp::x86::V3::try_new() {
            Some(simd) => Simd::vectorize(simd, kernel),
            None => Simd::vectorize(pulp::Scalar::new(), kernel),
        },
        _ => Simd::vectorize(pulp::Scalar::new(), kernel),
    }
}

/// The machine's peak double-precision FMA rate on `path`, in GFLOP/s, measured by running
/// independent chains of vector fused multiply-adds for about `seconds` (an FMA counts as two
/// flops). This is the yardstick the benchmarks report against: a kernel's GFLOP/s divided by
/// it is its fraction of what this core can do at its current clock. The chains are as many as
/// the FMA units need to stay busy (twelve: more than latency times ports on current cores),
/// held in registers like the accumulators of the kernels' register tiles.
///
/// Refuses a path this CPU cannot run.
pub fn peak_fma_gflops(path: SimdPath, seconds: f64) -> Result<f64, UnsupportedSimd> {
    peak_fma_gflops_in::<f64>(path, seconds)
}

/// [`peak_fma_gflops`] for fused multiply-adds on `T` (`f32`: twice the lanes per vector).
pub fn peak_fma_gflops_in<T: crate::Real>(path: SimdPath, seconds: f64) -> Result<f64, UnsupportedSimd> {
    if !path.is_available() {
        return Err(UnsupportedSimd { path, detected: SimdPath::detected() });
    }
    let round = |iterations: usize| -> (f64, f64) {
        let start = std::time::Instant::now();
        let chains = FmaChains::<T> { iterations, dtype: std::marker::PhantomData };
        let (flops, sink) = match path {
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            SimdPath::Avx512 => pulp::x86::V4::try_new().map(|simd| pulp::Simd::vectorize(simd, chains)),
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            SimdPath::Avx2Fma => pulp::x86::V3::try_new().map(|simd| pulp::Simd::vectorize(simd, chains)),
            // The baseline kernels' `mul_add` is scalar.
            _ => Some(pulp::Simd::vectorize(pulp::Scalar::new(), chains)),
        }
        .unwrap_or((0.0, 0.0));
        std::hint::black_box(sink);
        (flops, start.elapsed().as_secs_f64())
    };
    let mut iterations = 1 << 10;
    loop {
        let (_, elapsed) = round(iterations);
        if elapsed > 0.01 || iterations > 1 << 40 {
            break;
        }
        iterations *= 4;
    }
    let per_round = round(iterations).1.max(1e-9);
    let rounds = ((seconds / per_round).ceil() as usize).clamp(3, 1000);
    // The best round: the others lost time to the scheduler or other tenants.
    let best = (0..rounds).map(|_| round(iterations)).map(|(f, t)| f / t).fold(0.0, f64::max);
    Ok(best * 1e-9)
}

/// Twelve accumulators of one vector each, updated `iterations` times by a vector fused
/// multiply-add that depends on the accumulator's previous value (so the compiler can neither
/// drop nor merge them), written with explicit vectors so that the measurement does not depend
/// on the autovectorizer. Returns the flops done and a value that depends on all of them.
struct FmaChains<T> {
    iterations: usize,
    dtype: std::marker::PhantomData<T>,
}

impl<T: crate::Real> pulp::WithSimd for FmaChains<T> {
    type Output = (f64, f64);
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> (f64, f64) {
        const CHAINS: usize = 12;
        let x = T::splat(simd, std::hint::black_box(T::from_f64(0.999_999_9)));
        let y = T::splat(simd, std::hint::black_box(T::from_f64(1e-7)));
        let mut acc = [T::splat(simd, T::ONE); CHAINS];
        for _ in 0..self.iterations {
            for a in acc.iter_mut() {
                *a = T::vector_mul_add(simd, *a, x, y);
            }
        }
        let sink = acc.iter().map(|&a| T::vector_sum(simd, a).to_f64()).sum::<f64>();
        ((2 * T::lanes::<S>() * CHAINS * self.iterations) as f64, sink)
    }
}
