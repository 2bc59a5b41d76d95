//! Small dense kernels: the matrix products every pass of the network is made of.
//!
//! One operation, `C (m x n) = [C +] A (m x k) B (k x n)`, with `B` and `C` row-major (unit stride
//! along `n`) and `A` either row-major or column-major, so that the products of a layer,
//! `X W^T`, `D W` and `D^T X`, all map onto it (only `W^T` is packed, once per pass). The work is
//! tiled into register blocks of up to `6 x NR`: per step of `k`, `NR / lanes` vector loads of a
//! `B` row, up to six broadcasts of `A`, and up to twelve fused multiply-adds into accumulators
//! that stay in registers (enough independent chains to hide the FMA latency). `NR` is 16 on
//! AVX-512 (two 8-wide vectors per row) and 8 on AVX2 (two 4-wide ones); panels with fewer rows
//! use wider tiles to keep the accumulator count up; edge tiles use narrower instances of the same
//! kernel. With `n = 1` the product is a matrix-vector product and takes dot-product or axpy form
//! instead, which vectorizes along `k` or `m`.
//!
//! The kernels are written once, generically, and compiled per instruction set by
//! [`crate::simd`]; every one is `#[inline(always)]` so that it is compiled inside the
//! dispatched function. Each output's sum runs over `k` in a fixed order with one fused
//! multiply-add per term, whatever the tile, the path or the thread: results are bitwise equal
//! on every path and thread count.

use crate::simd::{Kernel, SimdPath, active_path, run_on};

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
pub(crate) struct MatA<'a> {
    pub data: &'a [f64],
    pub ld: usize,
    pub layout: Layout,
}

impl<'a> MatA<'a> {
    /// Row-major `A` with leading dimension `ld`.
    pub fn rows(data: &'a [f64], ld: usize) -> Self {
        Self { data, ld, layout: Layout::RowMajor }
    }
    /// `A` is the transpose of a row-major matrix with leading dimension `ld`.
    pub fn transposed(data: &'a [f64], ld: usize) -> Self {
        Self { data, ld, layout: Layout::ColMajor }
    }
}

/// `C = A B` (`accumulate = false`) or `C += A B` (`accumulate = true`), on the active path.
pub(crate) fn gemm(
    accumulate: bool,
    m: usize,
    n: usize,
    k: usize,
    a: MatA<'_>,
    b: &[f64],
    ldb: usize,
    c: &mut [f64],
    ldc: usize,
) {
    GEMM_FLOPS.with(|count| count.set(count.get() + 2 * (m * n * k) as u64));
    gemm_on(active_path(), accumulate, m, n, k, a, b, ldb, c, ldc);
}

thread_local! {
    /// Flops of the products this thread has run (`2 m n k` each), read by
    /// [`crate::simd::count_gemm_flops`] to report GFLOP/s without hand-counted formulas.
    pub(crate) static GEMM_FLOPS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// [`gemm`] on a given (available) path.
pub(crate) fn gemm_on(
    path: SimdPath,
    accumulate: bool,
    m: usize,
    n: usize,
    k: usize,
    a: MatA<'_>,
    b: &[f64],
    ldb: usize,
    c: &mut [f64],
    ldc: usize,
) {
    let args = GemmArgs { accumulate, m, n, k, a, b, ldb, c, ldc };
    match path {
        SimdPath::Avx512 => run_on(path, Gemm::<16>(args)),
        _ => run_on(path, Gemm::<8>(args)),
    }
}

/// The operands of one product.
struct GemmArgs<'a, 'b, 'c> {
    accumulate: bool,
    m: usize,
    n: usize,
    k: usize,
    a: MatA<'a>,
    b: &'b [f64],
    ldb: usize,
    c: &'c mut [f64],
    ldc: usize,
}

/// [`gemm_tiled`] as a [`Kernel`] for the dispatcher.
struct Gemm<'a, 'b, 'c, const NR: usize>(GemmArgs<'a, 'b, 'c>);

impl<const NR: usize> Kernel for Gemm<'_, '_, '_, NR> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        let GemmArgs { accumulate, m, n, k, a, b, ldb, c, ldc } = self.0;
        gemm_tiled::<NR>(accumulate, m, n, k, a, b, ldb, c, ldc);
    }
}

