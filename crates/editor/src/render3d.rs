//! The 3D view: skinned characters, props, the ground grid and motion paths, drawn with wgpu into an
//! offscreen colour + depth target (STYLE.md §10: pipelines and buffers built once, per frame only
//! uniforms, joint matrices and line vertices are uploaded).
//!
//! The same [`Renderer3d`] draws the editor's viewport (its target shown as an egui texture) and the
//! headless `troupe render` (its target read back to a PNG), so what the tests check is what a person
//! sees.
//!
//! Skinning is linear-blend on the GPU: every vertex carries four joints and weights, and each
//! character's joint matrices (`world_j · inverse_bind_j`, from motion-core's forward kinematics) sit in a
//! uniform block bound at a dynamic offset — uniform rather than storage buffers, so the GL backend (no
//! storage buffers in the vertex stage) draws the same thing.

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};
use motion_core::io::gltf::SkinnedMesh;

/// Joints per skinning block (a 16 KiB uniform block: a colour row and 255 matrices).
pub const MAX_JOINTS: usize = 255;
const BLOCK_BYTES: u64 = 16 * 4 + MAX_JOINTS as u64 * 64;

/// Colour target format (sRGB, so PNGs read back as they look).
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// Depth and stencil (the stencil lets overlapping ground shadows darken once).
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth24PlusStencil8;
/// Samples per pixel (4× MSAA, which every WebGPU device supports for these formats).
pub const SAMPLES: u32 = 4;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct MeshVertex {
    position: [f32; 3],
    normal: [f32; 3],
    joints: [u16; 4],
    weights: [f32; 4],
}

/// A line vertex: world position and linear RGBA colour.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable, PartialEq)]
pub struct LineVertex {
    /// World position.
    pub position: [f32; 3],
    /// Colour (linear RGBA; alpha blends).
    pub color: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CameraUniform {
    view_proj: [[f32; 4]; 4],
    light: [f32; 4],
}

/// One mesh to draw per frame: which uploaded mesh, its colour and its skinning matrices.
#[derive(Clone, Debug)]
pub struct DrawMesh {
    /// Index of the mesh given to [`Renderer3d::new`].
    pub mesh: usize,
    /// Linear RGB colour.
    pub color: [f32; 3],
    /// Skinning matrix of every joint the mesh uses (`world · inverse_bind`), at most [`MAX_JOINTS`].
    pub joints: Vec<Mat4>,
    /// Opacity: 1 draws a solid mesh; below 1 a ghost (onion skin), blended over the scene.
    pub alpha: f32,
    /// Whether the mesh casts a shadow on the ground (characters and props; not the ground itself).
    pub shadow: bool,
}

/// What one frame shows.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    /// Projection times view.
    pub view_proj: Mat4,
    /// Meshes.
    pub meshes: Vec<DrawMesh>,
    /// Line segments (pairs of vertices).
    pub lines: Vec<LineVertex>,
    /// Layers of line segments that change less often than every frame (the original paths, the
    /// edited paths), each with a key identifying its content: a layer is uploaded again only when
    /// its key changes.
    pub layers: [(u64, std::sync::Arc<Vec<LineVertex>>); 2],
}

/// A line layer on the GPU: buffer, capacity (vertices), and the key and vertex count uploaded last.
type LineLayer = (wgpu::Buffer, u64, Option<(u64, u32)>);

struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
}

struct Target {
    size: [u32; 2],
    /// The resolved, single-sample image (shown by egui, read back).
    color: wgpu::Texture,
    color_view: wgpu::TextureView,
    /// The multisampled colour drawn into.
    msaa_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
}

