//! Small dense linear algebra on row-major slices, for the matrices of a few states that RK4
//! sensitivities and condensing multiply (where a BLAS call would cost more than it saves).

/// `c = a b` for row-major `a` (`r x k`) and `b` (`k x q`); `c` is overwritten. The sum over
/// `k` runs in index order with separate multiplies and adds (no FMA), so the result does not
/// depend on the target's instruction set.
pub fn matmul(a: &[f64], b: &[f64], r: usize, k: usize, q: usize, c: &mut [f64]) {
    for i in 0..r {
        let row = &mut c[i * q..(i + 1) * q];
        row.fill(0.0);
        for p in 0..k {
            let aip = a[i * k + p];
            for (cj, &bj) in row.iter_mut().zip(&b[p * q..(p + 1) * q]) {
                *cj += aip * bj;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn matmul_is_the_row_major_product() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]; // 2 x 3
        let b = [1.0, 0.0, 0.0, 1.0, 1.0, 1.0]; // 3 x 2
        let mut c = [f64::NAN; 4];
        super::matmul(&a, &b, 2, 3, 2, &mut c);
        assert_eq!(c, [4.0, 5.0, 10.0, 11.0]);
    }
}
