//! Draws the rig scene with wgpu into an offscreen target: 4× MSAA colour with a depth buffer,
//! resolved into an sRGB texture that the egui view samples and the headless path reads back.

use super::RigScene;
use super::scene::{self, Mesh, Vertex};
use eframe::wgpu;
use eframe::wgpu::util::DeviceExt;

/// Format of the resolved image: 8-bit sRGB RGBA, so its bytes are ready for a PNG.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Multisampling of the scene pass.
pub const MSAA_SAMPLES: u32 = 4;
/// Background colour (linear RGB of sRGB #1b1f25).
const CLEAR: wgpu::Color = wgpu::Color {
    r: 0.0103,
    g: 0.0137,
    b: 0.0185,
    a: 1.0,
};

const SHADER: &str = r#"
struct U {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    light: vec4<f32>,
};
@group(0) @binding(0) var<uniform> u: U;

struct VOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) n: vec3<f32>,
    @location(2) color: vec4<f32>,
};

@vertex
fn vs_main(@location(0) pos: vec3<f32>, @location(1) n: vec3<f32>, @location(2) color: vec4<f32>) -> VOut {
    var o: VOut;
    o.clip = u.view_proj * vec4<f32>(pos, 1.0);
    o.world = pos;
    o.n = n;
    o.color = color;
    return o;
}

@fragment
fn fs_main(i: VOut) -> @location(0) vec4<f32> {
    var n = normalize(i.n);
    let v = normalize(u.eye.xyz - i.world);
    // Culling is off: light the side facing the eye.
    if (dot(n, v) < 0.0) { n = -n; }
    let l = normalize(u.light.xyz);
    let key = max(dot(n, l), 0.0);
    let fill = max(dot(n, normalize(vec3<f32>(0.7, 0.6, 0.2))), 0.0) * 0.22;
    let sky = mix(vec3<f32>(0.035, 0.035, 0.04), vec3<f32>(0.20, 0.22, 0.26), n.z * 0.5 + 0.5);
    let h = normalize(l + v);
    let spec = pow(max(dot(n, h), 0.0), 48.0) * i.color.a * 0.7;
    let rim = pow(1.0 - max(dot(n, v), 0.0), 4.0) * 0.06;
    let c = i.color.rgb * (sky + key * 0.9 + fill) + vec3<f32>(spec + rim);
    return vec4<f32>(c, 1.0);
}
"#;

#[repr(C)]
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    light: [f32; 4],
}

struct Target {
    size: [u32; 2],
    msaa_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    resolve: wgpu::Texture,
    resolve_view: wgpu::TextureView,
}

/// The rig's wgpu renderer. It owns its pipeline, buffers and offscreen target; create one per
/// view (or per headless renderer) and reuse it every frame.
pub struct RigRenderer {
    pipeline: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
    target: Option<Target>,
    /// Bumped whenever the resolved texture is recreated (views cache bind groups on it).
    generation: u64,
    mesh: Mesh,
}

impl std::fmt::Debug for RigRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RigRenderer")
            .field("size", &self.target.as_ref().map(|t| t.size))
            .finish_non_exhaustive()
    }
}

