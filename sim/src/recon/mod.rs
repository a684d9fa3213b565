//! `halo recon`: the paper's reconstruction experiment (Table I). A boustrophedon survey is
//! flown over a world with a frame every 2 m; the learned-geometry pipeline
//! ([`halo_tasks::geometry::Reconstructor`] over the F3DR `geometry.model` selects: the
//! simulated one by default, or an ONNX export through tract) maps it incrementally;
//! the result is aligned to the truth and scored (see [`metrics`]).

pub mod metrics;
mod output;
pub mod survey;
pub mod table;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::Vec2;
use halo_tasks::geometry::{GeometryFrame, GeometryReport, Reconstructor};
use halo_tasks::perception::{PatchFeatures, TextEncoder, place_descriptor};
use nalgebra::Point3;
use serde::Serialize;

use crate::camera::{NadirCamera, world_from_body};
use crate::config::SimSetup;
use crate::conversions::{isometry, vector};
use crate::f3dr::f3dr_model;
use crate::gps::GpsSensor;
use crate::image_encoder::SimImageEncoder;
use crate::imu::Imu;
use crate::world::World;
use crate::{Frame, Intrinsics, SimError};

pub use metrics::ReconScores;
pub use survey::SurveyPattern;

/// Which parts of the pipeline run (the ablations of Table I).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct ReconVariant {
    pub gps: bool,
    pub icp: bool,
    /// `false`: chain the per-batch alignments, no pose graph.
    pub pose_graph: bool,
}

impl ReconVariant {
    pub const FULL: Self = Self {
        gps: true,
        icp: true,
        pose_graph: true,
    };

    pub fn label(&self) -> &'static str {
        match (self.gps, self.icp, self.pose_graph) {
            (true, true, true) => "full",
            (false, true, true) => "no GPS",
            (true, false, true) => "no ICP",
            (false, false, true) => "no GPS, no ICP",
            (_, _, false) => "naive chain",
        }
    }
}

#[derive(Clone)]
pub struct ReconOptions {
    pub variant: ReconVariant,
    pub pattern: SurveyPattern,
    /// `false` turns loop closure off (`geometry.loop_closure.enabled`).
    pub loops: bool,
    /// For the simulated image encoder, whose pooled features are the frames' place
    /// descriptors; `None`: loop candidates by position alone.
    pub text: Option<Arc<dyn TextEncoder>>,
    /// Fly only this fraction of the survey (1 = all of it; tests fly less).
    pub fraction: f32,
    /// Where PLY, PNG and `recon.json` go; `None` writes nothing.
    pub out_dir: Option<PathBuf>,
}

impl std::fmt::Debug for ReconOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReconOptions")
            .field("variant", &self.variant)
            .field("pattern", &self.pattern)
            .field("loops", &self.loops)
            .field("descriptors", &self.text.is_some())
            .field("fraction", &self.fraction)
            .field("out_dir", &self.out_dir)
            .finish()
    }
}

/// What one reconstruction run measured.
#[derive(Debug, Clone, Serialize)]
pub struct ReconResult {
    pub world: String,
    pub seed: u64,
    pub variant: ReconVariant,
    pub label: &'static str,
    pub pattern: SurveyPattern,
    pub survey_length_m: f32,
    pub frames: usize,
    pub scores: ReconScores,
    pub geometry: GeometryReport,
}

