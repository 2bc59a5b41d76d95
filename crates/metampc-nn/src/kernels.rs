//! Small dense kernels: the matrix products every pass of the network is made of.
//!
//! One operation, `C (m x n) = [C + | 1 bias^T +] A (m x k) B (k x n)`, with `B` and `C`
//! row-major (unit stride along `n`) and `A` either row-major or column-major, so that the
//! products of a layer, `X W^T + 1 b^T`, `D W` and `D^T X`, all map onto it (only `W^T` is
//! packed, once per pass). The work is tiled into register blocks of up to `6 x V` vectors: per
//! step of `k`, `V` vector loads of a `B` row, up to six broadcasts of `A`, and up to `6 V`
//! fused multiply-adds into accumulators that stay in registers (enough independent chains to
//! hide the FMA latency, few enough loads per FMA for the front end). `V` is 4 on AVX-512 (24 of
//! the 32 registers; 6 x 32 tiles) and 2 on AVX2 (12 of 16; 6 x 8). The full-width column strips
//! come first, each visited by every row panel, so the strip of `B` stays in L1; the last
//! columns take narrower tiles. With `n = 1` the product is a matrix-vector product and takes
//! dot-product or axpy form instead, which vectorizes along `k` or `m`.
//!
//! The vector paths write the tiles with `pulp`'s explicit vector types, compiled per
//! instruction set by [`crate::simd`]: the autovectorizer kept 12 accumulators in registers but
//! not 24, and did not keep the accumulators out of memory once the store had three forms. The
//! baseline path (and the last columns on every path) uses generic scalar tiles. Every kernel
//! is `#[inline(always)]` so that it is compiled inside the dispatched function. Each output's
//! sum runs over `k` in a fixed order with one fused multiply-add per term, from zero, and the
//! bias or the old `C` is added last, whatever the tile, the path or the thread: results are
//! bitwise equal on every path and thread count.

// The products take BLAS-style operands (sizes, each matrix with its leading dimension).
#![allow(clippy::too_many_arguments)]

use metampc_core::{Dtype, Real};
use pulp::Simd;

use crate::simd::{Kernel, SimdPath, active_path, count_flops, run_on, run_simd_on};

/// Storage of the `A` operand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Layout {
    /// `A[i, p] = data[i * ld + p]`.
    RowMajor,
    /// `A[i, p] = data[p * ld + i]` (the transpose of a row-major matrix).
    ColMajor,
}

/// A read-only view of the `A` operand.
#[derive(Clone, Copy)]
pub(crate) struct MatA<'a, T> {
    pub data: &'a [T],
    pub ld: usize,
    pub layout: Layout,
}

impl<'a, T> MatA<'a, T> {
    /// Row-major `A` with leading dimension `ld`.
    pub fn rows(data: &'a [T], ld: usize) -> Self {
        Self { data, ld, layout: Layout::RowMajor }
    }
    /// `A` is the transpose of a row-major matrix with leading dimension `ld`.
    pub fn transposed(data: &'a [T], ld: usize) -> Self {
        Self { data, ld, layout: Layout::ColMajor }
    }
}

/// `C = A B` (`accumulate = false`) or `C += A B` (`accumulate = true`), on the active path.
pub(crate) fn gemm<T: Real>(
    accumulate: bool,
    m: usize,
    n: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    let store = if accumulate { Store::Add } else { Store::Overwrite };
    count_flops(m, n, k);
    gemm_on(active_path(), store, m, n, k, a, b, ldb, c, ldc);
}

/// `C = 1 bias^T + A B`: a layer's pre-activations, each row the bias plus the products, in
/// the same bits as filling `C` with the bias and adding `A B`, without the pass that fills it.
pub(crate) fn gemm_bias<T: Real>(
    bias: &[T],
    m: usize,
    n: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    count_flops(m, n, k);
    gemm_on(active_path(), Store::AddRow(&bias[..n]), m, n, k, a, b, ldb, c, ldc);
}

/// What a tile does with its sums.
#[derive(Clone, Copy)]
pub(crate) enum Store<'a, T> {
    /// `C = A B`.
    Overwrite,
    /// `C += A B`.
    Add,
    /// `C[i, j] = row[j] + (A B)[i, j]`.
    AddRow(&'a [T]),
}

impl<T: Real> Store<'_, T> {
    /// The scalar form: `out` is the row of `C` at columns `j0..`, `sums` its tile's sums.
    #[inline(always)]
    fn apply(self, out: &mut [T], sums: &[T], j0: usize) {
        match self {
            Store::Overwrite => out.copy_from_slice(sums),
            Store::Add => {
                for (o, v) in out.iter_mut().zip(sums) {
                    *o += *v;
                }
            }
            Store::AddRow(row) => {
                for ((o, v), r) in out.iter_mut().zip(sums).zip(&row[j0..]) {
                    *o = *r + *v;
                }
            }
        }
    }
}

/// [`gemm`] on a given (available) path.
pub(crate) fn gemm_on<T: Real>(
    path: SimdPath,
    store: Store<'_, T>,
    m: usize,
    n: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    let args = GemmArgs { store, m, n, k, a, b, ldb, c, ldc };
    run_simd_on(path, GemmVec(args));
}

