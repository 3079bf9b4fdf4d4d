//! Line and bar charts as SVG, drawn with `plotters` (its SVG backend writes text as `<text>`
//! elements, so no fonts are needed to draw and any viewer renders the labels).

use std::ops::Range;
use std::path::Path;

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::{output, BenchError};

/// One line of a line chart: a value per x label (NaN where there is none).
pub(crate) struct Series {
    pub name: String,
    pub values: Vec<f64>,
}

/// One group of a bar chart: a bar per name, and a bound drawn across the group.
pub(crate) struct BarGroup {
    pub label: String,
    pub values: Vec<f64>,
    pub bound: f64,
}

/// The Tableau / matplotlib default colours.
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

fn color(i: usize) -> RGBColor {
    COLORS[i % COLORS.len()]
}

/// A y-axis maximum a little above the largest finite value (1 when there is none).
fn y_max<'a>(values: impl Iterator<Item = &'a f64>) -> f64 {
    let m = values
        .filter(|v| v.is_finite())
        .fold(0.0, |a: f64, &b| a.max(b));
    if m > 0.0 {
        m * 1.08
    } else {
        1.0
    }
}

/// An x axis of `n` categories at positions `0, 1, …, n−1`, from −0.5 to n − 0.5, ticked
/// at each category.
#[derive(Clone)]
struct Categories(usize);

impl Ranged for Categories {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, (lo, hi): (i32, i32)) -> i32 {
        let r = self.range();
        lo + ((v - r.start) / (r.end - r.start) * (hi - lo) as f64).round() as i32
    }

    fn key_points<H: KeyPointHint>(&self, _: H) -> Vec<f64> {
        (0..self.0).map(|i| i as f64).collect()
    }

    fn range(&self) -> Range<f64> {
        -0.5..self.0.max(1) as f64 - 0.5
    }
}

/// The label of category position `x`.
fn label(labels: &[String], x: f64) -> String {
    let i = x.round();
    if i >= 0.0 && (i as usize) < labels.len() && (x - i).abs() < 1e-6 {
        labels[i as usize].clone()
    } else {
        String::new()
    }
}

/// A legend entry: its swatch and name.
enum Swatch {
    Line(RGBColor),
    Bar(RGBColor),
}

/// Chart height above the legend strip, in pixels.
const CHART_H: u32 = 470;
/// Height of one legend row.
const LEGEND_ROW: u32 = 22;

/// Draws `entries` in rows across `area`, starting at its left edge.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    entries: &[(Swatch, &str)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font: TextStyle = ("sans-serif", 14)
        .into_font()
        .into_text_style(area)
        .pos(Pos::new(HPos::Left, VPos::Center));
    let (width, _) = area.dim_in_pixel();
    let (mut x, mut y) = (80i32, (LEGEND_ROW / 2) as i32);
    for (swatch, name) in entries {
        let (tw, _) = area.estimate_text_size(name, &font)?;
        let w = 30 + tw as i32 + 24;
        if x + w > width as i32 && x > 80 {
            x = 80;
            y += LEGEND_ROW as i32;
        }
        match swatch {
            Swatch::Line(c) => {
                area.draw(&PathElement::new([(x, y), (x + 22, y)], c.stroke_width(3)))?
            }
            Swatch::Bar(c) => {
                area.draw(&Rectangle::new([(x, y - 6), (x + 22, y + 6)], c.filled()))?
            }
        }
        area.draw(&Text::new(name.to_string(), (x + 30, y), font.clone()))?;
        x += w;
    }
    Ok(())
}

/// The legend strip's height for `n` entries of about `chars` characters each.
fn legend_height(width: u32, entries: &[&str]) -> u32 {
    let mut rows = 1;
    let mut x = 80;
    for e in entries {
        // The naive font estimate of plotters: about 0.45 em per character at 14 px.
        let w = 30 + (e.chars().count() as u32 * 7) + 24;
        if x + w > width && x > 80 {
            rows += 1;
            x = 80;
        }
        x += w;
    }
    rows * LEGEND_ROW + 8
}

/// Draws `series` over the categories `x_labels` into `path`; NaN values break a line.
pub(crate) fn line_chart(
    path: &Path,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    x_labels: &[String],
    series: &[Series],
) -> Result<(), BenchError> {
    let mut svg = String::new();
    draw_lines(&mut svg, title, (x_desc, y_desc), x_labels, series).map_err(|e| {
        BenchError::Plot {
            path: path.to_path_buf(),
            what: e.to_string(),
        }
    })?;
    output::write_file(path, svg.as_bytes())
}

fn draw_lines(
    svg: &mut String,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    x_labels: &[String],
    series: &[Series],
) -> Result<(), Box<dyn std::error::Error>> {
    let width = 900;
    let names: Vec<&str> = series.iter().map(|s| s.name.as_str()).collect();
    let root = SVGBackend::with_string(svg, (width, CHART_H + legend_height(width, &names)))
        .into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(CHART_H);
    let ymax = y_max(series.iter().flat_map(|s| s.values.iter()));
    let mut chart = ChartBuilder::on(&top)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(Categories(x_labels.len()), 0.0..ymax)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(WHITE)
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|x| label(x_labels, *x))
        .draw()?;
    for (i, s) in series.iter().enumerate() {
        let points: Vec<(f64, f64)> = s
            .values
            .iter()
            .enumerate()
            .map(|(x, &y)| (x as f64, y))
            .collect();
        // One polyline per run of finite values.
        for run in points.split(|p| !p.1.is_finite()) {
            chart.draw_series(LineSeries::new(
                run.iter().copied(),
                color(i).stroke_width(2),
            ))?;
            chart.draw_series(run.iter().map(|&p| Circle::new(p, 4, color(i).filled())))?;
        }
    }
    let entries: Vec<(Swatch, &str)> = names
        .iter()
        .enumerate()
        .map(|(i, n)| (Swatch::Line(color(i)), *n))
        .collect();
    draw_legend(&bottom, &entries)?;
    root.present()?;
    Ok(())
}

