//! Emits the Rust codec for a [`Schema`]. The emitted code uses the runtime in `teleskill_lcm::codec`
//! (`Reader`, `Writer`, errors, `LcmStruct`, `FieldVisitor`) through the path `crate::codec`.

use crate::{Dim, Member, Primitive, Schema, Struct, TypeRef};
use std::fmt::Write;

const KEYWORDS: &[&str] = &[
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for", "if", "impl", "in",
    "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return", "self", "Self", "static", "struct", "super",
    "trait", "true", "type", "unsafe", "use", "where", "while", "async", "await", "dyn", "abstract", "become", "box",
    "do", "final", "macro", "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen",
];

fn ident(name: &str) -> String {
    if KEYWORDS.contains(&name) {
        format!("r#{name}")
    } else {
        name.to_string()
    }
}

/// Rust type name of an LCM struct: CamelCase without the `_t` suffix (`robot_state_t` → `RobotState`).
pub fn rust_type_name(lcm_name: &str) -> String {
    let base = lcm_name.strip_suffix("_t").unwrap_or(lcm_name);
    let mut out = String::new();
    let mut upper = true;
    for c in base.chars() {
        if c == '_' {
            upper = true;
        } else if upper {
            out.extend(c.to_uppercase());
            upper = false;
        } else {
            out.push(c);
        }
    }
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, 'T');
    }
    out
}

fn prim_rust(p: Primitive) -> &'static str {
    match p {
        Primitive::Int8 => "i8",
        Primitive::Int16 => "i16",
        Primitive::Int32 => "i32",
        Primitive::Int64 => "i64",
        Primitive::Float => "f32",
        Primitive::Double => "f64",
        Primitive::Boolean => "bool",
        Primitive::Byte => "u8",
        Primitive::String => "String",
    }
}

fn prim_suffix(p: Primitive) -> &'static str {
    match p {
        Primitive::Int8 => "i8",
        Primitive::Int16 => "i16",
        Primitive::Int32 => "i32",
        Primitive::Int64 => "i64",
        Primitive::Float => "f32",
        Primitive::Double => "f64",
        Primitive::Boolean => "bool",
        Primitive::Byte => "u8",
        Primitive::String => "string",
    }
}

fn field_value_variant(p: Primitive) -> &'static str {
    match p {
        Primitive::Int8 => "I8",
        Primitive::Int16 => "I16",
        Primitive::Int32 => "I32",
        Primitive::Int64 => "I64",
        Primitive::Float => "F32",
        Primitive::Double => "F64",
        Primitive::Boolean => "Bool",
        Primitive::Byte => "Byte",
        Primitive::String => "Str",
    }
}

fn elem_rust(schema: &Schema, m: &Member) -> String {
    match &m.ty {
        TypeRef::Primitive(p) => prim_rust(*p).to_string(),
        TypeRef::Struct { package, name } => {
            let s = schema.find(package, name).expect("validated");
            format!("{}::{}", module_path(&s.package), rust_type_name(&s.name))
        }
    }
}

fn module_path(package: &str) -> String {
    if package.is_empty() {
        "crate::types".to_string()
    } else {
        let mut p = "crate::types".to_string();
        for part in package.split('.') {
            p.push_str("::");
            p.push_str(&ident(part));
        }
        p
    }
}

fn type_at(schema: &Schema, m: &Member, level: usize) -> String {
    let mut t = elem_rust(schema, m);
    for d in m.dims[level..].iter().rev() {
        t = match d {
            Dim::Const { size, .. } => format!("[{t}; {size}]"),
            Dim::Var { .. } => format!("::std::vec::Vec<{t}>"),
        };
    }
    t
}

