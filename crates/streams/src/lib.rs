//! Every random stream of `dol`, named.
//!
//! The determinism promise (the same seed gives the same output, whatever the number of threads)
//! rests on one rule: every random draw comes from a ChaCha8 generator seeded by the run's seed
//! XOR-ed with a salt that names the draw's [`Purpose`], and set on a *stream* that names its unit
//! of work (a context, a rollout, a training example), never the thread that happens to draw it.
//! ChaCha8 has 2⁶⁴ streams per seed; a stream number packs several indices into one `u64`, and
//! [`pack`] refuses an index too large for its field instead of letting it spill into the next
//! one (which would give two units of work the same draws).
//!
//! The salts and the packings are the ones the project has always used, so that the pinned
//! tables stay bit for bit. Two consequences of that history are kept and stated rather than
//! hidden: the purposes with salt 0 share one generator per seed, told apart by their streams
//! only — [`Purpose::Contexts`] draws on stream `n_a`, which is also the stream of rollout `n_a`
//! of context 0, and [`Purpose::Shuffle`] and [`Purpose::Gradient`] use stream 0 as rollout 0 of
//! context 0 does. They feed different computations (a context's circles, a rollout's flight, a
//! batch order), so the overlap correlates draws that are never compared with each other; a new
//! purpose gets its own salt.
//!
//! ```
//! use dol_streams::{Purpose, rollout};
//! let stream = rollout(6, 41).unwrap();
//! assert_eq!(stream, (6 << 24) | 41);
//! let _rng = Purpose::Rollouts.rng(7, stream);
//! assert!(rollout(0, 1 << 24).is_err(), "a 25-bit rollout index would reach the context's bits");
//! ```

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What a random draw is for: each has its own salt (XOR-ed into the seed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Purpose {
    /// A cell's contexts (the UAVs' circles and the wind), drawn in split order on stream `n_a`.
    Contexts,
    /// The simulator's rollouts: stream [`rollout`]`(context, rollout)`.
    Rollouts,
    /// The random selections whose values the weight fit uses, one stream per context
    /// ([`context`]).
    FitSelections,
    /// The random baseline's selections on the test contexts.
    RandomRow,
    /// The initial weights of the paper's networks (the MLP and the set encoder).
    Network,
    /// The initial weights of the landing model's place network.
    LandingNetwork,
    /// The initial weights of the landing model's time network.
    LandingTimeNetwork,
    /// The order in which the time network sees its training examples.
    LandingTimeShuffle,
    /// The order in which a trainer sees its training examples, epoch after epoch.
    Shuffle,
    /// A trainer's gradient samples (smoothed greedy, perturbations): stream
    /// [`gradient`]`(epoch, batch, example)`.
    Gradient,
    /// `dol simulate`'s random selections, against which it reports greedy.
    SimulateRandom,
    /// The draws of a benchmark or a binding, on streams of its own numbering (a batch row, a
    /// repetition): salt 0, the caller's seed as given.
    Caller,
}

impl Purpose {
    /// Every purpose.
    pub const ALL: [Self; 12] = [
        Self::Contexts,
        Self::Rollouts,
        Self::FitSelections,
        Self::RandomRow,
        Self::Network,
        Self::LandingNetwork,
        Self::LandingTimeNetwork,
        Self::LandingTimeShuffle,
        Self::Shuffle,
        Self::Gradient,
        Self::SimulateRandom,
        Self::Caller,
    ];

    /// The salt XOR-ed into the seed.
    #[must_use]
    pub const fn salt(self) -> u64 {
        match self {
            Self::Contexts | Self::Rollouts | Self::Shuffle | Self::Gradient | Self::Caller => 0,
            Self::FitSelections => 0xF17,
            Self::RandomRow => 0xAB,
            Self::Network => 0x1217,
            Self::LandingNetwork => 0x1a4d,
            Self::LandingTimeNetwork => 0x71e5,
            Self::LandingTimeShuffle => 0x71e,
            Self::SimulateRandom => 0x5eed,
        }
    }

    /// The seed of this purpose's generator under the run's `seed`.
    #[must_use]
    pub const fn seed(self, seed: u64) -> u64 {
        seed ^ self.salt()
    }

    /// This purpose's generator under `seed`, on `stream`.
    #[must_use]
    pub fn rng(self, seed: u64, stream: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed(seed));
        rng.set_stream(stream);
        rng
    }
}

/// A stream index too large for its field.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the {field} index {value} is out of range for a random stream: at most {max}")]
pub struct StreamError {
    /// The field's name.
    pub field: &'static str,
    /// The index given.
    pub value: u64,
    /// The field's largest index.
    pub max: u64,
}

