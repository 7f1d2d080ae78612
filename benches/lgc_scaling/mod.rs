//! `cargo bench --bench lgc -- --scaling`: one LGC iteration's time (buffer
//! full) against the GMM buffer's size, the clusters K, the horizon T and the
//! state dimension, each swept from the golden problem's settings with the
//! others held, and the growth exponent fitted to each sweep (the slope of
//! log time on log size).
//!
//! The problems are the golden problem's kind (a slowly varying stable linear
//! system, quadratic cost, N = 5 rollouts an iteration) at any size, drawn
//! with the golden problem's SplitMix64 normals.

use std::time::{Duration, Instant};

const MS: f64 = 1e3;

use crto::lgc::{
    ActionCost, CostSum, CostTerm, Lgc, LgcConfig, LinearGaussianController, Ramp, SampleSet,
    StateTargetCost, Trajectory,
};
use nalgebra::{DMatrix, DVector};

use super::common::normals;

const N: usize = 5;
const NU: usize = 4;

/// One point of a sweep.
#[derive(Debug, Clone, Copy)]
struct Size {
    /// trajectories the GMM buffer keeps (`max_samples`)
    buffer: usize,
    clusters: usize,
    horizon: usize,
    nx: usize,
}

const BASE: Size = Size {
    buffer: 20,
    clusters: 20,
    horizon: 200,
    nx: 20,
};

struct System {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    x0: DVector<f64>,
    size: Size,
}

impl System {
    fn new(size: Size) -> System {
        let nx = size.nx;
        let normal = |k: u64, r: usize, c: usize| {
            DMatrix::from_row_slice(r, c, &normals(1000 * nx as u64 + k, r * c))
        };
        let g = normal(1, nx, nx);
        let skew = (&g - g.transpose()) / (2.0 * nx as f64).sqrt();
        let a = (DMatrix::identity(nx, nx) + skew * 0.1) * 0.98
            + normal(2, nx, nx) * (0.02 / (nx as f64).sqrt());
        System {
            a,
            b: normal(3, nx, NU) * 0.1,
            x0: DVector::from_vec(normals(1000 * nx as u64 + 4, nx)),
            size,
        }
    }

    /// N noisy rollouts of `controller` (noise drawn from `key`).
    fn sample(&self, controller: &LinearGaussianController, key: u64) -> SampleSet {
        let (nx, horizon) = (self.size.nx, self.size.horizon);
        let trajectories = (0..N)
            .map(|n| {
                let key = 1_000_000 * key + 1000 * n as u64;
                let eps = normals(key, horizon * NU);
                let w = normals(key + 1, horizon * nx);
                let mut x = &self.x0 + DVector::from_vec(normals(key + 2, nx)) * 0.01;
                let (mut xs, mut us) = (Vec::new(), Vec::new());
                for t in 0..horizon {
                    let u =
                        controller.act(t, &x, &DVector::from_column_slice(&eps[t * NU..][..NU]));
                    let next = &self.a * &x
                        + &self.b * &u
                        + DVector::from_column_slice(&w[t * nx..][..nx]) * 0.01;
                    xs.push(std::mem::replace(&mut x, next));
                    us.push(u);
                }
                Trajectory::new(xs, us).expect("shapes agree")
            })
            .collect();
        SampleSet::new(trajectories).expect("N >= 2")
    }
}

/// One timed iteration with the buffer full (the median of 3 by total).
struct Timed {
    points: usize,
    total: Duration,
    em_steps: usize,
    /// one EM step: the GMM update's time over its steps
    em_step: Duration,
    /// the rest: dynamics fit, cost expansion, η search
    rest: Duration,
}

