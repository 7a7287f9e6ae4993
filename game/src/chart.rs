//! Charts of measurements for the README, drawn with egui's painter into the software
//! renderer (no window, no extra plotting crate) and written as PNG: points, optional
//! lines between them, a log or linear x axis, several charts side by side.

use anyhow::Result;
use egui_software_backend::{BufferMutRef, ColorFieldOrder, EguiSoftwareRender};

use crate::strip::write_rgb8;

/// Width and height of one chart in pixels.
const CELL: (usize, usize) = (560, 360);

/// One set of points in one colour.
pub struct Series {
    /// Shown in the legend (empty: no legend entry).
    pub name: String,
    pub colour: egui::Color32,
    /// (x, y) pairs; x > 0 on a log axis.
    pub points: Vec<(f64, f64)>,
    /// A label beside each point (empty: none).
    pub labels: Vec<String>,
    /// Join the points with lines, in the order given.
    pub joined: bool,
}

/// One chart: axes from 0 (y) and the data's range (x), ticks, labels and a legend.
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub log_x: bool,
    /// The y axis ends here at most, so that a few outliers do not squash the rest;
    /// points above it sit on the top edge as triangles, labelled with their value.
    pub y_max: Option<f64>,
    pub series: Vec<Series>,
}

/// Series colours, in order.
pub const PALETTE: [egui::Color32; 7] = [
    egui::Color32::from_rgb(40, 90, 200),
    egui::Color32::from_rgb(200, 60, 40),
    egui::Color32::from_rgb(30, 150, 70),
    egui::Color32::from_rgb(150, 80, 170),
    egui::Color32::from_rgb(220, 150, 20),
    egui::Color32::from_rgb(20, 170, 180),
    egui::Color32::from_rgb(210, 40, 130),
];

/// Draws `charts` in a grid of `columns` and writes the image as PNG.
pub fn write_charts(path: &std::path::Path, charts: &[Chart], columns: usize) -> Result<()> {
    let columns = columns.clamp(1, charts.len().max(1));
    let rows = charts.len().div_ceil(columns).max(1);
    let (width, height) = (CELL.0 * columns, CELL.1 * rows);
    let context = egui::Context::default();
    let mut renderer = EguiSoftwareRender::new(ColorFieldOrder::Rgba);
    let mut pixels = vec![[255u8; 4]; width * height];
    // Two passes: the first also uploads the font texture.
    for _ in 0..2 {
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(width as f32, height as f32),
            )),
            ..Default::default()
        };
        let output = context.run_ui(input, |ui| {
            let painter = ui.painter();
            painter.rect_filled(ui.max_rect(), 0.0, egui::Color32::WHITE);
            for (i, chart) in charts.iter().enumerate() {
                let origin = egui::pos2(((i % columns) * CELL.0) as f32, ((i / columns) * CELL.1) as f32);
                draw(
                    painter,
                    chart,
                    egui::Rect::from_min_size(origin, egui::vec2(CELL.0 as f32, CELL.1 as f32)),
                );
            }
        });
        let primitives = context.tessellate(output.shapes, output.pixels_per_point);
        pixels.fill([255; 4]);
        renderer.render(
            &mut BufferMutRef::new(&mut pixels, width, height),
            &primitives,
            &output.textures_delta,
            output.pixels_per_point,
        );
    }
    let rgb: Vec<u8> = pixels.iter().flat_map(|p| [p[0], p[1], p[2]]).collect();
    write_rgb8(path, width as u32, height as u32, &rgb)
}