/// Pipelines, buffers and the offscreen target.
pub struct Renderer3d {
    mesh_pipeline: wgpu::RenderPipeline,
    ghost_pipeline: wgpu::RenderPipeline,
    shadow_pipeline: wgpu::RenderPipeline,
    line_pipeline: wgpu::RenderPipeline,
    camera: wgpu::Buffer,
    camera_group: wgpu::BindGroup,
    skin_layout: wgpu::BindGroupLayout,
    skins: wgpu::Buffer,
    skin_group: wgpu::BindGroup,
    /// Bytes of the skinning buffer.
    skin_capacity: u64,
    lines: wgpu::Buffer,
    line_capacity: u64,
    /// Per line layer: its buffer, capacity (vertices), and the key and vertex count uploaded last.
    layers: Vec<LineLayer>,
    meshes: Vec<GpuMesh>,
    target: Option<Target>,
}

const SHADER: &str = r"
struct Camera { view_proj: mat4x4<f32>, light: vec4<f32> };
@group(0) @binding(0) var<uniform> camera: Camera;
struct Skin { color: vec4<f32>, pad0: vec4<f32>, pad1: vec4<f32>, pad2: vec4<f32>, joints: array<mat4x4<f32>, 255> };
@group(1) @binding(0) var<uniform> skin: Skin;

struct MeshIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) joints: vec4<u32>,
    @location(3) weights: vec4<f32>,
};
struct MeshOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) color: vec4<f32>,
};

@vertex
fn vs_mesh(v: MeshIn) -> MeshOut {
    let m = skin.joints[v.joints.x] * v.weights.x + skin.joints[v.joints.y] * v.weights.y
          + skin.joints[v.joints.z] * v.weights.z + skin.joints[v.joints.w] * v.weights.w;
    var out: MeshOut;
    out.clip = camera.view_proj * (m * vec4<f32>(v.position, 1.0));
    out.normal = (m * vec4<f32>(v.normal, 0.0)).xyz;
    out.color = skin.color;
    return out;
}

@fragment
fn fs_mesh(i: MeshOut) -> @location(0) vec4<f32> {
    let n = normalize(i.normal);
    let l = max(dot(n, normalize(camera.light.xyz)), 0.0);
    let sky = 0.5 + 0.5 * n.y;
    return vec4<f32>(i.color.rgb * (0.22 + 0.25 * sky + 0.65 * l), i.color.a);
}

// The ground shadow: every vertex projected along the light onto the floor (a planar shadow).
@vertex
fn vs_shadow(v: MeshIn) -> @builtin(position) vec4<f32> {
    let m = skin.joints[v.joints.x] * v.weights.x + skin.joints[v.joints.y] * v.weights.y
          + skin.joints[v.joints.z] * v.weights.z + skin.joints[v.joints.w] * v.weights.w;
    let w = (m * vec4<f32>(v.position, 1.0)).xyz;
    let l = normalize(camera.light.xyz);
    var p = w - l * (max(w.y, 0.0) / l.y);
    p.y = 0.003;
    return camera.view_proj * vec4<f32>(p, 1.0);
}

@fragment
fn fs_shadow() -> @location(0) vec4<f32> {
    return vec4<f32>(0.0, 0.0, 0.0, 0.45);
}

struct LineIn { @location(0) position: vec3<f32>, @location(1) color: vec4<f32> };
struct LineOut { @builtin(position) clip: vec4<f32>, @location(0) color: vec4<f32> };

@vertex
fn vs_line(v: LineIn) -> LineOut {
    var out: LineOut;
    out.clip = camera.view_proj * vec4<f32>(v.position, 1.0);
    out.color = v.color;
    return out;
}

@fragment
fn fs_line(i: LineOut) -> @location(0) vec4<f32> {
    return i.color;
}
";

fn mesh_vertices(m: &SkinnedMesh) -> Vec<MeshVertex> {
    (0..m.positions.len())
        .map(|i| MeshVertex {
            position: m.positions[i],
            normal: m.normals[i],
            joints: m.joints[i].map(|j| j.min(MAX_JOINTS as u16 - 1)),
            weights: m.weights[i],
        })
        .collect()
}

pub use motion_core::io::gltf::box_mesh;

