//! A parser for LCM type definitions (grammar of lcm `docs/content/lcm-type-ref.md`).

use crate::{Const, Dim, Member, Primitive, Struct, TypeRef};

/// A syntax error, with its 1-based line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    pub line: usize,
    pub message: String,
}

impl std::fmt::Display for ParseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {}: {}", self.line, self.message)
    }
}
impl std::error::Error for ParseError {}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Number(String),
    Punct(char),
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    line: usize,
    /// Comment text that ended right before this token (joined lines), as lcm-gen carries it.
    comment: String,
}

fn lex(src: &str) -> Result<Vec<Token>, ParseError> {
    let chars: Vec<char> = src.chars().collect();
    let mut tokens = Vec::new();
    let mut i = 0;
    let mut line = 1;
    let mut comment: Vec<String> = Vec::new();
    let err = |line, message: String| Err(ParseError { line, message });
    while i < chars.len() {
        let c = chars[i];
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c.is_whitespace() {
            i += 1;
        } else if c == '/' && chars.get(i + 1) == Some(&'/') {
            let start = i + 2;
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
            comment.push(chars[start..i].iter().collect::<String>().trim().to_string());
        } else if c == '/' && chars.get(i + 1) == Some(&'*') {
            let start = i + 2;
            i += 2;
            while i + 1 < chars.len() && !(chars[i] == '*' && chars[i + 1] == '/') {
                if chars[i] == '\n' {
                    line += 1;
                }
                i += 1;
            }
            if i + 1 >= chars.len() {
                return err(line, "unterminated /* comment".into());
            }
            let body: String = chars[start..i].iter().collect();
            for l in body.lines() {
                let l = l.trim().trim_start_matches('*').trim();
                if !l.is_empty() {
                    comment.push(l.to_string());
                }
            }
            i += 2;
        } else if c.is_ascii_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            tokens.push(Token { tok: Tok::Ident(chars[start..i].iter().collect()), line, comment: comment.join("\n") });
            comment.clear();
        } else if c.is_ascii_digit() || ((c == '-' || c == '+' || c == '.') && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit() || *d == '.')) {
            let start = i;
            i += 1;
            let hex = c == '0' && matches!(chars.get(i), Some('x') | Some('X'));
            while i < chars.len() {
                let d = chars[i];
                let exponent_sign = !hex && (d == '-' || d == '+') && matches!(chars[i - 1], 'e' | 'E');
                if d.is_ascii_alphanumeric() || d == '.' || exponent_sign {
                    i += 1;
                } else {
                    break;
                }
            }
            tokens.push(Token { tok: Tok::Number(chars[start..i].iter().collect()), line, comment: comment.join("\n") });
            comment.clear();
        } else if "{}[];,=.".contains(c) {
            tokens.push(Token { tok: Tok::Punct(c), line, comment: comment.join("\n") });
            comment.clear();
            i += 1;
        } else {
            return err(line, format!("unexpected character '{c}'"));
        }
    }
    Ok(tokens)
}

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
}

impl Parser {
    fn line(&self) -> usize {
        self.tokens.get(self.pos).or(self.tokens.last()).map_or(1, |t| t.line)
    }
    fn fail<T>(&self, message: impl Into<String>) -> Result<T, ParseError> {
        Err(ParseError { line: self.line(), message: message.into() })
    }
    fn peek(&self) -> Option<&Tok> {
        self.tokens.get(self.pos).map(|t| &t.tok)
    }
    fn comment(&self) -> String {
        self.tokens.get(self.pos).map(|t| t.comment.clone()).unwrap_or_default()
    }
    fn next(&mut self) -> Option<Tok> {
        let t = self.tokens.get(self.pos).map(|t| t.tok.clone());
        self.pos += 1;
        t
    }
    fn ident(&mut self, what: &str) -> Result<String, ParseError> {
        match self.next() {
            Some(Tok::Ident(s)) => Ok(s),
            other => {
                self.pos -= 1;
                self.fail(format!("expected {what}, found {}", describe(other.as_ref())))
            }
        }
    }
    fn punct(&mut self, c: char) -> Result<(), ParseError> {
        match self.next() {
            Some(Tok::Punct(p)) if p == c => Ok(()),
            other => {
                self.pos -= 1;
                self.fail(format!("expected '{c}', found {}", describe(other.as_ref())))
            }
        }
    }
    fn eat(&mut self, c: char) -> bool {
        if self.peek() == Some(&Tok::Punct(c)) {
            self.pos += 1;
            true
        } else {
            false
        }
    }
    fn dotted(&mut self, what: &str) -> Result<String, ParseError> {
        let mut s = self.ident(what)?;
        while self.eat('.') {
            s.push('.');
            s.push_str(&self.ident(what)?);
        }
        Ok(s)
    }
}

fn describe(t: Option<&Tok>) -> String {
    match t {
        None => "end of file".into(),
        Some(Tok::Ident(s)) => format!("'{s}'"),
        Some(Tok::Number(s)) => format!("'{s}'"),
        Some(Tok::Punct(c)) => format!("'{c}'"),
    }
}

