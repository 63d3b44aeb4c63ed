//! The loop core against the plain controller, the built-in simulator and its own contract:
//! start-up, frames, every phase transition, non-finite and stale states.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use teleskill::dynamics::{frame_pose, pipeline, DynamicsData7};
use teleskill::panda::{panda, Q_READY};
use teleskill::spatial::Pose;
use teleskill_control::bridge::TargetBridge;
use teleskill_control::{ControlInput, ControlOutput, Mode, SimConfig, Simulator, Status, TaskController, Vector6, Vector7};
use teleskill_robot::*;

const DT: f64 = 1e-3;

fn state_of(sim: &Simulator) -> RobotState {
    let mut s = RobotState::at_rest(sim.time, [0.0; 7]);
    s.q.copy_from_slice(sim.q.as_slice());
    s.dq.copy_from_slice(sim.dq.as_slice());
    let (r, p) = sim.tip();
    s.o_t_ee = pose_to_column_major(&Pose::new(*r, *p));
    s
}

/// A core on the built-in Panda simulator (which adds gravity itself, like a Franka).
struct Rig {
    core: RobotLoop,
    sim: Simulator,
    out: LoopOutput,
    last_tau: [f64; 7],
    max_delta: f64,
}

impl Rig {
    fn new(cfg: LoopConfig) -> Rig {
        let model = panda();
        let sim = Simulator::new(&model, SimConfig::default(), &Q_READY).unwrap();
        let core = RobotLoop::new(&model, cfg).unwrap();
        Rig { core, sim, out: LoopOutput::default(), last_tau: [0.0; 7], max_delta: 0.0 }
    }
    fn started() -> Rig {
        let mut r = Rig::new(LoopConfig::franka(&panda()));
        r.core.start(&state_of(&r.sim)).unwrap();
        r
    }
    fn cycle(&mut self) -> Phase {
        let st = state_of(&self.sim);
        let phase = self.core.step(&st, &mut self.out);
        for i in 0..7 {
            assert!(self.out.tau[i].is_finite());
            self.max_delta = self.max_delta.max((self.out.tau[i] - self.last_tau[i]).abs());
        }
        self.last_tau = self.out.tau;
        self.sim.step(&Vector7::from_column_slice(&self.out.tau)).unwrap();
        phase
    }
    fn run(&mut self, n: usize) {
        for _ in 0..n {
            self.cycle();
        }
    }
    fn position(&self) -> Vector3<f64> {
        *self.sim.tip().1
    }
}

#[test]
fn idle_sends_zero_and_changes_nothing() {
    let mut r = Rig::new(LoopConfig::franka(&panda()));
    let mut s = state_of(&r.sim);
    s.tau_j_d = [5.0; 7];
    assert_eq!(r.core.step(&s, &mut r.out), Phase::Idle);
    assert_eq!(r.out.tau, [0.0; 7]);
    assert!(r.out.controller_status.is_none());
    assert_eq!(r.core.set_impedance_target(&[0.4, 0.0, 0.4], &[0.0, 1.0, 0.0, 0.0]), Err(LoopError::WrongPhase(Phase::Idle)));
    assert_eq!(r.core.recover(&s), Err(LoopError::WrongPhase(Phase::Idle)));
}

