//! `teleskill dmp …` and `teleskill bench dmp` (skills crate front-end).

pub fn run(_argv: &[String]) -> Result<(), String> {
    Err("dmp: not built yet".into())
}

pub fn bench() -> Result<(), String> {
    Err("bench dmp: not built yet".into())
}
