//! Segmentation scores in the layout of the paper's Table I: one column per garment (seen or
//! unseen), rows Recall, Precision and IoU. Counts are pooled over a garment's frames (pixels of
//! all its frames together), so a frame with a small region weighs as much as its pixels.

use std::collections::BTreeMap;
use std::fmt::Write;

use garmentflow_types::Mask;
use serde::Serialize;

/// Pixel counts of predicted against labelled masks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Confusion {
    /// Region in both.
    pub true_positive: u64,
    /// Predicted, not labelled.
    pub false_positive: u64,
    /// Labelled, not predicted.
    pub false_negative: u64,
}

impl Confusion {
    /// Counts one frame. The masks must have the same size.
    pub fn add(&mut self, predicted: &Mask, label: &Mask) {
        for (&p, &l) in predicted.data.iter().zip(&label.data) {
            match (p != 0, l != 0) {
                (true, true) => self.true_positive += 1,
                (true, false) => self.false_positive += 1,
                (false, true) => self.false_negative += 1,
                (false, false) => {}
            }
        }
    }

    fn ratio(num: u64, den: u64) -> f64 {
        if den == 0 {
            f64::NAN
        } else {
            num as f64 / den as f64
        }
    }

    /// TP / (TP + FN); NaN without labelled pixels.
    pub fn recall(&self) -> f64 {
        Self::ratio(self.true_positive, self.true_positive + self.false_negative)
    }

    /// TP / (TP + FP); NaN without predicted pixels.
    pub fn precision(&self) -> f64 {
        Self::ratio(self.true_positive, self.true_positive + self.false_positive)
    }

    /// TP / (TP + FP + FN); NaN when both are empty.
    pub fn iou(&self) -> f64 {
        Self::ratio(self.true_positive, self.true_positive + self.false_positive + self.false_negative)
    }
}

/// One column of the table.
#[derive(Debug, Clone, Serialize)]
pub struct GarmentScore {
    /// The garment.
    pub garment: String,
    /// Seen in training (its validation frames) or unseen (the test split).
    pub seen: bool,
    /// Frames evaluated.
    pub frames: usize,
    /// Pooled counts.
    pub counts: Confusion,
    /// Recall.
    pub recall: f64,
    /// Precision.
    pub precision: f64,
    /// IoU.
    pub iou: f64,
}

/// Scores per garment, accumulated frame by frame.
#[derive(Debug, Default)]
pub struct Evaluation {
    garments: BTreeMap<(bool, String), (usize, Confusion)>,
}

impl Evaluation {
    /// Adds one frame of `garment`.
    pub fn add(&mut self, garment: &str, seen: bool, predicted: &Mask, label: &Mask) {
        let entry = self.garments.entry((!seen, garment.to_string())).or_default();
        entry.0 += 1;
        entry.1.add(predicted, label);
    }

    /// Seen garments first, then unseen, each by name; then `all` pooled over everything.
    pub fn scores(&self) -> Vec<GarmentScore> {
        let score = |garment: String, seen: bool, frames: usize, c: Confusion| GarmentScore {
            garment,
            seen,
            frames,
            counts: c,
            recall: c.recall(),
            precision: c.precision(),
            iou: c.iou(),
        };
        let mut out: Vec<GarmentScore> =
            self.garments.iter().map(|((unseen, g), (n, c))| score(g.clone(), !unseen, *n, *c)).collect();
        let mut all = Confusion::default();
        let mut frames = 0;
        for (n, c) in self.garments.values() {
            frames += n;
            all.true_positive += c.true_positive;
            all.false_positive += c.false_positive;
            all.false_negative += c.false_negative;
        }
        out.push(score("all".into(), false, frames, all));
        out
    }
}

/// The scores as a markdown table in Table I's layout (garments across, metrics down).
pub fn markdown(scores: &[GarmentScore]) -> String {
    let head: Vec<String> = scores
        .iter()
        .map(|s| match s.garment.as_str() {
            "all" => "all".to_string(),
            g => format!("{g} ({})", if s.seen { "seen" } else { "unseen" }),
        })
        .collect();
    let mut out = format!("| | {} |\n|---|{}\n", head.join(" | "), "---|".repeat(scores.len()));
    type Metric = fn(&GarmentScore) -> f64;
    let rows: [(&str, Metric); 3] = [("Recall", |s| s.recall), ("Precision", |s| s.precision), ("IoU", |s| s.iou)];
    for (name, f) in rows {
        let cells: Vec<String> = scores.iter().map(|s| format!("{:.3}", f(s))).collect();
        let _ = writeln!(out, "| {name} | {} |", cells.join(" | "));
    }
    let frames: Vec<String> = scores.iter().map(|s| s.frames.to_string()).collect();
    let _ = writeln!(out, "| frames | {} |", frames.join(" | "));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(bits: &[u8]) -> Mask {
        Mask { width: bits.len() as u32, height: 1, data: bits.to_vec() }
    }

    #[test]
    fn scores_pool_pixels_per_garment_and_overall() {
        let mut e = Evaluation::default();
        e.add("TS", true, &m(&[1, 1, 0, 0]), &m(&[1, 0, 1, 0])); // tp 1, fp 1, fn 1
        e.add("TS", true, &m(&[1, 1, 1, 1]), &m(&[1, 1, 1, 1])); // tp 4
        e.add("S1", false, &m(&[0, 0]), &m(&[1, 1])); // fn 2
        let s = e.scores();
        assert_eq!(s.iter().map(|s| s.garment.as_str()).collect::<Vec<_>>(), ["TS", "S1", "all"]);
        assert_eq!((s[0].frames, s[0].recall, s[0].precision, s[0].iou), (2, 5.0 / 6.0, 5.0 / 6.0, 5.0 / 7.0));
        assert_eq!((s[1].recall, s[1].iou), (0.0, 0.0));
        assert!(s[1].precision.is_nan(), "nothing predicted");
        assert_eq!(s[2].counts, Confusion { true_positive: 5, false_positive: 1, false_negative: 3 });
        let table = markdown(&s);
        assert!(table.starts_with("| | TS (seen) | S1 (unseen) | all |\n|---|---|---|---|\n"), "{table}");
        assert!(table.contains("| IoU | 0.714 | 0.000 | 0.556 |"), "{table}");
    }
}
