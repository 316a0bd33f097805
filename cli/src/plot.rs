//! PNG plots (plotters, bitmap backend). Text uses DejaVu Sans, embedded in the binary (the
//! `dejavu` crate), so plots have labels on any machine.

use std::path::Path;
use std::sync::OnceLock;

use anyhow::Context;
use plotters::prelude::*;

/// Registers the embedded font once; false only if plotters refuses it.
fn font_ready() -> bool {
    static READY: OnceLock<bool> = OnceLock::new();
    *READY.get_or_init(|| {
        let ok = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        )
        .is_ok();
        if !ok {
            eprintln!("feelforce: the embedded DejaVu Sans font was refused: plots have no labels");
        }
        ok
    })
}

/// Named series of (x, y) points.
pub struct Series<'a> {
    pub name: &'a str,
    pub points: &'a [(f64, f64)],
    pub color: RGBColor,
    /// Draw a dot at every point (sparse series such as validation losses).
    pub markers: bool,
}

/// A line chart with a log-scale y axis (for losses).
pub fn log_lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series<'_>],
) -> anyhow::Result<()> {
    let text = font_ready();
    let pts = || {
        series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(_, y)| y.is_finite() && *y > 0.0)
    };
    let x_max = pts().map(|p| p.0).fold(1.0f64, f64::max);
    let y_min = pts().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let y_max = pts().map(|p| p.1).fold(0.0f64, f64::max);
    if !y_min.is_finite() {
        anyhow::bail!("nothing to plot in {}", path.display());
    }
    let (y_min, y_max) = (y_min * 0.8, (y_max * 1.25).max(y_min * 1.01));
    let root = BitMapBackend::new(path, (900, 540)).into_drawing_area();
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let mut b = ChartBuilder::on(&root);
        b.margin(16)
            .x_label_area_size(if text { 40 } else { 8 })
            .y_label_area_size(if text { 70 } else { 8 });
        if text {
            b.caption(title, ("sans-serif", 22));
        }
        let mut chart = b.build_cartesian_2d(0f64..x_max, (y_min..y_max).log_scale())?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc(x_label)
                .y_desc(y_label)
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| format!("{v:.3}"));
        } else {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw()?;
        for s in series {
            let line = s
                .points
                .iter()
                .copied()
                .filter(|(_, y)| y.is_finite() && *y > 0.0);
            let c = s.color;
            let drawn = if s.markers {
                chart.draw_series(LineSeries::new(line, c.stroke_width(2)).point_size(3))?
            } else {
                chart.draw_series(LineSeries::new(line, c.stroke_width(2)))?
            };
            if text {
                let c = s.color;
                drawn.label(s.name).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
            }
        }
        if text {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
        root.present()?;
        Ok(())
    };
    draw()
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("drawing {}", path.display()))
}

/// One panel of a stacked chart: linear axes, shared x.
pub struct Panel<'a> {
    pub y_label: &'a str,
    pub series: Vec<Series<'a>>,
}

/// Stacked line charts over a shared x axis (one PNG, one panel per row).
pub fn panels(path: &Path, title: &str, x_label: &str, panels: &[Panel<'_>]) -> anyhow::Result<()> {
    let text = font_ready();
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let all = || {
        panels
            .iter()
            .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter()))
    };
    let x_min = all()
        .filter(finite)
        .map(|p| p.0)
        .fold(f64::INFINITY, f64::min);
    let x_max = all()
        .filter(finite)
        .map(|p| p.0)
        .fold(f64::NEG_INFINITY, f64::max);
    if !x_min.is_finite() {
        anyhow::bail!("nothing to plot in {}", path.display());
    }
    let x_max = if x_max > x_min { x_max } else { x_min + 1.0 };
    let height = 60 + 220 * panels.len() as u32;
    let root = BitMapBackend::new(path, (900, height)).into_drawing_area();
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let root = if text {
            root.titled(title, ("sans-serif", 22))?
        } else {
            root.clone()
        };
        let areas = root.split_evenly((panels.len(), 1));
        for (area, panel) in areas.iter().zip(panels) {
            let ys = || {
                panel
                    .series
                    .iter()
                    .flat_map(|s| s.points.iter())
                    .filter(finite)
                    .map(|p| p.1)
            };
            let (mut lo, mut hi) = (
                ys().fold(f64::INFINITY, f64::min),
                ys().fold(f64::NEG_INFINITY, f64::max),
            );
            if !lo.is_finite() {
                (lo, hi) = (0.0, 1.0);
            }
            let pad = ((hi - lo) * 0.1).max(1e-3);
            let mut b = ChartBuilder::on(area);
            b.margin(10)
                .x_label_area_size(if text { 32 } else { 6 })
                .y_label_area_size(if text { 70 } else { 6 });
            let mut chart = b.build_cartesian_2d(x_min..x_max, (lo - pad)..(hi + pad))?;
            let mut mesh = chart.configure_mesh();
            if text {
                mesh.x_desc(x_label).y_desc(panel.y_label);
            } else {
                mesh.disable_x_axis().disable_y_axis();
            }
            mesh.draw()?;
            for s in &panel.series {
                let c = s.color;
                let line = s
                    .points
                    .iter()
                    .copied()
                    .filter(|p| p.0.is_finite() && p.1.is_finite());
                let drawn = chart.draw_series(LineSeries::new(line, c.stroke_width(2)))?;
                if text {
                    drawn.label(s.name).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
                }
            }
            if text {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()?;
            }
        }
        root.present()?;
        Ok(())
    };
    draw()
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("drawing {}", path.display()))
}

#[cfg(test)]
mod tests {
    /// The plots' font is in the binary: labels on a machine without system fonts.
    #[test]
    fn the_embedded_font_is_registered() {
        assert!(super::font_ready());
    }
}
