//! Tag families and their exact bitmaps, read from the C library's own tables so that a rendered
//! tag and a detected tag can never disagree about a bit.

use std::ptr::NonNull;

use apriltag_sys as sys;

use crate::TagError;

pub use skytrack_config::TagFamily;

/// What only the C library's family tables know: the tag's bitmap.
pub trait FamilyBitmap {
    /// The tag image as the C library's `apriltag_to_image` draws it.
    fn bitmap(&self, id: u32) -> Result<TagBitmap, TagError>;
}

impl FamilyBitmap for TagFamily {
    fn bitmap(&self, id: u32) -> Result<TagBitmap, TagError> {
        let handle = FamilyHandle::new(*self)?;
        let count = handle.raw().ncodes;
        if id >= count {
            return Err(TagError::IdOutOfRange {
                family: self.name(),
                id,
                count,
            });
        }
        // SAFETY: the family is live and id < ncodes, the two preconditions the C code asserts.
        let img = unsafe { sys::apriltag_to_image(handle.as_ptr(), id) };
        let img = NonNull::new(img).ok_or(TagError::NullFromC {
            call: "apriltag_to_image",
        })?;
        let result = {
            // SAFETY: non-null image just created by the library; freed right below.
            let im = unsafe { img.as_ref() };
            let (w, h, stride) = (im.width as usize, im.height as usize, im.stride as usize);
            let mut cells = Vec::with_capacity(w * h);
            for row in 0..h {
                // SAFETY: image_u8_create allocates height * stride bytes with width <= stride.
                let line = unsafe { std::slice::from_raw_parts(im.buf.add(row * stride), w) };
                cells.extend_from_slice(line);
            }
            let raw = handle.raw();
            TagBitmap {
                total_width: u32::try_from(raw.total_width).unwrap_or(0),
                width_at_border: u32::try_from(raw.width_at_border).unwrap_or(0),
                reversed_border: raw.reversed_border,
                cells,
            }
        };
        // SAFETY: created by apriltag_to_image, not used after this.
        unsafe { sys::image_u8_destroy(img.as_ptr()) };
        Ok(result)
    }
}

/// `apriltag_to_image` of the C library: `total_width` x `total_width` cells, row 0 at the top,
/// 0 = black, 255 = white. The black border square is the centred `width_at_border` cells.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TagBitmap {
    /// Cells along each side, the outer white margin included.
    pub total_width: u32,
    /// Cells along the black border square's edge; the tag's configured size spans these.
    pub width_at_border: u32,
    /// The C library's `reversed_border`: the border edge the detector looks for has the light
    /// side inside (false for tag16h5, tag25h9 and tag36h11).
    pub reversed_border: bool,
    /// `total_width` x `total_width` cells, row by row from the top.
    pub cells: Vec<u8>,
}

impl TagBitmap {
    /// The cell at column `x`, row `y` (row 0 at the top); `None` outside the bitmap.
    pub fn cell(&self, x: u32, y: u32) -> Option<u8> {
        if x >= self.total_width || y >= self.total_width {
            return None;
        }
        self.cells
            .get(y as usize * self.total_width as usize + x as usize)
            .copied()
    }

    /// Index of the first cell of the border square along each axis.
    pub fn border_start(&self) -> u32 {
        (self.total_width - self.width_at_border.min(self.total_width)) / 2
    }
}

/// An owned C family object. Each detector needs its own: adding a family to a detector
/// stores that detector's decode table inside the family.
pub(crate) struct FamilyHandle {
    family: TagFamily,
    ptr: NonNull<sys::apriltag_family_t>,
}

impl FamilyHandle {
    pub(crate) fn new(family: TagFamily) -> Result<Self, TagError> {
        // SAFETY: the create functions take no input and return a fresh heap object or null.
        let ptr = unsafe {
            match family {
                TagFamily::Tag16h5 => sys::tag16h5_create(),
                TagFamily::Tag25h9 => sys::tag25h9_create(),
                TagFamily::Tag36h11 => sys::tag36h11_create(),
                TagFamily::TagCircle21h7 => sys::tagCircle21h7_create(),
                TagFamily::TagCircle49h12 => sys::tagCircle49h12_create(),
                TagFamily::TagStandard41h12 => sys::tagStandard41h12_create(),
                TagFamily::TagStandard52h13 => sys::tagStandard52h13_create(),
                TagFamily::TagCustom48h12 => sys::tagCustom48h12_create(),
            }
        };
        let ptr = NonNull::new(ptr).ok_or(TagError::NullFromC {
            call: "tag family create",
        })?;
        Ok(Self { family, ptr })
    }

