//! Result files to the paper's tables: success rates with 95 % Wilson intervals, the paired
//! comparison of ours against each baseline (McNemar's exact test on the scenes both were tried
//! on), the failure classes, the paper's figures beside ours, and charts.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

use garmentflow_viz::register_font;
use plotters::prelude::*;

use crate::record::{Benchmark, FailureClass, Outcome, TrialRecord};
use crate::stats::{mcnemar_exact, wilson};
use crate::BenchError;

/// Table II's configurations, in the paper's order.
pub const CONFIGURATIONS: [&str; 5] = ["fd", "cr1", "cr2", "cr3", "cr4"];

/// Table III's garments, in the paper's order.
pub const GARMENTS: [&str; 11] = ["TS", "S1", "S2", "L1", "L2", "P1", "P2", "C1", "C2", "D1", "D2"];

/// The methods, in the paper's order, with the paper's names and its Table II rates (percent,
/// fd, cr1 … cr4); `centroid` is ours, not the paper's.
pub const METHODS: [(&str, &str, Option<[u32; 5]>); 6] = [
    ("predicted-point", "B1: Predicted-Point", Some([48, 28, 22, 20, 16])),
    ("predicted-point-o", "B2: Predicted-Point-o", Some([80, 44, 34, 26, 20])),
    ("only-centering", "B3: Only-Centering", Some([58, 46, 34, 30, 24])),
    ("only-surface-variation", "B4: Only-Surface-Variation", Some([80, 66, 56, 38, 28])),
    ("centroid", "centroid of the region (not in the paper)", None),
    ("ours", "Our Method", Some([92, 80, 62, 50, 36])),
];

/// The paper's Table III: successes of 10 per garment ([`GARMENTS`] order), folded and crumpled.
pub const PAPER_HANGING: [(&str, [u32; 11]); 2] =
    [("fd", [9, 8, 8, 7, 6, 2, 6, 8, 7, 6, 6]), ("cr", [6, 7, 6, 6, 6, 2, 5, 7, 5, 6, 5])];

/// Successes of trials.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rate {
    /// Successes.
    pub ok: u64,
    /// Trials.
    pub n: u64,
}

impl Rate {
    fn of<'a>(records: impl IntoIterator<Item = &'a TrialRecord>) -> Self {
        records.into_iter().fold(Rate::default(), |r, t| Rate { ok: r.ok + u64::from(t.success()), n: r.n + 1 })
    }

    /// `92 % (46/50) [81–97]`: the rate, the counts and the 95 % Wilson interval in percent.
    pub fn cell(&self) -> String {
        if self.n == 0 {
            return "—".into();
        }
        let (lo, hi) = wilson(self.ok, self.n);
        format!(
            "{:.0} % ({}/{}) [{:.0}–{:.0}]",
            100.0 * self.ok as f64 / self.n as f64,
            self.ok,
            self.n,
            100.0 * lo,
            100.0 * hi
        )
    }
}

fn display_name(method: &str) -> &str {
    METHODS.iter().find(|(m, _, _)| *m == method).map_or(method, |(_, name, _)| name)
}

/// The methods present, in the paper's order (others after, by name).
fn methods_of(records: &[&TrialRecord]) -> Vec<String> {
    let present: BTreeSet<&str> = records.iter().map(|r| r.method.as_str()).collect();
    let mut out: Vec<String> =
        METHODS.iter().map(|(m, _, _)| *m).filter(|m| present.contains(m)).map(String::from).collect();
    out.extend(present.iter().filter(|m| !METHODS.iter().any(|(k, _, _)| k == *m)).map(|m| m.to_string()));
    out
}

fn failure_table(out: &mut String, rows: &[(String, Vec<&TrialRecord>)]) {
    let classes: Vec<FailureClass> = FailureClass::ALL
        .into_iter()
        .filter(|c| rows.iter().any(|(_, rs)| rs.iter().any(|r| r.failure == Some(*c))))
        .collect();
    if classes.is_empty() {
        return;
    }
    let _ = writeln!(out, "| failures | {} |", classes.iter().map(|c| c.words()).collect::<Vec<_>>().join(" | "));
    let _ = writeln!(out, "|---|{}", "---|".repeat(classes.len()));
    for (name, rs) in rows {
        let counts: Vec<String> =
            classes.iter().map(|c| rs.iter().filter(|r| r.failure == Some(*c)).count().to_string()).collect();
        let _ = writeln!(out, "| {name} | {} |", counts.join(" | "));
    }
    out.push('\n');
}

/// Whether every record is of the paper's garments (a mixed pile's garments `+`-joined): its
/// figures are for those, and are shown beside ours only then.
fn of_the_papers_garments(records: &[&TrialRecord]) -> bool {
    records.iter().all(|r| r.garment.split('+').all(|g| GARMENTS.contains(&g)))
}

