//! Log files through liblcm's eventlog, checked against LCM's own tools: lcm-logger records teleskill's
//! stream and teleskill reads it; Python `lcm.EventLog` reads teleskill's log; lcm-logplayer replays a log
//! into teleskill's subscriber. Missing tools, namespace or root make these tests FAIL (never skip).

mod common;
use common::*;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use teleskill_lcm::*;

const URL: &str = "udpm://239.255.76.67:7667?ttl=0";

fn write_sample_log(path: &std::path::Path) -> Vec<(String, i64, AnyMessage)> {
    let mut log = Log::create(path.to_str().unwrap()).unwrap();
    let mut buf = vec![0u8; 4096];
    let mut written = Vec::new();
    for (i, m) in sample_messages().into_iter().enumerate() {
        let n = m.encode(&mut buf).unwrap();
        let t = 1_765_000_000_000_000 + i as i64 * 1000;
        log.write(&channel_of(&m), t, &buf[..n]).unwrap();
        written.push((channel_of(&m), t, m));
    }
    written
}

#[test]
fn python_eventlog_reads_teleskills_log() {
    let dir = scratch("log-py");
    lcm_gen_into(&dir);
    let path = dir.join("teleskill.lcmlog");
    let written = write_sample_log(&path);
    let out = run(Command::new(python()).arg(peer_script()).arg(dir.join("py")).arg("eventlog").arg(&path));
    let events: Vec<&str> = out.lines().filter(|l| l.starts_with("EVENT ")).collect();
    assert_eq!(events.len(), written.len(), "{out}");
    for (k, (line, (ch, t, m))) in events.iter().zip(&written).enumerate() {
        let mut it = line.splitn(4, ' ');
        let (_, num, ts, rest) = (it.next(), it.next().unwrap(), it.next().unwrap(), it.next().unwrap());
        assert_eq!(num, k.to_string());
        assert_eq!(ts, t.to_string());
        assert_eq!(rest, format!("MSG {ch} {} {}", m.type_name(), dump_of(m)));
    }
    // and teleskill reads its own log back
    let back: Vec<LogEvent> = Log::open_read(path.to_str().unwrap()).unwrap().collect();
    assert_eq!(back.len(), written.len());
    for (e, (ch, t, m)) in back.iter().zip(&written) {
        assert_eq!((&e.channel, e.timestamp), (ch, *t));
        assert_eq!(dump_of(&AnyMessage::decode(&e.data).unwrap()), dump_of(m), "bitwise, NaN payloads included");
    }
}

#[test]
fn lcm_logger_records_teleskills_stream_and_teleskill_reads_it() {
    let ns = Netns::new("logger");
    let dir = scratch("log-logger");
    let path = dir.join("recorded.lcmlog");
    let mut logger = ns
        .command("lcm-logger")
        .args(["-f", "--flush-interval=10", "-l", URL])
        .arg(&path)
        .stdout(Stdio::null())
        .process_group(0)
        .spawn()
        .expect("lcm-logger (pip lcm) must be installed");
    let end = Instant::now() + Duration::from_secs(10);
    while !path.exists() && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(path.exists(), "lcm-logger did not create its log");
    std::thread::sleep(Duration::from_millis(300));
    let samples = sample_messages();
    let to_send = samples.clone();
    let stats = ns
        .run_inside(move || {
            let names: Vec<String> = to_send.iter().map(channel_of).collect();
            let refs: Vec<&str> = names.iter().map(String::as_str).collect();
            let publisher = Publisher::spawn(Some(URL), &refs, 16).unwrap();
            for round in 0..3 {
                for (i, m) in to_send.iter().enumerate() {
                    let mut m = m.clone();
                    if let AnyMessage::RobotState(s) = &mut m {
                        s.utime += round;
                    }
                    assert!(publisher.push(i, m));
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            publisher.shutdown()
        })
        .join()
        .unwrap();
    assert_eq!(stats.published, 3 * samples.len() as u64);
    std::thread::sleep(Duration::from_millis(300));
    // pip's lcm-logger wrapper does not forward SIGINT to its native child: signal the process group
    // SAFETY: plain kill(2) on the group we created.
    unsafe { libc::kill(-(logger.id() as i32), libc::SIGINT) };
    assert!(logger.wait().is_ok());
    let events: Vec<LogEvent> = Log::open_read(path.to_str().unwrap()).unwrap().filter(|e| e.channel.starts_with("TSK_")).collect();
    assert_eq!(events.len(), 3 * samples.len(), "lcm-logger recorded {} events", events.len());
    let mut robot_utimes = Vec::new();
    for e in &events {
        let m = AnyMessage::decode(&e.data).unwrap_or_else(|err| panic!("{}: {err}", e.channel));
        assert_eq!(e.channel, channel_of(&m));
        match &m {
            AnyMessage::RobotState(s) => robot_utimes.push(s.utime),
            other => assert!(samples.iter().any(|s| dump_of(s) == dump_of(other)), "{}: recorded values differ", e.channel),
        }
        assert!(e.timestamp > 1_700_000_000_000_000, "lcm-logger stamps receive time in µs");
    }
    let base = match &samples[0] {
        AnyMessage::RobotState(s) => s.utime,
        _ => unreachable!(),
    };
    assert_eq!(robot_utimes, vec![base, base + 1, base + 2]);
}

#[test]
fn lcm_logplayer_replays_into_teleskills_subscriber() {
    let ns = Netns::new("player");
    let dir = scratch("log-player");
    let path = dir.join("replay.lcmlog");
    let written = write_sample_log(&path);
    let expect = written.len();
    let (tx, rx) = std::sync::mpsc::channel();
    let sub = ns.run_inside(move || {
        let mut lcm = Lcm::new(Some(URL)).unwrap();
        let got: Arc<Mutex<Vec<(String, AnyMessage)>>> = Arc::default();
        let g = got.clone();
        lcm.subscribe("TSK_.*", move |ch, data, _| g.lock().unwrap().push((ch.to_string(), AnyMessage::decode(data).unwrap()))).unwrap();
        tx.send(()).unwrap();
        let end = Instant::now() + Duration::from_secs(20);
        while got.lock().unwrap().len() < expect && Instant::now() < end {
            lcm.handle_timeout(50).unwrap();
        }
        let v = got.lock().unwrap().clone();
        v
    });
    rx.recv().unwrap();
    let status = ns.command("lcm-logplayer").args(["-s", "5", "-l", URL]).arg(&path).status().expect("lcm-logplayer (pip lcm) must be installed");
    assert!(status.success());
    let got = sub.join().unwrap();
    assert_eq!(got.len(), expect, "replayed {} of {expect}", got.len());
    for ((ch, m), (wch, _, wm)) in got.iter().zip(&written) {
        assert_eq!((ch, dump_of(m)), (wch, dump_of(wm)));
    }
}