fn default_at(schema: &Schema, m: &Member, level: usize) -> String {
    if level == m.dims.len() {
        return match &m.ty {
            TypeRef::Primitive(Primitive::String) => "::std::string::String::new()".into(),
            TypeRef::Primitive(Primitive::Boolean) => "false".into(),
            TypeRef::Primitive(Primitive::Float | Primitive::Double) => "0.0".into(),
            TypeRef::Primitive(_) => "0".into(),
            TypeRef::Struct { .. } => format!("<{} as ::core::default::Default>::default()", elem_rust(schema, m)),
        };
    }
    match &m.dims[level] {
        Dim::Const { .. } => format!("::core::array::from_fn(|_| {})", default_at(schema, m, level + 1)),
        Dim::Var { .. } => "::std::vec::Vec::new()".into(),
    }
}

fn is_fixed_prim(m: &Member) -> Option<(Primitive, usize)> {
    match m.ty {
        TypeRef::Primitive(p) if p != Primitive::String => {
            let mut n = 1usize;
            for d in &m.dims {
                match d {
                    Dim::Const { size, .. } => n *= size,
                    Dim::Var { .. } => return None,
                }
            }
            Some((p, n * p.min_encoded_size()))
        }
        _ => None,
    }
}

fn elem_min_size(schema: &Schema, m: &Member, level: usize) -> usize {
    let elem = match &m.ty {
        TypeRef::Primitive(p) => p.min_encoded_size(),
        TypeRef::Struct { package, name } => schema.min_body_size(schema.find(package, name).expect("validated")),
    };
    let n: usize = m.dims[level..]
        .iter()
        .map(|d| match d {
            Dim::Const { size, .. } => *size,
            Dim::Var { .. } => 0,
        })
        .product();
    // an element that may encode to nothing still counts one byte against the input for the length bound
    (elem * n).max(1)
}

fn var_dim_expr(d: &Dim) -> Option<String> {
    match d {
        Dim::Var { member } => Some(format!("self.{}", ident(member))),
        Dim::Const { .. } => None,
    }
}

fn index_list(level: usize) -> String {
    (0..level).map(|i| format!("i{i}")).collect::<Vec<_>>().join(", ")
}

/// Size computation (with validation) for one member: adds to `size`.
fn emit_size(out: &mut String, s: &Struct, m: &Member) {
    let tname = s.full_name();
    let fname = &m.name;
    if let Some((_, bytes)) = is_fixed_prim(m) {
        let _ = writeln!(out, "        size += {bytes};");
        return;
    }
    let numeric = match m.ty {
        TypeRef::Primitive(p) if p != Primitive::String => Some(p),
        _ => None,
    };
    let mut indent = String::from("        ");
    let mut expr = format!("self.{}", ident(&m.name));
    let mut loops = 0;
    for (level, d) in m.dims.iter().enumerate() {
        if let Some(len) = var_dim_expr(d) {
            let _ = writeln!(
                out,
                "{indent}crate::codec::check_len({len} as i64, {expr}.len(), \"{tname}\", \"{fname}\")?;"
            );
        }
        if numeric.is_some() && level + 1 == m.dims.len() {
            break;
        }
        let x = format!("x{level}");
        let _ = writeln!(out, "{indent}for {x} in {expr}.iter() {{");
        indent.push_str("    ");
        expr = format!("x{level}");
        loops += 1;
    }
    match (&m.ty, numeric) {
        (_, Some(p)) if !m.dims.is_empty() => {
            let _ = writeln!(out, "{indent}size += {expr}.len() * {};", p.min_encoded_size());
        }
        (_, Some(p)) => {
            let _ = writeln!(out, "{indent}size += {};", p.min_encoded_size());
        }
        (TypeRef::Primitive(Primitive::String), None) => {
            let _ = writeln!(out, "{indent}size += crate::codec::string_size(&{expr}, \"{tname}\", \"{fname}\")?;");
        }
        _ => {
            let _ = writeln!(out, "{indent}size += crate::codec::LcmStruct::body_size(&{expr})?;");
        }
    }
    for _ in 0..loops {
        indent.truncate(indent.len() - 4);
        let _ = writeln!(out, "{indent}}}");
    }
}

