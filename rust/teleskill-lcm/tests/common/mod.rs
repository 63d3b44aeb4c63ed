//! Helpers shared by the peer tests: paths, running tools. A missing tool fails the test (never skips).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

pub fn lcm_type_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(repo_root().join("lcm_types"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    v.sort();
    v
}

pub fn python() -> String {
    std::env::var("PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Runs a command and returns stdout; panics with its stderr (and a hint) when it fails or is missing.
pub fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| {
        panic!("cannot run {:?}: {e} (install the LCM tools with `pip install lcm`, see scripts/install-deps.sh)", cmd)
    });
    if !out.status.success() {
        panic!("{:?} failed: {}\n{}", cmd, out.status, String::from_utf8_lossy(&out.stderr));
    }
    String::from_utf8(out.stdout).unwrap()
}

/// A fresh scratch directory under the target directory.
pub fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// lcm-gen's Python (`dir/py`) and C (`dir/c`) code for every teleskill type.
pub fn lcm_gen_into(dir: &Path) {
    let files = lcm_type_files();
    std::fs::create_dir_all(dir.join("c")).unwrap();
    run(Command::new("lcm-gen").arg("-p").arg("--ppath").arg(dir.join("py")).args(&files));
    run(Command::new("lcm-gen")
        .arg("-c")
        .arg("--c-cpath")
        .arg(dir.join("c"))
        .arg("--c-hpath")
        .arg(dir.join("c"))
        .args(&files));
}

/// Field dump in the format of tests/peer/lcmgen_cases.py: `path=value;...`.
pub struct Dump {
    pub out: Vec<String>,
    prefix: Vec<String>,
}

impl Dump {
    pub fn new() -> Dump {
        Dump { out: Vec::new(), prefix: Vec::new() }
    }
}

fn path(prefix: &[String], name: &str, index: &[usize]) -> String {
    let mut p: String = prefix.concat();
    p.push_str(name);
    if !index.is_empty() {
        p.push('[');
        p.push_str(&index.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(","));
        p.push(']');
    }
    p
}

impl teleskill_lcm::FieldVisitor for Dump {
    fn field(&mut self, name: &'static str, index: &[usize], value: teleskill_lcm::FieldValue<'_>) {
        use teleskill_lcm::FieldValue::*;
        let v = match value {
            F64(x) => format!("d{:016x}", x.to_bits()),
            F32(x) => format!("f{:08x}", x.to_bits()),
            Str(s) => format!("s{}", s.bytes().map(|b| format!("{b:02x}")).collect::<String>()),
            Bool(b) => format!("b{}", b as u8),
            I8(x) => format!("i{x}"),
            I16(x) => format!("i{x}"),
            I32(x) => format!("i{x}"),
            I64(x) => format!("i{x}"),
            Byte(x) => format!("i{x}"),
        };
        self.out.push(format!("{}={v}", path(&self.prefix, name, index)));
    }
    fn enter(&mut self, name: &'static str, index: &[usize]) {
        self.prefix.push(path(&[], name, index) + ".");
    }
    fn leave(&mut self) {
        self.prefix.pop();
    }
}

pub fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

pub fn unhex(s: &str) -> Vec<u8> {
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
}

/// A network namespace made for one test, with loopback up and a multicast route on it (LCM.md), so the
/// host's routes stay untouched. Removed on drop. Creating it needs root and `ip` (iproute2): without them
/// the test fails, it never skips.
pub struct Netns {
    pub name: String,
}

impl Netns {
    pub fn new(tag: &str) -> Netns {
        let name = format!("tsk-{tag}-{}", std::process::id());
        let _ = Command::new("ip").args(["netns", "del", &name]).output();
        let ns = Netns { name };
        run(Command::new("ip").args(["netns", "add", &ns.name]));
        run(Command::new("ip").args(["netns", "exec", &ns.name, "ip", "link", "set", "lo", "up"]));
        run(Command::new("ip").args(["netns", "exec", &ns.name, "ip", "route", "add", "224.0.0.0/4", "dev", "lo"]));
        ns
    }

    /// A command run inside the namespace.
    pub fn command(&self, program: &str) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.name, program]);
        c
    }

    /// Runs `f` on a new thread that has joined the namespace (setns is per thread, so the rest of the
    /// test process stays in the host's namespace).
    pub fn run_inside<T: Send + 'static, F: FnOnce() -> T + Send + 'static>(&self, f: F) -> std::thread::JoinHandle<T> {
        let path = format!("/var/run/netns/{}", self.name);
        std::thread::spawn(move || {
            let file = std::fs::File::open(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
            use std::os::fd::AsRawFd;
            // SAFETY: a valid namespace fd; affects only this thread.
            let rc = unsafe { libc::setns(file.as_raw_fd(), libc::CLONE_NEWNET) };
            assert_eq!(rc, 0, "setns into {path} failed: {}", std::io::Error::last_os_error());
            f()
        })
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["netns", "del", &self.name]).output();
    }
}