/// The body of [`gemm`] with tiles `NR` columns wide for panels of four or more rows.
#[inline(always)]
fn gemm_tiled<const NR: usize>(
    accumulate: bool,
    m: usize,
    n: usize,
    k: usize,
    a: MatA<'_>,
    b: &[f64],
    ldb: usize,
    c: &mut [f64],
    ldc: usize,
) {
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            for i in 0..m {
                c[i * ldc..i * ldc + n].fill(0.0);
            }
        }
        return;
    }
    if n == 1 {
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
        match (rows, NR) {
            (6, 16) => row_panel::<6, 16>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            (5, 16) => row_panel::<5, 16>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            (4, 16) => row_panel::<4, 16>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            (3, 16) => row_panel::<3, 32>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            (2, 16) => row_panel::<2, 32>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            (_, 16) => row_panel::<1, 32>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            (6, _) => row_panel::<6, 8>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            (5, _) => row_panel::<5, 8>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            (4, _) => row_panel::<4, 8>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            (3, _) => row_panel::<3, 16>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            (2, _) => row_panel::<2, 16>(accumulate, i0, n, k, a, b, ldb, c, ldc),
            _ => row_panel::<1, 32>(accumulate, i0, n, k, a, b, ldb, c, ldc),
        }
        i0 += rows;
    }
}

/// Rows of the next panel: 6 (12 accumulators) while plenty remain, then an even split of the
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
fn row_panel<const R: usize, const NR: usize>(
    accumulate: bool,
    i0: usize,
    n: usize,
    k: usize,
    a: MatA<'_>,
    b: &[f64],
    ldb: usize,
    c: &mut [f64],
    ldc: usize,
) {
    let mut j0 = 0;
    while n - j0 >= NR {
        tile::<R, NR>(accumulate, i0, j0, k, a, b, ldb, c, ldc);
        j0 += NR;
    }
    if NR > 16 && n - j0 >= 16 {
        tile::<R, 16>(accumulate, i0, j0, k, a, b, ldb, c, ldc);
        j0 += 16;
    }
    if NR > 8 && n - j0 >= 8 {
        tile::<R, 8>(accumulate, i0, j0, k, a, b, ldb, c, ldc);
        j0 += 8;
    }
    if n - j0 >= 4 {
        tile::<R, 4>(accumulate, i0, j0, k, a, b, ldb, c, ldc);
        j0 += 4;
    }
    if n - j0 >= 2 {
        tile::<R, 2>(accumulate, i0, j0, k, a, b, ldb, c, ldc);
        j0 += 2;
    }
    if n - j0 >= 1 {
        tile::<R, 1>(accumulate, i0, j0, k, a, b, ldb, c, ldc);
    }
}

