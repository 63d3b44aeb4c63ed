//! Demonstrations: validated time series of poses, and their CSV form
//! (header `t,x,y,z,qw,qx,qy,qz` or `t,x,y,z`; SI units; quaternion Hamilton w first).

use crate::error::Error;
use crate::quat;
use nalgebra::{Quaternion, Vector3};

/// Quaternions whose norm differs from 1 by more than this are rejected (then renormalised).
pub const UNIT_TOLERANCE: f64 = 1e-3;
/// Fewest samples a demonstration may have.
pub const MIN_SAMPLES: usize = 5;

/// A validated demonstration: strictly increasing time, finite values, unit quaternions.
#[derive(Debug, Clone, PartialEq)]
pub struct Demo {
    /// Sample times \[s\], strictly increasing.
    pub t: Vec<f64>,
    /// Positions \[m\], base frame.
    pub position: Vec<Vector3<f64>>,
    /// Orientations (unit), if demonstrated.
    pub orientation: Option<Vec<Quaternion<f64>>>,
}

impl Demo {
    /// Validates and builds a demonstration (quaternions within [`UNIT_TOLERANCE`] are renormalised).
    pub fn new(t: Vec<f64>, position: Vec<Vector3<f64>>, orientation: Option<Vec<Quaternion<f64>>>) -> Result<Demo, Error> {
        if t.len() < MIN_SAMPLES {
            return Err(Error::InvalidDemo { reason: format!("need at least {MIN_SAMPLES} samples, got {}", t.len()) });
        }
        if position.len() != t.len() {
            return Err(Error::SizeMismatch { field: "position", expected: t.len(), got: position.len() });
        }
        for (i, w) in t.windows(2).enumerate() {
            if !(w[1] > w[0]) {
                return Err(Error::InvalidDemo {
                    reason: format!("time is not strictly increasing at sample {} ({} then {})", i + 1, w[0], w[1]),
                });
            }
        }
        if let Some(i) = t.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: format!("t at sample {i}") });
        }
        if let Some(i) = position.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(Error::NonFinite { field: format!("position at sample {i}") });
        }
        let orientation = match orientation {
            None => None,
            Some(qs) => {
                if qs.len() != t.len() {
                    return Err(Error::SizeMismatch { field: "orientation", expected: t.len(), got: qs.len() });
                }
                let mut out = Vec::with_capacity(qs.len());
                for (i, q) in qs.iter().enumerate() {
                    if !quat::to_wxyz(q).iter().all(|v| v.is_finite()) {
                        return Err(Error::NonFinite { field: format!("quaternion at sample {i}") });
                    }
                    let n = q.norm();
                    if (n - 1.0).abs() > UNIT_TOLERANCE {
                        return Err(Error::InvalidDemo { reason: format!("quaternion at sample {i} is not unit (norm {n:.6})") });
                    }
                    out.push(q / n);
                }
                Some(out)
            }
        };
        Ok(Demo { t, position, orientation })
    }

    /// Duration \[s\].
    pub fn duration(&self) -> f64 {
        self.t[self.t.len() - 1] - self.t[0]
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Never empty once validated.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Parses CSV text with a header naming the columns; `t,x,y,z` are required, `qw,qx,qy,qz`
    /// optional (all four or none). Extra columns are ignored.
    pub fn parse_csv(text: &str) -> Result<Demo, Error> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines.next().ok_or(Error::Csv { line: 1, reason: "empty file".into() })?;
        let names: Vec<&str> = header.split(',').map(|s| s.trim()).collect();
        let col = |n: &str| names.iter().position(|c| *c == n);
        let mut idx = [0usize; 4];
        for (k, n) in ["t", "x", "y", "z"].iter().enumerate() {
            idx[k] = col(n).ok_or_else(|| Error::Csv { line: 1, reason: format!("missing column `{n}` (header: {header})") })?;
        }
        let qcols: Vec<Option<usize>> = ["qw", "qx", "qy", "qz"].iter().map(|n| col(n)).collect();
        let has_q = qcols.iter().any(|c| c.is_some());
        if has_q {
            if let Some(k) = qcols.iter().position(|c| c.is_none()) {
                return Err(Error::Csv { line: 1, reason: format!("missing column `{}` (orientation needs qw,qx,qy,qz)", ["qw", "qx", "qy", "qz"][k]) });
            }
        }
        let (mut t, mut p, mut q) = (Vec::new(), Vec::new(), Vec::new());
        for (i, line) in lines {
            let fields: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
            if fields.len() != names.len() {
                return Err(Error::Csv { line: i + 1, reason: format!("expected {} fields, got {}", names.len(), fields.len()) });
            }
            let num = |c: usize| -> Result<f64, Error> {
                let v: f64 = fields[c].parse().map_err(|_| Error::Csv { line: i + 1, reason: format!("`{}` is not a number", fields[c]) })?;
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(Error::Csv { line: i + 1, reason: format!("non-finite value `{}` in column `{}`", fields[c], names[c]) })
                }
            };
            t.push(num(idx[0])?);
            p.push(Vector3::new(num(idx[1])?, num(idx[2])?, num(idx[3])?));
            if has_q {
                let c: Vec<usize> = qcols.iter().map(|c| c.unwrap()).collect();
                q.push(Quaternion::new(num(c[0])?, num(c[1])?, num(c[2])?, num(c[3])?));
            }
        }
        Demo::new(t, p, if has_q { Some(q) } else { None })
    }
}

/// Formats a trajectory as CSV with the same columns as the demonstration format.
pub fn format_csv(t: &[f64], position: &[Vector3<f64>], orientation: Option<&[Quaternion<f64>]>) -> String {
    let mut s = String::with_capacity(t.len() * 96);
    s.push_str(if orientation.is_some() { "t,x,y,z,qw,qx,qy,qz\n" } else { "t,x,y,z\n" });
    for i in 0..t.len() {
        let p = position[i];
        match orientation {
            Some(q) => {
                let q = q[i];
                s.push_str(&format!("{:.6},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}\n", t[i], p.x, p.y, p.z, q.w, q.i, q.j, q.k));
            }
            None => s.push_str(&format!("{:.6},{:.9},{:.9},{:.9}\n", t[i], p.x, p.y, p.z)),
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_errors_are_clear() {
        let e = Demo::parse_csv("t,x,y\n0,1,2\n").unwrap_err();
        assert!(e.to_string().contains("missing column `z`"), "{e}");
        let e = Demo::parse_csv("t,x,y,z\n0,0,0,0\n1,0,0,0\n0.5,0,0,0\n2,0,0,0\n3,0,0,0\n").unwrap_err();
        assert!(e.to_string().contains("not strictly increasing"), "{e}");
        let e = Demo::parse_csv("t,x,y,z\n0,0,0,0\n1,NaN,0,0\n").unwrap_err();
        assert!(e.to_string().contains("non-finite"), "{e}");
        let mut text = String::from("t,x,y,z,qw,qx,qy,qz\n");
        for i in 0..6 {
            text.push_str(&format!("{i},0,0,0,{},0,0,0\n", if i == 3 { 0.9 } else { 1.0 }));
        }
        let e = Demo::parse_csv(&text).unwrap_err();
        assert!(e.to_string().contains("not unit"), "{e}");
        let e = Demo::parse_csv("t,x,y,z,qw\n0,0,0,0,1\n").unwrap_err();
        assert!(e.to_string().contains("missing column `qx`"), "{e}");
    }
}
