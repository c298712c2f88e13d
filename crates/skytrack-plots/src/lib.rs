//! PNG charts and one HTML page for skytrack's scoring reports (`skytrack compare --report`,
//! `skytrack eval --report`): trajectories over a drawing of the field coloured by error, error
//! over time, error histograms, bars per robot.
//!
//! Charts are drawn with `plotters` (its bitmap backend into our own buffer, text through
//! `ab_glyph`, so no fontconfig and no second `image` version) and encoded with `image`. The
//! chart functions take plain numbers, not skytrack types, so every scoring crate can use them.
//! The HTML page is written here by hand: a handful of tags, escaped, no template engine needed.

#![warn(missing_docs)]

mod chart;
mod colour;
mod error;
mod font;
mod html;

pub use chart::{Bar, FieldLines, Series, Track, bars, field_map, histogram, lines};
pub use colour::error_colour;
pub use error::PlotError;
pub use font::ensure_font;
pub use html::{Page, ReportDir, Section, Table, escape};