/// Packs `fields` (name, index, bits), the first the most significant, into one stream number.
///
/// # Errors
/// [`StreamError`] for an index that does not fit its bits.
///
/// # Panics
/// Never at run time for the packings of this crate: fields of more than 64 bits in all are a
/// programming error, caught by a `debug_assert` and by this crate's tests.
pub fn pack(fields: &[(&'static str, u64, u32)]) -> Result<u64, StreamError> {
    debug_assert!(fields.iter().map(|f| f.2).sum::<u32>() <= 64);
    let mut stream = 0u64;
    for &(field, value, bits) in fields {
        let max = if bits >= 64 {
            u64::MAX
        } else {
            (1u64 << bits) - 1
        };
        if value > max {
            return Err(StreamError { field, value, max });
        }
        stream = stream.checked_shl(bits).unwrap_or(0) | value;
    }
    Ok(stream)
}

/// Bits of a rollout stream's context index (the rest, 24, are the rollout's).
pub const ROLLOUT_CONTEXT_BITS: u32 = 40;
/// Bits of a rollout stream's rollout index: at most 2²⁴ − 1 = 16,777,215 rollouts of a context.
pub const ROLLOUT_BITS: u32 = 24;

/// The stream of rollout `rollout` of the context numbered `context` ([`context`] numbers a
/// cell's): `context << 24 | rollout`.
///
/// # Errors
/// [`StreamError`] past 2⁴⁰ contexts or 2²⁴ rollouts.
pub fn rollout(context: u64, rollout: u64) -> Result<u64, StreamError> {
    pack(&[
        ("context", context, ROLLOUT_CONTEXT_BITS),
        ("rollout", rollout, ROLLOUT_BITS),
    ])
}

/// Bits of a context's index within its split: at most 2²⁰ contexts a split.
pub const CONTEXT_BITS: u32 = 20;

/// The number of context `index` of split `split` (0 train, 1 validation, 2 test): `split << 20
/// | index`, so that no two contexts of a cell share one. Its fit rollouts use context number
/// `2 n` of [`rollout`], its evaluation rollouts `2 n + 1` ([`rollout_context`]).
///
/// # Errors
/// [`StreamError`] for a split past 3 or an index past 2²⁰.
pub fn context(split: u64, index: u64) -> Result<u64, StreamError> {
    pack(&[("split", split, 2), ("context", index, CONTEXT_BITS)])
}

/// The context number of [`rollout`] for context `number` ([`context`]): `2 number` for the fit
/// rollouts, `2 number + 1` for the evaluation's fresh ones.
///
/// # Errors
/// [`StreamError`] for a number past 2³⁹.
pub fn rollout_context(number: u64, evaluation: bool) -> Result<u64, StreamError> {
    pack(&[
        ("context", number, ROLLOUT_CONTEXT_BITS - 1),
        ("evaluation", u64::from(evaluation), 1),
    ])
}

/// The stream of a trainer's gradient samples for training example `example`, the `batch`-th
/// batch of epoch `epoch`: `epoch << 40 | batch << 20 | example`.
///
/// # Errors
/// [`StreamError`] past 2²⁴ epochs, 2²⁰ batches or 2²⁰ examples.
pub fn gradient(epoch: u64, batch: u64, example: u64) -> Result<u64, StreamError> {
    pack(&[
        ("epoch", epoch, 24),
        ("batch", batch, 20),
        ("example", example, 20),
    ])
}

#[cfg(test)]
mod tests {
    #![expect(
        clippy::unwrap_used,
        reason = "a test fails loudly on an unexpected error"
    )]

    use super::*;

    #[test]
    fn the_packings_are_the_ones_the_pinned_tables_were_made_with() {
        for (c, r) in [(0u64, 0u64), (3, 17), (1 << 39, (1 << 24) - 1)] {
            assert_eq!(rollout(c, r), Ok((c << 24) | (r & 0xFF_FFFF)));
        }
        for (s, i) in [(0u64, 0u64), (2, 99_999)] {
            let n = context(s, i).unwrap();
            assert_eq!(n, (s << 20) + i);
            assert_eq!(rollout_context(n, false), Ok(2 * n));
            assert_eq!(rollout_context(n, true), Ok(2 * n + 1));
        }
        assert_eq!(gradient(59, 4, 199), Ok((59 << 40) | (4 << 20) | 199));
        assert_eq!(Purpose::FitSelections.seed(5), 5 ^ 0xF17);
    }

    #[test]
    fn an_index_past_its_field_is_refused_not_spilled() {
        let e = rollout(0, 1 << 24).unwrap_err();
        assert_eq!((e.field, e.max), ("rollout", (1 << 24) - 1));
        assert!(e.to_string().contains("rollout index 16777216"));
        assert!(rollout(1 << 40, 0).is_err());
        assert!(context(4, 0).is_err());
        assert!(context(0, 1 << 20).is_err());
        assert!(gradient(0, 0, 1 << 20).is_err());
        assert!(gradient(1 << 24, 0, 0).is_err());
        assert_eq!(pack(&[("all", u64::MAX, 64)]), Ok(u64::MAX));
    }

    #[test]
    fn distinct_units_of_work_get_distinct_streams() {
        let mut seen = std::collections::HashSet::new();
        for c in 0..64 {
            for r in 0..64 {
                assert!(seen.insert(rollout(c, r).unwrap()));
            }
        }
        let salts: std::collections::HashSet<u64> = Purpose::ALL
            .iter()
            .map(|p| p.salt())
            .filter(|&s| s != 0)
            .collect();
        assert_eq!(salts.len(), 7, "every salted purpose its own salt");
    }

    #[test]
    fn a_generator_is_its_seed_and_stream_only() {
        use rand::RngExt;
        let a: u64 = Purpose::Gradient.rng(3, 9).random();
        let b: u64 = Purpose::Gradient.rng(3, 9).random();
        let c: u64 = Purpose::Gradient.rng(3, 10).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