#[test]
fn start_up_seeds_from_tau_j_d_not_tau_j() {
    let model = panda();
    let mut core = RobotLoop::new(&model, LoopConfig::franka(&model)).unwrap();
    let mut d = DynamicsData7::new(&model).unwrap();
    let q0 = [0.0, 0.4, 0.0, -1.6, 0.0, 2.0, 0.8];
    pipeline(&model, &mut d, &q0, &[0.0; 7]).unwrap();
    let mut s = RobotState::at_rest(12.345, q0);
    // what a Franka reports after a previous controller ended: measured torque carries gravity
    // (≈ −30 N·m on joint 2 at the ready pose), the last command does not
    for i in 0..7 {
        s.tau_j[i] = d.gravity_torque[i] + 0.3;
        s.tau_j_d[i] = [2.0, -3.0, 1.0, 4.0, -0.5, 0.8, 0.2][i];
    }
    assert!(s.tau_j[1].abs() > 15.0, "gravity on joint 2 {}", s.tau_j[1]);
    core.start(&s).unwrap();
    assert_eq!(core.phase(), Phase::Running);
    assert_eq!(core.mode(), ModeKind::Hold);
    let mut out = LoopOutput::default();
    let mut prev = s.tau_j_d;
    for k in 0..200 {
        s.time += DT;
        core.step(&s, &mut out);
        for i in 0..7 {
            // never more than one rate-limit step from the last command, starting at tau_J_d
            assert!((out.tau[i] - prev[i]).abs() <= 0.9 + 1e-12, "cycle {k} joint {i}: {} → {}", prev[i], out.tau[i]);
        }
        if k == 0 {
            // far from the measured torque where gravity is large (a seed from tau_J would be there)
            assert!((out.tau[1] - s.tau_j[1]).abs() > 10.0, "{} vs tau_J {}", out.tau[1], s.tau_j[1]);
        }
        prev = out.tau;
    }
    // target = current pose: at rest at the start pose the command decays to ≈0 (no gravity
    // in it: the robot adds g itself)
    let n: f64 = out.tau.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(n < 0.5, "hold torque at the start pose should be ≈0 without g, got {:?}", out.tau);
    assert!(out.tracking_error < 1e-9);
}

#[test]
fn gravity_convention_decides_whether_g_is_sent() {
    let model = panda();
    let mut d = DynamicsData7::new(&model).unwrap();
    pipeline(&model, &mut d, &Q_READY, &[0.0; 7]).unwrap();
    let cfg = LoopConfig { gravity: GravityConvention::CommandIncludesGravity, ..LoopConfig::franka(&model) };
    let mut core = RobotLoop::new(&model, cfg).unwrap();
    let mut s = RobotState::at_rest(0.0, Q_READY);
    // the bare plant's last command held it: it contained g
    s.tau_j_d.copy_from_slice(d.gravity_torque.as_slice());
    core.start(&s).unwrap();
    let mut out = LoopOutput::default();
    s.time += DT;
    core.step(&s, &mut out);
    for i in 0..7 {
        assert!((out.tau[i] - d.gravity_torque[i]).abs() < 1e-6, "joint {i}: {} vs g {}", out.tau[i], d.gravity_torque[i]);
    }
}

#[test]
fn identical_torques_to_the_plain_controller() {
    let model = panda();
    let cfg = LoopConfig::franka(&model);
    let mut core = RobotLoop::new(&model, cfg.clone()).unwrap();
    let mut plain = TaskController::new(&model, cfg.controller.clone()).unwrap();
    let mut sim = Simulator::new(&model, SimConfig::default(), &Q_READY).unwrap();
    let s0 = state_of(&sim);
    core.start(&s0).unwrap();
    let (r, p) = sim.tip();
    let (p0, o0) = (*p, teleskill_control::orientation::quaternion_from_matrix(r));
    let mut bridge = TargetBridge::new(cfg.bridge.clone(), p0, o0).unwrap();
    let mut input = ControlInput::at_rest(&Q_READY, p0, o0);
    input.posture = Some(Vector7::from_column_slice(&Q_READY));
    let mut out = LoopOutput::default();
    let mut pout = ControlOutput::default();
    let goal = p0 + Vector3::new(0.05, -0.03, -0.04);
    let goal_o = UnitQuaternion::from_euler_angles(0.2, 0.0, 0.1) * o0;
    let g = goal_o.quaternion();
    for k in 0..1500 {
        let s = state_of(&sim);
        if k == 300 {
            core.set_impedance_target(&[goal.x, goal.y, goal.z], &[g.w, g.i, g.j, g.k]).unwrap();
            bridge.set_target(goal, goal_o);
        }
        if k >= 300 {
            let r = bridge.step(DT);
            input.target_position = r.position;
            input.target_orientation = r.orientation;
            input.target_velocity = r.velocity;
            input.target_acceleration = r.acceleration;
        }
        input.time = s.time;
        input.target_time = s.time;
        input.q = sim.q;
        input.dq = sim.dq;
        core.step(&s, &mut out);
        let st = plain.step(&input, &mut pout);
        assert_eq!(out.controller_status, Some(st));
        for i in 0..7 {
            assert_eq!(out.tau[i].to_bits(), pout.tau[i].to_bits(), "cycle {k} joint {i}");
        }
        sim.step(&Vector7::from_column_slice(&out.tau)).unwrap();
    }
    // and the step was actually taken
    assert!((*sim.tip().1 - goal).norm() < 0.01, "{}", (*sim.tip().1 - goal).norm());
}

