//! A fixed-size latency histogram (1 µs buckets up to 20 ms), filled without allocating.

/// Bucket width (ns).
const BUCKET_NS: u64 = 1_000;
/// Number of buckets (the last one collects everything longer).
const BUCKETS: usize = 20_000;

/// Latency histogram.
#[derive(Clone)]
pub struct Histogram {
    counts: Box<[u32; BUCKETS]>,
    n: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram { counts: Box::new([0; BUCKETS]), n: 0, max_ns: 0 }
    }
}

/// Percentiles of a histogram (µs).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median (µs).
    pub p50_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// 99.9th percentile (µs).
    pub p999_us: f64,
    /// Largest (µs).
    pub max_us: f64,
}

impl Histogram {
    /// Record one latency (ns).
    pub fn record(&mut self, ns: u64) {
        let b = ((ns / BUCKET_NS) as usize).min(BUCKETS - 1);
        self.counts[b] = self.counts[b].saturating_add(1);
        self.n += 1;
        self.max_ns = self.max_ns.max(ns);
    }
    /// Upper edge (µs) of the bucket holding quantile `q` in [0, 1].
    fn quantile(&self, q: f64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let target = ((q * self.n as f64).ceil() as u64).max(1);
        let mut acc = 0u64;
        for (i, c) in self.counts.iter().enumerate() {
            acc += *c as u64;
            if acc >= target {
                return ((i as u64 + 1) * BUCKET_NS) as f64 / 1e3;
            }
        }
        self.max_ns as f64 / 1e3
    }
    /// p50, p99, p99.9 (bucket upper edges) and the exact maximum.
    pub fn percentiles(&self) -> Percentiles {
        Percentiles {
            count: self.n,
            p50_us: self.quantile(0.5),
            p99_us: self.quantile(0.99),
            p999_us: self.quantile(0.999),
            max_us: self.max_ns as f64 / 1e3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut h = Histogram::default();
        for i in 0..1000u64 {
            h.record(i * 1_000 + 500); // 0.5 µs … 999.5 µs
        }
        let p = h.percentiles();
        assert_eq!(p.count, 1000);
        assert_eq!(p.p50_us, 500.0);
        assert_eq!(p.p99_us, 990.0);
        assert_eq!(p.p999_us, 999.0);
        assert_eq!(p.max_us, 999.5);
        h.record(1_000_000_000);
        assert_eq!(h.percentiles().max_us, 1e6);
    }
}
