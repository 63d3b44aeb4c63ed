//! The runtime the generated types use: big-endian reader and writer, errors, traits.
//!
//! Wire format (lcm `docs/content/lcm-type-ref.md`): an 8-byte big-endian fingerprint of the top-level type,
//! then the fields in declaration order, big-endian; `boolean` and `byte` one byte; `string` a u32 length
//! that counts the terminating NUL, the bytes, the NUL; a variable array is sized by an earlier integer field
//! and has no length prefix of its own; nested structs carry no fingerprint.

use std::fmt;

/// A field's value, as [`FieldVisitor::field`] sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FieldValue<'a> {
    I8(i8),
    I16(i16),
    I32(i32),
    I64(i64),
    F32(f32),
    F64(f64),
    Bool(bool),
    Byte(u8),
    Str(&'a str),
}

impl fmt::Display for FieldValue<'_> {
    /// Shortest text that reads back to the same value (`{}` of Rust floats round-trips).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FieldValue::I8(v) => write!(f, "{v}"),
            FieldValue::I16(v) => write!(f, "{v}"),
            FieldValue::I32(v) => write!(f, "{v}"),
            FieldValue::I64(v) => write!(f, "{v}"),
            FieldValue::F32(v) => write!(f, "{v}"),
            FieldValue::F64(v) => write!(f, "{v}"),
            FieldValue::Bool(v) => write!(f, "{}", *v as u8),
            FieldValue::Byte(v) => write!(f, "{v}"),
            FieldValue::Str(v) => write!(f, "{v}"),
        }
    }
}

/// Walks a message's fields in declaration order (generic CSV export, printing, tests).
pub trait FieldVisitor {
    /// A primitive field; `index` holds the array indices (empty for a scalar).
    fn field(&mut self, name: &'static str, index: &[usize], value: FieldValue<'_>);
    /// Entering a nested struct member.
    fn enter(&mut self, _name: &'static str, _index: &[usize]) {}
    /// Leaving the nested struct entered last.
    fn leave(&mut self) {}
}

/// Why an encode failed. Nothing is written to the caller's buffer's meaning when it fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncodeError {
    /// The buffer is shorter than the encoded message.
    BufferTooSmall { type_name: &'static str, needed: usize, available: usize },
    /// A variable array's length differs from the field that sizes it (or that field is negative).
    LengthMismatch { type_name: &'static str, field: &'static str, length_field: i64, actual: usize },
    /// A string contains a NUL byte, which LCM's C decoder would cut at.
    StringContainsNul { type_name: &'static str, field: &'static str },
    /// A string is longer than the u32 length prefix can say.
    StringTooLong { type_name: &'static str, field: &'static str, length: usize },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::BufferTooSmall { type_name, needed, available } => {
                write!(f, "{type_name}: encoding needs {needed} bytes, the buffer has {available}")
            }
            EncodeError::LengthMismatch { type_name, field, length_field, actual } => write!(
                f,
                "{type_name}.{field}: the length field says {length_field} elements but the array holds {actual}"
            ),
            EncodeError::StringContainsNul { type_name, field } => {
                write!(f, "{type_name}.{field}: string contains a NUL byte (LCM strings are NUL-terminated)")
            }
            EncodeError::StringTooLong { type_name, field, length } => {
                write!(f, "{type_name}.{field}: string of {length} bytes is too long for LCM")
            }
        }
    }
}
impl std::error::Error for EncodeError {}

/// What was wrong with the input to a decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeErrorKind {
    /// The first 8 bytes are another type's fingerprint (`got_type` when it is a known teleskill type).
    WrongFingerprint { expected: u64, got: u64, got_type: Option<&'static str> },
    /// No generated type has this fingerprint.
    UnknownFingerprint { got: u64 },
    /// The data ends inside this field.
    Truncated { offset: usize, needed: usize, available: usize },
    /// A variable array's length field is negative.
    NegativeLength { length: i64 },
    /// A variable array's length field promises more elements than the remaining bytes can hold.
    LengthExceedsData { length: i64, remaining: usize },
    /// A string's length prefix is zero (it must count the NUL).
    StringWithoutNul,
    /// A string's last byte is not NUL, or it has a NUL before its end.
    StringBadTerminator,
    /// A string is not UTF-8.
    InvalidUtf8,
    /// Bytes remain after the message.
    TrailingBytes { count: usize },
}

/// A decode failure, naming the type and field where it happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DecodeError {
    pub type_name: &'static str,
    /// The field being read (`"<fingerprint>"` or `"<end>"` outside the fields).
    pub field: &'static str,
    pub kind: DecodeErrorKind,
}