#[test]
fn impedance_step_settles_on_the_simulator() {
    let mut r = Rig::started();
    r.run(50);
    let p0 = r.position();
    let (_, o0) = r.core.controlled_pose(&Q_READY).unwrap();
    let goal = p0 + Vector3::new(0.05, 0.0, 0.0);
    let goal_o = UnitQuaternion::from_euler_angles(0.0, 0.0, 20f64.to_radians()) * o0;
    let g = goal_o.quaternion();
    r.core.set_impedance_target(&[goal.x, goal.y, goal.z], &[g.w, g.i, g.j, g.k]).unwrap();
    r.run(3000);
    assert_eq!(r.core.phase(), Phase::Running);
    assert!((r.position() - goal).norm() < 2e-3, "{}", (r.position() - goal).norm());
    let (_, o) = r.core.controlled_pose(&r.sim.q.as_slice().try_into().unwrap()).unwrap();
    assert!(o.angle_to(&goal_o) < 0.01, "{}", o.angle_to(&goal_o));
    assert!(r.max_delta <= 0.9 + 1e-12, "torque rate {}", r.max_delta);
}

#[test]
fn every_phase_transition() {
    let mut r = Rig::started();
    r.run(20);
    let p = r.position();
    let q = [0.0, 1.0, 0.0, 0.0];
    // Running: every mode command is accepted
    r.core.set_impedance_target(&[p.x, p.y, p.z - 0.01], &q).unwrap();
    r.run(10);
    assert_eq!(r.out.mode, ModeKind::Impedance);
    r.core.set_hybrid(&[p.x, p.y, p.z], &q, &[0.0; 6]).unwrap();
    r.run(10);
    assert_eq!((r.out.mode, r.out.control.blend < 1.0), (ModeKind::Hybrid, true));
    r.core.set_follow_target(&[p.x, p.y, p.z], &q, r.sim.time).unwrap();
    r.run(10);
    assert_eq!(r.out.mode, ModeKind::Follow);
    assert_eq!(r.core.set_skill(None), Err(LoopError::NoSkill));
    r.core.set_hold().unwrap();
    r.run(10);
    assert_eq!((r.out.phase, r.out.mode), (Phase::Running, ModeKind::Hold));
    // Running → CompliantStop (requested): ramps down, refuses modes, latched
    r.core.request_stop();
    r.run(10);
    assert_eq!((r.out.phase, r.out.stop_reason), (Phase::CompliantStop, StopReason::Requested));
    assert_eq!(r.out.controller_status, Some(Status::RampingDown));
    assert_eq!(r.core.set_hold(), Err(LoopError::WrongPhase(Phase::CompliantStop)));
    r.run(600);
    assert_eq!(r.out.controller_status, Some(Status::Stopped));
    // CompliantStop → Recovered → Running
    let s = state_of(&r.sim);
    assert_eq!(r.core.start(&s), Err(LoopError::WrongPhase(Phase::CompliantStop)));
    r.core.recover(&s).unwrap();
    r.run(10);
    assert_eq!((r.out.phase, r.out.mode, r.out.stop_reason), (Phase::Recovered, ModeKind::Hold, StopReason::None));
    assert_eq!(r.out.controller_status, Some(Status::Working));
    r.core.set_hold().unwrap();
    r.run(10);
    assert_eq!(r.out.phase, Phase::Running);
    // Running → Error (driver) → Recovered
    r.core.report_error();
    r.run(10);
    assert_eq!((r.out.phase, r.out.stop_reason), (Phase::Error, StopReason::RobotError));
    assert_eq!(r.core.set_impedance_target(&[p.x, p.y, p.z], &q), Err(LoopError::WrongPhase(Phase::Error)));
    r.core.recover(&state_of(&r.sim)).unwrap();
    assert_eq!(r.core.phase(), Phase::Recovered);
    // Recovered → Running by a mode; → Idle by shutdown
    r.core.set_impedance_target(&[p.x, p.y, p.z], &q).unwrap();
    assert_eq!(r.core.phase(), Phase::Running);
    assert_eq!(r.core.recover(&state_of(&r.sim)), Err(LoopError::WrongPhase(Phase::Running)));
    r.core.shutdown();
    assert_eq!(r.cycle(), Phase::Idle);
    assert_eq!(r.out.tau, [0.0; 7]);
    assert!(r.max_delta <= 0.9 + 1e-12);
}

