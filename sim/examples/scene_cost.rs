use rapier3d::prelude::*;
use std::time::Instant;

fn build(variant: u32) -> (PhysicsWorld, Vec<RigidBodyHandle>) {
    let mut w = PhysicsWorld::new();
    w.integration_parameters.dt = 1.0 / 1600.0;
    w.integration_parameters.num_solver_iterations = 1;
    w.integration_parameters.max_ccd_substeps = 0;
    if variant == 3 { w.integration_parameters.num_internal_stabilization_iterations = 0; }
    let ground = w.insert_body(RigidBodyBuilder::fixed());
    let mut hs = vec![];
    for i in 0..2 {
        let x = i as f32;
        let mut cb = RigidBodyBuilder::dynamic().translation(Vector::new(x, 0.0, 0.0))
            .additional_mass_properties(MassProperties::new(Vector::ZERO, 4.0, Vector::splat(0.01))).can_sleep(false);
        if variant >= 1 { cb = cb.enabled_translations(false, true, false).lock_rotations(); }
        let c = w.insert_body(cb);
        hs.push(c);
        if variant <= 1 {
            w.insert_impulse_joint(ground, c, PrismaticJointBuilder::new(Vector::Y).local_anchor1(Vector::new(x, 0.0, 0.0)).limits([-0.07, 0.07]));
        } else {
            let j = GenericJointBuilder::new(JointAxesMask::empty()).local_anchor1(Vector::new(x, 0.0, 0.0)).limits(JointAxis::LinY, [-0.07, 0.07]);
            w.insert_impulse_joint(ground, c, j);
        }
        let mut wb = RigidBodyBuilder::dynamic().translation(Vector::new(x + 0.1, 0.0, 0.0))
            .additional_mass_properties(MassProperties::new(Vector::new(0.0, -0.04, 0.0), 0.1, Vector::splat(2e-4)))
            .allow_fast_rotation(true).can_sleep(false);
        if variant >= 2 { wb = wb.enabled_translations(true, true, false).enabled_rotations(false, false, true); }
        let wh = w.insert_body(wb);
        if variant <= 1 {
            w.insert_impulse_joint(c, wh, RevoluteJointBuilder::new(Vector::Z).local_anchor1(Vector::new(0.1, 0.0, 0.0))
                .motor_model(MotorModel::ForceBased).motor_velocity(18.0, 100.0).motor_max_force(0.2));
        } else {
            let j = GenericJointBuilder::new(JointAxesMask::LIN_X | JointAxesMask::LIN_Y).local_anchor1(Vector::new(0.1, 0.0, 0.0))
                .motor_model(JointAxis::AngZ, MotorModel::ForceBased).motor_velocity(JointAxis::AngZ, 18.0, 100.0).motor_max_force(JointAxis::AngZ, 0.2);
            w.insert_impulse_joint(c, wh, j);
        }
        hs.push(wh);
    }
    (w, hs)
}

fn main() {
    for variant in 0..4 {
        let (mut w, hs) = build(variant);
        let n = 40000;
        let t0 = Instant::now();
        for k in 0..n {
            for (i, h) in hs.iter().enumerate().step_by(2) {
                let b = &mut w.bodies[*h];
                b.reset_forces(false);
                b.add_force(Vector::new(0.0, 39.0 + 5.0 * ((k as f32) * 0.01 + i as f32).sin(), 0.0), false);
            }
            w.step();
        }
        let dt = t0.elapsed().as_secs_f64();
        let c = w.bodies[hs[0]].translation();
        let wa = w.bodies[hs[1]].angvel();
        println!("variant {variant}: {:.2} us/step  carriage {:?} wheel angvel {:?}", dt / n as f64 * 1e6, c, wa);
    }
}