fn emit_encode(out: &mut String, m: &Member) {
    let mut indent = String::from("        ");
    let mut expr = format!("self.{}", ident(&m.name));
    let prim = match m.ty {
        TypeRef::Primitive(p) if p != Primitive::String => Some(p),
        _ => None,
    };
    let loops = if prim.is_some() && !m.dims.is_empty() { m.dims.len() - 1 } else { m.dims.len() };
    for level in 0..loops {
        let x = format!("x{level}");
        let _ = writeln!(out, "{indent}for {x} in {expr}.iter() {{");
        indent.push_str("    ");
        expr = format!("(*{x})");
    }
    match (&m.ty, prim) {
        (_, Some(p)) if !m.dims.is_empty() => {
            let _ = writeln!(out, "{indent}w.put_{}_slice(&{expr}[..]);", prim_suffix(p));
        }
        (_, Some(p)) => {
            let _ = writeln!(out, "{indent}w.put_{}({expr});", prim_suffix(p));
        }
        (TypeRef::Primitive(Primitive::String), None) => {
            let _ = writeln!(out, "{indent}w.put_string(&{expr});");
        }
        _ => {
            let _ = writeln!(out, "{indent}crate::codec::LcmStruct::encode_body(&{expr}, w);");
        }
    }
    for _ in 0..loops {
        indent.truncate(indent.len() - 4);
        let _ = writeln!(out, "{indent}}}");
    }
}

/// Decodes member `m` into the local variable of the same name (already holding its default).
fn emit_decode(out: &mut String, schema: &Schema, s: &Struct, m: &Member) {
    let tname = s.full_name();
    let fname = &m.name;
    let local = format!("f_{}", m.name);
    let prim = match m.ty {
        TypeRef::Primitive(p) if p != Primitive::String => Some(p),
        _ => None,
    };
    #[allow(clippy::too_many_arguments)]
    fn rec(
        out: &mut String,
        schema: &Schema,
        m: &Member,
        prim: Option<Primitive>,
        level: usize,
        slot: &str,
        indent: &str,
        tname: &str,
        fname: &str,
    ) {
        let deeper = format!("{indent}    ");
        if level == m.dims.len() {
            match (&m.ty, prim) {
                (_, Some(p)) => {
                    let _ = writeln!(out, "{indent}*{slot} = r.get_{}(\"{tname}\", \"{fname}\")?;", prim_suffix(p));
                }
                (TypeRef::Primitive(Primitive::String), None) => {
                    let _ = writeln!(out, "{indent}*{slot} = r.get_string(\"{tname}\", \"{fname}\")?;");
                }
                _ => {
                    let _ = writeln!(out, "{indent}*{slot} = crate::codec::LcmStruct::decode_body(r)?;");
                }
            }
            return;
        }
        let last = level + 1 == m.dims.len();
        match &m.dims[level] {
            Dim::Const { .. } => {
                if let (true, Some(p)) = (last, prim) {
                    let _ = writeln!(out, "{indent}r.get_{}_slice(&mut {slot}[..], \"{tname}\", \"{fname}\")?;", prim_suffix(p));
                    return;
                }
                let e = format!("e{level}");
                let _ = writeln!(out, "{indent}for {e} in {slot}.iter_mut() {{");
                rec(out, schema, m, prim, level + 1, &e, &deeper, tname, fname);
                let _ = writeln!(out, "{indent}}}");
            }
            Dim::Var { member } => {
                let min = elem_min_size(schema, m, level + 1);
                let _ = writeln!(
                    out,
                    "{indent}let len{level} = r.var_len(f_{member} as i64, {min}, \"{tname}\", \"{fname}\")?;"
                );
                if let (true, Some(p)) = (last, prim) {
                    let _ = writeln!(out, "{indent}*{slot} = ::std::vec![{}; len{level}];", default_at(schema, m, level + 1));
                    let _ = writeln!(out, "{indent}r.get_{}_slice(&mut {slot}[..], \"{tname}\", \"{fname}\")?;", prim_suffix(p));
                    return;
                }
                let _ = writeln!(out, "{indent}*{slot} = ::std::vec::Vec::with_capacity(len{level});");
                let e = format!("e{level}");
                let _ = writeln!(out, "{indent}for _ in 0..len{level} {{");
                let _ = writeln!(out, "{deeper}let mut {e}_value: {} = {};", type_at(schema, m, level + 1), default_at(schema, m, level + 1));
                let _ = writeln!(out, "{deeper}let {e} = &mut {e}_value;");
                rec(out, schema, m, prim, level + 1, &e, &deeper, tname, fname);
                let _ = writeln!(out, "{deeper}{slot}.push({e}_value);");
                let _ = writeln!(out, "{indent}}}");
            }
        }
    }
    let _ = writeln!(out, "        let mut {local}: {} = {};", type_at(schema, m, 0), default_at(schema, m, 0));
    let _ = writeln!(out, "        {{");
    let _ = writeln!(out, "            let slot = &mut {local};");
    rec(out, schema, m, prim, 0, "slot", "            ", &tname, fname);
    let _ = writeln!(out, "        }}");
}