/// Flies the survey, reconstructs it and scores it against the truth.
pub fn run_recon(setup: &SimSetup, options: &ReconOptions) -> Result<ReconResult, SimError> {
    let mut setup = setup.clone();
    let g = &mut setup.halo.geometry;
    g.use_gps = options.variant.gps;
    g.icp.enabled = options.variant.icp;
    g.use_pose_graph = options.variant.pose_graph;
    g.loop_closure.enabled &= options.loops;
    let world = World::from_config(&setup.sim)?;
    let seed = setup.sim.seed;
    let config = &setup.halo;
    let corners = options.pattern.corners(&world);
    let poses = survey::sample_survey(
        &world,
        &corners,
        config.mapping.min_motion_m as f32,
        config.vehicle.altitude_m as f32,
        config.vehicle.max_speed_mps as f32,
        options.fraction,
    );
    let camera = NadirCamera::new(&config.camera)?;
    let (model, store) = f3dr_model(&setup, camera.intrinsics)?;
    let mut recon = Reconstructor::new(&config.geometry, model)?;
    let mut gps = GpsSensor::new(&setup.sim.gps, seed ^ 0x6770_7300)?;
    let mut imu = Imu::new(&setup.sim.imu, seed ^ 0x1307);
    let mut encoder = options
        .text
        .as_ref()
        .map(|text| {
            SimImageEncoder::new(
                &world,
                text.as_ref(),
                &config.perception,
                &setup.sim.image_encoder,
                seed,
            )
        })
        .transpose()?;
    let mut features = PatchFeatures::default();
    let stride = config.geometry.cloud_stride_px.max(1);
    let (mut truth, mut truth_colors) = (Vec::new(), Vec::new());
    let mut truth_centres = Vec::with_capacity(poses.len());
    for pose in &poses {
        let attitude = crate::camera::level_attitude(pose.yaw_rad);
        let body = world_from_body(pose.position_in_world, attitude);
        let world_from_camera = camera.world_from_camera(&body);
        let mut frame = camera.new_frame();
        camera.render(&world, &world_from_camera, pose.t_ns, &mut frame)?;
        sample_truth(
            &frame,
            &camera.intrinsics,
            stride,
            &mut truth,
            &mut truth_colors,
        );
        truth_centres.push((
            pose.t_ns,
            vector(glam::Vec3::from(world_from_camera.translation).as_dvec3()),
        ));
        let fix = gps.measure(pose.t_ns, pose.position_in_world.as_dvec3());
        let measured_attitude = imu.measure(pose.t_ns, attitude).world_from_body;
        let hint_position = fix.map_or(pose.position_in_world.as_dvec3(), |f| f.position_in_world);
        let hint =
            camera.world_from_camera(&world_from_body(hint_position.as_vec3(), measured_attitude));
        let rgb = Arc::new(frame.rgb.as_flattened().to_vec());
        let descriptor = match &mut encoder {
            Some(encoder) => {
                encoder.encode(&frame, &mut features)?;
                place_descriptor(&features)
            }
            None => None,
        };
        let geometry_frame = GeometryFrame {
            descriptor,
            stamp_ns: pose.t_ns,
            width: frame.width,
            height: frame.height,
            rgb,
            gps_in_world: fix.map(|f| vector(f.position_in_world)),
        };
        if let Some(store) = &store {
            store.remember(Arc::new(frame));
        }
        recon.push(geometry_frame, isometry(&hint))?;
    }
    recon.close_pending_loops()?;
    let (cloud, colors) = recon.world_cloud()?;
    let estimated = recon.camera_poses()?;
    let (mut from, mut to) = (Vec::new(), Vec::new());
    for (stamp, world_from_camera) in &estimated {
        if let Some((_, c)) = truth_centres.iter().find(|(s, _)| s == stamp) {
            from.push(world_from_camera.translation.vector);
            to.push(*c);
        }
    }
    if std::env::var_os("HALO_RECON_DEBUG").is_some() {
        for (i, (e, t)) in from.iter().zip(&to).enumerate().step_by(8) {
            eprintln!(
                "frame {i}: error {:?}",
                (e - t).map(|v| (v * 100.0).round() / 100.0)
            );
        }
    }
    let (scores, aligned) = metrics::score(&cloud, &from, &truth, &to)?;
    if let Some(dir) = &options.out_dir {
        write_outputs(dir, &truth, &truth_colors, &aligned, &colors)?;
    }
    let result = ReconResult {
        world: setup.sim.world.clone(),
        seed,
        variant: options.variant,
        label: options.variant.label(),
        pattern: options.pattern,
        survey_length_m: survey::path_length(&corners) * options.fraction.clamp(0.0, 1.0),
        frames: poses.len(),
        scores,
        geometry: recon.report(),
    };
    if let Some(dir) = &options.out_dir {
        crate::export::write_json(&dir.join("recon.json"), &result)?;
    }
    Ok(result)
}

fn write_outputs(
    dir: &Path,
    truth: &[Point3<f64>],
    truth_colors: &[[u8; 3]],
    aligned: &[Point3<f64>],
    colors: &[[u8; 3]],
) -> Result<(), SimError> {
    std::fs::create_dir_all(dir).map_err(|source| SimError::Io {
        path: dir.to_owned(),
        source,
    })?;
    output::write_ply(&dir.join("reconstruction.ply"), aligned, colors)?;
    output::write_ply(&dir.join("truth.ply"), truth, truth_colors)?;
    let index = halo_tasks::geometry::cloud::CloudIndex::build(truth)
        .map_err(|e| SimError::Recon(e.to_string()))?;
    let errors: Vec<f64> = aligned.iter().map(|p| index.nearest(p).1.sqrt()).collect();
    let clouds = output::TopDownClouds {
        truth,
        truth_colors,
        estimate: aligned,
        estimate_colors: colors,
        estimate_error_m: &errors,
    };
    output::write_topdown(&dir.join("topdown.png"), &clouds, 0.5, 5.0)
}

/// The truth's points at the same pixel stride as the reconstruction's.
fn sample_truth(
    frame: &Frame,
    intrinsics: &Intrinsics,
    stride: u32,
    points: &mut Vec<Point3<f64>>,
    colors: &mut Vec<[u8; 3]>,
) {
    let world_from_camera = isometry(&frame.world_from_camera);
    let (w, h) = (frame.width, frame.height);
    for v in (stride / 2..h).step_by(stride as usize) {
        for u in (stride / 2..w).step_by(stride as usize) {
            let i = (v * w + u) as usize;
            let d = frame.depth_m[i];
            if d.is_finite() && d > 0.0 {
                let p = intrinsics.back_project(Vec2::new(u as f32, v as f32), d);
                let p = Point3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z));
                points.push(world_from_camera * p);
                colors.push(frame.rgb[i]);
            }
        }
    }
}
