//! Helpers shared by the peer tests: paths, running tools. A missing tool fails the test (never skips).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

pub fn lcm_type_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(repo_root().join("lcm_types"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    v.sort();
    v
}

pub fn python() -> String {
    std::env::var("PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Runs a command and returns stdout; panics with its stderr (and a hint) when it fails or is missing.
pub fn run(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap_or_else(|e| {
        panic!("cannot run {:?}: {e} (install the LCM tools with `pip install lcm`, see scripts/install-deps.sh)", cmd)
    });
    if !out.status.success() {
        panic!("{:?} failed: {}\n{}", cmd, out.status, String::from_utf8_lossy(&out.stderr));
    }
    String::from_utf8(out.stdout).unwrap()
}

/// A fresh scratch directory under the target directory.
pub fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// lcm-gen's Python (`dir/py`) and C (`dir/c`) code for every teleskill type.
pub fn lcm_gen_into(dir: &Path) {
    let files = lcm_type_files();
    std::fs::create_dir_all(dir.join("c")).unwrap();
    run(Command::new("lcm-gen").arg("-p").arg("--ppath").arg(dir.join("py")).args(&files));
    run(Command::new("lcm-gen")
        .arg("-c")
        .arg("--c-cpath")
        .arg(dir.join("c"))
        .arg("--c-hpath")
        .arg(dir.join("c"))
        .args(&files));
}

/// Field dump in the format of tests/peer/lcmgen_cases.py: `path=value;...`.
pub struct Dump {
    pub out: Vec<String>,
    prefix: Vec<String>,
}

impl Dump {
    pub fn new() -> Dump {
        Dump { out: Vec::new(), prefix: Vec::new() }
    }
}

fn path(prefix: &[String], name: &str, index: &[usize]) -> String {
    let mut p: String = prefix.concat();
    p.push_str(name);
    if !index.is_empty() {
        p.push('[');
        p.push_str(&index.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(","));
        p.push(']');
    }
    p
}

impl teleskill_lcm::FieldVisitor for Dump {
    fn field(&mut self, name: &'static str, index: &[usize], value: teleskill_lcm::FieldValue<'_>) {
        use teleskill_lcm::FieldValue::*;
        let v = match value {
            F64(x) => format!("d{:016x}", x.to_bits()),
            F32(x) => format!("f{:08x}", x.to_bits()),
            Str(s) => format!("s{}", s.bytes().map(|b| format!("{b:02x}")).collect::<String>()),
            Bool(b) => format!("b{}", b as u8),
            I8(x) => format!("i{x}"),
            I16(x) => format!("i{x}"),
            I32(x) => format!("i{x}"),
            I64(x) => format!("i{x}"),
            Byte(x) => format!("i{x}"),
        };
        self.out.push(format!("{}={v}", path(&self.prefix, name, index)));
    }
    fn enter(&mut self, name: &'static str, index: &[usize]) {
        self.prefix.push(path(&[], name, index) + ".");
    }
    fn leave(&mut self) {
        self.prefix.pop();
    }
}

pub fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

pub fn unhex(s: &str) -> Vec<u8> {
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
}
