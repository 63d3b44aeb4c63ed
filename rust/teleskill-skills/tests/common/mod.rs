//! Demo generators shared by the integration tests (deterministic, seeded).
#![allow(dead_code)]

use nalgebra::{Quaternion, Vector3};
use teleskill_skills::demo::Demo;
use teleskill_skills::quat;

pub fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// Small deterministic Gaussian generator (xorshift + Box–Muller).
pub struct Gauss(u64);
impl Gauss {
    pub fn new(seed: u64) -> Gauss {
        Gauss(seed.max(1))
    }
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    pub fn sample(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// Reach with a via-point bump and a 150° rotation about a tilted axis.
pub fn curved_demo(n: usize, duration: f64, noise_m: f64, noise_rad: f64, seed: u64) -> (Demo, Demo) {
    let mut g = Gauss::new(seed);
    let p0 = Vector3::new(0.4, -0.2, 0.3);
    let p1 = Vector3::new(0.6, 0.15, 0.25);
    let axis = Vector3::new(0.2, 0.3, 1.0).normalize();
    let q0 = quat::exp_half(&(Vector3::new(1.0, 0.0, 0.0) * 0.5));
    let (mut t, mut p, mut q, mut pn, mut qn) = (vec![], vec![], vec![], vec![], vec![]);
    for i in 0..n {
        let ti = duration * i as f64 / (n - 1) as f64;
        let s = min_jerk(ti / duration);
        let bump = (std::f64::consts::PI * s).sin();
        let pos = p0 + (p1 - p0) * s + Vector3::new(0.0, 0.0, 0.08) * bump + Vector3::new(-0.03, 0.0, 0.0) * bump * bump;
        let rot = quat::exp_half(&(axis * (0.5 * 150f64.to_radians() * s))) * q0;
        t.push(ti);
        p.push(pos);
        q.push(rot);
        pn.push(pos + Vector3::new(g.sample(), g.sample(), g.sample()) * noise_m);
        let dq = quat::exp_half(&(Vector3::new(g.sample(), g.sample(), g.sample()) * (0.5 * noise_rad)));
        qn.push(dq * rot);
    }
    let _ = Quaternion::<f64>::identity();
    (Demo::new(t.clone(), p, Some(q)).unwrap(), Demo::new(t, pn, Some(qn)).unwrap())
}
