//! The rig as a triangle mesh, built on the CPU from a pose (pure Rust, no GPU types).
//!
//! World frame: metres, z up, origin on the top face of the base at the pillar axis; the default
//! camera looks from the front (−y) and a little from the motor side (+x).
//!
//! The whole scene is rebuilt every frame (about 25 k vertices): boxes, cylinders and helix
//! tubes with their final positions and colours, so the GPU side is one pipeline and one draw.

use super::{OrbitCamera, RigGeometry, RigPose, RigViewOptions};
use std::f32::consts::TAU;

/// One vertex: position [m], unit normal, linear RGB colour and a specular strength.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Position in the world frame [m].
    pub pos: [f32; 3],
    /// Unit normal.
    pub normal: [f32; 3],
    /// Linear RGB and, in the last component, the specular strength (0–1).
    pub color: [f32; 4],
}

/// An indexed triangle mesh.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// Triangle list, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
}

type V3 = [f32; 3];

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: V3, s: f32) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn norm(a: V3) -> V3 {
    let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if l > 0.0 { scale(a, 1.0 / l) } else { a }
}

/// An orthonormal frame: columns are the local x, y, z axes in world coordinates.
#[derive(Debug, Clone, Copy)]
struct Frame {
    x: V3,
    y: V3,
    z: V3,
}

impl Frame {
    const IDENTITY: Frame = Frame {
        x: [1.0, 0.0, 0.0],
        y: [0.0, 1.0, 0.0],
        z: [0.0, 0.0, 1.0],
    };
    /// Local z along world +y (for wheels, pinions and motors), turned by `angle` about it.
    /// Local x starts at world −x, so a positive angle moves the −x point upward (+z).
    fn axis_y(angle: f32) -> Frame {
        let (s, c) = angle.sin_cos();
        // Rotation about world +y by `angle` applied to (−1,0,0) and (0,0,1)... keep right-handed.
        let x = [-c, 0.0, s];
        let z = [0.0, 1.0, 0.0];
        let y = cross(z, x);
        Frame { x, y, z }
    }
    fn apply(&self, v: V3) -> V3 {
        add(
            add(scale(self.x, v[0]), scale(self.y, v[1])),
            scale(self.z, v[2]),
        )
    }
}

