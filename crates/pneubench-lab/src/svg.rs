//! Line plots as inline SVG: axes with round ticks, series decimated to the pixel grid
//! (first, minimum, maximum and last point of each pixel column, so spikes survive), shaded
//! horizontal bands, a legend. No fonts or files needed: text is SVG text.

use std::fmt::Write;

/// One line.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points in increasing x (or any order for phase plots).
    pub points: Vec<(f64, f64)>,
    /// CSS colour.
    pub color: &'static str,
    /// Dashed line.
    pub dashed: bool,
}

/// A shaded horizontal band, e.g. the +-0.1 mm accuracy band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Lower edge.
    pub low: f64,
    /// Upper edge.
    pub high: f64,
}

/// A plot.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plot {
    /// Title above the plot.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series>,
    /// Shaded bands.
    pub bands: Vec<Band>,
    /// Fixed x range, else from the data.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range (data outside is clipped), else from the data.
    pub y_range: Option<(f64, f64)>,
    /// Keep the series' order of points (phase plots) instead of decimating by column.
    pub keep_order: bool,
}

/// Colours for schemes 1, 2, 3 and more.
pub const PALETTE: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
];

fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Round tick positions covering `[low, high]`, about `target` of them.
pub fn ticks(low: f64, high: f64, target: usize) -> Vec<f64> {
    if !(low.is_finite() && high.is_finite()) || high <= low {
        return vec![low];
    }
    let raw = (high - low) / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * magnitude);
    let first = (low / step).ceil() as i64;
    let last = (high / step).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

fn label_of(value: f64, step: f64) -> String {
    let decimals = (0..8)
        .find(|d| {
            let scaled = step * 10f64.powi(*d);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.abs().max(1.0)
        })
        .unwrap_or(8) as usize;
    let text = format!("{value:.decimals$}");
    if text.starts_with('-') && text[1..].chars().all(|c| c == '0' || c == '.') {
        text[1..].to_string()
    } else {
        text
    }
}

fn padded(low: f64, high: f64) -> (f64, f64) {
    if !(low.is_finite() && high.is_finite()) {
        return (0.0, 1.0);
    }
    if high - low < 1e-12 {
        let pad = low.abs().max(1.0) * 0.05;
        return (low - pad, high + pad);
    }
    let pad = 0.04 * (high - low);
    (low - pad, high + pad)
}

/// Keeps, per pixel column, the first, lowest, highest and last point, in order.
fn decimate(points: &[(f64, f64)], to_px: impl Fn(f64) -> f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < points.len() {
        let column = to_px(points[i].0).floor();
        let mut j = i;
        while j + 1 < points.len() && to_px(points[j + 1].0).floor() == column {
            j += 1;
        }
        let bucket = &points[i..=j];
        let (mut lo, mut hi) = (0, 0);
        for (k, p) in bucket.iter().enumerate() {
            if p.1 < bucket[lo].1 {
                lo = k;
            }
            if p.1 > bucket[hi].1 {
                hi = k;
            }
        }
        let mut keep = vec![0, lo, hi, bucket.len() - 1];
        keep.sort_unstable();
        keep.dedup();
        out.extend(keep.into_iter().map(|k| bucket[k]));
        i = j + 1;
    }
    out
}

