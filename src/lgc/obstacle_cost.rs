//! A collision-aware cost term: a smooth penalty on a point of the state
//! (the TCP) coming within a margin of axis-aligned boxes (the obstacles).
//!
//! ℓ = w Σ_b max(0, m − sd_b(p))², with p = x[position..position + 3] and
//! sd_b the signed distance from p to box b (negative inside). It is a
//! *surrogate* for the arm's contacts: it sees one point, so its margin m
//! must cover the hand's size around that point.
//!
//! Value and gradient are exact. The Hessian is the Gauss-Newton one,
//! 2w ∇sd ∇sdᵀ per active box: exact where the nearest feature is a face
//! (sd is linear there); at an edge or corner it drops sd's own curvature,
//! a term −2w(m − sd)(I − n nᵀ)/r that is negative semi-definite, so the
//! model stays positive semi-definite (checked against finite differences
//! in the tests).

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use super::cost::{Cost, StepCost};
pub use crate::types::Aabb;

/// The signed distance from `p` to the box `b` and its gradient (unit
/// length; inside, the normal of the nearest face).
pub fn signed_distance(b: &Aabb, p: [f64; 3]) -> (f64, [f64; 3]) {
    let q: [f64; 3] = std::array::from_fn(|i| (p[i] - b.center[i]).abs() - b.half[i]);
    let sign: [f64; 3] = std::array::from_fn(|i| if p[i] >= b.center[i] { 1.0 } else { -1.0 });
    let outside: [f64; 3] = q.map(|v| v.max(0.0));
    let r = (outside[0].powi(2) + outside[1].powi(2) + outside[2].powi(2)).sqrt();
    if r > 0.0 {
        (r, std::array::from_fn(|i| sign[i] * outside[i] / r))
    } else {
        // Inside: the nearest face is the axis with the largest q.
        let axis = (0..3).max_by(|&a, &c| q[a].total_cmp(&q[c])).unwrap_or(0);
        let mut g = [0.0; 3];
        g[axis] = sign[axis];
        (q[axis], g)
    }
}

/// ℓ = w Σ_b max(0, m − sd_b(p))² (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleCost {
    /// Index of the point's x coordinate in the state (y and z follow).
    pub position: usize,
    pub boxes: Vec<Aabb>,
    /// m (m): the penalty starts this far from a box.
    pub margin: f64,
    /// w
    pub weight: f64,
}

