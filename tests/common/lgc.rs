//! Shared helpers of the lgc integration tests: reading the golden `.npy`
//! files (stored gzip-compressed in `tests/data/gps-lqr/`) and regenerating
//! the golden problem that `tests/data/gps-lqr/PROVENANCE.md` defines.
#![allow(dead_code)]

use std::fs::File;
use std::io::BufReader;

use flate2::read::GzDecoder;

use crto::lgc::{
    ActionCost, CostSum, CostTerm, InitialState, LinearDynamics, LinearGaussianController,
    QuadraticCostModel, Ramp, SampleSet, StateTargetCost, Trajectory, lqr,
};
use nalgebra::{DMatrix, DVector};

/// The golden vectors of GPS on the synthetic LQR problem, one `NAME.npy.gz` each.
pub const GOLDEN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/gps-lqr");
pub const NX: usize = 20;
pub const NU: usize = 4;
pub const HORIZON: usize = 200;
pub const N: usize = 5;
pub const SIGMA0: f64 = 0.01;
pub const SIGMA_W: f64 = 0.01;

/// Shape and row-major data of a golden array.
pub fn load(name: &str) -> (Vec<usize>, Vec<f64>) {
    let path = format!("{GOLDEN}/{name}.npy.gz");
    let file = File::open(&path).unwrap_or_else(|e| panic!("open {path}: {e}"));
    let npy = npyz::NpyFile::new(GzDecoder::new(BufReader::new(file)))
        .unwrap_or_else(|e| panic!("{path}: not a gzip-compressed .npy file: {e}"));
    let shape = npy.shape().iter().map(|&d| d as usize).collect();
    (shape, npy.into_vec::<f64>().expect("f64 data"))
}

pub fn scalar(name: &str) -> f64 {
    let (shape, data) = load(name);
    assert!(shape.is_empty(), "{name} is not a scalar: {shape:?}");
    data[0]
}

pub fn vector(name: &str) -> DVector<f64> {
    let (shape, data) = load(name);
    assert_eq!(shape.len(), 1, "{name}: {shape:?}");
    DVector::from_vec(data)
}

pub fn matrix(name: &str) -> DMatrix<f64> {
    let (shape, data) = load(name);
    assert_eq!(shape.len(), 2, "{name}: {shape:?}");
    DMatrix::from_row_slice(shape[0], shape[1], &data)
}

/// A (T, n) array as T vectors.
pub fn vectors(name: &str) -> Vec<DVector<f64>> {
    let (shape, data) = load(name);
    assert_eq!(shape.len(), 2, "{name}: {shape:?}");
    data.chunks(shape[1])
        .map(DVector::from_column_slice)
        .collect()
}

/// A (T, r, c) array as T matrices.
pub fn matrices(name: &str) -> Vec<DMatrix<f64>> {
    let (shape, data) = load(name);
    assert_eq!(shape.len(), 3, "{name}: {shape:?}");
    data.chunks(shape[1] * shape[2])
        .map(|c| DMatrix::from_row_slice(shape[1], shape[2], c))
        .collect()
}

/// A (N, T, d) array as N × T vectors.
pub fn tensor(name: &str) -> Vec<Vec<DVector<f64>>> {
    let (shape, data) = load(name);
    assert_eq!(shape.len(), 3, "{name}: {shape:?}");
    data.chunks(shape[1] * shape[2])
        .map(|s| s.chunks(shape[2]).map(DVector::from_column_slice).collect())
        .collect()
}

/// max |a − b| / max |b|
pub fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).abs().max() / b.abs().max().max(1e-300)
}

pub fn rel_err_v(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    assert_eq!(a.len(), b.len());
    (a - b).abs().max() / b.abs().max().max(1e-300)
}

