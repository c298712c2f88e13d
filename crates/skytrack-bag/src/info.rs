use std::fmt;
use std::path::PathBuf;

use crate::{Damage, TopicInfo};

/// What `skytrack bag info` prints, laid out like `ros2 bag info`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagInfo {
    /// The path the bag was opened with (directory or `.mcap` file).
    pub path: PathBuf,
    /// Each `.mcap` file and its size in bytes.
    pub files: Vec<(PathBuf, u64)>,
    /// Log time of the first and last message, nanoseconds since the epoch (0 when empty).
    pub start: u64,
    /// See `start`.
    pub end: u64,
    /// Messages over all files, including those recovered from a damaged file.
    pub message_count: u64,
    /// Per topic, sorted by name.
    pub topics: Vec<TopicInfo>,
    /// What [`crate::BagReader::damage`] lists; empty for an intact bag.
    pub damage: Vec<Damage>,
}

impl BagInfo {
    /// `end - start`, ns (0 for an empty bag).
    pub fn duration_ns(&self) -> u64 {
        self.end.saturating_sub(self.start)
    }
}

fn human_size(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", UNITS[unit])
    }
}

/// `Mon DD YYYY HH:MM:SS.nnnnnnnnn (secs.nanos)` in UTC, as ros2 bag info shows it (which uses
/// local time; UTC keeps output reproducible).
fn stamp(ns: u64) -> String {
    const MONTHS: [&str; 12] = [
        "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
    ];
    let secs = ns / 1_000_000_000;
    let nanos = ns % 1_000_000_000;
    let days = (secs / 86_400) as i64;
    let tod = secs % 86_400;
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{} {:>2} {year} {:02}:{:02}:{:02}.{nanos:09} ({secs}.{nanos:09})",
        MONTHS[(month - 1) as usize],
        day,
        tod / 3600,
        tod / 60 % 60,
        tod % 60
    )
}

impl fmt::Display for BagInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let pad = " ".repeat(19);
        for (i, (p, _)) in self.files.iter().enumerate() {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            if i == 0 {
                writeln!(f, "Files:             {name}")?
            } else {
                writeln!(f, "{pad}{name}")?
            }
        }
        writeln!(
            f,
            "Bag size:          {}",
            human_size(self.files.iter().map(|(_, s)| s).sum())
        )?;
        writeln!(f, "Storage id:        mcap")?;
        let d = self.duration_ns();
        writeln!(
            f,
            "Duration:          {}.{:09}s",
            d / 1_000_000_000,
            d % 1_000_000_000
        )?;
        writeln!(f, "Start:             {}", stamp(self.start))?;
        writeln!(f, "End:               {}", stamp(self.end))?;
        writeln!(f, "Messages:          {}", self.message_count)?;
        let width = self.topics.iter().map(|t| t.name.len()).max().unwrap_or(0);
        let type_width = self
            .topics
            .iter()
            .map(|t| t.type_name.len())
            .max()
            .unwrap_or(0);
        for (i, t) in self.topics.iter().enumerate() {
            let lead = if i == 0 { "Topic information: " } else { &pad };
            writeln!(
                f,
                "{lead}Topic: {:<width$} | Type: {:<type_width$} | Count: {} | Serialization Format: {}",
                t.name, t.type_name, t.message_count, t.serialization_format
            )?;
        }
        if self.topics.is_empty() {
            writeln!(f, "Topic information: ")?;
        }
        for d in &self.damage {
            writeln!(f, "Damage:            {d}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_civil_utc() {
        assert_eq!(stamp(0), "Jan  1 1970 00:00:00.000000000 (0.000000000)");
        // 2024-02-29T12:34:56.5Z, a leap day.
        assert_eq!(
            stamp(1_709_210_096_500_000_000),
            "Feb 29 2024 12:34:56.500000000 (1709210096.500000000)"
        );
        assert_eq!(human_size(1536), "1.5 KiB");
        assert_eq!(human_size(10), "10 B");
    }
}