fn time(size: Size) -> Timed {
    let system = System::new(size);
    let (nx, horizon) = (size.nx, size.horizon);
    let mut config = LgcConfig::default();
    config.gmm.max_samples = size.buffer;
    config.gmm.max_clusters = size.clusters;
    // Room for K clusters at every buffer size swept.
    config.gmm.min_samples_per_cluster = 10;
    let cost = CostSum::new(vec![
        CostTerm::StateTarget(StateTargetCost {
            weights: DVector::from_element(nx, 0.5),
            target: DVector::from_vec(normals(1000 * nx as u64 + 5, nx)) * 0.5,
            ramp: Ramp::default(),
        }),
        CostTerm::Action(ActionCost::uniform(NU, 0.5e-2)),
    ]);
    let controller = LinearGaussianController::new(
        vec![DMatrix::zeros(NU, nx); horizon],
        vec![DVector::zeros(NU); horizon],
        vec![DMatrix::identity(NU, NU); horizon],
    )
    .expect("shapes agree");
    let mut lgc = Lgc::new(config, controller, cost).expect("a valid config");
    let fill = size.buffer.div_ceil(N) as u64;
    for itr in 0..fill {
        let samples = system.sample(lgc.controller(), itr);
        lgc.iterate(&samples).expect("warm-up iteration");
    }
    let samples = system.sample(lgc.controller(), fill);
    let mut runs: Vec<Timed> = (0..3)
        .map(|_| {
            let mut state = lgc.clone();
            let clock = Instant::now();
            let report = state.iterate(&samples).expect("timed iteration");
            let total = clock.elapsed();
            let steps = report.em_iterations.max(1);
            Timed {
                points: lgc.prior().points(),
                total,
                em_steps: report.em_iterations,
                em_step: report.timings.gmm / steps as u32,
                rest: total.saturating_sub(report.timings.gmm),
            }
        })
        .collect();
    runs.sort_by_key(|r| r.total);
    runs.swap_remove(1)
}

/// Least-squares slope of log y on log x.
fn exponent(points: &[(f64, f64)]) -> f64 {
    let logs: Vec<(f64, f64)> = points.iter().map(|(x, y)| (x.ln(), y.ln())).collect();
    let n = logs.len() as f64;
    let (mx, my) = (
        logs.iter().map(|p| p.0).sum::<f64>() / n,
        logs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = logs.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = logs.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    sxy / sxx
}

/// Prints the four sweeps as Markdown tables (`docs/performance.md`).
pub fn run() {
    let threads = rayon::current_num_threads();
    println!(
        "LGC iteration, buffer full, median of 3, {threads} threads; the others at the \
         golden problem's settings (buffer 20 trajectories, K {}, T {}, nx {}, nu {NU}, N {N})\n",
        BASE.clusters, BASE.horizon, BASE.nx
    );
    type Sweep = (&'static str, &'static str, Vec<Size>);
    let sweeps: [Sweep; 4] = [
        (
            "buffer size",
            "points",
            [3, 5, 10, 20, 40]
                .map(|buffer| Size { buffer, ..BASE })
                .to_vec(),
        ),
        (
            "clusters",
            "K",
            [5, 10, 20, 40]
                .map(|clusters| Size { clusters, ..BASE })
                .to_vec(),
        ),
        (
            "horizon",
            "T",
            [100, 200, 400]
                .map(|horizon| Size { horizon, ..BASE })
                .to_vec(),
        ),
        (
            "state dimension",
            "nx",
            [14, 23, 40].map(|nx| Size { nx, ..BASE }).to_vec(),
        ),
    ];
    for (what, unit, sizes) in sweeps {
        println!(
            "| {what}: {unit} | iteration (ms) | EM steps | one EM step (ms) | rest of the iteration (ms) |\n\
             |---:|---:|---:|---:|---:|"
        );
        let (mut total, mut step, mut rest) = (Vec::new(), Vec::new(), Vec::new());
        for size in sizes {
            let t = time(size);
            let x = match unit {
                "points" => t.points,
                "K" => size.clusters,
                "T" => size.horizon,
                _ => size.nx,
            } as f64;
            let ms = |d: Duration| d.as_secs_f64() * MS;
            println!(
                "| {x} | {:.1} | {} | {:.2} | {:.1} |",
                ms(t.total),
                t.em_steps,
                ms(t.em_step),
                ms(t.rest)
            );
            total.push((x, ms(t.total)));
            step.push((x, ms(t.em_step)));
            rest.push((x, ms(t.rest)));
        }
        println!(
            "\ngrowth exponents ({what}): iteration {:.2}, EM step {:.2}, rest {:.2}\n",
            exponent(&total),
            exponent(&step),
            exponent(&rest)
        );
    }
}
