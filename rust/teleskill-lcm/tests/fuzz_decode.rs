//! Property test: the decoder never panics on generated and mutated inputs (≥ 1e6 per type in release;
//! `TELESKILL_FUZZ_INPUTS` sets the count), and whatever it accepts re-encodes to a fixed point
//! (decode ∘ encode ∘ decode = decode, same encoded length as the input).
//! Safe Rust bounds-checks every read, so "never reads out of bounds" is "never panics" here.
//! Run it in release mode (`cargo test --release`), where 8 million inputs take seconds.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRng, TestRunner};
use teleskill_lcm::*;

fn inputs_per_type() -> usize {
    // debug builds are ~50x slower; the release run (CI: `cargo test --release`) does the full million
    let default = if cfg!(debug_assertions) { 20_000 } else { 1_000_000 };
    std::env::var("TELESKILL_FUZZ_INPUTS").ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

const INTERESTING_U32: &[u32] = &[0, 1, 2, 7, 31, 32, 33, 255, 0x7fff_ffff, 0x8000_0000, 0xffff_ffff, 0xffff_fff0, 1 << 20];

fn mutate(rng: &mut TestRng, input: &mut Vec<u8>, fingerprints: &[u64]) {
    let rounds = rng.random_range(1..=4);
    for _ in 0..rounds {
        let len = input.len();
        match rng.random_range(0..9) {
            0 if len > 0 => {
                let i = rng.random_range(0..len);
                input[i] ^= 1 << rng.random_range(0..8);
            }
            1 if len > 0 => {
                let i = rng.random_range(0..len);
                input[i] = rng.random();
            }
            2 if len >= 4 => {
                let i = rng.random_range(0..=len - 4);
                let v = INTERESTING_U32[rng.random_range(0..INTERESTING_U32.len())];
                input[i..i + 4].copy_from_slice(&v.to_be_bytes());
            }
            3 => input.truncate(rng.random_range(0..=len)),
            4 => {
                let n = rng.random_range(1..16);
                for _ in 0..n {
                    input.push(rng.random());
                }
            }
            5 if len > 0 => {
                let i = rng.random_range(0..len);
                input.remove(i);
            }
            6 => {
                let i = rng.random_range(0..=len);
                input.insert(i, rng.random());
            }
            7 if len >= 8 => {
                let fp = fingerprints[rng.random_range(0..fingerprints.len())];
                input[..8].copy_from_slice(&fp.to_be_bytes());
            }
            _ => {
                // fresh random bytes behind a valid fingerprint
                let fp = fingerprints[rng.random_range(0..fingerprints.len())];
                let n = rng.random_range(0..1200);
                input.clear();
                input.extend_from_slice(&fp.to_be_bytes());
                for _ in 0..n {
                    input.push(rng.random());
                }
            }
        }
    }
}

fn fuzz_type<T: LcmMessage + std::fmt::Debug>(seeds: Vec<T>) {
    let fingerprints: Vec<u64> = ALL_TYPES.iter().map(|(_, fp)| *fp).chain([T::FINGERPRINT; 4]).collect();
    let encoded_seeds: Vec<Vec<u8>> = seeds.iter().map(|s| s.encode_to_vec().unwrap()).collect();
    let total = inputs_per_type();
    let per_case = 1000;
    let cases = total.div_ceil(per_case) as u32;
    let mut runner = TestRunner::new(Config { cases, failure_persistence: None, ..Config::default() });
    let counted = std::cell::Cell::new(0usize);
    let accepted = std::cell::Cell::new(0usize);
    runner
        .run(&any::<[u8; 32]>(), |seed| {
            let mut rng = TestRng::from_seed(proptest::test_runner::RngAlgorithm::ChaCha, &seed);
            let mut input = Vec::with_capacity(2048);
            let mut buf = vec![0u8; 1 << 16];
            for _ in 0..per_case {
                input.clear();
                input.extend_from_slice(&encoded_seeds[rng.random_range(0..encoded_seeds.len())]);
                mutate(&mut rng, &mut input, &fingerprints);
                counted.set(counted.get() + 1);
                if let Ok(msg) = T::decode(&input) {
                    accepted.set(accepted.get() + 1);
                    let n = msg.encode(&mut buf).map_err(|e| TestCaseError::fail(format!("re-encode failed: {e}")))?;
                    prop_assert_eq!(n, input.len(), "accepted input and its re-encoding differ in length");
                    let again = T::decode(&buf[..n]).map_err(|e| TestCaseError::fail(format!("re-decode failed: {e}")))?;
                    let mut buf2 = vec![0u8; n];
                    again.encode(&mut buf2).unwrap();
                    prop_assert_eq!(&buf2[..], &buf[..n], "encode/decode is not a fixed point");
                }
            }
            Ok(())
        })
        .unwrap();
    assert!(counted.get() >= total, "{}: ran {} inputs, wanted {total}", T::TYPE_NAME, counted.get());
    // the mutations must exercise the accepting paths too, or the property says little
    assert!(accepted.get() > total / 100, "{}: only {} of {} inputs decoded", T::TYPE_NAME, accepted.get(), counted.get());
    eprintln!("{}: {} inputs, {} decoded", T::TYPE_NAME, counted.get(), accepted.get());
}

#[test]
fn robot_state_decoder_never_panics() {
    let mut s = RobotState::default();
    s.q = [0.1, -0.2, 0.3, -2.0, 0.0, 1.5, 0.7];
    s.o_t_ee[15] = 1.0;
    fuzz_type(vec![RobotState::default(), s]);
}

#[test]
fn joint_torque_command_decoder_never_panics() {
    let seven = JointTorqueCommand { num_joints: 7, tau_d: vec![1.0; 7], ..Default::default() };
    let max = JointTorqueCommand { num_joints: 32, tau_d: vec![-3.0; 32], ..Default::default() };
    fuzz_type(vec![JointTorqueCommand::default(), seven, max]);
}

#[test]
fn cartesian_target_decoder_never_panics() {
    fuzz_type(vec![CartesianTarget::default(), CartesianTarget { override_stiffness: true, ..Default::default() }]);
}

#[test]
fn wrench_decoder_never_panics() {
    fuzz_type(vec![Wrench::default(), Wrench { frame_id: "ee".into(), ..Default::default() }, Wrench { frame_id: "säñsor→✓".into(), ..Default::default() }]);
}

#[test]
fn teleop_state_decoder_never_panics() {
    fuzz_type(vec![TeleopState::default(), TeleopState { clutch_engaged: true, buttons: 3, ..Default::default() }]);
}

#[test]
fn skill_status_decoder_never_panics() {
    fuzz_type(vec![SkillStatus::default(), SkillStatus { skill_name: "peg_in_hole".into(), phase: 0.5, ..Default::default() }]);
}

#[test]
fn controller_status_decoder_never_panics() {
    fuzz_type(vec![ControllerStatus::default(), ControllerStatus { cycles: 1000, ..Default::default() }]);
}

#[test]
fn demonstration_sample_decoder_never_panics() {
    let seven = DemonstrationSample { num_joints: 7, q: vec![0.5; 7], ..Default::default() };
    fuzz_type(vec![DemonstrationSample::default(), seven]);
}

#[test]
fn operator_command_decoder_never_panics() {
    fuzz_type(vec![OperatorCommand::default(), OperatorCommand { seq: 7, kind: OperatorCommand::KIND_STIFFNESS, value: 1500.0, sender: "console session 1".into(), ..Default::default() }]);
}

#[test]
fn operator_status_decoder_never_panics() {
    fuzz_type(vec![OperatorStatus::default(), OperatorStatus { last_seq: 3, last_reason: "stiffness 4000 N/m is outside the controller's bounds [100, 3000]".into(), ..Default::default() }]);
}
