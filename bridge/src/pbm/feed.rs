//! A feed size distribution from a file: `size_mm,passing_percent` rows (cumulative percent
//! passing, `#` comments and the header line allowed), the largest size passing 100 %, laid on
//! a √2 sieve series through 45 µm from that top size down past the finest point listed.

use std::path::Path;

use super::{pbm_err, PbmError, SizeClasses, FINENESS_SIZE_MM};

/// The sieve ratio of the size classes the feed is laid on.
pub const SIEVE_RATIO: f64 = std::f64::consts::SQRT_2;

/// A cumulative size distribution: (size mm, fraction passing) with sizes decreasing.
#[derive(Clone, Debug, PartialEq)]
pub struct FeedCurve {
    points: Vec<(f64, f64)>,
}

impl FeedCurve {
    /// Reads `path`; errors name the file and the line.
    pub fn read(path: &Path) -> Result<Self, PbmError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .or_else(|e| pbm_err(&format!("feed file `{name}`"), e.to_string()))?;
        Self::parse(&text, &name)
    }

    /// Parses the text of a feed file called `name` (for the errors).
    pub fn parse(text: &str, name: &str) -> Result<Self, PbmError> {
        let mut points = Vec::new();
        for (k, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || line.starts_with("size_mm") {
                continue;
            }
            let at = format!("feed file `{name}`, line {}", k + 1);
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let [size, passing] = fields[..] else {
                return pbm_err(
                    &at,
                    format!("expected `size_mm,passing_percent`, got `{line}`"),
                );
            };
            let number = |s: &str| {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .map_or_else(|| pbm_err(&at, format!("`{s}` is not a number")), Ok)
            };
            let (size_mm, percent) = (number(size)?, number(passing)?);
            if size_mm <= 0.0 || !(0.0..=100.0).contains(&percent) {
                return pbm_err(
                    &at,
                    format!("size {size_mm} mm must be > 0 and passing {percent} % in [0, 100]"),
                );
            }
            if let Some(&(prev_mm, prev)) = points.last() {
                if size_mm >= prev_mm || percent / 100.0 > prev {
                    return pbm_err(
                        &at,
                        "sizes must decrease down the file and the passing with them",
                    );
                }
            }
            points.push((size_mm, percent / 100.0));
        }
        match points.first() {
            None => pbm_err(&format!("feed file `{name}`"), "no size given"),
            Some(&(top_mm, p)) if p < 1.0 => pbm_err(
                &format!("feed file `{name}`"),
                format!(
                    "the largest size ({top_mm} mm) must pass 100 %, not {} %",
                    100.0 * p
                ),
            ),
            Some(_) => Ok(Self { points }),
        }
    }

    /// The fraction passing `x_mm`: log-linear between the points, linear to 0 below the finest.
    pub fn passing(&self, x_mm: f64) -> f64 {
        let p = &self.points;
        if x_mm >= p[0].0 {
            return 1.0;
        }
        let last = p[p.len() - 1];
        if x_mm <= last.0 {
            return last.1 * x_mm / last.0;
        }
        let k = p.partition_point(|&(s, _)| s > x_mm);
        let ((hi_mm, hi), (lo_mm, lo)) = (p[k - 1], p[k]);
        lo + (hi - lo) * (x_mm / lo_mm).ln() / (hi_mm / lo_mm).ln()
    }

    /// The size classes (a √2 series through 45 µm, [`FINENESS_SIZE_MM`], so that the fineness
    /// is read at a sieve, from below the top size down past half the finest point) and the
    /// feed's fraction in each.
    pub fn classes(&self) -> Result<(SizeClasses, Vec<f64>), PbmError> {
        let top_mm = self.points[0].0;
        let finest_mm = self.points[self.points.len() - 1].0;
        let ln_ratio = SIEVE_RATIO.ln();
        // Sieve k is 45 µm × √2^k, from the largest below the top to the first below half the
        // finest point.
        let k_top = ((top_mm / FINENESS_SIZE_MM).ln() / ln_ratio).ceil() as i32 - 1;
        let k_end = ((0.5 * finest_mm / FINENESS_SIZE_MM).ln() / ln_ratio).floor() as i32;
        let sieves: Vec<f64> = (k_end.min(k_top)..=k_top)
            .rev()
            .map(|k| FINENESS_SIZE_MM * SIEVE_RATIO.powi(k))
            .filter(|&x| x < top_mm)
            .collect();
        let classes = SizeClasses::new(top_mm, sieves)?;
        let fractions = (0..classes.len())
            .map(|i| self.passing(classes.upper_mm(i)) - self.passing(classes.lower_mm(i)))
            .collect();
        Ok((classes, fractions))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_feed_is_laid_on_the_sieve_series_and_keeps_its_points() {
        let text = "# a test feed\nsize_mm,passing_percent\n0.3,100\n0.103,80\n0.045,28\n";
        let feed = FeedCurve::parse(text, "test.csv").unwrap();
        let (classes, w) = feed.classes().unwrap();
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // 45 µm is a sieve: passing it from the classes is the file's 28 %.
        assert!((classes.passing(&w, FINENESS_SIZE_MM) - 0.28).abs() < 1e-12);
        assert!(classes.upper_mm(0) == 0.3 && classes.lower_mm(0) < 0.3);
        assert!(classes.lower_mm(classes.len() - 2) < 0.5 * 0.045);
        assert!((feed.passing(0.103) - 0.8).abs() < 1e-15);
        for (bad, what) in [
            ("0.3,100\n0.5,80\n", "sizes must decrease"),
            ("0.3,90\n", "must pass 100"),
            ("0.3,100\n0.1,x\n", "not a number"),
            ("0.3;100\n", "expected"),
        ] {
            let e = FeedCurve::parse(bad, "bad.csv").unwrap_err();
            assert!(e.to_string().contains(what), "{e}");
            assert!(e.to_string().contains("bad.csv"), "{e}");
        }
    }
}
