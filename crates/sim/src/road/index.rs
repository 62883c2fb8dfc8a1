//! The spatial index behind nearest-vertex queries on large networks.

/// A uniform grid over the vertices' bounding box, about one vertex per cell.
#[derive(Debug, Clone)]
pub(super) struct GridIndex {
    origin: [f64; 2],
    cell_m: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl GridIndex {
    pub(super) fn new(xy: &[[f64; 2]]) -> Self {
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in xy {
            b = [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ];
        }
        let (w, h) = ((b[2] - b[0]).max(1e-9), (b[3] - b[1]).max(1e-9));
        let cell_m = (w * h / xy.len() as f64).sqrt().max(w.max(h) / 4096.0);
        let nx = ((w / cell_m).floor() as usize + 1).max(1);
        let ny = ((h / cell_m).floor() as usize + 1).max(1);
        let mut cells = vec![Vec::new(); nx * ny];
        for (v, p) in xy.iter().enumerate() {
            let cx = (((p[0] - b[0]) / cell_m) as usize).min(nx - 1);
            let cy = (((p[1] - b[1]) / cell_m) as usize).min(ny - 1);
            cells[cy * nx + cx].push(v as u32);
        }
        Self {
            origin: [b[0], b[1]],
            cell_m,
            nx,
            ny,
            cells,
        }
    }

    /// Nearest vertex to a point inside the grid (`None` outside it), lowest index among ties.
    pub(super) fn nearest(&self, xy: &[[f64; 2]], p: [f64; 2]) -> Option<(usize, f64)> {
        let fx = (p[0] - self.origin[0]) / self.cell_m;
        let fy = (p[1] - self.origin[1]) / self.cell_m;
        if !(fx >= 0.0 && fy >= 0.0 && fx < self.nx as f64 && fy < self.ny as f64) {
            return None;
        }
        let (cx, cy) = (fx as usize, fy as usize);
        let mut best: Option<(f64, usize)> = None;
        for r in 0..self.nx.max(self.ny) {
            // Every vertex in ring r or beyond is at least r − 1 whole cells away from p.
            if let Some((d2, _)) = best
                && d2.sqrt() < (r as f64 - 1.0) * self.cell_m
            {
                break;
            }
            let (x_lo, x_hi) = (cx.saturating_sub(r), (cx + r).min(self.nx - 1));
            let (y_lo, y_hi) = (cy.saturating_sub(r), (cy + r).min(self.ny - 1));
            for y in y_lo..=y_hi {
                for x in x_lo..=x_hi {
                    let on_ring = x.abs_diff(cx) == r || y.abs_diff(cy) == r;
                    if !on_ring {
                        continue;
                    }
                    for &v in &self.cells[y * self.nx + x] {
                        let q = xy[v as usize];
                        let d2 = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2);
                        let v = v as usize;
                        if best.is_none_or(|(bd, bv)| d2 < bd || (d2 == bd && v < bv)) {
                            best = Some((d2, v));
                        }
                    }
                }
            }
        }
        best.map(|(d2, v)| (v, d2.sqrt()))
    }
}
