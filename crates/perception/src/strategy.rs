//! Grasp strategies: ours and the paper's baselines.

use std::fmt;
use std::str::FromStr;

/// How the grasp point is chosen from the filtered region cloud.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// The paper's method: maximum surface variation among the N points nearest the skeleton centre.
    Ours,
    /// Baseline: a random point among the N nearest the skeleton centre (seeded, reproducible).
    OnlyCentering {
        /// Seed of the SplitMix64 draw.
        seed: u64,
    },
    /// Baseline: maximum surface variation over the whole filtered cloud.
    OnlySurfaceVariation,
    /// Baseline: the cloud point nearest the cloud's centroid.
    Centroid,
}

impl Strategy {
    /// The names accepted on the command line, in the paper's order.
    pub const NAMES: [&'static str; 4] = ["ours", "only-centering", "only-surface-variation", "centroid"];

    /// Parses a strategy name; `seed` is used by `only-centering`.
    pub fn from_name(name: &str, seed: u64) -> Option<Self> {
        Some(match name {
            "ours" => Self::Ours,
            "only-centering" => Self::OnlyCentering { seed },
            "only-surface-variation" => Self::OnlySurfaceVariation,
            "centroid" => Self::Centroid,
            _ => return None,
        })
    }

    /// The strategy's command-line name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Ours => "ours",
            Self::OnlyCentering { .. } => "only-centering",
            Self::OnlySurfaceVariation => "only-surface-variation",
            Self::Centroid => "centroid",
        }
    }
}

impl fmt::Display for Strategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Strategy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::from_name(s, 0)
            .ok_or_else(|| format!("unknown strategy '{s}' (expected one of {})", Self::NAMES.join(", ")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for name in Strategy::NAMES {
            assert_eq!(Strategy::from_name(name, 3).unwrap().name(), name);
        }
        assert!("nearest".parse::<Strategy>().is_err());
    }
}
