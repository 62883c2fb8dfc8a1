//! The look-up layouts of the decay family's gains: each item's nonzero counts in four lanes
//! ([`Lanes`]), and the counts of three parts packed into one byte ([`Groups`]), with the sums
//! and buffers they share.

/// The nonzero counts' offsets of each item, split by the partial sum of [`lookup_sum`] they
/// fall in (part `i` in lane `i mod 4`, the parts past the last whole four in lane 0), each lane in
/// part order: a gain is then a look-up per nonzero count instead of one per part, and equals
/// `lookup_sum` over every part to the bit (a zero count's entry is `±0.0`, and each lane adds
/// the same terms in the same order). Kept when at most 3/4 of the counts are nonzero.
///
/// For the gains, the four lanes are interleaved and padded to the longest with the offset of a
/// zero count (part 0's), so that one loop carries four independent sums: a lane's running sum
/// starts at `+0.0` and adding `±0.0` to it leaves it unchanged, so the padding changes no bit.
#[derive(Debug, Clone)]
pub(super) struct Lanes {
    /// `starts[u]..starts[u + 1]`: item `u`'s nonzero offsets in `at`, lane after lane.
    pub(super) starts: Vec<u32>,
    pub(super) at: Vec<u32>,
    /// `rows[u]..rows[u + 1]`: item `u`'s rows of four offsets (one per lane) in `padded`.
    pub(super) rows: Vec<u32>,
    pub(super) padded: Vec<[u32; 4]>,
}

impl Lanes {
    pub(super) fn new(
        offsets: &[u32],
        n_items: usize,
        n_parts: usize,
        width: usize,
    ) -> Option<Self> {
        let nonzero = offsets
            .iter()
            .enumerate()
            .filter(|&(k, &at)| at as usize != (k % n_parts) * width)
            .count();
        if 4 * nonzero > 3 * n_items * n_parts {
            return None;
        }
        let whole = n_parts - n_parts % 4;
        let lane = |part: usize| if part < whole { part % 4 } else { 0 };
        let mut lanes = Self {
            starts: Vec::with_capacity(n_items + 1),
            at: Vec::with_capacity(nonzero),
            rows: Vec::with_capacity(n_items + 1),
            padded: Vec::with_capacity(nonzero / 3),
        };
        lanes.starts.push(0);
        lanes.rows.push(0);
        let mut split: [Vec<u32>; 4] = Default::default();
        for row in offsets.chunks_exact(n_parts) {
            split.iter_mut().for_each(Vec::clear);
            for (part, &o) in row.iter().enumerate() {
                if o as usize != part * width {
                    split[lane(part)].push(o);
                }
            }
            let longest = split.iter().map(Vec::len).max().unwrap_or(0);
            for j in 0..longest {
                // Offset 0 is part 0's zero count.
                lanes
                    .padded
                    .push([0, 1, 2, 3].map(|l| split[l].get(j).copied().unwrap_or(0)));
            }
            split.iter().for_each(|l| lanes.at.extend_from_slice(l));
            lanes.starts.push(u32::try_from(lanes.at.len()).ok()?);
            lanes.rows.push(u32::try_from(lanes.padded.len()).ok()?);
        }
        Some(lanes)
    }

    /// `lookup_sum` of the item's whole row.
    #[inline]
    pub(super) fn sum(&self, item: usize, table: &[f64]) -> f64 {
        let rows = &self.padded[self.rows[item] as usize..self.rows[item + 1] as usize];
        let (mut a0, mut a1, mut a2, mut a3) = (0.0, 0.0, 0.0, 0.0);
        for r in rows {
            a0 += table[r[0] as usize];
            a1 += table[r[1] as usize];
            a2 += table[r[2] as usize];
            a3 += table[r[3] as usize];
        }
        (a0 + a2) + (a1 + a3)
    }

    /// The item's nonzero offsets, in any order.
    #[inline]
    pub(super) fn row(&self, item: usize) -> &[u32] {
        &self.at[self.starts[item] as usize..self.starts[item + 1] as usize]
    }
}

