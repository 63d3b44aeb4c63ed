//! `teleskill metrics …` and `teleskill bench filters` (front-end of the teleskill-filters crate).
//!
//! Public subcommands: `metrics tlx`, `metrics homography`, `metrics contour`, `metrics mask`,
//! `metrics ultrasound`, `metrics thickness`. `metrics filter` runs a filter over a CSV for the
//! cross-language peer tests (tests/python/test_filters_*.py); it is not in the main usage text.

use crate::args::{time_per_call, Args};
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3, Vector6};
use serde_json::{json, Value};
use std::path::Path;
use teleskill_filters::emg::{EmgConfig, EmgProcessor};
use teleskill_filters::kalman::{ft_constant_model, ft_constant_rate_model, Gate, KalmanFilter, KalmanModel, KalmanState, CHI2_999};
use teleskill_filters::lowpass::{BiquadFilter, BiquadInit, FrankaLowPass, MovingAverage};
use teleskill_filters::metrics::{force_statistics, parse_study_csv, summarise, Summary, THESIS_TLX_SCALE_MAX, TLX_SUBSCALES};
use teleskill_filters::perception::{contour_properties, mask_properties, shape_metrics, thickness_statistics, ultrasound_centre_deviation, Homography, RegionProperties, TableMapping};
use teleskill_filters::smoothing::{savgol_filter, CriticallyDampedConfig, CriticallyDampedFilter, JerkLimitedConfig, JerkLimitedFilter};
use teleskill_filters::wrench::{default_ft_kalman, FrankaWrenchFilter, ToolPayload, WrenchInput, WrenchPipeline, WrenchPipelineConfig};
use teleskill_filters::Status;

const METRICS_USAGE: &str = "usage:
  teleskill metrics tlx FILE.csv [--scale 21] [--desired-force N] [--force-column fz] [--json OUT.json]
      columns: participant,interface,MD,PD,TD,PE,EF,FR [,w_MD..w_FR] [,learning_time_s]
               [,execution_time_s] [,force_mean,force_var | ,force_file]
  teleskill metrics homography --in POINTS.csv          (columns x,y,u,v; prints JSON)
  teleskill metrics contour --in CONTOUR.csv [--markers x0,y0,..,x3,y3] [--circle cx,cy,r]
  teleskill metrics mask --in MASK.u8 --width W --height H
  teleskill metrics ultrasound --width L --centre-x R   (thesis eq 8.1)
  teleskill metrics thickness --in HEIGHTS.csv          (first column)";

const TLX_FLAGS: &[&str] = &["scale", "desired-force", "force-column", "json"];

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

pub fn run_metrics(argv: &[String]) -> Result<(), String> {
    match argv.first().map(String::as_str) {
        Some("tlx") => tlx(&argv[1..]),
        Some("filter") => filter(&argv[1..]),
        Some("homography") => homography(&argv[1..]),
        Some("contour") => contour(&argv[1..]),
        Some("mask") => mask(&argv[1..]),
        Some("ultrasound") => ultrasound(&argv[1..]),
        Some("thickness") => thickness(&argv[1..]),
        Some("help") | Some("--help") | Some("-h") => Err(crate::args::help(METRICS_USAGE)),
        Some(other) => Err(format!("unknown metrics subcommand '{other}'\n{METRICS_USAGE}")),
        None => Err(format!("metrics needs a subcommand\n{METRICS_USAGE}")),
    }
}

/// Numeric CSV: a first line that does not parse is taken as a header; `nan` cells are NaN.
fn read_numeric_csv(path: &str) -> Result<Vec<Vec<f64>>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let parsed: Result<Vec<f64>, _> = line.split(',').map(|c| c.trim().parse::<f64>()).collect();
        match parsed {
            Ok(v) => rows.push(v),
            Err(_) if rows.is_empty() && i == 0 => continue,
            Err(_) => return Err(format!("{path}:{}: not a number in '{line}'", i + 1)),
        }
    }
    if let Some(first) = rows.first() {
        let n = first.len();
        if let Some(bad) = rows.iter().position(|r| r.len() != n) {
            return Err(format!("{path}: row {} has {} columns, expected {n}", bad + 1, rows[bad].len()));
        }
    }
    Ok(rows)
}