impl Plot {
    /// The plot as an `<svg>` element of the given size in pixels.
    pub fn to_svg(&self, width: f64, height: f64) -> String {
        let (left, right, top, bottom) = (62.0, 12.0, 26.0, 42.0);
        let legend = self.legend_layout(width, left, right);
        let legend_rows = legend.last().map_or(0.0, |(_, row)| row + 1.0);
        let top = top + 16.0 * legend_rows;
        let (plot_w, plot_h) = (width - left - right, height - top - bottom);

        let ((x0, x1), (y0, y1)) = self.ranges();
        let px = |x: f64| left + (x - x0) / (x1 - x0) * plot_w;
        let py = |y: f64| top + (1.0 - (y - y0) / (y1 - y0)) * plot_h;

        let mut svg = String::new();
        let _ = write!(
            svg,
            "<svg viewBox=\"0 0 {width} {height}\" width=\"{width}\" height=\"{height}\" \
             class=\"plot\" role=\"img\" font-family=\"sans-serif\" font-size=\"11\">"
        );
        let _ = write!(svg, "<title>{}</title>", escape(&self.title));
        self.write_title(&mut svg, width);
        let clip = self.clip_id(width);
        let _ = write!(
            svg,
            "<defs><clipPath id=\"{clip}\"><rect x=\"{left}\" y=\"{top}\" width=\"{plot_w}\" height=\"{plot_h}\"/></clipPath></defs>"
        );
        let _ = write!(
            svg,
            "<rect x=\"{left}\" y=\"{top}\" width=\"{plot_w}\" height=\"{plot_h}\" fill=\"#fff\" stroke=\"#999\"/>"
        );
        for band in &self.bands {
            let (a, b) = (py(band.high.min(y1)), py(band.low.max(y0)));
            if b > a {
                let _ = write!(
                    svg,
                    "<rect x=\"{left}\" y=\"{a:.1}\" width=\"{plot_w}\" height=\"{:.1}\" fill=\"#ffe9a8\" opacity=\"0.7\"/>",
                    b - a
                );
            }
        }
        let x_ticks = ticks(x0, x1, 6);
        let x_step = if x_ticks.len() > 1 {
            x_ticks[1] - x_ticks[0]
        } else {
            1.0
        };
        for t in &x_ticks {
            let x = px(*t);
            let _ = write!(
                svg,
                "<line x1=\"{x:.1}\" y1=\"{top}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#eee\"/>\
                 <text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
                top + plot_h,
                top + plot_h + 14.0,
                label_of(*t, x_step)
            );
        }
        let y_ticks = ticks(y0, y1, 5);
        let y_step = if y_ticks.len() > 1 {
            y_ticks[1] - y_ticks[0]
        } else {
            1.0
        };
        for t in &y_ticks {
            let y = py(*t);
            let _ = write!(
                svg,
                "<line x1=\"{left}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#eee\"/>\
                 <text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
                left + plot_w,
                left - 5.0,
                y + 4.0,
                label_of(*t, y_step)
            );
        }
        let _ = write!(
            svg,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            left + plot_w / 2.0,
            height - 8.0,
            escape(&self.x_label)
        );
        let _ = write!(
            svg,
            "<text transform=\"translate(14 {:.1}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
            top + plot_h / 2.0,
            escape(&self.y_label)
        );
        let _ = write!(
            svg,
            "<g clip-path=\"url(#{clip})\" fill=\"none\" stroke-width=\"1.4\">"
        );
        for series in &self.series {
            let points: Vec<(f64, f64)> = series
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            let kept = if self.keep_order {
                points
            } else {
                decimate(&points, px)
            };
            if kept.is_empty() {
                continue;
            }
            let mut path = String::with_capacity(kept.len() * 12);
            for (k, (x, y)) in kept.iter().enumerate() {
                let y = y.clamp(y0 - (y1 - y0), y1 + (y1 - y0));
                let _ = write!(
                    path,
                    "{}{:.1},{:.1}",
                    if k == 0 { "M" } else { "L" },
                    px(*x),
                    py(y)
                );
            }
            let dash = if series.dashed {
                " stroke-dasharray=\"5 3\""
            } else {
                ""
            };
            let _ = write!(
                svg,
                "<path d=\"{path}\" stroke=\"{}\"{dash}/>",
                series.color
            );
        }
        svg.push_str("</g>");
        for (series, (x, row)) in self.series.iter().zip(&legend) {
            let y = top - 8.0 - 16.0 * (legend_rows - 1.0 - row);
            let dash = if series.dashed {
                " stroke-dasharray=\"5 3\""
            } else {
                ""
            };
            let _ = write!(
                svg,
                "<line x1=\"{x:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"{}\" stroke-width=\"2\"{dash}/>\
                 <text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
                x + 18.0,
                series.color,
                x + 22.0,
                y + 4.0,
                escape(&series.label)
            );
        }
        svg.push_str("</svg>");
        svg
    }

