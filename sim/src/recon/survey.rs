//! The reconstruction experiment's flight: a boustrophedon (lawnmower) survey at constant
//! altitude with a frame every `spacing_m` of path, as in the paper's Table I.

use glam::{Vec2, Vec3};

use crate::world::{World, WorldKind};

/// One camera position on the survey, with its heading and time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyPose {
    pub position_in_world: Vec3,
    /// Heading of travel, radians counter-clockwise from east.
    pub yaw_rad: f32,
    pub t_ns: u64,
}

/// The lawnmower lines for a world: the paper's PolyCity survey is 1,604 m over the
/// 78,000 m^2 city (5 lines of 276 m, 56 m apart: the 61.6 m wide footprint at 40 m overlaps
/// by 10 %); its Forest survey is 517 m (2 lines of 230 m, 57 m apart).
pub fn survey_lines(world: &World) -> Vec<Vec2> {
    let b = world.bounds();
    let (lines, spacing, margin) = match world.kind() {
        WorldKind::PolyCity => (5, 56.0, 2.0),
        WorldKind::Forest => (2, 57.0, (b.size().x - 230.0) / 2.0),
    };
    let centre_y = (b.min.y + b.max.y) / 2.0;
    let first_y = centre_y - spacing * (lines as f32 - 1.0) / 2.0;
    let (x0, x1) = (b.min.x + margin, b.max.x - margin);
    let mut corners = Vec::with_capacity(2 * lines);
    for i in 0..lines {
        let y = first_y + spacing * i as f32;
        if i % 2 == 0 {
            corners.extend([Vec2::new(x0, y), Vec2::new(x1, y)]);
        } else {
            corners.extend([Vec2::new(x1, y), Vec2::new(x0, y)]);
        }
    }
    corners
}

/// What the survey flies.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SurveyPattern {
    /// The paper's lawnmower ([`survey_lines`]): its lanes overlap by 10 % and never
    /// revisit a place, so loop closure finds nothing to close.
    Lawnmower,
    /// Out along the world's centre line for `leg_m`, then back 10 m beside it: every place
    /// is seen again after the whole leg, for loop closure to close.
    OutAndBack { leg_m: f32 },
}

impl SurveyPattern {
    pub fn corners(&self, world: &World) -> Vec<Vec2> {
        match *self {
            Self::Lawnmower => survey_lines(world),
            Self::OutAndBack { leg_m } => out_and_back(world, leg_m),
        }
    }
}

/// Offset of the way back from the way out, metres (a sixth of the footprint's width).
const RETURN_OFFSET_M: f32 = 10.0;

fn out_and_back(world: &World, leg_m: f32) -> Vec<Vec2> {
    let b = world.bounds();
    let margin = 20.0;
    let leg = leg_m.clamp(0.0, (b.size().x - 2.0 * margin).max(0.0));
    let y = (b.min.y + b.max.y) / 2.0 - RETURN_OFFSET_M / 2.0;
    let x0 = (b.min.x + b.max.x) / 2.0 - leg / 2.0;
    vec![
        Vec2::new(x0, y),
        Vec2::new(x0 + leg, y),
        Vec2::new(x0 + leg, y + RETURN_OFFSET_M),
        Vec2::new(x0, y + RETURN_OFFSET_M),
    ]
}

/// Length of a polyline, metres.
pub fn path_length(corners: &[Vec2]) -> f32 {
    corners.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// Poses every `spacing_m` along `corners` (at most `fraction` of the path), at
/// `altitude_m` above the ground under the first corner, flown at `speed_mps`.
pub fn sample_survey(
    world: &World,
    corners: &[Vec2],
    spacing_m: f32,
    altitude_m: f32,
    speed_mps: f32,
    fraction: f32,
) -> Vec<SurveyPose> {
    let Some(&start) = corners.first() else {
        return Vec::new();
    };
    let z = world.height_at(start) + altitude_m;
    let limit = path_length(corners) * fraction.clamp(0.0, 1.0);
    let mut poses = Vec::new();
    let mut travelled = 0.0f32;
    let mut next = 0.0f32;
    for w in corners.windows(2) {
        let (a, b) = (w[0], w[1]);
        let length = a.distance(b);
        if length <= 0.0 {
            continue;
        }
        let direction = (b - a) / length;
        let yaw = direction.y.atan2(direction.x);
        while next <= travelled + length && next <= limit {
            let p = a + direction * (next - travelled);
            poses.push(SurveyPose {
                position_in_world: p.extend(z),
                yaw_rad: yaw,
                t_ns: (f64::from(next / speed_mps) * 1e9) as u64,
            });
            next += spacing_m;
        }
        travelled += length;
    }
    poses
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_surveys_match_the_papers_lengths() {
        let city = World::generate(WorldKind::PolyCity, 0).expect("city");
        let forest = World::generate(WorldKind::Forest, 0).expect("forest");
        let (lc, lf) = (
            path_length(&survey_lines(&city)),
            path_length(&survey_lines(&forest)),
        );
        assert!((lc - 1604.0).abs() < 20.0, "{lc}");
        assert!((lf - 517.0).abs() < 20.0, "{lf}");
        let poses = sample_survey(&forest, &survey_lines(&forest), 2.0, 40.0, 4.0, 1.0);
        assert_eq!(poses.len(), (lf / 2.0) as usize + 1);
        for w in poses.windows(2) {
            let d = w[0].position_in_world.distance(w[1].position_in_world);
            assert!(d <= 2.0 + 1e-3, "{d}");
            assert!(w[1].t_ns > w[0].t_ns);
        }
        let part = sample_survey(&forest, &survey_lines(&forest), 2.0, 40.0, 4.0, 0.1);
        assert!(part.len() < poses.len() / 5);
    }
}
