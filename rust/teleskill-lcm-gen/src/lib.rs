//! LCM type definitions → Rust codec.
//!
//! lcm-gen emits no Rust, so this crate does the part of lcm-gen teleskill needs: it parses `.lcm` files
//! ([`parse`]), computes fingerprints by LCM's rules ([`Schema::fingerprint`], lcm `lcmgen/lcmgen.c`
//! `hash_update`, `hash_string_update`, `lcm_struct_hash`) and writes Rust source ([`generate_rust`]) that
//! `teleskill-lcm`'s build script includes. The generated code is checked byte for byte against lcm-gen's
//! C and Python output by `teleskill-lcm`'s tests.

mod parse;
mod rust;

pub use parse::{parse, ParseError};
pub use rust::generate_rust;

/// An LCM primitive type (lcm `docs/content/lcm-type-ref.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    Int8,
    Int16,
    Int32,
    Int64,
    Float,
    Double,
    Boolean,
    Byte,
    String,
}

impl Primitive {
    /// Parses an LCM primitive type name.
    pub fn from_name(name: &str) -> Option<Primitive> {
        Some(match name {
            "int8_t" => Primitive::Int8,
            "int16_t" => Primitive::Int16,
            "int32_t" => Primitive::Int32,
            "int64_t" => Primitive::Int64,
            "float" => Primitive::Float,
            "double" => Primitive::Double,
            "boolean" => Primitive::Boolean,
            "byte" => Primitive::Byte,
            "string" => Primitive::String,
            _ => return None,
        })
    }

    /// The LCM spelling, which is what the fingerprint hashes.
    pub fn lcm_name(self) -> &'static str {
        match self {
            Primitive::Int8 => "int8_t",
            Primitive::Int16 => "int16_t",
            Primitive::Int32 => "int32_t",
            Primitive::Int64 => "int64_t",
            Primitive::Float => "float",
            Primitive::Double => "double",
            Primitive::Boolean => "boolean",
            Primitive::Byte => "byte",
            Primitive::String => "string",
        }
    }

    /// Encoded size in bytes; for `string` the smallest one (u32 length + NUL).
    pub fn min_encoded_size(self) -> usize {
        match self {
            Primitive::Int8 | Primitive::Boolean | Primitive::Byte => 1,
            Primitive::Int16 => 2,
            Primitive::Int32 | Primitive::Float => 4,
            Primitive::Int64 | Primitive::Double => 8,
            Primitive::String => 5,
        }
    }

    /// True for the integer types that may size a variable-length array.
    pub fn is_integer(self) -> bool {
        matches!(self, Primitive::Int8 | Primitive::Int16 | Primitive::Int32 | Primitive::Int64)
    }
}

/// A member's type: a primitive or another struct named by its full `package.name`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TypeRef {
    Primitive(Primitive),
    Struct { package: String, name: String },
}

/// One array dimension.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dim {
    /// Fixed size, with the size as written (it is hashed as written).
    Const { size: usize, text: String },
    /// Sized by an earlier integer member of the same struct.
    Var { member: String },
}

impl Dim {
    fn mode(&self) -> i8 {
        match self {
            Dim::Const { .. } => 0,
            Dim::Var { .. } => 1,
        }
    }
    fn size_text(&self) -> &str {
        match self {
            Dim::Const { text, .. } => text,
            Dim::Var { member } => member,
        }
    }
}

/// A data member of a struct.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub name: String,
    pub ty: TypeRef,
    pub dims: Vec<Dim>,
    /// The comment above the member (it becomes the doc comment).
    pub comment: String,
}

/// A `const` of a struct (not part of the fingerprint).
#[derive(Debug, Clone, PartialEq)]
pub struct Const {
    pub name: String,
    pub ty: Primitive,
    /// The value as written.
    pub value: String,
    pub comment: String,
}

/// One `struct` of an `.lcm` file.
#[derive(Debug, Clone, PartialEq)]
pub struct Struct {
    pub package: String,
    pub name: String,
    pub members: Vec<Member>,
    pub consts: Vec<Const>,
    pub comment: String,
}

impl Struct {
    /// `package.name`, as LCM tools print it.
    pub fn full_name(&self) -> String {
        if self.package.is_empty() {
            self.name.clone()
        } else {
            format!("{}.{}", self.package, self.name)
        }
    }
}

/// Error of schema-level checks (unknown types, recursion the encoder cannot size).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaError(pub String);

impl std::fmt::Display for SchemaError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for SchemaError {}

/// A set of structs that may refer to each other.
#[derive(Debug, Clone)]
pub struct Schema {
    pub structs: Vec<Struct>,
}

// LCM's hash (lcmgen.c): v = ((v << 8) ^ (v >> 55)) + c, with v an int64 (arithmetic shift), c a signed char.
fn hash_update(v: i64, c: i8) -> i64 {
    ((v << 8) ^ (v >> 55)).wrapping_add(c as i64)
}

fn hash_string_update(mut v: i64, s: &str) -> i64 {
    v = hash_update(v, s.len() as u8 as i8);
    for b in s.bytes() {
        v = hash_update(v, b as i8);
    }
    v
}

/// The non-recursive part of a struct's fingerprint (lcmgen.c `lcm_struct_hash`): member names, primitive
/// type names and dimensions; not the struct's own name, not its constants, not its comments.
pub fn base_hash(s: &Struct) -> u64 {
    let mut v: i64 = 0x12345678;
    for m in &s.members {
        v = hash_string_update(v, &m.name);
        if let TypeRef::Primitive(p) = m.ty {
            v = hash_string_update(v, p.lcm_name());
        }
        v = hash_update(v, m.dims.len() as i8);
        for d in &m.dims {
            v = hash_update(v, d.mode());
            v = hash_string_update(v, d.size_text());
        }
    }
    v as u64
}

