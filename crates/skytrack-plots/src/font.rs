//! The one font chart text is drawn with, read once from the system.
//!
//! ab_glyph needs the font's bytes for the life of the program; a system font keeps a 700 kB
//! file out of the repository and the binary. Debian's fonts-dejavu-core (which `scripts/setup.sh`
//! installs) is on nearly every Linux desktop; `SKYTRACK_FONT` names another.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::style::{FontStyle, register_font};

use crate::error::PlotError;

/// Where common distributions keep a plain sans-serif face, tried in order after `SKYTRACK_FONT`.
const SYSTEM_FONTS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

/// The family every chart asks for.
pub(crate) const FAMILY: &str = "sans-serif";

/// Registers the font for [`FAMILY`] once; later calls return the first call's outcome.
pub fn ensure_font() -> Result<(), PlotError> {
    static RESULT: OnceLock<Result<(), LoadError>> = OnceLock::new();
    let outcome = RESULT.get_or_init(|| {
        let mut candidates: Vec<PathBuf> = Vec::new();
        if let Some(p) = std::env::var_os("SKYTRACK_FONT") {
            candidates.push(PathBuf::from(p));
        }
        candidates.extend(SYSTEM_FONTS.iter().map(PathBuf::from));
        load_first(&candidates)
    });
    match outcome {
        Ok(()) => Ok(()),
        Err(LoadError::Bad(path)) => Err(PlotError::BadFont { path: path.clone() }),
        Err(LoadError::None(tried)) => Err(PlotError::NoFont {
            tried: tried.clone(),
        }),
    }
}

/// The first call's failure, kept for later calls (PlotError holds no Clone sources).
#[derive(Debug)]
enum LoadError {
    /// A file was read but is not a font.
    Bad(PathBuf),
    /// No candidate could be read: the paths tried.
    None(String),
}

fn load_first(candidates: &[PathBuf]) -> Result<(), LoadError> {
    for path in candidates {
        if let Ok(bytes) = std::fs::read(path) {
            return register(path, bytes);
        }
    }
    Err(LoadError::None(
        candidates
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
    ))
}

fn register(path: &Path, bytes: Vec<u8>) -> Result<(), LoadError> {
    // ab_glyph borrows the bytes for 'static: leaked once per process, by the OnceLock above.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    register_font(FAMILY, FontStyle::Normal, bytes).map_err(|_| LoadError::Bad(path.into()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_that_is_not_a_font_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("not_a_font.ttf");
        std::fs::write(&path, b"hello").unwrap();
        let e = load_first(std::slice::from_ref(&path)).unwrap_err();
        assert!(matches!(&e, LoadError::Bad(p) if p == &path), "{e:?}");
    }

    #[test]
    fn no_font_lists_the_paths_tried() {
        let e = load_first(&[PathBuf::from("/nonexistent/a.ttf")]).unwrap_err();
        assert!(
            matches!(&e, LoadError::None(t) if t.contains("/nonexistent/a.ttf")),
            "{e:?}"
        );
    }
}