/// Draws one bar per name in each group, with the group's bound as a black line across it.
pub(crate) fn bar_chart(
    path: &Path,
    title: &str,
    y_desc: &str,
    (names, bound_name): (&[&str], &str),
    groups: &[BarGroup],
) -> Result<(), BenchError> {
    let mut svg = String::new();
    draw_bars(&mut svg, title, y_desc, (names, bound_name), groups).map_err(|e| {
        BenchError::Plot {
            path: path.to_path_buf(),
            what: e.to_string(),
        }
    })?;
    output::write_file(path, svg.as_bytes())
}

fn draw_bars(
    svg: &mut String,
    title: &str,
    y_desc: &str,
    (names, bound_name): (&[&str], &str),
    groups: &[BarGroup],
) -> Result<(), Box<dyn std::error::Error>> {
    let width = (140 * groups.len() as u32 + 120).max(700);
    let mut entries: Vec<(Swatch, &str)> = names
        .iter()
        .enumerate()
        .map(|(i, n)| (Swatch::Bar(color(i)), *n))
        .collect();
    entries.push((Swatch::Line(BLACK), bound_name));
    let legend: Vec<&str> = entries.iter().map(|e| e.1).collect();
    let root = SVGBackend::with_string(svg, (width, CHART_H + legend_height(width, &legend)))
        .into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(CHART_H);
    let ymax = y_max(
        groups
            .iter()
            .flat_map(|g| g.values.iter().chain([&g.bound])),
    );
    let labels: Vec<String> = groups.iter().map(|g| g.label.clone()).collect();
    let mut chart = ChartBuilder::on(&top)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(Categories(groups.len()), 0.0..ymax)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .light_line_style(WHITE)
        .y_desc(y_desc)
        .x_label_formatter(&|x| label(&labels, *x))
        .draw()?;
    // The bars of a group share 80% of its width.
    let bw = 0.8 / names.len().max(1) as f64;
    for b in 0..names.len() {
        let fill = color(b).filled();
        let bars = groups.iter().enumerate().filter_map(|(g, grp)| {
            let v = *grp.values.get(b)?;
            let x0 = g as f64 - 0.4 + b as f64 * bw;
            v.is_finite()
                .then(|| Rectangle::new([(x0, 0.0), (x0 + bw * 0.9, v)], fill))
        });
        chart.draw_series(bars)?;
    }
    let bounds = groups.iter().enumerate().filter_map(|(g, grp)| {
        let g = g as f64;
        grp.bound.is_finite().then(|| {
            PathElement::new(
                [(g - 0.45, grp.bound), (g + 0.45, grp.bound)],
                BLACK.stroke_width(3),
            )
        })
    });
    chart.draw_series(bounds)?;
    draw_legend(&bottom, &entries)?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charts_are_svg_with_their_labels() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("lines.svg");
        let labels: Vec<String> = ["4³", "8³", "16³"].iter().map(|s| s.to_string()).collect();
        let series = [
            Series {
                name: "view 0,0,1".into(),
                values: vec![1.0, f64::NAN, 3.0],
            },
            Series {
                name: "view 1,1,1".into(),
                values: vec![f64::NAN; 3],
            },
        ];
        line_chart(
            &p,
            "Loads & <things>",
            ("brick", "seconds"),
            &labels,
            &series,
        )
        .unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        assert!(svg.starts_with("<svg"), "{svg}");
        for text in [
            "Loads &amp; &lt;things&gt;",
            "view 0,0,1",
            "view 1,1,1",
            "8³",
            "seconds",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
        let p = d.path().join("bars.svg");
        let groups = [
            BarGroup {
                label: "cthead 0,0,1".into(),
                values: vec![1.0, 2.0, 0.5],
                bound: 0.8,
            },
            BarGroup {
                label: "embryo 1,1,1".into(),
                values: vec![f64::NAN, 1.0, 1.5],
                bound: f64::NAN,
            },
        ];
        bar_chart(&p, "modes", "seconds", (&["a", "b", "c"], "bound"), &groups).unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        for text in ["modes", "cthead 0,0,1", "embryo 1,1,1", "bound"] {
            assert!(svg.contains(text), "{text} missing");
        }
        // The background, five bars (not the missing one) and three legend swatches.
        assert_eq!(svg.matches("<rect").count(), 1 + 5 + 3, "{svg}");
    }

    #[test]
    fn a_plot_that_cannot_be_written_is_an_error() {
        let e = line_chart(
            Path::new("/nonexistent/dir/p.svg"),
            "t",
            ("x", "y"),
            &[],
            &[],
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("/nonexistent/dir/p.svg"), "{e}");
    }
}