impl DecodeError {
    /// The error for a fingerprint no generated type has.
    pub fn unknown_fingerprint(got: u64) -> DecodeError {
        DecodeError { type_name: "?", field: "<fingerprint>", kind: DecodeErrorKind::UnknownFingerprint { got } }
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (t, field) = (self.type_name, self.field);
        match self.kind {
            DecodeErrorKind::WrongFingerprint { expected, got, got_type } => write!(
                f,
                "fingerprint mismatch: expected {t} (0x{expected:016x}), got 0x{got:016x} ({})",
                got_type.unwrap_or("a type teleskill does not know")
            ),
            DecodeErrorKind::UnknownFingerprint { got } => {
                write!(f, "fingerprint 0x{got:016x} is not one of teleskill's LCM types")
            }
            DecodeErrorKind::Truncated { offset, needed, available } => write!(
                f,
                "{t}.{field}: data truncated at byte {offset}: need {needed} more bytes, {available} left"
            ),
            DecodeErrorKind::NegativeLength { length } => write!(f, "{t}.{field}: negative array length {length}"),
            DecodeErrorKind::LengthExceedsData { length, remaining } => write!(
                f,
                "{t}.{field}: array length {length} cannot fit in the {remaining} bytes left (absurd length)"
            ),
            DecodeErrorKind::StringWithoutNul => write!(f, "{t}.{field}: string length 0 (must count its NUL)"),
            DecodeErrorKind::StringBadTerminator => write!(f, "{t}.{field}: string not NUL-terminated exactly at its end"),
            DecodeErrorKind::InvalidUtf8 => write!(f, "{t}.{field}: string is not valid UTF-8"),
            DecodeErrorKind::TrailingBytes { count } => write!(f, "{t}: {count} trailing bytes after the message"),
        }
    }
}
impl std::error::Error for DecodeError {}

/// Writes big-endian values into a caller's buffer. Encoding first computes the exact size, so writes
/// never run past the end; if they would (a generator bug), the writer stops and reports overflow instead
/// of panicking.
pub struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
    overflow: bool,
}

macro_rules! put_num {
    ($name:ident, $slice:ident, $t:ty) => {
        #[inline]
        pub fn $name(&mut self, v: $t) {
            self.put_bytes(&v.to_be_bytes());
        }
        #[inline]
        pub fn $slice(&mut self, v: &[$t]) {
            const N: usize = core::mem::size_of::<$t>();
            match self.buf.get_mut(self.pos..self.pos + v.len() * N) {
                Some(dst) => {
                    for (d, x) in dst.chunks_exact_mut(N).zip(v) {
                        d.copy_from_slice(&x.to_be_bytes());
                    }
                    self.pos += v.len() * N;
                }
                None => self.overflow = true,
            }
        }
    };
}

impl<'a> Writer<'a> {
    /// A writer at the start of `buf`.
    pub fn new(buf: &'a mut [u8]) -> Writer<'a> {
        Writer { buf, pos: 0, overflow: false }
    }
    /// Bytes written so far.
    pub fn position(&self) -> usize {
        self.pos
    }
    #[inline]
    pub fn put_bytes(&mut self, v: &[u8]) {
        match self.buf.get_mut(self.pos..self.pos + v.len()) {
            Some(dst) => {
                dst.copy_from_slice(v);
                self.pos += v.len();
            }
            None => self.overflow = true,
        }
    }
    put_num!(put_i8, put_i8_slice, i8);
    put_num!(put_i16, put_i16_slice, i16);
    put_num!(put_i32, put_i32_slice, i32);
    put_num!(put_i64, put_i64_slice, i64);
    put_num!(put_f32, put_f32_slice, f32);
    put_num!(put_f64, put_f64_slice, f64);
    put_num!(put_u64, put_u64_slice, u64);
    #[inline]
    pub fn put_u8(&mut self, v: u8) {
        self.put_bytes(&[v]);
    }
    #[inline]
    pub fn put_u8_slice(&mut self, v: &[u8]) {
        self.put_bytes(v);
    }
    #[inline]
    pub fn put_bool(&mut self, v: bool) {
        self.put_bytes(&[v as u8]);
    }
    #[inline]
    pub fn put_bool_slice(&mut self, v: &[bool]) {
        for b in v {
            self.put_bool(*b);
        }
    }
    /// u32 length counting the NUL, bytes, NUL (validated by `string_size` before).
    #[inline]
    pub fn put_string(&mut self, s: &str) {
        self.put_bytes(&((s.len() + 1) as u32).to_be_bytes());
        self.put_bytes(s.as_bytes());
        self.put_bytes(&[0]);
    }
}

/// Reads big-endian values, every read bounds-checked, errors naming type and field.
pub struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
}