fn write_csv(path: &str, rows: &[Vec<f64>]) -> Result<(), String> {
    let mut out = String::new();
    for r in rows {
        let cells: Vec<String> = r.iter().map(|v| format!("{v:e}")).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    std::fs::write(path, out).map_err(|e| format!("{path}: {e}"))
}

fn columns(rows: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = rows.first().map_or(0, Vec::len);
    (0..n).map(|c| rows.iter().map(|r| r[c]).collect()).collect()
}

fn summary_json(s: &Summary) -> Value {
    json!({"n": s.n, "mean": nan_null(s.mean), "std": nan_null(s.std_dev)})
}

fn nan_null(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

fn fmt_summary(s: &Summary) -> String {
    match s.n {
        0 => "-".into(),
        1 => format!("{:.2}", s.mean),
        _ => format!("{:.2}±{:.2}", s.mean, s.std_dev),
    }
}

fn tlx(argv: &[String]) -> Result<(), String> {
    if argv.first().is_some_and(|a| crate::args::is_help_flag(a)) {
        return Args::parse_with_help(argv, TLX_FLAGS, METRICS_USAGE).map(|_| ());
    }
    let file = argv.first().filter(|a| !a.starts_with("--")).ok_or_else(|| format!("metrics tlx needs FILE.csv\n{METRICS_USAGE}"))?;
    let args = Args::parse_with_help(&argv[1..], TLX_FLAGS, METRICS_USAGE)?;
    let scale: f64 = args.get("scale").map_or(Ok(THESIS_TLX_SCALE_MAX), str::parse).map_err(|_| "--scale must be a number")?;
    let desired: Option<f64> = args.get("desired-force").map(str::parse).transpose().map_err(|_| "--desired-force must be a number")?;
    let force_column = args.get("force-column").unwrap_or("fz");
    let text = std::fs::read_to_string(file).map_err(|e| format!("{file}: {e}"))?;
    let mut rows = parse_study_csv(&text).map_err(|e| format!("{file}: {e}"))?;
    let base = Path::new(file).parent().unwrap_or(Path::new("."));
    let mut force_errors = Vec::new();
    for r in rows.iter_mut() {
        if let Some(f) = &r.force_file {
            let samples = read_force_column(&base.join(f), force_column)?;
            let stats = force_statistics(&samples, desired).map_err(|e| format!("{f}: {e}"))?;
            force_errors.push((r.participant.clone(), r.interface.clone(), stats.mean_abs_error));
            r.force = Some(stats);
        }
    }
    let (scores, summaries) = summarise(&rows, scale).map_err(|e| format!("{file}: {e}"))?;

    println!("NASA-TLX per participant (scale 0–{scale})");
    println!("{:<14}{:<14}{:>8}{:>10}{:>10}{:>10}{:>12}{:>12}", "participant", "interface", "raw", "weighted", "learn_s", "exec_s", "force_mean", "force_var");
    for (r, s) in rows.iter().zip(&scores) {
        let o = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        println!(
            "{:<14}{:<14}{:>8.2}{:>10}{:>10}{:>10}{:>12}{:>12}",
            r.participant, r.interface, s.raw_tlx, o(s.weighted_tlx), o(r.learning_time_s), o(r.execution_time_s), o(r.force.map(|f| f.mean)), o(r.force.map(|f| f.variance))
        );
    }
    println!("\nper interface (mean±sd)");
    let mut header = format!("{:<14}{:>4}", "interface", "n");
    for s in TLX_SUBSCALES {
        header.push_str(&format!("{s:>14}"));
    }
    println!("{header}{:>14}{:>14}{:>14}{:>14}{:>14}{:>14}", "raw", "weighted", "learn_s", "exec_s", "force_mean", "force_var");
    for s in &summaries {
        let mut line = format!("{:<14}{:>4}", s.interface, s.raw_tlx.n);
        for sub in &s.subscales {
            line.push_str(&format!("{:>14}", fmt_summary(sub)));
        }
        for v in [&s.raw_tlx, &s.weighted_tlx, &s.learning_time_s, &s.execution_time_s, &s.force_mean, &s.force_variance] {
            line.push_str(&format!("{:>14}", fmt_summary(v)));
        }
        println!("{line}");
    }
    if let Some(out) = args.get("json") {
        let doc = json!({
            "scale_max": scale,
            "rows": rows.iter().zip(&scores).map(|(r, s)| json!({
                "participant": r.participant, "interface": r.interface, "raw_tlx": s.raw_tlx,
                "weighted_tlx": s.weighted_tlx, "learning_time_s": r.learning_time_s, "execution_time_s": r.execution_time_s,
                "force_mean": r.force.map(|f| f.mean), "force_var": r.force.map(|f| f.variance),
                "force_mean_abs_error": r.force.map(|f| nan_null(f.mean_abs_error)),
            })).collect::<Vec<_>>(),
            "interfaces": summaries.iter().map(|s| json!({
                "interface": s.interface,
                "subscales": TLX_SUBSCALES.iter().zip(&s.subscales).map(|(n, v)| (n.to_string(), summary_json(v))).collect::<serde_json::Map<_, _>>(),
                "raw_tlx": summary_json(&s.raw_tlx), "weighted_tlx": summary_json(&s.weighted_tlx),
                "learning_time_s": summary_json(&s.learning_time_s), "execution_time_s": summary_json(&s.execution_time_s),
                "force_mean": summary_json(&s.force_mean), "force_var": summary_json(&s.force_variance),
            })).collect::<Vec<_>>(),
        });
        std::fs::write(out, serde_json::to_string_pretty(&doc).map_err(err)?).map_err(|e| format!("{out}: {e}"))?;
    }
    Ok(())
}

fn read_force_column(path: &Path, column: &str) -> Result<Vec<f64>, String> {
    let shown = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{shown}: {e}"))?;
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines.next().ok_or(format!("{shown}: empty"))?.split(',').map(str::trim).collect();
    let c = header.iter().position(|h| h.eq_ignore_ascii_case(column)).ok_or(format!("{shown}: no column '{column}' in header"))?;
    lines
        .enumerate()
        .map(|(i, l)| {
            l.split(',').nth(c).and_then(|v| v.trim().parse::<f64>().ok()).ok_or(format!("{shown}:{}: bad '{column}' value", i + 2))
        })
        .collect()
}

fn spec_f64(spec: &Value, key: &str) -> Result<f64, String> {
    spec.get(key).and_then(Value::as_f64).ok_or(format!("spec: '{key}' (number) is required"))
}

fn spec_array6(spec: &Value, key: &str) -> Result<[f64; 6], String> {
    let v: Vec<f64> = spec.get(key).and_then(Value::as_array).ok_or(format!("spec: '{key}' (6 numbers) is required"))?.iter().map(|x| x.as_f64().ok_or(format!("spec: '{key}' must hold numbers"))).collect::<Result<_, _>>()?;
    v.try_into().map_err(|v: Vec<f64>| format!("spec: '{key}' needs 6 numbers, got {}", v.len()))
}

fn spec_matrix(spec: &Value, key: &str, n: usize) -> Result<Option<Vec<f64>>, String> {
    let Some(rows) = spec.get(key) else { return Ok(None) };
    let rows = rows.as_array().ok_or(format!("spec: '{key}' must be an {n}×{n} array"))?;
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.as_array().cloned().unwrap_or_default()).map(|x| x.as_f64().unwrap_or(f64::NAN)).collect();
    if rows.len() != n || flat.len() != n * n {
        return Err(format!("spec: '{key}' must be {n}×{n}"));
    }
    Ok(Some(flat))
}

fn status_code(s: Status) -> f64 {
    s as i32 as f64
}

fn run_kalman<const NX: usize>(model: KalmanModel<NX, 6>, spec: &Value, input: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, String> {
    let x0 = match spec.get("x0").and_then(Value::as_array) {
        Some(v) if v.len() == NX => SVector::<f64, NX>::from_iterator(v.iter().map(|x| x.as_f64().unwrap_or(f64::NAN))),
        Some(v) => return Err(format!("spec: x0 needs {NX} numbers, got {}", v.len())),
        None => SVector::zeros(),
    };
    let p0 = match spec_matrix(spec, "p0", NX)? {
        Some(flat) => SMatrix::<f64, NX, NX>::from_row_slice(&flat),
        None => SMatrix::identity() * spec.get("p0_scale").and_then(Value::as_f64).unwrap_or(1.0),
    };
    let gate = match spec.get("gate").and_then(Value::as_f64) {
        Some(t) => Gate::Mahalanobis(t),
        None => Gate::Off,
    };
    let mut kf = KalmanFilter::new(model, KalmanState { x: x0, p: p0 }, gate).map_err(err)?;
    let mut out = Vec::with_capacity(input.len());
    for row in input {
        if row.len() != 6 {
            return Err(format!("kalman input needs 6 columns, got {}", row.len()));
        }
        let status = kf.step(&SVector::<f64, 6>::from_column_slice(row));
        let st = kf.state();
        let mut r: Vec<f64> = st.x.iter().copied().collect();
        for i in 0..NX {
            for j in 0..NX {
                r.push(st.p[(i, j)]);
            }
        }
        r.push(status_code(status));
        out.push(r);
    }
    Ok(out)
}

/// Hidden peer-test entry: `metrics filter --spec SPEC.json --in X.csv --out Y.csv`.
fn filter(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["spec", "in", "out"], METRICS_USAGE)?;
    let spec_path = args.require("spec")?;
    let spec: Value = serde_json::from_str(&std::fs::read_to_string(spec_path).map_err(|e| format!("{spec_path}: {e}"))?).map_err(|e| format!("{spec_path}: {e}"))?;
    let input = read_numeric_csv(args.require("in")?)?;
    if input.is_empty() {
        return Err("filter: input has no samples".into());
    }
    let kind = spec.get("kind").and_then(Value::as_str).ok_or("spec: 'kind' is required")?;
    let out: Vec<Vec<f64>> = match kind {
        "kalman" => {
            let dt = spec_f64(&spec, "dt")?;
            let (q, r) = (spec_array6(&spec, "q")?, spec_array6(&spec, "r")?);
            match spec.get("model").and_then(Value::as_str).unwrap_or("constant") {
                "constant" => run_kalman(ft_constant_model(dt, &q, &r).map_err(err)?, &spec, &input)?,
                "constant_rate" => run_kalman(ft_constant_rate_model(dt, &q, &r).map_err(err)?, &spec, &input)?,
                m => return Err(format!("spec: unknown kalman model '{m}' (constant, constant_rate)")),
            }
        }
        "butterworth" | "franka_lowpass" | "moving_average" => {
            let cols = columns(&input);
            let mut outs = Vec::with_capacity(cols.len());
            for col in &cols {
                let mut y = Vec::with_capacity(col.len());
                match kind {
                    "butterworth" => {
                        let init = match spec.get("init").and_then(Value::as_str).unwrap_or("zero") {
                            "zero" => BiquadInit::Zero,
                            "first_sample" => BiquadInit::FirstSample,
                            other => return Err(format!("spec: unknown init '{other}'")),
                        };
                        let mut f = BiquadFilter::<1>::butterworth(spec_f64(&spec, "dt")?, spec_f64(&spec, "cutoff_hz")?, init).map_err(err)?;
                        for &x in col {
                            f.step(&[x]);
                            y.push(f.output()[0]);
                        }
                    }
                    "franka_lowpass" => {
                        let mut f = FrankaLowPass::<1>::new(spec_f64(&spec, "dt")?, spec_f64(&spec, "cutoff_hz")?).map_err(err)?;
                        for &x in col {
                            f.step(&[x]);
                            y.push(f.output()[0]);
                        }
                    }
                    _ => {
                        let w = spec.get("window").and_then(Value::as_u64).ok_or("spec: 'window' (integer) is required")? as usize;
                        let mut f = MovingAverage::<1>::new(w).map_err(err)?;
                        for &x in col {
                            f.step(&[x]);
                            y.push(f.output()[0]);
                        }
                    }
                }
                outs.push(y);
            }
            (0..input.len()).map(|k| outs.iter().map(|c| c[k]).collect()).collect()
        }
        "savgol" => {
            let window = spec.get("window").and_then(Value::as_u64).ok_or("spec: 'window' (integer) is required")? as usize;
            let order = spec.get("polyorder").and_then(Value::as_u64).ok_or("spec: 'polyorder' (integer) is required")? as usize;
            let deriv = spec.get("deriv").and_then(Value::as_u64).unwrap_or(0) as usize;
            let delta = spec.get("delta").and_then(Value::as_f64).unwrap_or(1.0);
            let outs: Vec<Vec<f64>> = columns(&input).iter().map(|c| savgol_filter(c, window, order, deriv, delta).map_err(err)).collect::<Result<_, _>>()?;
            (0..input.len()).map(|k| outs.iter().map(|c| c[k]).collect()).collect()
        }
        "critically_damped" => {
            let cfg = CriticallyDampedConfig {
                dt: spec_f64(&spec, "dt")?,
                natural_frequency: spec_f64(&spec, "natural_frequency")?,
                max_velocity: spec.get("max_velocity").and_then(Value::as_f64).unwrap_or(f64::INFINITY),
                max_acceleration: spec.get("max_acceleration").and_then(Value::as_f64).unwrap_or(f64::INFINITY),
            };
            let mut out = Vec::with_capacity(input.len());
            let mut filters: Vec<CriticallyDampedFilter<1>> = input[0].iter().map(|&x0| CriticallyDampedFilter::new(cfg, SVector::from_element(x0))).collect::<Result<_, _>>().map_err(err)?;
            for row in &input {
                out.push(row.iter().zip(filters.iter_mut()).map(|(&x, f)| { f.step(&SVector::from_element(x)); f.position()[0] }).collect());
            }
            out
        }
        "emg" => {
            let flags = |key: &str| -> Result<[bool; 8], String> {
                let v: Vec<bool> = spec.get(key).and_then(Value::as_array).ok_or(format!("spec: '{key}' (8 booleans) is required"))?.iter().map(|b| b.as_bool().unwrap_or(false)).collect();
                v.try_into().map_err(|_| format!("spec: '{key}' needs 8 booleans"))
            };
            let eight = |key: &str| -> Result<[f64; 8], String> {
                let v: Vec<f64> = spec.get(key).and_then(Value::as_array).ok_or(format!("spec: '{key}' (8 numbers) is required"))?.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect();
                v.try_into().map_err(|_| format!("spec: '{key}' needs 8 numbers"))
            };
            let mut emg = EmgProcessor::new(EmgConfig {
                sample_time: spec_f64(&spec, "dt")?,
                envelope_cutoff_hz: spec_f64(&spec, "cutoff_hz")?,
                rest: eight("rest")?,
                mvc: eight("mvc")?,
                agonist: flags("agonist")?,
                antagonist: flags("antagonist")?,
                cocontraction_low: spec_f64(&spec, "cocontraction_low")?,
                cocontraction_high: spec_f64(&spec, "cocontraction_high")?,
                min_scale: spec_f64(&spec, "min_scale")?,
                max_scale: spec_f64(&spec, "max_scale")?,
            })
            .map_err(err)?;
            let mut out = Vec::with_capacity(input.len());
            for row in &input {
                let raw: [f64; 8] = row.as_slice().try_into().map_err(|_| format!("emg input needs 8 columns, got {}", row.len()))?;
                let status = emg.step(&raw);
                let o = emg.output();
                let mut r: Vec<f64> = o.envelope.iter().chain(o.normalised.iter()).copied().collect();
                r.extend([o.agonist, o.antagonist, o.cocontraction, o.stiffness_scale, status_code(status)]);
                out.push(r);
            }
            out
        }
        other => return Err(format!("spec: unknown kind '{other}' (kalman, butterworth, franka_lowpass, moving_average, savgol, critically_damped, emg)")),
    };
    write_csv(args.require("out")?, &out)
}

fn region_json(p: &RegionProperties) -> Value {
    let m = &p.moments;
    json!({
        "area": p.area, "centroid": p.centroid, "orientation": p.orientation,
        "major_axis": p.major_axis, "minor_axis": p.minor_axis,
        "moments": {"m00": m.m00, "m10": m.m10, "m01": m.m01, "m20": m.m20, "m11": m.m11, "m02": m.m02,
                    "mu20": m.mu20, "mu11": m.mu11, "mu02": m.mu02},
    })
}

fn points2(rows: &[Vec<f64>], first: usize, what: &str) -> Result<Vec<[f64; 2]>, String> {
    rows.iter().map(|r| r.get(first..first + 2).map(|p| [p[0], p[1]]).ok_or(format!("{what}: each row needs columns {}..{}", first + 1, first + 2))).collect()
}

fn homography(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["in"], METRICS_USAGE)?;
    let rows = read_numeric_csv(args.require("in")?)?;
    let src = points2(&rows, 0, "homography")?;
    let dst = points2(&rows, 2, "homography")?;
    let h = Homography::from_points(&src, &dst).map_err(err)?;
    let m = h.matrix;
    let rows: Vec<Vec<f64>> = (0..3).map(|i| (0..3).map(|j| m[(i, j)]).collect()).collect();
    println!("{}", json!({"homography": rows}));
    Ok(())
}

