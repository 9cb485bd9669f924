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

/// The first output of SplitMix64 seeded with `seed` (seed 0 gives 0xE220A8397B1DCDAF).
pub fn splitmix64(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
        // Second output of the generator seeded with 0 is the first output seeded with the golden gamma.
        assert_eq!(splitmix64(0x9E37_79B9_7F4A_7C15), 0x6E78_9E6A_A1B9_65F4);
    }

    #[test]
    fn names_round_trip() {
        for name in Strategy::NAMES {
            assert_eq!(Strategy::from_name(name, 3).unwrap().name(), name);
        }
        assert!("nearest".parse::<Strategy>().is_err());
    }
}