    /// Legend entries left to right, wrapping onto more rows as needed: (x, row) per series
    /// (none for a single series).
    fn legend_layout(&self, width: f64, left: f64, right: f64) -> Vec<(f64, f64)> {
        let mut legend = Vec::new();
        if self.series.len() > 1 {
            let (mut x, mut row) = (left, 0.0);
            for series in &self.series {
                let item = 30.0 + 6.5 * series.label.len() as f64;
                if x > left && x + item > width - right {
                    x = left;
                    row += 1.0;
                }
                legend.push((x, row));
                x += item;
            }
        }
        legend
    }

    /// The axes' ranges: the set ones, else the data's (bands included in y), padded.
    fn ranges(&self) -> ((f64, f64), (f64, f64)) {
        let finite = |v: &f64| v.is_finite();
        let xs = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .filter(finite);
        let ys = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .filter(finite);
        let (x0, x1) = self.x_range.unwrap_or_else(|| {
            let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
            if self.keep_order {
                padded(lo, hi)
            } else if lo < hi {
                (lo, hi)
            } else {
                padded(lo, hi)
            }
        });
        let (y0, y1) = self.y_range.unwrap_or_else(|| {
            let (mut lo, mut hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
                (a.min(y), b.max(y))
            });
            for band in &self.bands {
                lo = lo.min(band.low);
                hi = hi.max(band.high);
            }
            padded(lo, hi)
        });
        ((x0, x1), (y0, y1))
    }

    /// The title, set smaller for a long one (down to 8 px), then squeezed to the width: never
    /// cut.
    fn write_title(&self, svg: &mut String, width: f64) {
        let room = width - 8.0;
        let natural = 0.6 * 12.0 * self.title.chars().count() as f64;
        let size = if natural > room {
            (12.0 * room / natural).max(8.0)
        } else {
            12.0
        };
        let squeeze = if natural * size / 12.0 > room {
            format!(" textLength=\"{room:.0}\" lengthAdjust=\"spacingAndGlyphs\"")
        } else {
            String::new()
        };
        let _ = write!(
            svg,
            "<text x=\"{}\" y=\"15\" text-anchor=\"middle\" font-size=\"{size:.1}\" font-weight=\"bold\"{squeeze}>{}</text>",
            width / 2.0,
            escape(&self.title)
        );
    }

    /// An id for the plot's clip path, unique enough among the plots of one report.
    fn clip_id(&self, width: f64) -> String {
        format!("c{:x}", {
            let mut h: u64 = 0xcbf2_9ce4_8422_2325;
            for b in self.title.bytes().chain(self.y_label.bytes()) {
                h = (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
            }
            h ^ (self.series.len() as u64) ^ ((width as u64) << 32)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 2.0, 5), vec![0.0, 0.5, 1.0, 1.5, 2.0]);
        let t = ticks(-0.13, 0.13, 5);
        assert!(t.contains(&0.0) && t.contains(&0.1) && t.contains(&-0.1));
    }

    #[test]
    fn labels_show_the_step_digits() {
        assert_eq!(label_of(7.5, 2.5), "7.5");
        assert_eq!(label_of(10.0, 2.5), "10.0");
        assert_eq!(label_of(0.2, 0.1), "0.2");
        assert_eq!(label_of(-0.0, 0.1), "0.0");
        assert_eq!(label_of(400.0, 200.0), "400");
    }

    #[test]
    fn decimation_keeps_spikes() {
        let mut points: Vec<(f64, f64)> = (0..10_000).map(|i| (i as f64 * 1e-3, 0.0)).collect();
        points[5000].1 = 7.0;
        let kept = decimate(&points, |x| x * 50.0);
        assert!(kept.len() < 2000);
        assert!(kept.iter().any(|p| p.1 == 7.0));
    }

    #[test]
    fn svg_is_well_formed_text() {
        let plot = Plot {
            title: "a < b".into(),
            series: vec![Series {
                label: "s".into(),
                points: vec![(0.0, 0.0), (1.0, 1.0)],
                color: PALETTE[0],
                dashed: false,
            }],
            ..Plot::default()
        };
        let svg = plot.to_svg(300.0, 200.0);
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"));
        assert!(svg.contains("a &lt; b"));
        assert!(!svg.contains("http"));
    }
}
