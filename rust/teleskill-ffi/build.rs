//! Sets the shared library's SONAME. ABI policy: while the version is 0.x the SONAME carries
//! major.minor (`libteleskill.so.0.1`), from 1.0 on only the major.
fn main() {
    let major = std::env::var("CARGO_PKG_VERSION_MAJOR").unwrap();
    let minor = std::env::var("CARGO_PKG_VERSION_MINOR").unwrap();
    let soname = if major == "0" { format!("libteleskill.so.{major}.{minor}") } else { format!("libteleskill.so.{major}") };
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,{soname}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
