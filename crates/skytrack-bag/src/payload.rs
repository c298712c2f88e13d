//! A message's bytes, shared with the chunk they were decoded into when that saves a copy.

use std::ops::{Deref, Range};
use std::sync::Arc;

/// A message at least this fraction of its chunk's records (1/`SHARE_DIVISOR`) shares the
/// chunk's buffer instead of getting a copy: a held message then keeps alive at most
/// `SHARE_DIVISOR` times its own size, while image frames cost no copy, up to 8 in a chunk
/// (the writer's default 4 MiB chunks hold 4–5 VGA bgr8 frames).
pub(crate) const SHARE_DIVISOR: usize = 8;

/// CDR bytes of one message; derefs to `[u8]`.
///
/// Large messages are a range of the decompressed chunk (no copy of a 9 MB frame); small ones
/// own a copy, so that keeping a few small messages (a `/tf` per frame, say) does not keep
/// whole chunks of images in memory. `bytes::Bytes` would do the sharing, but the reader also
/// needs the chunk buffer back once no message holds it (reusing it avoids faulting in fresh
/// pages for every chunk), which `Arc::get_mut` gives directly.
#[derive(Clone)]
pub struct Payload(Repr);

#[derive(Clone)]
enum Repr {
    Owned(Vec<u8>),
    Shared {
        buf: Arc<Vec<u8>>,
        range: Range<usize>,
    },
}

impl Payload {
    /// A range of a shared chunk buffer; `None` when the range lies outside it.
    pub(crate) fn shared(buf: &Arc<Vec<u8>>, range: Range<usize>) -> Option<Self> {
        buf.get(range.clone())?;
        Some(Self(Repr::Shared {
            buf: Arc::clone(buf),
            range,
        }))
    }

    /// The bytes as a `Vec`, copied only when they are shared with other messages.
    pub fn into_vec(self) -> Vec<u8> {
        match self.0 {
            Repr::Owned(v) => v,
            Repr::Shared { buf, range } => match Arc::try_unwrap(buf) {
                Ok(mut v) if range.start == 0 => {
                    v.truncate(range.end);
                    v
                }
                Ok(v) => v.get(range).map(<[u8]>::to_vec).unwrap_or_default(),
                Err(buf) => buf.get(range).map(<[u8]>::to_vec).unwrap_or_default(),
            },
        }
    }

    /// Whether the bytes live in a chunk buffer shared with other messages.
    pub fn is_shared(&self) -> bool {
        matches!(self.0, Repr::Shared { .. })
    }
}

impl Deref for Payload {
    type Target = [u8];

    fn deref(&self) -> &[u8] {
        match &self.0 {
            Repr::Owned(v) => v,
            // `shared` checked the range, and the buffer is never written while shared.
            Repr::Shared { buf, range } => buf.get(range.clone()).unwrap_or(&[]),
        }
    }
}

impl AsRef<[u8]> for Payload {
    fn as_ref(&self) -> &[u8] {
        self
    }
}

impl From<Vec<u8>> for Payload {
    fn from(v: Vec<u8>) -> Self {
        Self(Repr::Owned(v))
    }
}

impl From<&[u8]> for Payload {
    fn from(v: &[u8]) -> Self {
        Self(Repr::Owned(v.to_vec()))
    }
}

impl From<Payload> for Vec<u8> {
    fn from(p: Payload) -> Self {
        p.into_vec()
    }
}

impl Default for Payload {
    fn default() -> Self {
        Self(Repr::Owned(Vec::new()))
    }
}

impl PartialEq for Payload {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl Eq for Payload {}

impl PartialEq<[u8]> for Payload {
    fn eq(&self, other: &[u8]) -> bool {
        **self == *other
    }
}

impl PartialEq<Vec<u8>> for Payload {
    fn eq(&self, other: &Vec<u8>) -> bool {
        **self == **other
    }
}

impl std::fmt::Debug for Payload {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        (**self).fmt(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shared_and_owned_compare_by_bytes() {
        let buf = Arc::new((0u8..10).collect::<Vec<_>>());
        let a = Payload::shared(&buf, 2..5).expect("in range");
        assert!(a.is_shared());
        assert_eq!(&*a, &[2, 3, 4]);
        assert_eq!(a, Payload::from(vec![2, 3, 4]));
        assert_eq!(a, vec![2u8, 3, 4]);
        assert!(Payload::shared(&buf, 8..11).is_none());
        assert_eq!(format!("{a:?}"), "[2, 3, 4]");
    }

    #[test]
    fn into_vec_copies_only_when_shared() {
        let buf = Arc::new((0u8..10).collect::<Vec<_>>());
        let a = Payload::shared(&buf, 0..4).expect("in range");
        let b = Payload::shared(&buf, 6..10).expect("in range");
        assert_eq!(a.into_vec(), vec![0, 1, 2, 3]);
        drop(buf);
        // `b` now holds the last reference: its bytes come out of the buffer itself.
        assert_eq!(b.into_vec(), vec![6, 7, 8, 9]);
        let c = Payload::from(vec![1, 2]);
        let ptr = c.as_ptr();
        let v = c.into_vec();
        assert_eq!(v.as_ptr(), ptr);
    }
}
