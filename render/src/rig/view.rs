//! The rig as an egui widget: an egui-wgpu paint callback renders the scene offscreen in
//! `prepare` (its own 4× MSAA + depth pass) and blits the image into egui's pass in `paint`.
//!
//! Install the GPU side once with [`RigViewGpu::install`] (eframe: from
//! `CreationContext::wgpu_render_state`; kittest: from the test's `RenderState`), then call
//! [`RigView::ui`] every frame with the latest [`RigPose`].

use super::gpu::RigRenderer;
use super::scene;
use super::{OrbitCamera, RigGeometry, RigPose, RigScene, RigViewOptions};
use eframe::egui::{self, Color32, Response, Sense, Ui};
use eframe::egui_wgpu::{self, wgpu};
use std::collections::HashMap;

const BLIT: &str = r#"
@group(0) @binding(0) var tex: texture_2d<f32>;
@group(0) @binding(1) var samp: sampler;
struct VOut { @builtin(position) pos: vec4<f32>, @location(0) uv: vec2<f32> };

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> VOut {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    var o: VOut;
    o.pos = vec4<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, 0.0, 1.0);
    o.uv = uv;
    return o;
}

fn to_srgb(c: vec3<f32>) -> vec3<f32> {
    let lower = c * 12.92;
    let higher = 1.055 * pow(c, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(higher, lower, c < vec3<f32>(0.0031308));
}

// egui's preferred non-sRGB framebuffer: write gamma-encoded values.
@fragment
fn fs_gamma(i: VOut) -> @location(0) vec4<f32> {
    return vec4<f32>(to_srgb(textureSample(tex, samp, i.uv).rgb), 1.0);
}

// An sRGB framebuffer encodes by itself.
@fragment
fn fs_linear(i: VOut) -> @location(0) vec4<f32> {
    return vec4<f32>(textureSample(tex, samp, i.uv).rgb, 1.0);
}
"#;

struct Slot {
    renderer: RigRenderer,
    bind_group: Option<(u64, wgpu::BindGroup)>,
}

/// The GPU resources of all rig views, kept in egui-wgpu's callback resources.
pub struct RigViewGpu {
    blit: wgpu::RenderPipeline,
    bgl: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    slots: HashMap<egui::Id, Slot>,
}

impl RigViewGpu {
    /// Installs the rig's GPU resources for an egui-wgpu renderer whose pass has no depth buffer
    /// and no multisampling (the eframe and kittest defaults).
    pub fn install(render_state: &egui_wgpu::RenderState) {
        Self::install_with(render_state, 1, None);
    }

    /// [`Self::install`] for an egui pass with `msaa_samples` and a depth buffer format
    /// (eframe's `NativeOptions::multisampling` / `depth_buffer`).
    pub fn install_with(
        render_state: &egui_wgpu::RenderState,
        msaa_samples: u32,
        depth_format: Option<wgpu::TextureFormat>,
    ) {
        let gpu = Self::new(
            &render_state.device,
            render_state.target_format,
            msaa_samples,
            depth_format,
        );
        render_state.renderer.write().callback_resources.insert(gpu);
    }

    fn new(
        device: &wgpu::Device,
        target: wgpu::TextureFormat,
        msaa_samples: u32,
        depth_format: Option<wgpu::TextureFormat>,
    ) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("rig blit"),
            source: wgpu::ShaderSource::Wgsl(BLIT.into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("rig blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("rig blit"),
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let blit = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("rig blit"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                buffers: &[],
                compilation_options: wgpu::PipelineCompilationOptions::default(),
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: depth_format.map(|format| wgpu::DepthStencilState {
                format,
                depth_write_enabled: Some(false),
                depth_compare: Some(wgpu::CompareFunction::Always),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            }),
            multisample: wgpu::MultisampleState {
                count: msaa_samples.max(1),
                mask: !0,
                alpha_to_coverage_enabled: false,
            },
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(if target.is_srgb() {
                    "fs_linear"
                } else {
                    "fs_gamma"
                }),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
                compilation_options: wgpu::PipelineCompilationOptions::default(),
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("rig blit"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        Self {
            blit,
            bgl,
            sampler,
            slots: HashMap::new(),
        }
    }
}

struct RigCallback {
    id: egui::Id,
    scene: RigScene,
    size_px: [u32; 2],
}

impl egui_wgpu::CallbackTrait for RigCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(gpu) = resources.get_mut::<RigViewGpu>() else {
            return Vec::new();
        };
        let slot = gpu.slots.entry(self.id).or_insert_with(|| Slot {
            renderer: RigRenderer::new(device),
            bind_group: None,
        });
        slot.renderer
            .render(device, queue, encoder, &self.scene, self.size_px);
        let generation = slot.renderer.target_generation();
        if slot
            .bind_group
            .as_ref()
            .is_none_or(|(g, _)| *g != generation)
            && let Some(view) = slot.renderer.resolved_view()
        {
            let bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("rig blit"),
                layout: &gpu.bgl,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::Sampler(&gpu.sampler),
                    },
                ],
            });
            slot.bind_group = Some((generation, bg));
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(gpu) = resources.get::<RigViewGpu>() else {
            return;
        };
        let Some((_, bg)) = gpu.slots.get(&self.id).and_then(|s| s.bind_group.as_ref()) else {
            return;
        };
        pass.set_pipeline(&gpu.blit);
        pass.set_bind_group(0, bg, &[]);
        pass.draw(0..3, 0..1);
    }
}