fn emit_visit(out: &mut String, m: &Member) {
    let mut indent = String::from("        ");
    let mut expr = format!("self.{}", ident(&m.name));
    for level in 0..m.dims.len() {
        let _ = writeln!(out, "{indent}for (i{level}, x{level}) in {expr}.iter().enumerate() {{");
        indent.push_str("    ");
        expr = format!("(*x{level})");
    }
    let idx = index_list(m.dims.len());
    let name = &m.name;
    match &m.ty {
        TypeRef::Primitive(Primitive::String) => {
            let _ = writeln!(out, "{indent}v.field(\"{name}\", &[{idx}], crate::codec::FieldValue::Str(&{expr}));");
        }
        TypeRef::Primitive(p) => {
            let _ = writeln!(out, "{indent}v.field(\"{name}\", &[{idx}], crate::codec::FieldValue::{}({expr}));", field_value_variant(*p));
        }
        TypeRef::Struct { .. } => {
            let _ = writeln!(out, "{indent}v.enter(\"{name}\", &[{idx}]);");
            let _ = writeln!(out, "{indent}crate::codec::LcmStruct::visit_fields(&{expr}, v);");
            let _ = writeln!(out, "{indent}v.leave();");
        }
    }
    for _ in 0..m.dims.len() {
        indent.truncate(indent.len() - 4);
        let _ = writeln!(out, "{indent}}}");
    }
}

fn doc(out: &mut String, indent: &str, text: &str) {
    for line in text.lines() {
        let _ = writeln!(out, "{indent}/// {line}");
    }
}

