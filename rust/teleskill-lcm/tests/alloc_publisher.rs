//! The 1 kHz side of the publisher: `push` never allocates and never blocks; a full queue drops and counts.
//! liblcm's `file://` provider stands in for the network here (same publish path, no namespace needed).

mod common;
use teleskill_lcm::*;

#[global_allocator]
static ALLOC: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

fn file_url(tag: &str) -> (String, std::path::PathBuf) {
    let path = common::scratch(tag).join("out.lcmlog");
    (format!("file://{}?mode=w", path.display()), path)
}

#[test]
fn push_allocates_nothing_and_everything_queued_is_published() {
    let (url, path) = file_url("alloc-push");
    let publisher = Publisher::spawn(Some(&url), &["TSK_STATE", "TSK_STATUS"], 4096).unwrap();
    let mut state = RobotState::default();
    let mut status = ControllerStatus::default();
    let mut accepted = 0u64;
    let n = teleskill_testkit::allocations_during(|| {
        for i in 0..2000 {
            state.utime = i;
            state.q[0] = i as f64 * 1e-3;
            status.cycles = i;
            accepted += publisher.push(0, AnyMessage::RobotState(state.clone())) as u64;
            accepted += publisher.push(1, AnyMessage::ControllerStatus(status.clone())) as u64;
        }
    });
    assert_eq!(n, 0, "push allocated");
    let stats = publisher.shutdown();
    assert_eq!(stats.queued, accepted);
    assert_eq!(stats.queued + stats.dropped, 4000);
    assert_eq!(stats.published, stats.queued);
    assert_eq!(stats.failed, 0);
    let events: Vec<LogEvent> = Log::open_read(path.to_str().unwrap()).unwrap().collect();
    assert_eq!(events.len() as u64, stats.published);
    // order is kept per channel
    let utimes: Vec<i64> = events.iter().filter(|e| e.channel == "TSK_STATE").map(|e| RobotState::decode(&e.data).unwrap().utime).collect();
    assert!(utimes.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn a_full_queue_drops_and_counts_instead_of_blocking() {
    let (url, _) = file_url("alloc-drop");
    let publisher = Publisher::spawn(Some(&url), &["TSK_STATE"], 8).unwrap();
    let state = RobotState::default();
    let mut refused = 0u64;
    for _ in 0..20_000 {
        refused += !publisher.push(0, AnyMessage::RobotState(state.clone())) as u64;
    }
    // an unknown channel number is refused and counted too
    assert!(!publisher.push(7, AnyMessage::RobotState(state.clone())));
    refused += 1;
    let stats = publisher.shutdown();
    assert!(refused > 1, "a burst of 20000 into 8 slots must overflow");
    assert_eq!(stats.dropped, refused);
    assert_eq!(stats.queued + stats.dropped, 20_001);
    assert_eq!(stats.published, stats.queued);
}

/// The slot publisher encodes on the caller's thread into preallocated slots: a type with a string
/// (wrench_t.frame_id) is pushed without cloning or allocating; what was pushed is what the log holds.
#[test]
fn slot_push_allocates_nothing_even_for_types_with_strings() {
    let (url, path) = file_url("alloc-slots");
    let publisher = SlotPublisher::spawn(Some(&url), &["S_STATE", "S_WRENCH"], 512).unwrap();
    let mut state = RobotState::default();
    let mut wrench = Wrench { frame_id: "sensor ü".into(), ..Default::default() };
    let mut accepted = 0u64;
    let n = teleskill_testkit::allocations_during(|| {
        for i in 0..200 {
            state.utime = i;
            wrench.utime = i;
            wrench.raw[0] = i as f64 * 0.5;
            accepted += publisher.push(0, &state) as u64;
            accepted += publisher.push(1, &wrench) as u64;
        }
        // an unknown channel is refused and counted, not a panic
        assert!(!publisher.push(2, &state));
    });
    assert_eq!(n, 0, "slot push allocated");
    assert!(publisher.flush(std::time::Duration::from_secs(10)));
    let stats = publisher.stats();
    assert_eq!((stats.queued, stats.published, stats.failed), (accepted, accepted, 0));
    assert_eq!(stats.dropped, 400 - accepted + 1);
    drop(publisher);
    let events: Vec<LogEvent> = Log::open_read(path.to_str().unwrap()).unwrap().collect();
    let wrenches: Vec<Wrench> = events.iter().filter(|e| e.channel == "S_WRENCH").map(|e| Wrench::decode(&e.data).unwrap()).collect();
    assert!(!wrenches.is_empty());
    for w in &wrenches {
        assert_eq!(w.frame_id, "sensor ü");
        assert_eq!(w.raw[0], w.utime as f64 * 0.5);
    }
    // a message larger than a slot fails (counted), it is not truncated
    let big = DemonstrationSample { num_joints: 200, q: vec![0.0; 200], ..Default::default() };
    let p2 = SlotPublisher::spawn(Some(&file_url("alloc-slots-big").0), &["BIG"], 4).unwrap();
    assert!(!p2.push(0, &big));
    assert_eq!(p2.stats().failed, 1);
    assert!(SlotPublisher::spawn(Some(&url), &["X"], 0).is_err());
}