/// [`gemm_vectors`] (or [`gemm_tiled`] on the baseline) as a kernel for the dispatcher.
struct GemmVec<'a, 'b, 'c, T>(GemmArgs<'a, 'b, 'c, T>);

impl<T: Real> pulp::WithSimd for GemmVec<'_, '_, '_, T> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let GemmArgs { store, m, n, k, a, b, ldb, c, ldc } = self.0;
        // The tile's width in vectors follows the register count (32 on AVX-512, 16 on AVX2),
        // which the width of an f64 vector tells apart; an f32 tile is twice as many columns.
        match S::F64_LANES {
            8 => gemm_vectors::<S, T, 4>(simd, store, m, n, k, a, b, ldb, c, ldc),
            4 => gemm_vectors::<S, T, 2>(simd, store, m, n, k, a, b, ldb, c, ldc),
            _ => gemm_tiled(store, m, n, k, a, b, ldb, c, ldc),
        }
    }
}

/// [`gemm_tiled`] with explicit vector tiles of up to `6 x V` vectors.
#[inline(always)]
fn gemm_vectors<S: Simd, T: Real, const V: usize>(
    simd: S,
    store: Store<'_, T>,
    m: usize,
    n: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    if m == 0 || n == 0 || k == 0 || n == 1 {
        return gemm_tiled(store, m, n, k, a, b, ldb, c, ldc);
    }
    // Full-width strips first, each visited by every row panel in turn, so that the strip of
    // `B` (k x 32 doubles on AVX-512) stays in L1 while the panels of `A` pass.
    let strip = V * T::lanes::<S>();
    let full = n - n % strip;
    for j0 in (0..full).step_by(strip) {
        let mut i0 = 0;
        while i0 < m {
            let rows = panel_height(m - i0);
            match rows {
                6 => tile_vectors::<S, T, 6, V>(simd, store, i0, j0, k, a, b, ldb, c, ldc),
                5 => tile_vectors::<S, T, 5, V>(simd, store, i0, j0, k, a, b, ldb, c, ldc),
                4 => tile_vectors::<S, T, 4, V>(simd, store, i0, j0, k, a, b, ldb, c, ldc),
                3 => tile_vectors::<S, T, 3, V>(simd, store, i0, j0, k, a, b, ldb, c, ldc),
                2 => tile_vectors::<S, T, 2, V>(simd, store, i0, j0, k, a, b, ldb, c, ldc),
                _ => tile_vectors::<S, T, 1, V>(simd, store, i0, j0, k, a, b, ldb, c, ldc),
            }
            i0 += rows;
        }
    }
    if full == n {
        return;
    }
    let mut i0 = 0;
    while i0 < m {
        let rows = panel_height(m - i0);
        match rows {
            6 => row_panel_vectors::<S, T, 6, V>(simd, store, i0, full, n, k, a, b, ldb, c, ldc),
            5 => row_panel_vectors::<S, T, 5, V>(simd, store, i0, full, n, k, a, b, ldb, c, ldc),
            4 => row_panel_vectors::<S, T, 4, V>(simd, store, i0, full, n, k, a, b, ldb, c, ldc),
            3 => row_panel_vectors::<S, T, 3, V>(simd, store, i0, full, n, k, a, b, ldb, c, ldc),
            2 => row_panel_vectors::<S, T, 2, V>(simd, store, i0, full, n, k, a, b, ldb, c, ldc),
            _ => row_panel_vectors::<S, T, 1, V>(simd, store, i0, full, n, k, a, b, ldb, c, ldc),
        }
        i0 += rows;
    }
}

/// Columns `j_start..n` of one panel of `R` rows: vector tiles `V` vectors wide, then narrower
/// ones, then scalar tiles for the last columns.
#[inline(always)]
fn row_panel_vectors<S: Simd, T: Real, const R: usize, const V: usize>(
    simd: S,
    store: Store<'_, T>,
    i0: usize,
    j_start: usize,
    n: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    let lanes = T::lanes::<S>();
    let mut j0 = j_start;
    while n - j0 >= V * lanes {
        tile_vectors::<S, T, R, V>(simd, store, i0, j0, k, a, b, ldb, c, ldc);
        j0 += V * lanes;
    }
    if V > 2 && n - j0 >= 2 * lanes {
        tile_vectors::<S, T, R, 2>(simd, store, i0, j0, k, a, b, ldb, c, ldc);
        j0 += 2 * lanes;
    }
    if n - j0 >= lanes {
        tile_vectors::<S, T, R, 1>(simd, store, i0, j0, k, a, b, ldb, c, ldc);
        j0 += lanes;
    }
    last_columns::<T, R>(store, i0, j0, n, k, a, b, ldb, c, ldc);
}

/// The `V` vectors of `row[start..]`.
#[inline(always)]
fn vector_row<S: Simd, T: Real, const V: usize>(row: &[T], start: usize) -> [T::Vector<S>; V] {
    let vectors = T::as_vectors::<S>(&row[start..start + V * T::lanes::<S>()]).0;
    std::array::from_fn(|v| vectors[v])
}