fn parse_list(text: &str, n: usize, flag: &str) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = text.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| format!("--{flag} needs {n} comma-separated numbers"))?;
    if v.len() != n {
        return Err(format!("--{flag} needs {n} comma-separated numbers, got {}", v.len()));
    }
    Ok(v)
}

/// `metrics contour --in C.csv [--markers x0,y0,…,x3,y3] [--circle cx,cy,r]`. With `--markers`
/// (image pixels of the four table markers, in the order of the rectified corners (0,0),
/// (0,500), (500,500), (500,0)) the contour is first mapped to table metres (thesis §6.3.1:
/// 500 px ↔ 12.5 cm), and `--circle` is then in metres too.
fn contour(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["in", "circle", "markers"], METRICS_USAGE)?;
    let rows = read_numeric_csv(args.require("in")?)?;
    let mut pts = points2(&rows, 0, "contour")?;
    if let Some(m) = args.get("markers") {
        let v = parse_list(m, 8, "markers")?;
        let markers = [[v[0], v[1]], [v[2], v[3]], [v[4], v[5]], [v[6], v[7]]];
        let map = TableMapping::thesis(&markers).map_err(err)?;
        pts = pts.iter().map(|&p| map.table(p).ok_or_else(|| format!("contour point {p:?} maps to infinity"))).collect::<Result<_, _>>()?;
    }
    let props = contour_properties(&pts).map_err(err)?;
    let mut doc = region_json(&props);
    if let Some(c) = args.get("circle") {
        let v = parse_list(c, 3, "circle")?;
        let s = shape_metrics(&pts, [v[0], v[1]], v[2]).map_err(err)?;
        doc["shape"] = json!({"x_error": s.x_error, "y_error": s.y_error, "x_over_y": s.x_over_y, "area_ratio": s.area_ratio,
                              "centre_offset": s.centre_offset, "x_extent": s.x_extent, "y_extent": s.y_extent});
    }
    println!("{doc}");
    Ok(())
}

