//! Table II from the records: CR and mission time per mission x planner (mean with its 95 %
//! interval over seeds and start points), best in bold, the paper's numbers beside ours; the
//! language signal per cell; and one planner against each other on the same seeds and starts.

use std::fmt::Write as _;
use std::path::Path;

use super::RunRecord;
use super::stats::{MeanCi, Paired, mean_ci95, paired};
use crate::SimError;
use crate::missions::{PaperRow, paper_table_ii};

/// One mission x planner cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub runs: usize,
    pub successes: usize,
    pub cr_mean: f64,
    pub cr_std: f64,
    pub time_mean_s: f64,
    pub time_std_s: f64,
    pub cr_ci: MeanCi,
    pub time_ci: MeanCi,
    /// Mean goal-direction AUC over the tasks that had a plan before their goal was seen.
    pub signal_auc: Option<MeanCi>,
    /// Of the path flown, the share flown before the goal was first mapped.
    pub search_share: Option<f64>,
}

/// Mean and sample standard deviation (0 for fewer than two values).
fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// Every cell of the table, in the order of `missions` and `planners`.
#[derive(Debug, Clone)]
pub struct Summary {
    pub missions: Vec<String>,
    pub planners: Vec<String>,
    /// `cells[mission][planner]`; `None` where no run finished.
    pub cells: Vec<Vec<Option<Cell>>>,
    pub runs: usize,
    /// The planner the paired comparisons are for, and `paired[mission][planner]` (`None` for
    /// the reference itself and where no pair was run).
    pub reference: Option<String>,
    pub paired: Vec<Vec<Option<Paired>>>,
}

impl Summary {
    /// `reference`: the planner compared with each other on the same runs (`None`: none).
    pub fn new(
        records: &[&RunRecord],
        missions: &[String],
        planners: &[String],
        reference: Option<&str>,
    ) -> Self {
        let cells = missions
            .iter()
            .map(|m| {
                planners
                    .iter()
                    .map(|p| {
                        let runs: Vec<&RunRecord> = records
                            .iter()
                            .copied()
                            .filter(|r| &r.mission == m && &r.planner == p)
                            .collect();
                        cell_of(&runs)
                    })
                    .collect()
            })
            .collect();
        let reference = reference.filter(|r| planners.iter().any(|p| p == r));
        let paired = missions
            .iter()
            .map(|m| {
                planners
                    .iter()
                    .map(|p| {
                        let r = reference?;
                        if p == r {
                            return None;
                        }
                        paired(&pairs_of(records, m, r, p))
                    })
                    .collect()
            })
            .collect();
        Self {
            missions: missions.to_vec(),
            planners: planners.to_vec(),
            cells,
            runs: records.len(),
            reference: reference.map(str::to_owned),
            paired,
        }
    }

    /// Whether each planner of row `m` holds the best value (`higher`: CR; else time); ties
    /// are all bold, and a row where every planner ties has no best.
    fn best(&self, m: usize, value: impl Fn(&Cell) -> f64, higher: bool) -> Vec<bool> {
        let values: Vec<Option<f64>> = self.cells[m]
            .iter()
            .map(|c| c.as_ref().map(&value))
            .collect();
        let present: Vec<f64> = values.iter().flatten().copied().collect();
        let best = if higher {
            present.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        } else {
            present.iter().copied().fold(f64::INFINITY, f64::min)
        };
        let is_best = |v: &Option<f64>| v.is_some_and(|v| (v - best).abs() <= 1e-9);
        if present.len() > 1 && values.iter().filter(|v| is_best(v)).count() == present.len() {
            return vec![false; values.len()];
        }
        values.iter().map(is_best).collect()
    }
}

