//! The rows of the results table, each with its one name.

use dol_learn::Method;
use serde::{Deserialize, Serialize};

/// A row of the results table: a trained method or a baseline. Each has one name, here.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Row {
    /// A network trained by this method; greedy on its `ŵ`.
    Trained(Method),
    /// `n_g` tours uniformly at random (mean over `random_selections` draws per context).
    Random,
    /// The one selection best on average over the training contexts (ignores the context).
    ContextFree,
    /// Greedy on the fitted true `w` of the test context (the learned methods' oracle).
    OracleFittedW,
    /// Greedy on the simulator's expected value of the test context's fit rollouts.
    OracleSimulator,
    /// A network of the paper's set-up trained by this method, its `ŵ` decided at full strength.
    Full(Method),
    /// A structured predictor at full strength: the landing model trained by cross-entropy on
    /// the raw landings (`TwoStage`) or by DOL on the landing family from there (`Dol`).
    Landing(Method),
    /// The one selection best on average over the training contexts, at full strength.
    ContextFreeFull,
    /// The fitted true `w` of the test context, decided at full strength.
    OracleFittedWFull,
    /// The best selection on the test context's fit rollouts, at full strength (the oracle of
    /// the full-strength rows).
    OracleSimulatorFull,
}

impl Row {
    /// The name tables print.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::Trained(m) => m.label(),
            Self::Random => "random",
            Self::ContextFree => "context-free",
            Self::OracleFittedW => "oracle: greedy on fitted w",
            Self::OracleSimulator => "oracle: greedy on simulator",
            Self::Full(m) => match m {
                Method::Dol => "DOL, full strength",
                Method::ModelFree => "model-free DOL, full strength",
                Method::TwoStage => "two-stage, full strength",
                Method::Pfyl => "PFYL, full strength",
                Method::SpoPlus => "SPO+, full strength",
            },
            Self::Landing(Method::Dol) => "landing model + DOL",
            Self::Landing(_) => "landing model",
            Self::ContextFreeFull => "context-free, full strength",
            Self::OracleFittedWFull => "oracle: fitted w, full strength",
            Self::OracleSimulatorFull => "oracle: simulator, full strength",
        }
    }

    /// Whether the row decides at full strength (else by the paper's greedy).
    #[must_use]
    pub fn is_full_strength(self) -> bool {
        matches!(
            self,
            Self::Full(_)
                | Self::Landing(_)
                | Self::ContextFreeFull
                | Self::OracleFittedWFull
                | Self::OracleSimulatorFull
        )
    }

    /// The simulator oracle the row's normalised regret is measured against: the one that
    /// decides as the row does.
    #[must_use]
    pub fn oracle(self) -> Self {
        if self.is_full_strength() {
            Self::OracleSimulatorFull
        } else {
            Self::OracleSimulator
        }
    }

    /// Whether the row is a trained predictor (its validation value chose it).
    #[must_use]
    pub fn is_learned(self) -> bool {
        matches!(self, Self::Trained(_) | Self::Full(_) | Self::Landing(_))
    }
}

impl std::fmt::Display for Row {
    /// The row's label, as every table names it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// `#[serde(serialize_with = "…")]` for a row written as its label (`"DOL"`), as the tables name
/// it (the derived `Serialize`, which the stored cells use, writes the variant).
///
/// # Errors
/// The serializer's.
pub fn serialize_label<S: serde::Serializer>(row: &Row, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(row.label())
}