impl RigRenderer {
    /// Creates the pipeline and buffers on `device`.
    pub fn new(device: &wgpu::Device) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("rig scene"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("rig uniforms"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("rig scene"),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("rig scene"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: size_of::<Vertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4],
                })],
                compilation_options: wgpu::PipelineCompilationOptions::default(),
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            }),
            multisample: wgpu::MultisampleState {
                count: MSAA_SAMPLES,
                mask: !0,
                alpha_to_coverage_enabled: false,
            },
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs_main"),
                targets: &[Some(wgpu::ColorTargetState {
                    format: COLOR_FORMAT,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
                compilation_options: wgpu::PipelineCompilationOptions::default(),
            }),
            multiview_mask: None,
            cache: None,
        });
        let uniforms = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("rig uniforms"),
            contents: bytemuck::bytes_of(&Uniforms {
                view_proj: [[0.0; 4]; 4],
                eye: [0.0; 4],
                light: [0.0; 4],
            }),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("rig uniforms"),
            layout: &bgl,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniforms.as_entire_binding(),
            }],
        });
        Self {
            pipeline,
            uniforms,
            bind_group,
            vertices: vertex_buffer(device, 1 << 16),
            indices: index_buffer(device, 1 << 17),
            index_count: 0,
            target: None,
            generation: 0,
            mesh: Mesh::default(),
        }
    }

    /// Records the drawing of `scene` at `size_px` into `encoder` and returns the resolved
    /// texture ([`COLOR_FORMAT`], valid once the encoder is submitted). Sizes are clamped to
    /// 1–8192 px.
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        scene: &RigScene,
        size_px: [u32; 2],
    ) -> &wgpu::Texture {
        let size = [size_px[0].clamp(1, 8192), size_px[1].clamp(1, 8192)];
        if self.target.as_ref().is_some_and(|t| t.size != size) {
            self.target = None;
        }
        if self.target.is_none() {
            self.generation += 1;
        }

        self.mesh = scene::build(&scene.pose, &scene.geometry, &scene.options);
        let vbytes: &[u8] = bytemuck::cast_slice(&self.mesh.vertices);
        let ibytes: &[u8] = bytemuck::cast_slice(&self.mesh.indices);
        if vbytes.len() as u64 > self.vertices.size() {
            self.vertices = vertex_buffer(device, (vbytes.len() as u64).next_power_of_two());
        }
        if ibytes.len() as u64 > self.indices.size() {
            self.indices = index_buffer(device, (ibytes.len() as u64).next_power_of_two());
        }
        queue.write_buffer(&self.vertices, 0, vbytes);
        queue.write_buffer(&self.indices, 0, ibytes);
        self.index_count = self.mesh.indices.len() as u32;

        let aspect = size[0] as f32 / size[1] as f32;
        let eye = scene::eye_m(&scene.camera);
        let u = Uniforms {
            view_proj: scene::view_proj(&scene.camera, aspect),
            eye: [eye[0], eye[1], eye[2], 1.0],
            light: [-0.45, -0.75, 0.85, 0.0],
        };
        queue.write_buffer(&self.uniforms, 0, bytemuck::bytes_of(&u));

        let t = self.target.get_or_insert_with(|| make_target(device, size));
        {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("rig scene"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &t.msaa_view,
                    depth_slice: None,
                    resolve_target: Some(&t.resolve_view),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(CLEAR),
                        store: wgpu::StoreOp::Discard,
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &t.depth_view,
                    depth_ops: Some(wgpu::Operations {
                        load: wgpu::LoadOp::Clear(1.0),
                        store: wgpu::StoreOp::Discard,
                    }),
                    stencil_ops: None,
                }),
                ..Default::default()
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.bind_group, &[]);
            pass.set_vertex_buffer(0, self.vertices.slice(..vbytes.len() as u64));
            pass.set_index_buffer(
                self.indices.slice(..ibytes.len() as u64),
                wgpu::IndexFormat::Uint32,
            );
            pass.draw_indexed(0..self.index_count, 0, 0..1);
        }
        &t.resolve
    }

    /// The resolved texture's view, after a first [`Self::render`].
    pub fn resolved_view(&self) -> Option<&wgpu::TextureView> {
        self.target.as_ref().map(|t| &t.resolve_view)
    }

    /// Changes whenever the resolved texture is recreated (on a size change).
    pub fn target_generation(&self) -> u64 {
        self.generation
    }
}

fn vertex_buffer(device: &wgpu::Device, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("rig vertices"),
        size,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

fn index_buffer(device: &wgpu::Device, size: u64) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("rig indices"),
        size,
        usage: wgpu::BufferUsages::INDEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

fn make_target(device: &wgpu::Device, size: [u32; 2]) -> Target {
    let extent = wgpu::Extent3d {
        width: size[0],
        height: size[1],
        depth_or_array_layers: 1,
    };
    let tex = |label, format, samples, usage| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: extent,
            mip_level_count: 1,
            sample_count: samples,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let msaa = tex(
        "rig msaa",
        COLOR_FORMAT,
        MSAA_SAMPLES,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    );
    let depth = tex(
        "rig depth",
        DEPTH_FORMAT,
        MSAA_SAMPLES,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    );
    let resolve = tex(
        "rig image",
        COLOR_FORMAT,
        1,
        wgpu::TextureUsages::RENDER_ATTACHMENT
            | wgpu::TextureUsages::TEXTURE_BINDING
            | wgpu::TextureUsages::COPY_SRC,
    );
    Target {
        size,
        msaa_view: msaa.create_view(&wgpu::TextureViewDescriptor::default()),
        depth_view: depth.create_view(&wgpu::TextureViewDescriptor::default()),
        resolve_view: resolve.create_view(&wgpu::TextureViewDescriptor::default()),
        resolve,
    }
}
