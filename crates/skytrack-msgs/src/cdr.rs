use byteorder::{BigEndian, LittleEndian};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// CDR little-endian encapsulation header, the one every ROS 2 middleware emits on x86 and ARM.
pub const ENCAPSULATION_CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// CDR big-endian encapsulation header; accepted when reading.
pub const ENCAPSULATION_CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// Why a message could not be encoded to or decoded from CDR; each variant names the type.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// The bytes to decode cannot even hold the 4-byte encapsulation header.
    #[error(
        "{type_name}: message is {len} bytes, shorter than the 4-byte CDR encapsulation header"
    )]
    TooShort {
        /// ROS 2 name of the type asked for, e.g. `sensor_msgs/msg/Image`.
        type_name: &'static str,
        /// Length of the bytes given.
        len: usize,
    },
    /// The encapsulation header is neither CDR_LE nor CDR_BE (e.g. XCDR2 or not CDR at all).
    #[error(
        "{type_name}: unsupported CDR encapsulation {header:02x?} (expected CDR_LE 00 01 or CDR_BE 00 00)"
    )]
    Encapsulation {
        /// ROS 2 name of the type asked for.
        type_name: &'static str,
        /// The header's first two bytes (the representation identifier).
        header: [u8; 2],
    },
    /// The payload does not hold a message of this type (truncated, or another type).
    #[error("{type_name}: CDR decoding failed: {source}")]
    Decode {
        /// ROS 2 name of the type asked for.
        type_name: &'static str,
        /// The deserializer's error.
        source: cdr_encoding::Error,
    },
    /// The serializer refused the message.
    #[error("{type_name}: CDR encoding failed: {source}")]
    Encode {
        /// ROS 2 name of the message's type.
        type_name: &'static str,
        /// The serializer's error.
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