/// One `R x C` block of `C`: accumulate over all of `k` in registers, then store or add.
#[inline(always)]
fn tile<const R: usize, const C: usize>(
    accumulate: bool,
    i0: usize,
    j0: usize,
    k: usize,
    a: MatA<'_>,
    b: &[f64],
    ldb: usize,
    c: &mut [f64],
    ldc: usize,
) {
    let acc = match a.layout {
        Layout::RowMajor => {
            let rows: [&[f64]; R] = std::array::from_fn(|r| &a.data[(i0 + r) * a.ld..(i0 + r) * a.ld + k]);
            micro_rows::<R, C>(k, rows, b, ldb, j0)
        }
        Layout::ColMajor => micro::<R, C>(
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
        let out = &mut c[(i0 + r) * ldc + j0..(i0 + r) * ldc + j0 + C];
        if accumulate {
            for (o, v) in out.iter_mut().zip(acc_row) {
                *o += v;
            }
        } else {
            out.copy_from_slice(acc_row);
        }
    }
}

/// The register block: `acc[r][j] += A[i0 + r, p] B[p, j0 + j]` for every `p`.
#[inline(always)]
fn micro<const R: usize, const C: usize>(
    k: usize,
    a_at: impl Fn(usize) -> [f64; R],
    b: &[f64],
    ldb: usize,
    j0: usize,
) -> [[f64; C]; R] {
    let mut acc = [[0.0f64; C]; R];
    for p in 0..k {
        let row: &[f64; C] = b[p * ldb + j0..p * ldb + j0 + C].try_into().expect("tile width");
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
fn micro_rows<const R: usize, const C: usize>(
    k: usize,
    rows: [&[f64]; R],
    b: &[f64],
    ldb: usize,
    j0: usize,
) -> [[f64; C]; R] {
    const STEPS: usize = 4;
    let mut acc = [[0.0f64; C]; R];
    let mut b_rows = b[j0..].chunks(ldb);
    let mut p = 0;
    while p + STEPS <= k {
        let blocks: [&[f64; STEPS]; R] =
            std::array::from_fn(|r| rows[r][p..p + STEPS].try_into().expect("block of four steps"));
        for q in 0..STEPS {
            let row: &[f64; C] = b_rows.next().expect("k rows")[..C].try_into().expect("tile width");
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
        let row: &[f64; C] = b_rows.next().expect("k rows")[..C].try_into().expect("tile width");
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
fn gemv_dot(accumulate: bool, m: usize, k: usize, a: MatA<'_>, b: &[f64], ldb: usize, c: &mut [f64], ldc: usize) {
    for i in 0..m {
        let row = &a.data[i * a.ld..i * a.ld + k];
        let value = if ldb == 1 {
            dot(row, &b[..k])
        } else {
            row.iter().enumerate().fold(0.0, |s, (p, &x)| x.mul_add(b[p * ldb], s))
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
fn gemv_axpy(accumulate: bool, m: usize, k: usize, a: MatA<'_>, b: &[f64], c: &mut [f64]) {
    let c = &mut c[..m];
    if !accumulate {
        c.fill(0.0);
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
pub(crate) fn dot(x: &[f64], y: &[f64]) -> f64 {
    const LANES: usize = 16;
    let mut acc = [0.0f64; LANES];
    let split = x.len() - x.len() % LANES;
    let (xc, xt) = x.split_at(split);
    let (yc, yt) = y.split_at(split);
    for (xs, ys) in xc.chunks_exact(LANES).zip(yc.chunks_exact(LANES)) {
        for j in 0..LANES {
            acc[j] = xs[j].mul_add(ys[j], acc[j]);
        }
    }
    let mut tail = 0.0;
    for (a, b) in xt.iter().zip(yt) {
        tail = a.mul_add(*b, tail);
    }
    let mut width = LANES / 2;
    while width > 0 {
        for j in 0..width {
            acc[j] += acc[j + width];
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
pub(crate) fn transpose(src: &[f64], rows: usize, cols: usize, dst: &mut [f64]) {
    run_on(active_path(), Transpose { src, rows, cols, dst });
}

/// [`transpose`] as a [`Kernel`].
struct Transpose<'a, 'b> {
    src: &'a [f64],
    rows: usize,
    cols: usize,
    dst: &'b mut [f64],
}

impl Kernel for Transpose<'_, '_> {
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
            let r: [&[f64]; 4] = std::array::from_fn(|q| &src[(i0 + q) * cols..(i0 + q + 1) * cols]);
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

    fn naive(m: usize, n: usize, k: usize, a: &dyn Fn(usize, usize) -> f64, b: &[f64], ldb: usize) -> Vec<f64> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                c[i * n + j] = (0..k).map(|p| a(i, p) * b[p * ldb + j]).sum();
            }
        }
        c
    }

    #[test]
    fn gemm_matches_naive_for_all_edge_shapes() {
        let mut rng = Rng::new(1);
        for &(m, n, k) in
            &[(1, 1, 1), (3, 1, 5), (4, 8, 3), (5, 9, 7), (64, 20, 64), (3, 64, 64), (7, 13, 1), (2, 3, 0)]
        {
            let a: Vec<f64> = (0..m * k).map(|_| rng.normal()).collect();
            let b: Vec<f64> = (0..k * n).map(|_| rng.normal()).collect();
            for layout in [Layout::RowMajor, Layout::ColMajor] {
                let (view, at): (MatA<'_>, Box<dyn Fn(usize, usize) -> f64>) = match layout {
                    Layout::RowMajor => (MatA::rows(&a, k), Box::new(|i, p| a[i * k + p])),
                    Layout::ColMajor => (MatA::transposed(&a, m), Box::new(|i, p| a[p * m + i])),
                };
                let expected = naive(m, n, k, &*at, &b, n);
                let mut c = vec![1.0; m * n];
                gemm(false, m, n, k, view, &b, n, &mut c, n);
                for (x, y) in c.iter().zip(&expected) {
                    assert!((x - y).abs() < 1e-12, "{m}x{n}x{k} {layout:?}");
                }
                gemm(true, m, n, k, view, &b, n, &mut c, n);
                for (x, y) in c.iter().zip(&expected) {
                    assert!((x - 2.0 * y).abs() < 1e-12, "accumulate {m}x{n}x{k} {layout:?}");
                }
            }
        }
    }

    /// Every path the CPU has gives the same bits as the baseline, on shapes that exercise every
    /// tile width of both tilings and both matrix-vector forms.
    #[test]
    fn every_path_is_bitwise_equal_to_the_baseline() {
        let mut rng = Rng::new(2);
        let paths: Vec<SimdPath> = SimdPath::ALL.into_iter().filter(|p| p.is_available()).collect();
        assert!(paths.contains(&SimdPath::Baseline));
        for &(m, n, k) in &[(20, 64, 64), (64, 64, 20), (6, 61, 9), (5, 47, 64), (3, 33, 7), (1, 63, 64), (64, 1, 64)] {
            let a: Vec<f64> = (0..m * k).map(|_| rng.normal()).collect();
            let b: Vec<f64> = (0..k * n).map(|_| rng.normal()).collect();
            for view in [MatA::rows(&a, k), MatA::transposed(&a, m)] {
                let mut reference = vec![0.5; m * n];
                gemm_on(SimdPath::Baseline, true, m, n, k, view, &b, n, &mut reference, n);
                for &path in &paths {
                    let mut c = vec![0.5; m * n];
                    gemm_on(path, true, m, n, k, view, &b, n, &mut c, n);
                    let same = c.iter().zip(&reference).all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "{path} differs from the baseline on {m}x{n}x{k} {:?}", view.layout);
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
