//! What stops a chart or the page from being written.

use std::path::PathBuf;

/// A chart or page that could not be written, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No TrueType font to draw text with.
    #[error(
        "no font for the chart text: none of {tried} could be read (install Debian's fonts-dejavu-core, or set SKYTRACK_FONT to a .ttf file)"
    )]
    NoFont {
        /// The paths looked at, joined.
        tried: String,
    },
    /// The font file exists but is not a font ab_glyph reads.
    #[error("{path}: not a TrueType/OpenType font")]
    BadFont {
        /// The font file.
        path: PathBuf,
    },
    /// plotters failed while drawing.
    #[error("{path}: cannot draw the chart: {why}")]
    Draw {
        /// The chart being drawn.
        path: PathBuf,
        /// plotters' message.
        why: String,
    },
    /// The PNG could not be encoded or written.
    #[error("{path}: cannot write the chart: {source}")]
    Encode {
        /// The PNG file.
        path: PathBuf,
        /// The encoder's error.
        source: image::ImageError,
    },
    /// The HTML page could not be written.
    #[error("{path}: cannot write the page: {source}")]
    Write {
        /// The HTML file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Nothing to draw (every series empty or not finite).
    #[error("{path}: nothing to draw: {what}")]
    Empty {
        /// The chart that would be empty.
        path: PathBuf,
        /// What was missing.
        what: String,
    },
}
