//! Changing a field changes the fingerprint; comments and constants do not (LCM's rule). Every variant's
//! fingerprint is also checked against lcm-gen's own (its Python `_get_hash_recursive`).

use std::path::Path;
use std::process::Command;
use teleskill_lcm_gen::*;

fn type_files() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../lcm_types");
    let mut v: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read_to_string(&p).unwrap()))
        .collect();
    v.sort();
    v
}

fn print_lcm(s: &Struct, package: &str) -> String {
    let mut out = format!("package {package};\nstruct {} {{\n", s.name);
    for c in &s.consts {
        out += &format!("    const {} {} = {};\n", c.ty.lcm_name(), c.name, c.value);
    }
    for m in &s.members {
        let t = match &m.ty {
            TypeRef::Primitive(p) => p.lcm_name().to_string(),
            TypeRef::Struct { package, name } => format!("{package}.{name}"),
        };
        let dims: String = m
            .dims
            .iter()
            .map(|d| match d {
                Dim::Const { text, .. } => format!("[{text}]"),
                Dim::Var { member } => format!("[{member}]"),
            })
            .collect();
        out += &format!("    {t} {}{dims};\n", m.name);
    }
    out + "}\n"
}

/// (description, mutated struct) pairs that change the layout.
fn layout_changes(s: &Struct) -> Vec<(String, Struct)> {
    let mut v = Vec::new();
    let last = s.members.len() - 1;
    let mut c = s.clone();
    c.members[last].name.push('x');
    v.push(("renamed last field".to_string(), c));
    let mut c = s.clone();
    c.members[0].ty = TypeRef::Primitive(Primitive::Int32);
    v.push(("utime int64_t -> int32_t".into(), c));
    let mut c = s.clone();
    c.members.push(Member { name: "extra".into(), ty: TypeRef::Primitive(Primitive::Double), dims: vec![], comment: String::new() });
    v.push(("added a field".into(), c));
    let mut c = s.clone();
    c.members.swap(last, last - 1);
    if c.members != s.members && Schema::new(vec![c.clone()]).is_ok() {
        v.push(("swapped the last two fields".into(), c));
    }
    if let Some(i) = s.members.iter().position(|m| matches!(m.dims.first(), Some(Dim::Const { .. }))) {
        let mut c = s.clone();
        let size = match &c.members[i].dims[0] {
            Dim::Const { size, .. } => size + 1,
            _ => unreachable!(),
        };
        c.members[i].dims[0] = Dim::Const { size, text: size.to_string() };
        v.push((format!("{}: array size +1", c.members[i].name), c));
        let mut c = s.clone();
        c.members[i].ty = TypeRef::Primitive(Primitive::Float);
        v.push((format!("{}: double -> float", c.members[i].name), c));
    }
    v
}

