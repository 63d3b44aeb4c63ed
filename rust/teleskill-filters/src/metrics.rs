//! Teleoperation user-study metrics (thesis §3.4): NASA-TLX raw and weighted workload
//! (Hart & Staveland 1988), learning and execution time, contact-force mean/variance;
//! a CSV reader and per-interface summaries for `teleskill metrics tlx`.

use crate::error::{Error, Result};

/// The six NASA-TLX subscales in the thesis' order and abbreviations: Mental, Physical and
/// Temporal Demand, Performance, Effort, Frustration.
pub const TLX_SUBSCALES: [&str; 6] = ["MD", "PD", "TD", "PE", "EF", "FR"];
/// Number of pairwise comparisons in the weighting step, C(6, 2); the weights sum to it.
pub const TLX_PAIRWISE_COMPARISONS: usize = 15;
/// Rating scale maximum used in the thesis (0–21).
pub const THESIS_TLX_SCALE_MAX: f64 = 21.0;

/// Mean and unbiased (n − 1) variance; variance is 0 for a single value, NaN for none.
pub fn mean_variance(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = xs.iter().sum::<f64>() / n;
    if xs.len() == 1 {
        return (mean, 0.0);
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var)
}

fn check_ratings(ratings: &[f64; 6], scale_max: f64) -> Result<()> {
    if !(scale_max.is_finite() && scale_max > 0.0) {
        return Err(Error::OutOfRange { field: "scale_max", reason: "must be finite and > 0" });
    }
    for &r in ratings {
        if !r.is_finite() {
            return Err(Error::NonFinite { field: "TLX rating" });
        }
        if !(0.0..=scale_max).contains(&r) {
            return Err(Error::OutOfRange { field: "TLX rating", reason: "outside [0, scale_max]" });
        }
    }
    Ok(())
}

/// Raw TLX ("RTLX", Hart 2006): the unweighted mean of the six ratings, on the rating scale.
pub fn raw_tlx(ratings: &[f64; 6], scale_max: f64) -> Result<f64> {
    check_ratings(ratings, scale_max)?;
    Ok(ratings.iter().sum::<f64>() / 6.0)
}

/// Weighted TLX (Hart & Staveland 1988): `Σ wᵢ rᵢ / 15`, where `wᵢ ∈ {0…5}` counts how often
/// subscale i was chosen in the 15 pairwise comparisons.
pub fn weighted_tlx(ratings: &[f64; 6], weights: &[f64; 6], scale_max: f64) -> Result<f64> {
    check_ratings(ratings, scale_max)?;
    for &w in weights {
        if !((0.0..=5.0).contains(&w) && w.fract() == 0.0) {
            return Err(Error::OutOfRange { field: "TLX weight", reason: "must be an integer tally in 0…5" });
        }
    }
    if weights.iter().sum::<f64>() != TLX_PAIRWISE_COMPARISONS as f64 {
        return Err(Error::OutOfRange { field: "TLX weights", reason: "must sum to 15 (one per pairwise comparison)" });
    }
    Ok(ratings.iter().zip(weights).map(|(r, w)| r * w).sum::<f64>() / TLX_PAIRWISE_COMPARISONS as f64)
}

/// Contact-force statistics of one trial. C layout: `tsk_force_statistics`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct ForceStatistics {
    pub mean: f64,
    /// Unbiased sample variance \[N²\].
    pub variance: f64,
    /// Mean absolute error against the desired force (NaN without one).
    pub mean_abs_error: f64,
    pub samples: usize,
}

pub fn force_statistics(samples: &[f64], desired: Option<f64>) -> Result<ForceStatistics> {
    if samples.is_empty() {
        return Err(Error::TooFew { field: "force samples", needed: 1, got: 0 });
    }
    if samples.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { field: "force samples" });
    }
    let (mean, variance) = mean_variance(samples);
    let mean_abs_error = desired.map_or(f64::NAN, |d| samples.iter().map(|f| (f - d).abs()).sum::<f64>() / samples.len() as f64);
    Ok(ForceStatistics { mean, variance, mean_abs_error, samples: samples.len() })
}

/// One participant × interface row of a study CSV.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyRow {
    /// 1-based line of the row in its CSV file (0 when the row was not read from a file).
    pub line: usize,
    pub participant: String,
    pub interface: String,
    pub ratings: [f64; 6],
    pub weights: Option<[f64; 6]>,
    pub learning_time_s: Option<f64>,
    pub execution_time_s: Option<f64>,
    /// Path of a force-sample CSV (resolved by the caller).
    pub force_file: Option<String>,
    /// Filled by the caller from `force_file`, or from `force_mean`/`force_var` columns.
    pub force: Option<ForceStatistics>,
}