/// Draws one chart into `cell`.
fn draw(painter: &egui::Painter, chart: &Chart, cell: egui::Rect) {
    let plot = egui::Rect::from_min_max(cell.min + egui::vec2(64.0, 30.0), cell.max - egui::vec2(20.0, 48.0));
    let points = || chart.series.iter().flat_map(|s| s.points.iter().copied());
    let (x_lo, x_hi) = points().fold((f64::MAX, f64::MIN), |(a, b), (x, _)| (a.min(x), b.max(x)));
    if x_lo > x_hi {
        return;
    }
    let axis = |x: f64| if chart.log_x { x.max(1e-12).log10() } else { x };
    // Room on the right for point labels.
    let labelled = chart.series.iter().any(|s| !s.labels.is_empty());
    let (lo, hi) = if chart.log_x {
        ((x_lo * 0.7).log10(), (x_hi * if labelled { 4.0 } else { 1.6 }).log10())
    } else {
        let pad = (x_hi - x_lo).max(1e-9) * 0.05;
        (x_lo - pad, x_hi + pad)
    };
    let highest = points().map(|(_, y)| y).fold(0.0, f64::max).max(1e-9) * 1.1;
    let top = chart.y_max.map_or(highest, |cap| highest.min(cap));
    let x = |v: f64| plot.left() + plot.width() * ((axis(v) - lo) / (hi - lo)) as f32;
    let y = |v: f64| plot.bottom() - plot.height() * (v / top) as f32;
    let ink = egui::Color32::from_gray(40);
    let font = egui::FontId::proportional(13.0);
    painter.line_segment([plot.left_bottom(), plot.right_bottom()], (1.0, ink));
    painter.line_segment([plot.left_bottom(), plot.left_top()], (1.0, ink));
    let ticks: Vec<f64> = if chart.log_x {
        (-3..=9)
            .map(|e| 10f64.powi(e))
            .filter(|t| (lo..=hi).contains(&t.log10()))
            .collect()
    } else {
        (0..=4).map(|i| x_lo + (x_hi - x_lo) * f64::from(i) / 4.0).collect()
    };
    for tick in ticks {
        let px = x(tick);
        painter.line_segment(
            [egui::pos2(px, plot.bottom()), egui::pos2(px, plot.bottom() + 5.0)],
            (1.0, ink),
        );
        painter.text(
            egui::pos2(px, plot.bottom() + 8.0),
            egui::Align2::CENTER_TOP,
            format_number(tick),
            font.clone(),
            ink,
        );
    }
    for step in 0..=5 {
        let v = top * f64::from(step) / 5.0;
        painter.text(
            egui::pos2(plot.left() - 6.0, y(v)),
            egui::Align2::RIGHT_CENTER,
            format_number(v),
            font.clone(),
            ink,
        );
    }
    painter.text(
        egui::pos2(plot.center().x, cell.bottom() - 8.0),
        egui::Align2::CENTER_BOTTOM,
        &chart.x_label,
        font.clone(),
        ink,
    );
    painter.text(
        cell.min + egui::vec2(8.0, 14.0),
        egui::Align2::LEFT_CENTER,
        &chart.title,
        font.clone(),
        ink,
    );
    // The legend goes in the top corner with fewer points near it.
    let crowded = |left: bool| {
        points()
            .filter(|&(a, b)| {
                let px = x(a);
                y(b) < plot.top() + 0.3 * plot.height()
                    && if left {
                        px < plot.left() + 0.4 * plot.width()
                    } else {
                        px > plot.right() - 0.4 * plot.width()
                    }
            })
            .count()
    };
    let legend_x = if crowded(true) <= crowded(false) {
        plot.left() + 14.0
    } else {
        plot.right() - 150.0
    };
    let mut legend = egui::pos2(legend_x, plot.top() + 8.0);
    // The legend and the labels already drawn: a label that would cover one of them
    // is left out (its point stays), so crowded clusters stay readable.
    let entries = chart.series.iter().filter(|s| !s.name.is_empty()).count();
    let title = painter.layout_no_wrap(chart.title.clone(), font.clone(), ink);
    let mut taken = vec![
        egui::Rect::from_min_size(legend - egui::vec2(8.0, 9.0), egui::vec2(150.0, 18.0 * entries as f32)),
        egui::Rect::from_min_size(cell.min, egui::vec2(title.size().x + 16.0, 24.0)),
    ];
    // Points off the scale at one place share one label.
    let mut off_scale_labels: Vec<(egui::Pos2, String)> = Vec::new();
    for series in &chart.series {
        let screen: Vec<egui::Pos2> = series
            .points
            .iter()
            .map(|&(a, b)| egui::pos2(x(a), y(b.min(top))))
            .collect();
        if series.joined && screen.len() > 1 {
            painter.add(egui::Shape::line(screen.clone(), (2.0, series.colour)));
        }
        for (i, &point) in screen.iter().enumerate() {
            let off_scale = series.points[i].1 > top;
            let label = if off_scale {
                painter.add(egui::Shape::convex_polygon(
                    vec![
                        point + egui::vec2(0.0, -6.0),
                        point + egui::vec2(5.5, 4.0),
                        point + egui::vec2(-5.5, 4.0),
                    ],
                    series.colour,
                    egui::Stroke::NONE,
                ));
                format!("{:.2} (off the scale)", series.points[i].1)
            } else {
                painter.circle_filled(point, 4.5, series.colour);
                series.labels.get(i).cloned().unwrap_or_default()
            };
            let repeated = off_scale && off_scale_labels.iter().any(|(at, text)| *at == point && *text == label);
            if off_scale {
                off_scale_labels.push((point, label.clone()));
            }
            if !label.is_empty() && !repeated {
                let galley = painter.layout_no_wrap(label, font.clone(), series.colour);
                // Right of the point: above it, or below it on the top edge, one line
                // lower per label already there.
                let rises: &[f32] = if off_scale {
                    &[6.0, 22.0, 38.0]
                } else {
                    &[-7.0 - galley.size().y]
                };
                let free = rises
                    .iter()
                    .map(|&rise| egui::Rect::from_min_size(point + egui::vec2(7.0, rise), galley.size()))
                    .find(|rect| !taken.iter().any(|t| t.intersects(*rect)));
                if let Some(rect) = free {
                    taken.push(rect);
                    painter.galley(rect.min, galley, series.colour);
                }
            }
        }
        if !series.name.is_empty() {
            painter.circle_filled(legend, 4.5, series.colour);
            painter.text(
                legend + egui::vec2(10.0, 0.0),
                egui::Align2::LEFT_CENTER,
                &series.name,
                font.clone(),
                series.colour,
            );
            legend.y += 18.0;
        }
    }
}

