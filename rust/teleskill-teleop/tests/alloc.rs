//! The full bilateral step (leader, links, follower mapping and passivity, impedance
//! controller, simulator) allocates nothing once built.

use nalgebra::Vector3;
use teleskill_teleop::rig::{BilateralRig, RigConfig, RigSample};
use teleskill_testkit::allocations;

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

#[test]
fn bilateral_step_does_not_allocate() {
    let mut rig = BilateralRig::new(RigConfig { round_trip: 0.2, jitter: 0.2, loss: 0.05, ..RigConfig::default() }).unwrap();
    let mut s = RigSample::default();
    // warm up: fill the in-flight queues
    for _ in 0..300 {
        rig.step(&Vector3::zeros(), &Vector3::zeros(), true, &mut s);
    }
    let before = allocations();
    for k in 0..2000 {
        let z = -0.04 * (k as f64 / 2000.0);
        rig.drop_leader_packets = (500..700).contains(&k);
        rig.step(&Vector3::new(0.0, 0.0, z), &Vector3::new(0.0, 0.0, -0.02), k % 900 < 800, &mut s);
    }
    assert_eq!(allocations() - before, 0);
    assert!(s.wrench[2] > 0.0, "it reached the wall");
}

#[test]
fn six_axis_step_with_the_rotational_port_does_not_allocate() {
    use nalgebra::UnitQuaternion;
    use teleskill_teleop::rig::RotationConfig;
    let cfg = RigConfig { round_trip: 0.2, jitter: 0.2, loss: 0.05, wall_depth: 0.5, ..RigConfig::default() };
    let mut rig = BilateralRig::with_rotation(cfg, RotationConfig::default()).unwrap();
    let mut s = RigSample::default();
    for _ in 0..300 {
        rig.step6(&Vector3::zeros(), &Vector3::zeros(), &UnitQuaternion::identity(), &Vector3::zeros(), true, &mut s);
    }
    let before = allocations();
    for k in 0..2000 {
        let a = 0.25 * (k as f64 / 2000.0);
        rig.step6(&Vector3::zeros(), &Vector3::zeros(), &UnitQuaternion::from_scaled_axis(Vector3::z() * a), &(Vector3::z() * 0.125), true, &mut s);
    }
    assert_eq!(allocations() - before, 0);
    assert!(-s.wrench[5] > 0.0, "it reached the rotational stop");
}

#[test]
fn spacemouse_follower_step_does_not_allocate() {
    use teleskill_teleop::spacemouse::{SpaceMouseConfig, SpaceMouseFollower};
    let mut f = SpaceMouseFollower::new(SpaceMouseConfig::default(), nalgebra::Matrix3::identity()).unwrap();
    f.step(1e-3);
    let before = allocations();
    for k in 0..2000 {
        if k % 100 == 0 {
            f.filter.motion(&[200, -100, 0, 0, 0, 150]);
            f.filter.button(1, k % 200 == 0, k as f64 * 1e-3);
        }
        f.step(1e-3);
    }
    assert_eq!(allocations() - before, 0);
}
