//! `teleskill control …`, `teleskill sim …` and `teleskill bench control` (control crate front-end).

pub fn run(_argv: &[String]) -> Result<(), String> {
    Err("control: not built yet".into())
}

pub fn bench() -> Result<(), String> {
    Err("bench control: not built yet".into())
}