#[test]
fn contact_limit_is_a_compliant_stop() {
    let mut r = Rig::started();
    r.run(10);
    let mut s = state_of(&r.sim);
    s.o_f_ext_hat_k = [0.0, 0.0, 100.0, 0.0, 0.0, 0.0];
    s.time += 1e-4;
    r.core.step(&s, &mut r.out);
    assert_eq!((r.out.phase, r.out.stop_reason), (Phase::CompliantStop, StopReason::ContactLimit));
}

#[test]
fn non_finite_state_is_a_compliant_stop_that_ramps() {
    let mut r = Rig::started();
    let p = r.position();
    r.core.set_impedance_target(&[p.x + 0.05, p.y, p.z], &[0.0, 1.0, 0.0, 0.0]).unwrap();
    r.run(400); // mid-motion
    let before = r.last_tau;
    assert!(before.iter().any(|v| v.abs() > 1.0), "moving: {before:?}");
    let mut s = state_of(&r.sim);
    s.q[3] = f64::NAN;
    let phase = r.core.step(&s, &mut r.out);
    assert_eq!((phase, r.out.stop_reason), (Phase::CompliantStop, StopReason::NonFiniteState));
    for i in 0..7 {
        assert!(r.out.tau[i].is_finite() && (r.out.tau[i] - before[i]).abs() <= 0.9 + 1e-12);
    }
    r.last_tau = r.out.tau;
    // the state comes back: the ramp-down continues on it, smoothly, to the damping hold
    let mut norms = vec![];
    for _ in 0..700 {
        r.cycle();
        norms.push(r.out.control.ramp);
    }
    assert!(r.max_delta <= 0.9 + 1e-12);
    assert!(norms.windows(2).all(|w| w[1] <= w[0]), "ramp is monotone");
    assert_eq!(r.out.controller_status, Some(Status::Stopped));
    assert_eq!(r.out.phase, Phase::CompliantStop);
}

#[test]
fn stale_states_repeat_the_command_then_stop() {
    let model = panda();
    let cfg = LoopConfig { max_repeated_states: 5, ..LoopConfig::franka(&model) };
    let mut core = RobotLoop::new(&model, cfg).unwrap();
    let mut s = RobotState::at_rest(1.0, Q_READY);
    core.start(&s).unwrap();
    let mut out = LoopOutput::default();
    s.time += DT;
    core.step(&s, &mut out);
    let sent = out.tau;
    for k in 1..5 {
        assert_eq!(core.step(&s, &mut out), Phase::Running, "repeat {k}");
        assert_eq!(out.tau, sent);
        assert!(out.controller_status.is_none());
    }
    assert_eq!(core.step(&s, &mut out), Phase::CompliantStop);
    assert_eq!(out.stop_reason, StopReason::StaleState);
    // a gap longer than max_state_gap: stale as well
    let mut core = RobotLoop::new(&model, LoopConfig::franka(&model)).unwrap();
    let mut s = RobotState::at_rest(1.0, Q_READY);
    core.start(&s).unwrap();
    s.time += 0.03; // a 30 ms stall is survived
    assert_eq!(core.step(&s, &mut out), Phase::Running);
    s.time += 0.2;
    assert_eq!(core.step(&s, &mut out), Phase::CompliantStop);
    assert_eq!(out.stop_reason, StopReason::StaleState);
}

