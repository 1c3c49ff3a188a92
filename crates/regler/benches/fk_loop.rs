//! FK + geometric Jacobian of the flange over a file of configurations, timed in one plain
//! loop: the same method as `python/bench/pinocchio_fkj.cpp` uses for Pinocchio's
//! `computeFrameJacobian`, so that `python/bench/pinocchio_bench.py` compares the two in one
//! run.
//!
//! `REGLER_FK_CONFIGS=FILE` (one configuration per line, rad, space-separated; default: 1000
//! random ones in the ranges), `REGLER_FK_MODEL=FILE` (default: the KR 500),
//! `REGLER_FK_REPEATS=N` (default 1000). `cargo bench -p regler --bench fk_loop`.

use regler::kinematics::{placements, point_jacobian, Joints};
use regler::Model;
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let model = match std::env::var("REGLER_FK_MODEL") {
        Ok(p) => Model::from_file(std::path::Path::new(&p)).unwrap_or_else(|e| panic!("{e}")),
        Err(_) => Model::kr500(),
    };
    let qs: Vec<Joints> = match std::env::var("REGLER_FK_CONFIGS") {
        Ok(p) => std::fs::read_to_string(&p)
            .unwrap_or_else(|e| panic!("{p}: {e}"))
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| Joints::from_iterator(l.split_whitespace().map(|v| v.parse::<f64>().expect("a number"))))
            .collect(),
        Err(_) => {
            let mut rng = regler::rng::XorShift::new(7);
            (0..1000)
                .map(|_| {
                    Joints::from_fn(|i, _| {
                        let (lo, hi) = model.joints[i].range.unwrap_or((-3.0, 3.0));
                        lo + (hi - lo) * rng.next_f64()
                    })
                })
                .collect()
        }
    };
    let repeats: usize = std::env::var("REGLER_FK_REPEATS").ok().and_then(|s| s.parse().ok()).unwrap_or(1000);
    let mut sink = 0.0;
    let t0 = Instant::now();
    for _ in 0..repeats {
        for q in &qs {
            let f = placements(&model, black_box(q));
            let j = point_jacobian(&f, &f.flange_pos);
            sink += j[(0, 0)] + f.flange_pos.x;
        }
    }
    let ns = t0.elapsed().as_secs_f64() * 1e9 / (repeats * qs.len()) as f64;
    println!("{ns:.1} ns per FK + flange Jacobian (checksum {sink:.6})");
}
