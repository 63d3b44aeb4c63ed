//! The bilateral rig of thesis Fig. 3.9 in software: a 3-axis stylus (point mass with the
//! device's force limit) held by an operator hand (a spring–damper to a scripted hand
//! position), the leader and follower ends over two simulated links, and the follower — the
//! default impedance controller on the built-in Panda simulator pressing on a wall.
//! Used by the tests, the benchmark and the `teleskill teleop` simulator app.

use crate::follower::{FollowerConfig, FollowerSide, FollowerStatus};
use crate::leader::{LeaderConfig, LeaderOutput, LeaderSide};
use crate::network::{Link, LinkConfig};
use crate::packet::{FeedbackPacket, TargetPacket};
use crate::passivity::PassivityConfig;
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, PlaneContact, SimConfig, Simulator, Status, TaskController, Vector7};

/// Rig settings; [`RigConfig::default`] is the setting of the issue: stylus 0.08 kg and
/// 3.3 N (Touch), hand 300 N/m and 7 N·s/m, force scale 0.2, a 20 kN/m wall 2 cm below the
/// start pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigConfig {
    pub stylus_mass: f64,
    pub max_force: f64,
    pub hand_stiffness: f64,
    pub hand_damping: f64,
    pub force_scale: f64,
    pub position_scale: f64,
    /// Wall: distance below the start pose [m], stiffness [N/m], damping [N·s/m].
    pub wall_depth: f64,
    pub wall_stiffness: f64,
    pub wall_damping: f64,
    /// Round-trip delay [s] (split evenly), jitter fraction, loss probability, seed.
    pub round_trip: f64,
    pub jitter: f64,
    pub loss: f64,
    pub seed: u64,
    pub passivity: PassivityConfig,
}

impl Default for RigConfig {
    fn default() -> Self {
        RigConfig {
            stylus_mass: 0.08,
            max_force: 3.3,
            hand_stiffness: 300.0,
            hand_damping: 7.0,
            force_scale: 0.2,
            position_scale: 1.0,
            wall_depth: 0.02,
            wall_stiffness: 2.0e4,
            wall_damping: 300.0,
            round_trip: 0.0,
            jitter: 0.0,
            loss: 0.0,
            seed: 7,
            passivity: PassivityConfig::default(),
        }
    }
}

/// The rotational half of the rig, for a leader that renders torque (a 6-axis device): the
/// gimbal is a rigid body with one rotational inertia held by the operator's wrist (a
/// rotational spring–damper to a scripted hand orientation), and the follower's tool meets a
/// stiff *rotational* contact: beyond `wall_angle` of rotation about the robot base z axis
/// (from the start orientation) the environment applies the torque
/// m_z = −max(k_w·(θ_z − θ_wall) + d_w·ω_z, 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationConfig {
    /// Gimbal rotational inertia [kg·m²] and the device torque limit [N·m].
    pub gimbal_inertia: f64,
    pub max_torque: f64,
    /// Operator wrist stiffness [N·m/rad] and damping [N·m·s/rad].
    pub hand_stiffness: f64,
    pub hand_damping: f64,
    /// Torque scale k_t and orientation scale s_o of the mapping [-].
    pub torque_scale: f64,
    pub orientation_scale: f64,
    /// Rotational contact: angle about base z [rad], stiffness [N·m/rad], damping [N·m·s/rad].
    pub wall_angle: f64,
    pub wall_stiffness: f64,
    pub wall_damping: f64,
}

impl Default for RotationConfig {
    /// A gimbal of 5.3·10⁻⁴ kg·m² held at 2 N·m/rad and 0.045 N·m·s/rad (the same ≈ 10 Hz,
    /// ζ ≈ 0.7 grip as the translational hand), torque scale 0.02, a 0.5 N·m device, and a
    /// 2000 N·m/rad rotational stop 0.1 rad from the start (13× the controller's 150 N·m/rad).
    fn default() -> Self {
        RotationConfig {
            gimbal_inertia: 5.3e-4,
            max_torque: 0.5,
            hand_stiffness: 2.0,
            hand_damping: 0.045,
            torque_scale: 0.02,
            orientation_scale: 1.0,
            wall_angle: 0.1,
            wall_stiffness: 2000.0,
            wall_damping: 5.0,
        }
    }
}