#[test]
fn tcp_frame_from_f_t_ee_equals_the_urdf_frame() {
    let model = panda();
    let mut d = DynamicsData7::new(&model).unwrap();
    pipeline(&model, &mut d, &Q_READY, &[0.0; 7]).unwrap();
    let flange = frame_pose(&model, &d, model.tip).unwrap();
    let tcp = frame_pose(&model, &d, model.frame_index("panda_hand_tcp").unwrap()).unwrap();
    // libfranka's F_T_EE of the Franka Hand: flange → TCP
    let f_t_ee = pose_to_column_major(&flange.inverse().compose(&tcp));
    assert!((f_t_ee[14] - 0.1034).abs() < 1e-12, "{f_t_ee:?}");
    let by_matrix = model_with_controlled_frame(&model, &ControlledFrame::FlangeToEe(f_t_ee)).unwrap();
    let by_name = model_with_controlled_frame(&model, &ControlledFrame::Named("panda_hand_tcp".into())).unwrap();
    let q = [0.3, -0.5, 0.2, -2.0, 0.4, 1.9, -0.3];
    let mut a = DynamicsData7::new(&by_matrix).unwrap();
    let mut b = DynamicsData7::new(&by_name).unwrap();
    pipeline(&by_matrix, &mut a, &q, &[0.1; 7]).unwrap();
    pipeline(&by_name, &mut b, &q, &[0.1; 7]).unwrap();
    pipeline(&model, &mut d, &q, &[0.1; 7]).unwrap();
    assert!((a.o_t_tip.p - b.o_t_tip.p).norm() < 1e-12 && (a.o_t_tip.r - b.o_t_tip.r).amax() < 1e-12);
    assert!((a.jacobian.matrix - b.jacobian.matrix).amax() < 1e-12);
    // the payload stays where it is physically: M and g do not depend on the controlled frame
    assert!((a.mass_matrix - d.mass_matrix).amax() < 1e-12);
    assert!((a.gravity_torque - d.gravity_torque).amax() < 1e-12);
    // 0.1034 m from the flange along its z
    let flange_q = frame_pose(&model, &d, model.tip).unwrap();
    assert!(((a.o_t_tip.p - flange_q.p).norm() - 0.1034).abs() < 1e-12);
    // the core targets that frame: its pose at start matches O_T_EE of the TCP
    let cfg = LoopConfig { frame: ControlledFrame::FlangeToEe(f_t_ee), ..LoopConfig::franka(&model) };
    let mut core = RobotLoop::new(&model, cfg).unwrap();
    let mut s = RobotState::at_rest(0.0, q);
    s.o_t_ee = pose_to_column_major(&a.o_t_tip);
    core.start(&s).unwrap();
    assert!(core.start_frame_mismatch() < 1e-12);
    let mut s2 = s;
    s2.o_t_ee = pose_to_column_major(&flange_q);
    core.report_error();
    core.recover(&s2).unwrap();
    assert!((core.start_frame_mismatch() - 0.1034).abs() < 1e-9);
    // bad frames are refused
    let mut bad = f_t_ee;
    bad[3] = 0.5;
    assert!(matches!(
        RobotLoop::new(&model, LoopConfig { frame: ControlledFrame::FlangeToEe(bad), ..LoopConfig::franka(&model) }),
        Err(LoopError::Frame(FrameError::Transform(TransformError::LastRow)))
    ));
    assert!(matches!(
        model_with_controlled_frame(&model, &ControlledFrame::Named("panda_link3".into())),
        Err(FrameError::NotOnLastBody(_))
    ));
    assert!(matches!(model_with_controlled_frame(&model, &ControlledFrame::Named("nope".into())), Err(FrameError::Unknown(_))));
}