fn cell_of(runs: &[&RunRecord]) -> Option<Cell> {
    let cr: Vec<f64> = runs.iter().map(|r| r.mean_cr).collect();
    let time: Vec<f64> = runs.iter().map(|r| r.time_s).collect();
    let cr_ci = mean_ci95(&cr)?;
    let time_ci = mean_ci95(&time)?;
    let (cr_mean, cr_std) = mean_std(&cr);
    let (time_mean_s, time_std_s) = mean_std(&time);
    let tasks = || runs.iter().flat_map(|r| r.tasks.iter());
    let aucs: Vec<f64> = tasks().filter_map(|t| t.signal.auc_before_seen).collect();
    let (search, flown) = tasks().fold((0.0, 0.0), |(s, f), t| {
        (
            s + t.signal.search_m,
            f + t.signal.search_m + t.signal.approach_m,
        )
    });
    Some(Cell {
        runs: runs.len(),
        successes: runs.iter().filter(|r| r.success).count(),
        cr_mean,
        cr_std,
        time_mean_s,
        time_std_s,
        cr_ci,
        time_ci,
        signal_auc: mean_ci95(&aucs),
        search_share: (flown > 0.0).then(|| search / flown),
    })
}

/// (reference's CR, other's CR) for each mission, seed and start point both were run on.
fn pairs_of(
    records: &[&RunRecord],
    mission: &str,
    reference: &str,
    other: &str,
) -> Vec<(f64, f64)> {
    let of = |planner: &str| -> std::collections::BTreeMap<(u64, usize), f64> {
        records
            .iter()
            .filter(|r| r.mission == mission && r.planner == planner)
            .map(|r| ((r.seed, r.start), r.mean_cr))
            .collect()
    };
    let others = of(other);
    of(reference)
        .into_iter()
        .filter_map(|(k, a)| others.get(&k).map(|b| (a, *b)))
        .collect()
}

fn ci_text(ci: &MeanCi, digits: usize) -> String {
    match ci.half_width {
        Some(h) => format!("{:.digits$} ± {:.digits$}", ci.mean, h),
        None => format!("{:.digits$}", ci.mean),
    }
}

pub(super) fn display_name(planner: &str) -> String {
    match planner {
        "halo" => "HALO".to_owned(),
        "fuel" => "FUEL".to_owned(),
        "vlfm" => "VLFM".to_owned(),
        "fuel-simple" => "FUEL (simplified)".to_owned(),
        "vlfm-simple" => "VLFM (simplified)".to_owned(),
        "gain" => "Gain (ours)".to_owned(),
        "gain-blind" => "Gain, blind (ablation)".to_owned(),
        other => {
            let mut c = other.chars();
            c.next()
                .map(|f| f.to_uppercase().chain(c).collect())
                .unwrap_or_default()
        }
    }
}

fn paper_cell(row: Option<PaperRow>, planner: &str) -> String {
    row.and_then(|r| r.cr_of(planner))
        .map_or("-".to_owned(), |v| format!("{v:.3}"))
}

fn bold_if(text: String, bold: bool) -> String {
    if bold { format!("**{text}**") } else { text }
}