/// Parses a study CSV with a header. Required columns: `participant, interface, MD, PD, TD, PE,
/// EF, FR`; optional: `w_MD … w_FR` (all six), `learning_time_s`, `execution_time_s`,
/// `force_mean`, `force_var`, `force_file`. Empty cells of optional columns mean "not recorded".
pub fn parse_study_csv(text: &str) -> Result<Vec<StudyRow>> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let (_, header) = lines.next().ok_or(Error::Parse { line: 1, reason: "empty file (need a header row)".into() })?;
    let cols: Vec<String> = header.split(',').map(|c| c.trim().to_string()).collect();
    let find = |name: &str| cols.iter().position(|c| c.eq_ignore_ascii_case(name));
    let need = |name: &str| find(name).ok_or(Error::Parse { line: 1, reason: format!("missing column '{name}'") });
    let participant = need("participant")?;
    let interface = need("interface")?;
    let rating_cols: Vec<usize> = TLX_SUBSCALES.iter().map(|s| need(s)).collect::<Result<_>>()?;
    let weight_cols: Vec<Option<usize>> = TLX_SUBSCALES.iter().map(|s| find(&format!("w_{s}"))).collect();
    let has_weights = weight_cols.iter().all(Option::is_some);
    if !has_weights && weight_cols.iter().any(Option::is_some) {
        return Err(Error::Parse { line: 1, reason: "either all six w_* weight columns or none".into() });
    }
    let (learn, exec, fmean, fvar, ffile) = (find("learning_time_s"), find("execution_time_s"), find("force_mean"), find("force_var"), find("force_file"));
    let mut rows = Vec::new();
    for (i, line) in lines {
        let lineno = i + 1;
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != cols.len() {
            return Err(Error::Parse { line: lineno, reason: format!("{} cells, header has {}", cells.len(), cols.len()) });
        }
        let num = |c: usize| -> Result<f64> {
            let v: f64 = cells[c].parse().map_err(|_| Error::Parse { line: lineno, reason: format!("'{}' in column '{}' is not a number", cells[c], cols[c]) })?;
            if !v.is_finite() {
                return Err(Error::Parse { line: lineno, reason: format!("column '{}' is not finite", cols[c]) });
            }
            Ok(v)
        };
        let opt = |c: Option<usize>| -> Result<Option<f64>> {
            match c {
                Some(c) if !cells[c].is_empty() => num(c).map(Some),
                _ => Ok(None),
            }
        };
        let mut ratings = [0.0; 6];
        for (r, &c) in ratings.iter_mut().zip(&rating_cols) {
            *r = num(c)?;
        }
        let weights = if has_weights {
            let mut w = [0.0; 6];
            for (w, c) in w.iter_mut().zip(&weight_cols) {
                *w = num(c.unwrap())?;
            }
            Some(w)
        } else {
            None
        };
        let force = match (opt(fmean)?, opt(fvar)?) {
            (Some(mean), Some(variance)) => Some(ForceStatistics { mean, variance, mean_abs_error: f64::NAN, samples: 0 }),
            (None, None) => None,
            _ => return Err(Error::Parse { line: lineno, reason: "force_mean and force_var go together".into() }),
        };
        rows.push(StudyRow {
            line: lineno,
            participant: cells[participant].to_string(),
            interface: cells[interface].to_string(),
            ratings,
            weights,
            learning_time_s: opt(learn)?,
            execution_time_s: opt(exec)?,
            force_file: ffile.map(|c| cells[c].to_string()).filter(|s| !s.is_empty()),
            force,
        });
    }
    if rows.is_empty() {
        return Err(Error::TooFew { field: "study rows", needed: 1, got: 0 });
    }
    Ok(rows)
}

/// Mean and sample standard deviation over the participants that recorded a quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    pub std_dev: f64,
}

impl Summary {
    pub fn of(values: impl Iterator<Item = f64>) -> Summary {
        let v: Vec<f64> = values.collect();
        let (mean, var) = mean_variance(&v);
        Summary { n: v.len(), mean, std_dev: var.sqrt() }
    }
}

/// Scores of one row.
#[derive(Debug, Clone, PartialEq)]
pub struct RowScores {
    pub participant: String,
    pub interface: String,
    pub raw_tlx: f64,
    pub weighted_tlx: Option<f64>,
}

/// Per-interface summary (interfaces in order of first appearance).
#[derive(Debug, Clone, PartialEq)]
pub struct InterfaceSummary {
    pub interface: String,
    pub subscales: [Summary; 6],
    pub raw_tlx: Summary,
    pub weighted_tlx: Summary,
    pub learning_time_s: Summary,
    pub execution_time_s: Summary,
    pub force_mean: Summary,
    pub force_variance: Summary,
}

