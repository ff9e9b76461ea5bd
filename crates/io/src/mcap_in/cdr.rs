//! ROS 2 `std_msgs` number messages in CDR: `Float64`, `Float32` and
//! `Float64MultiArray` (one-dimensional).
//!
//! A message is a 4-byte encapsulation header (`00 01 00 00` little endian, `00 00` big
//! endian; the PL variants 2 and 3 are accepted with the same byte order) and the body,
//! whose fields are aligned to their size from the start of the body. Every length read
//! from a message is checked against the bytes that remain before anything is allocated,
//! so a damaged message is an error, never a large allocation or a panic.

use crate::error::DecodeError;

type Result<T> = std::result::Result<T, DecodeError>;

/// `return Err(DecodeError::new(format!(..)))`.
macro_rules! bail {
    ($($t:tt)*) => {
        return Err(DecodeError::new(format!($($t)*)))
    };
}

/// The number messages this reader decodes, from a channel's schema name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `std_msgs/msg/Float64`: one sample.
    Float64,
    /// `std_msgs/msg/Float32`: one sample.
    Float32,
    /// `std_msgs/msg/Float64MultiArray`: a block of consecutive samples.
    Float64MultiArray,
}

impl Kind {
    /// The kind for a schema name (`std_msgs/msg/Float64`, or any package's `Float64`:
    /// the layout is the type's, not the package's), or `None` for other types.
    pub fn from_schema(schema: &str) -> Option<Kind> {
        match schema.rsplit('/').next().unwrap_or(schema) {
            "Float64" => Some(Kind::Float64),
            "Float32" => Some(Kind::Float32),
            "Float64MultiArray" => Some(Kind::Float64MultiArray),
            _ => None,
        }
    }
}

/// Read the body of a CDR message, bounds-checked.
struct Body<'a> {
    bytes: &'a [u8],
    pos: usize,
    le: bool,
}