/// `acc[r][v] += x[r] b[v]` for one step of `k`, one fused multiply-add per entry.
#[inline(always)]
fn rank_one<S: Simd, T: Real, const R: usize, const V: usize>(
    simd: S,
    acc: &mut [[T::Vector<S>; V]; R],
    x: [T; R],
    b: &[T::Vector<S>; V],
) {
    for r in 0..R {
        let x = T::splat(simd, x[r]);
        for v in 0..V {
            acc[r][v] = T::vector_mul_add(simd, x, b[v], acc[r][v]);
        }
    }
}

/// [`tile`] with the accumulators as `R x V` explicit vectors.
#[inline(always)]
fn tile_vectors<S: Simd, T: Real, const R: usize, const V: usize>(
    simd: S,
    store: Store<'_, T>,
    i0: usize,
    j0: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    let width = V * T::lanes::<S>();
    let mut acc = [[T::splat(simd, T::ZERO); V]; R];
    // `B`'s columns of this tile, row `p` at `p * ldb`; one bounds check here for all of them.
    let b = &b[j0..j0 + (k - 1) * ldb + width];
    match a.layout {
        Layout::RowMajor => {
            let rows: [&[T]; R] = std::array::from_fn(|r| &a.data[(i0 + r) * a.ld..(i0 + r) * a.ld + k]);
            // Two steps of `k` per iteration: half the loop and row-pointer bookkeeping.
            let pairs = k / 2;
            for q in 0..pairs {
                let p = 2 * q;
                let b0 = vector_row::<S, T, V>(b, p * ldb);
                let b1 = vector_row::<S, T, V>(b, (p + 1) * ldb);
                let xs: [&[T; 2]; R] = std::array::from_fn(|r| rows[r][p..p + 2].try_into().expect("two steps"));
                rank_one::<S, T, R, V>(simd, &mut acc, std::array::from_fn(|r| xs[r][0]), &b0);
                rank_one::<S, T, R, V>(simd, &mut acc, std::array::from_fn(|r| xs[r][1]), &b1);
            }
            if k % 2 == 1 {
                let p = k - 1;
                let bv = vector_row::<S, T, V>(b, p * ldb);
                rank_one::<S, T, R, V>(simd, &mut acc, std::array::from_fn(|r| rows[r][p]), &bv);
            }
        }
        Layout::ColMajor => {
            for p in 0..k {
                let bv = vector_row::<S, T, V>(b, p * ldb);
                let col: &[T; R] = a.data[p * a.ld + i0..p * a.ld + i0 + R].try_into().expect("tile height");
                rank_one::<S, T, R, V>(simd, &mut acc, *col, &bv);
            }
        }
    }
    // Indexed by constants only, so the accumulators stay in registers.
    let row_add: [T::Vector<S>; V] = match store {
        Store::AddRow(row) => vector_row::<S, T, V>(row, j0),
        _ => [T::splat(simd, T::ZERO); V],
    };
    for r in 0..R {
        let out = T::as_mut_vectors::<S>(&mut c[(i0 + r) * ldc + j0..(i0 + r) * ldc + j0 + width]).0;
        let out: &mut [T::Vector<S>; V] = out.try_into().expect("tile width");
        for v in 0..V {
            out[v] = match store {
                Store::Overwrite => acc[r][v],
                Store::Add => T::vector_add(simd, out[v], acc[r][v]),
                Store::AddRow(_) => T::vector_add(simd, row_add[v], acc[r][v]),
            };
        }
    }
}

/// The operands of one product.
struct GemmArgs<'a, 'b, 'c, T> {
    store: Store<'a, T>,
    m: usize,
    n: usize,
    k: usize,
    a: MatA<'a, T>,
    b: &'b [T],
    ldb: usize,
    c: &'c mut [T],
    ldc: usize,
}

/// [`gemm`] in generic scalar tiles, 8 columns wide for panels of four or more rows, wider for
/// thinner panels: the baseline path, and matrix-vector products on every path.
#[inline(always)]
fn gemm_tiled<T: Real>(
    store: Store<'_, T>,
    m: usize,
    n: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        for i in 0..m {
            let out = &mut c[i * ldc..i * ldc + n];
            match store {
                Store::Overwrite => out.fill(T::ZERO),
                Store::Add => {}
                Store::AddRow(row) => out.copy_from_slice(&row[..n]),
            }
        }
        return;
    }
    if n == 1 {
        let accumulate = match store {
            Store::Overwrite => false,
            Store::Add => true,
            Store::AddRow(row) => {
                for i in 0..m {
                    c[i * ldc] = row[0];
                }
                true
            }
        };
        match a.layout {
            Layout::RowMajor => return gemv_dot(accumulate, m, k, a, b, ldb, c, ldc),
            Layout::ColMajor if ldc == 1 && ldb == 1 => {
                return gemv_axpy(accumulate, m, k, a, b, c);
            }
            Layout::ColMajor => {}
        }
    }
    let mut i0 = 0;
    while i0 < m {
        let rows = panel_height(m - i0);
        match rows {
            6 => row_panel::<T, 6, 8>(store, i0, n, k, a, b, ldb, c, ldc),
            5 => row_panel::<T, 5, 8>(store, i0, n, k, a, b, ldb, c, ldc),
            4 => row_panel::<T, 4, 8>(store, i0, n, k, a, b, ldb, c, ldc),
            3 => row_panel::<T, 3, 16>(store, i0, n, k, a, b, ldb, c, ldc),
            2 => row_panel::<T, 2, 16>(store, i0, n, k, a, b, ldb, c, ldc),
            _ => row_panel::<T, 1, 32>(store, i0, n, k, a, b, ldb, c, ldc),
        }
        i0 += rows;
    }
}

