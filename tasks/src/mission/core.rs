//! The onboard loop's shared core: the map, its relevancy and frontiers, and the planner over
//! them. `halo sim` (simulated sensors) and `halo fly` (a real or replayed camera) feed the
//! same core, so what is tested in simulation is what flies.

use halo_kernels::{Capacity, CellBox, DepthFrame, FeatureMap, GridGeometry, Kernels};

use super::cost::Work;
use crate::Error;
use crate::config::HaloConfig;
use crate::mapping::{FrontierMap, FrontierParams, RelevancyGrid, SemanticMap};
use crate::perception::{PatchFeatures, TextEncoder};
use crate::planning::{LocalPlan, Planner, PlannerInput, planner_by_name};

/// Where the vehicle is, as the planner needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleView {
    pub position_m: [f32; 2],
    pub route_done: bool,
}

pub struct MapCore {
    pub kernels: Kernels,
    pub map: SemanticMap,
    pub relevancy: RelevancyGrid,
    pub frontiers: FrontierMap,
    pub planner: Box<dyn Planner>,
    /// Boxes fused since frontiers / relevancy last ran.
    pub pending_frontier_box: CellBox,
    pub pending_relevance_box: CellBox,
    /// A new task's embedding, until the relevance task has rescored the whole map with it.
    pending_task: Option<Vec<f32>>,
    pub frames_fused: u64,
    /// What the calls since the last `take_work` did, for the cost model.
    work: Work,
    search_inflate_cells: u32,
}

impl std::fmt::Debug for MapCore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MapCore")
            .field("planner", &self.planner.name())
            .field("frames_fused", &self.frames_fused)
            .finish_non_exhaustive()
    }
}

impl MapCore {
    /// The map over `grid`, its kernels sized for frames of `pixels` pixels, and the
    /// config's planner.
    pub fn for_grid(
        config: &HaloConfig,
        grid: GridGeometry,
        pixels: usize,
        text: &dyn TextEncoder,
    ) -> Result<Self, Error> {
        let capacity = Capacity {
            pixels,
            patches: (pixels / (config.perception.patch_px as usize).pow(2)).max(1),
            dim: text.dim(),
            grid_cells: grid.cell_count(),
            touched: 8192,
        };
        let kernels = Kernels::new(config.mapping.backend.backend(), capacity)?;
        let map = SemanticMap::new(
            grid,
            config.mapping.tile_cells,
            text.dim(),
            config.mapping.feature_storage,
            config.mapping.ema_alpha as f32,
            config.mapping.max_feature_mib as usize * 1024 * 1024,
        );
        Self::new(config, kernels, map, planner_by_name(config)?, text)
    }

    /// Where the map kernels run, for run reports: `cpu` or `gpu (ADAPTER)`.
    pub fn kernel_backend(&self) -> String {
        self.kernels
            .adapter_name()
            .map_or("cpu".to_owned(), |a| format!("gpu ({a})"))
    }

    /// The relevancy grid is calibrated with the config's negatives, embedded by `text`.
    pub fn new(
        config: &HaloConfig,
        kernels: Kernels,
        map: SemanticMap,
        planner: Box<dyn Planner>,
        text: &dyn TextEncoder,
    ) -> Result<Self, Error> {
        let negatives: Vec<&str> = config
            .perception
            .relevancy
            .negatives
            .iter()
            .map(String::as_str)
            .collect();
        let negatives = text.embed_all(&negatives)?.concat();
        let relevancy = RelevancyGrid::new(
            &map,
            negatives,
            config.perception.relevancy.temperature as f32,
        );
        let f = &config.mapping.frontier;
        let params = FrontierParams {
            min_cluster_cells: f.min_cluster_cells as usize,
            split_radius_m: f.split_radius_m as f32,
            search_inflate_cells: f.search_inflate_cells,
            clear_radius_m: f.clear_radius_m as f32,
        };
        let g = *map.geometry();
        let frontiers = FrontierMap::new(params, [g.origin_x, g.origin_y], g.cell_size);
        Ok(Self {
            kernels,
            map,
            relevancy,
            frontiers,
            planner,
            pending_frontier_box: CellBox::EMPTY,
            pending_relevance_box: CellBox::EMPTY,
            pending_task: None,
            frames_fused: 0,
            work: Work::default(),
            search_inflate_cells: f.search_inflate_cells,
        })
    }

    /// A new task: the planner starts over, and the next relevance job rescores the whole
    /// map with the task's embedding (one long job, charged to that task); until then the
    /// planners wait, since the relevancy still scores the old task.
    pub fn set_task(&mut self, embedding: Vec<f32>) -> Result<(), Error> {
        self.pending_task = Some(embedding);
        self.planner.reset();
        Ok(())
    }

    /// True while a new task waits for its rescore: the relevance task must run.
    pub fn rescore_pending(&self) -> bool {
        self.pending_task.is_some()
    }