/// Table II from grasping records of one profile.
fn grasping_section(out: &mut String, profile: &str, records: &[&TrialRecord]) {
    let methods = methods_of(records);
    let configs: Vec<&str> =
        CONFIGURATIONS.iter().copied().filter(|c| records.iter().any(|r| r.configuration == *c)).collect();
    let _ = writeln!(out, "### Perception: `{profile}`\n");
    let _ = writeln!(out, "| method | {} | all |", configs.join(" | "));
    let _ = writeln!(out, "|---|{}---|", "---|".repeat(configs.len()));
    for m in &methods {
        let of = |c: Option<&str>| {
            Rate::of(records.iter().copied().filter(|r| &r.method == m && c.is_none_or(|c| r.configuration == c)))
        };
        let cells: Vec<String> = configs.iter().map(|c| of(Some(c)).cell()).collect();
        let _ = writeln!(out, "| {} | {} | {} |", display_name(m), cells.join(" | "), of(None).cell());
    }
    let paper_rows = if of_the_papers_garments(records) { METHODS.as_slice() } else { &[] };
    for &(m, name, paper) in paper_rows {
        let (true, Some(paper)) = (methods.iter().any(|x| x == m), paper) else { continue };
        let cells: Vec<String> = configs
            .iter()
            .map(|c| CONFIGURATIONS.iter().position(|k| k == c).map_or("—".into(), |i| format!("{} %", paper[i])))
            .collect();
        let _ = writeln!(out, "| *paper: {name}* | {} | |", cells.join(" | "));
    }
    out.push('\n');
    // Paired: the same scene (configuration and seed) tried by ours and by the baseline.
    if methods.iter().any(|m| m == "ours") {
        let outcome: BTreeMap<(&str, &str, u64), bool> =
            records.iter().map(|r| ((r.method.as_str(), r.configuration.as_str(), r.seed), r.success())).collect();
        let _ = writeln!(
            out,
            "Ours against each baseline on the scenes both were tried on (McNemar's exact test, two-sided):\n"
        );
        let _ = writeln!(out, "| baseline | scenes | ours only | baseline only | p |");
        let _ = writeln!(out, "|---|---|---|---|---|");
        for m in methods.iter().filter(|m| *m != "ours") {
            let (mut shared, mut ours_only, mut theirs_only) = (0u64, 0u64, 0u64);
            for ((method, config, seed), ok) in &outcome {
                if *method != "ours" {
                    continue;
                }
                if let Some(theirs) = outcome.get(&(m.as_str(), *config, *seed)) {
                    shared += 1;
                    ours_only += u64::from(*ok && !theirs);
                    theirs_only += u64::from(!ok && *theirs);
                }
            }
            let p = mcnemar_exact(ours_only, theirs_only);
            let p = if p < 0.001 { "< 0.001".to_string() } else { format!("{p:.3}") };
            let _ = writeln!(out, "| {} | {shared} | {ours_only} | {theirs_only} | {p} |", display_name(m));
        }
        out.push('\n');
    }
    let rows: Vec<(String, Vec<&TrialRecord>)> = methods
        .iter()
        .map(|m| (display_name(m).to_string(), records.iter().copied().filter(|r| &r.method == m).collect()))
        .collect();
    failure_table(out, &rows);
}

/// Table III from hanging records of one profile.
fn hanging_section(out: &mut String, profile: &str, records: &[&TrialRecord]) {
    // The paper's garments in its order, then any others (the waistband's) by name.
    let mut garments: Vec<&str> =
        GARMENTS.iter().copied().filter(|g| records.iter().any(|r| r.garment == *g)).collect();
    let others: BTreeSet<&str> = records.iter().map(|r| r.garment.as_str()).filter(|g| !GARMENTS.contains(g)).collect();
    garments.extend(others);
    let configs: Vec<&str> =
        ["fd", "cr"].into_iter().filter(|c| records.iter().any(|r| r.configuration == *c)).collect();
    let _ = writeln!(out, "### Perception: `{profile}`\n");
    let _ = writeln!(out, "| initial config. | {} | overall |", garments.join(" | "));
    let _ = writeln!(out, "|---|{}---|", "---|".repeat(garments.len()));
    for c in &configs {
        let of = |g: Option<&str>| {
            Rate::of(records.iter().copied().filter(|r| r.configuration == *c && g.is_none_or(|g| r.garment == g)))
        };
        let cells: Vec<String> = garments
            .iter()
            .map(|g| {
                let r = of(Some(g));
                format!("{}/{}", r.ok, r.n)
            })
            .collect();
        let _ = writeln!(out, "| {c} | {} | {} |", cells.join(" | "), of(None).cell());
    }
    let paper_rows = if of_the_papers_garments(records) { PAPER_HANGING.as_slice() } else { &[] };
    for &(c, paper) in paper_rows {
        if !configs.contains(&c) {
            continue;
        }
        let cells: Vec<String> = garments
            .iter()
            .map(|g| GARMENTS.iter().position(|k| k == g).map_or("—".into(), |i| format!("{}/10", paper[i])))
            .collect();
        let total: u32 = paper.iter().sum();
        let _ = writeln!(out, "| *paper {c}* | {} | {total}/110 |", cells.join(" | "));
    }
    out.push('\n');
    let rows: Vec<(String, Vec<&TrialRecord>)> = configs
        .iter()
        .map(|c| (c.to_string(), records.iter().copied().filter(|r| r.configuration == *c).collect()))
        .collect();
    failure_table(out, &rows);
    verdict_agreement(out, records);
}

