use byteorder::{BigEndian, LittleEndian};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// CDR little-endian encapsulation header, the one every ROS 2 middleware emits on x86 and ARM.
pub const ENCAPSULATION_CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// CDR big-endian encapsulation header; accepted when reading.
pub const ENCAPSULATION_CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error(
        "{type_name}: message is {len} bytes, shorter than the 4-byte CDR encapsulation header"
    )]
    TooShort { type_name: &'static str, len: usize },
    #[error(
        "{type_name}: unsupported CDR encapsulation {header:02x?} (expected CDR_LE 00 01 or CDR_BE 00 00)"
    )]
    Encapsulation {
        type_name: &'static str,
        header: [u8; 2],
    },
    #[error("{type_name}: CDR decoding failed: {source}")]
    Decode {
        type_name: &'static str,
        source: cdr_encoding::Error,
    },
    #[error("{type_name}: CDR encoding failed: {source}")]
    Encode {
        type_name: &'static str,
        source: cdr_encoding::Error,
    },
}

/// Serializes `message` as a complete ROS 2 CDR message: encapsulation header, then the payload.
pub fn encode<T: crate::RosMessage>(message: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = Vec::new();
    encode_into(message, &mut out)?;
    Ok(out)
}

/// Like [`encode`], appending to a reusable buffer (cleared first) to avoid reallocating per frame.
pub fn encode_into<T: crate::RosMessage>(message: &T, out: &mut Vec<u8>) -> Result<(), CdrError> {
    out.clear();
    out.extend_from_slice(&ENCAPSULATION_CDR_LE);
    // Alignment in CDR counts from the end of the encapsulation header, which the serializer
    // starts counting from zero for its own writer; so serialize into a separate vector.
    let payload =
        cdr_encoding::to_vec::<T, LittleEndian>(message).map_err(|source| CdrError::Encode {
            type_name: T::TYPE_NAME,
            source,
        })?;
    out.extend_from_slice(&payload);
    Ok(())
}

/// Decodes a complete ROS 2 CDR message (header included), little- or big-endian.
pub fn decode<T: crate::RosMessage>(bytes: &[u8]) -> Result<T, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::TooShort {
            type_name: T::TYPE_NAME,
            len: bytes.len(),
        });
    }
    let payload = &bytes[4..];
    let result = match [bytes[0], bytes[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, LittleEndian>(payload),
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, BigEndian>(payload),
        header => {
            return Err(CdrError::Encapsulation {
                type_name: T::TYPE_NAME,
                header,
            });
        }
    };
    result
        .map(|(value, _)| value)
        .map_err(|source| CdrError::Decode {
            type_name: T::TYPE_NAME,
            source,
        })
}

/// Decodes a bare little-endian CDR payload (no encapsulation header).
pub fn decode_payload<T: DeserializeOwned + Serialize + crate::RosMessage>(
    payload: &[u8],
) -> Result<T, CdrError> {
    cdr_encoding::from_bytes::<T, LittleEndian>(payload)
        .map(|(value, _)| value)
        .map_err(|source| CdrError::Decode {
            type_name: T::TYPE_NAME,
            source,
        })
}
