//! The serialized FMU state: a versioned, self-describing, portable byte format.
//!
//! Layout (all integers little-endian):
//!
//! ```text
//! magic            8 bytes  "QCASTATE"
//! format version   u16      1
//! flags            u16      0
//! GUID             u32 length + UTF-8 bytes (the model description's GUID)
//! field count      u32
//! field * count:   u16 name length + UTF-8 name,
//!                  u8 type (1 = f64, 2 = i64, 3 = bool as one byte 0/1),
//!                  u32 element count, elements
//! checksum         u32      CRC-32 (IEEE) of every byte before it
//! ```
//!
//! Fields are named (e.g. `var.z_s`, `sim.y`), so a reader finds what it needs whatever the
//! order, and a later version can add fields. A blob with another magic, a newer version, another
//! GUID, a wrong checksum, or fields that run past its end is refused with a message.

#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::fmt;

pub const MAGIC: &[u8; 8] = b"QCASTATE";
pub const FORMAT_VERSION: u16 = 1;

#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Reals(Vec<f64>),
    Integers(Vec<i64>),
    Booleans(Vec<bool>),
}

#[derive(Clone, Debug, PartialEq)]
pub enum FormatError {
    TooShort(usize),
    BadMagic,
    Version(u16),
    Checksum,
    OtherModel(String),
    Truncated(&'static str),
    BadName,
    BadType(u8),
    Duplicate(String),
    Missing(String),
    WrongShape(String),
    Invalid(String),
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FormatError::TooShort(n) => write!(f, "{n} bytes are too few for a serialized state"),
            FormatError::BadMagic => write!(
                f,
                "the bytes do not start with \"QCASTATE\": not a state of this FMU"
            ),
            FormatError::Version(v) => {
                write!(
                    f,
                    "state format version {v} is not readable: this FMU reads version {FORMAT_VERSION}"
                )
            }
            FormatError::Checksum => write!(
                f,
                "checksum mismatch: the serialized state is truncated or corrupted"
            ),
            FormatError::OtherModel(g) => {
                write!(f, "the state belongs to another model (GUID {g})")
            }
            FormatError::Truncated(what) => write!(f, "the serialized state ends inside {what}"),
            FormatError::BadName => write!(f, "a field name is not UTF-8"),
            FormatError::BadType(t) => write!(f, "unknown field type {t}"),
            FormatError::Duplicate(n) => write!(f, "field {n} appears twice"),
            FormatError::Missing(n) => write!(f, "field {n} is missing"),
            FormatError::WrongShape(n) => write!(f, "field {n} has the wrong type or length"),
            FormatError::Invalid(m) => write!(f, "{m}"),
        }
    }
}

/// Writes the fields after the header; appends the checksum.
pub fn encode(guid: &str, fields: &[(String, Value)]) -> Vec<u8> {
    let mut out = Vec::with_capacity(64 + fields.len() * 24);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(&(fields.len() as u32).to_le_bytes());
    for (name, value) in fields {
        out.extend_from_slice(&(name.len() as u16).to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        match value {
            Value::Reals(v) => {
                out.push(1);
                out.extend_from_slice(&(v.len() as u32).to_le_bytes());
                v.iter()
                    .for_each(|x| out.extend_from_slice(&x.to_le_bytes()));
            }
            Value::Integers(v) => {
                out.push(2);
                out.extend_from_slice(&(v.len() as u32).to_le_bytes());
                v.iter()
                    .for_each(|x| out.extend_from_slice(&x.to_le_bytes()));
            }
            Value::Booleans(v) => {
                out.push(3);
                out.extend_from_slice(&(v.len() as u32).to_le_bytes());
                out.extend(v.iter().map(|&b| u8::from(b)));
            }
        }
    }
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], FormatError> {
        let end = self.at.checked_add(n).ok_or(FormatError::Truncated(what))?;
        let slice = self
            .bytes
            .get(self.at..end)
            .ok_or(FormatError::Truncated(what))?;
        self.at = end;
        Ok(slice)
    }
    fn u8(&mut self, what: &'static str) -> Result<u8, FormatError> {
        Ok(self.take(1, what)?.first().copied().unwrap_or(0))
    }
    fn u16(&mut self, what: &'static str) -> Result<u16, FormatError> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([
            b.first().copied().unwrap_or(0),
            b.get(1).copied().unwrap_or(0),
        ]))
    }
    fn u32(&mut self, what: &'static str) -> Result<u32, FormatError> {
        let b: [u8; 4] = self
            .take(4, what)?
            .try_into()
            .map_err(|_| FormatError::Truncated(what))?;
        Ok(u32::from_le_bytes(b))
    }
    fn u64(&mut self, what: &'static str) -> Result<u64, FormatError> {
        let b: [u8; 8] = self
            .take(8, what)?
            .try_into()
            .map_err(|_| FormatError::Truncated(what))?;
        Ok(u64::from_le_bytes(b))
    }
}