impl Renderer3d {
    /// Builds the pipelines and uploads `meshes` (characters' and props' meshes, drawn by index).
    #[must_use]
    pub fn new(device: &wgpu::Device, meshes: &[SkinnedMesh]) -> Self {
        use wgpu::util::DeviceExt;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("troupe 3d"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let uniform_entry = |dynamic: bool, size: u64| wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: dynamic,
                min_binding_size: std::num::NonZeroU64::new(size),
            },
            count: None,
        };
        let camera_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera"),
            entries: &[uniform_entry(
                false,
                std::mem::size_of::<CameraUniform>() as u64,
            )],
        });
        let skin_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("skin"),
            entries: &[uniform_entry(true, BLOCK_BYTES)],
        });
        let camera = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("camera"),
            size: std::mem::size_of::<CameraUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let camera_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("camera"),
            layout: &camera_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: camera.as_entire_binding(),
            }],
        });
        let skin_capacity = 8 * BLOCK_BYTES;
        let (skins, skin_group) = Self::skin_buffer(device, &skin_layout, skin_capacity);
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("troupe 3d"),
            bind_group_layouts: &[Some(&camera_layout), Some(&skin_layout)],
            immediate_size: 0,
        });
        let line_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("lines"),
            bind_group_layouts: &[Some(&camera_layout)],
            immediate_size: 0,
        });
        let depth = |write: bool| wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(write),
            depth_compare: Some(wgpu::CompareFunction::LessEqual),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        };
        let target = |blend: Option<wgpu::BlendState>| {
            [Some(wgpu::ColorTargetState {
                format: COLOR_FORMAT,
                blend,
                write_mask: wgpu::ColorWrites::ALL,
            })]
        };
        let mesh_buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<MeshVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Uint16x4, 3 => Float32x4],
        })];
        let multisample = wgpu::MultisampleState {
            count: SAMPLES,
            ..wgpu::MultisampleState::default()
        };
        let mesh_pipeline_of = |label: &str,
                                vs: &str,
                                fs: &str,
                                depth_stencil: wgpu::DepthStencilState,
                                blend: Option<wgpu::BlendState>,
                                cull: Option<wgpu::Face>| {
            let targets = target(blend);
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    buffers: &mesh_buffers,
                },
                primitive: wgpu::PrimitiveState {
                    cull_mode: cull,
                    ..wgpu::PrimitiveState::default()
                },
                depth_stencil: Some(depth_stencil),
                multisample,
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    targets: &targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh_pipeline = mesh_pipeline_of(
            "skinned meshes",
            "vs_mesh",
            "fs_mesh",
            depth(true),
            None,
            Some(wgpu::Face::Back),
        );
        let ghost_pipeline = mesh_pipeline_of(
            "ghosts",
            "vs_mesh",
            "fs_mesh",
            depth(false),
            Some(wgpu::BlendState::ALPHA_BLENDING),
            Some(wgpu::Face::Back),
        );
        // Shadows: blended once per pixel (the stencil counts), behind what stands on them.
        let once = wgpu::StencilFaceState {
            compare: wgpu::CompareFunction::Equal,
            fail_op: wgpu::StencilOperation::Keep,
            depth_fail_op: wgpu::StencilOperation::Keep,
            pass_op: wgpu::StencilOperation::IncrementClamp,
        };
        let shadow_pipeline = mesh_pipeline_of(
            "shadows",
            "vs_shadow",
            "fs_shadow",
            wgpu::DepthStencilState {
                stencil: wgpu::StencilState {
                    front: once,
                    back: once,
                    read_mask: 0xff,
                    write_mask: 0xff,
                },
                ..depth(false)
            },
            Some(wgpu::BlendState::ALPHA_BLENDING),
            None,
        );
        let line_targets = target(Some(wgpu::BlendState::ALPHA_BLENDING));
        let line_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("lines"),
            layout: Some(&line_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_line"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<LineVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4],
                })],
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::LineList,
                ..wgpu::PrimitiveState::default()
            },
            depth_stencil: Some(depth(false)),
            multisample,
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_line"),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                targets: &line_targets,
            }),
            multiview_mask: None,
            cache: None,
        });
        let gpu_meshes = meshes
            .iter()
            .map(|m| GpuMesh {
                vertices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("mesh vertices"),
                    contents: bytemuck::cast_slice(&mesh_vertices(m)),
                    usage: wgpu::BufferUsages::VERTEX,
                }),
                indices: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("mesh indices"),
                    contents: bytemuck::cast_slice(&m.indices),
                    usage: wgpu::BufferUsages::INDEX,
                }),
                index_count: m.indices.len() as u32,
            })
            .collect();
        let line_capacity = 1 << 14;
        let lines = Self::line_buffer(device, line_capacity);
        let layers = (0..2)
            .map(|_| (Self::line_buffer(device, 1 << 14), 1 << 14, None))
            .collect();
        Self {
            layers,
            mesh_pipeline,
            ghost_pipeline,
            shadow_pipeline,
            line_pipeline,
            camera,
            camera_group,
            skin_layout,
            skins,
            skin_group,
            skin_capacity,
            lines,
            line_capacity,
            meshes: gpu_meshes,
            target: None,
        }
    }

    fn skin_buffer(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        bytes: u64,
    ) -> (wgpu::Buffer, wgpu::BindGroup) {
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("skins"),
            size: bytes,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("skins"),
            layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &buffer,
                    offset: 0,
                    size: std::num::NonZeroU64::new(BLOCK_BYTES),
                }),
            }],
        });
        (buffer, group)
    }

    fn line_buffer(device: &wgpu::Device, vertices: u64) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("lines"),
            size: vertices * std::mem::size_of::<LineVertex>() as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// The colour texture of the last frame (for egui or read-back), once one was drawn.
    #[must_use]
    pub fn color_view(&self) -> Option<&wgpu::TextureView> {
        self.target.as_ref().map(|t| &t.color_view)
    }

    /// Whether the target was (re)created by the last [`Renderer3d::render`] (an egui texture showing it
    /// must be pointed at the new view).
    fn ensure_target(&mut self, device: &wgpu::Device, size: [u32; 2]) -> bool {
        let size = [size[0].max(1), size[1].max(1)];
        if self.target.as_ref().is_some_and(|t| t.size == size) {
            return false;
        }
        let texture = |format, usage, sample_count| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some("troupe 3d target"),
                size: wgpu::Extent3d {
                    width: size[0],
                    height: size[1],
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let color = texture(
            COLOR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
            1,
        );
        let msaa = texture(
            COLOR_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
            SAMPLES,
        );
        let depth = texture(
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
            SAMPLES,
        );
        self.target = Some(Target {
            size,
            msaa_view: msaa.create_view(&wgpu::TextureViewDescriptor::default()),
            color_view: color.create_view(&wgpu::TextureViewDescriptor::default()),
            depth_view: depth.create_view(&wgpu::TextureViewDescriptor::default()),
            color,
        });
        true
    }

    /// Draws `frame` into the offscreen target of `size` pixels; returns whether the target was
    /// recreated.
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        size: [u32; 2],
        frame: &Frame,
    ) -> bool {
        let recreated = self.ensure_target(device, size);
        let camera = CameraUniform {
            view_proj: frame.view_proj.to_cols_array_2d(),
            light: [0.4, 1.0, 0.6, 0.0],
        };
        queue.write_buffer(&self.camera, 0, bytemuck::bytes_of(&camera));
        let drawn: Vec<&DrawMesh> = frame
            .meshes
            .iter()
            .filter(|m| m.mesh < self.meshes.len())
            .collect();
        // Skinning blocks packed: each mesh's colour row and its own joints only, at the next offset
        // the device allows; a binding reads a whole block's size from there, past which the mesh's
        // vertices never look. One upload for all.
        let align = u64::from(device.limits().min_uniform_buffer_offset_alignment).max(16);
        let mut offsets = Vec::with_capacity(drawn.len());
        let mut used = 0u64;
        for m in &drawn {
            offsets.push(used);
            let bytes = 64 + 64 * m.joints.len().min(MAX_JOINTS) as u64;
            used += bytes.div_ceil(align) * align;
        }
        let needed = offsets.last().map_or(BLOCK_BYTES, |o| o + BLOCK_BYTES);
        if needed > self.skin_capacity {
            self.skin_capacity = needed.next_power_of_two();
            let (b, g) = Self::skin_buffer(device, &self.skin_layout, self.skin_capacity);
            self.skins = b;
            self.skin_group = g;
        }
        let mut packed = vec![0.0f32; used as usize / 4];
        for (m, &offset) in drawn.iter().zip(&offsets) {
            let block = &mut packed[offset as usize / 4..];
            block[..3].copy_from_slice(&m.color);
            block[3] = m.alpha.clamp(0.0, 1.0);
            for (j, mat) in m.joints.iter().take(MAX_JOINTS).enumerate() {
                block[16 + 16 * j..32 + 16 * j].copy_from_slice(&mat.to_cols_array());
            }
        }
        if !packed.is_empty() {
            queue.write_buffer(&self.skins, 0, bytemuck::cast_slice(&packed));
        }
        let line_count = frame.lines.len() as u64 & !1;
        if line_count > self.line_capacity {
            self.line_capacity = line_count.next_power_of_two();
            self.lines = Self::line_buffer(device, self.line_capacity);
        }
        if line_count > 0 {
            queue.write_buffer(
                &self.lines,
                0,
                bytemuck::cast_slice(&frame.lines[..line_count as usize]),
            );
        }
        for ((key, lines), (buffer, capacity, uploaded)) in
            frame.layers.iter().zip(&mut self.layers)
        {
            if uploaded.map(|u| u.0) == Some(*key) {
                continue;
            }
            let count = lines.len() as u64 & !1;
            if count > *capacity {
                *capacity = count.next_power_of_two();
                *buffer = Self::line_buffer(device, *capacity);
            }
            if count > 0 {
                queue.write_buffer(buffer, 0, bytemuck::cast_slice(&lines[..count as usize]));
            }
            *uploaded = Some((*key, count as u32));
        }
        let Some(target) = &self.target else {
            return recreated;
        };
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("troupe 3d"),
        });
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("troupe 3d"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &target.msaa_view,
                    depth_slice: None,
                    resolve_target: Some(&target.color_view),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: 0.045,
                            g: 0.05,
                            b: 0.06,
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Discard,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &target.depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(0),
                        store: wgpu::StoreOp::Discard,
                    }),
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            // Solid meshes, then their shadows on the floor, then the lines, then the ghosts.
            let draw = |pass: &mut wgpu::RenderPass<'_>, which: &dyn Fn(&DrawMesh) -> bool| {
                for (i, m) in drawn.iter().enumerate() {
                    if !which(m) {
                        continue;
                    }
                    let mesh = &self.meshes[m.mesh];
                    pass.set_bind_group(1, &self.skin_group, &[offsets[i] as u32]);
                    pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                    pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                    pass.draw_indexed(0..mesh.index_count, 0, 0..1);
                }
            };
            pass.set_bind_group(0, &self.camera_group, &[]);
            pass.set_pipeline(&self.mesh_pipeline);
            draw(&mut pass, &|m| m.alpha >= 1.0);
            pass.set_pipeline(&self.shadow_pipeline);
            pass.set_stencil_reference(0);
            draw(&mut pass, &|m| m.alpha >= 1.0 && m.shadow);
            pass.set_pipeline(&self.line_pipeline);
            pass.set_bind_group(0, &self.camera_group, &[]);
            for (buffer, _, uploaded) in &self.layers {
                if let Some((_, count)) = uploaded
                    && *count > 0
                {
                    pass.set_vertex_buffer(0, buffer.slice(..));
                    pass.draw(0..*count, 0..1);
                }
            }
            if line_count > 0 {
                pass.set_vertex_buffer(0, self.lines.slice(..));
                pass.draw(0..line_count as u32, 0..1);
            }
            pass.set_pipeline(&self.ghost_pipeline);
            pass.set_bind_group(0, &self.camera_group, &[]);
            draw(&mut pass, &|m| m.alpha < 1.0);
        }
        queue.submit([encoder.finish()]);
        recreated
    }

    /// Reads the last frame back as tightly packed RGBA8 rows (sRGB), top row first.
    #[must_use]
    pub fn read_back(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
    ) -> Option<(u32, u32, Vec<u8>)> {
        let target = self.target.as_ref()?;
        let [w, h] = target.size;
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let row = (w * 4).div_ceil(align) * align;
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("read back"),
            size: u64::from(row) * u64::from(h),
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("read back"),
        });
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &target.color,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(row),
                    rows_per_image: Some(h),
                },
            },
            wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: 1,
            },
        );
        queue.submit([encoder.finish()]);
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .ok()?;
        rx.recv().ok()?.ok()?;
        let data = slice.get_mapped_range().ok()?;
        let mut out = Vec::with_capacity((w * h * 4) as usize);
        for y in 0..h as usize {
            let start = y * row as usize;
            out.extend_from_slice(&data[start..start + w as usize * 4]);
        }
        drop(data);
        buffer.unmap();
        Some((w, h, out))
    }
}