/// sRGB hex colour to linear RGB.
fn srgb(hex: u32) -> [f32; 3] {
    let ch = |s: u32| {
        let c = ((hex >> s) & 0xff) as f32 / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    [ch(16), ch(8), ch(0)]
}

/// A material: linear colour and specular strength.
#[derive(Debug, Clone, Copy)]
struct Mat([f32; 4]);

fn mat(hex: u32, spec: f32) -> Mat {
    let c = srgb(hex);
    Mat([c[0], c[1], c[2], spec])
}

impl Mesh {
    fn vertex(&mut self, pos: V3, normal: V3, m: Mat) -> u32 {
        let i = self.vertices.len() as u32;
        self.vertices.push(Vertex {
            pos,
            normal,
            color: m.0,
        });
        i
    }

    fn quad(&mut self, a: u32, b: u32, c: u32, d: u32) {
        self.indices.extend_from_slice(&[a, b, c, a, c, d]);
    }

    /// A box of half extents `h` [m] at `center`, axes `f`.
    fn cuboid(&mut self, center: V3, h: V3, f: Frame, m: Mat) {
        let faces: [(V3, V3, V3); 6] = [
            ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
            ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
            ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
        ];
        for (n, u, v) in faces {
            let hn = [n[0] * h[0], n[1] * h[1], n[2] * h[2]];
            let hu = [u[0] * h[0], u[1] * h[1], u[2] * h[2]];
            let hv = [v[0] * h[0], v[1] * h[1], v[2] * h[2]];
            let wn = f.apply(n);
            let corner = |su: f32, sv: f32| {
                let l = add(add(hn, scale(hu, su)), scale(hv, sv));
                add(center, f.apply(l))
            };
            let a = self.vertex(corner(-1.0, -1.0), wn, m);
            let b = self.vertex(corner(1.0, -1.0), wn, m);
            let c = self.vertex(corner(1.0, 1.0), wn, m);
            let d = self.vertex(corner(-1.0, 1.0), wn, m);
            self.quad(a, b, c, d);
        }
    }

    /// An axis-aligned box from its min and max corners [m].
    fn aabb(&mut self, min: V3, max: V3, m: Mat) {
        let c = scale(add(min, max), 0.5);
        let h = [
            (max[0] - min[0]) * 0.5,
            (max[1] - min[1]) * 0.5,
            (max[2] - min[2]) * 0.5,
        ];
        self.cuboid(c, h, Frame::IDENTITY, m);
    }

    /// A capped cylinder along the local z of `f`, centred at `center`, `half_len` [m].
    fn cylinder(&mut self, center: V3, radius: f32, half_len: f32, f: Frame, seg: u32, m: Mat) {
        let ring = |k: u32| {
            let a = TAU * k as f32 / seg as f32;
            [a.cos(), a.sin()]
        };
        // Side.
        let base = self.vertices.len() as u32;
        for k in 0..=seg {
            let [c, s] = ring(k);
            let n = f.apply([c, s, 0.0]);
            for z in [-half_len, half_len] {
                let p = add(center, f.apply([radius * c, radius * s, z]));
                self.vertex(p, n, m);
            }
        }
        for k in 0..seg {
            let a = base + 2 * k;
            self.quad(a, a + 2, a + 3, a + 1);
        }
        // Caps.
        for (z, sgn) in [(half_len, 1.0f32), (-half_len, -1.0)] {
            let n = f.apply([0.0, 0.0, sgn]);
            let c0 = self.vertex(add(center, f.apply([0.0, 0.0, z])), n, m);
            let first = self.vertices.len() as u32;
            for k in 0..=seg {
                let [c, s] = ring(k);
                self.vertex(add(center, f.apply([radius * c, radius * s, z])), n, m);
            }
            for k in 0..seg {
                if sgn > 0.0 {
                    self.indices
                        .extend_from_slice(&[c0, first + k, first + k + 1]);
                } else {
                    self.indices
                        .extend_from_slice(&[c0, first + k + 1, first + k]);
                }
            }
        }
    }

    /// A helical tube around the world z axis from `z0` to `z1` [m].
    fn helix(&mut self, z0: f32, z1: f32, coil_r: f32, wire_r: f32, turns: f32, m: Mat) {
        let per_turn = 28u32;
        let around = 10u32;
        let steps = ((turns * per_turn as f32).ceil() as u32).max(2);
        let base = self.vertices.len() as u32;
        let dz = z1 - z0;
        for i in 0..=steps {
            let s = i as f32 / steps as f32;
            let th = TAU * turns * s;
            let (sn, cs) = th.sin_cos();
            let p = [coil_r * cs, coil_r * sn, z0 + dz * s];
            let radial = [cs, sn, 0.0];
            let tangent = norm([-coil_r * sn * TAU * turns, coil_r * cs * TAU * turns, dz]);
            let b = norm(cross(tangent, radial));
            for j in 0..around {
                let ph = TAU * j as f32 / around as f32;
                let n = add(scale(radial, ph.cos()), scale(b, ph.sin()));
                self.vertex(add(p, scale(n, wire_r)), n, m);
            }
        }
        for i in 0..steps {
            for j in 0..around {
                let j1 = (j + 1) % around;
                let a = base + i * around + j;
                let b = base + i * around + j1;
                let c = base + (i + 1) * around + j1;
                let d = base + (i + 1) * around + j;
                self.quad(a, d, c, b);
            }
        }
    }
}

/// Colours of the scene (sRGB hex). Chosen to read on a dark background: the two masses in two
/// clearly different hues, warnings in orange (end stop) and red (saturation).
mod palette {
    pub const FLOOR: u32 = 0x2a2f37;
    pub const BASE: u32 = 0x454c57;
    pub const FRAME: u32 = 0x6b7482;
    pub const PILLAR: u32 = 0xc4ccd6;
    pub const MASS: [u32; 2] = [0x3d8fe0, 0x36b37e];
    pub const END_STOP_HIT: u32 = 0xff8a1f;
    pub const STOP: u32 = 0x20242a;
    pub const SPRING: u32 = 0xe0c27a;
    pub const RACK: u32 = 0xa6aeb8;
    pub const PINION: u32 = 0xd8b05a;
    pub const MOTOR: u32 = 0x2e333b;
    pub const SATURATED: u32 = 0xe5484d;
    pub const WHEEL: u32 = 0xe6e8eb;
    pub const ECCENTRIC: u32 = 0x1c1f24;
    pub const MARK: u32 = 0xc0392b;
    /// The shadow twin's outline (the twin colour of the plots).
    pub const TWIN: u32 = 0xff9f43;
}

/// Where each part is drawn for a pose (heights in metres, exaggeration applied).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// Drawn centre height of each mass [m].
    pub mass_z_m: [f32; 2],
}

