//! Malformed or unsupported URDF gives a clear error naming the element, never a panic.

mod common;
use teleskill::urdf::{load_chain, ChainOptions};
use teleskill::Error;

fn opts(tip: &str) -> ChainOptions {
    ChainOptions { tip: tip.into(), ..Default::default() }
}

fn err(text: &str, tip: &str) -> (String, String) {
    match load_chain(text, &opts(tip)) {
        Err(Error::Urdf { element, reason }) => (element, reason),
        other => panic!("expected a URDF error, got {other:?}"),
    }
}

const BASE: &str = common::MIMIC_URDF;

#[test]
fn loads_the_good_file() {
    let m = load_chain(BASE, &opts("tip")).unwrap();
    assert_eq!(m.nq(), 2);
    assert!(m.frame_index("finger").is_some());
}

#[test]
fn missing_link() {
    let t = BASE.replace(r#"<child link="l2"/>"#, r#"<child link="l9"/>"#);
    let (el, why) = err(&t, "tip");
    assert_eq!(el, "joint 'b'");
    assert!(why.contains("'l9' does not exist"), "{why}");
}

#[test]
fn cycle_and_two_parents() {
    let t = BASE.replace("</robot>", r#"<joint name="loop" type="fixed"><parent link="tip"/><child link="l1"/></joint></robot>"#);
    let (el, why) = err(&t, "tip");
    assert_eq!(el, "joint 'loop'");
    assert!(why.contains("only one parent"), "{why}");
    // a pure cycle with no root at all
    let cyc = r#"<robot name="c"><link name="a"/><link name="b"/>
      <joint name="x" type="fixed"><parent link="a"/><child link="b"/></joint>
      <joint name="y" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#;
    let (_, why) = err(cyc, "a");
    assert!(why.contains("cycle"), "{why}");
}

#[test]
fn non_numeric_and_non_finite_values() {
    let t = BASE.replace(r#"<mass value="2.0"/>"#, r#"<mass value="two"/>"#);
    let (el, why) = err(&t, "tip");
    assert_eq!(el, "link 'l1' <mass>");
    assert!(why.contains("not numeric"), "{why}");
    let t = BASE.replace(r#"<origin xyz="0.3 0 0" rpy="1.5707963267948966 0 0"/>"#, r#"<origin xyz="0.3 nan 0"/>"#);
    let (el, why) = err(&t, "tip");
    assert_eq!(el, "joint 'b' <origin>");
    assert!(why.contains("not finite"), "{why}");
    let t = BASE.replace(r#"<origin xyz="0 0 0.3"/>"#, r#"<origin xyz="0 0"/>"#);
    let (_, why) = err(&t, "tip");
    assert!(why.contains("needs 3 numbers"), "{why}");
}

#[test]
fn unknown_tip_and_lock() {
    let (el, why) = err(BASE, "nowhere");
    assert_eq!(el, "tip 'nowhere'");
    assert!(why.contains("no link"), "{why}");
    let r = load_chain(BASE, &ChainOptions { tip: "tip".into(), locks: vec![("zz".into(), 0.0)], gravity: None });
    assert!(matches!(r, Err(Error::Urdf { element, .. }) if element == "lock 'zz'"));
}

#[test]
fn non_physical_inertia() {
    let t = BASE.replace(r#"ixx="0.02" ixy="0" ixz="0" iyy="0.03""#, r#"ixx="-0.02" ixy="0" ixz="0" iyy="0.03""#);
    let (el, why) = err(&t, "tip");
    assert_eq!(el, "link 'l1' <inertial>");
    assert!(why.contains("positive semi-definite"), "{why}");
    let t = BASE.replace(r#"<mass value="1.5"/>"#, r#"<mass value="-1.5"/>"#);
    let (_, why) = err(&t, "tip");
    assert!(why.contains("negative mass"), "{why}");
    let t = BASE.replace(r#"ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.025""#, r#"ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.05""#);
    let (_, why) = err(&t, "tip");
    assert!(why.contains("triangle"), "{why}");
}

#[test]
fn malformed_xml_and_unsupported_joints() {
    let (el, why) = err("<robot name='x'><link name='a'></robot>", "a");
    assert_eq!(el, "document");
    assert!(why.contains("XML"), "{why}");
    // an unsupported joint type on the chain is an error; off the chain (the finger, when the
    // tip is "tip") it is frozen with a warning
    let t = BASE.replace(r#"type="prismatic""#, r#"type="floating""#);
    let (el, why) = err(&t, "finger");
    assert_eq!(el, "joint 'grip'");
    assert!(why.contains("unsupported joint type 'floating'"), "{why}");
    let (m, warnings) = teleskill::urdf::load_chain_with_warnings(&t, &opts("tip")).unwrap();
    assert_eq!(m.nq(), 2);
    assert!(warnings.len() == 1 && warnings[0].contains("unsupported joint type 'floating'") && warnings[0].contains("ignored"), "{warnings:?}");
    let t = BASE.replace(r#"<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="b""#, r#"<axis xyz="0 0 0"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <joint name="b""#);
    let (el, _) = err(&t, "tip");
    assert_eq!(el, "joint 'a' <axis>");
    let t = BASE.replacen(r#"<limit lower="-3" upper="3" effort="10" velocity="2"/>"#, "", 1);
    let (_, why) = err(&t, "tip");
    assert!(why.contains("need a <limit>"), "{why}");
    // …but only where the joint moves: locked, the missing limit is a warning
    let locked = ChainOptions { tip: "tip".into(), locks: vec![("a".into(), 0.1)], gravity: None };
    let (m, warnings) = teleskill::urdf::load_chain_with_warnings(&t, &locked).unwrap();
    assert_eq!(m.nq(), 1);
    assert!(warnings.iter().any(|w| w.contains("need a <limit>")), "{warnings:?}");
    let (_, why) = err("<robot name='x'></robot>", "a");
    assert!(why.contains("no <link>"), "{why}");
}

#[test]
fn off_chain_mimic_of_moving_joint_is_refused() {
    // the finger mimicking arm joint 'a' while being off the chain cannot be honoured
    let t = BASE.replace(r#"<limit lower="0" upper="0.04" effort="20" velocity="0.1"/></joint>"#,
        r#"<limit lower="0" upper="0.04" effort="20" velocity="0.1"/><mimic joint="a"/></joint>"#);
    let (el, why) = err(&t, "tip");
    assert_eq!(el, "joint 'grip' <mimic>");
    assert!(why.contains("lock one of them"), "{why}");
}

#[test]
fn locking_changes_the_chain() {
    // locking joint b freezes it and its mimic follower: one coordinate left
    let m = load_chain(BASE, &ChainOptions { tip: "tip".into(), locks: vec![("b".into(), 0.3)], gravity: None }).unwrap();
    assert_eq!(m.nq(), 1);
    assert_eq!(m.n_bodies(), 1);
    // the tip moves with joint a only: its frame placement includes b=0.3 and c = −0.5·0.3 + 0.2
    let full = load_chain(BASE, &opts("tip")).unwrap();
    let mut d1 = teleskill::dynamics::DynamicsDataN::new(&m).unwrap();
    let mut d2 = teleskill::dynamics::DynamicsDataN::new(&full).unwrap();
    let t1 = *teleskill::dynamics::forward_kinematics(&m, &mut d1, &[0.7]).unwrap();
    let t2 = *teleskill::dynamics::forward_kinematics(&full, &mut d2, &[0.7, 0.3]).unwrap();
    assert!((t1.p - t2.p).norm() < 1e-14 && (t1.r - t2.r).abs().max() < 1e-14);
    // gravity agrees on the shared coordinate when the frozen joint is held at its lock value
    teleskill::dynamics::gravity(&m, &mut d1, &[0.7]).unwrap();
    teleskill::dynamics::gravity(&full, &mut d2, &[0.7, 0.3]).unwrap();
    assert!((d1.gravity_torque[0] - d2.gravity_torque[0]).abs() < 1e-12);
}

#[test]
fn invalid_inertia_counts_only_where_it_reaches_a_moving_body() {
    // a non-PSD inertia on a link fixed to the base: a warning; on the moving finger: an error
    let bad = r#"<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="-1e-4"/>"#;
    let on_finger = BASE.replace(r#"<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>"#, bad);
    let (el, _) = err(&on_finger, "tip");
    assert_eq!(el, "link 'finger' <inertial>");
    let on_base = BASE.replace(r#"<link name="base"/>"#,
        &format!(r#"<link name="base"/><link name="antenna"><inertial><mass value="1e-9"/>{bad}</inertial></link><joint name="ant" type="fixed"><parent link="base"/><child link="antenna"/></joint>"#));
    let (m, warnings) = teleskill::urdf::load_chain_with_warnings(&on_base, &opts("tip")).unwrap();
    assert_eq!(m.nq(), 2);
    assert!(warnings.len() == 1 && warnings[0].contains("link 'antenna'") && warnings[0].contains("fixed to the base"), "{warnings:?}");
}
