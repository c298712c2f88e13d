//! The four charts of a scoring report, each one PNG file.

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::colour::error_colour;
use crate::error::PlotError;
use crate::font::{FAMILY, ensure_font};

/// Width of every chart in pixels; heights follow the content.
const WIDTH: u32 = 1100;

/// Colours of the series of one chart, in order (Okabe–Ito, readable by colour-blind readers).
const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
    RGBColor(240, 228, 66),
];

/// The colour of series `k`.
fn series_colour(k: usize) -> RGBColor {
    PALETTE[k % PALETTE.len()]
}

/// The field's lines, drawn under the trajectories (in the `field` frame: origin at the centre,
/// x along the length).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldLines {
    /// Along x, metres.
    pub length_m: f64,
    /// Along y, metres.
    pub width_m: f64,
}

impl std::str::FromStr for FieldLines {
    type Err = String;

    /// `LENGTHxWIDTH` in metres, both positive (`9x6`, `5.48x3.94`).
    fn from_str(text: &str) -> Result<Self, String> {
        let bad = || format!("{text:?}: expected LENGTHxWIDTH in metres, e.g. 9x6 or 5.48x3.94");
        let (l, w) = text.split_once(['x', 'X']).ok_or_else(bad)?;
        let (length_m, width_m) = (
            l.trim().parse::<f64>().map_err(|_| bad())?,
            w.trim().parse::<f64>().map_err(|_| bad())?,
        );
        if !(length_m > 0.0 && width_m > 0.0 && length_m.is_finite() && width_m.is_finite()) {
            return Err(bad());
        }
        Ok(Self { length_m, width_m })
    }
}

/// One robot (or object) on the field map: the truth as a line, the estimate as points coloured
/// by their error, and marked points (e.g. poses found mirrored) as crosses.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Track {
    /// Written beside the track's start.
    pub name: String,
    /// Truth x/y in order, metres.
    pub truth_xy: Vec<[f64; 2]>,
    /// Estimate x/y with the error each is coloured by.
    pub estimate_xy_error: Vec<([f64; 2], f64)>,
    /// Drawn as red crosses (left out of the errors, e.g. flips).
    pub marked_xy: Vec<[f64; 2]>,
    /// Single reference points (e.g. hand-measured positions), drawn as black rings.
    pub reference_xy: Vec<[f64; 2]>,
}

/// A named line of (x, y) points, or for [`histogram`] a named set of values (y unused).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// In the legend.
    pub name: String,
    /// (x, y); NaN or infinite points are skipped.
    pub points: Vec<[f64; 2]>,
}

/// One bar of [`bars`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Bar {
    /// Under the bar.
    pub label: String,
    /// Its height.
    pub value: f64,
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Draws into a white RGB buffer of `width` x `height` with `draw`, then writes it as PNG.
fn render_png(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&Area<'_>) -> Result<(), String>,
) -> Result<(), PlotError> {
    ensure_font()?;
    let draw_err = |why: String| PlotError::Draw {
        path: path.to_path_buf(),
        why,
    };
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        draw(&root).map_err(draw_err)?;
        root.present().map_err(|e| draw_err(e.to_string()))?;
    }
    image::save_buffer_with_format(
        path,
        &buf,
        width,
        height,
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .map_err(|source| PlotError::Encode {
        path: path.to_path_buf(),
        source,
    })
}

/// plotters' errors as text (their type carries the backend's lifetime).
fn msg<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// `[lo, hi]` of finite values widened by `pad` on each side; None when there are none.
fn bounds(values: impl Iterator<Item = f64>, pad: f64) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    let span = (hi - lo).max(1e-9);
    Some((lo - pad * span, hi + pad * span))
}

