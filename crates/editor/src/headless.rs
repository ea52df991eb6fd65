//! Offscreen rendering without a window (`troupe render`): a wgpu device of its own (any adapter:
//! a GPU, or mesa's lavapipe on a machine without one), the editor's 3D view drawn once and written
//! to a PNG.

use std::path::Path;

use motion_core::MotionError;

use crate::render3d::{OrbitCamera, Renderer3d};
use crate::state::EditorState;
use crate::view::SceneView;

/// A wgpu device for offscreen work.
pub struct Gpu {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What the adapter says it is (name and backend).
    pub adapter: String,
}

impl Gpu {
    /// Waits until the device has finished all submitted work (to time the GPU's own drawing).
    pub fn wait_idle(&self) {
        let _ = self.device.poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: None,
        });
    }
}

/// Opens the first adapter wgpu finds (Vulkan, GL, Metal, DX12; software ones included).
pub fn gpu() -> Result<Gpu, MotionError> {
    let options = wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::default(),
        force_fallback_adapter: false,
        compatible_surface: None,
        ..wgpu::RequestAdapterOptions::default()
    };
    // One backend first, so that every run draws on the same one (with both a GL and a Vulkan software
    // adapter the choice otherwise varied from run to run): GL, whose set-up here prints nothing, where
    // mesa's Vulkan driver prints "XDG_RUNTIME_DIR is invalid" on stderr when that variable is unset.
    // Vulkan (lavapipe) when there is no GL adapter; `WGPU_BACKEND` still chooses when it is set.
    let first = std::env::var_os("WGPU_BACKEND")
        .is_none()
        .then(|| {
            let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
            descriptor.backends = wgpu::Backends::GL;
            let instance = wgpu::Instance::new(descriptor);
            pollster::block_on(instance.request_adapter(&options)).ok()
        })
        .flatten();
    let adapter = if let Some(adapter) = first {
        Ok(adapter)
    } else {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        pollster::block_on(instance.request_adapter(&options))
    }
    .map_err(|e| {
        MotionError::invalid(format!(
            "no graphics adapter ({e}); install a Vulkan or GL driver (mesa-vulkan-drivers gives a software one)"
        ))
    })?;
    let info = adapter.get_info();
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("troupe"),
        required_limits:
            wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter.limits()),
        ..wgpu::DeviceDescriptor::default()
    }))
    .map_err(|e| MotionError::invalid(format!("the graphics device would not open: {e}")))?;
    Ok(Gpu {
        device,
        queue,
        adapter: format!("{} ({:?})", info.name, info.backend),
    })
}

/// Renders `state` at its playhead seen by `camera` (or framing everything) to RGBA8 pixels.
pub fn render_rgba(
    gpu: &Gpu,
    state: &EditorState,
    camera: Option<OrbitCamera>,
    size: [u32; 2],
) -> Result<(u32, u32, Vec<u8>), MotionError> {
    let view = SceneView::new(state);
    let camera = camera.unwrap_or_else(|| {
        let mut c = OrbitCamera::default();
        let (min, max) = SceneView::bounds(state);
        c.frame_box(min, max);
        c
    });
    let mut renderer = Renderer3d::new(&gpu.device, &view.meshes);
    let frame = view.frame(
        state,
        &camera,
        size[0] as f32 / size[1].max(1) as f32,
        &crate::view::Overlay::default(),
    );
    renderer.render(&gpu.device, &gpu.queue, size, &frame);
    renderer
        .read_back(&gpu.device, &gpu.queue)
        .ok_or_else(|| MotionError::invalid("the rendered image could not be read back"))
}

/// Encodes RGBA8 pixels as a PNG.
pub fn png_bytes(width: u32, height: u32, rgba: &[u8]) -> Result<Vec<u8>, MotionError> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder
            .write_header()
            .map_err(|e| MotionError::invalid(format!("PNG: {e}")))?;
        writer
            .write_image_data(rgba)
            .map_err(|e| MotionError::invalid(format!("PNG: {e}")))?;
    }
    Ok(out)
}

/// Renders and writes a PNG atomically.
pub fn render_png(
    state: &EditorState,
    camera: Option<OrbitCamera>,
    size: [u32; 2],
    out: &Path,
) -> Result<String, MotionError> {
    let gpu = gpu()?;
    let (w, h, rgba) = render_rgba(&gpu, state, camera, size)?;
    let png = png_bytes(w, h, &rgba)?;
    motion_core::io::write_atomic(out, &png)?;
    Ok(gpu.adapter)
}
