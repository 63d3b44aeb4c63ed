//! 1. Generates the Rust codec from the `.lcm` files in `lcm_types/` (the single source of every type).
//! 2. Binds liblcm's C API with bindgen and links liblcm statically, so wire and log behaviour are LCM's own.
//!
//! liblcm is found, in order: `LCM_PREFIX` (a directory with `include/lcm/lcm.h` and `lib/liblcm.a`), the
//! pip `lcm` wheel (`python3 -c 'import lcm'` → its site-packages holds `include/` and `lib/`; `PYTHON`
//! picks the interpreter), then Debian's `liblcm-dev` under `/usr`. Static linking keeps binaries free of an
//! rpath into site-packages; liblcm's one runtime dependency, GLib, is the system's `libglib-2.0.so.0`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn has_lcm(prefix: &Path) -> bool {
    prefix.join("include/lcm/lcm.h").is_file()
}

fn find_lcm() -> Result<(PathBuf, PathBuf), String> {
    println!("cargo:rerun-if-env-changed=LCM_PREFIX");
    println!("cargo:rerun-if-env-changed=PYTHON");
    let mut tried = Vec::new();
    if let Some(p) = std::env::var_os("LCM_PREFIX") {
        let p = PathBuf::from(p);
        if has_lcm(&p) {
            return Ok((p.join("include"), p.join("lib")));
        }
        tried.push(format!("LCM_PREFIX={} (no include/lcm/lcm.h)", p.display()));
    }
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let code = "import lcm, os; print(os.path.dirname(os.path.dirname(os.path.abspath(lcm.__file__))))";
    match Command::new(&python).args(["-c", code]).output() {
        Ok(out) if out.status.success() => {
            let p = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
            if has_lcm(&p) {
                return Ok((p.join("include"), p.join("lib")));
            }
            tried.push(format!("the pip wheel at {} (no include/lcm/lcm.h)", p.display()));
        }
        Ok(_) => tried.push(format!("`{python} -c 'import lcm'` (module not installed)")),
        Err(e) => tried.push(format!("`{python}` ({e})")),
    }
    for p in ["/usr", "/usr/local"] {
        let p = Path::new(p);
        if has_lcm(p) {
            let lib = ["lib/x86_64-linux-gnu", "lib/aarch64-linux-gnu", "lib"]
                .iter()
                .map(|l| p.join(l))
                .find(|l| l.join("liblcm.a").is_file() || l.join("liblcm.so").exists())
                .unwrap_or_else(|| p.join("lib"));
            return Ok((p.join("include"), lib));
        }
        tried.push(format!("{}/include/lcm/lcm.h", p.display()));
    }
    Err(format!(
        "teleskill-lcm needs liblcm (headers and library). Install it with `pip install lcm` \
         (scripts/install-deps.sh does), or set LCM_PREFIX to a prefix holding include/lcm/lcm.h and lib/liblcm.a. \
         Tried: {}",
        tried.join("; ")
    ))
}

fn bind_lcm() {
    let (include, lib) = find_lcm().unwrap_or_else(|e| panic!("{e}"));
    println!("cargo:rerun-if-changed={}", include.join("lcm/lcm.h").display());
    println!("cargo:include={}", include.display());
    println!("cargo:lib={}", lib.display());
    println!("cargo:rustc-link-search=native={}", lib.display());
    if lib.join("liblcm.a").is_file() {
        println!("cargo:rustc-link-lib=static=lcm");
        // liblcm.a's own dependencies; GLib by its runtime name (no -dev package needed)
        println!("cargo:rustc-link-lib=dylib:+verbatim=libglib-2.0.so.0");
        println!("cargo:rustc-link-lib=dylib=pthread");
        println!("cargo:rustc-link-lib=dylib=m");
    } else {
        println!("cargo:rustc-link-lib=dylib=lcm");
    }
    let header = "#include <lcm/lcm.h>\n#include <lcm/eventlog.h>\n";
    let bindings = bindgen::Builder::default()
        .header_contents("teleskill_lcm_wrapper.h", header)
        .clang_arg(format!("-I{}", include.display()))
        .allowlist_function("lcm_.*")
        .allowlist_type("lcm_.*")
        .allowlist_var("LCM_.*")
        .layout_tests(false)
        .generate()
        .unwrap_or_else(|e| panic!("teleskill-lcm: bindgen over {}/lcm/lcm.h failed: {e} (bindgen needs libclang: apt install libclang-dev)", include.display()));
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("lcm_sys.rs");
    bindings.write_to_file(out).unwrap();
}

fn main() {
    bind_lcm();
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
    let mut code = teleskill_lcm_gen::generate_rust(&schema);
    // the .lcm sources themselves, so tools (lcm-gen -j for lcm-spy) can regenerate other languages' types
    code.push_str("\n/// The `.lcm` files the types were generated from: (file name, contents).\npub const LCM_SOURCES: &[(&str, &str)] = &[\n");
    for (name, text) in &sources {
        code.push_str(&format!("    ({name:?}, {text:?}),\n"));
    }
    code.push_str("];\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("lcm_types.rs");
    std::fs::write(&out, code).unwrap();
}