#[test]
fn field_changes_change_the_fingerprint_as_lcm_gen_computes_it() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fp-variants-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut expected = Vec::new();
    for (file, text) in type_files() {
        let structs = parse(&text).unwrap();
        let s = &structs[0];
        let schema = Schema::new(structs.clone()).unwrap();
        let original = schema.fingerprint(s);
        // comments and constants are not hashed: removing them keeps the fingerprint
        let mut bare = s.clone();
        bare.consts.clear();
        for m in &mut bare.members {
            m.comment.clear();
        }
        let bare_schema = Schema::new(vec![bare.clone()]).unwrap();
        assert_eq!(bare_schema.fingerprint(&bare), original, "{file}: constants/comments changed the fingerprint");
        let mut seen = vec![original];
        for (k, (what, changed)) in layout_changes(s).into_iter().enumerate() {
            let fp = Schema::new(vec![changed.clone()]).unwrap().fingerprint(&changed);
            assert_ne!(fp, original, "{file}: {what} kept the fingerprint");
            assert!(!seen.contains(&fp), "{file}: {what} collides with another variant");
            seen.push(fp);
            let package = format!("v{}_{k}", s.name);
            std::fs::write(dir.join(format!("{package}.lcm")), print_lcm(&changed, &package)).unwrap();
            expected.push((format!("{package}.{}", s.name), fp));
        }
        let package = format!("orig_{}", s.name);
        std::fs::write(dir.join(format!("{package}.lcm")), print_lcm(s, &package)).unwrap();
        expected.push((format!("{package}.{}", s.name), original));
    }
    assert!(expected.len() >= 8 * 5);
    let files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    let st = Command::new("lcm-gen")
        .arg("-p")
        .arg("--ppath")
        .arg(dir.join("py"))
        .args(&files)
        .status()
        .expect("lcm-gen not found: pip install lcm (scripts/install-deps.sh installs it)");
    assert!(st.success());
    let code = "import sys, importlib; sys.path.insert(0, sys.argv[1])\n\
                for n in sys.argv[2:]:\n    m = importlib.import_module(n); print(getattr(m, n.split('.')[-1])._get_hash_recursive([]))";
    let out = Command::new(std::env::var("PYTHON").unwrap_or("python3".into()))
        .arg("-c")
        .arg(code)
        .arg(dir.join("py"))
        .args(expected.iter().map(|(n, _)| n))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let got: Vec<u64> = String::from_utf8(out.stdout).unwrap().lines().map(|l| l.parse().unwrap()).collect();
    assert_eq!(got.len(), expected.len());
    for ((name, fp), lcm) in expected.iter().zip(&got) {
        assert_eq!(fp, lcm, "{name}: teleskill-lcm-gen and lcm-gen disagree");
    }
}

#[test]
fn nested_and_recursive_types_hash_like_lcm_gen() {
    // lcm-gen's Python for this schema prints these (checked here against lcm-gen at test time)
    let src = "package p; struct inner_t { double a[3]; string s; }\n\
               struct outer_t { int64_t utime; int16_t n; inner_t xs[n]; inner_t one; float m[2][n]; byte raw[n]; }\n\
               struct node_t { int32_t k; node_t next[k]; }";
    let schema = Schema::new(parse(src).unwrap()).unwrap();
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fp-nested-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("p.lcm"), src).unwrap();
    assert!(Command::new("lcm-gen").arg("-p").arg("--ppath").arg(dir.join("py")).arg(dir.join("p.lcm")).status().unwrap().success());
    let code = "import sys; sys.path.insert(0, sys.argv[1]); import p\nfor n in ['inner_t','outer_t','node_t']: print(getattr(p, n)._get_hash_recursive([]))";
    let out = Command::new("python3").arg("-c").arg(code).arg(dir.join("py")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let got: Vec<u64> = String::from_utf8(out.stdout).unwrap().lines().map(|l| l.parse().unwrap()).collect();
    for (name, lcm) in ["inner_t", "outer_t", "node_t"].iter().zip(got) {
        assert_eq!(schema.fingerprint(schema.find("p", name).unwrap()), lcm, "{name}");
    }
    // the generated Rust for nested, multi-dimensional and recursive types is produced without error
    let code = generate_rust(&schema);
    assert!(code.contains("pub struct Outer") && code.contains("::std::vec::Vec<crate::types::p::Node>"));
}

#[test]
fn parse_errors_name_the_line() {
    let e = parse("package p;\nstruct a_t {\n  int64_t utime\n}").unwrap_err();
    assert_eq!(e.line, 4, "{e}");
    assert!(parse("struct a_t { double x[-1]; }").is_err());
    assert!(parse("struct a_t { const int8_t X = 300; }").is_err());
    let e = Schema::new(parse("struct a_t { double x[n]; int32_t n; }").unwrap()).unwrap_err();
    assert!(e.0.contains("earlier scalar integer member"), "{e}");
    let e = Schema::new(parse("struct a_t { b_t x; }").unwrap()).unwrap_err();
    assert!(e.0.contains("unknown type"), "{e}");
    let e = Schema::new(parse("struct a_t { a_t x; }").unwrap()).unwrap_err();
    assert!(e.0.contains("contains itself"), "{e}");
}
