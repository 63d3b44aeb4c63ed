//! Algorithms checked against each other and against finite differences (Pinocchio's
//! unittest style): CRBA vs RNEA columns, J and J̇q̇ vs finite differences of FK and J,
//! operational-space identities, payload set/reset, fixed vs dynamic size.

mod common;
use common::*;
use nalgebra::{DMatrix, DVector, Dyn, U7};
use teleskill::dynamics::{self, DynamicsData, DynamicsData7};
use teleskill::panda::{panda, Q_READY};
use teleskill::spatial::Inertia;

const SWEEP: usize = 40;

#[test]
fn crba_equals_rnea_columns() {
    let model = panda();
    let mut data = DynamicsData7::new(&model).unwrap();
    let mut rng = Rng::new(1);
    for _ in 0..SWEEP {
        let q = random_q(&model, &mut rng);
        let dq = random_vec(7, 1.5, &mut rng);
        dynamics::mass_matrix(&model, &mut data, &q).unwrap();
        let m = data.mass_matrix;
        dynamics::nonlinear_effects(&model, &mut data, &q, &dq).unwrap();
        let nle = data.tau;
        for k in 0..7 {
            let mut e = [0.0; 7];
            e[k] = 1.0;
            dynamics::inverse_dynamics(&model, &mut data, &q, &dq, &e).unwrap();
            let col = data.tau - nle;
            assert!((col - m.column(k)).abs().max() < 1e-12, "column {k}");
        }
        // g + C q̇ from the separate passes equals the fused nonlinear effects
        dynamics::gravity(&model, &mut data, &q).unwrap();
        let g = data.gravity_torque;
        dynamics::coriolis(&model, &mut data, &q, &dq).unwrap();
        assert!((g + data.coriolis_torque - nle).abs().max() < 1e-12);
        // M is symmetric positive definite
        assert_eq!(m, m.transpose());
        assert!(m.cholesky().is_some());
    }
}

#[test]
fn jacobian_and_jdot_match_finite_differences() {
    let model = panda();
    let mut data = DynamicsData7::new(&model).unwrap();
    let mut rng = Rng::new(2);
    let h = 1e-6;
    for _ in 0..SWEEP {
        let q = random_q(&model, &mut rng);
        let dq = random_vec(7, 1.0, &mut rng);
        dynamics::jacobian(&model, &mut data, &q).unwrap();
        let j = data.jacobian.matrix;
        let pose = data.o_t_tip;
        for k in 0..7 {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[k] += h;
            qm[k] -= h;
            let tp = *dynamics::forward_kinematics(&model, &mut data, &qp).unwrap();
            let tm = *dynamics::forward_kinematics(&model, &mut data, &qm).unwrap();
            let v = (tp.p - tm.p) / (2.0 * h);
            // angular velocity from the skew part of Ṙ·Rᵀ
            let rdot = (tp.r - tm.r) / (2.0 * h);
            let w = rdot * pose.r.transpose();
            let omega = nalgebra::Vector3::new(w[(2, 1)] - w[(1, 2)], w[(0, 2)] - w[(2, 0)], w[(1, 0)] - w[(0, 1)]) * 0.5;
            for r in 0..3 {
                assert!((j[(r, k)] - v[r]).abs() < 1e-8, "linear J[{r},{k}]");
                assert!((j[(r + 3, k)] - omega[r]).abs() < 1e-8, "angular J[{},{k}]", r + 3);
            }
        }
        // J̇q̇ = d/dt (J(q(t)) q̇) along q(t) = q + t q̇
        let qp: Vec<f64> = q.iter().zip(&dq).map(|(a, b)| a + h * b).collect();
        let qm: Vec<f64> = q.iter().zip(&dq).map(|(a, b)| a - h * b).collect();
        let dqv = nalgebra::SVector::<f64, 7>::from_column_slice(&dq);
        dynamics::jacobian(&model, &mut data, &qp).unwrap();
        let vp = data.jacobian.matrix * dqv;
        dynamics::jacobian(&model, &mut data, &qm).unwrap();
        let vm = data.jacobian.matrix * dqv;
        let fd = (vp - vm) / (2.0 * h);
        dynamics::coriolis(&model, &mut data, &q, &dq).unwrap();
        assert!((fd - data.jdot_qdot).abs().max() < 1e-7, "J̇q̇ {:?} vs {:?}", fd, data.jdot_qdot);
    }
}

