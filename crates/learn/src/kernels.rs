//! The arithmetic kernels under the landing model and the dual QP: dot products in two named
//! summation orders, their four-row form, the largest entry, and the softmax's exponentials.

use wide::f64x4;

/// The four running parts `p₀…p₃` of `Σ aᵢ bᵢ` (part `k` sums the products at `i ≡ k mod 4`,
/// in order) and the sum of the tail past the last whole chunk of 4: what both dot products
/// below combine, each in its own order.
#[inline(always)]
fn dot_parts(a: &[f64], b: &[f64]) -> ([f64; 4], f64) {
    let mut parts = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            parts[k] += x[k] * y[k];
        }
    }
    (parts, tail)
}

/// `Σ aᵢ bᵢ` from its four running parts ([`dot_parts`]) combined as `(p₀ + p₁) + (p₂ + p₃)`,
/// then the tail: the landing model's order.
#[inline(always)]
pub(crate) fn dot_adjacent_pairs(a: &[f64], b: &[f64]) -> f64 {
    let (p, tail) = dot_parts(a, b);
    (p[0] + p[1]) + (p[2] + p[3]) + tail
}

/// `Σ aᵢ bᵢ` from the same four parts combined in the other order, `(p₀ + p₂) + (p₁ + p₃)`,
/// then the tail: the dual QP's order (its Cholesky factor's bits depend on it, so it is kept
/// apart from the landing model's).
pub(crate) fn dot_alternate_pairs(a: &[f64], b: &[f64]) -> f64 {
    let (p, tail) = dot_parts(a, b);
    (p[0] + p[2]) + (p[1] + p[3]) + tail
}

/// A 4-lane vector of a chunk of 4.
#[inline(always)]
fn lanes(chunk: &[f64]) -> f64x4 {
    let Ok(&x) = <&[f64; 4]>::try_from(chunk) else {
        unreachable!("chunks of 4")
    };
    f64x4::new(x)
}

/// [`dot_adjacent_pairs`] of four rows with the same `b`, each summed exactly as [`dot_adjacent_pairs`] sums it (the same
/// bits): its four running parts are one 4-lane vector, and the four rows' vectors interleave,
/// so that no addition waits on the one before it. Rows of another length than `b` fall back to
/// [`dot_adjacent_pairs`].
#[inline(always)]
pub(crate) fn dots4(rows: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
    if rows.iter().any(|r| r.len() != b.len()) {
        return rows.map(|r| dot_adjacent_pairs(r, b));
    }
    let n = b.len() / 4 * 4;
    let mut parts = [f64x4::ZERO; 4];
    let [r0, r1, r2, r3] = rows.map(|r| r[..n].chunks_exact(4));
    for ((((y, x0), x1), x2), x3) in b[..n].chunks_exact(4).zip(r0).zip(r1).zip(r2).zip(r3) {
        let y = lanes(y);
        parts[0] += lanes(x0) * y;
        parts[1] += lanes(x1) * y;
        parts[2] += lanes(x2) * y;
        parts[3] += lanes(x3) * y;
    }
    let mut out = [0.0; 4];
    for ((o, p), r) in out.iter_mut().zip(parts).zip(&rows) {
        let p = p.to_array();
        let tail: f64 = r[n..].iter().zip(&b[n..]).map(|(x, y)| x * y).sum();
        *o = (p[0] + p[1]) + (p[2] + p[3]) + tail;
    }
    out
}

/// The largest entry (`−∞` for none), in four running maxima so that the loop vectorises.
#[inline(always)]
pub(crate) fn largest(xs: &[f64]) -> f64 {
    let mut m = [f64::NEG_INFINITY; 4];
    let mut chunks = xs.chunks_exact(4);
    for c in &mut chunks {
        for (m, &v) in m.iter_mut().zip(c) {
            *m = m.max(v);
        }
    }
    let tail = chunks
        .remainder()
        .iter()
        .fold(f64::NEG_INFINITY, |a, &b| a.max(b));
    m[0].max(m[1]).max(m[2].max(m[3])).max(tail)
}

/// `2^{j/64}` for `j = 0..64`: the table of [`exp_below`].
static EXP2_64THS: std::sync::LazyLock<[f64; 64]> =
    std::sync::LazyLock::new(|| std::array::from_fn(|j| (j as f64 / 64.0).exp2()));

/// Replaces each `l ≤ max` of `xs` by `e^{l − max}` and returns their sum: the softmax's
/// exponentials, `max` the largest logit. One branch-free loop the compiler vectorises but for the
/// table look-up (glibc's `exp` is a call per entry): `x = (64 m + j) ln 2 / 64 + r` with
/// `|r| ≤ ln 2 / 128` (Cody and Waite's two-part `ln 2`), `e^x = 2^m · 2^{j/64} · e^r` with
/// `2^{j/64}` from a table and `e^r` by its degree-5 Taylor polynomial (truncation below
/// `4·10⁻¹⁷`), and `2^m` built from its exponent bits. Within a few ulp of `f64::exp` (the test
/// checks 4); `l − max < −708` gives 0, a weight below `10⁻³⁰⁷` of the largest. Plain
/// multiplications and additions (no fused ones), so its bits are the same on every x86-64.
/// `exp_below`'s lower end: below it the weight is 0 (`e^{−708}` ≈ 3·10⁻³⁰⁸, `f64`'s smallest
/// normal number is 2.2·10⁻³⁰⁸, and `2^m` is built as a normal number).
const EXP_UNDERFLOW: f64 = -708.0;