/// Checks the envelope and returns the fields by name.
pub fn decode(bytes: &[u8], guid: &str) -> Result<BTreeMap<String, Value>, FormatError> {
    if bytes.len() < MAGIC.len() + 2 + 2 + 4 + 4 + 4 {
        return Err(FormatError::TooShort(bytes.len()));
    }
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    if !body.starts_with(MAGIC) {
        return Err(FormatError::BadMagic);
    }
    let mut r = Reader {
        bytes: body,
        at: MAGIC.len(),
    };
    let version = r.u16("the version")?;
    if version != FORMAT_VERSION {
        return Err(FormatError::Version(version));
    }
    let stored_crc = u32::from_le_bytes(crc.try_into().map_err(|_| FormatError::Checksum)?);
    if crc32fast::hash(body) != stored_crc {
        return Err(FormatError::Checksum);
    }
    let _flags = r.u16("the flags")?;
    let guid_len = r.u32("the GUID length")? as usize;
    let stored_guid = String::from_utf8_lossy(r.take(guid_len, "the GUID")?).into_owned();
    if stored_guid != guid {
        return Err(FormatError::OtherModel(stored_guid));
    }
    let count = r.u32("the field count")?;
    let mut fields = BTreeMap::new();
    for _ in 0..count {
        let name_len = r.u16("a field name length")? as usize;
        let name = std::str::from_utf8(r.take(name_len, "a field name")?)
            .map_err(|_| FormatError::BadName)?
            .to_owned();
        let tag = r.u8("a field type")?;
        let n = r.u32("a field length")? as usize;
        let value = match tag {
            1 => {
                let mut v = Vec::with_capacity(n.min(body.len() / 8));
                for _ in 0..n {
                    v.push(f64::from_bits(r.u64("a Real field")?));
                }
                Value::Reals(v)
            }
            2 => {
                let mut v = Vec::with_capacity(n.min(body.len() / 8));
                for _ in 0..n {
                    v.push(r.u64("an Integer field")? as i64);
                }
                Value::Integers(v)
            }
            3 => Value::Booleans(
                r.take(n, "a Boolean field")?
                    .iter()
                    .map(|&b| b != 0)
                    .collect(),
            ),
            t => return Err(FormatError::BadType(t)),
        };
        if fields.insert(name.clone(), value).is_some() {
            return Err(FormatError::Duplicate(name));
        }
    }
    Ok(fields)
}

/// Typed access to decoded fields.
pub struct Fields(pub BTreeMap<String, Value>);

impl Fields {
    pub fn reals(&self, name: &str, len: usize) -> Result<&[f64], FormatError> {
        match self.0.get(name) {
            Some(Value::Reals(v)) if v.len() == len => Ok(v),
            Some(_) => Err(FormatError::WrongShape(name.into())),
            None => Err(FormatError::Missing(name.into())),
        }
    }
    pub fn real(&self, name: &str) -> Result<f64, FormatError> {
        self.reals(name, 1)
            .map(|v| v.first().copied().unwrap_or(0.0))
    }
    pub fn integer(&self, name: &str) -> Result<i64, FormatError> {
        match self.0.get(name) {
            Some(Value::Integers(v)) if v.len() == 1 => Ok(v.first().copied().unwrap_or(0)),
            Some(_) => Err(FormatError::WrongShape(name.into())),
            None => Err(FormatError::Missing(name.into())),
        }
    }
    pub fn boolean(&self, name: &str) -> Result<bool, FormatError> {
        match self.0.get(name) {
            Some(Value::Booleans(v)) if v.len() == 1 => Ok(v.first().copied().unwrap_or(false)),
            Some(_) => Err(FormatError::WrongShape(name.into())),
            None => Err(FormatError::Missing(name.into())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Vec<u8> {
        encode(
            "{guid}",
            &[
                ("a".into(), Value::Reals(vec![1.5, -0.0, f64::MAX])),
                ("b".into(), Value::Integers(vec![-3])),
                ("c".into(), Value::Booleans(vec![true, false])),
            ],
        )
    }

    #[test]
    fn round_trip() {
        let f = Fields(decode(&sample(), "{guid}").unwrap());
        assert_eq!(f.reals("a", 3).unwrap(), &[1.5, -0.0, f64::MAX]);
        assert_eq!(f.integer("b").unwrap(), -3);
        assert!(matches!(f.real("b"), Err(FormatError::WrongShape(_))));
        assert!(matches!(f.real("zz"), Err(FormatError::Missing(_))));
    }

    #[test]
    fn refuses_what_is_not_ours() {
        let good = sample();
        assert_eq!(
            decode(&good, "{other}"),
            Err(FormatError::OtherModel("{guid}".into()))
        );
        for cut in 0..good.len() {
            assert!(
                decode(&good[..cut], "{guid}").is_err(),
                "truncated at {cut}"
            );
        }
        for i in 0..good.len() {
            let mut bad = good.clone();
            bad[i] ^= 0x40;
            assert!(decode(&bad, "{guid}").is_err(), "flipped byte {i}");
        }
        assert_eq!(
            decode(b"garbage garbage garbage garbage", "{guid}"),
            Err(FormatError::BadMagic)
        );
    }
}