/// Rows of the next panel: 6 (the tiles' full height) while plenty remain, then an even split of the
/// rest so that no thin panel is left over (20 = 6 + 6 + 4 + 4, 64 = 9 x 6 + 5 + 5).
#[inline(always)]
fn panel_height(remaining: usize) -> usize {
    match remaining {
        0..=6 => remaining,
        7..=11 => remaining.div_ceil(2),
        _ => 6,
    }
}

/// One panel of `R` rows: tiles `NR` wide, then narrower ones for the last columns.
#[inline(always)]
fn row_panel<T: Real, const R: usize, const NR: usize>(
    store: Store<'_, T>,
    i0: usize,
    n: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    let mut j0 = 0;
    while n - j0 >= NR {
        tile::<T, R, NR>(store, i0, j0, k, a, b, ldb, c, ldc);
        j0 += NR;
    }
    if NR > 16 && n - j0 >= 16 {
        tile::<T, R, 16>(store, i0, j0, k, a, b, ldb, c, ldc);
        j0 += 16;
    }
    if NR > 8 && n - j0 >= 8 {
        tile::<T, R, 8>(store, i0, j0, k, a, b, ldb, c, ldc);
        j0 += 8;
    }
    last_columns::<T, R>(store, i0, j0, n, k, a, b, ldb, c, ldc);
}

/// Columns `j0..n` of a panel, fewer than a vector's width: scalar tiles 8, 4, 2 and 1 wide.
/// A vector holds up to 16 numbers (f32 on AVX-512), so up to 15 columns are left here.
#[inline(always)]
fn last_columns<T: Real, const R: usize>(
    store: Store<'_, T>,
    i0: usize,
    mut j0: usize,
    n: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    debug_assert!(n - j0 < 16, "last_columns takes fewer than 16 columns, got {}", n - j0);
    if n - j0 >= 8 {
        tile::<T, R, 8>(store, i0, j0, k, a, b, ldb, c, ldc);
        j0 += 8;
    }
    if n - j0 >= 4 {
        tile::<T, R, 4>(store, i0, j0, k, a, b, ldb, c, ldc);
        j0 += 4;
    }
    if n - j0 >= 2 {
        tile::<T, R, 2>(store, i0, j0, k, a, b, ldb, c, ldc);
        j0 += 2;
    }
    if n - j0 >= 1 {
        tile::<T, R, 1>(store, i0, j0, k, a, b, ldb, c, ldc);
    }
}

/// One `R x C` block of `C`: accumulate over all of `k` in registers, then store or add.
#[inline(always)]
fn tile<T: Real, const R: usize, const C: usize>(
    store: Store<'_, T>,
    i0: usize,
    j0: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    let acc = match a.layout {
        Layout::RowMajor => {
            let rows: [&[T]; R] = std::array::from_fn(|r| &a.data[(i0 + r) * a.ld..(i0 + r) * a.ld + k]);
            micro_rows::<T, R, C>(k, rows, b, ldb, j0)
        }
        Layout::ColMajor => micro::<T, R, C>(
            k,
            |p| {
                let col = &a.data[p * a.ld + i0..p * a.ld + i0 + R];
                std::array::from_fn(|r| col[r])
            },
            b,
            ldb,
            j0,
        ),
    };
    for (r, acc_row) in acc.iter().enumerate() {
        store.apply(&mut c[(i0 + r) * ldc + j0..(i0 + r) * ldc + j0 + C], acc_row, j0);
    }
}

/// The register block: `acc[r][j] += A[i0 + r, p] B[p, j0 + j]` for every `p`.
#[inline(always)]
fn micro<T: Real, const R: usize, const C: usize>(
    k: usize,
    a_at: impl Fn(usize) -> [T; R],
    b: &[T],
    ldb: usize,
    j0: usize,
) -> [[T; C]; R] {
    let mut acc = [[T::ZERO; C]; R];
    for p in 0..k {
        let row: &[T; C] = b[p * ldb + j0..p * ldb + j0 + C].try_into().expect("tile width");
        let av = a_at(p);
        for r in 0..R {
            for j in 0..C {
                acc[r][j] = av[r].mul_add(row[j], acc[r][j]);
            }
        }
    }
    acc
}