/// One message of every type with non-trivial values (NaN payloads, signed zero, infinities, UTF-8).
pub fn sample_messages() -> Vec<teleskill_lcm::AnyMessage> {
    use teleskill_lcm::*;
    let mut state = RobotState { utime: 1_765_000_000_123_456, ..Default::default() };
    state.q = [0.1, -0.5, 0.2, -2.1, f64::from_bits(0x7ff8_dead_0000_beef), 1.9, -0.0];
    state.dq = [f64::INFINITY, f64::NEG_INFINITY, 1e-310, -1.5, 0.25, 3.0, 7.0];
    state.tau_j = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
    state.o_t_ee = [1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.307, 0.0, 0.59, 1.0];
    state.o_f_ext_hat_k = [0.5, -0.25, 9.81, 0.01, 0.02, -0.03];
    state.controller_mode = RobotState::MODE_CARTESIAN_IMPEDANCE;
    state.status_code = -3;
    state.safety_flags = RobotState::SAFETY_TORQUE_SATURATED | RobotState::SAFETY_FORCE_LIMITED;
    let cmd = JointTorqueCommand { utime: 42, sequence: i64::MAX, num_joints: 7, tau_d: vec![0.5, -87.0, 12.0, 0.0, -0.0, 1e-3, 3.25], safety_checked: true };
    let target = CartesianTarget {
        utime: -1,
        position: [0.4, -0.1, 0.3],
        orientation: [0.0, 1.0, 0.0, 0.0],
        twist: [0.01, 0.0, 0.0, 0.0, 0.0, 0.1],
        acceleration: [0.0; 6],
        override_stiffness: true,
        stiffness: [150.0, 150.0, 150.0, 10.0, 10.0, 10.0],
    };
    let wrench = Wrench {
        utime: 7,
        frame_id: "capteur→ünï✓ 传感器".into(),
        raw: [1.0, -2.0, 3.0, 0.1, -0.2, 0.3],
        filtered: [0.9, -1.9, 2.9, 0.09, -0.19, 0.29],
        covariance_diagonal: [1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6],
    };
    let teleop = TeleopState {
        utime: 9,
        leader_position: [0.01, 0.02, 0.03],
        leader_orientation: [1.0, 0.0, 0.0, 0.0],
        leader_twist: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
        buttons: TeleopState::BUTTON_PRIMARY,
        clutch_engaged: true,
        force_feedback: [-1.0, 0.0, 2.5],
        mode: TeleopState::MODE_POSITION,
    };
    let skill = SkillStatus { utime: 11, skill_name: "wipe_table 日本".into(), phase: 0.37, tau: 2.5, correction_active: true, sequence_index: 1, sequence_length: 3 };
    let status = ControllerStatus {
        utime: 13,
        status: 0,
        cycles: 60_000,
        late_cycles: 3,
        missed_cycles: 1,
        saturated_cycles: 17,
        rate_limited_cycles: 4,
        dropped_messages: 0,
        compute_time_last: 12.5e-6,
        compute_time_max: 80e-6,
    };
    let demo = DemonstrationSample {
        utime: 15,
        t: 0.125,
        demo_id: 4,
        position: [0.3, 0.0, 0.5],
        orientation: [0.0, 1.0, 0.0, 0.0],
        wrench: [0.0, 0.0, -5.0, 0.0, 0.0, 0.0],
        num_joints: 7,
        q: vec![0.0, -0.78, 0.0, -2.36, 0.0, 1.57, 0.78],
        gripper_width: f32::from_bits(0x7fc0_beef),
    };
    vec![
        AnyMessage::RobotState(state),
        AnyMessage::JointTorqueCommand(cmd),
        AnyMessage::CartesianTarget(target),
        AnyMessage::Wrench(wrench),
        AnyMessage::TeleopState(teleop),
        AnyMessage::SkillStatus(skill),
        AnyMessage::ControllerStatus(status),
        AnyMessage::DemonstrationSample(demo),
    ]
}

/// `TSK_<type name without package>` — the channel the live tests use for a message.
pub fn channel_of(m: &teleskill_lcm::AnyMessage) -> String {
    format!("TSK_{}", m.type_name().trim_start_matches("teleskill."))
}

pub fn dump_of(m: &teleskill_lcm::AnyMessage) -> String {
    let mut d = Dump::new();
    m.visit_fields(&mut d);
    d.out.join(";")
}

pub fn peer_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peer/lcm_live_peer.py")
}

/// Parses `MSG channel type dump` lines into (channel, type, dump).
pub fn msg_lines(out: &str) -> Vec<(String, String, String)> {
    out.lines()
        .filter_map(|l| l.strip_prefix("MSG "))
        .map(|l| {
            let mut it = l.splitn(3, ' ');
            (it.next().unwrap().to_string(), it.next().unwrap_or("").to_string(), it.next().unwrap_or("").to_string())
        })
        .collect()
}