/// The value below which `q` of the finite values lie (nearest rank); None when there are none.
fn quantile(values: impl Iterator<Item = f64>, q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.filter(|v| v.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let k = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    Some(v[k])
}

/// Trajectories over the field: truth lines, estimate points coloured by error (scale 0 to the
/// 95th percentile, drawn on the right), marked points as crosses. Equal scale in x and y.
pub fn field_map(
    path: &Path,
    title: &str,
    field: Option<FieldLines>,
    tracks: &[Track],
    error_label: &str,
) -> Result<(), PlotError> {
    let xs = tracks.iter().flat_map(|t| {
        t.truth_xy
            .iter()
            .chain(t.estimate_xy_error.iter().map(|(p, _)| p))
            .chain(&t.marked_xy)
            .chain(&t.reference_xy)
            .map(|p| p[0])
    });
    let ys = tracks.iter().flat_map(|t| {
        t.truth_xy
            .iter()
            .chain(t.estimate_xy_error.iter().map(|(p, _)| p))
            .chain(&t.marked_xy)
            .chain(&t.reference_xy)
            .map(|p| p[1])
    });
    let field_x = field.map(|f| f.length_m / 2.0 + 0.3);
    let field_y = field.map(|f| f.width_m / 2.0 + 0.3);
    let (Some(bx), Some(by)) = (
        bounds(xs.chain(field_x).chain(field_x.map(|v| -v)), 0.03),
        bounds(ys.chain(field_y).chain(field_y.map(|v| -v)), 0.03),
    ) else {
        return Err(PlotError::Empty {
            path: path.to_path_buf(),
            what: "no point and no field".into(),
        });
    };
    let max_error = quantile(
        tracks
            .iter()
            .flat_map(|t| t.estimate_xy_error.iter().map(|(_, e)| *e)),
        0.95,
    )
    .unwrap_or(0.0);
    let (bar_w, label_w, label_h, top) = (110u32, 60u32, 45u32, 50u32);
    let plot_w = WIDTH - bar_w - label_w - 20;
    let plot_h = ((by.1 - by.0) / (bx.1 - bx.0) * f64::from(plot_w)).round() as u32;
    let height = (plot_h + label_h + top + 10).clamp(300, 2400);
    render_png(path, (WIDTH, height), |root| {
        root.fill(&WHITE).map_err(msg)?;
        let (main, scale) = root.split_horizontally(WIDTH - bar_w);
        let mut chart = ChartBuilder::on(&main)
            .caption(title, (FAMILY, 22))
            .margin(10)
            .x_label_area_size(label_h)
            .y_label_area_size(label_w)
            .build_cartesian_2d(bx.0..bx.1, by.0..by.1)
            .map_err(msg)?;
        chart
            .configure_mesh()
            .label_style((FAMILY, 15))
            .axis_desc_style((FAMILY, 16))
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc("x (m)")
            .y_desc("y (m)")
            .draw()
            .map_err(msg)?;
        if let Some(f) = field {
            draw_field(&mut chart, f)?;
        }
        for t in tracks {
            chart
                .draw_series(LineSeries::new(
                    t.truth_xy.iter().map(|p| (p[0], p[1])),
                    RGBColor(150, 150, 150).stroke_width(2),
                ))
                .map_err(msg)?;
            chart
                .draw_series(t.estimate_xy_error.iter().map(|(p, e)| {
                    Circle::new((p[0], p[1]), 3, error_colour(*e, max_error).filled())
                }))
                .map_err(msg)?;
            chart
                .draw_series(
                    t.marked_xy
                        .iter()
                        .map(|p| Cross::new((p[0], p[1]), 5, RED.stroke_width(2))),
                )
                .map_err(msg)?;
            chart
                .draw_series(
                    t.reference_xy
                        .iter()
                        .map(|p| Circle::new((p[0], p[1]), 6, BLACK.stroke_width(2))),
                )
                .map_err(msg)?;
            if let Some(p) = t
                .truth_xy
                .first()
                .or(t.reference_xy.first())
                .or(t.estimate_xy_error.first().map(|(p, _)| p))
            {
                chart
                    .draw_series(std::iter::once(Text::new(
                        t.name.clone(),
                        (p[0], p[1]),
                        (FAMILY, 16).into_font().color(&BLACK),
                    )))
                    .map_err(msg)?;
            }
        }
        draw_scale(&scale, max_error, error_label, top, label_h)
    })
}

/// Outline, centre line and centre circle (1.5 m across on a 6 m wide field, scaled with it).
fn draw_field<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    f: FieldLines,
) -> Result<(), String> {
    let (hx, hy) = (f.length_m / 2.0, f.width_m / 2.0);
    let line = RGBColor(60, 140, 60).stroke_width(2);
    let outline = vec![(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy)];
    chart
        .draw_series(LineSeries::new(outline, line))
        .map_err(msg)?;
    chart
        .draw_series(LineSeries::new(vec![(0.0, -hy), (0.0, hy)], line))
        .map_err(msg)?;
    let r = 0.125 * f.width_m;
    let circle = (0..=72).map(|k| {
        let a = f64::from(k) * std::f64::consts::TAU / 72.0;
        (r * a.cos(), r * a.sin())
    });
    chart
        .draw_series(LineSeries::new(circle, line))
        .map_err(msg)?;
    Ok(())
}