/// Counts of consecutive parts packed into one byte per group, for [`Objective::gains`]: a batch
/// builds, per group, the table of every code's gain (the sum of its parts' table entries) and a
/// gain is then one look-up per group (3 instead of 9 for the paper's 9 parts with counts ≤ 5).
#[derive(Debug, Clone)]
pub(super) struct Groups {
    /// `n_items × n_groups` codes `Σ_k c_(g·size+k) · width^k`.
    pub(super) codes: Vec<u8>,
    /// Parts per group (2 or 3).
    pub(super) size: usize,
    pub(super) n_groups: usize,
    /// Codes per group: `width^size`.
    pub(super) span: usize,
}

impl Groups {
    /// Packs the counts when `width^size ≤ 256` for a group size of 3 or 2 and the batch tables
    /// (`n_groups · span` entries, built once per batch) are no larger than the item count.
    pub(super) fn pack(
        offsets: &[u32],
        n_items: usize,
        n_parts: usize,
        width: usize,
    ) -> Option<Self> {
        let size = [3usize, 2].into_iter().find(|&size| {
            let span = width.pow(size as u32);
            span <= 256 && n_parts > 1 && n_parts.div_ceil(size) * span <= n_items
        })?;
        let n_groups = n_parts.div_ceil(size);
        let mut codes = vec![0u8; n_items * n_groups];
        for (row, out) in offsets
            .chunks_exact(n_parts)
            .zip(codes.chunks_exact_mut(n_groups))
        {
            for (g, (parts, code)) in row.chunks(size).zip(out.iter_mut()).enumerate() {
                // Offsets are `part · width + count`; the code keeps the counts.
                let packed = parts
                    .iter()
                    .enumerate()
                    .rev()
                    .fold(0usize, |acc, (k, &at)| {
                        acc * width + (at as usize - (g * size + k) * width)
                    });
                // Each count is below `width` and `width^size ≤ 256`.
                *code = packed as u8;
            }
        }
        Some(Self {
            codes,
            size,
            n_groups,
            span: width.pow(size as u32),
        })
    }

    /// Adds `scales[t]` to `hist[i][c_(items[t], i)]` for every part `i` (`hist` is
    /// `n_parts × width`, zeroed): one update per group and item into a histogram over codes, whose
    /// cells are far apart enough that consecutive updates rarely touch the same one, then summed
    /// out onto each part's counts.
    pub(super) fn histogram(
        &self,
        items: &[usize],
        scales: &[f64],
        n_parts: usize,
        width: usize,
        hist: &mut [f64],
    ) {
        with_zeroed(self.n_groups * self.span, |by_code| {
            self.histogram_by_code(items, scales, n_parts, width, by_code, hist);
        });
    }

    /// [`Groups::histogram`] with its code histogram `by_code` (`n_groups × span`, zeroed).
    pub(super) fn histogram_by_code(
        &self,
        items: &[usize],
        scales: &[f64],
        n_parts: usize,
        width: usize,
        by_code: &mut [f64],
        hist: &mut [f64],
    ) {
        for (&item, &scale) in items.iter().zip(scales) {
            if scale != 0.0 {
                self.scatter(item, self.span, scale, by_code);
            }
        }
        self.sum_out(by_code, self.span, n_parts, width, hist);
    }

    /// Adds the code histogram `by_code` (`n_groups × span`) onto the parts' count histograms
    /// `hist` (`n_parts × width`): code `a + width·b (+ width²·c)` counts once for each of its
    /// parts, at that part's count.
    /// Group `j`'s histogram starts at `j · stride`.
    pub(super) fn sum_out(
        &self,
        by_code: &[f64],
        stride: usize,
        n_parts: usize,
        width: usize,
        hist: &mut [f64],
    ) {
        for (j, h) in by_code.chunks(stride).take(self.n_groups).enumerate() {
            let h = &h[..self.span];
            let (mut ha, mut hb, mut hc) = ([0.0; 16], [0.0; 16], [0.0; 16]);
            if self.size == 2 {
                for (row, b) in h.chunks_exact(width).zip(&mut hb) {
                    for (&v, a) in row.iter().zip(&mut ha) {
                        *a += v;
                        *b += v;
                    }
                }
            } else {
                for (plane, c) in h.chunks_exact(width * width).zip(&mut hc) {
                    for (row, b) in plane.chunks_exact(width).zip(&mut hb) {
                        let mut sum = 0.0;
                        for (&v, a) in row.iter().zip(&mut ha) {
                            *a += v;
                            sum += v;
                        }
                        *b += sum;
                        *c += sum;
                    }
                }
            }
            let first = j * self.size;
            for (k, local) in [ha, hb, hc].iter().take(self.size).enumerate() {
                if first + k < n_parts {
                    let part = &mut hist[(first + k) * width..(first + k + 1) * width];
                    for (o, &v) in part.iter_mut().zip(local) {
                        *o += v;
                    }
                }
            }
        }
    }

