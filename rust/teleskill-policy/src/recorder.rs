//! The synchronised dataset recorder (thesis §8.3.1, "Data set": every stream sampled on one
//! clock at 20 Hz).
//!
//! Feed it every sample of a run (1 kHz from the loop, or the messages of a log, in time
//! order) between [`Recorder::start`] and [`Recorder::stop`]; it keeps the first sample at or
//! after each grid time t₀ + k/rate (so all streams of a row come from one loop tick), and on
//! `stop` writes one episode directory. Each start/stop pair is one episode.
//!
//! ## On-disk layout (`teleskill-dataset/1`)
//! ```text
//! DIR/dataset.json                 {"format": "teleskill-dataset/1", "rate_hz": 20, "horizon": N,
//!                                   "episodes": ["episode_000", …]}
//! DIR/episode_000/samples.csv      one row per grid time, header row first:
//!     t                            robot clock [s]
//!     px py pz qw qx qy qz         tip pose [m, base; quaternion w,x,y,z]
//!     vx vy vz wx wy wz            tip twist [m/s, rad/s, base]
//!     fx fy fz mx my mz            filtered external wrench at the tip [N, N·m, base]
//!     q1..q7 dq1..dq7              joint state [rad, rad/s]
//!     cpx cpy cpz cqw cqx cqy cqz  commanded pose (the demonstrator's target; = the pose when none)
//!     image image_t                frame file relative to the episode ("" = none) and its time [s]
//!     a1_px … a1_qz … aN_qz        action label: the commanded pose at rows k+1 … k+N (7 each;
//!                                  past the episode's end the last row's command is repeated)
//! DIR/episode_000/frames/…         the frames named in `image` (written by the image source)
//! ```
//! Loadable with NumPy only (`teleskill.policy.load_episode`). Rows are kept in memory (capacity
//! reserved at `start` from the maximum duration, so recording at 1 kHz does not allocate
//! until that is exceeded) and written at `stop`, outside the loop.

use crate::{Observation, PolicyError};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Format tag of the dataset index.
pub const DATASET_FORMAT: &str = "teleskill-dataset/1";

/// One recorded sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    pub observation: Observation,
    /// Commanded pose (position, quaternion w,x,y,z).
    pub command: [f64; 7],
    /// Index of the frame file (`frames/NNNNNN.pgm`) and its time, if a frame belongs to this sample.
    pub frame: Option<(u32, f64)>,
}

/// Records episodes into one dataset directory.
pub struct Recorder {
    dir: PathBuf,
    rate_hz: f64,
    horizon: usize,
    rows: Vec<Sample>,
    next_time: f64,
    recording: bool,
    episodes: Vec<String>,
    capacity: usize,
}

fn io(e: impl std::fmt::Display) -> PolicyError {
    PolicyError::Io(e.to_string())
}

