//! Summary statistics with evo's definitions (numpy's): population standard deviation, the
//! median as the mean of the two middle values for an even count.

use serde::{Deserialize, Serialize};

/// The statistics `--json` reports for one error array.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Root of the mean squared error, in the errors' unit.
    pub rmse: f64,
    /// Arithmetic mean.
    pub mean: f64,
    /// Middle value; the mean of the two middle ones for an even count.
    pub median: f64,
    /// Population standard deviation (divided by n, as numpy's default).
    pub std: f64,
    /// Smallest error.
    pub min: f64,
    /// Largest error.
    pub max: f64,
    /// Sum of squared errors (unit squared).
    pub sse: f64,
    /// Number of errors (at least 1).
    pub n: usize,
}

impl Stats {
    /// `None` for an empty array.
    pub fn of(errors: &[f64]) -> Option<Self> {
        let n = errors.len();
        if n == 0 {
            return None;
        }
        let nf = n as f64;
        let sse: f64 = errors.iter().map(|e| e * e).sum();
        let mean = errors.iter().sum::<f64>() / nf;
        let var = errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / nf;
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
        };
        Some(Self {
            rmse: (sse / nf).sqrt(),
            mean,
            median,
            std: var.sqrt(),
            min: sorted[0],
            max: sorted[n - 1],
            sse,
            n,
        })
    }

    /// One statistic by its JSON name (`--fail-if`).
    pub fn get(&self, name: &str) -> Option<f64> {
        Some(match name {
            "rmse" => self.rmse,
            "mean" => self.mean,
            "median" => self.median,
            "std" => self.std,
            "min" => self.min,
            "max" => self.max,
            "sse" => self.sse,
            "n" => self.n as f64,
            _ => return None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numpy_conventions() {
        let s = Stats::of(&[1.0, 2.0, 3.0, 10.0]).unwrap();
        assert_eq!(s.median, 2.5);
        assert_eq!(s.mean, 4.0);
        assert!((s.std - ((9.0f64 + 4.0 + 1.0 + 36.0) / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(s.sse, 114.0);
        assert_eq!((s.min, s.max, s.n), (1.0, 10.0, 4));
        assert_eq!(Stats::of(&[3.0, 1.0, 2.0]).unwrap().median, 2.0);
        assert!(Stats::of(&[]).is_none());
    }
}