fn emit_struct(out: &mut String, schema: &Schema, s: &Struct) {
    let rname = rust_type_name(&s.name);
    let full = s.full_name();
    let fp = schema.fingerprint(s);
    doc(out, "    ", &s.comment);
    if !s.comment.is_empty() {
        let _ = writeln!(out, "    ///");
    }
    let _ = writeln!(out, "    /// LCM type `{full}`, fingerprint `0x{fp:016x}` (generated from its `.lcm` file).");
    let _ = writeln!(out, "    #[derive(Debug, Clone, PartialEq)]");
    let _ = writeln!(out, "    pub struct {rname} {{");
    for m in &s.members {
        doc(out, "        ", &m.comment);
        let _ = writeln!(out, "        pub {}: {},", ident(&m.name), type_at(schema, m, 0));
    }
    let _ = writeln!(out, "    }}\n");

    let _ = writeln!(out, "    impl {rname} {{");
    for c in &s.consts {
        doc(out, "        ", &c.comment);
        let _ = writeln!(out, "        pub const {}: {} = {};", ident(&c.name), prim_rust(c.ty), c.value);
    }
    let _ = writeln!(out, "    }}\n");

    let _ = writeln!(out, "    impl ::core::default::Default for {rname} {{");
    let _ = writeln!(out, "        fn default() -> Self {{");
    let _ = writeln!(out, "            Self {{");
    for m in &s.members {
        let _ = writeln!(out, "                {}: {},", ident(&m.name), default_at(schema, m, 0));
    }
    let _ = writeln!(out, "            }}\n        }}\n    }}\n");

    let _ = writeln!(out, "    impl crate::codec::LcmStruct for {rname} {{");
    let _ = writeln!(out, "        const TYPE_NAME: &'static str = \"{full}\";");
    let _ = writeln!(out, "        const FINGERPRINT: u64 = 0x{fp:016x};");
    let _ = writeln!(out, "        const MIN_BODY_SIZE: usize = {};", schema.min_body_size(s));
    // inlined into the caller's encode: with a fixed layout the size is a constant there, so the
    // writer's bounds checks fold away (robot_state_t encode: see BENCHMARKS.md)
    let _ = writeln!(out, "        #[inline]");
    let _ = writeln!(out, "        #[allow(unused_mut, clippy::let_unit_value)]");
    let _ = writeln!(out, "        fn body_size(&self) -> ::core::result::Result<usize, crate::codec::EncodeError> {{");
    let _ = writeln!(out, "        let mut size = 0usize;");
    for m in &s.members {
        emit_size(out, s, m);
    }
    let _ = writeln!(out, "        Ok(size)\n        }}");
    let _ = writeln!(out, "        #[inline]");
    let _ = writeln!(out, "        #[allow(unused_variables)]");
    let _ = writeln!(out, "        fn encode_body(&self, w: &mut crate::codec::Writer<'_>) {{");
    for m in &s.members {
        emit_encode(out, m);
    }
    let _ = writeln!(out, "        }}");
    let _ = writeln!(out, "        #[allow(unused_variables, unused_mut, clippy::needless_range_loop)]");
    let _ = writeln!(out, "        fn decode_body(r: &mut crate::codec::Reader<'_>) -> ::core::result::Result<Self, crate::codec::DecodeError> {{");
    for m in &s.members {
        emit_decode(out, schema, s, m);
    }
    let _ = writeln!(out, "        Ok(Self {{");
    for m in &s.members {
        let _ = writeln!(out, "            {}: f_{},", ident(&m.name), m.name);
    }
    let _ = writeln!(out, "        }})\n        }}");
    let _ = writeln!(out, "        #[allow(unused_variables)]");
    let _ = writeln!(out, "        fn visit_fields<V: crate::codec::FieldVisitor + ?Sized>(&self, v: &mut V) {{");
    for m in &s.members {
        emit_visit(out, m);
    }
    let _ = writeln!(out, "        }}\n    }}\n");
}

