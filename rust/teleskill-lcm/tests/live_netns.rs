//! Live UDP multicast through liblcm, both directions, against Python `lcm` (pip wheel), inside a network
//! namespace each test creates (loopback up, 224.0.0.0/4 routed on it; the host's routes stay untouched).
//! Needs root, iproute2, lcm-gen and Python `lcm`; without them these tests FAIL (never skip).

mod common;
use common::*;
use std::io::{BufRead, BufReader, Write};
use std::process::Stdio;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use teleskill_lcm::*;

const URL: &str = "udpm://239.255.76.67:7667?ttl=0";

fn gen_python(tag: &str) -> std::path::PathBuf {
    let dir = scratch(tag);
    lcm_gen_into(&dir);
    dir.join("py")
}

fn wait_ready(out: &mut impl BufRead, what: &str) {
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "READY", "{what} did not start (said {line:?})");
}

/// Subscribes inside the namespace; returns the handle (messages collected) once subscribed.
fn rust_subscriber(ns: &Netns, expect: usize, timeout: Duration) -> (std::thread::JoinHandle<Vec<(String, Vec<u8>)>>, std::sync::mpsc::Receiver<()>) {
    let (tx, rx) = std::sync::mpsc::channel();
    let h = ns.run_inside(move || {
        let mut lcm = Lcm::new(Some(URL)).expect("liblcm must start inside the namespace");
        let got = Arc::new(Mutex::new(Vec::new()));
        let g = got.clone();
        lcm.subscribe(".*", move |ch, data, _t| g.lock().unwrap().push((ch.to_string(), data.to_vec()))).unwrap();
        tx.send(()).unwrap();
        let end = Instant::now() + timeout;
        while got.lock().unwrap().len() < expect && Instant::now() < end {
            lcm.handle_timeout(50).unwrap();
        }
        let v = got.lock().unwrap().clone();
        v
    });
    (h, rx)
}