impl RotationConfig {
    pub fn validate(&self) -> Result<(), String> {
        let pos = [self.gimbal_inertia, self.max_torque, self.hand_stiffness, self.torque_scale, self.orientation_scale, self.wall_stiffness];
        let nonneg = [self.hand_damping, self.wall_damping];
        if pos.iter().all(|v| v.is_finite() && *v > 0.0) && nonneg.iter().all(|v| v.is_finite() && *v >= 0.0) && self.wall_angle.is_finite() {
            Ok(())
        } else {
            Err("rotation rig config: a value is non-finite or out of range".into())
        }
    }
}

struct Gimbal {
    cfg: RotationConfig,
    orientation: UnitQuaternion<f64>,
    angular_velocity: Vector3<f64>,
    start: UnitQuaternion<f64>,
}

/// One tick's worth of signals (for traces and plots).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RigSample {
    pub time: f64,
    /// Stylus position and velocity (leader base) [m, m/s], hand position [m].
    pub stylus: Vector3<f64>,
    pub stylus_velocity: Vector3<f64>,
    pub hand: Vector3<f64>,
    /// Device force rendered [N].
    pub device_force: Vector3<f64>,
    /// Gimbal orientation and angular velocity (leader base) and device torque [N·m]
    /// (identity and zeros without the rotational half).
    pub stylus_orientation: UnitQuaternion<f64>,
    pub stylus_angular_velocity: Vector3<f64>,
    pub device_torque: Vector3<f64>,
    /// Follower tool position [m, base], twist [m/s, rad/s], f_ext [N, N·m].
    pub follower: Vector3<f64>,
    pub follower_orientation: UnitQuaternion<f64>,
    pub follower_twist: Vector6<f64>,
    pub wrench: Vector6<f64>,
    /// Net energy through leader and environment ports [J] (≥ −2·E₀ when passive).
    pub energy: f64,
    pub follower_status: Option<FollowerStatus>,
    pub controller_status: Option<Status>,
}

/// The simulated rig. Construction allocates; [`Self::step`] does not.
pub struct BilateralRig {
    pub cfg: RigConfig,
    pub sim: Simulator,
    pub controller: TaskController,
    pub input: ControlInput,
    pub output: ControlOutput,
    pub leader: LeaderSide,
    pub follower: FollowerSide,
    pub leader_out: LeaderOutput,
    up: Link<TargetPacket>,
    down: Link<FeedbackPacket>,
    stylus: Vector3<f64>,
    stylus_velocity: Vector3<f64>,
    /// Robot tool position at the start [m, base]; the wall is `wall_depth` below it.
    pub start: Vector3<f64>,
    pub time: f64,
    pub dt: f64,
    /// While true, every leader packet is lost (a leader that went silent).
    pub drop_leader_packets: bool,
    gimbal: Option<Gimbal>,
}

impl BilateralRig {
    pub fn new(cfg: RigConfig) -> Result<Self, String> {
        Self::build(cfg, None)
    }

    /// A rig whose leader also renders torque (a 6-axis device) and whose follower meets the
    /// rotational contact of `rotation`; step it with [`Self::step6`].
    pub fn with_rotation(cfg: RigConfig, rotation: RotationConfig) -> Result<Self, String> {
        rotation.validate()?;
        Self::build(cfg, Some(rotation))
    }