/// The tree's verdict against the physics': does the executive say `succeeded` exactly when the
/// garment rests on the peg? Every disagreement is listed with the command that reruns it.
fn verdict_agreement(out: &mut String, records: &[&TrialRecord]) {
    let verdicts: Vec<(&TrialRecord, bool)> = records
        .iter()
        .filter_map(|r| {
            let phase = r.run.as_ref()?.get("phase")?.as_str()?;
            Some((*r, (phase == "succeeded") == (r.outcome == Outcome::Success)))
        })
        .collect();
    if verdicts.is_empty() {
        return;
    }
    let agree = verdicts.iter().filter(|(_, a)| *a).count();
    let (lo, hi) = wilson(agree as u64, verdicts.len() as u64);
    let _ = writeln!(
        out,
        "The tree's verdict (`succeeded` or not) equals the physics' (on the peg or not) in {agree}/{} runs ({:.0} % [{:.0}–{:.0}]).\n",
        verdicts.len(),
        100.0 * agree as f64 / verdicts.len() as f64,
        100.0 * lo,
        100.0 * hi
    );
    let disagreements: Vec<&TrialRecord> = verdicts.iter().filter(|(_, a)| !a).map(|(r, _)| *r).collect();
    if !disagreements.is_empty() {
        let _ = writeln!(out, "| garment | config. | seed | physics | tree | rerun |\n|---|---|---|---|---|---|");
        for r in disagreements {
            let phase = r.run.as_ref().and_then(|v| v.get("phase")).and_then(|p| p.as_str()).unwrap_or("?");
            let physics = if r.outcome == Outcome::Success { "on the peg" } else { "not on the peg" };
            let _ = writeln!(
                out,
                "| {} | {} | {} | {physics} | {phase} | `{}` |",
                r.garment, r.configuration, r.seed, r.command
            );
        }
        out.push('\n');
    }
}

/// The tables of every record, by benchmark and profile, as markdown.
pub fn markdown(records: &[TrialRecord]) -> String {
    let mut out = String::new();
    for (benchmark, title) in [(Benchmark::Grasping, "Table II: grasping"), (Benchmark::Hanging, "Table III: hanging")]
    {
        let of: Vec<&TrialRecord> = records.iter().filter(|r| r.benchmark == benchmark).collect();
        if of.is_empty() {
            continue;
        }
        let _ = writeln!(out, "## {title}\n");
        let profiles: BTreeSet<&str> = of.iter().map(|r| r.profile.as_str()).collect();
        for profile in profiles {
            let these: Vec<&TrialRecord> = of.iter().copied().filter(|r| r.profile == profile).collect();
            let revisions: BTreeSet<&str> = these.iter().map(|r| r.revision.as_str()).collect();
            let (wall, sim): (f64, f64) =
                these.iter().fold((0.0, 0.0), |(w, s), r| (w + r.timings.wall_s, s + r.timings.sim_s));
            match benchmark {
                Benchmark::Grasping => grasping_section(&mut out, profile, &these),
                Benchmark::Hanging => hanging_section(&mut out, profile, &these),
            }
            let _ = writeln!(
                out,
                "{} trials; revision{} {}; {:.0} s of work ({:.2} s per trial, {:.0} simulated s).\n",
                these.len(),
                if revisions.len() > 1 { "s" } else { "" },
                revisions.iter().map(|r| format!("`{r}`")).collect::<Vec<_>>().join(", "),
                wall,
                wall / these.len() as f64,
                sim
            );
        }
    }
    out
}

/// Reads every result file.
pub fn read_all(files: &[std::path::PathBuf]) -> Result<Vec<TrialRecord>, BenchError> {
    let mut all = Vec::new();
    for f in files {
        all.extend(crate::record::read_records(f)?);
    }
    Ok(all)
}

