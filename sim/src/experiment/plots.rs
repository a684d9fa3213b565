//! The experiment's figures: CR bars with their 95 % intervals per mission (plotters, PNG and
//! SVG), and per mission the planners' trajectories over the world's map on one seed (PNG,
//! the map a raster, the labels through plotters' text).

use std::path::{Path, PathBuf};

use image::{Rgb, RgbImage};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::table::display_name;
use super::{RunRecord, Summary};
use crate::SimError;
use crate::export::render_map;
use crate::figure::{FONT, draw_text, ensure_font, figure_error, write_svg};
use crate::world::{World, WorldKind};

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

/// `cr_bars.png` and `cr_bars.svg`: per mission a group of bars, one per planner, each its
/// mean CR with the 95 % interval. Returns the files.
pub fn write_cr_bars(dir: &Path, s: &Summary) -> Result<Vec<PathBuf>, SimError> {
    let size = (
        (120 + 26 * s.planners.len().max(1) * s.missions.len().max(1) + 40 * s.missions.len())
            .max(520) as u32,
        520,
    );
    let png = dir.join("cr_bars.png");
    let mut img = RgbImage::new(size.0, size.1);
    {
        let root = BitMapBackend::with_buffer(&mut img, size).into_drawing_area();
        draw_cr_bars(&root, s).map_err(|e| figure_error(&png, e))?;
        root.present().map_err(|e| figure_error(&png, e))?;
    }
    save(&img, &png)?;
    let svg_path = dir.join("cr_bars.svg");
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw_cr_bars(&root, s).map_err(|e| figure_error(&svg_path, e))?;
        root.present().map_err(|e| figure_error(&svg_path, e))?;
    }
    write_svg(&svg_path, &svg)?;
    Ok(vec![png, svg_path])
}

fn draw_cr_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: &Summary,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    ensure_font();
    root.fill(&WHITE)?;
    let planners = s.planners.len().max(1) as f64;
    let missions = s.missions.len().max(1) as f64;
    let mut chart = ChartBuilder::on(root)
        .caption(
            "Competitive ratio per mission: mean and 95 % interval",
            (FONT, 20),
        )
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(48)
        // Headroom above CR 1 for the legend.
        .build_cartesian_2d(0.0..missions, 0.0..1.3)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_label_formatter(&|_| String::new())
        .y_desc("CR")
        .label_style((FONT, 14))
        .draw()?;
    // Each planner's bars fill 80 % of its slot in the mission's group.
    let slot = 0.8 / planners;
    for (p, planner) in s.planners.iter().enumerate() {
        let colour = rgb(colour(p));
        let cells: Vec<(f64, &crate::experiment::Cell)> = s
            .cells
            .iter()
            .enumerate()
            .filter_map(|(m, row)| {
                row[p]
                    .as_ref()
                    .map(|c| (m as f64 + 0.1 + slot * p as f64, c))
            })
            .collect();
        chart
            .draw_series(cells.iter().map(|(x, c)| {
                Rectangle::new(
                    [(*x + slot * 0.08, 0.0), (*x + slot * 0.92, c.cr_mean)],
                    colour.filled(),
                )
            }))?
            .label(display_name(planner))
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 12, y + 6)], colour.filled()));
        chart.draw_series(cells.iter().filter_map(|(x, c)| {
            let h = c.cr_ci.half_width?;
            Some(ErrorBar::new_vertical(
                *x + slot * 0.5,
                (c.cr_mean - h).max(0.0),
                c.cr_mean,
                (c.cr_mean + h).min(1.0),
                BLACK.stroke_width(1),
                8,
            ))
        }))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 14))
        .draw()?;
    let below = (FONT, 14)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for (m, name) in s.missions.iter().enumerate() {
        let (x, y) = chart.backend_coord(&(m as f64 + 0.5, 0.0));
        root.draw_text(name, &below, (x, y + 8))?;
    }
    Ok(())
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// The widest map a trajectory figure draws, pixels (a 1 km world is 4,000 texels).
const MAX_MAP_PX: usize = 1600;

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
        let kind: WorldKind = first.world.parse()?;
        let size_m = first.world_size_m.unwrap_or_else(|| kind.native_size_m());
        let world = World::generate_with(kind, seed, size_m, first.landmark_sets)?;
        let mut img = render_map(&world);
        // Large worlds are drawn at most MAX_MAP_PX across, a pixel several texels.
        let (w_texels, _) = world.size_texels();
        let shrink = w_texels.div_ceil(MAX_MAP_PX).max(1);
        if shrink > 1 {
            img = image::imageops::thumbnail(
                &img,
                img.width() / shrink as u32,
                img.height() / shrink as u32,
            );
        }
        let (w, h) = (w_texels / shrink, world.size_texels().1 / shrink);
        // Lighten the map so the paths stand out.
        for y in 0..h as u32 {
            for x in 0..w as u32 {
                let p = img.get_pixel_mut(x, y);
                p.0 = p.0.map(|c| ((u16::from(c) + 2 * 255) / 3) as u8);
            }
        }
        let texel = world.texel_m() * shrink as f32;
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
            draw_text(&mut img, x0 as i32 + 24, y as i32, &label, 16, [0, 0, 0]);
        }
        let s = [first.start_xy_m[0] as f32, first.start_xy_m[1] as f32];
        let (sx, sy) = to_px(s);
        fill(&mut img, sx - 6, sy - 6, sx + 7, sy + 7, [0, 0, 0]);
        let title = format!("{mission} seed {seed} start {start}");
        draw_text(&mut img, 8, 6, &title, 18, [0, 0, 0]);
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