fn mask(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["in", "width", "height"], METRICS_USAGE)?;
    let path = args.require("in")?;
    let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    let w: usize = args.require("width")?.parse().map_err(|_| "--width must be an integer")?;
    let h: usize = args.require("height")?.parse().map_err(|_| "--height must be an integer")?;
    let props = mask_properties(&bytes, w, h).map_err(err)?;
    println!("{}", region_json(&props));
    Ok(())
}

fn ultrasound(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["width", "centre-x"], METRICS_USAGE)?;
    let l: f64 = args.require("width")?.parse().map_err(|_| "--width must be a number")?;
    let r: f64 = args.require("centre-x")?.parse().map_err(|_| "--centre-x must be a number")?;
    println!("{}", json!({"delta_r": ultrasound_centre_deviation(l, r).map_err(err)?}));
    Ok(())
}

fn thickness(argv: &[String]) -> Result<(), String> {
    let args = Args::parse_with_help(argv, &["in"], METRICS_USAGE)?;
    let rows = read_numeric_csv(args.require("in")?)?;
    let h: Vec<f64> = rows.iter().filter_map(|r| r.first().copied()).collect();
    let t = thickness_statistics(&h).map_err(err)?;
    println!("{}", json!({"mean": t.mean, "variance": t.variance, "std": t.std_dev, "min": t.min, "max": t.max}));
    Ok(())
}