/// The rig view widget: camera, drawing options and dimensions (the pose comes each frame).
#[derive(Debug, Clone, PartialEq)]
pub struct RigView {
    /// Orbit camera; drag to orbit, scroll to zoom, double-click to reset.
    pub camera: OrbitCamera,
    /// Motion exaggeration.
    pub options: RigViewOptions,
    /// Dimensions of the drawn rig.
    pub geometry: RigGeometry,
    /// Draw the M1/M2/K1/K2 labels. Default on.
    pub show_labels: bool,
    id_salt: &'static str,
}

impl Default for RigView {
    fn default() -> Self {
        Self::new("rig view")
    }
}

impl RigView {
    /// A view with default camera and geometry; `id_salt` tells several views apart.
    pub fn new(id_salt: &'static str) -> Self {
        Self {
            camera: OrbitCamera::default(),
            options: RigViewOptions::default(),
            geometry: RigGeometry::default(),
            show_labels: true,
            id_salt,
        }
    }

    /// A row of controls: motion exaggeration, labels, camera reset.
    pub fn controls_ui(&mut self, ui: &mut Ui) {
        // Wraps in a narrow panel (a small window) instead of running under the next panel.
        ui.horizontal_wrapped(|ui| {
            ui.label("Motion ×");
            ui.add(
                egui::Slider::new(&mut self.options.motion_exaggeration, 1.0..=50.0)
                    .logarithmic(true)
                    .fixed_decimals(0),
            )
            .on_hover_text("Drawn displacement = factor × real displacement");
            ui.checkbox(&mut self.show_labels, "Labels");
            if ui.button("Reset camera").clicked() {
                self.camera = OrbitCamera::default();
            }
        });
    }

    /// Draws the rig in all the space left in `ui` and handles the camera input.
    pub fn ui(&mut self, ui: &mut Ui, pose: &RigPose) -> Response {
        let size = ui.available_size().max(egui::vec2(160.0, 120.0));
        let (rect, response) = ui.allocate_exact_size(size, Sense::click_and_drag());
        let id = ui.make_persistent_id(self.id_salt);

        if response.dragged_by(egui::PointerButton::Primary) {
            let d = response.drag_delta();
            self.camera.orbit(f64::from(d.x), f64::from(d.y));
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                self.camera.zoom(f64::from(scroll) / 50.0);
            }
        }
        if response.double_clicked() {
            self.camera = OrbitCamera::default();
        }

        let ppp = ui.ctx().pixels_per_point();
        let size_px = [
            (rect.width() * ppp).round().max(1.0) as u32,
            (rect.height() * ppp).round().max(1.0) as u32,
        ];
        let rig_scene = RigScene {
            pose: *pose,
            geometry: self.geometry,
            camera: self.camera,
            options: self.options,
        };
        let painter = ui.painter_at(rect);
        painter.add(egui_wgpu::Callback::new_paint_callback(
            rect,
            RigCallback {
                id,
                scene: rig_scene,
                size_px,
            },
        ));

        if self.show_labels {
            let vp = scene::view_proj(&self.camera, rect.width() / rect.height());
            for (name, p) in scene::label_anchors(pose, &self.geometry, &self.options) {
                if let Some([u, v]) = scene::project(&vp, p) {
                    let at = rect.min + egui::vec2(u * rect.width(), v * rect.height());
                    painter.text(
                        at,
                        egui::Align2::RIGHT_CENTER,
                        name,
                        egui::FontId::proportional(13.0),
                        Color32::from_gray(220),
                    );
                }
            }
        }
        // Legend: exaggeration and the two warning colours, as small swatches.
        let font = egui::FontId::proportional(12.0);
        let grey = Color32::from_gray(170);
        let mut x = rect.left() + 8.0;
        let y = rect.bottom() - 14.0;
        let text = |x: &mut f32, s: &str| {
            let r = painter.text(
                egui::pos2(*x, y),
                egui::Align2::LEFT_CENTER,
                s,
                font.clone(),
                grey,
            );
            *x = r.right() + 6.0;
        };
        text(
            &mut x,
            &format!("motion ×{:.0}", self.options.motion_exaggeration),
        );
        let twin = pose.twin_x_m.is_some();
        for (label, c) in [
            ("saturated", Color32::from_rgb(0xe5, 0x48, 0x4d)),
            ("end stop", Color32::from_rgb(0xff, 0x8a, 0x1f)),
            ("twin", Color32::from_rgb(0xff, 0x9f, 0x43)),
        ]
        .into_iter()
        .filter(|(l, _)| *l != "twin" || twin)
        {
            x += 8.0;
            let sw = egui::Rect::from_center_size(egui::pos2(x + 5.0, y), egui::vec2(10.0, 10.0));
            painter.rect_filled(sw, 2.0, c);
            x += 14.0;
            text(&mut x, label);
        }
        response
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egui_kittest::Harness;
    use egui_kittest::wgpu::{WgpuTestRenderer, create_render_state, default_wgpu_setup};