/// The colour scale beside the field map: 0 at the bottom, `max` at the top.
fn draw_scale(area: &Area<'_>, max: f64, label: &str, top: u32, bottom: u32) -> Result<(), String> {
    let max = if max > 0.0 { max } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin_top(top)
        .margin_bottom(bottom)
        .margin_right(10)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, 0.0..max)
        .map_err(msg)?;
    chart
        .configure_mesh()
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 16))
        .disable_x_mesh()
        .disable_y_mesh()
        .x_labels(0)
        .y_desc(label)
        .draw()
        .map_err(msg)?;
    let steps = 64;
    chart
        .draw_series((0..steps).map(|k| {
            let (a, b) = (
                max * f64::from(k) / f64::from(steps),
                max * f64::from(k + 1) / f64::from(steps),
            );
            Rectangle::new([(0.0, a), (1.0, b)], error_colour(a, max).filled())
        }))
        .map_err(msg)?;
    Ok(())
}

/// Lines over a shared x axis (e.g. error over time), one colour per series, with a legend; a
/// non-finite point breaks its line (a gap in time stays a gap).
pub fn lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), PlotError> {
    // Each series as its runs of finite points: a non-finite point breaks the line.
    let runs = |s: &Series| -> Vec<Vec<(f64, f64)>> {
        s.points
            .split(|p| !(p[0].is_finite() && p[1].is_finite()))
            .filter(|run| !run.is_empty())
            .map(|run| run.iter().map(|p| (p[0], p[1])).collect())
            .collect()
    };
    let all: Vec<Vec<Vec<(f64, f64)>>> = series.iter().map(runs).collect();
    let points = || all.iter().flatten().flatten();
    let (Some(bx), Some(by)) = (
        bounds(points().map(|p| p.0), 0.02),
        bounds(points().map(|p| p.1).chain([0.0]), 0.05),
    ) else {
        return Err(PlotError::Empty {
            path: path.to_path_buf(),
            what: "no finite point".into(),
        });
    };
    render_png(path, (WIDTH, 450), |root| {
        root.fill(&WHITE).map_err(msg)?;
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FAMILY, 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(bx.0..bx.1, by.0.max(0.0)..by.1)
            .map_err(msg)?;
        chart
            .configure_mesh()
            .label_style((FAMILY, 15))
            .axis_desc_style((FAMILY, 16))
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()
            .map_err(msg)?;
        for (k, (s, runs)) in series.iter().zip(&all).enumerate() {
            let c = series_colour(k);
            for (r, run) in runs.iter().enumerate() {
                let drawn = chart
                    .draw_series(LineSeries::new(run.iter().copied(), c.stroke_width(2)))
                    .map_err(msg)?;
                if r == 0 {
                    drawn
                        .label(s.name.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
                }
            }
        }
        if series.len() > 1 || series.iter().any(|s| !s.name.is_empty()) {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FAMILY, 15))
                .draw()
                .map_err(msg)?;
        }
        Ok(())
    })
}