    /// What the calls since the last take did; the counters start again from zero.
    pub fn take_work(&mut self) -> Work {
        std::mem::take(&mut self.work)
    }

    /// What the calls since the last `take_work` did so far.
    pub fn work(&self) -> Work {
        self.work
    }

    /// Work a job did outside the core (a frame taken, network frames), charged with it.
    pub fn add_work(&mut self, work: &Work) {
        self.work.add(work);
    }

    /// One frame's metric depth and patch features into the map.
    pub fn fuse(&mut self, depth: &DepthFrame<'_>, f: &PatchFeatures) -> Result<(), Error> {
        let features = FeatureMap {
            data: &f.data,
            patches_x: f.cols as u32,
            patches_y: f.rows as u32,
            dim: f.dim as u32,
            patch_w: f.patch_w_px,
            patch_h: f.patch_h_px,
        };
        let update = self.map.fuse(&mut self.kernels, depth, &features)?;
        self.frames_fused += 1;
        let mut cells = box_cells(&update.update_box);
        if self.planner.wants_views() {
            let view = self.map.last_frame_view(&depth.intrinsics, &features);
            cells += view.cells.len() as f64;
            self.planner.observe(view);
        }
        self.work.add(&Work {
            items: 1.0,
            pixels: f64::from(depth.width) * f64::from(depth.height),
            cells,
            ..Work::default()
        });
        self.pending_frontier_box.merge(&update.update_box);
        self.pending_relevance_box.merge(&update.update_box);
        Ok(())
    }

    /// Re-detects frontiers inside what changed, then drops those under the vehicle.
    pub fn update_frontiers(&mut self, vehicle_m: [f32; 2]) {
        let update_box = std::mem::take(&mut self.pending_frontier_box);
        if !update_box.is_empty() {
            let k = f64::from(2 * self.search_inflate_cells);
            let (w, h) = box_dims(&update_box);
            self.work.cells += (w + k) * (h + k);
            self.frontiers.update(&self.map, update_box);
        }
        self.frontiers.clear_near(vehicle_m);
    }

    /// Rescores what changed; the highest relevancy in it (`None`: nothing changed), which
    /// relevancy termination looks at.
    pub fn update_relevance(&mut self) -> Result<Option<f32>, Error> {
        if let Some(embedding) = self.pending_task.take() {
            let rescored = self
                .relevancy
                .set_task(&mut self.kernels, &self.map, embedding)?;
            self.work.cells += rescored as f64;
            // Everything was rescored; what the box held is in that.
            self.pending_relevance_box = CellBox::EMPTY;
            return Ok(None);
        }
        let region = std::mem::take(&mut self.pending_relevance_box);
        if region.is_empty() {
            return Ok(None);
        }
        let rescored = self
            .relevancy
            .update(&mut self.kernels, &self.map, &region)?;
        self.work.cells += rescored as f64;
        let mut max_in_view = 0.0f32;
        for iy in region.min_y..=region.max_y {
            for ix in region.min_x..=region.max_x {
                max_in_view = max_in_view.max(self.relevancy.at(ix, iy));
            }
        }
        Ok(Some(max_in_view))
    }

    /// The global planner's region choice; nothing while the map is empty.
    pub fn plan_global(&mut self, vehicle: VehicleView) -> Result<(), Error> {
        if self.map.known_cells() == 0 || self.pending_task.is_some() {
            return Ok(());
        }
        self.work.cells += self.map.known_cells() as f64;
        let input = planner_input(&self.map, &self.relevancy, &self.frontiers, vehicle);
        self.planner.plan_global(&input)
    }

    /// The local planner's route; `None` while the map is empty.
    pub fn plan_local(&mut self, vehicle: VehicleView) -> Result<Option<LocalPlan>, Error> {
        if self.map.known_cells() == 0 || self.pending_task.is_some() {
            return Ok(None);
        }
        self.work.nodes += self.frontiers.clusters().len() as f64;
        let input = planner_input(&self.map, &self.relevancy, &self.frontiers, vehicle);
        self.planner.plan_local(&input).map(Some)
    }
}

/// What the planner sees, borrowed field by field so the planner itself stays mutable.
fn planner_input<'a>(
    map: &'a SemanticMap,
    relevancy: &'a RelevancyGrid,
    frontiers: &'a FrontierMap,
    vehicle: VehicleView,
) -> PlannerInput<'a> {
    PlannerInput {
        map,
        relevancy,
        frontiers: frontiers.clusters(),
        vehicle_m: vehicle.position_m,
        route_done: vehicle.route_done,
    }
}

fn box_dims(b: &CellBox) -> (f64, f64) {
    if b.is_empty() {
        return (0.0, 0.0);
    }
    (
        f64::from(b.max_x - b.min_x + 1),
        f64::from(b.max_y - b.min_y + 1),
    )
}

fn box_cells(b: &CellBox) -> f64 {
    let (w, h) = box_dims(b);
    w * h
}
