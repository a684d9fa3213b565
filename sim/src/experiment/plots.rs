//! PNG figures drawn with the `image` crate and the simulator's own 5x7 font, so the binary
//! needs no font files or system libraries at run time: CR bars with error bars per mission,
//! and per mission the planners' trajectories over the world on one seed.

use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};

use super::{RunRecord, Summary};
use crate::SimError;
use crate::export::render_map;
use crate::font::draw_text;
use crate::world::World;

/// A colour per planner, by position (Okabe-Ito, distinguishable with colour blindness).
const PALETTE: [[u8; 3]; 8] = [
    [230, 159, 0],
    [86, 180, 233],
    [0, 158, 115],
    [204, 121, 167],
    [213, 94, 0],
    [0, 114, 178],
    [240, 228, 66],
    [0, 0, 0],
];

fn colour(k: usize) -> [u8; 3] {
    PALETTE[k % PALETTE.len()]
}

fn fill(img: &mut RgbImage, x0: i64, y0: i64, x1: i64, y1: i64, rgb: [u8; 3]) {
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    for y in y0.max(0)..y1.min(h) {
        for x in x0.max(0)..x1.min(w) {
            img.put_pixel(x as u32, y as u32, Rgb(rgb));
        }
    }
}

fn save(img: &RgbImage, path: &Path) -> Result<(), SimError> {
    img.save(path).map_err(|source| SimError::Image {
        path: path.to_owned(),
        source,
    })
}

/// `cr_bars.png`: per mission a group of bars (one per planner), mean CR with ±1 std.
pub fn write_cr_bars(path: &Path, s: &Summary) -> Result<(), SimError> {
    const BAR: i64 = 22;
    const GAP: i64 = 40;
    const PLOT_H: i64 = 400;
    const LEFT: i64 = 70;
    const TOP: i64 = 60;
    let group = BAR * s.planners.len() as i64 + GAP;
    let width = LEFT + group * s.missions.len() as i64 + 20;
    let height = TOP + PLOT_H + 90;
    let mut img = RgbImage::from_pixel(width as u32, height as u32, Rgb([255, 255, 255]));
    let y_of = |v: f64| TOP + PLOT_H - (v.clamp(0.0, 1.0) * PLOT_H as f64).round() as i64;
    draw_text(
        &mut img,
        LEFT as u32,
        12,
        "COMPETITIVE RATIO PER MISSION - MEAN AND 1 STD",
        2,
        [0, 0, 0],
    );
    for tick in 0..=5 {
        let v = f64::from(tick) * 0.2;
        let y = y_of(v);
        fill(&mut img, LEFT - 6, y, width - 20, y + 1, [220, 220, 220]);
        draw_text(
            &mut img,
            8,
            (y - 6).max(0) as u32,
            &format!("{v:.1}"),
            2,
            [0, 0, 0],
        );
    }
    fill(&mut img, LEFT - 1, TOP, LEFT, TOP + PLOT_H + 1, [0, 0, 0]);
    for (m, name) in s.missions.iter().enumerate() {
        let x0 = LEFT + GAP / 2 + m as i64 * group;
        for (p, cell) in s.cells[m].iter().enumerate() {
            let Some(c) = cell else { continue };
            let x = x0 + p as i64 * BAR;
            fill(
                &mut img,
                x + 2,
                y_of(c.cr_mean),
                x + BAR - 2,
                TOP + PLOT_H,
                colour(p),
            );
            let (lo, hi) = (y_of(c.cr_mean - c.cr_std), y_of(c.cr_mean + c.cr_std));
            let mid = x + BAR / 2;
            fill(&mut img, mid, hi, mid + 1, lo + 1, [0, 0, 0]);
            fill(&mut img, mid - 4, hi, mid + 5, hi + 1, [0, 0, 0]);
            fill(&mut img, mid - 4, lo, mid + 5, lo + 1, [0, 0, 0]);
        }
        // Two lines: world, then difficulty, so the labels fit under their groups.
        let (first, second) = name.split_once('-').unwrap_or((name.as_str(), ""));
        draw_text(
            &mut img,
            x0 as u32,
            (TOP + PLOT_H + 10) as u32,
            first,
            2,
            [0, 0, 0],
        );
        draw_text(
            &mut img,
            x0 as u32,
            (TOP + PLOT_H + 28) as u32,
            second,
            2,
            [0, 0, 0],
        );
    }
    let mut x = LEFT;
    for (p, planner) in s.planners.iter().enumerate() {
        let y = TOP + PLOT_H + 58;
        fill(&mut img, x, y, x + 14, y + 14, colour(p));
        draw_text(
            &mut img,
            (x + 20) as u32,
            (y + 1) as u32,
            planner,
            2,
            [0, 0, 0],
        );
        x += 30 + 12 * planner.len() as i64 + 20;
    }
    save(&img, path)
}