/// `teleskill bench filters`: median ns per step of each per-sample path, one JSON object.
pub fn bench() -> Result<(), String> {
    const ROUNDS: usize = 25;
    const BATCH: usize = 2000;
    let mut k = 0u64;
    let mut next = move || {
        k = k.wrapping_add(1);
        ((k as f64) * 0.013).sin()
    };
    let mut results = serde_json::Map::new();
    let mut record = |name: &str, ns: f64| {
        results.insert(name.to_string(), json!((ns * 10.0).round() / 10.0));
    };

    let mut lp = FrankaLowPass::<6>::new(0.001, 100.0).map_err(err)?;
    record("franka_lowpass_6ch", time_per_call(|| { let s = next(); lp.step(&[s; 6]); std::hint::black_box(lp.output()); }, ROUNDS, BATCH));
    let mut bw = BiquadFilter::<6>::butterworth(0.001, 30.0, BiquadInit::FirstSample).map_err(err)?;
    record("butterworth2_6ch", time_per_call(|| { let s = next(); bw.step(&[s; 6]); std::hint::black_box(bw.output()); }, ROUNDS, BATCH));
    let mut ma = MovingAverage::<6>::new(25).map_err(err)?;
    record("moving_average25_6ch", time_per_call(|| { let s = next(); ma.step(&[s; 6]); std::hint::black_box(ma.output()); }, ROUNDS, BATCH));
    let mut kf6 = default_ft_kalman(0.001, &[1e-2; 6], &[0.01; 6], Gate::Mahalanobis(CHI2_999[5])).map_err(err)?;
    record("kalman_ft_constant_6", time_per_call(|| { let s = next(); kf6.step(&Vector6::repeat(s)); std::hint::black_box(kf6.state()); }, ROUNDS, BATCH));
    let model12 = ft_constant_rate_model(0.001, &[1.0; 6], &[0.01; 6]).map_err(err)?;
    let mut kf12 = KalmanFilter::new(model12, KalmanState { x: SVector::zeros(), p: SMatrix::identity() }, Gate::Mahalanobis(CHI2_999[5])).map_err(err)?;
    record("kalman_ft_constant_rate_12", time_per_call(|| { let s = next(); kf12.step(&Vector6::repeat(s)); std::hint::black_box(kf12.state()); }, ROUNDS, BATCH));
    let rotation: Matrix3<f64> = *Rotation3::from_euler_angles(0.3, -0.2, 0.5).matrix();
    let mut pipe = WrenchPipeline::new(
        WrenchPipelineConfig::new(ToolPayload { mass: 0.7, com_in_flange: Vector3::new(0.0, 0.0, 0.05) }),
        default_ft_kalman(0.001, &[1e-2; 6], &[0.01; 6], Gate::Mahalanobis(CHI2_999[5])).map_err(err)?,
    )
    .map_err(err)?;
    record("wrench_pipeline", time_per_call(|| { let s = next(); pipe.step(&WrenchInput { raw_in_sensor: Vector6::repeat(s), o_r_ee: rotation }); std::hint::black_box(pipe.output()); }, ROUNDS, BATCH));
    let mut franka = FrankaWrenchFilter::new(default_ft_kalman(0.001, &[1e-2; 6], &[0.01; 6], Gate::Off).map_err(err)?).map_err(err)?;
    record("franka_wrench_filter", time_per_call(|| { let s = next(); franka.step(&Vector6::repeat(s), &rotation); std::hint::black_box(franka.output()); }, ROUNDS, BATCH));
    let mut smooth = CriticallyDampedFilter::<7>::new(CriticallyDampedConfig { dt: 0.001, natural_frequency: 30.0, max_velocity: 1.0, max_acceleration: 10.0 }, SVector::zeros()).map_err(err)?;
    record("critically_damped_7", time_per_call(|| { let s = next(); smooth.step(&SVector::repeat(s)); std::hint::black_box(smooth.position()); }, ROUNDS, BATCH));
    let mut jerk = JerkLimitedFilter::<7>::new(JerkLimitedConfig { dt: 0.001, natural_frequency: 10.0, max_velocity: 1.0, max_acceleration: 5.0, max_jerk: 100.0 }, SVector::zeros()).map_err(err)?;
    record("jerk_limited_7", time_per_call(|| { let s = next(); jerk.step(&SVector::repeat(s)); std::hint::black_box(jerk.position()); }, ROUNDS, BATCH));
    let mut emg = EmgProcessor::new(EmgConfig {
        sample_time: 0.005,
        envelope_cutoff_hz: 4.0,
        rest: [1.0; 8],
        mvc: [40.0; 8],
        agonist: [true, true, true, true, false, false, false, false],
        antagonist: [false, false, false, false, true, true, true, true],
        cocontraction_low: 0.1,
        cocontraction_high: 0.6,
        min_scale: 0.2,
        max_scale: 1.0,
    })
    .map_err(err)?;
    record("emg_8ch", time_per_call(|| { let s = next(); emg.step(&[30.0 * s; 8]); std::hint::black_box(emg.output()); }, ROUNDS, BATCH));
    let markers = [[102.0, 95.0], [88.0, 610.0], [640.0, 580.0], [600.0, 120.0]];
    let corners = [[0.0, 0.0], [0.0, 500.0], [500.0, 500.0], [500.0, 0.0]];
    record("homography_dlt_4pt", time_per_call(|| { let s = next(); let mut m = markers; m[0][0] += s; std::hint::black_box(Homography::from_points(&m, &corners).ok()); }, ROUNDS, BATCH / 10));
    let h = Homography::from_points(&markers, &corners).map_err(err)?;
    record("homography_map_point", time_per_call(|| { let s = next(); std::hint::black_box(h.map([300.0 + s, 200.0])); }, ROUNDS, BATCH));
    let disc: Vec<[f64; 2]> = (0..720).map(|i| { let t = i as f64 * std::f64::consts::TAU / 720.0; [250.0 + 100.0 * t.cos(), 250.0 + 90.0 * t.sin()] }).collect();
    record("contour_properties_720pt", time_per_call(|| { std::hint::black_box(contour_properties(std::hint::black_box(&disc)).ok()); }, ROUNDS, BATCH / 10));
    let mut obj = serde_json::Map::new();
    obj.insert("unit".into(), json!("ns per call (median)"));
    obj.extend(results);
    println!("{}", Value::Object(obj));
    Ok(())
}