/// A tick label: integers as such (with k/M for thousands and millions), small values
/// with two decimals.
fn format_number(v: f64) -> String {
    if v >= 1e6 && (v / 1e6).fract() == 0.0 {
        format!("{}M", v / 1e6)
    } else if v >= 1e3 && (v / 1e3).fract() == 0.0 {
        format!("{}k", v / 1e3)
    } else if v >= 10.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chart_draws_its_series_in_their_colours() {
        let dir = tempfile::tempdir().expect("temporary folder");
        let path = dir.path().join("chart.png");
        // The linear chart's axis ends at 2.5, below its second point: drawn on the
        // top edge as a triangle.
        let chart = |log_x: bool| Chart {
            title: "t".into(),
            x_label: "x".into(),
            log_x,
            y_max: (!log_x).then_some(2.5),
            series: vec![Series {
                name: "red".into(),
                colour: egui::Color32::from_rgb(255, 0, 0),
                points: vec![(1.0, 1.0), (10.0, 3.0), (100.0, 2.0)],
                labels: Vec::new(),
                joined: true,
            }],
        };
        write_charts(&path, &[chart(true), chart(false)], 2).expect("write the charts");
        let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).expect("open")));
        let mut reader = decoder.read_info().expect("png header");
        let mut pixels = vec![0; reader.output_buffer_size().expect("size")];
        let info = reader.next_frame(&mut pixels).expect("png data");
        assert_eq!((info.width, info.height), (2 * CELL.0 as u32, CELL.1 as u32));
        let reddish = |half: usize| {
            pixels
                .chunks_exact(3)
                .enumerate()
                .filter(|(i, p)| (i % info.width as usize) / CELL.0 == half && p[0] > 200 && p[1] < 80 && p[2] < 80)
                .count()
        };
        assert!(
            reddish(0) > 200 && reddish(1) > 200,
            "{} and {} red pixels",
            reddish(0),
            reddish(1)
        );
    }
}
