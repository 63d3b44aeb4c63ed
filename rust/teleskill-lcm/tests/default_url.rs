//! `Lcm::new(None)` honours `LCM_DEFAULT_URL` (liblcm's rule). Its own test binary with a single test, so
//! setting the variable cannot race another thread reading the environment.

mod common;
use teleskill_lcm::*;

#[test]
fn lcm_default_url_is_honoured() {
    let log = common::scratch("default-url").join("via-env.lcmlog");
    let url = format!("file://{}?mode=w", log.display());
    // SAFETY: the only test of this binary; no other thread reads the environment now.
    unsafe { std::env::set_var("LCM_DEFAULT_URL", &url) };
    {
        let lcm = Lcm::new(None).unwrap();
        assert_eq!(lcm.url(), url);
        let mut buf = [0u8; 1024];
        lcm.publish_message(c"TSK_ENV", &RobotState { utime: 99, ..Default::default() }, &mut buf).unwrap();
    }
    let events: Vec<LogEvent> = Log::open_read(log.to_str().unwrap()).unwrap().collect();
    assert_eq!(events.len(), 1, "the message must land in the file LCM_DEFAULT_URL names");
    assert_eq!(events[0].channel, "TSK_ENV");
    assert_eq!(RobotState::decode(&events[0].data).unwrap().utime, 99);
}
