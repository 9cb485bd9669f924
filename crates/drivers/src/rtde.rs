//! The RTDE wire format (Universal Robots Real-Time Data Exchange, protocol version 2): framing,
//! package types, data types and the encoding of recipes. Shared by the client and the peer.
//!
//! A package is `u16 size` (big-endian, header included), `u8 type`, payload. All numbers are
//! big-endian.

use std::io::{self, Read, Write};

use crate::DriverError;

/// Package types.
pub mod kind {
    /// `V`: request protocol version (u16) → accepted (u8).
    pub const REQUEST_PROTOCOL_VERSION: u8 = b'V';
    /// `v`: get URControl version → four u32 (major, minor, bugfix, build).
    pub const GET_URCONTROL_VERSION: u8 = b'v';
    /// `M`: text message (v2: u8 length + message, u8 length + source, u8 warning level).
    pub const TEXT_MESSAGE: u8 = b'M';
    /// `U`: data package (u8 recipe id + values).
    pub const DATA_PACKAGE: u8 = b'U';
    /// `O`: set up outputs (v2: f64 frequency + comma-separated names) → u8 recipe id + types.
    pub const SETUP_OUTPUTS: u8 = b'O';
    /// `I`: set up inputs (comma-separated names) → u8 recipe id + types.
    pub const SETUP_INPUTS: u8 = b'I';
    /// `S`: start the data stream → accepted (u8).
    pub const START: u8 = b'S';
    /// `P`: pause the data stream → accepted (u8).
    pub const PAUSE: u8 = b'P';
}

/// The protocol version we speak.
pub const PROTOCOL_VERSION: u16 = 2;

/// Largest package (the size field is a u16).
pub const MAX_PACKAGE: usize = u16::MAX as usize;

/// One RTDE package.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Package {
    /// Package type (see [`kind`]).
    pub kind: u8,
    /// Payload after the 3-byte header.
    pub payload: Vec<u8>,
}

/// Writes one package.
pub fn write_package(w: &mut impl Write, kind: u8, payload: &[u8]) -> io::Result<()> {
    let size = payload.len() + 3;
    if size > MAX_PACKAGE {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("RTDE package of {size} bytes is too large")));
    }
    let mut buf = Vec::with_capacity(size);
    buf.extend_from_slice(&(size as u16).to_be_bytes());
    buf.push(kind);
    buf.extend_from_slice(payload);
    w.write_all(&buf)
}

/// Reads one package (blocking, subject to the stream's read timeout).
pub fn read_package(r: &mut impl Read) -> io::Result<Package> {
    let mut header = [0u8; 3];
    r.read_exact(&mut header)?;
    let size = u16::from_be_bytes([header[0], header[1]]) as usize;
    if size < 3 {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("RTDE package size {size} is below its header"),
        ));
    }
    let mut payload = vec![0u8; size - 3];
    r.read_exact(&mut payload)?;
    Ok(Package { kind: header[2], payload })
}

/// RTDE data types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataType {
    /// u8, 0 or 1.
    Bool,
    /// u8.
    Uint8,
    /// u32.
    Uint32,
    /// u64.
    Uint64,
    /// i32.
    Int32,
    /// f64.
    Double,
    /// 3 × f64.
    Vector3d,
    /// 6 × f64.
    Vector6d,
    /// 6 × i32.
    Vector6Int32,
    /// 6 × u32.
    Vector6Uint32,
}

impl DataType {
    /// The type of an RTDE type name, as the controller writes it in recipe replies.
    pub fn from_name(name: &str) -> Option<Self> {
        Some(match name {
            "BOOL" => DataType::Bool,
            "UINT8" => DataType::Uint8,
            "UINT32" => DataType::Uint32,
            "UINT64" => DataType::Uint64,
            "INT32" => DataType::Int32,
            "DOUBLE" => DataType::Double,
            "VECTOR3D" => DataType::Vector3d,
            "VECTOR6D" => DataType::Vector6d,
            "VECTOR6INT32" => DataType::Vector6Int32,
            "VECTOR6UINT32" => DataType::Vector6Uint32,
            _ => return None,
        })
    }