#[inline(always)]
pub(crate) fn exp_below(xs: &mut [f64], max: f64) -> f64 {
    // ln 2 = LN2_HI + LN2_LO, the first with 21 trailing zero bits (k · LN2_HI / 64 is exact).
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    // 1.5 · 2⁵²: adding it rounds to an integer, which the low bits then hold.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let table = &*EXP2_64THS;
    let to_k = 64.0 * std::f64::consts::LOG2_E;
    let (hi, lo) = (LN2_HI / 64.0, LN2_LO / 64.0);
    // By blocks: the arithmetic in one vectorised pass, the table in a second.
    let mut js = [0u8; 64];
    for block in xs.chunks_mut(64) {
        for (x, j_out) in block.iter_mut().zip(js.iter_mut()) {
            let d = *x - max;
            let v = d.max(EXP_UNDERFLOW);
            let t = v * to_k + SHIFT;
            let k = t - SHIFT;
            let r = (v - k * hi) - k * lo;
            let p = r + r * r * (0.5 + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0))));
            // k = 64 m + j with m ∈ [−1022, 0]: 2^m is a normal number with biased exponent
            // m + 1023.
            let k_bits = t.to_bits().wrapping_sub(SHIFT.to_bits());
            *j_out = (k_bits & 63) as u8;
            let m_bits = ((k_bits as i64 >> 6) + 1023) as u64;
            *x = if d < EXP_UNDERFLOW {
                0.0
            } else {
                (1.0 + p) * f64::from_bits(m_bits << 52)
            };
        }
        for (x, &j) in block.iter_mut().zip(&js) {
            *x *= table[usize::from(j)];
        }
    }
    // The sum in four running parts (a sum in one chain would keep the loop above scalar).
    let mut parts = [0.0; 4];
    let mut chunks = xs.chunks_exact(4);
    for c in &mut chunks {
        for (s, &v) in parts.iter_mut().zip(c) {
            *s += v;
        }
    }
    let tail: f64 = chunks.remainder().iter().sum();
    (parts[0] + parts[1]) + (parts[2] + parts[3]) + tail
}

#[cfg(test)]
pub(crate) mod tests {
    use super::{dot_adjacent_pairs, dots4, exp_below};

    /// A generator of uniform draws in `[−1, 1)` (a fixed LCG: the tests need no seed crate).
    pub(crate) fn draws(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// `dots4` gives each row `dot_adjacent_pairs`'s bits (lengths with and without a remainder, rows of
    /// another length falling back), and `dot_adjacent_pairs` is within rounding of the plain sum.
    #[test]
    fn dots4_has_the_bits_of_dot() {
        let mut draw = draws(0x9e37_79b9_7f4a_7c15);
        for n in [0, 1, 3, 4, 5, 8, 63, 64, 67] {
            let b: Vec<f64> = (0..n).map(|_| draw() * 1e3).collect();
            let rows: Vec<Vec<f64>> = (0..4)
                .map(|_| (0..n).map(|_| draw() * 1e-3).collect())
                .collect();
            let got = dots4([&rows[0], &rows[1], &rows[2], &rows[3]], &b);
            for (g, r) in got.iter().zip(&rows) {
                assert_eq!(g.to_bits(), dot_adjacent_pairs(r, &b).to_bits(), "n = {n}");
                let plain: f64 = r.iter().zip(&b).map(|(x, y)| x * y).sum();
                assert!((g - plain).abs() <= 1e-12 * (1.0 + plain.abs()), "n = {n}");
            }
        }
        let (long, short) = (vec![1.5; 9], vec![2.0; 8]);
        let got = dots4([&long, &short, &short, &short], &short);
        assert_eq!(got, [dot_adjacent_pairs(&long, &short), 32.0, 32.0, 32.0]);
    }

    /// Within 4 ulp of `f64::exp` from −708 to 0 (a fine grid, the ends, and the points where
    /// the rounding of `x / ln 2` changes), 0 below −708, and the sum returned.
    #[test]
    fn exp_below_agrees_with_exp() {
        let mut xs: Vec<f64> = (0..=200_000)
            .map(|i| -708.0 * f64::from(i) / 200_000.0)
            .collect();
        xs.extend((0..1000).map(|k| -(f64::from(k) + 0.5) * std::f64::consts::LN_2));
        xs.extend([0.0, -0.0, -1e-300, -1e-17, -708.0, -707.999_999]);
        let mut ys = xs.clone();
        let total = exp_below(&mut ys, 0.0);
        let mut sum = 0.0;
        for (&x, &y) in xs.iter().zip(&ys) {
            let e = x.exp();
            assert!(
                (y - e).abs() <= 4.0 * f64::EPSILON * e,
                "exp({x}) = {e}, got {y}"
            );
            sum += y;
        }
        assert!(
            (total - sum).abs() <= 1e-12 * sum,
            "sum {total} against {sum}"
        );
        let mut low = [-708.5, -745.0, -1e6, f64::NEG_INFINITY];
        assert_eq!(exp_below(&mut low, 0.0), 0.0);
        assert_eq!(low, [0.0; 4]);
        // Shifted: e^{l − max}.
        let mut shifted = [3.0, 2.5, 3.0 - 700.0];
        exp_below(&mut shifted, 3.0);
        for (y, d) in shifted.iter().zip([0.0f64, -0.5, -700.0]) {
            assert!((y - d.exp()).abs() <= 4.0 * f64::EPSILON * d.exp());
        }
    }
}