macro_rules! get_num {
    ($name:ident, $slice:ident, $t:ty) => {
        #[inline]
        pub fn $name(&mut self, t: &'static str, f: &'static str) -> Result<$t, DecodeError> {
            const N: usize = core::mem::size_of::<$t>();
            let b = self.take(N, t, f)?;
            let mut a = [0u8; N];
            a.copy_from_slice(b);
            Ok(<$t>::from_be_bytes(a))
        }
        #[inline]
        pub fn $slice(&mut self, out: &mut [$t], t: &'static str, f: &'static str) -> Result<(), DecodeError> {
            const N: usize = core::mem::size_of::<$t>();
            let b = self.take(out.len() * N, t, f)?;
            for (o, c) in out.iter_mut().zip(b.chunks_exact(N)) {
                let mut a = [0u8; N];
                a.copy_from_slice(c);
                *o = <$t>::from_be_bytes(a);
            }
            Ok(())
        }
    };
}

impl<'a> Reader<'a> {
    /// A reader at the start of `data`.
    pub fn new(data: &'a [u8]) -> Reader<'a> {
        Reader { data, pos: 0 }
    }
    /// Bytes read so far.
    pub fn position(&self) -> usize {
        self.pos
    }
    /// Bytes not yet read.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }
    #[inline]
    fn take(&mut self, n: usize, t: &'static str, f: &'static str) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(DecodeError {
                type_name: t,
                field: f,
                kind: DecodeErrorKind::Truncated { offset: self.pos, needed: n, available: self.remaining() },
            });
        }
        let b = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(b)
    }
    get_num!(get_i8, get_i8_slice, i8);
    get_num!(get_i16, get_i16_slice, i16);
    get_num!(get_i32, get_i32_slice, i32);
    get_num!(get_i64, get_i64_slice, i64);
    get_num!(get_f32, get_f32_slice, f32);
    get_num!(get_f64, get_f64_slice, f64);
    get_num!(get_u64, get_u64_slice, u64);
    #[inline]
    pub fn get_u8(&mut self, t: &'static str, f: &'static str) -> Result<u8, DecodeError> {
        Ok(self.take(1, t, f)?[0])
    }
    #[inline]
    pub fn get_u8_slice(&mut self, out: &mut [u8], t: &'static str, f: &'static str) -> Result<(), DecodeError> {
        out.copy_from_slice(self.take(out.len(), t, f)?);
        Ok(())
    }
    /// Any non-zero byte is true, as lcm-gen's C and Python decoders read it.
    #[inline]
    pub fn get_bool(&mut self, t: &'static str, f: &'static str) -> Result<bool, DecodeError> {
        Ok(self.get_u8(t, f)? != 0)
    }
    #[inline]
    pub fn get_bool_slice(&mut self, out: &mut [bool], t: &'static str, f: &'static str) -> Result<(), DecodeError> {
        let b = self.take(out.len(), t, f)?;
        for (o, x) in out.iter_mut().zip(b) {
            *o = *x != 0;
        }
        Ok(())
    }
    /// A string: u32 length (counting the NUL) bounded by the data left, UTF-8 bytes, one NUL at the end.
    pub fn get_string(&mut self, t: &'static str, f: &'static str) -> Result<String, DecodeError> {
        let len = u32::from_be_bytes(self.take(4, t, f)?.try_into().unwrap_or([0; 4])) as usize;
        if len == 0 {
            return Err(DecodeError { type_name: t, field: f, kind: DecodeErrorKind::StringWithoutNul });
        }
        let b = self.take(len, t, f)?;
        let (body, nul) = b.split_at(len - 1);
        if nul != [0] || body.contains(&0) {
            return Err(DecodeError { type_name: t, field: f, kind: DecodeErrorKind::StringBadTerminator });
        }
        match std::str::from_utf8(body) {
            Ok(s) => Ok(s.to_owned()),
            Err(_) => Err(DecodeError { type_name: t, field: f, kind: DecodeErrorKind::InvalidUtf8 }),
        }
    }
    /// Checks a variable array's length field before anything is allocated: not negative, and
    /// `length × min_element_size` not more than the bytes left, so an input can never make the decoder
    /// allocate more than a small multiple of its own size.
    #[inline]
    pub fn var_len(&self, length: i64, min_element_size: usize, t: &'static str, f: &'static str) -> Result<usize, DecodeError> {
        if length < 0 {
            return Err(DecodeError { type_name: t, field: f, kind: DecodeErrorKind::NegativeLength { length } });
        }
        let remaining = self.remaining();
        if (length as u64).saturating_mul(min_element_size as u64) > remaining as u64 {
            return Err(DecodeError { type_name: t, field: f, kind: DecodeErrorKind::LengthExceedsData { length, remaining } });
        }
        Ok(length as usize)
    }
}

