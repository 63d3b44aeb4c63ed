//! Decoder rejections (each names type and field), encoder validation, datagram size, zero allocation.

use teleskill_lcm::*;

#[global_allocator]
static ALLOC: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

fn demo7() -> DemonstrationSample {
    DemonstrationSample { num_joints: 7, q: vec![0.25; 7], t: 1.5, orientation: [1.0, 0.0, 0.0, 0.0], ..Default::default() }
}

#[test]
fn wrong_fingerprint_names_both_types() {
    let bytes = Wrench::default().encode_to_vec().unwrap();
    let err = RobotState::decode(&bytes).unwrap_err();
    assert_eq!(err.type_name, "teleskill.robot_state_t");
    assert!(matches!(err.kind, DecodeErrorKind::WrongFingerprint { got_type: Some("teleskill.wrench_t"), .. }));
    let text = err.to_string();
    assert!(text.contains("teleskill.robot_state_t") && text.contains("teleskill.wrench_t"), "{text}");
    let mut unknown = bytes.clone();
    unknown[..8].copy_from_slice(&0x0123_4567_89ab_cdefu64.to_be_bytes());
    let text = RobotState::decode(&unknown).unwrap_err().to_string();
    assert!(text.contains("0x0123456789abcdef") && text.contains("does not know"), "{text}");
    assert!(matches!(AnyMessage::decode(&unknown).unwrap_err().kind, DecodeErrorKind::UnknownFingerprint { .. }));
}

#[test]
fn truncation_names_the_field_at_every_cut() {
    let bytes = demo7().encode_to_vec().unwrap();
    for cut in 0..bytes.len() {
        let err = DemonstrationSample::decode(&bytes[..cut]).unwrap_err();
        assert_eq!(err.type_name, "teleskill.demonstration_sample_t");
        assert!(matches!(err.kind, DecodeErrorKind::Truncated { .. } | DecodeErrorKind::LengthExceedsData { .. }), "{cut}: {err}");
    }
    // byte 8 + 8 (utime) + 8 (t) + 2 is inside demo_id
    let err = DemonstrationSample::decode(&bytes[..26]).unwrap_err();
    assert_eq!(err.field, "demo_id");
    assert!(err.to_string().contains("teleskill.demonstration_sample_t.demo_id"), "{err}");
}

fn num_joints_offset() -> usize {
    8 + 8 + 8 + 4 + 24 + 32 + 48
}

#[test]
fn absurd_and_negative_lengths_are_refused_before_allocating() {
    let mut bytes = demo7().encode_to_vec().unwrap();
    let at = num_joints_offset();
    assert_eq!(&bytes[at..at + 4], &7i32.to_be_bytes());
    for (len, negative) in [(i32::MAX, false), (1 << 20, false), (8, false), (-1, true), (i32::MIN, true)] {
        bytes[at..at + 4].copy_from_slice(&len.to_be_bytes());
        let err = DemonstrationSample::decode(&bytes).unwrap_err();
        assert_eq!(err.field, "q", "{err}");
        if negative {
            assert!(matches!(err.kind, DecodeErrorKind::NegativeLength { .. }), "{err}");
        } else {
            assert!(matches!(err.kind, DecodeErrorKind::LengthExceedsData { .. }), "{err}");
        }
    }
    // the refusal of an absurd length allocates nothing at all
    bytes[at..at + 4].copy_from_slice(&i32::MAX.to_be_bytes());
    let n = teleskill_testkit::allocations_during(|| {
        assert!(DemonstrationSample::decode(&bytes).is_err());
    });
    assert_eq!(n, 0);
}

#[test]
fn trailing_garbage_is_refused() {
    let mut bytes = RobotState::default().encode_to_vec().unwrap();
    bytes.push(0);
    let err = RobotState::decode(&bytes).unwrap_err();
    assert_eq!(err.kind, DecodeErrorKind::TrailingBytes { count: 1 });
    assert!(err.to_string().contains("teleskill.robot_state_t"));
}