fn is_reserved(name: &str) -> bool {
    Primitive::from_name(name).is_some() || matches!(name, "struct" | "const" | "package")
}

/// Parses one `.lcm` file into its structs.
pub fn parse(src: &str) -> Result<Vec<Struct>, ParseError> {
    let mut p = Parser { tokens: lex(src)?, pos: 0 };
    let mut package = String::new();
    let mut structs = Vec::new();
    while let Some(tok) = p.peek().cloned() {
        match tok {
            Tok::Ident(k) if k == "package" => {
                p.next();
                package = p.dotted("package name")?;
                p.punct(';')?;
            }
            Tok::Ident(k) if k == "struct" => {
                let comment = p.comment();
                p.next();
                let name = p.ident("struct name")?;
                p.punct('{')?;
                let mut s = Struct { package: package.clone(), name, members: Vec::new(), consts: Vec::new(), comment };
                while !p.eat('}') {
                    if p.peek().is_none() {
                        return p.fail(format!("struct {} is not closed with '}}'", s.name));
                    }
                    parse_item(&mut p, &mut s)?;
                }
                structs.push(s);
            }
            other => return p.fail(format!("expected 'package' or 'struct', found {}", describe(Some(&other)))),
        }
    }
    Ok(structs)
}

fn parse_item(p: &mut Parser, s: &mut Struct) -> Result<(), ParseError> {
    let comment = p.comment();
    let first = p.dotted("a type or 'const'")?;
    if first == "const" {
        let tname = p.ident("constant type")?;
        let ty = match Primitive::from_name(&tname) {
            Some(t) if t != Primitive::String && t != Primitive::Boolean && t != Primitive::Byte => t,
            _ => return p.fail(format!("constant type must be an integer or floating type, not '{tname}'")),
        };
        loop {
            let name = p.ident("constant name")?;
            p.punct('=')?;
            let value = match p.next() {
                Some(Tok::Number(v)) => v,
                other => {
                    p.pos -= 1;
                    return p.fail(format!("expected a number for {name}, found {}", describe(other.as_ref())));
                }
            };
            let value = normalise_const(ty, &value).map_err(|m| ParseError { line: p.line(), message: format!("{name}: {m}") })?;
            s.consts.push(Const { name, ty, value, comment: comment.clone() });
            if !p.eat(',') {
                break;
            }
        }
        return p.punct(';');
    }
    let ty = match Primitive::from_name(&first) {
        Some(prim) => TypeRef::Primitive(prim),
        None => match first.rsplit_once('.') {
            Some((pkg, name)) => TypeRef::Struct { package: pkg.to_string(), name: name.to_string() },
            None => TypeRef::Struct { package: s.package.clone(), name: first.clone() },
        },
    };
    loop {
        let name = p.ident("member name")?;
        if is_reserved(&name) {
            return p.fail(format!("'{name}' is reserved and cannot name a member"));
        }
        let mut dims = Vec::new();
        while p.eat('[') {
            let dim = match p.next() {
                Some(Tok::Number(n)) => match n.parse::<usize>() {
                    Ok(size) if size > 0 => Dim::Const { size, text: n },
                    _ => {
                        p.pos -= 1;
                        return p.fail(format!("{name}: array size '{n}' must be a positive decimal integer"));
                    }
                },
                Some(Tok::Ident(m)) => Dim::Var { member: m },
                other => {
                    p.pos -= 1;
                    return p.fail(format!("{name}: expected an array size, found {}", describe(other.as_ref())));
                }
            };
            p.punct(']')?;
            dims.push(dim);
        }
        s.members.push(Member { name, ty: ty.clone(), dims, comment: comment.clone() });
        if !p.eat(',') {
            break;
        }
    }
    p.punct(';')
}

/// Checks a constant's value against its type and returns it as a valid Rust literal.
fn normalise_const(ty: Primitive, text: &str) -> Result<String, String> {
    match ty {
        Primitive::Float | Primitive::Double => {
            let v: f64 = text.parse().map_err(|_| format!("'{text}' is not a number"))?;
            if !v.is_finite() {
                return Err(format!("'{text}' is not finite"));
            }
            Ok(format!("{v:?}"))
        }
        _ => {
            let (neg, digits) = match text.strip_prefix('-') {
                Some(d) => (true, d),
                None => (false, text.strip_prefix('+').unwrap_or(text)),
            };
            let magnitude = if let Some(h) = digits.strip_prefix("0x").or_else(|| digits.strip_prefix("0X")) {
                i128::from_str_radix(h, 16)
            } else {
                digits.parse::<i128>()
            }
            .map_err(|_| format!("'{text}' is not an integer"))?;
            let v = if neg { -magnitude } else { magnitude };
            let (lo, hi) = match ty {
                Primitive::Int8 => (i8::MIN as i128, i8::MAX as i128),
                Primitive::Int16 => (i16::MIN as i128, i16::MAX as i128),
                Primitive::Int32 => (i32::MIN as i128, i32::MAX as i128),
                _ => (i64::MIN as i128, i64::MAX as i128),
            };
            if v < lo || v > hi {
                return Err(format!("{v} does not fit {}", ty.lcm_name()));
            }
            Ok(v.to_string())
        }
    }
}