/// An orbit camera (Blender/Maya style: orbit about a target, pan the target, zoom the distance).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitCamera {
    /// Point looked at.
    pub target: Vec3,
    /// Turn about +Y, radians.
    pub yaw: f32,
    /// Elevation, radians.
    pub pitch: f32,
    /// Distance from the target, metres.
    pub distance: f32,
    /// Vertical field of view, radians.
    pub fov: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: Vec3::new(0.0, 0.9, 0.0),
            yaw: 0.6,
            pitch: 0.45,
            distance: 9.0,
            fov: 45f32.to_radians(),
        }
    }
}

impl OrbitCamera {
    /// Eye position.
    #[must_use]
    pub fn eye(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + self.distance * Vec3::new(cp * sy, sp, cp * cy)
    }

    /// Projection times view for an image of `aspect` (width / height).
    #[must_use]
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let view = Mat4::look_at_rh(self.eye(), self.target, Vec3::Y);
        let proj = Mat4::perspective_rh(self.fov, aspect.max(1e-3), 0.05, 500.0);
        proj * view
    }

    /// Orbits by a drag of `dx`, `dy` pixels.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * 0.008;
        self.pitch = (self.pitch + dy * 0.008).clamp(-1.45, 1.45);
    }

    /// Pans by a drag of `dx`, `dy` pixels in an image `height` pixels tall.
    pub fn pan(&mut self, dx: f32, dy: f32, height: f32) {
        let scale = 2.0 * self.distance * (self.fov * 0.5).tan() / height.max(1.0);
        let forward = (self.target - self.eye()).normalize_or_zero();
        let right = forward.cross(Vec3::Y).normalize_or_zero();
        let up = right.cross(forward);
        self.target += (-dx * right + dy * up) * scale;
    }

    /// Zooms by `steps` (positive: closer).
    pub fn zoom(&mut self, steps: f32) {
        self.distance = (self.distance * (-steps * 0.1).exp()).clamp(0.3, 300.0);
    }

    /// Frames the box `min`–`max`.
    pub fn frame_box(&mut self, min: Vec3, max: Vec3) {
        self.target = (min + max) * 0.5;
        let radius = ((max - min).length() * 0.5).max(1.0);
        self.distance = radius / (self.fov * 0.5).tan() * 0.85;
    }
}