/// Scores every row and summarises per interface.
pub fn summarise(rows: &[StudyRow], scale_max: f64) -> Result<(Vec<RowScores>, Vec<InterfaceSummary>)> {
    let mut scores = Vec::with_capacity(rows.len());
    for r in rows {
        // name the row's line, the subscale, its value and the scale in the error
        let at_row = |e: Error| {
            let detail = match r.ratings.iter().zip(TLX_SUBSCALES).find(|(v, _)| !(v.is_finite() && (0.0..=scale_max).contains(*v))) {
                Some((v, name)) => format!("{name} = {v} is outside the rating scale [0, {scale_max}] ({e})"),
                None => e.to_string(),
            };
            Error::Parse { line: r.line, reason: format!("participant {} / {}: {detail}", r.participant, r.interface) }
        };
        let raw = raw_tlx(&r.ratings, scale_max).map_err(at_row)?;
        let weighted = match &r.weights {
            Some(w) => Some(weighted_tlx(&r.ratings, w, scale_max).map_err(at_row)?),
            None => None,
        };
        scores.push(RowScores { participant: r.participant.clone(), interface: r.interface.clone(), raw_tlx: raw, weighted_tlx: weighted });
    }
    let mut interfaces: Vec<&str> = Vec::new();
    for r in rows {
        if !interfaces.contains(&r.interface.as_str()) {
            interfaces.push(&r.interface);
        }
    }
    let summaries = interfaces
        .iter()
        .map(|&name| {
            let idx: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].interface == name).collect();
            let sub = |k: usize| Summary::of(idx.iter().map(|&i| rows[i].ratings[k]));
            InterfaceSummary {
                interface: name.to_string(),
                subscales: [sub(0), sub(1), sub(2), sub(3), sub(4), sub(5)],
                raw_tlx: Summary::of(idx.iter().map(|&i| scores[i].raw_tlx)),
                weighted_tlx: Summary::of(idx.iter().filter_map(|&i| scores[i].weighted_tlx)),
                learning_time_s: Summary::of(idx.iter().filter_map(|&i| rows[i].learning_time_s)),
                execution_time_s: Summary::of(idx.iter().filter_map(|&i| rows[i].execution_time_s)),
                force_mean: Summary::of(idx.iter().filter_map(|&i| rows[i].force.map(|f| f.mean))),
                force_variance: Summary::of(idx.iter().filter_map(|&i| rows[i].force.map(|f| f.variance))),
            }
        })
        .collect();
    Ok((scores, summaries))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tlx_scores() {
        let r = [12.0, 6.0, 9.0, 3.0, 15.0, 0.0];
        assert!((raw_tlx(&r, 21.0).unwrap() - 7.5).abs() < 1e-15);
        let w = [5.0, 1.0, 3.0, 2.0, 4.0, 0.0];
        // (60 + 6 + 27 + 6 + 60 + 0)/15 = 10.6
        assert!((weighted_tlx(&r, &w, 21.0).unwrap() - 10.6).abs() < 1e-12);
        assert!(weighted_tlx(&r, &[5.0, 5.0, 5.0, 0.0, 0.0, 1.0], 21.0).is_err()); // sums to 16
        assert!(weighted_tlx(&r, &[6.0, 5.0, 4.0, 0.0, 0.0, 0.0], 21.0).is_err()); // tally > 5
        assert!(raw_tlx(&[22.0, 0.0, 0.0, 0.0, 0.0, 0.0], 21.0).is_err());
        assert!(raw_tlx(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0], 21.0).is_err());
    }

    #[test]
    fn csv_and_summary() {
        let csv = "participant,interface,MD,PD,TD,PE,EF,FR,learning_time_s,force_mean,force_var\n\
                   p1,touchx,14,10,8,4,12,3,120,10.2,1.5\n\
                   p1,mouse,7,5,6,6,9,5,60,,\n\
                   p2,touchx,12,8,9,5,11,4,150,9.8,2.5\n";
        let rows = parse_study_csv(csv).unwrap();
        assert_eq!(rows.len(), 3);
        let (scores, sums) = summarise(&rows, 21.0).unwrap();
        assert!((scores[0].raw_tlx - 51.0 / 6.0).abs() < 1e-12);
        assert_eq!(sums[0].interface, "touchx");
        assert!((sums[0].subscales[0].mean - 13.0).abs() < 1e-12 && (sums[0].subscales[0].std_dev - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(sums[0].force_mean.n, 2);
        assert!((sums[0].force_variance.mean - 2.0).abs() < 1e-12);
        assert_eq!(sums[1].force_mean.n, 0);
        assert!((sums[1].learning_time_s.mean - 60.0).abs() < 1e-12);
        assert!(matches!(parse_study_csv("participant,interface,MD\n"), Err(Error::Parse { .. })));
        assert!(matches!(parse_study_csv(""), Err(Error::Parse { .. })));
        assert!(matches!(parse_study_csv("participant,interface,MD,PD,TD,PE,EF,FR\np,i,1,2,x,4,5,6\n"), Err(Error::Parse { line: 2, .. })));
        let f = force_statistics(&[9.0, 10.0, 11.0], Some(10.0)).unwrap();
        assert!((f.variance - 1.0).abs() < 1e-15 && (f.mean_abs_error - 2.0 / 3.0).abs() < 1e-15);
        assert!(force_statistics(&[], None).is_err());
    }
}