impl Cost for ObstacleCost {
    fn add_step(
        &self,
        _t: usize,
        _h: usize,
        x: &DVector<f64>,
        _u: &DVector<f64>,
        out: &mut StepCost,
    ) {
        if self.weight == 0.0 {
            return;
        }
        let k = self.position;
        let p = [x[k], x[k + 1], x[k + 2]];
        for b in &self.boxes {
            let (sd, n) = signed_distance(b, p);
            let gap = self.margin - sd;
            if gap <= 0.0 {
                continue;
            }
            out.l += self.weight * gap * gap;
            for i in 0..3 {
                out.lx[k + i] -= 2.0 * self.weight * gap * n[i];
                for j in 0..3 {
                    out.lxx[(k + i, k + j)] += 2.0 * self.weight * n[i] * n[j];
                }
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // 3 x 3 index loops read as the maths
mod tests {
    use super::*;

    fn board() -> Aabb {
        Aabb {
            center: [0.5, 0.57, 0.5125],
            half: [0.38, 0.14, 0.0075],
        }
    }

    fn cost() -> ObstacleCost {
        ObstacleCost {
            position: 2,
            boxes: vec![board()],
            margin: 0.05,
            weight: 100.0,
        }
    }

    fn eval(c: &ObstacleCost, p: [f64; 3]) -> StepCost {
        let mut x = DVector::zeros(6);
        x.rows_mut(2, 3).copy_from_slice(&p);
        let mut out = StepCost::zeros(6, 1);
        c.add_step(0, 1, &x, &DVector::zeros(1), &mut out);
        out
    }

    /// Central differences of the value (against lx) and of lx (against lxx).
    fn fd(c: &ObstacleCost, p: [f64; 3]) -> ([f64; 3], [[f64; 3]; 3]) {
        let eps = 1e-7;
        let mut g = [0.0; 3];
        let mut h = [[0.0; 3]; 3];
        for i in 0..3 {
            let (mut pp, mut pm) = (p, p);
            pp[i] += eps;
            pm[i] -= eps;
            let (a, b) = (eval(c, pp), eval(c, pm));
            g[i] = (a.l - b.l) / (2.0 * eps);
            for j in 0..3 {
                h[j][i] = (a.lx[2 + j] - b.lx[2 + j]) / (2.0 * eps);
            }
        }
        (g, h)
    }

    #[test]
    fn signed_distance_is_exact_outside_inside_and_at_a_corner() {
        let b = board();
        // 3 cm above the top face.
        let (d, n) = signed_distance(&b, [0.5, 0.6, 0.55]);
        assert!((d - 0.03).abs() < 1e-12 && n == [0.0, 0.0, 1.0]);
        // 2 mm inside, nearest the bottom face.
        let (d, n) = signed_distance(&b, [0.5, 0.6, 0.507]);
        assert!((d + 0.002).abs() < 1e-12 && n == [0.0, 0.0, -1.0]);
        // 3 cm in front of the front edge (y) and 4 cm above it: r = 5 cm.
        let (d, n) = signed_distance(&b, [0.5, 0.43 - 0.03, 0.52 + 0.04]);
        assert!((d - 0.05).abs() < 1e-12);
        assert!((n[1] + 0.6).abs() < 1e-12 && (n[2] - 0.8).abs() < 1e-12);
    }

    #[test]
    fn value_gradient_and_face_hessian_match_finite_differences() {
        let c = cost();
        // Near the top face (outside), inside the board, and below it.
        for p in [[0.4, 0.6, 0.55], [0.4, 0.6, 0.515], [0.3, 0.55, 0.48]] {
            let out = eval(&c, p);
            assert!(out.l > 0.0, "{p:?} is within the margin");
            let (g, h) = fd(&c, p);
            for i in 0..3 {
                assert!((g[i] - out.lx[2 + i]).abs() < 1e-5, "{p:?} lx[{i}]");
                for j in 0..3 {
                    assert!(
                        (h[i][j] - out.lxx[(2 + i, 2 + j)]).abs() < 1e-4,
                        "{p:?} lxx[{i},{j}] {} vs {}",
                        h[i][j],
                        out.lxx[(2 + i, 2 + j)]
                    );
                }
            }
        }
    }

    #[test]
    fn at_an_edge_the_gradient_is_exact_and_the_hessian_is_gauss_newton() {
        let c = cost();
        // 2 cm in front of and 2 cm above the board's front edge.
        let p = [0.5, 0.41, 0.54];
        let out = eval(&c, p);
        let (g, h) = fd(&c, p);
        for i in 0..3 {
            assert!((g[i] - out.lx[2 + i]).abs() < 1e-5);
        }
        // The dropped part, exact minus Gauss-Newton, is negative semi-definite.
        let diff = nalgebra::Matrix3::from_fn(|i, j| h[i][j] - out.lxx[(2 + i, 2 + j)]);
        let sym = (diff + diff.transpose()) * 0.5;
        let eig = sym.symmetric_eigenvalues();
        assert!(eig.iter().all(|&e| e < 1e-4), "{eig:?}");
        assert!(
            eig.iter().any(|&e| e < -1.0),
            "the edge's curvature is dropped: {eig:?}"
        );
    }

    #[test]
    fn far_from_every_box_the_term_is_zero() {
        let out = eval(&cost(), [0.4, 0.2, 0.3]);
        assert_eq!(out.l, 0.0);
        assert!(out.lx.iter().all(|&v| v == 0.0));
    }
}
