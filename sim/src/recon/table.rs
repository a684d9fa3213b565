//! `halo recon table1`: the ablation of Table I (full; no GPS; no ICP; a naive chain of
//! per-batch alignments) on both worlds, beside the paper's numbers.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use crate::config::SimSetup;
use halo_tasks::perception::TextEncoder;

use super::{ReconOptions, ReconResult, ReconVariant, run_recon};
use crate::SimError;

/// The rows of the ablation, in table order.
pub const VARIANTS: [ReconVariant; 4] = [
    ReconVariant::FULL,
    ReconVariant {
        gps: false,
        icp: true,
        pose_graph: true,
    },
    ReconVariant {
        gps: true,
        icp: false,
        pose_graph: true,
    },
    // The naive chain: each batch aligned to the previous by its overlap frames alone (no
    // graph, no ICP, no GPS), the baseline the no-GPS pipeline must beat.
    ReconVariant {
        gps: false,
        icp: false,
        pose_graph: false,
    },
];

/// The paper's Table I (no GPS, 5 images per submap): accuracy / completion / Chamfer, m.
const PAPER: [(&str, &str, [f64; 3]); 6] = [
    ("polycity", "VGGT-SLAM Sim(3)", [8.29, 3.58, 9.09]),
    ("polycity", "HALO", [11.30, 2.62, 11.12]),
    ("polycity", "MASt3R-SLAM", [53.22, 20.11, 55.69]),
    ("forest", "VGGT-SLAM Sim(3)", [8.37, 2.36, 7.10]),
    ("forest", "VGGT-Long", [4.66, 5.51, 8.32]),
    ("forest", "HALO", [7.95, 2.15, 7.01]),
];

/// Runs every variant on every world (each world's runs under `out/WORLD/VARIANT/`) and
/// writes `table1.md` and `table1.json`.
pub fn run_table1(
    base: &SimSetup,
    worlds: &[&str],
    fraction: f32,
    out: &Path,
    text: Option<Arc<dyn TextEncoder>>,
    mut progress: impl FnMut(&ReconResult),
) -> Result<Vec<ReconResult>, SimError> {
    let mut results = Vec::new();
    for world in worlds {
        for variant in VARIANTS {
            let mut setup = base.clone();
            setup.sim.world = (*world).to_owned();
            let dir = out
                .join(world)
                .join(variant.label().replace([' ', ','], "_"));
            let result = run_recon(
                &setup,
                &ReconOptions {
                    variant,
                    pattern: super::SurveyPattern::Lawnmower,
                    loops: true,
                    text: text.clone(),
                    fraction,
                    out_dir: Some(dir),
                },
            )?;
            progress(&result);
            results.push(result);
        }
    }
    let md = render(&results);
    write(out, "table1.md", &md)?;
    let json = serde_json::to_string_pretty(&results).map_err(|source| SimError::Json {
        path: out.join("table1.json"),
        source,
    })?;
    write(out, "table1.json", &json)?;
    Ok(results)
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), SimError> {
    std::fs::create_dir_all(dir).map_err(|source| SimError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let path = dir.join(name);
    std::fs::write(&path, text).map_err(|source| SimError::Io { path, source })
}

/// The markdown table: our rows per world, then the paper's.
pub fn render(results: &[ReconResult]) -> String {
    let mut md = String::from(
        "# Table I: reconstruction (metres; accuracy = RMSE reconstruction->truth, completion = \
         RMSE truth->reconstruction, Chamfer = their mean; aligned by Sim(3) on camera centres, \
         then ICP)\n\n| world | method | accuracy | completion | Chamfer | ATE | survey m | frames | ICP kept/tried | loops kept/tried | GPS rejected |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut worlds: Vec<&str> = results.iter().map(|r| r.world.as_str()).collect();
    worlds.dedup();
    for world in worlds {
        for r in results.iter().filter(|r| r.world == world) {
            let s = &r.scores;
            let g = &r.geometry;
            let _ = writeln!(
                md,
                "| {world} | halo-rs: {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.0} | {} | {}/{} | {}/{} | {} |",
                r.label,
                s.accuracy_m,
                s.completion_m,
                s.chamfer_m,
                s.ate_m,
                r.survey_length_m,
                r.frames,
                g.icp_kept,
                g.icp_attempted,
                g.loop_kept,
                g.loop_candidates,
                g.gps_rejected_outliers
            );
        }
        for (w, method, [a, c, ch]) in PAPER {
            if w == world {
                let _ = writeln!(
                    md,
                    "| {world} | paper: {method} (no GPS) | {a:.2} | {c:.2} | {ch:.2} | | | | | | |"
                );
            }
        }
    }
    md
}
