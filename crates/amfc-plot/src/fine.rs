//! Data lines at sub-pixel precision: plotters' backends take whole-pixel coordinates, which
//! draw a slowly varying line as a staircase. [`FineLines`] maps each point to the backend's
//! pixel space in floating point (the same map as plotters' `Cartesian2d`, before its rounding)
//! and writes the line as an SVG `<polyline>` with fractional coordinates itself.
//!
//! Each line is first drawn through plotters as a placeholder (a `<text>` element holding a
//! unique marker), so it keeps its place in the drawing order (above the mesh, below the
//! legend) and its legend entry; [`FineLines::finish`] then replaces each placeholder by its
//! polyline.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// A chart on the SVG backend with linear f64 axes, as every figure of this crate draws.
pub(crate) type Chart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// How a line is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LineStyle {
    /// Its colour.
    pub color: RGBColor,
    /// Its width (px).
    pub width: u32,
    /// Dashes: (dash, gap) lengths (px); None for a solid line.
    pub dash: Option<(u32, u32)>,
}

impl LineStyle {
    /// A solid line.
    pub fn solid(color: RGBColor, width: u32) -> Self {
        LineStyle {
            color,
            width,
            dash: None,
        }
    }

    /// A dashed line.
    pub fn dashed(color: RGBColor, width: u32) -> Self {
        LineStyle {
            color,
            width,
            dash: Some((6, 4)),
        }
    }
}

/// The lines of one SVG document, each waiting for its placeholder to be replaced.
#[derive(Debug, Default)]
pub(crate) struct FineLines {
    /// The polyline of each marker, in marker order.
    lines: Vec<String>,
}

/// The placeholder text of line `i`.
fn marker(i: usize) -> String {
    format!("amfc-fine-line-{i}")
}

fn plot_error(e: impl std::fmt::Display) -> crate::PlotError {
    crate::PlotError {
        what: "figure",
        message: e.to_string(),
    }
}

/// `(x, y)` in the backend's pixel space, unrounded: the map of plotters' `Cartesian2d` over
/// `RangedCoordf64` (x from the left edge to the right, y from the bottom edge up).
pub(crate) fn pixel(chart: &Chart<'_, '_>, (x, y): (f64, f64)) -> (f64, f64) {
    let spec = chart.as_coord_spec();
    let (xr, yr) = (spec.get_x_range(), spec.get_y_range());
    let (px, py) = (spec.get_x_axis_pixel_range(), spec.get_y_axis_pixel_range());
    let fx =
        f64::from(px.start) + f64::from(px.end - px.start) * (x - xr.start) / (xr.end - xr.start);
    let fy =
        f64::from(py.end) - f64::from(py.end - py.start) * (y - yr.start) / (yr.end - yr.start);
    (fx, fy)
}

impl FineLines {
    /// No line yet.
    pub fn new() -> Self {
        FineLines::default()
    }

    /// Draws `points` (chart coordinates; non-finite ones are left out) as one line of `style`,
    /// with a legend entry `label` if given.
    pub fn line(
        &mut self,
        chart: &mut Chart<'_, '_>,
        points: &[(f64, f64)],
        style: LineStyle,
        label: Option<&str>,
    ) -> crate::Result<()> {
        let finite: Vec<(f64, f64)> = points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let Some(&first) = finite.first() else {
            return Ok(());
        };
        let mut coords = String::with_capacity(finite.len() * 16);
        for &p in &finite {
            let (x, y) = pixel(chart, p);
            coords.push_str(&format!("{x:.2},{y:.2} "));
        }
        let c = style.color;
        let dash = style.dash.map_or_else(String::new, |(on, off)| {
            format!(" stroke-dasharray=\"{on},{off}\"")
        });
        self.lines.push(format!(
            "<polyline fill=\"none\" opacity=\"1\" stroke=\"#{:02X}{:02X}{:02X}\" stroke-width=\"{}\"{dash} stroke-linejoin=\"round\" points=\"{}\"/>\n",
            c.0,
            c.1,
            c.2,
            style.width,
            coords.trim_end()
        ));
        let placeholder = Text::new(marker(self.lines.len() - 1), first, ("sans-serif", 1));
        let anno = chart
            .draw_series(std::iter::once(placeholder))
            .map_err(plot_error)?;
        if let Some(label) = label {
            let legend = c.stroke_width(style.width.max(1));
            anno.label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], legend));
        }
        Ok(())
    }

    /// `svg` with every placeholder replaced by its polyline.
    pub fn finish(&self, svg: String) -> crate::Result<String> {
        let mut out = svg;
        for (i, line) in self.lines.iter().enumerate() {
            let m = format!(">\n{}\n</text>\n", marker(i));
            let end = out
                .find(&m)
                .ok_or_else(|| plot_error(format!("line {i} was not drawn")))?;
            let start = out[..end]
                .rfind("<text")
                .ok_or_else(|| plot_error(format!("line {i} was not drawn")))?;
            out.replace_range(start..end + m.len(), line);
        }
        Ok(out)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn lines_keep_fractional_coordinates_and_plotters_pixels() {
        let mut svg = String::new();
        let mut lines = FineLines::new();
        {
            let root = SVGBackend::with_string(&mut svg, (400, 300)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            let mut chart = ChartBuilder::on(&root)
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(40)
                .build_cartesian_2d(0.0..3.0, -1.0..1.0)
                .unwrap();
            chart.configure_mesh().draw().unwrap();
            // The unrounded map rounds to plotters' own pixel.
            for p in [(0.0, -1.0), (1.234, 0.321), (3.0, 1.0), (2.5, -0.77)] {
                let (fx, fy) = pixel(&chart, p);
                let (ix, iy) = chart.backend_coord(&p);
                assert_eq!((fx + 1e-3).floor() as i32, ix, "{p:?}");
                assert!(
                    (fy - f64::from(iy)).abs() < 1.0 + 1e-9,
                    "{p:?}: {fy} vs {iy}"
                );
            }
            let points: Vec<(f64, f64)> = (0..=300)
                .map(|k| {
                    let x = k as f64 * 0.01;
                    (x, (2.0 * x).sin() * 0.9)
                })
                .collect();
            lines
                .line(&mut chart, &points, LineStyle::solid(RED, 2), Some("sine"))
                .unwrap();
            lines
                .line(
                    &mut chart,
                    &[(0.0, 0.5), (3.0, 0.5)],
                    LineStyle::dashed(BLACK, 1),
                    None,
                )
                .unwrap();
            chart.configure_series_labels().draw().unwrap();
            root.present().unwrap();
        }
        let svg = lines.finish(svg).unwrap();
        assert!(!svg.contains("amfc-fine-line"));
        roxmltree::Document::parse(&svg).unwrap();
        let fractional = fractional_points(&svg);
        assert!(fractional > 300, "{fractional} fractional coordinates");
        assert!(svg.contains("stroke-dasharray=\"6,4\""));
        assert!(
            svg.contains(">\nsine\n</text>"),
            "the legend keeps its label"
        );
    }

    /// How many coordinates of the SVG's polylines have a fractional part.
    pub(crate) fn fractional_points(svg: &str) -> usize {
        svg.split("points=\"")
            .skip(1)
            .filter_map(|rest| rest.split('"').next())
            .flat_map(|p| p.split([' ', ',']))
            .filter_map(|v| v.parse::<f64>().ok())
            .filter(|v| v.fract() != 0.0)
            .count()
    }
}