#[test]
fn operational_space_identities() {
    let model = panda();
    let mut data = DynamicsData7::new(&model).unwrap();
    let mut rng = Rng::new(3);
    for _ in 0..SWEEP {
        let q = random_q(&model, &mut rng);
        let dq = random_vec(7, 1.0, &mut rng);
        dynamics::pipeline(&model, &mut data, &q, &dq).unwrap();
        if data.conditioning.damped {
            continue;
        }
        let j = data.jacobian.matrix;
        let jjbar = j * data.jbar;
        assert!((jjbar - nalgebra::Matrix6::identity()).abs().max() < 1e-9, "J·J̄ = I");
        let ntjt = data.nullspace_t * j.transpose();
        assert!(ntjt.abs().max() < 1e-9, "Nᵀ·Jᵀ = 0");
        let nt = data.nullspace_t;
        assert!((nt * nt - nt).abs().max() < 1e-9, "Nᵀ idempotent");
        // Λ against a dense inverse of J M⁻¹ Jᵀ
        let minv = data.mass_matrix.try_inverse().unwrap();
        let dense = (j * minv * j.transpose()).try_inverse().unwrap();
        let scale = dense.abs().max().max(1.0);
        assert!((dense - data.task_inertia).abs().max() / scale < 1e-9);
        // null-space torques cause no task acceleration: J M⁻¹ Nᵀ τ0 = 0
        let tau0 = nalgebra::SVector::<f64, 7>::from_column_slice(&random_vec(7, 5.0, &mut rng));
        let acc = j * minv * (nt * tau0);
        assert!(acc.abs().max() < 1e-9, "task acceleration from null-space torque: {acc:?}");
    }
}

#[test]
fn fixed_and_general_paths_agree_bitwise() {
    let model = panda();
    let mut d7 = DynamicsData::<U7>::new(&model).unwrap();
    let mut dn = DynamicsData::<Dyn>::new(&model).unwrap();
    let mut rng = Rng::new(4);
    for _ in 0..10 {
        let q = random_q(&model, &mut rng);
        let dq = random_vec(7, 1.0, &mut rng);
        dynamics::pipeline(&model, &mut d7, &q, &dq).unwrap();
        dynamics::pipeline(&model, &mut dn, &q, &dq).unwrap();
        assert_eq!(d7.mass_matrix.as_slice(), dn.mass_matrix.as_slice());
        assert_eq!(d7.jbar.as_slice(), dn.jbar.as_slice());
        assert_eq!(d7.coriolis_torque.as_slice(), dn.coriolis_torque.as_slice());
    }
}

#[test]
fn load_set_then_cleared_restores_gravity_exactly() {
    let mut model = panda();
    let mut data = DynamicsData7::new(&model).unwrap();
    dynamics::gravity(&model, &mut data, &Q_READY).unwrap();
    let baseline = data.gravity_torque;
    let load = Inertia::new(1.2, nalgebra::Vector3::new(0.0, 0.02, 0.1), nalgebra::Matrix3::from_diagonal_element(1e-3));
    model.set_load(load).unwrap();
    dynamics::gravity(&model, &mut data, &Q_READY).unwrap();
    let loaded = data.gravity_torque;
    // a 1.2 kg load ~0.5 m out from joint 2 adds several N·m there
    assert!((loaded - baseline).abs().max() > 1.0);
    // the load's effect equals that of a point mass carried by the tip: Jᵀ·(m·(−g)) + moment of its offset
    model.set_load(Inertia::zero()).unwrap();
    dynamics::gravity(&model, &mut data, &Q_READY).unwrap();
    assert_eq!(data.gravity_torque, baseline, "clearing the load restores g(q) bit for bit");

    // the end-effector payload is one place too: a bare flange differs, the hand restores it
    let hand = *model.end_effector();
    model.set_end_effector(Inertia::zero()).unwrap();
    dynamics::gravity(&model, &mut data, &Q_READY).unwrap();
    assert!((data.gravity_torque - baseline).abs().max() > 0.5);
    model.set_end_effector(hand).unwrap();
    dynamics::gravity(&model, &mut data, &Q_READY).unwrap();
    assert_eq!(data.gravity_torque, baseline);
    // invalid payloads are refused and change nothing
    let bad = Inertia::new(-1.0, nalgebra::Vector3::zeros(), nalgebra::Matrix3::zeros());
    assert!(model.set_load(bad).is_err());
    dynamics::gravity(&model, &mut data, &Q_READY).unwrap();
    assert_eq!(data.gravity_torque, baseline);
}

#[test]
fn load_gravity_matches_jacobian_transpose_of_its_weight() {
    // A point load at the flange origin adds exactly Jᵀ·[m·g_up; 0] to g(q).
    let mut model = panda();
    let mut data = DynamicsData7::new(&model).unwrap();
    let q = [0.3, -0.4, 0.2, -2.1, 0.5, 1.7, -0.3];
    dynamics::gravity(&model, &mut data, &q).unwrap();
    let base = data.gravity_torque;
    let m = 0.9;
    model.set_load(Inertia::new(m, nalgebra::Vector3::zeros(), nalgebra::Matrix3::zeros())).unwrap();
    dynamics::gravity(&model, &mut data, &q).unwrap();
    dynamics::jacobian(&model, &mut data, &q).unwrap();
    let wrench = nalgebra::Vector6::new(0.0, 0.0, m * 9.81, 0.0, 0.0, 0.0);
    let expected = data.jacobian.matrix.transpose() * wrench;
    assert!((data.gravity_torque - base - expected).abs().max() < 1e-12);
}

