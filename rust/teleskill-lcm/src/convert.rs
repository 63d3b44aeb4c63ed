//! Recorded streams → CSV: the demonstration format `dmp fit --demo` reads (`t,x,y,z,qw,qx,qy,qz`) from
//! `demonstration_sample_t` or `robot_state_t`, and a generic one-column-per-field CSV for any type.

use crate::codec::{FieldValue, FieldVisitor};
use crate::transport::LogEvent;
use crate::{AnyMessage, RobotState};

/// Unit quaternion (w, x, y, z) of a rotation matrix given column-major in a 4×4 homogeneous transform
/// (libfranka's `O_T_EE` layout: element (row r, column c) at `c * 4 + r`). Shepperd's method: the largest
/// of w², x², y², z² is computed from the trace first, which keeps the division well conditioned.
pub fn quaternion_from_column_major(t: &[f64; 16]) -> [f64; 4] {
    let m = |r: usize, c: usize| t[c * 4 + r];
    let trace = m(0, 0) + m(1, 1) + m(2, 2);
    let q = if trace > 0.0 {
        let s = 2.0 * (trace + 1.0).sqrt();
        [0.25 * s, (m(2, 1) - m(1, 2)) / s, (m(0, 2) - m(2, 0)) / s, (m(1, 0) - m(0, 1)) / s]
    } else if m(0, 0) > m(1, 1) && m(0, 0) > m(2, 2) {
        let s = 2.0 * (1.0 + m(0, 0) - m(1, 1) - m(2, 2)).sqrt();
        [(m(2, 1) - m(1, 2)) / s, 0.25 * s, (m(0, 1) + m(1, 0)) / s, (m(0, 2) + m(2, 0)) / s]
    } else if m(1, 1) > m(2, 2) {
        let s = 2.0 * (1.0 + m(1, 1) - m(0, 0) - m(2, 2)).sqrt();
        [(m(0, 2) - m(2, 0)) / s, (m(0, 1) + m(1, 0)) / s, 0.25 * s, (m(1, 2) + m(2, 1)) / s]
    } else {
        let s = 2.0 * (1.0 + m(2, 2) - m(0, 0) - m(1, 1)).sqrt();
        [(m(1, 0) - m(0, 1)) / s, (m(0, 2) + m(2, 0)) / s, (m(1, 2) + m(2, 1)) / s, 0.25 * s]
    };
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}

/// End-effector pose of a robot state: position [m] and orientation (w, x, y, z) from `o_t_ee`.
pub fn robot_state_pose(s: &RobotState) -> ([f64; 3], [f64; 4]) {
    ([s.o_t_ee[12], s.o_t_ee[13], s.o_t_ee[14]], quaternion_from_column_major(&s.o_t_ee))
}

/// Time window on the demonstration clock [s], inclusive.
#[derive(Debug, Clone, Copy, Default)]
pub struct Window {
    pub from: Option<f64>,
    pub to: Option<f64>,
}