    fn build(cfg: RigConfig, rotation: Option<RotationConfig>) -> Result<Self, String> {
        let model = teleskill::panda::panda();
        let q0 = teleskill::panda::Q_READY;
        let probe = Simulator::new(&model, SimConfig::default(), &q0).map_err(|e| e.to_string())?;
        let (r0, p0) = probe.tip();
        let (r0, p0) = (*r0, *p0);
        let mut plane = PlaneContact::horizontal(p0.z - cfg.wall_depth);
        plane.stiffness = cfg.wall_stiffness;
        plane.damping = cfg.wall_damping;
        let sim = Simulator::new(&model, SimConfig { plane: Some(plane), ..SimConfig::default() }, &q0).map_err(|e| e.to_string())?;
        let controller = TaskController::new(&model, ControllerConfig::panda(&model)).map_err(|e| e.to_string())?;
        let q_start = quaternion_from_matrix(&r0);
        let mut lc = LeaderConfig::touch();
        lc.max_force = cfg.max_force;
        lc.force_scale = cfg.force_scale;
        lc.position_scale = cfg.position_scale;
        lc.passivity = cfg.passivity;
        let mut fc = FollowerConfig { position_scale: cfg.position_scale, passivity: cfg.passivity, ..FollowerConfig::default() };
        if let Some(r) = rotation {
            lc.torque_scale = r.torque_scale;
            lc.max_torque = r.max_torque;
            lc.orientation_scale = r.orientation_scale;
            fc.orientation_scale = r.orientation_scale;
        }
        let link = |seed: u64| LinkConfig { delay: cfg.round_trip / 2.0, jitter: cfg.jitter, loss: cfg.loss, seed };
        // in flight: up to delay·(1 + jitter) / 1 ms packets
        let capacity = ((cfg.round_trip / 2.0 * (1.0 + cfg.jitter)) / 1e-3) as usize + 16;
        Ok(BilateralRig {
            input: ControlInput::at_rest(&q0, p0, q_start),
            output: ControlOutput::default(),
            leader: LeaderSide::new(lc).map_err(|e| e.to_string())?,
            follower: FollowerSide::new(fc, p0, q_start).map_err(|e| e.to_string())?,
            leader_out: LeaderOutput::default(),
            up: Link::new(link(cfg.seed), capacity),
            down: Link::new(link(cfg.seed.wrapping_mul(31).wrapping_add(17)), capacity),
            stylus: Vector3::zeros(),
            stylus_velocity: Vector3::zeros(),
            start: p0,
            sim,
            controller,
            cfg,
            time: 0.0,
            dt: 1e-3,
            drop_leader_packets: false,
            gimbal: rotation.map(|cfg| Gimbal { cfg, orientation: UnitQuaternion::identity(), angular_velocity: Vector3::zeros(), start: q_start }),
        })
    }

    /// Stylus position (leader base) [m].
    pub fn stylus(&self) -> Vector3<f64> {
        self.stylus
    }

    /// One 1 kHz tick with the operator's hand at `hand` moving at `hand_velocity` (leader
    /// base) and the clutch state. Fills `sample`.
    pub fn step(&mut self, hand: &Vector3<f64>, hand_velocity: &Vector3<f64>, clutch: bool, sample: &mut RigSample) {
        self.tick(hand, hand_velocity, None, clutch, sample)
    }

    /// [`Self::step`] with the operator's wrist too: the hand orientation `hand_orientation`
    /// and angular velocity `hand_angular_velocity` (leader base) pull the gimbal. On a rig
    /// built by [`Self::new`] (no rotational half) the hand orientation is ignored.
    pub fn step6(&mut self, hand: &Vector3<f64>, hand_velocity: &Vector3<f64>, hand_orientation: &UnitQuaternion<f64>, hand_angular_velocity: &Vector3<f64>, clutch: bool, sample: &mut RigSample) {
        self.tick(hand, hand_velocity, Some((hand_orientation, hand_angular_velocity)), clutch, sample)
    }

