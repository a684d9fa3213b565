//! Device, queue and pipelines: everything that is fixed once an adapter is chosen.

use std::borrow::Cow;

use crate::KernelError;
use crate::shader_source;

/// A wgpu device with the compiled kernel pipelines.
#[derive(Debug)]
pub struct Gpu {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    pub(crate) limits: wgpu::Limits,
    adapter_name: String,
    software: bool,
    pub(crate) p: Pipelines,
}

/// Bind group layouts (one per shader module) and the compute pipelines.
#[derive(Debug)]
pub(crate) struct Pipelines {
    pub backproject_layout: wgpu::BindGroupLayout,
    pub fuse_layout: wgpu::BindGroupLayout,
    pub ema_layout: wgpu::BindGroupLayout,
    pub relevancy_layout: wgpu::BindGroupLayout,
    pub backproject: wgpu::ComputePipeline,
    pub clear_cells: wgpu::ComputePipeline,
    pub count_pairs: wgpu::ComputePipeline,
    pub scan_cells: wgpu::ComputePipeline,
    pub scatter_pairs: wgpu::ComputePipeline,
    pub mean_cells: wgpu::ComputePipeline,
    pub ema_f32: wgpu::ComputePipeline,
    pub ema_f16: wgpu::ComputePipeline,
    pub relevancy: wgpu::ComputePipeline,
}

#[derive(Clone, Copy)]
enum Slot {
    Uniform,
    Read,
    ReadWrite,
}

impl Gpu {
    /// The first adapter wgpu offers (`WGPU_BACKEND` selects backends), or
    /// `Ok(None)` when there is none. Errors only if an adapter exists but the
    /// device or the pipelines cannot be created.
    pub fn new() -> Result<Option<Gpu>, KernelError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
        let instance = wgpu::Instance::new(desc);
        let options = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        };
        let Ok(adapter) = pollster::block_on(instance.request_adapter(&options)) else {
            return Ok(None);
        };
        let info = adapter.get_info();
        // Ask for what the adapter has: full-map relevancy wants big storage bindings.
        let limits = adapter.limits();
        let device_desc = wgpu::DeviceDescriptor {
            label: Some("halo-kernels"),
            required_limits: limits.clone(),
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&device_desc))
            .map_err(|e| KernelError::Gpu(format!("request_device on {}: {e}", info.name)))?;
        // Errors inside a call are caught by error scopes; anything else is logged, not a panic.
        device.on_uncaptured_error(std::sync::Arc::new(|e: wgpu::Error| {
            tracing::error!("uncaptured wgpu error: {e}");
        }));
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let p = Pipelines::new(&device)?;
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(KernelError::Gpu(format!("pipeline creation: {e}")));
        }
        Ok(Some(Gpu {
            device,
            queue,
            limits,
            adapter_name: format!("{} ({:?})", info.name, info.backend),
            software: info.device_type == wgpu::DeviceType::Cpu,
            p,
        }))
    }

    /// Adapter name and backend, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan)".
    pub fn adapter_name(&self) -> &str {
        &self.adapter_name
    }

    /// True for a CPU implementation of the API (lavapipe): correct, but slower than the
    /// CPU twins, so `Backend::Auto` does not pick it.
    pub fn is_software(&self) -> bool {
        self.software
    }

    /// Runs `f` inside a validation + out-of-memory error scope, turning a
    /// captured error into [`KernelError::Gpu`].
    pub(crate) fn scoped<T>(
        &self,
        what: &str,
        f: impl FnOnce() -> Result<T, KernelError>,
    ) -> Result<T, KernelError> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = f();
        let validation = pollster::block_on(validation.pop());
        let oom = pollster::block_on(oom.pop());
        if let Some(e) = validation.or(oom) {
            return Err(KernelError::Gpu(format!("{what}: {e}")));
        }
        result
    }
}

impl Pipelines {
    fn new(device: &wgpu::Device) -> Result<Self, KernelError> {
        use Slot::{Read as R, ReadWrite as W, Uniform as U};
        let backproject_layout = layout(device, "backproject", &[U, R, W, W]);
        let fuse_layout = layout(device, "grid_fuse", &[U, R, W, R, W, W, W, W, W]);
        let ema_layout = layout(device, "ema_update", &[U, R, R, R, W, W]);
        let relevancy_layout = layout(device, "relevancy", &[U, R, R, R, W]);

        let backproject_module = module(device, "backproject")?;
        let fuse_module = module(device, "grid_fuse")?;
        let ema_module = module(device, "ema_update")?;
        let relevancy_module = module(device, "relevancy")?;
        let pipe = |m: &wgpu::ShaderModule, l: &wgpu::BindGroupLayout, entry: &str| {
            pipeline(device, m, l, entry)
        };
        Ok(Self {
            backproject: pipe(&backproject_module, &backproject_layout, "main"),
            clear_cells: pipe(&fuse_module, &fuse_layout, "clear_cells"),
            count_pairs: pipe(&fuse_module, &fuse_layout, "count_pairs"),
            scan_cells: pipe(&fuse_module, &fuse_layout, "scan_cells"),
            scatter_pairs: pipe(&fuse_module, &fuse_layout, "scatter_pairs"),
            mean_cells: pipe(&fuse_module, &fuse_layout, "mean_cells"),
            ema_f32: pipe(&ema_module, &ema_layout, "ema_f32"),
            ema_f16: pipe(&ema_module, &ema_layout, "ema_f16"),
            relevancy: pipe(&relevancy_module, &relevancy_layout, "relevancy"),
            backproject_layout,
            fuse_layout,
            ema_layout,
            relevancy_layout,
        })
    }
}

fn layout(device: &wgpu::Device, label: &str, slots: &[Slot]) -> wgpu::BindGroupLayout {
    let entries: Vec<wgpu::BindGroupLayoutEntry> = slots
        .iter()
        .enumerate()
        .map(|(i, slot)| wgpu::BindGroupLayoutEntry {
            binding: i as u32,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: match slot {
                    Slot::Uniform => wgpu::BufferBindingType::Uniform,
                    Slot::Read => wgpu::BufferBindingType::Storage { read_only: true },
                    Slot::ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .collect();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &entries,
    })
}

fn module(device: &wgpu::Device, stem: &str) -> Result<wgpu::ShaderModule, KernelError> {
    let source = shader_source::shader(stem).map_err(KernelError::Gpu)?;
    Ok(device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(stem),
        source: wgpu::ShaderSource::Wgsl(Cow::Owned(source)),
    }))
}

fn pipeline(
    device: &wgpu::Device,
    module: &wgpu::ShaderModule,
    layout: &wgpu::BindGroupLayout,
    entry: &str,
) -> wgpu::ComputePipeline {
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(entry),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: Some(&pipeline_layout),
        module,
        entry_point: Some(entry),
        compilation_options: Default::default(),
        cache: None,
    })
}