/// [`micro`] for row-major `A`, whose `R` entries of one step of `k` lie in `R` different rows:
/// the rows are read four steps at a time through fixed-size blocks, so each row costs one
/// bounds check per four steps and every entry is broadcast straight from memory (reading them
/// one by one, the bounds checks and row pointers outnumber the registers and the entries go
/// through scalar loads plus register broadcasts, which compete with the FMAs for their port).
/// The rows of `B` come from `chunks`, one length check per step (about 3 % faster than
/// indexing). Each output's sum runs over `k` in the same order as in [`micro`].
#[inline(always)]
fn micro_rows<T: Real, const R: usize, const C: usize>(
    k: usize,
    rows: [&[T]; R],
    b: &[T],
    ldb: usize,
    j0: usize,
) -> [[T; C]; R] {
    const STEPS: usize = 4;
    let mut acc = [[T::ZERO; C]; R];
    let mut b_rows = b[j0..].chunks(ldb);
    let mut p = 0;
    while p + STEPS <= k {
        let blocks: [&[T; STEPS]; R] =
            std::array::from_fn(|r| rows[r][p..p + STEPS].try_into().expect("block of four steps"));
        for q in 0..STEPS {
            let row: &[T; C] = b_rows.next().expect("k rows")[..C].try_into().expect("tile width");
            for r in 0..R {
                let x = blocks[r][q];
                for j in 0..C {
                    acc[r][j] = x.mul_add(row[j], acc[r][j]);
                }
            }
        }
        p += STEPS;
    }
    for p in p..k {
        let row: &[T; C] = b_rows.next().expect("k rows")[..C].try_into().expect("tile width");
        for r in 0..R {
            let x = rows[r][p];
            for j in 0..C {
                acc[r][j] = x.mul_add(row[j], acc[r][j]);
            }
        }
    }
    acc
}

/// `n = 1`, row-major `A`: each output is a dot product of a row of `A` with `b`.
#[inline(always)]
fn gemv_dot<T: Real>(
    accumulate: bool,
    m: usize,
    k: usize,
    a: MatA<'_, T>,
    b: &[T],
    ldb: usize,
    c: &mut [T],
    ldc: usize,
) {
    for i in 0..m {
        let row = &a.data[i * a.ld..i * a.ld + k];
        let value = if ldb == 1 {
            dot(row, &b[..k])
        } else {
            row.iter().enumerate().fold(T::ZERO, |s, (p, &x)| x.mul_add(b[p * ldb], s))
        };
        if accumulate {
            c[i * ldc] += value;
        } else {
            c[i * ldc] = value;
        }
    }
}

/// `n = 1`, column-major `A` (`A^T` stored row-major): `c = sum_p b[p] A^T[p, :]`.
#[inline(always)]
fn gemv_axpy<T: Real>(accumulate: bool, m: usize, k: usize, a: MatA<'_, T>, b: &[T], c: &mut [T]) {
    let c = &mut c[..m];
    if !accumulate {
        c.fill(T::ZERO);
    }
    for (p, &bp) in b[..k].iter().enumerate() {
        let row = &a.data[p * a.ld..p * a.ld + m];
        for (ci, &x) in c.iter_mut().zip(row) {
            *ci = bp.mul_add(x, *ci);
        }
    }
}

/// Dot product with sixteen independent accumulators (four vectors, so the dependency chains
/// are short enough to hide the FMA latency), summed pairwise at the end.
#[inline(always)]
pub(crate) fn dot<T: Real>(x: &[T], y: &[T]) -> T {
    const LANES: usize = 16;
    let mut acc = [T::ZERO; LANES];
    let split = x.len() - x.len() % LANES;
    let (xc, xt) = x.split_at(split);
    let (yc, yt) = y.split_at(split);
    for (xs, ys) in xc.chunks_exact(LANES).zip(yc.chunks_exact(LANES)) {
        for j in 0..LANES {
            acc[j] = xs[j].mul_add(ys[j], acc[j]);
        }
    }
    let mut tail = T::ZERO;
    for (a, b) in xt.iter().zip(yt) {
        tail = a.mul_add(*b, tail);
    }
    let mut width = LANES / 2;
    while width > 0 {
        for j in 0..width {
            let upper = acc[j + width];
            acc[j] += upper;
        }
        width /= 2;
    }
    acc[0] + tail
}

/// `dst (cols x rows) = src (rows x cols)^T`, both row-major and contiguous.
///
/// Four source rows at a time, so each store writes four consecutive destination entries and the
/// four reads stream along their rows. The weights change on every optimizer step, so this runs
/// once per layer per pass: it is compiled for the active instruction set like the products.
pub(crate) fn transpose<T: Real>(src: &[T], rows: usize, cols: usize, dst: &mut [T]) {
    transpose_on(active_path(), src, rows, cols, dst);
}

/// [`transpose`] on a given path: the vector paths transpose 4 x 4 blocks in registers (AVX
/// shuffles of four f64 rows, SSE shuffles of four f32 rows: four loads, eight shuffles and four
/// stores per sixteen entries, where the scalar form is bound by sixteen stores); the baseline
/// and the edges move entries one by one. A transpose moves values without arithmetic, so every
/// path gives the same result.
pub(crate) fn transpose_on<T: Real>(path: SimdPath, src: &[T], rows: usize, cols: usize, dst: &mut [T]) {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    if path != SimdPath::Baseline
        && let Some(simd) = pulp::x86::V3::try_new()
    {
        return match T::DTYPE {
            Dtype::Float64 => avx_transpose::blocks::<T, f64>(simd, src, rows, cols, dst),
            Dtype::Float32 => avx_transpose::blocks::<T, f32>(simd, src, rows, cols, dst),
        };
    }
    run_on(path, Transpose { src, rows, cols, dst });
}