#[test]
fn mimic_joint_equals_reduced_full_model() {
    use teleskill::urdf::{load_chain, ChainOptions};
    let with_mimic = load_chain(MIMIC_URDF, &ChainOptions { tip: "tip".into(), ..Default::default() }).unwrap();
    assert_eq!(with_mimic.nq(), 2);
    assert_eq!(with_mimic.n_bodies(), 3);
    // the same robot with the mimic relation removed: 3 independent joints
    let free_text = MIMIC_URDF.replace(r#"<mimic joint="b" multiplier="-0.5" offset="0.2"/>"#, "");
    let free = load_chain(&free_text, &ChainOptions { tip: "tip".into(), ..Default::default() }).unwrap();
    assert_eq!(free.nq(), 3);
    let mut dm = DynamicsData::<Dyn>::new(&with_mimic).unwrap();
    let mut df = DynamicsData::<Dyn>::new(&free).unwrap();
    // G maps the 2 coordinates to 3 joint rates: q_c = −0.5 q_b + 0.2
    let g = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.0, -0.5]);
    let mut rng = Rng::new(5);
    for _ in 0..20 {
        let q = [rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0)];
        let dq = [rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)];
        let qf = [q[0], q[1], -0.5 * q[1] + 0.2];
        let dqf = g.clone() * DVector::from_column_slice(&dq);
        dynamics::mass_matrix(&with_mimic, &mut dm, &q).unwrap();
        dynamics::mass_matrix(&free, &mut df, &qf).unwrap();
        let reduced = g.transpose() * &df.mass_matrix * &g;
        assert!((reduced - &dm.mass_matrix).abs().max() < 1e-12);
        dynamics::gravity(&with_mimic, &mut dm, &q).unwrap();
        dynamics::gravity(&free, &mut df, &qf).unwrap();
        assert!((g.transpose() * &df.gravity_torque - &dm.gravity_torque).abs().max() < 1e-12);
        dynamics::coriolis(&with_mimic, &mut dm, &q, &dq).unwrap();
        dynamics::coriolis(&free, &mut df, &qf, dqf.as_slice()).unwrap();
        assert!((g.transpose() * &df.coriolis_torque - &dm.coriolis_torque).abs().max() < 1e-12);
        dynamics::jacobian(&with_mimic, &mut dm, &q).unwrap();
        dynamics::jacobian(&free, &mut df, &qf).unwrap();
        assert!((&df.jacobian.matrix * &g - &dm.jacobian.matrix).abs().max() < 1e-12);
    }
}

#[test]
fn frames_follow_their_bodies() {
    let model = panda();
    let mut data = DynamicsData7::new(&model).unwrap();
    dynamics::forward_kinematics(&model, &mut data, &Q_READY).unwrap();
    let flange = dynamics::frame_pose(&model, &data, model.frame_index("panda_link8").unwrap()).unwrap();
    assert!((flange.p - data.o_t_tip.p).norm() < 1e-15);
    let tcp = dynamics::frame_pose(&model, &data, model.frame_index("panda_hand_tcp").unwrap()).unwrap();
    // the TCP is 0.1034 m further along the flange z axis
    assert!(((tcp.p - flange.p) - flange.r.column(2) * 0.1034).norm() < 1e-12);
    // at the ready pose the flange points down
    assert!((flange.r.column(2) - nalgebra::Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
    assert!(dynamics::frame_pose(&model, &data, 999).is_err());
}

#[test]
fn end_effector_jacobian_is_rotated_base_jacobian() {
    let model = panda();
    let mut data = DynamicsData7::new(&model).unwrap();
    dynamics::jacobian(&model, &mut data, &Q_READY).unwrap();
    let mut jee = data.new_jacobian_end_effector();
    data.jacobian_end_effector(&mut jee);
    let mut back = data.jacobian.clone();
    jee.to_base(&data.o_t_tip, &mut back);
    assert!((back.matrix - data.jacobian.matrix).abs().max() < 1e-15);
    // the EE-frame linear rows are Rᵀ times the base ones
    let rt = data.o_t_tip.r.transpose();
    let lin = rt * data.jacobian.matrix.fixed_rows::<3>(0);
    assert!((lin - jee.matrix.fixed_rows::<3>(0)).abs().max() < 1e-15);
}