/// The drawn layout of a pose: rest height + exaggeration × displacement.
pub fn layout(pose: &RigPose, geo: &RigGeometry, opts: &RigViewOptions) -> Layout {
    let k = opts.motion_exaggeration as f32;
    Layout {
        mass_z_m: [
            geo.mass_rest_z_m[0] as f32 + k * pose.x_m[0] as f32,
            geo.mass_rest_z_m[1] as f32 + k * pose.x_m[1] as f32,
        ],
    }
}

/// Points worth labelling (world frame [m]): M1, M2, K1, K2.
pub fn label_anchors(
    pose: &RigPose,
    geo: &RigGeometry,
    opts: &RigViewOptions,
) -> [(&'static str, [f32; 3]); 4] {
    let l = layout(pose, geo, opts);
    let hx = geo.mass_size_m[0] as f32 * 0.5;
    let hz = geo.mass_size_m[2] as f32 * 0.5;
    let cr = geo.coil_radius_m as f32;
    [
        ("M1", [-hx - 0.03, 0.0, l.mass_z_m[0]]),
        ("M2", [-hx - 0.03, 0.0, l.mass_z_m[1]]),
        ("K1", [-cr - 0.01, 0.0, (l.mass_z_m[0] - hz) * 0.5]),
        (
            "K2",
            [-cr - 0.01, 0.0, (l.mass_z_m[0] + l.mass_z_m[1]) * 0.5],
        ),
    ]
}

/// Builds the scene mesh of one pose.
pub fn build(pose: &RigPose, geo: &RigGeometry, opts: &RigViewOptions) -> Mesh {
    let mut m = Mesh::default();
    let l = layout(pose, geo, opts);
    let g = |v: f64| v as f32;
    let [mx, my, mz] = geo.mass_size_m.map(|v| v as f32 * 0.5);
    let h_top = g(geo.frame_height_m);
    let col_x = g(geo.motor_column_x_m);

    // Floor and base.
    m.aabb(
        [-0.6, -0.5, -0.032],
        [0.6, 0.5, -0.03],
        mat(palette::FLOOR, 0.0),
    );
    m.aabb(
        [-0.17, -0.13, -0.03],
        [0.22, 0.13, 0.0],
        mat(palette::BASE, 0.15),
    );
    // Pillar, top beam and the motor column.
    let pr = g(geo.pillar_radius_m);
    m.cylinder(
        [0.0, 0.0, h_top * 0.5],
        pr,
        h_top * 0.5,
        Frame::IDENTITY,
        24,
        mat(palette::PILLAR, 0.8),
    );
    m.aabb(
        [-0.04, -0.025, h_top],
        [col_x + 0.02, 0.025, h_top + 0.02],
        mat(palette::FRAME, 0.3),
    );
    m.aabb(
        [col_x - 0.015, -0.02, 0.0],
        [col_x + 0.015, 0.06, h_top],
        mat(palette::FRAME, 0.3),
    );
    m.cylinder(
        [0.0, 0.0, h_top + 0.005],
        pr * 1.8,
        0.012,
        Frame::IDENTITY,
        24,
        mat(palette::FRAME, 0.3),
    );

    for i in 0..2 {
        let z = l.mass_z_m[i];
        let hit = pose.end_stop[i];
        let sat = pose.saturated[i];
        let k = opts.motion_exaggeration as f32;

        // End stops: collars on the pillar where the mass's faces touch at ± travel.
        let travel = g(geo.end_stop_travel_m[i]) * k;
        let rest = g(geo.mass_rest_z_m[i]);
        let stop_c = if hit {
            palette::END_STOP_HIT
        } else {
            palette::STOP
        };
        for s in [-1.0f32, 1.0] {
            let zc = rest + s * (travel + mz + 0.004);
            m.cylinder(
                [0.0, 0.0, zc],
                pr * 2.0,
                0.004,
                Frame::IDENTITY,
                24,
                mat(stop_c, 0.3),
            );
        }

        // The shadow twin: a thin frame around the mass's footprint at the twin's height.
        if let Some(tw) = pose.twin_x_m
            && tw[i].is_finite()
        {
            let zt = rest + k * tw[i] as f32;
            let (ox, oy, t) = (mx + 0.012, my + 0.012, 0.003f32);
            let c = mat(palette::TWIN, 0.2);
            m.aabb([-ox, -oy, zt - t], [ox, -oy + t, zt + t], c);
            m.aabb([-ox, oy - t, zt - t], [ox, oy, zt + t], c);
            m.aabb([-ox, -oy, zt - t], [-ox + t, oy, zt + t], c);
            m.aabb([ox - t, -oy, zt - t], [ox, oy, zt + t], c);
        }

        // The mass: a block around the pillar.
        let mass_c = if hit {
            palette::END_STOP_HIT
        } else {
            palette::MASS[i]
        };
        m.cuboid(
            [0.0, 0.0, z],
            [mx, my, mz],
            Frame::IDENTITY,
            mat(mass_c, 0.35),
        );

        // Rack on the +x face, with teeth facing the pinion.
        let r = g(geo.pinion_radius_m);
        let tooth = 0.0022f32;
        let pitch_x = mx + 0.012;
        let rack_len = g(geo.rack_length_m);
        m.aabb(
            [mx, -0.004, z - 0.01],
            [pitch_x - tooth, 0.004, z + 0.01],
            mat(palette::RACK, 0.4),
        );
        m.aabb(
            [pitch_x - tooth - 0.006, -0.006, z - rack_len * 0.5],
            [pitch_x - tooth, 0.006, z + rack_len * 0.5],
            mat(palette::RACK, 0.5),
        );
        let n_teeth = geo.pinion_teeth.max(6);
        let pitch = TAU * r / n_teeth as f32;
        // Teeth at z + (j + ½)·pitch, so a gap sits at the mass centre, where the pinion's
        // tooth 0 points at zero angle.
        let half_n = (rack_len / pitch / 2.0).floor() as i32;
        for j in -half_n..half_n {
            let zt = z + (j as f32 + 0.5) * pitch;
            m.aabb(
                [pitch_x - tooth, -0.006, zt - pitch * 0.22],
                [pitch_x + tooth, 0.006, zt + pitch * 0.22],
                mat(palette::RACK, 0.5),
            );
        }

        // Pinion on the motor shaft, fixed to the frame at the rest height; it turns with the
        // (exaggerated) rack so the teeth keep meshing.
        let pinion_c = [pitch_x + r, 0.0, rest];
        let angle = pose.pinion_angle_rad[i] as f32 * k;
        let f = Frame::axis_y(angle);
        let pin_m = mat(
            if sat {
                palette::SATURATED
            } else {
                palette::PINION
            },
            0.7,
        );
        m.cylinder(pinion_c, r - tooth, 0.006, f, 28, pin_m);
        for t in 0..n_teeth {
            let a = angle + TAU * t as f32 / n_teeth as f32;
            let ft = Frame::axis_y(a);
            let c = add(pinion_c, ft.apply([r, 0.0, 0.0]));
            m.cuboid(c, [tooth, pitch * 0.2, 0.006], ft, pin_m);
        }
        // A spoke mark so rotation reads even without looking at the teeth.
        m.cuboid(
            add(
                pinion_c,
                add(f.apply([r * 0.45, 0.0, 0.0]), [0.0, -0.0065, 0.0]),
            ),
            [r * 0.4, 0.0015, 0.0008],
            f,
            mat(palette::MOTOR, 0.2),
        );
        // Motor behind the pinion, and its bracket to the column.
        let motor_m = mat(
            if sat {
                palette::SATURATED
            } else {
                palette::MOTOR
            },
            0.4,
        );
        m.cylinder(
            add(pinion_c, [0.0, 0.042, 0.0]),
            0.022,
            0.032,
            Frame::axis_y(0.0),
            28,
            motor_m,
        );
        m.cylinder(
            add(pinion_c, [0.0, 0.009, 0.0]),
            0.004,
            0.005,
            Frame::axis_y(0.0),
            12,
            mat(palette::PILLAR, 0.8),
        );
        m.aabb(
            [pinion_c[0], 0.015, rest - 0.018],
            [col_x, 0.055, rest + 0.018],
            mat(palette::FRAME, 0.3),
        );

        // Eccentric wheel on the front face, spinning at the given angle.
        let wr = g(geo.wheel_radius_m);
        let wc = [0.0, -my - 0.012, z];
        let wf = Frame::axis_y(pose.wheel_angle_rad[i] as f32);
        m.cylinder(
            add(wc, [0.0, 0.006, 0.0]),
            0.005,
            0.006,
            Frame::axis_y(0.0),
            12,
            mat(palette::PILLAR, 0.8),
        );
        m.cylinder(wc, wr, 0.004, wf, 36, mat(palette::WHEEL, 0.5));
        let ecc = wf.apply([wr * 0.62, 0.0, 0.0]);
        m.cylinder(
            add(add(wc, ecc), [0.0, -0.004, 0.0]),
            wr * 0.28,
            0.005,
            wf,
            20,
            mat(palette::ECCENTRIC, 0.3),
        );
        m.cuboid(
            add(wc, add(wf.apply([-wr * 0.5, 0.0, 0.0]), [0.0, -0.005, 0.0])),
            [wr * 0.42, 0.0025, 0.0008],
            wf,
            mat(palette::MARK, 0.2),
        );
    }

    // Springs: K1 from the base to M1's bottom, K2 from M1's top to M2's bottom.
    let cr = g(geo.coil_radius_m);
    let wr = g(geo.wire_radius_m);
    let spring = mat(palette::SPRING, 0.9);
    m.helix(
        0.0 + wr,
        l.mass_z_m[0] - mz - wr,
        cr,
        wr,
        geo.spring_turns[0] as f32,
        spring,
    );
    m.helix(
        l.mass_z_m[0] + mz + wr,
        l.mass_z_m[1] - mz - wr,
        cr,
        wr,
        geo.spring_turns[1] as f32,
        spring,
    );
    m
}

/// Eye position of an orbit camera [m].
pub fn eye_m(cam: &OrbitCamera) -> [f32; 3] {
    let (sy, cy) = (cam.yaw_rad as f32).sin_cos();
    let (sp, cp) = (cam.pitch_rad as f32).sin_cos();
    let d = cam.distance_m as f32;
    let t = cam.target_m.map(|v| v as f32);
    [t[0] + d * cp * sy, t[1] - d * cp * cy, t[2] + d * sp]
}

/// Column-major view-projection matrix of the camera for an aspect ratio (width / height),
/// wgpu clip space (depth 0–1).
pub fn view_proj(cam: &OrbitCamera, aspect: f32) -> [[f32; 4]; 4] {
    let eye = eye_m(cam);
    let target = cam.target_m.map(|v| v as f32);
    let f = norm([target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]]);
    let s = norm(cross(f, [0.0, 0.0, 1.0]));
    let u = cross(s, f);
    let dot = |a: V3, b: V3| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    // View: rows s, u, -f.
    let view = [
        [s[0], u[0], -f[0], 0.0],
        [s[1], u[1], -f[1], 0.0],
        [s[2], u[2], -f[2], 0.0],
        [-dot(s, eye), -dot(u, eye), dot(f, eye), 1.0],
    ];
    let fov = cam.fov_y_rad as f32;
    let near = 0.02f32;
    let far = 20.0f32;
    let t = 1.0 / (fov * 0.5).tan();
    let a = aspect.max(1e-3);
    let proj = [
        [t / a, 0.0, 0.0, 0.0],
        [0.0, t, 0.0, 0.0],
        [0.0, 0.0, far / (near - far), -1.0],
        [0.0, 0.0, near * far / (near - far), 0.0],
    ];
    mul(proj, view)
}