    pub(crate) fn as_ptr(&self) -> *mut sys::apriltag_family_t {
        self.ptr.as_ptr()
    }

    pub(crate) fn raw(&self) -> &sys::apriltag_family {
        // SAFETY: owned, non-null, alive until drop.
        unsafe { self.ptr.as_ref() }
    }
}

impl Drop for FamilyHandle {
    fn drop(&mut self) {
        let p = self.ptr.as_ptr();
        // SAFETY: created by the matching create function; the detector that used it (if any)
        // is destroyed before this handle (field order in `TagDetector`).
        unsafe {
            match self.family {
                TagFamily::Tag16h5 => sys::tag16h5_destroy(p),
                TagFamily::Tag25h9 => sys::tag25h9_destroy(p),
                TagFamily::Tag36h11 => sys::tag36h11_destroy(p),
                TagFamily::TagCircle21h7 => sys::tagCircle21h7_destroy(p),
                TagFamily::TagCircle49h12 => sys::tagCircle49h12_destroy(p),
                TagFamily::TagStandard41h12 => sys::tagStandard41h12_destroy(p),
                TagFamily::TagStandard52h13 => sys::tagStandard52h13_destroy(p),
                TagFamily::TagCustom48h12 => sys::tagCustom48h12_destroy(p),
            }
        }
    }
}

// SAFETY: the family object is only read after creation, except by the detector owning it.
unsafe impl Send for FamilyHandle {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_configs_family_table_is_the_librarys() {
        for f in TagFamily::ALL {
            let handle = FamilyHandle::new(f).unwrap();
            let raw = handle.raw();
            assert_eq!(f.code_count(), raw.ncodes, "{f} ncodes");
            assert_eq!(f.min_hamming(), raw.h, "{f} h");
            assert_eq!(
                f.width_at_border() as i32,
                raw.width_at_border,
                "{f} width_at_border"
            );
        }
    }

    #[test]
    fn code_counts_match_the_library() {
        assert_eq!(TagFamily::Tag16h5.code_count(), 30);
        assert_eq!(TagFamily::Tag25h9.code_count(), 35);
        assert_eq!(TagFamily::Tag36h11.code_count(), 587);
        assert_eq!(TagFamily::TagCircle21h7.code_count(), 38);
        assert_eq!(TagFamily::TagStandard41h12.code_count(), 2115);
        assert_eq!(TagFamily::Tag36h11.min_hamming(), 11);
    }

    #[test]
    fn bitmap_has_black_border_and_white_margin() {
        for f in [TagFamily::Tag16h5, TagFamily::Tag25h9, TagFamily::Tag36h11] {
            let b = f.bitmap(0).unwrap();
            assert_eq!(b.total_width, b.width_at_border + 2, "{f}");
            assert!(!b.reversed_border);
            assert_eq!(b.cells.len(), (b.total_width * b.total_width) as usize);
            let n = b.total_width;
            for i in 0..n {
                for (x, y) in [(i, 0), (0, i), (i, n - 1), (n - 1, i)] {
                    assert_eq!(b.cell(x, y), Some(255), "{f} margin at {x},{y}");
                }
                if (1..n - 1).contains(&i) {
                    for (x, y) in [(i, 1), (1, i), (i, n - 2), (n - 2, i)] {
                        assert_eq!(b.cell(x, y), Some(0), "{f} border at {x},{y}");
                    }
                }
            }
        }
    }

    #[test]
    fn out_of_range_id_is_an_error_not_a_c_assert() {
        let err = TagFamily::Tag16h5.bitmap(30).unwrap_err().to_string();
        assert!(err.contains("30") && err.contains("tag16h5"), "{err}");
    }

    #[test]
    fn distinct_ids_give_distinct_bitmaps() {
        let a = TagFamily::Tag25h9.bitmap(3).unwrap();
        let b = TagFamily::Tag25h9.bitmap(4).unwrap();
        assert_ne!(a.cells, b.cells);
    }

    #[test]
    fn family_deserializes_from_its_name() {
        let f: TagFamily = serde_yaml::from_str("tag25h9").unwrap();
        assert_eq!(f, TagFamily::Tag25h9);
        assert!(serde_yaml::from_str::<TagFamily>("tagXYZ").is_err());
    }
}