/// `trajectories_<mission>.png` for each mission: the world of the lowest seed with start
/// point 0, each planner's path over it, start and goal instances marked. Returns the files.
pub fn write_trajectories(
    dir: &Path,
    records: &[&RunRecord],
    missions: &[String],
    planners: &[String],
    goals_of: &dyn Fn(&str) -> Vec<String>,
) -> Result<Vec<PathBuf>, SimError> {
    let mut written = Vec::new();
    for mission in missions {
        let runs: Vec<&&RunRecord> = records.iter().filter(|r| &r.mission == mission).collect();
        let Some(first) = runs.iter().min_by_key(|r| (r.start, r.seed)) else {
            continue;
        };
        let (seed, start) = (first.seed, first.start);
        let world = World::generate_named(&first.world, seed)?;
        let mut img = render_map(&world);
        // Lighten the map so the paths stand out.
        let (w, h) = world.size_texels();
        for y in 0..h as u32 {
            for x in 0..w as u32 {
                let p = img.get_pixel_mut(x, y);
                p.0 = p.0.map(|c| ((u16::from(c) + 2 * 255) / 3) as u8);
            }
        }
        let texel = world.texel_m();
        let to_px = |q: [f32; 2]| -> (i64, i64) {
            ((q[0] / texel) as i64, h as i64 - 1 - (q[1] / texel) as i64)
        };
        for goal in goals_of(mission) {
            for inst in world.instances_of(&goal) {
                let (cx, cy) = to_px(inst.centroid.to_array());
                ring(&mut img, cx, cy, 14, [200, 0, 0]);
            }
        }
        for (p, planner) in planners.iter().enumerate() {
            let Some(run) = runs
                .iter()
                .find(|r| &r.planner == planner && r.seed == seed && r.start == start)
            else {
                continue;
            };
            for pair in run.trajectory_m.windows(2) {
                line(&mut img, to_px(pair[0]), to_px(pair[1]), colour(p));
            }
            let label = format!("{planner} CR {:.2}", run.mean_cr);
            let y = img
                .height()
                .saturating_sub(30 * (planners.len() - p) as u32);
            let x0 = w as u32 + 12;
            fill(
                &mut img,
                i64::from(x0),
                i64::from(y),
                i64::from(x0) + 16,
                i64::from(y) + 16,
                colour(p),
            );
            draw_text(&mut img, x0 + 24, y + 1, &label, 2, [0, 0, 0]);
        }
        let s = [first.start_xy_m[0] as f32, first.start_xy_m[1] as f32];
        let (sx, sy) = to_px(s);
        fill(&mut img, sx - 6, sy - 6, sx + 7, sy + 7, [0, 0, 0]);
        let title = format!("{mission} seed {seed} start {start}");
        draw_text(&mut img, 8, 8, &title, 2, [0, 0, 0]);
        let path = dir.join(format!("trajectories_{mission}.png"));
        save(&img, &path)?;
        written.push(path);
    }
    Ok(written)
}

fn line(img: &mut RgbImage, a: (i64, i64), b: (i64, i64), rgb: [u8; 3]) {
    let steps = (a.0 - b.0).abs().max((a.1 - b.1).abs()).max(1);
    for k in 0..=steps {
        let x = a.0 + (b.0 - a.0) * k / steps;
        let y = a.1 + (b.1 - a.1) * k / steps;
        fill(img, x - 1, y - 1, x + 2, y + 2, rgb);
    }
}

fn ring(img: &mut RgbImage, cx: i64, cy: i64, r: i64, rgb: [u8; 3]) {
    for k in 0..360 {
        let a = f64::from(k).to_radians();
        let x = cx + (r as f64 * a.cos()).round() as i64;
        let y = cy + (r as f64 * a.sin()).round() as i64;
        fill(img, x - 1, y - 1, x + 2, y + 2, rgb);
    }
}
