//! Generates the Rust codec from the `.lcm` files in `lcm_types/` (the single source of every type).

use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let types_dir = std::env::var_os("TELESKILL_LCM_TYPES_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest.join("../../lcm_types"));
    println!("cargo:rerun-if-env-changed=TELESKILL_LCM_TYPES_DIR");
    println!("cargo:rerun-if-changed={}", types_dir.display());
    let mut files: Vec<PathBuf> = std::fs::read_dir(&types_dir)
        .unwrap_or_else(|e| panic!("teleskill-lcm: cannot read LCM types directory {}: {e}", types_dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    files.sort();
    let mut sources = Vec::new();
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
        let text = std::fs::read_to_string(f).unwrap_or_else(|e| panic!("teleskill-lcm: reading {}: {e}", f.display()));
        sources.push((f.file_name().unwrap().to_string_lossy().into_owned(), text));
    }
    let schema = teleskill_lcm_gen::schema_from_sources(sources.iter().map(|(n, t)| (n.as_str(), t.as_str())))
        .unwrap_or_else(|e| panic!("teleskill-lcm: invalid LCM types: {e}"));
    let code = teleskill_lcm_gen::generate_rust(&schema);
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("lcm_types.rs");
    std::fs::write(&out, code).unwrap();
}