/// One bar of a chart: its group, its series, and its rate.
struct Bar {
    group: usize,
    series: usize,
    rate: Rate,
}

/// Draws grouped bars with their 95 % intervals into a PNG.
fn bar_chart(path: &Path, title: &str, groups: &[String], series: &[String], bars: &[Bar]) -> Result<(), BenchError> {
    register_font();
    let (w, h) = (1100u32, 520u32);
    let mut pixels = vec![255u8; (w * h * 3) as usize];
    let fail = |e: &dyn std::fmt::Display| BenchError::Results {
        path: path.to_path_buf(),
        what: format!("cannot draw: {e}"),
        source: None,
    };
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&e))?;
        let per_group = series.len().max(1) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(0.0..groups.len() as f64, 0.0..100.0)
            .map_err(|e| fail(&e))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(groups.len() * 2 + 1)
            .x_label_formatter(&|x| {
                let i = x.floor() as usize;
                if (x - i as f64 - 0.5).abs() < 0.26 {
                    groups.get(i).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .y_desc("success, % (95 % Wilson interval)")
            .draw()
            .map_err(|e| fail(&e))?;
        for (s, name) in series.iter().enumerate() {
            let colour = Palette99::pick(s).to_rgba();
            let width = 0.8 / per_group;
            let x0 = |g: usize| g as f64 + 0.1 + s as f64 * width;
            let these: Vec<&Bar> = bars.iter().filter(|b| b.series == s && b.rate.n > 0).collect();
            chart
                .draw_series(these.iter().map(|b| {
                    let v = 100.0 * b.rate.ok as f64 / b.rate.n as f64;
                    Rectangle::new([(x0(b.group), 0.0), (x0(b.group) + width * 0.9, v)], colour.filled())
                }))
                .map_err(|e| fail(&e))?
                .label(name.clone())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled()));
            chart
                .draw_series(these.iter().map(|b| {
                    let (lo, hi) = wilson(b.rate.ok, b.rate.n);
                    let x = x0(b.group) + width * 0.45;
                    PathElement::new(vec![(x, 100.0 * lo), (x, 100.0 * hi)], BLACK.stroke_width(2))
                }))
                .map_err(|e| fail(&e))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| fail(&e))?;
        root.present().map_err(|e| fail(&e))?;
    }
    garmentflow_types::png_io::write_rgb8(path, w, h, &pixels)?;
    Ok(())
}

/// The charts [`charts`] draws for `records`: a benchmark's per region profile, as (benchmark,
/// profile, file name).
fn chart_list(records: &[TrialRecord]) -> Vec<(Benchmark, String, String)> {
    let mut list = Vec::new();
    for (benchmark, stem) in [(Benchmark::Grasping, "grasping"), (Benchmark::Hanging, "hanging")] {
        let profiles: BTreeSet<&str> =
            records.iter().filter(|r| r.benchmark == benchmark).map(|r| r.profile.as_str()).collect();
        for (k, profile) in profiles.into_iter().enumerate() {
            list.push((benchmark, profile.to_string(), format!("{stem}-{}.png", k + 1)));
        }
    }
    list
}

/// The files [`charts`] writes for `records` in `dir` (to check before writing them).
pub fn chart_files(records: &[TrialRecord], dir: &Path) -> Vec<std::path::PathBuf> {
    chart_list(records).into_iter().map(|(_, _, name)| dir.join(name)).collect()
}