/// Checks that a variable array holds as many elements as its length field says.
#[inline]
pub fn check_len(length_field: i64, actual: usize, t: &'static str, f: &'static str) -> Result<(), EncodeError> {
    if length_field < 0 || length_field as u64 != actual as u64 {
        return Err(EncodeError::LengthMismatch { type_name: t, field: f, length_field, actual });
    }
    Ok(())
}

/// Encoded size of a string, after checking it has no NUL and fits the u32 prefix.
#[inline]
pub fn string_size(s: &str, t: &'static str, f: &'static str) -> Result<usize, EncodeError> {
    if s.as_bytes().contains(&0) {
        return Err(EncodeError::StringContainsNul { type_name: t, field: f });
    }
    if s.len() >= u32::MAX as usize {
        return Err(EncodeError::StringTooLong { type_name: t, field: f, length: s.len() });
    }
    Ok(4 + s.len() + 1)
}

/// The fingerprint at the start of an encoded message.
pub fn peek_fingerprint(data: &[u8]) -> Result<u64, DecodeError> {
    Reader::new(data).get_u64("?", "<fingerprint>")
}

/// A generated LCM struct (usable nested or as a message).
pub trait LcmStruct: Sized + Default {
    /// `package.name`.
    const TYPE_NAME: &'static str;
    /// LCM fingerprint (lcm-gen's `_get_hash_recursive([])`).
    const FINGERPRINT: u64;
    /// Encoded size with every variable array empty and every string empty, fingerprint excluded.
    const MIN_BODY_SIZE: usize;
    /// Encoded size without the fingerprint, after validating array lengths and strings.
    fn body_size(&self) -> Result<usize, EncodeError>;
    /// Writes the fields (no fingerprint); call only after `body_size` succeeded.
    fn encode_body(&self, w: &mut Writer<'_>);
    /// Reads the fields (no fingerprint).
    fn decode_body(r: &mut Reader<'_>) -> Result<Self, DecodeError>;
    /// Visits every field in declaration order.
    fn visit_fields<V: FieldVisitor + ?Sized>(&self, v: &mut V);
}

/// Encoding and decoding of whole messages: fingerprint, then fields.
pub trait LcmMessage: LcmStruct {
    /// Size of the encoded message, fingerprint included.
    fn encoded_size(&self) -> Result<usize, EncodeError> {
        Ok(8 + self.body_size()?)
    }

    /// Encodes into the front of `buf` and returns the bytes used. Allocates nothing; on error the buffer's
    /// contents are unspecified and nothing else changes.
    fn encode(&self, buf: &mut [u8]) -> Result<usize, EncodeError> {
        let size = self.encoded_size()?;
        if size > buf.len() {
            return Err(EncodeError::BufferTooSmall { type_name: Self::TYPE_NAME, needed: size, available: buf.len() });
        }
        let mut w = Writer::new(&mut buf[..size]);
        w.put_u64(Self::FINGERPRINT);
        self.encode_body(&mut w);
        if w.overflow || w.pos != size {
            // body_size and encode_body disagree: a generator bug, reported rather than hidden
            return Err(EncodeError::BufferTooSmall { type_name: Self::TYPE_NAME, needed: w.pos.max(size), available: size });
        }
        Ok(size)
    }

    /// Encodes into a new vector (convenience, allocates).
    fn encode_to_vec(&self) -> Result<Vec<u8>, EncodeError> {
        let mut v = vec![0u8; self.encoded_size()?];
        self.encode(&mut v)?;
        Ok(v)
    }

    /// Decodes a whole message: the fingerprint must be this type's and no byte may follow the last field.
    fn decode(data: &[u8]) -> Result<Self, DecodeError> {
        let mut r = Reader::new(data);
        let got = r.get_u64(Self::TYPE_NAME, "<fingerprint>")?;
        if got != Self::FINGERPRINT {
            return Err(DecodeError {
                type_name: Self::TYPE_NAME,
                field: "<fingerprint>",
                kind: DecodeErrorKind::WrongFingerprint {
                    expected: Self::FINGERPRINT,
                    got,
                    got_type: crate::type_name_for_fingerprint(got),
                },
            });
        }
        let msg = Self::decode_body(&mut r)?;
        if r.remaining() != 0 {
            return Err(DecodeError {
                type_name: Self::TYPE_NAME,
                field: "<end>",
                kind: DecodeErrorKind::TrailingBytes { count: r.remaining() },
            });
        }
        Ok(msg)
    }
}

impl<T: LcmStruct> LcmMessage for T {}
