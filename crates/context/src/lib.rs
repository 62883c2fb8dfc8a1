//! What is observed of a scenario before the UGVs' tours are chosen — each UAV's task circle and
//! the wind — and its context vector `z`, the one layout the simulator writes (`dol-sim`), the
//! data folders store (`z.npy`) and the predictors read (`dol-learn`):
//!
//! `z = [C_x¹, C_y¹, r¹, …, C_xⁿ, C_yⁿ, rⁿ, a, b, ω_o]` (the paper's §Experiments): a circle
//! per UAV (centre and radius, m), then the wind's Weibull shape `a`, scale `b` (m/s) and the
//! direction it blows toward (rad). A crate of its own because both sides of that vector know it
//! and neither knows the other.
//!
//! ```
//! use dol_context::{Circle, ContextVector, Wind};
//! let circles = [Circle { centre_m: [1.0, 2.0], radius_m: 3.0 }; 2];
//! let wind = Wind { shape: 2.0, scale_mps: 4.0, direction_rad: 0.5 };
//! let z = dol_context::encode(&circles, wind);
//! assert_eq!(z.len(), dol_context::len(2));
//! let v = ContextVector::new(&z).unwrap();
//! assert_eq!((v.n_uavs(), v.circle(1), v.wind()), (2, Some(circles[1]), wind));
//! assert_eq!(v.circle(2), None);
//! assert!(ContextVector::new(&z[1..]).is_err(), "8 numbers are not 3 per UAV and 3 of wind");
//! ```

use serde::{Deserialize, Serialize};

/// Numbers per UAV in `z`: its circle's centre `x`, `y` and radius.
pub const PER_UAV: usize = 3;

/// Numbers of the wind at the end of `z`: shape, scale, direction.
pub const WIND: usize = 3;

/// A UAV's task circle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Circle {
    /// Centre `[x, y]` (m).
    pub centre_m: [f64; 2],
    /// Radius (m).
    pub radius_m: f64,
}

/// A context's wind: per-leg speeds are Weibull(shape, scale), blowing toward `direction_rad`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wind {
    /// Weibull shape `a`.
    pub shape: f64,
    /// Weibull scale `b` (m/s).
    pub scale_mps: f64,
    /// Direction the wind blows toward, `ω_o` (rad).
    pub direction_rad: f64,
}

/// One UAV as a per-UAV predictor sees it: its circle and the context's wind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavRow {
    /// The UAV's task circle.
    pub circle: Circle,
    /// The context's wind (the same in every row of a context).
    pub wind: Wind,
}

/// One entry of `z`, for messages and checks that name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entry {
    /// UAV `k`'s centre `x`.
    CentreX(usize),
    /// UAV `k`'s centre `y`.
    CentreY(usize),
    /// UAV `k`'s radius.
    Radius(usize),
    /// The wind's shape.
    WindShape,
    /// The wind's scale.
    WindScale,
    /// The wind's direction.
    WindDirection,
}

/// A vector that is not a context vector.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    /// A length that is not `3 n + 3` for any `n ≥ 1`.
    #[error("a context vector of {0} numbers is not 3 per UAV and 3 for the wind")]
    Length(usize),
    /// A length other than the `n_uavs` expected.
    #[error(
        "{len} entries, but a context of {n_uavs} UAVs has {} (3 per UAV and 3 of wind)",
        crate::len(*n_uavs)
    )]
    Uavs {
        /// The vector's length.
        len: usize,
        /// The UAVs expected.
        n_uavs: usize,
    },
}

/// The length of the context vector of `n_uavs` UAVs: `3 n + 3`.
#[must_use]
pub const fn len(n_uavs: usize) -> usize {
    PER_UAV * n_uavs + WIND
}

/// The context vector of `circles` (one per UAV, in order) and `wind`.
#[must_use]
pub fn encode(circles: &[Circle], wind: Wind) -> Vec<f64> {
    let mut z = Vec::with_capacity(len(circles.len()));
    for c in circles {
        z.extend([c.centre_m[0], c.centre_m[1], c.radius_m]);
    }
    z.extend([wind.shape, wind.scale_mps, wind.direction_rad]);
    z
}

/// A context vector read through its layout (its length checked once, on construction).
#[derive(Debug, Clone, Copy)]
pub struct ContextVector<'a> {
    z: &'a [f64],
    n_uavs: usize,
}

impl<'a> ContextVector<'a> {
    /// `z` read as a context vector of however many UAVs its length says.
    ///
    /// # Errors
    /// [`LayoutError::Length`]: a length that is not `3 n + 3` with `n ≥ 1`.
    pub fn new(z: &'a [f64]) -> Result<Self, LayoutError> {
        if z.len() < len(1) || !(z.len() - WIND).is_multiple_of(PER_UAV) {
            return Err(LayoutError::Length(z.len()));
        }
        Ok(Self {
            z,
            n_uavs: (z.len() - WIND) / PER_UAV,
        })
    }