/// Writes `grasping-<n>.png` (success per configuration and method) and `hanging-<n>.png`
/// (per garment, folded and crumpled), one per profile, into `dir`; the files written.
pub fn charts(records: &[TrialRecord], dir: &Path) -> Result<Vec<std::path::PathBuf>, BenchError> {
    std::fs::create_dir_all(dir).map_err(|e| BenchError::Results {
        path: dir.to_path_buf(),
        what: format!("cannot create: {e}"),
        source: Some(e),
    })?;
    let mut written = Vec::new();
    for (benchmark, profile, name) in chart_list(records) {
        let these: Vec<&TrialRecord> =
            records.iter().filter(|r| r.benchmark == benchmark && r.profile == profile).collect();
        let (groups, series, bars): (Vec<String>, Vec<String>, Vec<Bar>) = match benchmark {
            Benchmark::Grasping => {
                let configs: Vec<String> = CONFIGURATIONS
                    .iter()
                    .filter(|c| these.iter().any(|r| r.configuration == **c))
                    .map(|c| c.to_string())
                    .collect();
                let methods = methods_of(&these);
                let bars = configs
                    .iter()
                    .enumerate()
                    .flat_map(|(g, c)| {
                        let these = &these;
                        methods.iter().enumerate().map(move |(s, m)| Bar {
                            group: g,
                            series: s,
                            rate: Rate::of(these.iter().copied().filter(|r| &r.method == m && &r.configuration == c)),
                        })
                    })
                    .collect();
                let names = methods.iter().map(|m| display_name(m).to_string()).collect();
                (configs, names, bars)
            }
            Benchmark::Hanging => {
                let garments: Vec<String> =
                    GARMENTS.iter().filter(|g| these.iter().any(|r| r.garment == **g)).map(|g| g.to_string()).collect();
                let configs: Vec<String> = ["fd", "cr"]
                    .iter()
                    .filter(|c| these.iter().any(|r| r.configuration == **c))
                    .map(|c| c.to_string())
                    .collect();
                let bars = garments
                    .iter()
                    .enumerate()
                    .flat_map(|(g, name)| {
                        let these = &these;
                        configs.iter().enumerate().map(move |(s, c)| Bar {
                            group: g,
                            series: s,
                            rate: Rate::of(
                                these.iter().copied().filter(|r| &r.garment == name && &r.configuration == c),
                            ),
                        })
                    })
                    .collect();
                (garments, configs, bars)
            }
        };
        let path = dir.join(name);
        let title = format!(
            "{} · {profile}",
            if benchmark == Benchmark::Grasping { "Table II: grasp success" } else { "Table III: hanging success" }
        );
        bar_chart(&path, &title, &groups, &series, &bars)?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(method: &str, config: &str, seed: u64, ok: bool) -> TrialRecord {
        crate::record::sample(method, config, seed, ok)
    }

    #[test]
    fn tables_give_rates_intervals_and_the_paired_test() {
        // Ten fd scenes: ours lifts all ten, only-centering the first one only.
        let mut records = Vec::new();
        for seed in 1..=10 {
            records.push(trial("ours", "fd", seed, true));
            records.push(trial("only-centering", "fd", seed, seed == 1));
        }
        let text = markdown(&records);
        assert!(text.contains("| Our Method | 100 % (10/10) [72–100] | 100 % (10/10) [72–100] |"), "{text}");
        assert!(text.contains("| B3: Only-Centering | 10 % (1/10) [2–40] |"), "{text}");
        assert!(text.contains("| *paper: Our Method* | 92 % | |"), "{text}");
        // 9 discordant scenes, all for ours: p = 2 / 512.
        assert!(text.contains("| B3: Only-Centering | 10 | 9 | 0 | 0.004 |"), "{text}");
        assert!(text.contains("| B3: Only-Centering | 9 |"), "nine failures counted: {text}");
        assert!(text.contains("20 trials; revision `r1`"), "{text}");
    }

    #[test]
    fn the_page_keeps_earlier_steps_newest_first_with_how_the_trials_moved() {
        let now: Vec<TrialRecord> = (1..=4).map(|s| trial("ours", "fd", s, true)).collect();
        let first: Vec<TrialRecord> = (1..=4).map(|s| trial("ours", "fd", s, s == 1)).collect();
        let second: Vec<TrialRecord> = (1..=4).map(|s| trial("ours", "fd", s, s <= 2)).collect();
        let earlier = vec![("steps/first.jsonl".into(), first), ("steps/second.jsonl".into(), second)];
        let text = page(&now, &["now.jsonl".into()], &earlier, &[], Path::new("docs/results.md"));
        assert!(
            text.contains("eval report now.jsonl --earlier steps/first.jsonl --earlier steps/second.jsonl"),
            "the page's command reproduces it: {text}"
        );
        let (second_at, first_at) =
            (text.find("### Before: `steps/second.jsonl`"), text.find("### Before: `steps/first.jsonl`"));
        assert!(second_at.is_some() && second_at < first_at, "newest first: {text}");
        assert!(text.contains("4 trials in both: 2 agree (50 %); 2 failure → success"), "{text}");
        // The earlier tables sit a heading level below their step.
        assert!(text.contains("#### Table II: grasping") && text.contains("##### Perception"), "{text}");
    }

    #[test]
    fn the_papers_figures_stand_beside_its_own_garments_only() {
        // A waistband run on trousers: no paper rows, and the garments beyond the paper's listed.
        let mut records: Vec<TrialRecord> = (1..=2).map(|s| trial("ours", "fd", s, true)).collect();
        for r in &mut records {
            r.garment = "trousers".into();
        }
        let text = markdown(&records);
        assert!(text.contains("| Our Method | 100 % (2/2)") && !text.contains("*paper"), "{text}");
        for r in &mut records {
            r.benchmark = Benchmark::Hanging;
        }
        let text = markdown(&records);
        assert!(text.contains("| initial config. | trousers | overall |") && !text.contains("*paper"), "{text}");
    }

    #[test]
    fn charts_are_written_as_png() {
        let dir = std::env::temp_dir().join(format!("gf-charts-{}", std::process::id()));
        let records: Vec<TrialRecord> =
            (1..=4).flat_map(|s| [trial("ours", "fd", s, s != 2), trial("centroid", "cr1", s, s == 3)]).collect();
        let written = charts(&records, &dir).unwrap();
        assert_eq!(written, vec![dir.join("grasping-1.png")]);
        let png = garmentflow_types::png_io::read_png(&written[0]).unwrap();
        assert_eq!((png.width, png.height), (1100, 520));
        std::fs::remove_dir_all(dir).ok();
    }
}

/// How the simulated cell differs from the paper's real one, for the results page.
const DIFFERENCES: &str = "\
- The cell is simulated (MuJoCo cloth: a flex of inextensible edges, no thickness; a parallel \
gripper with two pads), not the paper's UR5 with its gripper and real garments.
- The collar is painted blue in the simulated garments (a waistband green), so HSV thresholding \
labels it exactly; the learned U-Net is trained on this cell's own rendered depth (models/README.md), not on the paper's \
video of human manipulation.
- The virtual D435i's depth noise follows the sensor's published error model; colour is rendered \
flat (no lighting, no texture).
- Table II's scenes hold the catalogue's shirts; the paper used TS and S1 for grasping.
- Garments are laid or dropped at one spot in front of the arm; one whose collar comes to rest off \
the table, or outside the ring around the arm's base where the UR5 can take every steep approach \
and the lift (`landing:` in `config/sim.yaml`), is picked up and dropped again, as the paper's \
operators would have set the scene in the robot's workspace (the earlier steps below are the \
scenes before that rule).
- A grasp succeeds when the physics finds the collar's vertices held between the pads and lifted \
to the lift height; a hang when the released garment touches the rod after the tree ends, at \
least half its vertices 5 cm or more above the table, and the cloth has settled. The rod is 0.40 m \
above the table top and the garments 0.6–0.8 m long, so a hung garment's hem rests on the table; \
one draped over the rod with less than half of it raised is not hung, and the tree's hang check, \
which sees the cloth rather than the share of it the rod carries, counts most of those as hung \
(`results/checks/README.md`: a peg beside the table, where garments would hang free, let them \
slide off the bar).";

/// The results page: the tables, the charts, the files and revisions they came from, how to rerun
/// any trial, and how the simulated cell differs from the paper's.
pub fn page(
    records: &[TrialRecord],
    files: &[std::path::PathBuf],
    earlier: &[(std::path::PathBuf, Vec<TrialRecord>)],
    charts: &[std::path::PathBuf],
    page: &Path,
) -> String {
    let mut out = String::new();
    let relative = |p: &Path| -> String {
        let base = page.parent().unwrap_or(Path::new("."));
        let (Ok(p), Ok(base)) = (std::path::absolute(p), std::path::absolute(base)) else {
            return p.display().to_string();
        };
        // A path below the page's folder is linked relative to it; others from the repository.
        p.strip_prefix(&base).map_or_else(|_| p.display().to_string(), |r| r.display().to_string())
    };
    let _ = writeln!(out, "# Results in the simulated cell\n");
    let mut command = "garmentflow eval report".to_string();
    for f in files {
        command += &format!(" {}", f.display());
    }
    for (f, _) in earlier {
        command += &format!(" --earlier {}", f.display());
    }
    if let Some(dir) = charts.first().and_then(|c| c.parent()) {
        command += &format!(" --charts {}", dir.display());
    }
    // The page is committed: rewriting it replaces it.
    command += &format!(" --page {} --force", page.display());
    let _ = writeln!(
        out,
        "This page is written by `{command}` from the committed result files below; nothing in it is \
         typed by hand. Each rate is followed by its counts and its 95 % Wilson interval; the paper's \
         figures (50 trials per cell for Table II, 10 per garment for Table III) are in italics beside ours.\n"
    );
    out += &markdown(records);
    if !charts.is_empty() {
        let _ = writeln!(out, "## Charts\n");
        for c in charts {
            let _ = writeln!(
                out,
                "![{}]({})\n",
                c.file_stem().map(|s| s.to_string_lossy()).unwrap_or_default(),
                relative(c)
            );
        }
    }
    if !earlier.is_empty() {
        let _ = writeln!(
            out,
            "## Earlier steps\n\nThe same benchmarks before a change to the cell, newest first: how the \
             trials both runs hold moved, then that run's own tables.\n"
        );
        for (f, before) in earlier.iter().rev() {
            let _ = writeln!(out, "### Before: `{}`\n", f.display());
            let _ = writeln!(out, "{}", compare(before, records));
            // Its tables, a heading level down.
            for line in markdown(before).lines() {
                let _ = writeln!(out, "{}{line}", if line.starts_with('#') { "##" } else { "" });
            }
        }
    }
    let _ = writeln!(out, "## Where the numbers come from\n");
    let _ = writeln!(
        out,
        "Each result file, its trials, and the command that ran them (run again, it carries on \
         where the file stops, so the same command completes a partial run):\n"
    );
    for f in files {
        let these: Vec<TrialRecord> = crate::record::read_records(f).unwrap_or_default();
        let refs: Vec<&TrialRecord> = these.iter().collect();
        let seeds: BTreeSet<u64> = these.iter().map(|r| r.seed).collect();
        let _ = writeln!(out, "- `{}`: {} trials, seeds {}", f.display(), these.len(), seed_ranges(&seeds));
        if let Some(command) = batch_command(&refs, f) {
            let _ = writeln!(
                out,
                "\n  ```sh\n  {}\n  ```",
                command.replacen("garmentflow", "target/release/garmentflow", 1)
            );
        }
    }
    out.push('\n');
    if let Some(r) = records.first() {
        let _ = writeln!(
            out,
            "Every line of a result file is one trial, with the command that reruns it alone and prints \
             its record, e.g. ({} {} seed {}, {}):\n\n```sh\n{}\n```\n",
            r.method,
            r.configuration,
            r.seed,
            if r.success() { "a success" } else { "a failure" },
            r.command.replacen("garmentflow", "target/release/garmentflow", 1)
        );
    }
    let _ = writeln!(out, "## How the simulated cell differs from the paper's\n\n{DIFFERENCES}");
    out
}

/// How two runs of the same trials (before and after a change to the cell or the harness)
/// compare: how many outcomes agree, which way the others flipped, each method's successes
/// in both, McNemar's exact test of "the change moves no outcome on balance", and the time.
pub fn compare(before: &[TrialRecord], after: &[TrialRecord]) -> String {
    // Trials are the same when everything but the perception's file name and the time agree.
    let key = |r: &TrialRecord| (r.benchmark, r.method.clone(), r.configuration.clone(), r.garment.clone(), r.seed);
    let after_by: BTreeMap<_, &TrialRecord> = after.iter().map(|r| (key(r), r)).collect();
    let pairs: Vec<(&TrialRecord, &TrialRecord)> =
        before.iter().filter_map(|b| after_by.get(&key(b)).map(|a| (b, *a))).collect();
    let mut out = String::new();
    if pairs.is_empty() {
        out += "no trial is in both files\n";
        return out;
    }
    let agree = pairs.iter().filter(|(b, a)| b.outcome == a.outcome).count();
    let gained = pairs.iter().filter(|(b, a)| !b.success() && a.success()).count() as u64;
    let lost = pairs.iter().filter(|(b, a)| b.success() && !a.success()).count() as u64;
    let _ = writeln!(
        out,
        "{} trials in both: {agree} agree ({:.0} %); {gained} failure → success, {lost} success → failure \
         (McNemar's exact p = {:.3})\n",
        pairs.len(),
        100.0 * agree as f64 / pairs.len() as f64,
        mcnemar_exact(gained, lost)
    );
    let _ = writeln!(out, "| method | before | after | agree |");
    let _ = writeln!(out, "|---|---|---|---|");
    let all: Vec<&TrialRecord> = pairs.iter().map(|(b, _)| *b).collect();
    for m in methods_of(&all) {
        let these: Vec<_> = pairs.iter().filter(|(b, _)| b.method == m).collect();
        let before = Rate::of(these.iter().map(|(b, _)| *b));
        let after = Rate::of(these.iter().map(|(_, a)| *a));
        let agree = these.iter().filter(|(b, a)| b.outcome == a.outcome).count();
        let _ =
            writeln!(out, "| {} | {} | {} | {agree}/{} |", display_name(&m), before.cell(), after.cell(), these.len());
    }
    let wall = |side: &dyn Fn(&(&TrialRecord, &TrialRecord)) -> f64| pairs.iter().map(side).sum::<f64>();
    let (wb, wa) = (wall(&|p| p.0.timings.wall_s), wall(&|p| p.1.timings.wall_s));
    let (sb, sa) = (wall(&|p| p.0.timings.sim_s), wall(&|p| p.1.timings.sim_s));
    let _ = writeln!(
        out,
        "\nwork: {wb:.0} s before, {wa:.0} s after ({:.1}× faster); simulated {sb:.0} s before, {sa:.0} s after",
        wb / wa.max(1e-9)
    );
    out
}

#[cfg(test)]
mod compare_tests {
    use super::*;

    fn trial(seed: u64, ok: bool, wall: f64) -> TrialRecord {
        let mut r = crate::record::sample("ours", "fd", seed, ok);
        r.timings.wall_s = wall;
        r.timings.sim_s = 1.0;
        r
    }

    #[test]
    fn a_comparison_counts_agreement_flips_and_speed() {
        let before: Vec<_> = (1..=4).map(|s| trial(s, s <= 2, 4.0)).collect();
        let after: Vec<_> = (1..=5).map(|s| trial(s, s != 2 && s != 4, 1.0)).collect();
        let text = compare(&before, &after);
        assert!(
            text.starts_with("4 trials in both: 2 agree (50 %); 1 failure → success, 1 success → failure"),
            "{text}"
        );
        assert!(text.contains("| Our Method | 50 % (2/4) [15–85] | 50 % (2/4) [15–85] | 2/4 |"), "{text}");
        assert!(text.contains("16 s before, 4 s after (4.0× faster)"), "{text}");
    }
}

/// `1–20, 23` for a set of seeds.
fn seed_ranges(seeds: &BTreeSet<u64>) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut run: Option<(u64, u64)> = None;
    for &s in seeds {
        run = match run {
            Some((a, b)) if s == b + 1 => Some((a, s)),
            Some((a, b)) => {
                parts.push(if a == b { a.to_string() } else { format!("{a}–{b}") });
                Some((s, s))
            }
            None => Some((s, s)),
        };
    }
    if let Some((a, b)) = run {
        parts.push(if a == b { a.to_string() } else { format!("{a}–{b}") });
    }
    parts.join(", ")
}

