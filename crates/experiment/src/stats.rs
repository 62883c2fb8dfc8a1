//! Summary statistics of the tables: means, standard deviations, Student-t intervals.

use statrs::distribution::{ContinuousCDF, StudentsT};

/// Mean and sample standard deviation (`n − 1` in the denominator; 0 for fewer than two values;
/// the mean of no values is 0), by the two-pass formula: a plain sum in order, so the tables'
/// figures do not move when this changes hands (statrs's running mean differs in the last bits).
#[must_use]
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (mean, sd)
}

/// Half-width of the 95 % confidence interval of a mean of `n` values with sample standard
/// deviation `sd`: `t_{0.975, n−1} · sd / √n` (Student's t quantile from statrs). `NaN` for
/// `n < 2`, where no interval exists.
#[must_use]
pub fn ci95(sd: f64, n: usize) -> f64 {
    if n < 2 {
        return f64::NAN;
    }
    match StudentsT::new(0.0, 1.0, (n - 1) as f64) {
        Ok(t) => t.inverse_cdf(0.975) * sd / (n as f64).sqrt(),
        Err(_) => f64::NAN,
    }
}

/// A mean over seeds with its 95 % interval half-width.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Interval {
    /// The mean.
    pub mean: f64,
    /// 95 % half-width (`NaN` from one value).
    pub ci95: f64,
}

impl Interval {
    /// The mean of `values` and its Student-t interval.
    #[must_use]
    pub fn of(values: &[f64]) -> Self {
        let (mean, sd) = mean_sd(values);
        Self {
            mean,
            ci95: ci95(sd, values.len()),
        }
    }
}

/// How well the fitted weights reproduce the simulated values, over many contexts.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct R2Summary {
    /// Mean R² over the contexts whose values vary.
    pub mean: f64,
    /// Median over the same.
    pub median: f64,
    /// Share of them with R² below 0.5.
    pub share_below_half: f64,
    /// Contexts whose values have no variance (R² undefined; left out above).
    pub constant_contexts: usize,
    /// Contexts in all.
    pub contexts: usize,
}

impl R2Summary {
    /// Summarises per-context R² values, `NaN` marking contexts with constant values.
    #[must_use]
    pub fn of(r2: &[f64]) -> Self {
        let mut defined: Vec<f64> = r2.iter().copied().filter(|v| !v.is_nan()).collect();
        defined.sort_by(f64::total_cmp);
        let n = defined.len();
        let median = match n {
            0 => f64::NAN,
            _ if n % 2 == 1 => defined[n / 2],
            _ => 0.5 * (defined[n / 2 - 1] + defined[n / 2]),
        };
        Self {
            mean: if n == 0 {
                f64::NAN
            } else {
                mean_sd(&defined).0
            },
            median,
            share_below_half: defined.iter().filter(|&&v| v < 0.5).count() as f64 / n.max(1) as f64,
            constant_contexts: r2.len() - n,
            contexts: r2.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_t_quantiles_match_published_tables_and_approach_the_normal() {
        // t_{0.975, df} from the standard tables, and the normal's 1.95996 at large df.
        for (df, t) in [
            (1, 12.706),
            (9, 2.262),
            (29, 2.045),
            (60, 2.000),
            (120, 1.980),
        ] {
            let half = ci95(1.0, df + 1) * ((df + 1) as f64).sqrt();
            assert!((half - t).abs() < 1e-3, "df {df}: {half} vs {t}");
        }
        let far = ci95(1.0, 100_001) * 100_001f64.sqrt();
        assert!((far - 1.959_96).abs() < 1e-4, "{far}");
        assert!(ci95(1.0, 1).is_nan());
    }

    #[test]
    fn r2_summaries_leave_out_constant_contexts_and_stay_finite() {
        let s = R2Summary::of(&[0.9, f64::NAN, 0.2, 0.7, 0.4]);
        assert_eq!(s.constant_contexts, 1);
        assert_eq!(s.contexts, 5);
        assert!((s.mean - 0.55).abs() < 1e-12);
        assert!((s.median - 0.55).abs() < 1e-12);
        assert!((s.share_below_half - 0.5).abs() < 1e-12);
        assert!(s.mean.is_finite());
    }

    #[test]
    fn mean_and_sd_are_the_sample_ones() {
        let (m, s) = mean_sd(&[1.0, 2.0, 3.0, 4.0]);
        assert!((m - 2.5).abs() < 1e-15);
        assert!((s - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(mean_sd(&[7.0]), (7.0, 0.0));
        assert_eq!(mean_sd(&[]), (0.0, 0.0));
    }
}