    /// `z` read as a context vector of `n_uavs` UAVs.
    ///
    /// # Errors
    /// [`LayoutError::Uavs`]: a length other than [`len`]`(n_uavs)`.
    pub fn with_uavs(z: &'a [f64], n_uavs: usize) -> Result<Self, LayoutError> {
        if n_uavs == 0 || z.len() != len(n_uavs) {
            return Err(LayoutError::Uavs {
                len: z.len(),
                n_uavs,
            });
        }
        Ok(Self { z, n_uavs })
    }

    /// The UAVs.
    #[must_use]
    pub fn n_uavs(&self) -> usize {
        self.n_uavs
    }

    /// Where `entry` sits in `z`, or `None` for a UAV index of [`n_uavs`](Self::n_uavs) or
    /// more.
    #[must_use]
    pub fn index(&self, entry: Entry) -> Option<usize> {
        let uav = |k: usize, at: usize| (k < self.n_uavs).then_some(PER_UAV * k + at);
        let wind = PER_UAV * self.n_uavs;
        match entry {
            Entry::CentreX(k) => uav(k, 0),
            Entry::CentreY(k) => uav(k, 1),
            Entry::Radius(k) => uav(k, 2),
            Entry::WindShape => Some(wind),
            Entry::WindScale => Some(wind + 1),
            Entry::WindDirection => Some(wind + 2),
        }
    }

    /// The value of `entry`, or `None` for a UAV index of [`n_uavs`](Self::n_uavs) or more.
    #[must_use]
    pub fn get(&self, entry: Entry) -> Option<f64> {
        self.index(entry).map(|i| self.z[i])
    }

    /// UAV `k`'s circle, or `None` for `k` ≥ [`n_uavs`](Self::n_uavs).
    #[must_use]
    pub fn circle(&self, k: usize) -> Option<Circle> {
        let at = |i: usize| self.z[PER_UAV * k + i];
        (k < self.n_uavs).then(|| Circle {
            centre_m: [at(0), at(1)],
            radius_m: at(2),
        })
    }

    /// Every UAV's circle, in order.
    pub fn circles(&self) -> impl ExactSizeIterator<Item = Circle> + '_ {
        self.z[..PER_UAV * self.n_uavs]
            .chunks_exact(PER_UAV)
            .map(|c| Circle {
                centre_m: [c[0], c[1]],
                radius_m: c[2],
            })
    }

    /// The wind.
    #[must_use]
    pub fn wind(&self) -> Wind {
        let w = &self.z[PER_UAV * self.n_uavs..];
        Wind {
            shape: w[0],
            scale_mps: w[1],
            direction_rad: w[2],
        }
    }

    /// Every UAV's row: its circle and the wind.
    #[must_use]
    pub fn rows(&self) -> Vec<UavRow> {
        let wind = self.wind();
        self.circles()
            .map(|circle| UavRow { circle, wind })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    #![expect(
        clippy::unwrap_used,
        reason = "a test fails loudly on an unexpected error"
    )]

    use super::*;

    #[test]
    fn every_entry_reads_back_what_was_encoded_and_the_indices_cover_z_once() {
        let circles: Vec<Circle> = (0..4)
            .map(|k| Circle {
                centre_m: [10.0 * k as f64, 10.0 * k as f64 + 1.0],
                radius_m: 10.0 * k as f64 + 2.0,
            })
            .collect();
        let wind = Wind {
            shape: 1.5,
            scale_mps: 6.0,
            direction_rad: 3.0,
        };
        let z = encode(&circles, wind);
        let v = ContextVector::with_uavs(&z, 4).unwrap();
        assert_eq!(v.circles().collect::<Vec<_>>(), circles);
        assert_eq!(v.wind(), wind);
        let mut indices: Vec<usize> = (0..4)
            .flat_map(|k| [Entry::CentreX(k), Entry::CentreY(k), Entry::Radius(k)])
            .chain([Entry::WindShape, Entry::WindScale, Entry::WindDirection])
            .map(|e| v.index(e).unwrap())
            .collect();
        indices.sort_unstable();
        assert_eq!(indices, (0..z.len()).collect::<Vec<_>>());
        assert!(v.rows().iter().all(|r| r.wind == wind));
        assert_eq!(v.get(Entry::Radius(2)), Some(22.0));
        assert_eq!(
            (v.index(Entry::CentreX(4)), v.get(Entry::Radius(4))),
            (None, None)
        );
    }

    #[test]
    fn lengths_that_are_not_a_context_are_refused_naming_the_length() {
        for n in [0, 1, 2, 3, 4, 5, 7, 8, 10] {
            let e = ContextVector::new(&vec![0.0; n]).unwrap_err();
            assert_eq!(e, LayoutError::Length(n));
        }
        assert_eq!(ContextVector::new(&[0.0; 6]).unwrap().n_uavs(), 1);
        let e = ContextVector::with_uavs(&[0.0; 9], 3).unwrap_err();
        assert_eq!(
            e.to_string(),
            "9 entries, but a context of 3 UAVs has 12 (3 per UAV and 3 of wind)"
        );
        assert!(ContextVector::with_uavs(&[0.0; 3], 0).is_err());
    }
}