    /// `out[t]` = the gain of `items[t]` from the groups' code tables (`n_groups × span`).
    pub(super) fn gains(&self, tables: &[f64], items: &[usize], out: &mut [f64]) {
        let g = self.n_groups;
        if g == 3 {
            // The paper's 9 parts, unrolled.
            let (t0, rest) = tables.split_at(self.span);
            let (t1, t2) = rest.split_at(self.span);
            for (o, &item) in out.iter_mut().zip(items) {
                let c = &self.codes[item * 3..item * 3 + 3];
                *o = t0[usize::from(c[0])] + t1[usize::from(c[1])] + t2[usize::from(c[2])];
            }
            return;
        }
        for (o, &item) in out.iter_mut().zip(items) {
            let codes = &self.codes[item * g..(item + 1) * g];
            *o = codes
                .iter()
                .zip(tables.chunks_exact(self.span))
                .map(|(&c, t)| t[usize::from(c)])
                .sum();
        }
    }

    /// The factored pass of [`DecayObjective::softmax_step`] for three groups (the paper's 9
    /// parts), from the groups' product tables padded to [`PAD`] entries: per item its weight
    /// (the product of its three entries) and the running sum. Returns the largest weight.
    #[inline(never)]
    pub(super) fn weights3(&self, products: &[f64; 3 * PAD], items: &[usize], run: Run<'_>) -> f64 {
        let (codes, _) = self.codes.as_chunks::<3>();
        run.fill(items, |item| {
            let [a, b, d] = codes[item].map(usize::from);
            (products[a] * products[PAD + b]) * products[2 * PAD + d]
        })
    }

    /// [`weights3`](Self::weights3) for any number of groups (product tables of stride `span`).
    pub(super) fn weights_any(&self, products: &[f64], items: &[usize], run: Run<'_>) -> f64 {
        let g = self.n_groups;
        run.fill(items, |item| {
            let mut v = 1.0;
            for (j, &c) in self.codes[item * g..(item + 1) * g].iter().enumerate() {
                v *= products[j * self.span + usize::from(c)];
            }
            v
        })
    }

    /// Zeroes the weights below `threshold` and adds the others to the code histogram of three
    /// groups padded to [`PAD`] entries.
    #[inline(never)]
    pub(super) fn keep3(
        &self,
        items: &[usize],
        weights: &mut [f64],
        threshold: f64,
        by_code: &mut [f64; 3 * PAD],
    ) {
        let (codes, _) = self.codes.as_chunks::<3>();
        // Without a branch (which items fall below is unpredictable): a flushed weight adds
        // `+0.0`, which leaves a sum of nonnegative terms from `+0.0` unchanged.
        for (w, &item) in weights.iter_mut().zip(items) {
            let kept = if *w < threshold { 0.0 } else { *w };
            *w = kept;
            let [a, b, d] = codes[item].map(usize::from);
            by_code[a] += kept;
            by_code[PAD + b] += kept;
            by_code[2 * PAD + d] += kept;
        }
    }

    /// Adds `scale` to `item`'s cell of each group's code histogram (group `j`'s at `j · stride`).
    #[inline(always)]
    pub(super) fn scatter(&self, item: usize, stride: usize, scale: f64, by_code: &mut [f64]) {
        let g = self.n_groups;
        for (j, &code) in self.codes[item * g..(item + 1) * g].iter().enumerate() {
            by_code[j * stride + usize::from(code)] += scale;
        }
    }

    /// Fills `out` (`n_groups · span`) with each group's code gains from the per-part tables
    /// `table` (`n_parts × width`): entry `a + width·b (+ width²·c)` is `T_a + T_b (+ T_c)`.
    pub(super) fn tables(&self, table: &[f64], n_parts: usize, width: usize, out: &mut [f64]) {
        self.combine((table, n_parts, width), (out, self.span), 0.0, |a, b| a + b);
    }

