//! Thin, allocation-free wrappers over the `gemm` crate's f32 kernels (the matrix-product
//! kernels candle-core uses), plus the row-parallel elementwise helpers the network needs.
//!
//! Matrices are dense row-major slices; transposes and column sub-blocks are expressed as
//! strides, never copied.

use rayon::prelude::*;

/// A read-only strided view of a matrix: element (i, j) is at `data[offset + i*rs + j*cs]`.
#[derive(Clone, Copy)]
pub(crate) struct View<'a> {
    data: &'a [f32],
    offset: usize,
    rs: usize,
    cs: usize,
    rows: usize,
    cols: usize,
}

impl<'a> View<'a> {
    /// A row-major `rows x cols` matrix.
    pub(crate) fn new(data: &'a [f32], rows: usize, cols: usize) -> Self {
        assert!(data.len() >= rows * cols, "view larger than its buffer");
        Self { data, offset: 0, rs: cols, cs: 1, rows, cols }
    }

    /// The transpose (a strided view of the same memory).
    pub(crate) fn t(self) -> Self {
        Self { rs: self.cs, cs: self.rs, rows: self.cols, cols: self.rows, ..self }
    }

    /// Columns `start..start+count`.
    pub(crate) fn cols(self, start: usize, count: usize) -> Self {
        assert!(start + count <= self.cols, "column block out of range");
        Self { offset: self.offset + start * self.cs, cols: count, ..self }
    }

    fn check(&self) {
        if self.rows > 0 && self.cols > 0 {
            let last = self.offset + (self.rows - 1) * self.rs + (self.cols - 1) * self.cs;
            assert!(last < self.data.len(), "view exceeds its buffer");
        }
    }
}

/// The destination of a product: a row-major buffer with row stride `rs`, columns from `col0`.
pub(crate) struct Dst<'a> {
    data: &'a mut [f32],
    rs: usize,
    col0: usize,
}

impl<'a> Dst<'a> {
    /// A row-major `_ x cols` destination.
    pub(crate) fn new(data: &'a mut [f32], cols: usize) -> Self {
        Self { data, rs: cols, col0: 0 }
    }

    /// Columns from `col0` on of a row-major matrix with `cols` columns.
    pub(crate) fn cols_from(data: &'a mut [f32], cols: usize, col0: usize) -> Self {
        Self { data, rs: cols, col0 }
    }
}

/// `dst = scale * lhs * rhs` (or `dst += ...` when `accumulate`), on the current rayon pool.
pub(crate) fn matmul(dst: Dst<'_>, lhs: View<'_>, rhs: View<'_>, scale: f32, accumulate: bool) {
    let (m, k, n) = (lhs.rows, lhs.cols, rhs.cols);
    assert_eq!(k, rhs.rows, "inner dimensions differ");
    lhs.check();
    rhs.check();
    if m == 0 || n == 0 {
        return;
    }
    let last = (m - 1) * dst.rs + dst.col0 + n - 1;
    assert!(last < dst.data.len() && dst.col0 + n <= dst.rs, "destination too small");
    if k == 0 {
        if !accumulate {
            for row in dst.data.chunks_mut(dst.rs).take(m) {
                row[dst.col0..dst.col0 + n].fill(0.0);
            }
        }
        return;
    }
    let threads = rayon::current_num_threads();
    let par = if threads > 1 && m * n * k >= 1 << 18 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: every index the kernel touches was bounds-checked above (`check` and `last`),
    // the destination is uniquely borrowed and does not alias the read-only views.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.data.as_mut_ptr().add(dst.col0),
            1,
            dst.rs as isize,
            accumulate,
            lhs.data.as_ptr().add(lhs.offset),
            lhs.cs as isize,
            lhs.rs as isize,
            rhs.data.as_ptr().add(rhs.offset),
            rhs.cs as isize,
            rhs.rs as isize,
            1.0,
            scale,
            false,
            false,
            false,
            par,
        );
    }
}

/// Rows per parallel task for elementwise work.
const ROW_BLOCK: usize = 256;

/// Runs `work` compiled for AVX2 + FMA when the CPU has them (the closure is inlined into a
/// function with those features enabled, so its loops vectorize 8 wide), else as is. Rust
/// never contracts `a * b + c` into an FMA on its own, so both paths give identical results.
#[inline(always)]
pub(crate) fn vectorized<R>(work: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn avx2<R>(work: impl FnOnce() -> R) -> R {
            work()
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the running CPU supports every feature `avx2` was compiled for.
            return unsafe { avx2(work) };
        }
    }
    work()
}

