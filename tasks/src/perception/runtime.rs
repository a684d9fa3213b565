//! Where a tract model runs: the CPU, or CUDA (feature `cuda`, tract-cuda built for CUDA 12.6
//! as on JetPack 6). Without a usable driver the model falls back to the CPU, with the reason
//! logged, so one binary and one config serve the Orin and a laptop.

use tract_onnx::prelude::*;

use crate::config::Accelerator;

/// A model ready to run, and the runtime that took it ("cpu" or "cuda").
pub(crate) struct PreparedModel {
    pub plan: Box<dyn Runnable>,
    pub runtime: &'static str,
}

/// Optimises `model` for the runtime `accelerator` asks for.
pub(crate) fn prepare(
    model: TypedModel,
    accelerator: Accelerator,
    name: &str,
) -> TractResult<PreparedModel> {
    if accelerator == Accelerator::Cuda {
        match cuda(model.clone()) {
            Ok(plan) => {
                tracing::info!("{name}: running on CUDA");
                return Ok(PreparedModel {
                    plan,
                    runtime: "cuda",
                });
            }
            Err(e) => tracing::warn!("{name}: CUDA unavailable ({e:#}), running on the CPU"),
        }
    }
    let plan = model.into_optimized()?.into_runnable()?;
    Ok(PreparedModel {
        plan: Box::new(plan),
        runtime: "cpu",
    })
}

#[cfg(feature = "cuda")]
fn cuda(model: TypedModel) -> TractResult<Box<dyn Runnable>> {
    // Linking tract-cuda registers its runtime under the name "cuda".
    use tract_cuda as _;
    let runtime = runtime_for_name("cuda")?
        .ok_or_else(|| TractError::msg("tract-cuda registered no runtime"))?;
    runtime.check()?;
    runtime.prepare(model)
}

#[cfg(not(feature = "cuda"))]
fn cuda(_: TypedModel) -> TractResult<Box<dyn Runnable>> {
    Err(TractError::msg("halo was built without the `cuda` feature"))
}