    /// The type's name.
    pub fn name(self) -> &'static str {
        match self {
            DataType::Bool => "BOOL",
            DataType::Uint8 => "UINT8",
            DataType::Uint32 => "UINT32",
            DataType::Uint64 => "UINT64",
            DataType::Int32 => "INT32",
            DataType::Double => "DOUBLE",
            DataType::Vector3d => "VECTOR3D",
            DataType::Vector6d => "VECTOR6D",
            DataType::Vector6Int32 => "VECTOR6INT32",
            DataType::Vector6Uint32 => "VECTOR6UINT32",
        }
    }

    /// Encoded size in bytes.
    pub fn size(self) -> usize {
        match self {
            DataType::Bool | DataType::Uint8 => 1,
            DataType::Uint32 | DataType::Int32 => 4,
            DataType::Uint64 | DataType::Double => 8,
            DataType::Vector3d => 24,
            DataType::Vector6d => 48,
            DataType::Vector6Int32 | DataType::Vector6Uint32 => 24,
        }
    }
}

/// A decoded value; every numeric type widens to f64 (exact for all RTDE integers but u64 > 2^53,
/// which no state variable we read reaches).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// One number.
    Scalar(f64),
    /// Three or six numbers.
    Vector(Vec<f64>),
}

/// Decodes the values of a data package after its recipe id.
pub fn decode(types: &[DataType], mut bytes: &[u8]) -> Result<Vec<Value>, DriverError> {
    let expected: usize = types.iter().map(|t| t.size()).sum();
    if bytes.len() != expected {
        return Err(DriverError::Protocol(format!(
            "data package of {} bytes, the recipe needs {expected}",
            bytes.len()
        )));
    }
    let mut take = |n: usize| {
        let (head, rest) = bytes.split_at(n);
        bytes = rest;
        head
    };
    let f64_at = |b: &[u8]| f64::from_be_bytes(b.try_into().unwrap_or([0; 8]));
    let i32_at = |b: &[u8]| i32::from_be_bytes(b.try_into().unwrap_or([0; 4])) as f64;
    let u32_at = |b: &[u8]| u32::from_be_bytes(b.try_into().unwrap_or([0; 4])) as f64;
    Ok(types
        .iter()
        .map(|t| {
            let b = take(t.size());
            match t {
                DataType::Bool | DataType::Uint8 => Value::Scalar(b[0] as f64),
                DataType::Uint32 => Value::Scalar(u32_at(b)),
                DataType::Int32 => Value::Scalar(i32_at(b)),
                DataType::Uint64 => Value::Scalar(u64::from_be_bytes(b.try_into().unwrap_or([0; 8])) as f64),
                DataType::Double => Value::Scalar(f64_at(b)),
                DataType::Vector3d | DataType::Vector6d => Value::Vector(b.chunks(8).map(f64_at).collect()),
                DataType::Vector6Int32 => Value::Vector(b.chunks(4).map(i32_at).collect()),
                DataType::Vector6Uint32 => Value::Vector(b.chunks(4).map(u32_at).collect()),
            }
        })
        .collect())
}

/// Encodes values of the given types (the peer's side of [`decode`]).
pub fn encode(types: &[DataType], values: &[Value]) -> Result<Vec<u8>, DriverError> {
    if types.len() != values.len() {
        return Err(DriverError::Protocol(format!("{} values for {} types", values.len(), types.len())));
    }
    let mut out = Vec::new();
    for (t, v) in types.iter().zip(values) {
        let nums: Vec<f64> = match v {
            Value::Scalar(x) => vec![*x],
            Value::Vector(xs) => xs.clone(),
        };
        let count = match t {
            DataType::Vector3d => 3,
            DataType::Vector6d | DataType::Vector6Int32 | DataType::Vector6Uint32 => 6,
            _ => 1,
        };
        if nums.len() != count {
            return Err(DriverError::Protocol(format!("{} needs {count} numbers, got {}", t.name(), nums.len())));
        }
        for x in nums {
            match t {
                DataType::Bool | DataType::Uint8 => out.push(x as u8),
                DataType::Uint32 | DataType::Vector6Uint32 => out.extend_from_slice(&(x as u32).to_be_bytes()),
                DataType::Int32 | DataType::Vector6Int32 => out.extend_from_slice(&(x as i32).to_be_bytes()),
                DataType::Uint64 => out.extend_from_slice(&(x as u64).to_be_bytes()),
                DataType::Double | DataType::Vector3d | DataType::Vector6d => out.extend_from_slice(&x.to_be_bytes()),
            }
        }
    }
    Ok(out)
}

