//! Quantiles of measured values as the status lines print them: the nearest rank, the value
//! at round((n − 1)·q) of the sorted ones (q = 0.5 the median, 1 the largest).

/// Values sorted once, for their quantiles.
pub struct Sorted(Vec<f64>);

impl Sorted {
    pub fn new(mut values: Vec<f64>) -> Sorted {
        values.sort_by(f64::total_cmp);
        Sorted(values)
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The `q` quantile (0–1); NaN where there are no values.
    pub fn at(&self, q: f64) -> f64 {
        if self.0.is_empty() {
            return f64::NAN;
        }
        self.0[((self.0.len() - 1) as f64 * q).round() as usize]
    }

    /// The values, sorted.
    pub fn values(&self) -> &[f64] {
        &self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_quantiles() {
        let s = Sorted::new(vec![5.0, 1.0, 4.0, 2.0, 3.0]);
        assert_eq!((s.at(0.0), s.at(0.5), s.at(0.99), s.at(1.0)), (1.0, 3.0, 5.0, 5.0));
        assert_eq!(s.at(0.25), 2.0);
        assert!(Sorted::new(vec![]).at(0.5).is_nan());
    }
}
