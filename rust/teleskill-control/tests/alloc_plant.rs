//! Zero heap allocations per step for the realistic plant (friction, delay, sensing, F/T
//! pipeline), the momentum observer, the velocity estimator and the friction compensator.
//! One test in this binary, so no other test allocates concurrently.

use teleskill::dynamics::{pipeline, DynamicsData7};
use teleskill::panda::{panda, Q_READY};
use teleskill_control::estimator::VelocityEstimator;
use teleskill_control::friction::{FrictionCompensator, JointFriction};
use teleskill_control::observer::MomentumObserver;
use teleskill_control::{PlaneContact, PlantConfig, RealisticPlant, SimConfig, Vector7};
use teleskill_testkit::allocations;

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

#[test]
fn no_allocation_in_plant_observer_estimator_and_compensator_steps() {
    let model = panda();
    let sim = SimConfig { joint_damping: 0.0, plane: Some(PlaneContact::horizontal(0.3)), ..SimConfig::default() };
    let mut plant = RealisticPlant::new(&model, sim, PlantConfig { delay_cycles: 2, ..PlantConfig::realistic(1) }, &Q_READY).unwrap();
    let mut obs = MomentumObserver::new([50.0; 7], 1e-3).unwrap();
    let mut est = VelocityEstimator::new(1e-3, 2e-5, 50.0).unwrap();
    let comp = FrictionCompensator::new([JointFriction::coulomb_viscous(0.5, 0.1); 7]).unwrap();
    let mut data = DynamicsData7::new(&model).unwrap();
    let mut ff = Vector7::zeros();
    let q_d = Vector7::from_column_slice(&Q_READY);
    let before = allocations();
    for k in 0..2000 {
        let q = *plant.measured_q();
        let dq = *est.step(&q);
        pipeline(&model, &mut data, q.as_slice(), dq.as_slice()).unwrap();
        let applied = *plant.applied_torque();
        let r = *obs.step(&data, &dq, &applied);
        let dq_d = Vector7::repeat(0.2 * ((k as f64) * 0.01).cos());
        comp.torque_to(&dq_d, &dq, &mut ff);
        let kp = Vector7::from_column_slice(&[600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]);
        let kd = Vector7::from_column_slice(&[40.0, 40.0, 40.0, 30.0, 8.0, 6.0, 2.0]);
        let mut tau = kp.component_mul(&(q_d - q)) - kd.component_mul(&dq) + ff * 0.5 - r * 0.0;
        if k == 1500 {
            tau[2] = f64::NAN; // a non-finite command acts as zero
        }
        plant.step(&tau).unwrap();
    }
    let count = allocations() - before;
    println!("{count} allocations over 2000 plant + observer + estimator + compensator steps");
    assert_eq!(count, 0);
    assert!(plant.truth().q.iter().all(|v| v.is_finite()));
    assert!(teleskill_testkit::allocations_during(|| drop(std::hint::black_box(vec![0u8; 32]))) >= 1);
}