#[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
mod avx_transpose {
    #[cfg(target_arch = "x86")]
    use std::arch::x86::{__m128, __m256d};
    #[cfg(target_arch = "x86_64")]
    use std::arch::x86_64::{__m128, __m256d};

    use pulp::cast;
    use pulp::x86::V3;

    /// An element type whose 4 x 4 blocks transpose in registers.
    pub(super) trait Block4: Copy + pulp::bytemuck::Pod {
        /// Rows `[a, b, c, d]` in, columns out.
        fn transpose_4x4(simd: V3, rows: [[Self; 4]; 4]) -> [[Self; 4]; 4];
    }

    impl Block4 for f64 {
        /// Two unpacks pair the entries of two rows, two lane permutes join the halves.
        #[inline(always)]
        fn transpose_4x4(simd: V3, rows: [[f64; 4]; 4]) -> [[f64; 4]; 4] {
            let [a, b, c, d] = rows.map(cast::<[f64; 4], __m256d>);
            let avx = simd.avx;
            let ab_even = avx._mm256_unpacklo_pd(a, b); // a0 b0 a2 b2
            let ab_odd = avx._mm256_unpackhi_pd(a, b); // a1 b1 a3 b3
            let cd_even = avx._mm256_unpacklo_pd(c, d); // c0 d0 c2 d2
            let cd_odd = avx._mm256_unpackhi_pd(c, d); // c1 d1 c3 d3
            [
                avx._mm256_permute2f128_pd::<0x20>(ab_even, cd_even), // a0 b0 c0 d0
                avx._mm256_permute2f128_pd::<0x20>(ab_odd, cd_odd),   // a1 b1 c1 d1
                avx._mm256_permute2f128_pd::<0x31>(ab_even, cd_even), // a2 b2 c2 d2
                avx._mm256_permute2f128_pd::<0x31>(ab_odd, cd_odd),   // a3 b3 c3 d3
            ]
            .map(cast)
        }
    }

    impl Block4 for f32 {
        /// Two unpacks interleave pairs of rows, two moves join their halves (`_MM_TRANSPOSE4_PS`).
        #[inline(always)]
        fn transpose_4x4(simd: V3, rows: [[f32; 4]; 4]) -> [[f32; 4]; 4] {
            let [a, b, c, d] = rows.map(cast::<[f32; 4], __m128>);
            let sse = simd.sse;
            let ab_low = sse._mm_unpacklo_ps(a, b); // a0 b0 a1 b1
            let ab_high = sse._mm_unpackhi_ps(a, b); // a2 b2 a3 b3
            let cd_low = sse._mm_unpacklo_ps(c, d); // c0 d0 c1 d1
            let cd_high = sse._mm_unpackhi_ps(c, d); // c2 d2 c3 d3
            [
                sse._mm_movelh_ps(ab_low, cd_low),   // a0 b0 c0 d0
                sse._mm_movehl_ps(cd_low, ab_low),   // a1 b1 c1 d1
                sse._mm_movelh_ps(ab_high, cd_high), // a2 b2 c2 d2
                sse._mm_movehl_ps(cd_high, ab_high), // a3 b3 c3 d3
            ]
            .map(cast)
        }
    }

    /// [`Blocks`] on `T`'s slices, `E` the type `T::DTYPE` names (so the casts reinterpret
    /// nothing).
    pub(super) fn blocks<T: metampc_core::Real, E: Block4>(
        simd: V3,
        src: &[T],
        rows: usize,
        cols: usize,
        dst: &mut [T],
    ) {
        use pulp::bytemuck::{cast_slice, cast_slice_mut};
        simd.vectorize(Blocks::<E> { simd, src: cast_slice(src), rows, cols, dst: cast_slice_mut(dst) });
    }

    /// [`super::transpose_on`]'s vector form, for `V3::vectorize` (AVX2 and AVX-512 CPUs).
    struct Blocks<'a, 'b, E> {
        simd: V3,
        src: &'a [E],
        rows: usize,
        cols: usize,
        dst: &'b mut [E],
    }

    impl<E: Block4> pulp::NullaryFnOnce for Blocks<'_, '_, E> {
        type Output = ();
        #[inline(always)]
        fn call(self) {
            let Blocks { simd, src, rows, cols, dst } = self;
            if rows == 0 || cols == 0 {
                return;
            }
            let (src, dst) = (&src[..rows * cols], &mut dst[..rows * cols]);
            let full_cols = cols - cols % 4;
            // Four source rows at a time, walked as slices and chunks: a block costs no bounds
            // check but its four stores' (indexing each entry, the checks outweighed the
            // shuffles on the network's small matrices).
            for (b, four_rows) in src.chunks_exact(4 * cols).enumerate() {
                let i0 = 4 * b;
                let r: [&[E]; 4] = std::array::from_fn(|q| &four_rows[q * cols..(q + 1) * cols]);
                let mut quads = r.map(|row| row[..full_cols].chunks_exact(4));
                for out in dst[..full_cols * rows].chunks_exact_mut(4 * rows) {
                    let block: [[E; 4]; 4] = std::array::from_fn(|q| {
                        quads[q].next().expect("a block per four columns").try_into().expect("four entries")
                    });
                    for (q, column) in E::transpose_4x4(simd, block).into_iter().enumerate() {
                        out[q * rows + i0..][..4].copy_from_slice(&column);
                    }
                }
                for j in full_cols..cols {
                    for (q, row) in r.iter().enumerate() {
                        dst[j * rows + i0 + q] = row[j];
                    }
                }
            }
            for i in rows - rows % 4..rows {
                for (j, &v) in src[i * cols..(i + 1) * cols].iter().enumerate() {
                    dst[j * rows + i] = v;
                }
            }
        }
    }
}

