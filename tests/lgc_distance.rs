//! LGC with the paper's distance cost on a 3-D point mass (x = [p; v], u = force):
//! the log term makes the cost non-convex, which exercises the η retries. The
//! final mean position must reach the goal.

use crto::lgc::{
    ActionCost, CostSum, CostTerm, Curvature, DistanceCost, Lgc, LgcConfig,
    LinearGaussianController, Ramp, RampKind, SampleSet, Trajectory,
};
use nalgebra::{DMatrix, DVector};

const T: usize = 40;
const DT: f64 = 0.1;

fn step(x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
    let mut next = x.clone();
    for i in 0..3 {
        next[i] += DT * x[3 + i];
        next[3 + i] += DT * u[i] - 0.05 * DT * x[3 + i];
    }
    next
}

struct Lcg(u64);
impl Lcg {
    fn normal(&mut self) -> f64 {
        let mut draw = || {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 + 1.0) / (1u64 << 53) as f64
        };
        let (a, b) = (draw(), draw());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }
}

fn rollouts(c: &LinearGaussianController, rng: &mut Lcg) -> SampleSet {
    let trajs = (0..5)
        .map(|_| {
            let mut x = DVector::from_fn(6, |_, _| 0.01 * rng.normal());
            let (mut xs, mut us) = (vec![], vec![]);
            for t in 0..T {
                let u = c.act(t, &x, &DVector::from_fn(3, |_, _| rng.normal()));
                let next = step(&x, &u) + DVector::from_fn(6, |_, _| 1e-3 * rng.normal());
                xs.push(std::mem::replace(&mut x, next));
                us.push(u);
            }
            Trajectory::new(xs, us).unwrap()
        })
        .collect();
    SampleSet::new(trajs).unwrap()
}

/// Final distance to the goal of the noise-free rollout of the mean controller.
fn final_distance(c: &LinearGaussianController, goal: &DVector<f64>) -> f64 {
    let mut x = DVector::zeros(6);
    for t in 0..T - 1 {
        x = step(&x, &c.act(t, &x, &DVector::zeros(3)));
    }
    (x.rows(0, 3) - goal).norm()
}

/// Runs 8 iterations; returns the final distance before and after.
fn run(curvature: Curvature) -> (f64, f64) {
    let goal = DVector::from_vec(vec![0.5, -0.3, 0.2]);
    let mut selection = DMatrix::zeros(3, 6);
    selection.view_mut((0, 0), (3, 3)).fill_diagonal(1.0);
    let cost = CostSum::new(vec![
        CostTerm::Action(ActionCost::uniform(3, 1e-3)),
        CostTerm::Distance(DistanceCost {
            selection,
            target: goal.clone(),
            weight: 1.0,
            // GPS mjc_example's CostFK (l2 = 10, l1 = 0.1, α = 1e-5) in the paper's naming
            l1: 5.0,
            l2: 0.05,
            alpha: 1e-5,
            ramp: Ramp {
                kind: RampKind::Quadratic,
                final_multiplier: 5.0,
            },
            curvature,
        }),
    ]);
    let initial = LinearGaussianController::new(
        vec![DMatrix::zeros(3, 6); T],
        vec![DVector::zeros(3); T],
        vec![DMatrix::identity(3, 3) * 0.1; T],
    )
    .unwrap();
    let start = final_distance(&initial, &goal);
    let mut lgc = Lgc::new(LgcConfig::default(), initial, cost).unwrap();
    let mut rng = Lcg(42);
    for itr in 0..8 {
        let report = lgc.iterate(&rollouts(lgc.controller(), &mut rng)).unwrap();
        println!(
            "{curvature:?} iteration {itr}: final distance {:.4}, sample cost {:.3}, eta {:.3e}, KL {:.2}/{:.2}, {} passes",
            final_distance(lgc.controller(), &goal),
            report.sample_cost,
            report.eta,
            report.kl,
            report.kl_target,
            report.backward_passes
        );
    }
    (start, final_distance(lgc.controller(), &goal))
}

#[test]
fn distance_cost_drives_the_point_mass_to_the_goal() {
    let (start, exact) = run(Curvature::Exact);
    let (_, clamped) = run(Curvature::NonNegative);
    println!(
        "final distance {start:.3} -> exact Hessian {exact:.4}, non-negative curvature {clamped:.4}"
    );
    assert!(exact < 0.25 * start, "exact: {start} -> {exact}");
    assert!(clamped < 0.02 * start, "non-negative: {start} -> {clamped}");
}
