//! The fits' one pair of triangular solves, with a lower-triangular Cholesky factor `L` held by
//! rows: `L y = b` forward and `Lᵀ x = y` backward. The updatable factor of the normal equations
//! and the dense factor of the dual Newton step both solve through them.

/// A lower-triangular matrix by rows.
pub(super) trait Lower {
    /// Row `i` from column 0 to the diagonal: `L[i][0..=i]` (entries beyond are not read).
    fn row(&self, i: usize) -> &[f64];
}

impl Lower for Vec<Vec<f64>> {
    fn row(&self, i: usize) -> &[f64] {
        &self[i]
    }
}

/// A dense `n × n` row-major matrix whose lower triangle is `L`.
pub(super) struct Dense<'a> {
    /// The entries, row-major.
    pub(super) a: &'a [f64],
    /// The order.
    pub(super) n: usize,
}

impl Lower for Dense<'_> {
    fn row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n..i * self.n + i + 1]
    }
}

/// Solves `L y = b` in place: `y` holds `b` on entry and the first `y.len()` rows of `L` are
/// used.
pub(super) fn forward(l: &impl Lower, y: &mut [f64]) {
    for i in 0..y.len() {
        let row = l.row(i);
        let mut s = y[i];
        for (t, &v) in row[..i].iter().enumerate() {
            s -= v * y[t];
        }
        y[i] = s / row[i];
    }
}

/// Solves `Lᵀ x = y` in place: `y` holds `y` on entry and `x` on return.
pub(super) fn backward(l: &impl Lower, y: &mut [f64]) {
    let n = y.len();
    for i in (0..n).rev() {
        let mut v = y[i];
        for (t, &yt) in y.iter().enumerate().skip(i + 1) {
            v -= l.row(t)[i] * yt;
        }
        y[i] = v / l.row(i)[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `L Lᵀ x = b` on a 3 × 3 factor, against the product multiplied out by hand.
    #[test]
    fn forward_then_backward_inverts_l_times_l_transposed() {
        let l = vec![vec![2.0], vec![1.0, 3.0], vec![-1.0, 0.5, 1.5]];
        let x = [1.0, -2.0, 0.5];
        // b = L (Lᵀ x), entry by entry.
        let lt_x: Vec<f64> = (0..3)
            .map(|i| (i..3).map(|k| l[k][i] * x[k]).sum())
            .collect();
        let b: Vec<f64> = (0..3)
            .map(|i| (0..=i).map(|k| l[i][k] * lt_x[k]).sum())
            .collect();
        let mut y = b.clone();
        forward(&l, &mut y);
        for (a, e) in y.iter().zip(&lt_x) {
            assert!((a - e).abs() < 1e-12, "{y:?} vs {lt_x:?}");
        }
        backward(&l, &mut y);
        for (a, e) in y.iter().zip(&x) {
            assert!((a - e).abs() < 1e-12, "{y:?} vs {x:?}");
        }
        let dense = [2.0, 9.0, 9.0, 1.0, 3.0, 9.0, -1.0, 0.5, 1.5];
        let mut z = b;
        let d = Dense { a: &dense, n: 3 };
        forward(&d, &mut z);
        backward(&d, &mut z);
        assert_eq!(z, y, "the dense and the ragged factor solve alike");
    }
}