/// `table2.md`: CR, then mission time, then success counts, in the paper's layout.
pub fn table_md(s: &Summary, title: &str) -> String {
    let mut out = format!("# {title}\n\n");
    let _ = writeln!(
        out,
        "{} runs. Mean ± the half-width of its 95 % confidence interval (Student's t) over \
         seeds and start points; best mean of each row in bold. CR = optimal / flown path \
         length per task, 0 for a failed task, averaged over the mission's tasks. Paper: Table \
         II of Tao, Ong et al. (2025).\n",
        s.runs
    );
    let header = |extra: &[&str]| {
        let mut h = "| mission |".to_owned();
        for p in &s.planners {
            let _ = write!(h, " {} |", display_name(p));
        }
        for e in extra {
            let _ = write!(h, " {e} |");
        }
        let cols = 1 + s.planners.len() + extra.len();
        h + "\n|" + &"---|".repeat(cols) + "\n"
    };
    out += "## Competitive ratio (higher is better)\n\n";
    out += &header(&["paper HALO", "paper VLFM"]);
    for (m, name) in s.missions.iter().enumerate() {
        let best = s.best(m, |c| c.cr_mean, true);
        let _ = write!(out, "| {name} |");
        for (p, cell) in s.cells[m].iter().enumerate() {
            let text = cell
                .as_ref()
                .map_or("-".to_owned(), |c| ci_text(&c.cr_ci, 3));
            let _ = write!(out, " {} |", bold_if(text, best[p]));
        }
        let paper = paper_table_ii(name);
        let _ = writeln!(
            out,
            " {} | {} |",
            paper_cell(paper, "halo"),
            paper_cell(paper, "vlfm")
        );
    }
    out += "\n## Mission time [s] (lower is better; a run that failed counts to its end)\n\n";
    out += &header(&["paper HALO"]);
    for (m, name) in s.missions.iter().enumerate() {
        let best = s.best(m, |c| c.time_mean_s, false);
        let _ = write!(out, "| {name} |");
        for (p, cell) in s.cells[m].iter().enumerate() {
            let text = cell
                .as_ref()
                .map_or("-".to_owned(), |c| ci_text(&c.time_ci, 1));
            let _ = write!(out, " {} |", bold_if(text, best[p]));
        }
        let paper =
            paper_table_ii(name).map_or("-".to_owned(), |r| format!("{:.1}", r.halo_time_s));
        let _ = writeln!(out, " {paper} |");
    }
    out += "\n## Missions completed (all tasks found)\n\n";
    out += &header(&[]);
    for (m, name) in s.missions.iter().enumerate() {
        let _ = write!(out, "| {name} |");
        for cell in &s.cells[m] {
            let text = cell
                .as_ref()
                .map_or("-".to_owned(), |c| format!("{}/{}", c.successes, c.runs));
            let _ = write!(out, " {text} |");
        }
        out += "\n";
    }
    out += &signal_md(s, &header);
    out += &paired_md(s);
    if s.missions.iter().any(|m| paper_table_ii(m).is_some()) {
        out += "\n## The paper's Table II (CR)\n\n";
        let planners: Vec<String> = PaperRow::PLANNERS.iter().map(|p| (*p).to_owned()).collect();
        let mut h = "| mission |".to_owned();
        for p in &planners {
            let _ = write!(h, " {} |", display_name(p));
        }
        out += &(h + "\n|" + &"---|".repeat(1 + planners.len()) + "\n");
        for name in &s.missions {
            if let Some(row) = paper_table_ii(name) {
                let _ = write!(out, "| {name} |");
                for v in row.cr {
                    let _ = write!(out, " {v:.3} |");
                }
                out += "\n";
            }
        }
    }
    out
}

/// The language signal per cell: how well the relevancy pointed at the goal before it was
/// seen, and how much of the path was spent finding it rather than reaching it.
fn signal_md(s: &Summary, header: &dyn Fn(&[&str]) -> String) -> String {
    let mut out = "\n## Language signal before the goal is seen\n\n".to_owned();
    out += "Goal-direction AUC: at each plan until a goal's cell is first mapped, the ROC AUC \
            of relevancy separating the known cells nearer to the goal than the median known \
            cell from the farther ones (0.5: no signal), averaged over plans, then over tasks \
            (± 95 % interval). Search share: of the path flown, the part flown before a goal's \
            cell was first mapped (the oracle's goal radius can end a task before that).\n\n";
    out += &header(&[]);
    for (m, name) in s.missions.iter().enumerate() {
        let _ = write!(out, "| {name} |");
        for cell in &s.cells[m] {
            let auc = cell
                .as_ref()
                .and_then(|c| c.signal_auc.as_ref())
                .map_or("-".to_owned(), |a| ci_text(a, 2));
            let share = cell
                .as_ref()
                .and_then(|c| c.search_share)
                .map_or("-".to_owned(), |v| format!("{:.0} %", v * 100.0));
            let _ = write!(out, " {auc}; {share} |");
        }
        out += "\n";
    }
    out
}

/// The reference planner's CR against each other planner's, run for run.
fn paired_md(s: &Summary) -> String {
    let Some(reference) = &s.reference else {
        return String::new();
    };
    let others: Vec<usize> = (0..s.planners.len())
        .filter(|&p| &s.planners[p] != reference)
        .collect();
    let mut out = format!(
        "\n## {} against each planner, paired on seed and start point\n\n\
         Mean CR difference ({} minus the other) ± its 95 % interval, wins:losses:ties, and the \
         two-sided exact sign test's p over the untied pairs.\n\n| mission |",
        display_name(reference),
        display_name(reference)
    );
    for &p in &others {
        let _ = write!(out, " vs {} |", display_name(&s.planners[p]));
    }
    out += &("\n|".to_owned() + &"---|".repeat(1 + others.len()) + "\n");
    for (m, name) in s.missions.iter().enumerate() {
        let _ = write!(out, "| {name} |");
        for &p in &others {
            let text = s.paired[m][p].as_ref().map_or("-".to_owned(), |d| {
                let diff = match d.difference.half_width {
                    Some(h) => format!("{:+.3} ± {:.3}", d.difference.mean, h),
                    None => format!("{:+.3}", d.difference.mean),
                };
                format!(
                    "{diff} ({}:{}:{}, p {:.3})",
                    d.wins, d.losses, d.ties, d.p_sign
                )
            });
            let _ = write!(out, " {text} |");
        }
        out += "\n";
    }
    out
}

