//! Byte-identical encoding against lcm-gen's C and Python code, for every teleskill type: all-zero
//! messages, edge values (NaN payloads incl. signalling NaNs, ±0, ±inf, subnormals, integer extremes, empty
//! and maximum-length variable arrays, long multi-byte UTF-8 strings) and seeded random messages.
//! The values are built by tests/peer/lcmgen_cases.py from lcm-gen's Python classes and set field by field
//! in lcm-gen's C structs; Rust decodes the peers' bytes, must see exactly the same field values, and must
//! re-encode to exactly the same bytes.

mod common;
use common::*;
use std::process::Command;
use teleskill_lcm::{AnyMessage, LcmMessage, ALL_TYPES};

const RANDOM_CASES_PER_TYPE: usize = 60;

fn encode_any(m: &AnyMessage) -> Vec<u8> {
    macro_rules! enc {
        ($($v:ident),*) => {
            match m { $(AnyMessage::$v(x) => {
                let size = x.encoded_size().unwrap();
                // encode into a larger buffer: only `size` bytes may be used
                let mut buf = vec![0xAAu8; size + 16];
                assert_eq!(x.encode(&mut buf).unwrap(), size);
                assert!(x.encode(&mut buf[..size - 1]).is_err(), "a too-small buffer must be refused");
                buf.truncate(size);
                buf
            })* }
        };
    }
    enc!(CartesianTarget, ControllerStatus, DemonstrationSample, JointTorqueCommand, OperatorCommand, OperatorStatus, RobotState, SkillStatus, TeleopState, Wrench)
}

#[test]
fn byte_identical_to_lcm_gen_c_and_python() {
    let dir = scratch("conformance");
    lcm_gen_into(&dir);
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peer/lcmgen_cases.py");
    let out = run(Command::new(python())
        .arg(&script)
        .arg(&dir)
        .arg("teleskill")
        .arg(RANDOM_CASES_PER_TYPE.to_string())
        .arg("20261217"));
    let mut per_type = std::collections::BTreeMap::<String, usize>::new();
    for line in out.lines() {
        let cols: Vec<&str> = line.split('\t').collect();
        assert_eq!(cols.len(), 5, "bad line from the peer script: {line}");
        let (tname, case, py_hex, c_hex, fields) = (cols[0], cols[1], cols[2], cols[3], cols[4]);
        assert_eq!(py_hex, c_hex, "{tname} {case}: lcm-gen's Python and C disagree (peer problem)");
        let bytes = unhex(py_hex);
        let msg = AnyMessage::decode(&bytes).unwrap_or_else(|e| panic!("{tname} {case}: decode failed: {e}"));
        assert_eq!(msg.type_name(), tname, "{case}: decoded as the wrong type");
        let mut dump = Dump::new();
        msg.visit_fields(&mut dump);
        let expected: Vec<&str> = if fields.is_empty() { vec![] } else { fields.split(';').collect() };
        assert_eq!(dump.out, expected, "{tname} {case}: decoded field values differ from the values lcm-gen encoded");
        assert_eq!(hex(&encode_any(&msg)), py_hex, "{tname} {case}: teleskill's encoding differs from lcm-gen's");
        *per_type.entry(tname.to_string()).or_default() += 1;
    }
    assert_eq!(per_type.len(), ALL_TYPES.len(), "every type must be covered: {per_type:?}");
    for (t, n) in &per_type {
        assert_eq!(*n, RANDOM_CASES_PER_TYPE + 2, "{t}");
    }
}

#[test]
fn fingerprints_equal_lcm_gen_python() {
    let dir = scratch("fingerprints");
    lcm_gen_into(&dir);
    let code = "import sys, importlib; sys.path.insert(0, sys.argv[1])\n\
                for n in sys.argv[2:]:\n    m = importlib.import_module(n); c = getattr(m, n.split('.')[-1])\n    print(n, c._get_hash_recursive([]))";
    let names: Vec<&str> = ALL_TYPES.iter().map(|(n, _)| *n).collect();
    let out = run(Command::new(python()).arg("-c").arg(code).arg(dir.join("py")).args(&names));
    for (line, (name, fp)) in out.lines().zip(ALL_TYPES) {
        assert_eq!(line, format!("{name} {fp}"));
    }
    assert_eq!(out.lines().count(), ALL_TYPES.len());
}