/// The demonstration CSV of every event on `channel` (`demonstration_sample_t`: its `t`; `robot_state_t`:
/// `utime` relative to the first sample). Time restarts at 0 at the window's first sample; quaternion signs
/// are kept continuous (q and −q are the same rotation; a flip would look like a 2π jump to a DMP).
pub fn demo_csv(events: impl IntoIterator<Item = LogEvent>, channel: &str, window: Window) -> Result<String, String> {
    let mut rows: Vec<(f64, [f64; 3], [f64; 4])> = Vec::new();
    let mut first_utime = None;
    let mut seen = 0usize;
    for e in events.into_iter().filter(|e| e.channel == channel) {
        seen += 1;
        let msg = AnyMessage::decode(&e.data).map_err(|err| format!("{channel} event {}: {err}", e.event_number))?;
        let (t, p, q) = match &msg {
            AnyMessage::DemonstrationSample(d) => (d.t, d.position, d.orientation),
            AnyMessage::RobotState(s) => {
                let t0 = *first_utime.get_or_insert(s.utime);
                let (p, q) = robot_state_pose(s);
                ((s.utime - t0) as f64 * 1e-6, p, q)
            }
            other => {
                return Err(format!(
                    "channel {channel} carries {}; a demonstration needs teleskill.demonstration_sample_t or teleskill.robot_state_t (use --format fields for other types)",
                    other.type_name()
                ))
            }
        };
        if window.from.is_some_and(|f| t < f) || window.to.is_some_and(|to| t > to) {
            continue;
        }
        if !(t.is_finite() && p.iter().chain(q.iter()).all(|v| v.is_finite())) {
            return Err(format!("{channel} event {}: non-finite time or pose", e.event_number));
        }
        rows.push((t, p, q));
    }
    if seen == 0 {
        return Err(format!("no events on channel {channel}"));
    }
    if rows.is_empty() {
        return Err(format!("{seen} events on {channel}, none inside the --from/--to window"));
    }
    let t0 = rows[0].0;
    let mut out = String::from("t,x,y,z,qw,qx,qy,qz\n");
    let mut prev: Option<[f64; 4]> = None;
    for (t, p, mut q) in rows {
        if let Some(pq) = prev {
            if pq.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                q = q.map(|v| -v);
            }
        }
        prev = Some(q);
        out.push_str(&format!("{},{},{},{},{},{},{},{}\n", t - t0, p[0], p[1], p[2], q[0], q[1], q[2], q[3]));
    }
    Ok(out)
}

struct Columns {
    names: Vec<String>,
    values: Vec<String>,
    prefix: Vec<String>,
}

fn column(prefix: &[String], name: &str, index: &[usize]) -> String {
    let mut c = prefix.concat();
    c.push_str(name);
    for i in index {
        c.push_str(&format!("[{i}]"));
    }
    c
}

impl FieldVisitor for Columns {
    fn field(&mut self, name: &'static str, index: &[usize], value: FieldValue<'_>) {
        self.names.push(column(&self.prefix, name, index));
        let v = match value {
            FieldValue::Str(s) if s.contains([',', '"', '\n', '\r']) => format!("\"{}\"", s.replace('"', "\"\"")),
            other => other.to_string(),
        };
        self.values.push(v);
    }
    fn enter(&mut self, name: &'static str, index: &[usize]) {
        self.prefix.push(column(&[], name, index) + ".");
    }
    fn leave(&mut self) {
        self.prefix.pop();
    }
}

/// One row per event on `channel`: `log_time` (the log's timestamp [µs]) then every field (arrays one
/// column per element, `q[0]`…). Errors when the columns change mid-log (a variable array changed length).
pub fn fields_csv(events: impl IntoIterator<Item = LogEvent>, channel: &str) -> Result<String, String> {
    let mut out = String::new();
    let mut header: Option<Vec<String>> = None;
    for e in events.into_iter().filter(|e| e.channel == channel) {
        let msg = AnyMessage::decode(&e.data).map_err(|err| format!("{channel} event {}: {err}", e.event_number))?;
        let mut c = Columns { names: Vec::new(), values: Vec::new(), prefix: Vec::new() };
        msg.visit_fields(&mut c);
        match &header {
            None => {
                out.push_str("log_time,");
                out.push_str(&c.names.join(","));
                out.push('\n');
                header = Some(c.names);
            }
            Some(h) if *h != c.names => {
                return Err(format!(
                    "{channel} event {}: the columns changed ({} → {} fields; a variable-length array changed size)",
                    e.event_number,
                    h.len(),
                    c.names.len()
                ))
            }
            Some(_) => {}
        }
        out.push_str(&e.timestamp.to_string());
        out.push(',');
        out.push_str(&c.values.join(","));
        out.push('\n');
    }
    if header.is_none() {
        return Err(format!("no events on channel {channel}"));
    }
    Ok(out)
}