/// The golden cost, GPS's CostSum(CostState(wp = 1), CostAction(wu = 1e-2)), in
/// lgc's convention without ½: weights wp/2 and wu/2.
pub fn golden_cost(target: &DVector<f64>) -> CostSum {
    CostSum::new(vec![
        CostTerm::StateTarget(StateTargetCost {
            weights: DVector::from_element(NX, 0.5),
            target: target.clone(),
            ramp: Ramp::default(),
        }),
        CostTerm::Action(ActionCost::uniform(NU, 0.5e-2)),
    ])
}

/// SplitMix64 + Box-Muller normals of PROVENANCE.md, row-major.
pub fn normals(key: u64, n: usize) -> Vec<f64> {
    let out = |j: u64| {
        let mut z = key.wrapping_add(j.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let mut v = Vec::with_capacity(n + 1);
    for i in 0..n.div_ceil(2) as u64 {
        let (a, b) = (out(2 * i + 1), out(2 * i + 2));
        let u1 = ((a >> 11) + 1) as f64 * 2f64.powi(-53);
        let u2 = (b >> 11) as f64 * 2f64.powi(-53);
        let r = (-2.0 * u1.ln()).sqrt();
        let th = 2.0 * std::f64::consts::PI * u2;
        v.push(r * th.cos());
        v.push(r * th.sin());
    }
    v.truncate(n);
    v
}

/// First SplitMix64 output for key 0 (PROVENANCE.md's start-up check).
pub fn splitmix_first() -> u64 {
    let mut z = 0x9E37_79B9_7F4A_7C15u64;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// key(s) = 1000·seed + s with seed 0.
fn key(s: u64) -> u64 {
    s
}

fn normal_matrix(k: u64, r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_row_slice(r, c, &normals(key(k), r * c))
}

/// The synthetic system x_{t+1} = A_t x_t + B_t u_t + c + σ_w w_t.
pub struct Problem {
    pub a: Vec<DMatrix<f64>>,
    pub b: Vec<DMatrix<f64>>,
    pub c: DVector<f64>,
    pub x0_mean: DVector<f64>,
    pub target: DVector<f64>,
}

/// The noise of iteration `itr`: x0 (N × nx), ε (N × T × nu), w (N × (T−1) × nx).
pub struct Noise {
    pub x0: Vec<DVector<f64>>,
    pub eps: Vec<Vec<DVector<f64>>>,
    pub w: Vec<Vec<DVector<f64>>>,
}

fn split(v: Vec<f64>, outer: usize, inner: usize, d: usize) -> Vec<Vec<DVector<f64>>> {
    (0..outer)
        .map(|n| {
            (0..inner)
                .map(|t| DVector::from_column_slice(&v[(n * inner + t) * d..][..d]))
                .collect()
        })
        .collect()
}

pub fn noise(itr: u64) -> Noise {
    let base = 100 + 10 * itr;
    let x0 = normals(key(base), N * NX)
        .chunks(NX)
        .map(DVector::from_column_slice)
        .collect();
    Noise {
        x0,
        eps: split(normals(key(base + 1), N * HORIZON * NU), N, HORIZON, NU),
        w: split(
            normals(key(base + 2), N * (HORIZON - 1) * NX),
            N,
            HORIZON - 1,
            NX,
        ),
    }
}

pub fn problem() -> Problem {
    let g = normal_matrix(1, NX, NX);
    let s = (&g - g.transpose()) / (2.0 * NX as f64).sqrt();
    let h = normal_matrix(2, NX, NX) / (NX as f64).sqrt();
    let e1 = normal_matrix(3, NX, NX) / (NX as f64).sqrt();
    let e2 = normal_matrix(4, NX, NX) / (NX as f64).sqrt();
    let a_base = (DMatrix::identity(NX, NX) + s * 0.1) * 0.98 + h * 0.02;
    let b_base = normal_matrix(5, NX, NU) * 0.1;
    let fb = normal_matrix(6, NX, NU) * 0.05;
    let phase = |t: usize| 2.0 * std::f64::consts::PI * t as f64 / HORIZON as f64;
    Problem {
        a: (0..HORIZON)
            .map(|t| &a_base + (&e1 * phase(t).cos() + &e2 * phase(t).sin()) * 0.02)
            .collect(),
        b: (0..HORIZON)
            .map(|t| &b_base + &fb * phase(t).sin())
            .collect(),
        c: DVector::from_vec(normals(key(7), NX)) * 0.01,
        x0_mean: DVector::from_vec(normals(key(8), NX)),
        target: DVector::from_vec(normals(key(9), NX)) * 0.5,
    }
}

impl Problem {
    /// N rollouts of `controller` with the given noise.
    pub fn sample(&self, controller: &LinearGaussianController, noise: &Noise) -> SampleSet {
        let trajs = (0..N)
            .map(|n| {
                let mut x = &self.x0_mean + &noise.x0[n] * SIGMA0;
                let (mut xs, mut us) = (Vec::new(), Vec::new());
                for t in 0..HORIZON {
                    let u = controller.act(t, &x, &noise.eps[n][t]);
                    if t + 1 < HORIZON {
                        let next =
                            &self.a[t] * &x + &self.b[t] * &u + &self.c + &noise.w[n][t] * SIGMA_W;
                        xs.push(std::mem::replace(&mut x, next));
                    } else {
                        xs.push(x.clone());
                    }
                    us.push(u);
                }
                Trajectory::new(xs, us).unwrap()
            })
            .collect();
        SampleSet::new(trajs).unwrap()
    }

    /// The true dynamics as an lgc model.
    pub fn true_dynamics(&self) -> (LinearDynamics, InitialState) {
        let mut fm = Vec::new();
        for t in 0..HORIZON {
            let mut f = DMatrix::zeros(NX, NX + NU);
            if t + 1 < HORIZON {
                f.columns_mut(0, NX).copy_from(&self.a[t]);
                f.columns_mut(NX, NU).copy_from(&self.b[t]);
            }
            fm.push(f);
        }
        let mut fv = vec![self.c.clone(); HORIZON];
        fv[HORIZON - 1].fill(0.0);
        let mut covar = vec![DMatrix::identity(NX, NX) * SIGMA_W * SIGMA_W; HORIZON];
        covar[HORIZON - 1].fill(0.0);
        let initial = InitialState {
            mean: self.x0_mean.clone(),
            covar: DMatrix::identity(NX, NX) * SIGMA0 * SIGMA0,
        };
        (LinearDynamics { fm, fv, covar }, initial)
    }

    /// The exact expected cost of `controller` on the true system (the cost is
    /// quadratic, so the Laplace formula of the forward pass is exact).
    pub fn exact_cost(&self, controller: &LinearGaussianController) -> f64 {
        let (dynamics, initial) = self.true_dynamics();
        let zero = Trajectory::new(
            vec![DVector::zeros(NX); HORIZON],
            vec![DVector::zeros(NU); HORIZON],
        )
        .unwrap();
        let set = SampleSet::new(vec![zero]).unwrap();
        let (model, _) = QuadraticCostModel::expand(&golden_cost(&self.target), &set);
        lqr::estimate_cost(controller, &dynamics, &initial, &model)
    }
}

/// GPS `init_pd` with pos_gains 0 and init_var 1: K = 0, k = 0, Σ = I.
pub fn initial_controller() -> LinearGaussianController {
    LinearGaussianController::new(
        vec![DMatrix::zeros(NU, NX); HORIZON],
        vec![DVector::zeros(NU); HORIZON],
        vec![DMatrix::identity(NU, NU); HORIZON],
    )
    .unwrap()
}

/// The iteration-0 samples as dumped.
pub fn golden_samples() -> SampleSet {
    let xs = tensor("it0_X");
    let us = tensor("it0_U");
    SampleSet::new(
        xs.into_iter()
            .zip(us)
            .map(|(x, u)| Trajectory::new(x, u).unwrap())
            .collect(),
    )
    .unwrap()
}