/// Rust source for every struct of `schema`: a module `types` with one submodule per package, plus
/// `ALL_TYPES` (name, fingerprint) and an `AnyMessage` enum decoding any of them by fingerprint.
pub fn generate_rust(schema: &Schema) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "// Generated by teleskill-lcm-gen from the .lcm files. Do not edit.\n");
    let _ = writeln!(out, "/// The LCM types, one module per LCM package.");
    let _ = writeln!(out, "#[allow(clippy::all, non_snake_case, unused_parens)]");
    let _ = writeln!(out, "pub mod types {{");
    let mut packages: Vec<&str> = schema.structs.iter().map(|s| s.package.as_str()).collect();
    packages.sort();
    packages.dedup();
    for pkg in &packages {
        let parts: Vec<&str> = if pkg.is_empty() { vec![] } else { pkg.split('.').collect() };
        for part in &parts {
            let _ = writeln!(out, "/// LCM package `{pkg}`.\npub mod {} {{", ident(part));
        }
        for s in schema.structs.iter().filter(|s| s.package == *pkg) {
            emit_struct(&mut out, schema, s);
        }
        for _ in &parts {
            let _ = writeln!(out, "}}");
        }
    }
    let _ = writeln!(out, "}}\n");

    let _ = writeln!(out, "/// Every generated type: (`package.name`, fingerprint).");
    let _ = writeln!(out, "pub const ALL_TYPES: &[(&str, u64)] = &[");
    for s in &schema.structs {
        let _ = writeln!(out, "    (\"{}\", 0x{:016x}),", s.full_name(), schema.fingerprint(s));
    }
    let _ = writeln!(out, "];\n");

    let _ = writeln!(out, "/// A decoded message of any generated type.");
    let _ = writeln!(out, "#[derive(Debug, Clone, PartialEq)]\n#[allow(clippy::large_enum_variant)]");
    let _ = writeln!(out, "pub enum AnyMessage {{");
    for s in &schema.structs {
        let _ = writeln!(out, "    /// `{}`", s.full_name());
        let _ = writeln!(out, "    {}({}::{}),", variant(s), module_path(&s.package), rust_type_name(&s.name));
    }
    let _ = writeln!(out, "}}\n");
    let _ = writeln!(out, "impl AnyMessage {{");
    let _ = writeln!(out, "    /// Decodes `data` as whichever generated type its fingerprint names.");
    let _ = writeln!(out, "    pub fn decode(data: &[u8]) -> ::core::result::Result<AnyMessage, crate::codec::DecodeError> {{");
    let _ = writeln!(out, "        let fp = crate::codec::peek_fingerprint(data)?;");
    let _ = writeln!(out, "        match fp {{");
    for s in &schema.structs {
        let _ = writeln!(
            out,
            "            0x{:016x} => <{}::{} as crate::codec::LcmMessage>::decode(data).map(AnyMessage::{}),",
            schema.fingerprint(s),
            module_path(&s.package),
            rust_type_name(&s.name),
            variant(s)
        );
    }
    let _ = writeln!(out, "            other => Err(crate::codec::DecodeError::unknown_fingerprint(other)),");
    let _ = writeln!(out, "        }}\n    }}");
    let _ = writeln!(out, "    /// `package.name` of the message's type.");
    let _ = writeln!(out, "    pub fn type_name(&self) -> &'static str {{\n        match self {{");
    for s in &schema.structs {
        let _ = writeln!(out, "            AnyMessage::{}(_) => \"{}\",", variant(s), s.full_name());
    }
    let _ = writeln!(out, "        }}\n    }}");
    let _ = writeln!(out, "    /// Encodes into the front of `buf` (fingerprint first), allocating nothing; returns the bytes used.");
    let _ = writeln!(out, "    pub fn encode(&self, buf: &mut [u8]) -> ::core::result::Result<usize, crate::codec::EncodeError> {{\n        match self {{");
    for s in &schema.structs {
        let _ = writeln!(out, "            AnyMessage::{}(m) => crate::codec::LcmMessage::encode(m, buf),", variant(s));
    }
    let _ = writeln!(out, "        }}\n    }}");
    let _ = writeln!(out, "    /// Visits every field of the message in declaration order.");
    let _ = writeln!(out, "    pub fn visit_fields<V: crate::codec::FieldVisitor + ?Sized>(&self, v: &mut V) {{\n        match self {{");
    for s in &schema.structs {
        let _ = writeln!(out, "            AnyMessage::{}(m) => crate::codec::LcmStruct::visit_fields(m, v),", variant(s));
    }
    let _ = writeln!(out, "        }}\n    }}\n}}");
    out
}

fn variant(s: &Struct) -> String {
    let mut v = String::new();
    for part in s.package.split('.').filter(|p| !p.is_empty()) {
        if part != "teleskill" {
            v.push_str(&rust_type_name(part));
        }
    }
    v.push_str(&rust_type_name(&s.name));
    v
}