impl<'a> Body<'a> {
    fn take(&mut self, n: usize, align: usize) -> Result<&'a [u8]> {
        let start = self.pos.div_ceil(align) * align;
        match start.checked_add(n) {
            Some(end) if end <= self.bytes.len() => {
                self.pos = end;
                Ok(&self.bytes[start..end])
            }
            _ => Err(DecodeError::new(format!(
                "truncated: needs {n} bytes at offset {start}, the message body has {}",
                self.bytes.len()
            ))),
        }
    }

    fn u32(&mut self) -> Result<u32> {
        let b: [u8; 4] = self.take(4, 4)?.try_into().expect("4 bytes");
        Ok(if self.le {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    fn f64_of(&self, b: &[u8]) -> f64 {
        let a: [u8; 8] = b.try_into().expect("8 bytes");
        if self.le {
            f64::from_le_bytes(a)
        } else {
            f64::from_be_bytes(a)
        }
    }
}

/// Append the samples of one message of `kind` to `out`; returns how many.
pub fn decode(kind: Kind, data: &[u8], out: &mut Vec<f64>) -> Result<usize> {
    if data.len() < 4 {
        bail!("{} bytes: too short for a CDR header", data.len());
    }
    let le = match data[1] {
        0x01 | 0x03 => true,
        0x00 | 0x02 => false,
        x => {
            return Err(DecodeError::new(format!(
                "unknown CDR encapsulation kind {x:#04x}"
            )));
        }
    };
    let mut b = Body {
        bytes: &data[4..],
        pos: 0,
        le,
    };
    match kind {
        Kind::Float64 => {
            let raw = b.take(8, 8)?;
            out.push(b.f64_of(raw));
            Ok(1)
        }
        Kind::Float32 => {
            let a: [u8; 4] = b.take(4, 4)?.try_into().expect("4 bytes");
            out.push(if le {
                f32::from_le_bytes(a)
            } else {
                f32::from_be_bytes(a)
            } as f64);
            Ok(1)
        }
        Kind::Float64MultiArray => {
            // MultiArrayLayout: MultiArrayDimension[] dim {string label, uint32 size,
            // uint32 stride}, uint32 data_offset; then float64[] data.
            let len = b.bytes.len();
            let ndim = b.u32()? as usize;
            // Each dimension takes at least 12 bytes (string length, size, stride).
            if ndim > len / 12 {
                bail!("layout claims {ndim} dimensions in a {len}-byte message");
            }
            let mut sizes = Vec::with_capacity(ndim);
            for _ in 0..ndim {
                let label_len = b.u32()? as usize;
                b.take(label_len, 1)?;
                sizes.push(b.u32()?);
                b.u32()?; // stride
            }
            if sizes.iter().skip(1).any(|&s| s > 1) {
                bail!(
                    "a {ndim}-dimensional array (sizes {sizes:?}): only one-dimensional arrays of samples are read"
                );
            }
            let offset = b.u32()? as usize;
            let n = b.u32()? as usize;
            if n > len / 8 {
                bail!("claims {n} values in a {len}-byte message");
            }
            if offset > n {
                bail!("data_offset {offset} is past the {n} values");
            }
            let raw = b.take(8 * n, 8)?;
            let before = out.len();
            out.extend(raw.chunks_exact(8).skip(offset).map(|c| b.f64_of(c)));
            Ok(out.len() - before)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(kind: Kind, data: &[u8]) -> Result<Vec<f64>> {
        let mut v = Vec::new();
        decode(kind, data, &mut v)?;
        Ok(v)
    }

    #[test]
    fn numbers_decode_in_both_byte_orders_and_truncation_is_an_error() {
        let mut m = vec![0, 1, 0, 0];
        m.extend_from_slice(&2.5f64.to_le_bytes());
        assert_eq!(one(Kind::Float64, &m).unwrap(), vec![2.5]);
        assert!(one(Kind::Float64, &m[..9]).is_err());
        let mut be = vec![0, 0, 0, 0];
        be.extend_from_slice(&(-1.25f32).to_be_bytes());
        assert_eq!(one(Kind::Float32, &be).unwrap(), vec![-1.25]);
        assert!(one(Kind::Float32, &[0, 9, 0, 0, 0, 0, 0, 0]).is_err());
        assert!(one(Kind::Float32, &[0, 1]).is_err());
        assert_eq!(
            Kind::from_schema("std_msgs/msg/Float32"),
            Some(Kind::Float32)
        );
        assert_eq!(Kind::from_schema("rcl_interfaces/msg/Log"), None);
    }

    /// Float64MultiArray with one labelled dimension, `offset` and `values`.
    fn array(offset: u32, values: &[f64]) -> Vec<u8> {
        let mut a = vec![0, 1, 0, 0];
        a.extend_from_slice(&1u32.to_le_bytes()); // one dimension
        a.extend_from_slice(&2u32.to_le_bytes()); // label "x\0"
        a.extend_from_slice(b"x\0");
        a.extend_from_slice(&[0, 0]); // align to 4
        a.extend_from_slice(&(values.len() as u32).to_le_bytes()); // size
        a.extend_from_slice(&(values.len() as u32).to_le_bytes()); // stride
        a.extend_from_slice(&offset.to_le_bytes());
        a.extend_from_slice(&(values.len() as u32).to_le_bytes());
        a.extend_from_slice(&[0; 4]); // align the float64s to 8 (body offset 28 -> 32)
        for v in values {
            a.extend_from_slice(&v.to_le_bytes());
        }
        a
    }

    #[test]
    fn arrays_decode_honour_data_offset_and_reject_bad_lengths() {
        let a = array(0, &[1.0, -3.0]);
        assert_eq!(one(Kind::Float64MultiArray, &a).unwrap(), vec![1.0, -3.0]);
        let a = array(1, &[1.0, -3.0, 4.0]);
        assert_eq!(one(Kind::Float64MultiArray, &a).unwrap(), vec![-3.0, 4.0]);
        // A value count far beyond the message: an error, not an allocation.
        let mut huge = array(0, &[1.0, 2.0]);
        huge[28..32].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = one(Kind::Float64MultiArray, &huge).unwrap_err();
        assert!(e.to_string().contains("claims"), "{e}");
        // So is a dimension count or a label length.
        let mut dims = array(0, &[1.0]);
        dims[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(one(Kind::Float64MultiArray, &dims).is_err());
        let mut label = array(0, &[1.0]);
        label[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(one(Kind::Float64MultiArray, &label).is_err());
        let a = array(5, &[1.0, 2.0]);
        assert!(one(Kind::Float64MultiArray, &a).is_err());
        // Every prefix of a valid message is an error, never a panic.
        let a = array(0, &[1.0, 2.0, 3.0]);
        for k in 0..a.len() {
            assert!(one(Kind::Float64MultiArray, &a[..k]).is_err(), "prefix {k}");
        }
    }
}
