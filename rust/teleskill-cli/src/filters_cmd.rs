//! `teleskill metrics …` and `teleskill bench filters` (filters crate front-end).

pub fn run_metrics(_argv: &[String]) -> Result<(), String> {
    Err("metrics: not built yet".into())
}

pub fn bench() -> Result<(), String> {
    Err("bench filters: not built yet".into())
}