fn mul(a: [[f32; 4]; 4], b: [[f32; 4]; 4]) -> [[f32; 4]; 4] {
    let mut r = [[0.0; 4]; 4];
    for (c, col) in r.iter_mut().enumerate() {
        for (row, v) in col.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[k][row] * b[c][k]).sum();
        }
    }
    r
}

/// Projects a world point to normalised image coordinates (0–1, y down), `None` behind the eye.
pub fn project(vp: &[[f32; 4]; 4], p: [f32; 3]) -> Option<[f32; 2]> {
    let v = [p[0], p[1], p[2], 1.0];
    let clip: Vec<f32> = (0..4)
        .map(|row| (0..4).map(|k| vp[k][row] * v[k]).sum())
        .collect();
    if clip[3] <= 1e-6 {
        return None;
    }
    let x = clip[0] / clip[3];
    let y = clip[1] / clip[3];
    Some([x * 0.5 + 0.5, 0.5 - y * 0.5])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_is_well_formed() {
        let mesh = build(
            &RigPose::default(),
            &RigGeometry::default(),
            &RigViewOptions::default(),
        );
        assert!(mesh.vertices.len() > 1000);
        assert_eq!(mesh.indices.len() % 3, 0);
        let n = mesh.vertices.len() as u32;
        assert!(mesh.indices.iter().all(|&i| i < n));
        assert!(
            mesh.vertices
                .iter()
                .all(|v| v.pos.iter().chain(&v.normal).all(|c| c.is_finite()))
        );
    }

    #[test]
    fn springs_stretch_with_the_motion() {
        let geo = RigGeometry::default();
        let opts = RigViewOptions::default();
        let top_of_k1 = |x1: f64| {
            let pose = RigPose {
                x_m: [x1, 0.0],
                ..RigPose::default()
            };
            let mesh = build(&pose, &geo, &opts);
            // Spring vertices are the only ones on the coil radius ± wire.
            let cr = geo.coil_radius_m as f32;
            mesh.vertices
                .iter()
                .filter(|v| {
                    let r = (v.pos[0] * v.pos[0] + v.pos[1] * v.pos[1]).sqrt();
                    (r - cr).abs() < geo.wire_radius_m as f32 * 1.01
                        && v.pos[2] < layout(&pose, &geo, &opts).mass_z_m[0]
                })
                .map(|v| v.pos[2])
                .fold(f32::MIN, f32::max)
        };
        let up = top_of_k1(0.005);
        let rest = top_of_k1(0.0);
        let k = opts.motion_exaggeration as f32;
        assert!((up - rest - 0.005 * k).abs() < 1e-3, "{up} {rest}");
    }

    #[test]
    fn projection_centres_the_target() {
        let cam = OrbitCamera::default();
        let vp = view_proj(&cam, 1.5);
        let p = project(&vp, cam.target_m.map(|v| v as f32)).expect("in front");
        assert!((p[0] - 0.5).abs() < 1e-4 && (p[1] - 0.5).abs() < 1e-4);
        // Higher points appear higher on screen (smaller y).
        let t = cam.target_m.map(|v| v as f32);
        let q = project(&vp, [t[0], t[1], t[2] + 0.1]).expect("in front");
        assert!(q[1] < p[1]);
    }
}