#[test]
fn bad_strings_are_refused_with_the_field() {
    let good = Wrench { frame_id: "ee".into(), ..Default::default() }.encode_to_vec().unwrap();
    // layout: fingerprint 8, utime 8, length u32 = 3, 'e' 'e' NUL
    assert_eq!(&good[16..23], &[0, 0, 0, 3, b'e', b'e', 0]);
    let mut b = good.clone();
    b[20] = 0xff; // not UTF-8
    assert_eq!(Wrench::decode(&b).unwrap_err().kind, DecodeErrorKind::InvalidUtf8);
    let mut b = good.clone();
    b[22] = b'x'; // no NUL at the end
    assert_eq!(Wrench::decode(&b).unwrap_err().kind, DecodeErrorKind::StringBadTerminator);
    let mut b = good.clone();
    b[20] = 0; // NUL inside
    assert_eq!(Wrench::decode(&b).unwrap_err().kind, DecodeErrorKind::StringBadTerminator);
    let mut b = good.clone();
    b[16..20].copy_from_slice(&0u32.to_be_bytes());
    let err = Wrench::decode(&b).unwrap_err();
    assert_eq!((err.field, err.kind), ("frame_id", DecodeErrorKind::StringWithoutNul));
    let mut b = good;
    b[16..20].copy_from_slice(&u32::MAX.to_be_bytes());
    assert!(matches!(Wrench::decode(&b).unwrap_err().kind, DecodeErrorKind::Truncated { .. }));
}

#[test]
fn encoder_refuses_inconsistent_messages() {
    let mut buf = [0u8; 4096];
    let bad_len = JointTorqueCommand { num_joints: 7, tau_d: vec![0.0; 6], ..Default::default() };
    let err = bad_len.encode(&mut buf).unwrap_err();
    assert_eq!(
        err,
        EncodeError::LengthMismatch { type_name: "teleskill.joint_torque_command_t", field: "tau_d", length_field: 7, actual: 6 }
    );
    let negative = JointTorqueCommand { num_joints: -1, tau_d: vec![], ..Default::default() };
    assert!(matches!(negative.encode(&mut buf), Err(EncodeError::LengthMismatch { .. })));
    let nul = SkillStatus { skill_name: "a\0b".into(), ..Default::default() };
    assert_eq!(nul.encode(&mut buf).unwrap_err(), EncodeError::StringContainsNul { type_name: "teleskill.skill_status_t", field: "skill_name" });
    let small = RobotState::default();
    let need = small.encoded_size().unwrap();
    assert!(matches!(small.encode(&mut buf[..need - 1]), Err(EncodeError::BufferTooSmall { needed, .. }) if needed == need));
}

#[test]
fn robot_state_fits_one_ethernet_datagram() {
    // LC02 header: magic 4 + seqno 4 + channel + NUL; 1472 = 1500-byte MTU - IPv4 20 - UDP 8
    let size = RobotState::default().encoded_size().unwrap();
    let channel = "TELESKILL_ROBOT_STATE";
    assert!(8 + channel.len() + 1 + size <= 1472, "robot_state_t is {size} bytes");
    assert_eq!(size, 8 + 8 + 6 * 7 * 8 + 16 * 8 + 6 * 8 + 1 + 4 + 4);
    assert_eq!(size, 8 + RobotState::MIN_BODY_SIZE, "robot_state_t must have a fixed size");
}

#[test]
fn every_type_has_a_schema_version() {
    assert_eq!(RobotState::SCHEMA_VERSION, 1);
    assert_eq!(JointTorqueCommand::SCHEMA_VERSION, 1);
    assert_eq!(CartesianTarget::SCHEMA_VERSION, 1);
    assert_eq!(Wrench::SCHEMA_VERSION, 1);
    assert_eq!(TeleopState::SCHEMA_VERSION, 1);
    assert_eq!(SkillStatus::SCHEMA_VERSION, 1);
    assert_eq!(ControllerStatus::SCHEMA_VERSION, 1);
    assert_eq!(DemonstrationSample::SCHEMA_VERSION, 1);
    assert_eq!(OperatorCommand::SCHEMA_VERSION, 1);
    assert_eq!(OperatorStatus::SCHEMA_VERSION, 1);
    assert_eq!(ALL_TYPES.len(), 10);
}

#[test]
fn encode_allocates_nothing() {
    let mut state = RobotState::default();
    let cmd = JointTorqueCommand { num_joints: 7, tau_d: vec![0.5; 7], ..Default::default() };
    let status = SkillStatus { skill_name: "wipe".into(), ..Default::default() };
    let mut buf = [0u8; 2048];
    let n = teleskill_testkit::allocations_during(|| {
        for i in 0..10_000 {
            state.utime = i;
            state.q[0] = i as f64 * 1e-3;
            assert!(state.encode(&mut buf).is_ok());
            assert!(cmd.encode(&mut buf).is_ok());
            assert!(status.encode(&mut buf).is_ok());
        }
    });
    assert_eq!(n, 0, "encoding allocated");
    // fixed-size types decode without allocating too
    let bytes = state.encode_to_vec().unwrap();
    let n = teleskill_testkit::allocations_during(|| {
        for _ in 0..1000 {
            assert!(RobotState::decode(&bytes).is_ok());
        }
    });
    assert_eq!(n, 0, "decoding robot_state_t allocated");
}
