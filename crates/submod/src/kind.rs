//! Kinds a user names on the command line and from Python: each enum's names, its
//! [`Display`](std::fmt::Display) and [`FromStr`](std::str::FromStr), defined once here.

/// A name that is none of a kind's: the kind, what was given, and the names it takes.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{given}` is not a {kind}: {}", dol_text::either(choices))]
pub struct UnknownKind {
    /// What was being named (`"regularizer"`, `"layout"`, `"maximizer"`).
    pub kind: &'static str,
    /// The name given.
    pub given: String,
    /// The names the kind takes.
    pub choices: &'static [&'static str],
}

/// For an enum of unit variants, `NAMES` (in variant order), `name()`, `Display` and `FromStr`
/// from one table of `Variant => "name"` pairs.
macro_rules! named_kind {
    ($ty:ty, $kind:literal, { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl $ty {
            /// Every variant's name, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($name),+];

            /// Its name: what the command line and Python call it.
            #[must_use]
            pub fn name(self) -> &'static str {
                match self {
                    $(Self::$variant => $name),+
                }
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl std::str::FromStr for $ty {
            type Err = $crate::kind::UnknownKind;

            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($name => Ok(Self::$variant),)+
                    _ => Err($crate::kind::UnknownKind {
                        kind: $kind,
                        given: s.to_owned(),
                        choices: Self::NAMES,
                    }),
                }
            }
        }
    };
}

named_kind!(crate::maximize::Regularizer, "regularizer", {
    Entropy => "entropy",
    Quadratic => "quadratic",
});

named_kind!(crate::objective::Layout, "layout", {
    Auto => "auto",
    Sparse => "sparse",
    Dense => "dense",
    Lookup => "lookup",
});

named_kind!(crate::maximize::Maximizer, "maximizer", {
    Greedy => "greedy",
    LocalSearch => "local-search",
    Exact => "exact",
});

#[cfg(test)]
mod tests {
    use crate::maximize::{Maximizer, Regularizer};
    use crate::objective::Layout;

    /// Every name parses back to its variant, and an unknown one names the kind and the choices.
    #[test]
    fn names_round_trip_and_unknown_ones_list_the_choices() {
        for r in [Regularizer::Entropy, Regularizer::Quadratic] {
            assert_eq!(r.to_string().parse::<Regularizer>(), Ok(r));
        }
        for l in [Layout::Auto, Layout::Sparse, Layout::Dense, Layout::Lookup] {
            assert_eq!(l.name().parse::<Layout>(), Ok(l));
        }
        for m in [Maximizer::Greedy, Maximizer::LocalSearch, Maximizer::Exact] {
            assert_eq!(m.name().parse::<Maximizer>(), Ok(m));
        }
        assert_eq!(
            "softmax".parse::<Regularizer>().map_err(|e| e.to_string()),
            Err("`softmax` is not a regularizer: entropy or quadratic".into())
        );
        assert_eq!(
            "fast".parse::<Maximizer>().map_err(|e| e.to_string()),
            Err("`fast` is not a maximizer: greedy, local-search or exact".into())
        );
    }
}