fn line_skill(start: Vector3<f64>, o: UnitQuaternion<f64>, d: Vector3<f64>) -> teleskill_skills::CartesianModel {
    // a minimum-jerk demonstration of 1.5 s
    let n = 1501;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * DT).collect();
    let pos = t
        .iter()
        .map(|&ti| {
            let s = ti / 1.5;
            start + d * (10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5))
        })
        .collect();
    let q: Quaternion<f64> = *o.quaternion();
    let demo = teleskill_skills::demo::Demo::new(t, pos, Some(vec![q; n])).unwrap();
    teleskill_skills::learn::fit_cartesian(&demo, &teleskill_skills::LearnConfig::default()).unwrap()
}

#[test]
fn skill_playback_tracks_the_dmp() {
    let mut r = Rig::started();
    r.run(20);
    let p0 = r.position();
    let (_, o0) = r.core.controlled_pose(&Q_READY).unwrap();
    r.core.load_skill(line_skill(p0, o0, Vector3::new(0.0, 0.1, -0.05))).unwrap();
    r.core.set_skill(None).unwrap();
    let mut worst: f64 = 0.0;
    for _ in 0..2500 {
        r.cycle();
        worst = worst.max(r.out.tracking_error);
    }
    assert_eq!(r.out.mode, ModeKind::Skill);
    assert!(r.out.skill_time > 1.0);
    assert!((r.position() - (p0 + Vector3::new(0.0, 0.1, -0.05))).norm() < 2e-3, "{}", (r.position() - p0).norm());
    assert!(worst < 2e-3, "tracking {worst}");
    assert!(r.max_delta <= 0.9 + 1e-12);
}

#[test]
fn invalid_commands_are_refused_without_change() {
    let mut r = Rig::started();
    r.run(5);
    assert!(matches!(r.core.set_impedance_target(&[f64::NAN, 0.0, 0.4], &[1.0, 0.0, 0.0, 0.0]), Err(LoopError::InvalidInput(_))));
    assert!(matches!(r.core.set_impedance_target(&[0.4, 0.0, 0.4], &[0.0, 0.0, 0.0, 0.0]), Err(LoopError::InvalidInput(_))));
    assert!(matches!(r.core.set_hybrid(&[0.4, 0.0, 0.4], &[1.0, 0.0, 0.0, 0.0], &[f64::INFINITY; 6]), Err(LoopError::InvalidInput(_))));
    assert_eq!(r.core.mode(), ModeKind::Hold);
    let mut bad = state_of(&r.sim);
    bad.tau_j_d[0] = f64::NAN;
    r.core.report_error();
    assert!(matches!(r.core.recover(&bad), Err(LoopError::InvalidInput(_))));
    assert_eq!(r.core.phase(), Phase::Error);
    let model = panda();
    assert!(matches!(RobotLoop::new(&model, LoopConfig { max_state_gap: 0.0, ..LoopConfig::franka(&model) }), Err(LoopError::Config(_))));
    let mut c = LoopConfig::franka(&model);
    c.controller.safety.tau_rate_max = f64::NAN;
    assert!(matches!(RobotLoop::new(&model, c), Err(LoopError::Config(_))));
    let _ = (Mode::Impedance, Vector6::zeros());
}

#[test]
fn fr3_limits_reach_the_safety_layer() {
    let model = teleskill::fr3::fr3();
    let core = RobotLoop::new(&model, LoopConfig::franka(&model)).unwrap();
    let s = &core.config().controller.safety;
    assert_eq!(s.joint_upper[3], -0.1518);
    assert_eq!((s.joint_lower[5], s.joint_upper[5]), (0.5445, 4.5169));
    let n = &core.config().controller.nullspace;
    assert_eq!((n.joint_lower[0], n.joint_upper[0]), (-2.7437, 2.7437));
}