    /// [`tables`](Self::tables) with the parts' entries combined by `op` (`identity` standing for
    /// the parts past the last, which no code names): `(T_c op T_b) op T_a`, from the per-part
    /// tables `(table, n_parts, width)` into `(out, stride)`.
    #[inline(always)]
    pub(super) fn combine(
        &self,
        (table, n_parts, width): (&[f64], usize, usize),
        (out, stride): (&mut [f64], usize),
        identity: f64,
        op: impl Fn(f64, f64) -> f64,
    ) {
        let pad = [identity; 16];
        // Part `part`'s table, or the identity past the last part (codes naming it never occur).
        let part_table = |part: usize| -> &[f64] {
            if part < n_parts {
                &table[part * width..(part + 1) * width]
            } else {
                &pad[..width]
            }
        };
        for (g, t) in out.chunks_mut(stride).take(self.n_groups).enumerate() {
            let t = &mut t[..self.span];
            let first = g * self.size;
            let (ta, tb) = (part_table(first), part_table(first + 1));
            if self.size == 2 {
                for (row, &b) in t.chunks_exact_mut(width).zip(tb) {
                    for (entry, &a) in row.iter_mut().zip(ta) {
                        *entry = op(b, a);
                    }
                }
                continue;
            }
            let tc = part_table(first + 2);
            for (plane, &c) in t.chunks_exact_mut(width * width).zip(tc) {
                for (row, &b) in plane.chunks_exact_mut(width).zip(tb) {
                    let cb = op(c, b);
                    for (entry, &a) in row.iter_mut().zip(ta) {
                        *entry = op(cb, a);
                    }
                }
            }
        }
    }
}

/// The padded length of a code table in [`DecayObjective::softmax_step`]: one entry per byte value.
pub(super) const PAD: usize = 256;

/// The per-item outputs of the factored pass of [`DecayObjective::softmax_step`].
pub(super) struct Run<'a> {
    pub(super) weights: &'a mut [f64],
    pub(super) cumulative: &'a mut [f64],
}

impl Run<'_> {
    /// Each item's weight from `weight`, and the running sums; returns the largest weight.
    #[inline(always)]
    pub(super) fn fill(self, items: &[usize], weight: impl Fn(usize) -> f64) -> f64 {
        let (mut total, mut top) = (0.0, 0.0_f64);
        for ((w, cum), &item) in self
            .weights
            .iter_mut()
            .zip(self.cumulative.iter_mut())
            .zip(items)
        {
            let v = weight(item);
            // Not `f64::max`, whose NaN handling lengthens the loop-carried chain (the weights
            // are never NaN).
            top = if v > top { v } else { top };
            *w = v;
            total += v;
            *cum = total;
        }
        top
    }
}

/// Runs `f` on a zeroed buffer of `len` entries, on the stack up to 1024 entries (the tables and
/// histograms here have a few hundred), else on the heap.
pub(super) fn with_zeroed<R>(len: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
    if len <= 64 {
        f(&mut [0.0; 64][..len])
    } else if len <= 1024 {
        f(&mut [0.0; 1024][..len])
    } else {
        f(&mut vec![0.0; len])
    }
}

/// `Σ_k table[offsets[k]]` with four independent partial sums.
#[inline]
pub(super) fn lookup_sum(offsets: &[u32], table: &[f64]) -> f64 {
    let (mut a0, mut a1, mut a2, mut a3) = (0.0, 0.0, 0.0, 0.0);
    let mut chunks = offsets.chunks_exact(4);
    for c in &mut chunks {
        a0 += table[c[0] as usize];
        a1 += table[c[1] as usize];
        a2 += table[c[2] as usize];
        a3 += table[c[3] as usize];
    }
    for &c in chunks.remainder() {
        a0 += table[c as usize];
    }
    (a0 + a2) + (a1 + a3)
}

/// `a · b` with four independent partial sums, so that the loop vectorises.
#[inline]
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let mut chunks_a = a.chunks_exact(4);
    let mut chunks_b = b.chunks_exact(4);
    for (x, y) in (&mut chunks_a).zip(&mut chunks_b) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut total = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in chunks_a.remainder().iter().zip(chunks_b.remainder()) {
        total += x * y;
    }
    total
}