    fn tick(&mut self, hand: &Vector3<f64>, hand_velocity: &Vector3<f64>, wrist: Option<(&UnitQuaternion<f64>, &Vector3<f64>)>, clutch: bool, sample: &mut RigSample) {
        let t = self.time;
        let dt = self.dt;
        // leader: feedback in, device force out, target packet sent
        let leader = &mut self.leader;
        self.down.poll(t, |p| leader.receive(p, t));
        let pkt = match &self.gimbal {
            Some(g) => self.leader.step6(t, dt, &self.stylus, &g.orientation, &self.stylus_velocity, &g.angular_velocity, clutch, &mut self.leader_out),
            None => self.leader.step(t, dt, &self.stylus, &UnitQuaternion::identity(), &self.stylus_velocity, clutch, &mut self.leader_out),
        };
        if !self.drop_leader_packets {
            self.up.send(t, pkt);
        }
        // stylus: m·a = u + hand (semi-implicit Euler)
        let f_hand = (hand - self.stylus) * self.cfg.hand_stiffness + (hand_velocity - self.stylus_velocity) * self.cfg.hand_damping;
        self.stylus_velocity += (self.leader_out.force + f_hand) * (dt / self.cfg.stylus_mass);
        self.stylus += self.stylus_velocity * dt;
        // gimbal: I·ω̇ = τ_device + τ_wrist, rotation integrated in the leader base
        if let Some(g) = self.gimbal.as_mut() {
            if let Some((hq, hw)) = wrist {
                let tau_hand = (hq * g.orientation.inverse()).scaled_axis() * g.cfg.hand_stiffness + (hw - g.angular_velocity) * g.cfg.hand_damping;
                g.angular_velocity += (self.leader_out.torque + tau_hand) * (dt / g.cfg.gimbal_inertia);
            } else {
                g.angular_velocity += self.leader_out.torque * (dt / g.cfg.gimbal_inertia);
            }
            g.orientation = UnitQuaternion::from_scaled_axis(g.angular_velocity * dt) * g.orientation;
        }
        // follower: packets in, target, controller, robot
        let follower = &mut self.follower;
        self.up.poll(t, |p| follower.receive(p, t));
        let (r, p) = self.sim.tip();
        let (r, p) = (*r, *p);
        let q = quaternion_from_matrix(&r);
        let twist: Vector6<f64> = self.sim.dynamics().jacobian.matrix * self.sim.dq;
        if let Some(g) = &self.gimbal {
            // the rotational stop about base z
            let theta = (q * g.start.inverse()).scaled_axis().z;
            let c = &g.cfg;
            let m = if theta > c.wall_angle { (c.wall_stiffness * (theta - c.wall_angle) + c.wall_damping * twist[5]).max(0.0) } else { 0.0 };
            self.sim.external_wrench = Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, -m);
        }
        let f_ext = self.sim.measured_wrench();
        let fs = self.follower.step(t, dt, &p, &q, &twist, &f_ext, &mut self.input);
        self.input.time = t;
        self.input.q = Vector7::from_column_slice(self.sim.q.as_slice());
        self.input.dq = Vector7::from_column_slice(self.sim.dq.as_slice());
        self.input.wrench_ext = f_ext;
        let cs = self.controller.step(&self.input, &mut self.output);
        let _ = self.sim.step(&self.output.tau);
        let fb = self.follower.feedback_packet(t, &f_ext);
        self.down.send(t, fb);
        self.time += dt;
        *sample = RigSample {
            time: t,
            stylus: self.stylus,
            stylus_velocity: self.stylus_velocity,
            hand: *hand,
            device_force: self.leader_out.force,
            stylus_orientation: self.gimbal.as_ref().map_or(UnitQuaternion::identity(), |g| g.orientation),
            stylus_angular_velocity: self.gimbal.as_ref().map_or(Vector3::zeros(), |g| g.angular_velocity),
            device_torque: self.leader_out.torque,
            follower: p,
            follower_orientation: q,
            follower_twist: twist,
            wrench: f_ext,
            energy: self.leader.ledger.net() + self.follower.ledger.net(),
            follower_status: Some(fs),
            controller_status: Some(cs),
        };
    }
}