#[test]
fn teleskill_publishes_python_lcm_decodes_every_field_and_a_fragmented_message() {
    let ns = Netns::new("r2p");
    let py = gen_python("r2p");
    let samples = sample_messages();
    let big = AnyMessage::JointTorqueCommand(JointTorqueCommand {
        num_joints: 12_000,
        tau_d: (0..12_000).map(|i| i as f64 * 0.25).collect(),
        ..Default::default()
    });
    let mut child = ns
        .command(&python())
        .arg(peer_script())
        .arg(&py)
        .args(["sub", &(samples.len() + 1).to_string(), "20"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    wait_ready(&mut out, "the Python subscriber");
    let to_send = samples.clone();
    let big2 = big.clone();
    let stats = ns
        .run_inside(move || {
            // the 1 kHz side: a bounded queue and a publisher thread; configurable channel names
            let names: Vec<String> = to_send.iter().map(channel_of).collect();
            let refs: Vec<&str> = names.iter().map(String::as_str).collect();
            let publisher = Publisher::spawn(Some(URL), &refs, 64).unwrap();
            for (i, m) in to_send.into_iter().enumerate() {
                assert!(publisher.push(i, m));
                std::thread::sleep(Duration::from_millis(2));
            }
            let lcm = Lcm::new(Some(URL)).unwrap();
            let mut buf = vec![0u8; 200_000];
            lcm.publish_message(c"TSK_big", match &big2 { AnyMessage::JointTorqueCommand(m) => m, _ => unreachable!() }, &mut buf).unwrap();
            publisher.shutdown()
        })
        .join()
        .unwrap();
    assert_eq!(stats.published, samples.len() as u64);
    assert_eq!((stats.dropped, stats.failed), (0, 0));
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut out, &mut rest).unwrap();
    assert!(child.wait().unwrap().success());
    let got = msg_lines(&rest);
    for m in samples.iter().chain([&big]) {
        let ch = if std::ptr::eq(m, &big) { "TSK_big".to_string() } else { channel_of(m) };
        let found = got.iter().find(|(c, _, _)| *c == ch).unwrap_or_else(|| panic!("Python never received {ch}: {rest}"));
        assert_eq!(found.1, m.type_name());
        assert_eq!(found.2, dump_of(m), "{ch}: Python decoded other values");
    }
    let datagrams = rest.lines().find(|l| l.starts_with("DATAGRAMS")).unwrap();
    let lc03: usize = datagrams.split("LC03=").nth(1).unwrap().parse().unwrap();
    // 96 kB > 65499: liblcm must fragment (LC03); the small ones went as LC02
    assert!(lc03 >= 2, "{datagrams}");
    // liblcm also sends one LC02 self-test datagram per instance on start-up
    let lc02: usize = datagrams.split("LC02=").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(lc02 >= samples.len(), "{datagrams}");
}

#[test]
fn python_lcm_publishes_teleskill_decodes() {
    let ns = Netns::new("p2r");
    let py = gen_python("p2r");
    let per_type = 4;
    let expect = per_type * ALL_TYPES.len();
    let (sub, subscribed) = rust_subscriber(&ns, expect, Duration::from_secs(20));
    subscribed.recv().unwrap();
    let mut child = ns
        .command(&python())
        .arg(peer_script())
        .arg(&py)
        .args(["pub", &per_type.to_string(), "7"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    wait_ready(&mut out, "the Python publisher");
    writeln!(child.stdin.take().unwrap(), "GO").unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut out, &mut rest).unwrap();
    assert!(child.wait().unwrap().success());
    let sent = msg_lines(&rest);
    assert_eq!(sent.len(), expect);
    let received = sub.join().unwrap();
    assert_eq!(received.len(), expect, "teleskill received {} of {expect}", received.len());
    for ((ch, data), (pch, ptype, pdump)) in received.iter().zip(&sent) {
        assert_eq!(ch, pch);
        let m = AnyMessage::decode(data).unwrap_or_else(|e| panic!("{ch}: {e}"));
        assert_eq!(m.type_name(), ptype);
        assert_eq!(&dump_of(&m), pdump, "{ch}: teleskill decoded other values than Python sent");
    }
}

#[test]
fn python_large_message_fragments_and_teleskill_reassembles_it() {
    let ns = Netns::new("big");
    let py = gen_python("big");
    let (sub, subscribed) = rust_subscriber(&ns, 1, Duration::from_secs(20));
    subscribed.recv().unwrap();
    let mut child = ns
        .command(&python())
        .arg(peer_script())
        .arg(&py)
        .args(["big", "150000"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    wait_ready(&mut out, "the Python publisher");
    writeln!(child.stdin.take().unwrap(), "GO").unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut out, &mut rest).unwrap();
    assert!(child.wait().unwrap().success());
    let received = sub.join().unwrap();
    assert_eq!(received.len(), 1);
    let m = JointTorqueCommand::decode(&received[0].1).unwrap();
    // 150 kB: three LC03 fragments (kept under the default 208 kB socket buffer)
    assert_eq!(m.num_joints, 18_750);
    assert_eq!(m.tau_d[18_749], 18_749.0 * 0.5);
    assert_eq!(dump_of(&AnyMessage::JointTorqueCommand(m)), msg_lines(&rest)[0].2);
}

#[test]
fn an_unusable_url_is_a_clear_error() {
    let ns = Netns::new("url");
    let err = ns.run_inside(|| Lcm::new(Some("udpm://300.1.1.1:7667")).err()).join().unwrap();
    assert!(matches!(err, Some(LcmError::Create { .. })), "{err:?}");
    assert!(err.unwrap().to_string().contains("teleskill lcm doctor"));
}

/// liblcm's reassembly of hand-made LC03 fragments: in order, reordered, fragment 0 arriving late, and a
/// message that lost a fragment is dropped alone (the next one decodes). Observed with liblcm 1.5.3 and NOT
/// claimed: a duplicated fragment is counted twice, so the message is delivered early with a gap of stale
/// bytes (same length, so it decodes, with wrong values); set TSK_FRAG_SCENARIOS="F_DUP=0,1,1,2" to see it.
#[test]
fn liblcm_reassembles_fragments_and_drops_only_a_message_missing_one() {
    let ns = Netns::new("frag");
    let py = gen_python("frag");
    let scenarios = std::env::var("TSK_FRAG_SCENARIOS").unwrap_or_else(|_| "F_INORDER=0,1,2 F_REORDERED=0,2,1 F_FIRST_LATE=1,0,2 F_LOST=0,2 F_AFTER_LOSS=0,1,2".into());
    let scenarios: Vec<&str> = scenarios.split(' ').collect();
    // expect the two complete messages; F_LOST is sent before F_AFTER_LOSS, so a wrongly delivered one shows
    let expect = if std::env::var("TSK_FRAG_SCENARIOS").is_err() { 4 } else { scenarios.len() };
    let (sub, subscribed) = rust_subscriber(&ns, expect, Duration::from_secs(30));
    subscribed.recv().unwrap();
    // the passive observer beside liblcm counts what liblcm drops silently
    let observer = ns.run_inside(|| FragmentObserver::start(URL, Duration::from_millis(300)).unwrap()).join().unwrap();
    let mut child = ns
        .command(&python())
        .arg(peer_script())
        .arg(&py)
        .arg("frag")
        .args(&scenarios)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    wait_ready(&mut out, "the fragment sender");
    writeln!(child.stdin.take().unwrap(), "GO").unwrap();
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut out, &mut rest).unwrap();
    assert!(child.wait().unwrap().success());
    let sent = msg_lines(&rest);
    let received = sub.join().unwrap();
    let got: Vec<&str> = received.iter().map(|(c, _)| c.as_str()).collect();
    eprintln!("received: {got:?}");
    for (ch, data) in &received {
        let m = AnyMessage::decode(data).unwrap_or_else(|e| panic!("{ch}: {e}"));
        let (_, _, dump) = sent.iter().find(|(c, _, _)| c == ch).unwrap();
        assert!(&dump_of(&m) == dump, "{ch}: reassembled message differs from the one sent");
    }
    if std::env::var("TSK_FRAG_SCENARIOS").is_err() {
        assert_eq!(got, ["F_INORDER", "F_REORDERED", "F_FIRST_LATE", "F_AFTER_LOSS"], "only the message missing a fragment may be dropped");
        // the observer counted that loss, on its channel, and nothing else
        std::thread::sleep(Duration::from_millis(500));
        let stats = observer.stats();
        eprintln!("observer: {stats:?}");
        assert_eq!(stats.lost_fragmented, [("F_LOST".to_string(), 1)].into_iter().collect());
        assert_eq!(stats.reassembled, 4);
        assert_eq!(stats.sequence_gaps, 0);
    }
}