/// The command that runs (or, with `--resume`, completes) every trial of `records` into `file`:
/// a record's own command with its one configuration, seed and method widened to all of them.
pub fn batch_command(records: &[&TrialRecord], file: &Path) -> Option<String> {
    let first = records.first()?;
    let mut words: Vec<String> = first.command.split(' ').map(String::from).collect();
    let all = |f: &dyn Fn(&TrialRecord) -> String| -> String {
        let mut seen: Vec<String> = Vec::new();
        for r in records {
            let v = f(r);
            if !seen.contains(&v) {
                seen.push(v);
            }
        }
        seen.join(",")
    };
    let (low, high) = records.iter().fold((u64::MAX, 0), |(lo, hi), r| (lo.min(r.seed), hi.max(r.seed)));
    let set = |words: &mut Vec<String>, flag: &str, value: String| {
        if let Some(i) = words.iter().position(|w| w == flag) {
            if i + 1 < words.len() {
                words[i + 1] = value;
            }
        }
    };
    match first.benchmark {
        Benchmark::Grasping => {
            let configs: Vec<&str> =
                CONFIGURATIONS.iter().copied().filter(|c| records.iter().any(|r| r.configuration == *c)).collect();
            set(&mut words, "--scenarios", configs.join(","));
            set(&mut words, "--strategies", methods_of(records).join(","));
            set(&mut words, "--scenes", (high - low + 1).to_string());
        }
        Benchmark::Hanging => {
            set(&mut words, "--garments", all(&|r| r.garment.clone()));
            set(&mut words, "--configs", all(&|r| r.configuration.clone()));
            set(&mut words, "--trials", (high - low + 1).to_string());
        }
    }
    set(&mut words, "--first-seed", low.to_string());
    set(&mut words, "--jobs", "2".into());
    set(&mut words, "--results", file.display().to_string());
    words.push("--resume".into());
    Some(words.join(" "))
}

#[cfg(test)]
mod batch_tests {
    use super::*;

    #[test]
    fn a_batch_command_widens_one_trial_s_command_to_the_file() {
        let mut records = Vec::new();
        for (m, c, s) in [("ours", "fd", 1), ("centroid", "cr2", 3), ("ours", "cr2", 2)] {
            let mut r = crate::record::sample(m, c, s, true);
            r.command = format!(
                "garmentflow eval grasping --layout config/sim.yaml --scenarios {c} --first-seed {s} --scenes 1 \
                 --strategies {m} --jobs 1 --results -"
            );
            records.push(r);
        }
        let refs: Vec<&TrialRecord> = records.iter().collect();
        assert_eq!(
            batch_command(&refs, Path::new("results/t2.jsonl")).unwrap(),
            "garmentflow eval grasping --layout config/sim.yaml --scenarios fd,cr2 --first-seed 1 --scenes 3 \
             --strategies centroid,ours --jobs 2 --results results/t2.jsonl --resume"
        );
        assert_eq!(seed_ranges(&[1, 2, 3, 5, 7, 8].into_iter().collect()), "1–3, 5, 7–8");
    }
}