/// Histogram of each series' values (x of its points), `bins` bins from 0 (or the least value,
/// when negative) to the 99th percentile, larger values counted in the last bin (so one outlier
/// does not squash the rest); series overlaid, half transparent.
pub fn histogram(
    path: &Path,
    title: &str,
    x_label: &str,
    series: &[Series],
    bins: usize,
) -> Result<(), PlotError> {
    let values = || {
        series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p[0]))
            .filter(|v| v.is_finite())
    };
    let (Some(lo), Some(hi)) = (values().reduce(f64::min), quantile(values(), 0.99)) else {
        return Err(PlotError::Empty {
            path: path.to_path_buf(),
            what: "no finite value".into(),
        });
    };
    let lo = lo.min(0.0);
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let bins = bins.max(1);
    let width = (hi - lo) / bins as f64;
    let counts: Vec<Vec<usize>> = series
        .iter()
        .map(|s| {
            let mut c = vec![0usize; bins];
            for v in s.points.iter().map(|p| p[0]).filter(|v| v.is_finite()) {
                let k = (((v - lo) / width).floor().max(0.0) as usize).min(bins - 1);
                c[k] += 1;
            }
            c
        })
        .collect();
    let top = counts.iter().flatten().copied().max().unwrap_or(0).max(1) as f64 * 1.08;
    render_png(path, (WIDTH, 450), |root| {
        root.fill(&WHITE).map_err(msg)?;
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FAMILY, 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(lo..hi, 0.0..top)
            .map_err(msg)?;
        chart
            .configure_mesh()
            .label_style((FAMILY, 15))
            .axis_desc_style((FAMILY, 16))
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc(x_label)
            .y_desc("count")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(msg)?;
        for (k, (s, c)) in series.iter().zip(&counts).enumerate() {
            let colour = series_colour(k);
            chart
                .draw_series(c.iter().enumerate().map(|(b, &n)| {
                    let x0 = lo + b as f64 * width;
                    Rectangle::new(
                        [(x0, 0.0), (x0 + width, n as f64)],
                        colour.mix(0.55).filled(),
                    )
                }))
                .map_err(msg)?
                .label(s.name.clone())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 16, y + 5)], colour.filled())
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 15))
            .draw()
            .map_err(msg)?;
        Ok(())
    })
}