    struct State {
        view: RigView,
        pose: RigPose,
    }

    fn harness<'a>(state: State) -> Harness<'a, State> {
        let rs = create_render_state(
            default_wgpu_setup(),
            egui_wgpu::RendererOptions::PREDICTABLE,
        );
        RigViewGpu::install(&rs);
        Harness::builder()
            .with_size([480.0, 560.0])
            .renderer(WgpuTestRenderer::from_render_state(rs))
            .build_ui_state(
                |ui, s: &mut State| {
                    s.view.ui(ui, &s.pose);
                },
                state,
            )
    }

    #[test]
    fn rig_view_draws_the_rig_through_the_paint_callback() {
        let mut h = harness(State {
            view: RigView::default(),
            pose: RigPose {
                x_m: [0.004, -0.006],
                pinion_angle_rad: [0.004 / 0.012, -0.006 / 0.012],
                wheel_angle_rad: [0.7, 2.1],
                saturated: [true, false],
                end_stop: [false, true],
                twin_x_m: None,
            },
        });
        h.run_steps(2);
        let img = h.render().expect("render");
        // The 3D image is there: many pixels differ from the background, with the masses' hues.
        let bg = [0x1b, 0x1f, 0x25];
        let differs = img
            .pixels()
            .filter(|p| p.0.iter().zip(bg).any(|(a, b)| a.abs_diff(b) > 12))
            .count();
        assert!(
            differs > (img.width() * img.height() / 8) as usize,
            "{differs}"
        );
        let orange = img
            .pixels()
            .filter(|p| p[0] > 200 && (90..180).contains(&p[1]) && p[2] < 90)
            .count();
        assert!(orange > 200, "M2 at its end stop is orange: {orange}");
        h.snapshot("rig_view");
    }

    #[test]
    fn the_shadow_twin_is_drawn_as_an_orange_outline() {
        let orange = |twin: Option<[f64; 2]>| {
            let mut h = harness(State {
                view: RigView::default(),
                pose: RigPose {
                    x_m: [0.002, -0.003],
                    twin_x_m: twin,
                    ..RigPose::default()
                },
            });
            h.run_steps(2);
            let img = h.render().expect("render");
            img.pixels()
                .filter(|p| p[0] > 190 && (110..200).contains(&p[1]) && p[2] < 120)
                .count()
        };
        let without = orange(None);
        let with = orange(Some([0.006, 0.004]));
        assert!(
            with > without + 150,
            "twin outline pixels: {with} with the twin, {without} without"
        );
    }

    #[test]
    fn drag_orbits_and_scroll_zooms() {
        let mut h = harness(State {
            view: RigView::default(),
            pose: RigPose::default(),
        });
        h.run_steps(1);
        let yaw0 = h.state().view.camera.yaw_rad;
        let c = egui::pos2(240.0, 280.0);
        h.hover_at(c);
        h.drag_at(c);
        h.run_steps(1);
        h.hover_at(c + egui::vec2(60.0, 0.0));
        h.run_steps(1);
        h.drop_at(c + egui::vec2(60.0, 0.0));
        h.run_steps(1);
        assert!(
            h.state().view.camera.yaw_rad < yaw0 - 0.3,
            "{}",
            h.state().view.camera.yaw_rad
        );

        let d0 = h.state().view.camera.distance_m;
        h.hover_at(c);
        h.event(egui::Event::MouseWheel {
            unit: egui::MouseWheelUnit::Point,
            delta: egui::vec2(0.0, 100.0),
            phase: egui::TouchPhase::Move,
            source: egui::MouseWheelSource::Wheel,
            modifiers: egui::Modifiers::NONE,
        });
        h.run_steps(8);
        assert!(
            h.state().view.camera.distance_m < d0,
            "closer after scrolling up"
        );
    }
}