pub fn write_table_md(path: &Path, s: &Summary, title: &str) -> Result<(), SimError> {
    std::fs::write(path, table_md(s, title)).map_err(|source| SimError::Io {
        path: path.to_owned(),
        source,
    })
}

/// `table2.csv`: one line per mission x planner.
pub fn table_csv(s: &Summary) -> String {
    let mut out = "mission,planner,runs,successes,cr_mean,cr_std,cr_ci95,time_mean_s,time_std_s,\
                   time_ci95,signal_auc,search_share,paper_cr\n"
        .to_owned();
    for (m, name) in s.missions.iter().enumerate() {
        for (p, planner) in s.planners.iter().enumerate() {
            let Some(c) = &s.cells[m][p] else { continue };
            let paper = paper_table_ii(name)
                .and_then(|r| r.cr_of(planner))
                .map_or(String::new(), |v| format!("{v}"));
            let opt = |v: Option<f64>, digits: usize| {
                v.map_or(String::new(), |v| format!("{v:.digits$}"))
            };
            let _ = writeln!(
                out,
                "{name},{planner},{},{},{:.6},{:.6},{},{:.3},{:.3},{},{},{},{paper}",
                c.runs,
                c.successes,
                c.cr_mean,
                c.cr_std,
                opt(c.cr_ci.half_width, 6),
                c.time_mean_s,
                c.time_std_s,
                opt(c.time_ci.half_width, 3),
                opt(c.signal_auc.map(|a| a.mean), 4),
                opt(c.search_share, 4),
            );
        }
    }
    out
}

pub fn write_table_csv(path: &Path, s: &Summary) -> Result<(), SimError> {
    std::fs::write(path, table_csv(s)).map_err(|source| SimError::Io {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::store::tests_support::record;

    #[test]
    fn cells_average_over_runs_and_the_best_is_bold() {
        let mut runs = Vec::new();
        for (k, (planner, cr)) in [("halo", 0.4), ("halo", 0.6), ("vlfm", 0.3)]
            .iter()
            .enumerate()
        {
            let mut r = record(&format!("r{k}"));
            r.mission = "polycity-easy".to_owned();
            r.planner = (*planner).to_owned();
            r.mean_cr = *cr;
            r.time_s = 100.0 * (k + 1) as f64;
            runs.push(r);
        }
        let refs: Vec<&RunRecord> = runs.iter().collect();
        let planners = vec!["vlfm".to_owned(), "halo".to_owned()];
        let s = Summary::new(
            &refs,
            &["polycity-easy".to_owned()],
            &planners,
            Some("halo"),
        );
        let halo = s.cells[0][1].as_ref().unwrap_or_else(|| panic!("no cell"));
        assert!((halo.cr_mean - 0.5).abs() < 1e-12);
        assert!((halo.cr_std - 0.02f64.sqrt()).abs() < 1e-12);
        let md = table_md(&s, "t");
        // Two runs: t(0.975, 1) = 12.706 times sd / sqrt(2).
        assert!(md.contains("**0.500 ± 1.271**"), "{md}");
        assert!(md.contains("**150.0 ± 635.3**"), "{md}");
        assert!(md.contains("## HALO against each planner"), "{md}");
        assert!(
            md.contains("0.361"),
            "the paper's HALO CR is beside ours: {md}"
        );
        let csv = table_csv(&s);
        assert_eq!(csv.lines().count(), 3);
        assert!(csv.contains("polycity-easy,halo,2,2,0.500000"));
    }
}