/// Calls `op(row_index, row)` for every row of a row-major buffer, in parallel.
pub(crate) fn for_rows(buf: &mut [f32], cols: usize, op: impl Fn(usize, &mut [f32]) + Sync) {
    buf.par_chunks_mut(ROW_BLOCK * cols).enumerate().for_each(|(block, chunk)| {
        vectorized(|| {
            for (r, row) in chunk.chunks_mut(cols).enumerate() {
                op(block * ROW_BLOCK + r, row);
            }
        })
    });
}

/// `out[j] (+)= sum_i m[i, j]` over the first `rows` rows, with a fixed reduction order
/// (deterministic for a given thread count and size).
pub(crate) fn column_sums(m: &[f32], rows: usize, cols: usize, out: &mut [f32], accumulate: bool) {
    let partial: Vec<Vec<f64>> = m[..rows * cols]
        .par_chunks(ROW_BLOCK * cols)
        .map(|chunk| {
            let mut acc = vec![0.0f64; cols];
            vectorized(|| {
                for row in chunk.chunks(cols) {
                    for (a, &v) in acc.iter_mut().zip(row) {
                        *a += v as f64;
                    }
                }
            });
            acc
        })
        .collect();
    for (j, o) in out.iter_mut().enumerate().take(cols) {
        let s: f64 = partial.iter().map(|p| p[j]).sum();
        *o = if accumulate { *o + s as f32 } else { s as f32 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: &[f32], b: &[f32], m: usize, k: usize, n: usize) -> Vec<f32> {
        let mut c = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                c[i * n + j] = (0..k).map(|p| a[i * k + p] as f64 * b[p * n + j] as f64).sum::<f64>() as f32;
            }
        }
        c
    }

    fn data(len: usize, seed: u32) -> Vec<f32> {
        (0..len).map(|i| (((i as u32).wrapping_mul(2654435761).wrapping_add(seed) >> 8) % 1000) as f32 / 500.0 - 1.0).collect()
    }

    #[test]
    fn matmul_matches_naive_for_plain_transposed_and_blocked_views() {
        let (m, k, n) = (37, 19, 23);
        let a = data(m * k, 1);
        let b = data(k * n, 2);
        let want = naive(&a, &b, m, k, n);
        let mut c = vec![5.0; m * n];
        matmul(Dst::new(&mut c, n), View::new(&a, m, k), View::new(&b, k, n), 1.0, false);
        for (x, y) in c.iter().zip(&want) {
            assert!((x - y).abs() < 1e-4);
        }
        // transposed operands: (b^T)^T and accumulate with a scale
        let bt: Vec<f32> = (0..n * k).map(|idx| b[(idx % k) * n + idx / k]).collect();
        matmul(Dst::new(&mut c, n), View::new(&a, m, k), View::new(&bt, n, k).t(), 2.0, true);
        for (x, y) in c.iter().zip(&want) {
            assert!((x - 3.0 * y).abs() < 1e-3);
        }
        // a column block of the rhs into a column block of the destination
        let mut d = vec![0.0; m * (n + 2)];
        matmul(Dst::cols_from(&mut d, n + 2, 2), View::new(&a, m, k), View::new(&b, k, n).cols(3, 5), 1.0, false);
        for i in 0..m {
            for j in 0..5 {
                assert!((d[i * (n + 2) + 2 + j] - want[i * n + 3 + j]).abs() < 1e-4);
            }
            assert_eq!(d[i * (n + 2)], 0.0);
        }
    }

    #[test]
    fn vectorized_loops_match_plain_scalar_loops_bit_for_bit() {
        let (rows, cols) = (1000, 37);
        let m = data(rows * cols, 3);
        let bias = data(cols, 4);
        let mut fused = m.clone();
        for_rows(&mut fused, cols, |_, row| {
            for (v, b) in row.iter_mut().zip(&bias) {
                *v = (*v * 1.5 + b).max(0.0);
            }
        });
        let plain: Vec<f32> = m.iter().enumerate().map(|(i, v)| (v * 1.5 + bias[i % cols]).max(0.0)).collect();
        assert_eq!(fused, plain);
        let mut sums = vec![0.0; cols];
        column_sums(&m, rows, cols, &mut sums, false);
        for (j, &got) in sums.iter().enumerate() {
            let blocks = m.chunks(ROW_BLOCK * cols).map(|b| b.chunks(cols).map(|r| r[j] as f64).sum::<f64>());
            assert_eq!(got, blocks.sum::<f64>() as f32);
        }
    }

    #[test]
    fn column_sums_are_exact_on_small_integers() {
        let m: Vec<f32> = (0..1000 * 3).map(|i| (i % 7) as f32).collect();
        let mut out = vec![1.0; 3];
        column_sums(&m, 1000, 3, &mut out, true);
        let want: Vec<f32> = (0..3).map(|j| 1.0 + (0..1000).map(|i| ((i * 3 + j) % 7) as f32).sum::<f32>()).collect();
        assert_eq!(out, want);
    }
}