/// One bar per entry (e.g. each robot's RMSE), its value written above it.
pub fn bars(path: &Path, title: &str, y_label: &str, entries: &[Bar]) -> Result<(), PlotError> {
    let finite: Vec<&Bar> = entries.iter().filter(|b| b.value.is_finite()).collect();
    if finite.is_empty() {
        return Err(PlotError::Empty {
            path: path.to_path_buf(),
            what: "no finite bar".into(),
        });
    }
    let top = finite.iter().map(|b| b.value).fold(0.0, f64::max);
    let top = if top > 0.0 { top * 1.15 } else { 1.0 };
    let n = finite.len();
    render_png(path, (WIDTH, 450), |root| {
        root.fill(&WHITE).map_err(msg)?;
        // Names are drawn inside the plot, under the zero line, one per bar (an f64 axis's
        // own labels fall where plotters' tick algorithm puts them, not under the bars).
        let floor = -0.1 * top;
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FAMILY, 22))
            .margin(12)
            .x_label_area_size(10)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..n as f64, floor..top)
            .map_err(msg)?;
        chart
            .configure_mesh()
            .label_style((FAMILY, 15))
            .axis_desc_style((FAMILY, 16))
            .disable_x_mesh()
            .x_labels(0)
            .light_line_style(RGBColor(235, 235, 235))
            .y_desc(y_label)
            .y_label_formatter(&|v| {
                if *v < 0.0 {
                    String::new()
                } else {
                    format!("{v}")
                }
            })
            .draw()
            .map_err(msg)?;
        chart
            .draw_series(finite.iter().enumerate().map(|(k, b)| {
                let x = k as f64;
                Rectangle::new(
                    [(x + 0.1, 0.0), (x + 0.9, b.value)],
                    series_colour(k).filled(),
                )
            }))
            .map_err(msg)?;
        let centred = |vpos| {
            (FAMILY, 15)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, vpos))
        };
        chart
            .draw_series(finite.iter().enumerate().flat_map(|(k, b)| {
                let x = k as f64 + 0.5;
                [
                    Text::new(
                        format!("{:.4}", b.value),
                        (x, b.value + 0.01 * top),
                        centred(VPos::Bottom),
                    ),
                    Text::new(b.label.clone(), (x, 0.3 * floor), centred(VPos::Top)),
                ]
            }))
            .map_err(msg)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether the PNG at `path` decodes to `w` pixels wide and holds `colour` somewhere.
    fn holds_colour(path: &Path, w: u32, colour: RGBColor) -> bool {
        let img = image::open(path).unwrap().to_rgb8();
        assert_eq!(img.width(), w);
        img.pixels().any(|p| p.0 == [colour.0, colour.1, colour.2])
    }

    #[test]
    fn field_map_draws_field_and_points() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("map.png");
        let track = Track {
            name: "robot_1".into(),
            truth_xy: vec![[0.0, 0.0], [1.0, 0.5]],
            estimate_xy_error: vec![([0.0, 0.02], 0.0), ([1.0, 0.52], 1.0)],
            marked_xy: vec![[-1.0, -0.5]],
            reference_xy: vec![[2.0, 1.0]],
        };
        let field = FieldLines {
            length_m: 5.48,
            width_m: 3.94,
        };
        field_map(&path, "trajectories", Some(field), &[track], "error (m)").unwrap();
        // The field green, the scale's both ends, the flip's red.
        assert!(holds_colour(&path, WIDTH, RGBColor(60, 140, 60)));
        assert!(holds_colour(&path, WIDTH, error_colour(0.0, 1.0)));
        assert!(holds_colour(&path, WIDTH, RED));
    }

    #[test]
    fn lines_histogram_bars_write_pngs() {
        let dir = tempfile::tempdir().unwrap();
        let s = Series {
            name: "robot_1".into(),
            points: (0..50)
                .map(|k| [f64::from(k) * 0.1, (f64::from(k) * 0.3).sin().abs()])
                .collect(),
        };
        lines(
            &dir.path().join("l.png"),
            "t",
            "s",
            "m",
            std::slice::from_ref(&s),
        )
        .unwrap();
        assert!(holds_colour(&dir.path().join("l.png"), WIDTH, PALETTE[0]));
        histogram(
            &dir.path().join("h.png"),
            "t",
            "m",
            std::slice::from_ref(&s),
            20,
        )
        .unwrap();
        let b = [
            Bar {
                label: "robot_1".into(),
                value: 0.012,
            },
            Bar {
                label: "robot_2".into(),
                value: 0.02,
            },
        ];
        bars(&dir.path().join("b.png"), "t", "m", &b).unwrap();
        assert!(holds_colour(&dir.path().join("b.png"), WIDTH, PALETTE[1]));
    }

    #[test]
    fn empty_input_is_an_error_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.png");
        let e = lines(&path, "t", "x", "y", &[Series::default()]).unwrap_err();
        assert!(e.to_string().contains("empty.png"), "{e}");
        let e = bars(&path, "t", "y", &[]).unwrap_err();
        assert!(e.to_string().contains("nothing to draw"), "{e}");
        let e = field_map(&path, "t", None, &[], "m").unwrap_err();
        assert!(e.to_string().contains("empty.png"), "{e}");
        assert!(!path.exists());
    }

    #[test]
    fn field_sizes_parse() {
        let f: FieldLines = "5.48x3.94".parse().unwrap();
        assert_eq!((f.length_m, f.width_m), (5.48, 3.94));
        assert!("9X6".parse::<FieldLines>().is_ok());
        for bad in ["9", "9x", "x6", "-9x6", "9x0", "nanx6", "9x6x2"] {
            let e = bad.parse::<FieldLines>().unwrap_err();
            assert!(e.contains(bad), "{bad}: {e}");
        }
    }

    #[test]
    fn quantile_and_bounds() {
        assert_eq!(
            quantile([3.0, 1.0, 2.0, f64::NAN].into_iter(), 0.5),
            Some(2.0)
        );
        assert_eq!(quantile(std::iter::empty(), 0.5), None);
        assert_eq!(bounds([1.0, 3.0].into_iter(), 0.5), Some((0.0, 4.0)));
    }
}