/// [`transpose`] as a [`Kernel`].
struct Transpose<'a, 'b, T> {
    src: &'a [T],
    rows: usize,
    cols: usize,
    dst: &'b mut [T],
}

impl<T: Real> Kernel for Transpose<'_, '_, T> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let Transpose { src, rows, cols, dst } = self;
        let (src, dst) = (&src[..rows * cols], &mut dst[..rows * cols]);
        if rows == 1 || cols == 1 {
            dst.copy_from_slice(src);
            return;
        }
        let mut i0 = 0;
        while i0 + 4 <= rows {
            let r: [&[T]; 4] = std::array::from_fn(|q| &src[(i0 + q) * cols..(i0 + q + 1) * cols]);
            for (j, out) in dst.chunks_exact_mut(rows).enumerate() {
                let out = &mut out[i0..i0 + 4];
                out[0] = r[0][j];
                out[1] = r[1][j];
                out[2] = r[2][j];
                out[3] = r[3][j];
            }
            i0 += 4;
        }
        for i in i0..rows {
            let row = &src[i * cols..(i + 1) * cols];
            for (out, &v) in dst.chunks_exact_mut(rows).zip(row) {
                out[i] = v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use metampc_core::Rng;

    /// `A B` in `f64` from `T` operands (exact products), with `sum |a| |b|` per entry, which
    /// bounds the rounding error of any summation order in `T`: `k u sum |a| |b|` to first order.
    fn naive<T: Real>(
        m: usize,
        n: usize,
        k: usize,
        a: &dyn Fn(usize, usize) -> T,
        b: &[T],
        ldb: usize,
    ) -> (Vec<f64>, Vec<f64>) {
        let (mut c, mut magnitude) = (vec![0.0; m * n], vec![0.0; m * n]);
        for i in 0..m {
            for j in 0..n {
                let terms = (0..k).map(|p| a(i, p).to_f64() * b[p * ldb + j].to_f64());
                c[i * n + j] = terms.clone().sum();
                magnitude[i * n + j] = terms.map(f64::abs).sum();
            }
        }
        (c, magnitude)
    }

    /// `A[i, p]` read through either layout.
    type Entry<'a, T> = Box<dyn Fn(usize, usize) -> T + 'a>;

    fn normals<T: Real>(rng: &mut Rng, count: usize) -> Vec<T> {
        (0..count).map(|_| T::from_f64(rng.normal())).collect()
    }

    fn gemm_matches_naive<T: Real>() {
        let mut rng = Rng::new(1);
        let u = T::EPSILON.to_f64() / 2.0;
        for &(m, n, k) in &[
            (1, 1, 1),
            (3, 1, 5),
            (4, 8, 3),
            (5, 9, 7),
            (64, 20, 64),
            (3, 64, 64),
            (7, 13, 1),
            (2, 3, 0),
            (6, 35, 9),
            (64, 8, 1),
            (6, 15, 20),
            (5, 31, 4),
            (3, 79, 2),
        ] {
            let a: Vec<T> = normals(&mut rng, m * k);
            let b: Vec<T> = normals(&mut rng, k * n);
            for layout in [Layout::RowMajor, Layout::ColMajor] {
                let (view, at): (MatA<'_, T>, Entry<'_, T>) = match layout {
                    Layout::RowMajor => (MatA::rows(&a, k), Box::new(|i, p| a[i * k + p])),
                    Layout::ColMajor => (MatA::transposed(&a, m), Box::new(|i, p| a[p * m + i])),
                };
                let (expected, magnitude) = naive(m, n, k, &*at, &b, n);
                let mut c = vec![T::ONE; m * n];
                gemm(false, m, n, k, view, &b, n, &mut c, n);
                for ((x, y), g) in c.iter().zip(&expected).zip(&magnitude) {
                    let bound = (k as f64 + 1.0) * u * g;
                    assert!((x.to_f64() - y).abs() <= bound, "{} {m}x{n}x{k} {layout:?}", T::DTYPE);
                }
                gemm(true, m, n, k, view, &b, n, &mut c, n);
                for ((x, y), g) in c.iter().zip(&expected).zip(&magnitude) {
                    let bound = (k as f64 + 3.0) * u * 2.0 * g;
                    assert!((x.to_f64() - 2.0 * y).abs() <= bound, "{} accumulate {m}x{n}x{k} {layout:?}", T::DTYPE);
                }
            }
        }
    }

    #[test]
    fn gemm_matches_naive_for_all_edge_shapes() {
        gemm_matches_naive::<f64>();
        gemm_matches_naive::<f32>();
    }

    /// Every path the CPU has gives the same bits as the baseline, on shapes that exercise every
    /// tile width of both tilings and both matrix-vector forms.
    #[test]
    fn every_path_is_bitwise_equal_to_the_baseline() {
        every_path_matches_the_baseline::<f64>();
        every_path_matches_the_baseline::<f32>();
    }

    fn every_path_matches_the_baseline<T: Real>() {
        let mut rng = Rng::new(2);
        let paths: Vec<SimdPath> = SimdPath::ALL.into_iter().filter(|p| p.is_available()).collect();
        assert!(paths.contains(&SimdPath::Baseline));
        // With f32's doubled lanes the tiles are 16 or 64 columns wide: 130 and 97 reach every
        // narrower vector tile and the scalar ones.
        let shapes = [
            (20, 64, 64),
            (64, 64, 20),
            (6, 61, 9),
            (5, 47, 64),
            (3, 33, 7),
            (1, 63, 64),
            (64, 1, 64),
            (7, 130, 5),
            (4, 97, 3),
        ];
        for &(m, n, k) in &shapes {
            let a: Vec<T> = normals(&mut rng, m * k);
            let b: Vec<T> = normals(&mut rng, k * n);
            let row: Vec<T> = normals(&mut rng, n);
            for view in [MatA::rows(&a, k), MatA::transposed(&a, m)] {
                for store in [Store::Overwrite, Store::Add, Store::AddRow(&row)] {
                    let mut reference = vec![T::from_f64(0.5); m * n];
                    gemm_on(SimdPath::Baseline, store, m, n, k, view, &b, n, &mut reference, n);
                    for &path in &paths {
                        let mut c = vec![T::from_f64(0.5); m * n];
                        gemm_on(path, store, m, n, k, view, &b, n, &mut c, n);
                        let same = c.iter().zip(&reference).all(|(x, y)| x.to_f64().to_bits() == y.to_f64().to_bits());
                        assert!(same, "{path} differs from the baseline on {} {m}x{n}x{k} {:?}", T::DTYPE, view.layout);
                    }
                }
            }
        }
    }

    /// A layer's pre-activations in one pass give the bits of filling `C` with the bias and
    /// adding the products, on every path and for every tile width (and `k = 0`, `n = 1`).
    #[test]
    fn bias_rows_match_filling_then_adding() {
        let mut rng = Rng::new(3);
        for &(m, n, k) in &[(20, 64, 64), (256, 64, 64), (7, 61, 9), (20, 3, 64), (5, 1, 8), (4, 9, 0)] {
            let a: Vec<f64> = (0..m * k).map(|_| rng.normal()).collect();
            let b: Vec<f64> = (0..k * n).map(|_| rng.normal()).collect();
            let bias: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
            let mut filled: Vec<f64> = (0..m).flat_map(|_| bias.iter().copied()).collect();
            gemm(true, m, n, k, MatA::rows(&a, k), &b, n, &mut filled, n);
            for path in SimdPath::ALL.into_iter().filter(|p| p.is_available()) {
                let mut c = vec![f64::NAN; m * n];
                gemm_on(path, Store::AddRow(&bias), m, n, k, MatA::rows(&a, k), &b, n, &mut c, n);
                let same = c.iter().zip(&filled).all(|(x, y)| x.to_bits() == y.to_bits());
                assert!(same, "{path}: bias rows differ from fill + add on {m}x{n}x{k}");
            }
        }
    }

    /// Every path, every edge: whole 4 x 4 blocks, leftover rows and columns, vectors.
    #[test]
    fn transposes_match_the_definition_on_every_path() {
        transposes_match_the_definition::<f64>();
        transposes_match_the_definition::<f32>();
    }

    fn transposes_match_the_definition<T: Real>() {
        for &(rows, cols) in &[(64, 64), (64, 8), (3, 64), (13, 9), (4, 4), (7, 5), (1, 6), (6, 1), (2, 2)] {
            let src: Vec<T> = (0..rows * cols).map(|v| T::from_f64(v as f64 + 0.25)).collect();
            for path in SimdPath::ALL.into_iter().filter(|p| p.is_available()) {
                let mut dst = vec![T::from_f64(f64::NAN); rows * cols];
                transpose_on(path, &src, rows, cols, &mut dst);
                for i in 0..rows {
                    for j in 0..cols {
                        assert_eq!(dst[j * rows + i], src[i * cols + j], "{path} {rows}x{cols} at ({i}, {j})");
                    }
                }
            }
        }
    }

    #[test]
    fn transpose_round_trips() {
        let src: Vec<f64> = (0..(13 * 9)).map(|v| v as f64).collect();
        let mut t = vec![0.0; src.len()];
        let mut back = vec![0.0; src.len()];
        transpose(&src, 13, 9, &mut t);
        assert_eq!(t[9 * 13 - 1], src[13 * 9 - 1]);
        assert_eq!(t[1], src[9]);
        transpose(&t, 9, 13, &mut back);
        assert_eq!(src, back);
    }
}