impl Recorder {
    /// A recorder writing into `dir` (created) at `rate_hz`, labels of `horizon` poses; at most
    /// `max_episode_s` seconds are kept per episode (more is refused, not grown).
    pub fn new(dir: impl AsRef<Path>, rate_hz: f64, horizon: usize, max_episode_s: f64) -> Result<Self, PolicyError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1000.0) {
            return Err(PolicyError::Config(format!("rate_hz must be in (0, 1000], got {rate_hz}")));
        }
        if horizon == 0 || horizon > crate::MAX_STEPS {
            return Err(PolicyError::Config(format!("horizon must be 1..{}, got {horizon}", crate::MAX_STEPS)));
        }
        if !(max_episode_s.is_finite() && max_episode_s > 0.0 && max_episode_s * rate_hz <= 1e7) {
            return Err(PolicyError::Config(format!("max_episode_s must be > 0 and ≤ 1e7 rows at the rate, got {max_episode_s}")));
        }
        std::fs::create_dir_all(dir.as_ref()).map_err(io)?;
        Ok(Recorder {
            dir: dir.as_ref().to_path_buf(),
            rate_hz,
            horizon,
            rows: Vec::new(),
            next_time: 0.0,
            recording: false,
            episodes: Vec::new(),
            capacity: (max_episode_s * rate_hz).ceil() as usize + 1,
        })
    }

    /// Directory of the episode being (or next to be) recorded.
    pub fn episode_dir(&self) -> PathBuf {
        self.dir.join(format!("episode_{:03}", self.episodes.len()))
    }

    /// Starts an episode at robot time `t0`.
    pub fn start(&mut self, t0: f64) -> Result<(), PolicyError> {
        if self.recording {
            return Err(PolicyError::Config("recorder: start while recording".into()));
        }
        self.rows.clear();
        self.rows.reserve(self.capacity);
        self.next_time = t0;
        self.recording = true;
        std::fs::create_dir_all(self.episode_dir().join("frames")).map_err(io)?;
        Ok(())
    }

    /// True if a sample at `t` would be kept (so an image source renders only those frames).
    pub fn due(&self, t: f64) -> bool {
        self.recording && t >= self.next_time - 1e-9 && self.rows.len() < self.capacity
    }

    /// Offers one sample; returns true if it became a row.
    pub fn push(&mut self, s: &Sample) -> bool {
        if !self.due(s.observation.time) {
            return false;
        }
        self.rows.push(*s);
        self.next_time += 1.0 / self.rate_hz;
        // never fall behind by more than one row after a gap in the input
        if s.observation.time > self.next_time + 1.0 / self.rate_hz {
            self.next_time = s.observation.time + 1.0 / self.rate_hz;
        }
        true
    }

    /// Ends the episode and writes it; returns its directory.
    pub fn stop(&mut self) -> Result<PathBuf, PolicyError> {
        if !self.recording {
            return Err(PolicyError::Config("recorder: stop without start".into()));
        }
        self.recording = false;
        let dir = self.episode_dir();
        let mut out = String::with_capacity(self.rows.len() * 600);
        out.push_str("t,px,py,pz,qw,qx,qy,qz,vx,vy,vz,wx,wy,wz,fx,fy,fz,mx,my,mz");
        for i in 1..=7 {
            let _ = write!(out, ",q{i}");
        }
        for i in 1..=7 {
            let _ = write!(out, ",dq{i}");
        }
        out.push_str(",cpx,cpy,cpz,cqw,cqx,cqy,cqz,image,image_t");
        for i in 1..=self.horizon {
            for c in ["px", "py", "pz", "qw", "qx", "qy", "qz"] {
                let _ = write!(out, ",a{i}_{c}");
            }
        }
        out.push('\n');
        let n = self.rows.len();
        for (k, r) in self.rows.iter().enumerate() {
            let o = &r.observation;
            let _ = write!(out, "{:.6}", o.time);
            for v in o.position.iter().chain(&o.orientation).chain(&o.twist).chain(&o.wrench).chain(&o.q).chain(&o.dq).chain(&r.command) {
                let _ = write!(out, ",{v:.9}");
            }
            match r.frame {
                Some((idx, t)) => {
                    let _ = write!(out, ",frames/{idx:06}.pgm,{t:.6}");
                }
                None => out.push_str(",,"),
            }
            for i in 1..=self.horizon {
                let j = (k + i).min(n - 1);
                for v in &self.rows[j].command {
                    let _ = write!(out, ",{v:.9}");
                }
            }
            out.push('\n');
        }
        std::fs::write(dir.join("samples.csv"), out).map_err(io)?;
        self.episodes.push(dir.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default());
        let index = serde_json::json!({
            "format": DATASET_FORMAT,
            "rate_hz": self.rate_hz,
            "horizon": self.horizon,
            "episodes": self.episodes,
        });
        std::fs::write(self.dir.join("dataset.json"), serde_json::to_string_pretty(&index).map_err(io)?).map_err(io)?;
        Ok(dir)
    }
}

/// Writes a single-channel frame `[H, W]` of values in [0, 1] as binary PGM (P5, 8 bit).
pub fn write_pgm(path: &Path, width: usize, height: usize, pixels: &[f32]) -> Result<(), PolicyError> {
    if pixels.len() != width * height {
        return Err(PolicyError::Input(format!("frame: {} pixels for {width}×{height}", pixels.len())));
    }
    let mut bytes = format!("P5\n{width} {height}\n255\n").into_bytes();
    bytes.extend(pixels.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8));
    std::fs::write(path, bytes).map_err(io)
}