/// A v2 text message from the controller.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TextMessage {
    /// The text.
    pub message: String,
    /// Who sent it.
    pub source: String,
    /// 0 exception, 1 error, 2 warning, 3 info.
    pub level: u8,
}

impl TextMessage {
    /// Decodes a `M` payload.
    pub fn decode(p: &[u8]) -> Result<Self, DriverError> {
        let bad = || DriverError::Protocol("malformed RTDE text message".to_string());
        let n = *p.first().ok_or_else(bad)? as usize;
        let message = p.get(1..1 + n).ok_or_else(bad)?;
        let m = *p.get(1 + n).ok_or_else(bad)? as usize;
        let source = p.get(2 + n..2 + n + m).ok_or_else(bad)?;
        let level = *p.get(2 + n + m).ok_or_else(bad)?;
        Ok(Self {
            message: String::from_utf8_lossy(message).into_owned(),
            source: String::from_utf8_lossy(source).into_owned(),
            level,
        })
    }

    /// Encodes it as a `M` payload (texts longer than 255 bytes are cut).
    pub fn encode(&self) -> Vec<u8> {
        let cut = |s: &str| s.as_bytes()[..s.len().min(255)].to_vec();
        let (m, s) = (cut(&self.message), cut(&self.source));
        let mut out = vec![m.len() as u8];
        out.extend(m);
        out.push(s.len() as u8);
        out.extend(s);
        out.push(self.level);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packages_round_trip_and_short_sizes_are_rejected() {
        let mut buf = Vec::new();
        write_package(&mut buf, kind::REQUEST_PROTOCOL_VERSION, &2u16.to_be_bytes()).unwrap();
        assert_eq!(buf, [0, 5, b'V', 0, 2]);
        let p = read_package(&mut buf.as_slice()).unwrap();
        assert_eq!((p.kind, p.payload), (b'V', vec![0, 2]));
        assert!(read_package(&mut [0u8, 2, b'V'].as_slice()).is_err());
        assert!(read_package(&mut [0u8, 9, b'U', 1].as_slice()).is_err(), "truncated");
    }

    #[test]
    fn values_round_trip_through_every_type() {
        let types = [
            DataType::Bool,
            DataType::Uint8,
            DataType::Uint32,
            DataType::Uint64,
            DataType::Int32,
            DataType::Double,
            DataType::Vector3d,
            DataType::Vector6d,
            DataType::Vector6Int32,
            DataType::Vector6Uint32,
        ];
        let values = vec![
            Value::Scalar(1.0),
            Value::Scalar(200.0),
            Value::Scalar(4e9),
            Value::Scalar(1e12),
            Value::Scalar(-7.0),
            Value::Scalar(0.125),
            Value::Vector(vec![1.0, -2.0, 3.5]),
            Value::Vector(vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6]),
            Value::Vector(vec![-1.0, 2.0, -3.0, 4.0, -5.0, 6.0]),
            Value::Vector(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
        ];
        let bytes = encode(&types, &values).unwrap();
        assert_eq!(bytes.len(), types.iter().map(|t| t.size()).sum::<usize>());
        assert_eq!(decode(&types, &bytes).unwrap(), values);
        assert!(decode(&types, &bytes[1..]).is_err());
        for t in types {
            assert_eq!(DataType::from_name(t.name()), Some(t));
        }
    }

    #[test]
    fn text_messages_round_trip() {
        let m = TextMessage { message: "protective stop".into(), source: "safety".into(), level: 1 };
        assert_eq!(TextMessage::decode(&m.encode()).unwrap(), m);
        assert!(TextMessage::decode(&[5, b'a']).is_err());
    }
}