impl Schema {
    /// Validates cross references: every struct member names a struct of the schema, every variable
    /// dimension names an earlier integer member, no struct contains itself by value.
    pub fn new(structs: Vec<Struct>) -> Result<Schema, SchemaError> {
        let schema = Schema { structs };
        for s in &schema.structs {
            if schema.structs.iter().filter(|o| o.full_name() == s.full_name()).count() > 1 {
                return Err(SchemaError(format!("{} is defined twice", s.full_name())));
            }
            for (i, m) in s.members.iter().enumerate() {
                if s.members[..i].iter().any(|o| o.name == m.name) {
                    return Err(SchemaError(format!("{}: member '{}' declared twice", s.full_name(), m.name)));
                }
                if let TypeRef::Struct { package, name } = &m.ty {
                    if schema.find(package, name).is_none() {
                        return Err(SchemaError(format!(
                            "{}.{}: unknown type {package}.{name} (no .lcm file defines it)",
                            s.full_name(),
                            m.name
                        )));
                    }
                }
                for d in &m.dims {
                    if let Dim::Var { member } = d {
                        let sizer = s.members[..i].iter().find(|o| &o.name == member);
                        match sizer {
                            Some(o) if o.dims.is_empty() && matches!(o.ty, TypeRef::Primitive(p) if p.is_integer()) => {}
                            _ => {
                                return Err(SchemaError(format!(
                                    "{}.{}: dimension '{member}' must name an earlier scalar integer member",
                                    s.full_name(),
                                    m.name
                                )))
                            }
                        }
                    }
                }
            }
        }
        for s in &schema.structs {
            schema.check_no_value_cycle(s, &mut Vec::new())?;
        }
        Ok(schema)
    }

    /// The struct named `package.name`.
    pub fn find(&self, package: &str, name: &str) -> Option<&Struct> {
        self.structs.iter().find(|s| s.package == package && s.name == name)
    }

    /// The struct with this full name (`teleskill.robot_state_t`) or bare name.
    pub fn find_full(&self, full: &str) -> Option<&Struct> {
        self.structs.iter().find(|s| s.full_name() == full || s.name == full)
    }

    fn member_struct(&self, m: &Member) -> Option<&Struct> {
        match &m.ty {
            TypeRef::Struct { package, name } => self.find(package, name),
            TypeRef::Primitive(_) => None,
        }
    }

    fn check_no_value_cycle<'a>(&'a self, s: &'a Struct, stack: &mut Vec<String>) -> Result<(), SchemaError> {
        let name = s.full_name();
        if stack.contains(&name) {
            return Err(SchemaError(format!("{name} contains itself (through {})", stack.join(" -> "))));
        }
        stack.push(name);
        for m in &s.members {
            // a variable dimension may be empty, so only fixed-size containment is an infinite type
            if m.dims.iter().any(|d| matches!(d, Dim::Var { .. })) {
                continue;
            }
            if let Some(child) = self.member_struct(m) {
                self.check_no_value_cycle(child, stack)?;
            }
        }
        stack.pop();
        Ok(())
    }

    fn hash_recursive(&self, s: &Struct, parents: &mut Vec<String>) -> u64 {
        let name = s.full_name();
        if parents.contains(&name) {
            return 0;
        }
        parents.push(name);
        let mut v = base_hash(s);
        for m in &s.members {
            if let Some(child) = self.member_struct(m) {
                v = v.wrapping_add(self.hash_recursive(child, parents));
            }
        }
        parents.pop();
        v.rotate_left(1)
    }

    /// The 8-byte fingerprint that starts every encoded message of `s` (as lcm-gen's
    /// `_get_hash_recursive([])`: base hash plus the members' recursive hashes, rotated left by one).
    pub fn fingerprint(&self, s: &Struct) -> u64 {
        self.hash_recursive(s, &mut Vec::new())
    }

    /// Smallest encoded size of one `s` without fingerprint (variable arrays empty, strings empty).
    pub fn min_body_size(&self, s: &Struct) -> usize {
        s.members
            .iter()
            .map(|m| {
                if m.dims.iter().any(|d| matches!(d, Dim::Var { .. })) {
                    return 0; // may be empty (and a recursive type is only ever contained this way)
                }
                let elem = match &m.ty {
                    TypeRef::Primitive(p) => p.min_encoded_size(),
                    TypeRef::Struct { .. } => self.member_struct(m).map_or(0, |c| self.min_body_size(c)),
                };
                m.dims
                    .iter()
                    .map(|d| match d {
                        Dim::Const { size, .. } => *size,
                        Dim::Var { .. } => 0,
                    })
                    .product::<usize>()
                    * elem
            })
            .sum()
    }
}

/// Parses every `.lcm` file given as (file name, contents) into one validated [`Schema`].
pub fn schema_from_sources<'a, I>(sources: I) -> Result<Schema, String>
where
    I: IntoIterator<Item = (&'a str, &'a str)>,
{
    let mut structs = Vec::new();
    for (file, text) in sources {
        structs.extend(parse(text).map_err(|e| format!("{file}: {e}"))?);
    }
    Schema::new(structs).map_err(|e| e.to_string())
}
