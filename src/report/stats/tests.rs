//! Every interval here is checked against the exact bootstrap distribution:
//! with n values there are n^n equally likely ordered resamples, so the
//! exact percentile bounds are known, by hand for the small fixtures and by
//! enumeration for the others. B = 10 000 resamples estimate the
//! distribution function within about 0.0016 (one standard deviation) at
//! the 2.5 % tail; each fixture keeps its exact distribution function at
//! least 0.005 away from 0.025 and 0.975 around the bound (asserted), so a
//! correct bootstrap must land on the exact atom.

use super::*;

fn boot() -> Bootstrap {
    Bootstrap::default()
}

/// The exact percentile bounds of the bootstrap mean of `values` (all
/// n^n resamples), and the smallest distance of the exact distribution
/// function from the two tail levels at the atoms just below and at each
/// bound.
fn exact_bounds(values: &[f64]) -> (f64, f64, f64) {
    let n = values.len();
    let total = n.pow(n as u32);
    let mut means = Vec::with_capacity(total);
    for code in 0..total {
        let (mut c, mut sum) = (code, 0.0);
        for _ in 0..n {
            sum += values[c % n];
            c /= n;
        }
        means.push(sum / n as f64);
    }
    means.sort_by(f64::total_cmp);
    // Atoms and their distribution function F(atom) = P(mean <= atom).
    let mut atoms: Vec<(f64, f64)> = Vec::new();
    for (i, &m) in means.iter().enumerate() {
        let cdf = (i + 1) as f64 / total as f64;
        match atoms.last_mut() {
            Some(last) if (last.0 - m).abs() < 1e-12 => last.1 = cdf,
            _ => atoms.push((m, cdf)),
        }
    }
    let quantile = |q: f64| atoms.iter().position(|&(_, cdf)| cdf >= q).unwrap();
    let (lo, hi) = (quantile(0.025), quantile(0.975));
    let mut margin = f64::INFINITY;
    for (i, q) in [(lo, 0.025), (hi, 0.975)] {
        margin = margin.min(atoms[i].1 - q);
        if i > 0 {
            margin = margin.min(q - atoms[i - 1].1);
        }
    }
    (atoms[lo].0, atoms[hi].0, margin)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn quantile_ranks_are_the_inverse_distribution_function() {
    assert_eq!(quantile_rank(0.025, 10_000), 250);
    assert_eq!(quantile_rank(0.975, 10_000), 9_750);
    assert_eq!(quantile_rank(0.025, 40), 1);
    assert_eq!(quantile_rank(0.025, 41), 2);
    assert_eq!(quantile_rank(0.975, 40), 39);
    assert_eq!(quantile_rank(0.0001, 10), 1);
    assert_eq!(quantile_rank(1.0, 10), 10);
}

#[test]
fn resample_indices_are_uniform() {
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    let mut counts = [0usize; 3];
    for _ in 0..30_000 {
        counts[index(&mut rng, 3)] += 1;
    }
    // Each count is 10 000 +- 82 (one sd); 400 is about 5 sd.
    for c in counts {
        assert!((9_600..=10_400).contains(&c), "{counts:?}");
    }
    assert!((0..100).all(|_| index(&mut rng, 1) == 0));
}

#[test]
fn hand_computed_interval_of_three_zeros_and_a_one() {
    // The resample mean is K/4, K ~ Binomial(4, 1/4): P(K = 0) = 81/256
    // >= 0.025, so the lower bound is 0; P(K <= 2) = 243/256 = 0.949 <
    // 0.975 <= P(K <= 3) = 255/256, so the upper bound is 3/4.
    let e = mean_ci(&[0.0, 0.0, 1.0, 0.0], &boot()).unwrap();
    assert_eq!(e.n, 4);
    assert!(close(e.mean, 0.25));
    assert_eq!((e.lo, e.hi), (0.0, 0.75), "{e:?}");
    assert_eq!(e.to_string(), "0.250 [0.000, 0.750]");
}

#[test]
fn three_values_give_their_extremes() {
    // Each extreme resample (all three draws the same value) has
    // probability 1/27 = 0.037 > 0.025, so the bounds are min and max.
    let e = mean_ci(&[2.0, 6.0, 1.0], &boot()).unwrap();
    assert!(close(e.mean, 3.0));
    assert_eq!((e.lo, e.hi), (1.0, 6.0));
    let one = mean_ci(&[0.4], &boot()).unwrap();
    assert_eq!((one.n, one.mean, one.lo, one.hi), (1, 0.4, 0.4, 0.4));
}

#[test]
fn bounds_match_the_exact_enumeration() {
    for values in [
        vec![1.0, 2.0, 4.0, 8.0],
        vec![0.0, 0.2, 0.2, 1.0],
        vec![0.0, 0.0, 1.0, 1.0, 1.0],
    ] {
        let (lo, hi, margin) = exact_bounds(&values);
        assert!(margin > 0.005, "{values:?}: fixture too close to a tail");
        let e = mean_ci(&values, &boot()).unwrap();
        assert!(
            close(e.lo, lo) && close(e.hi, hi),
            "{values:?}: {e:?} vs [{lo}, {hi}]"
        );
        assert!(e.lo > values.iter().cloned().fold(f64::INFINITY, f64::min));
        assert!(e.lo <= e.mean && e.mean <= e.hi);
    }
}

#[test]
fn same_input_same_interval_and_settings_are_checked() {
    let v = [0.3, 0.9, 0.1, 0.4, 0.8, 0.5];
    assert_eq!(mean_ci(&v, &boot()).unwrap(), mean_ci(&v, &boot()).unwrap());
    let cases: [(Vec<f64>, Bootstrap, StatsError); 4] = [
        (vec![], boot(), StatsError::Empty),
        (
            vec![1.0, f64::NAN],
            boot(),
            StatsError::NotFinite {
                index: 1,
                value: f64::NAN,
            },
        ),
        (
            vec![1.0],
            Bootstrap {
                resamples: 0,
                ..boot()
            },
            StatsError::Settings("resamples must be at least 1"),
        ),
        (
            vec![1.0],
            Bootstrap {
                level: 1.0,
                ..boot()
            },
            StatsError::Settings("level must lie strictly between 0 and 1"),
        ),
    ];
    for (values, b, want) in cases {
        let got = mean_ci(&values, &b).unwrap_err();
        // NaN != NaN, so compare the messages.
        assert_eq!(got.to_string(), want.to_string());
    }
}

#[test]
fn paired_difference_matches_seeds() {
    let a = [(1, 0.9), (2, 0.8), (3, 0.7), (5, 0.1)];
    let b = [(3, 0.5), (2, 0.8), (1, 0.5), (4, 0.0)];
    let p = paired_difference(&a, &b, &boot()).unwrap();
    assert_eq!(p.seeds, vec![1, 2, 3]);
    assert!(close(p.differences[0], 0.4) && close(p.differences[1], 0.0));
    assert!(close(p.differences[2], 0.2));
    // Three differences 0.4, 0, 0.2: mean 0.2, bounds their extremes.
    assert!(close(p.estimate.mean, 0.2));
    assert!(close(p.estimate.lo, 0.0) && close(p.estimate.hi, 0.4));
    assert_eq!((p.only_a, p.only_b), (vec![5], vec![4]));
}

#[test]
fn pairing_removes_what_the_seeds_share() {
    // The seeds differ a lot, the methods by exactly 0.1 on each: the
    // paired interval is the single point 0.1, while the two means' own
    // intervals overlap widely.
    let b: Vec<(u64, f64)> = [0.1, 0.5, 0.2, 0.8, 0.3]
        .iter()
        .enumerate()
        .map(|(i, &v)| (i as u64 + 1, v))
        .collect();
    let a: Vec<(u64, f64)> = b.iter().map(|&(s, v)| (s, v + 0.1)).collect();
    let p = paired_difference(&a, &b, &boot()).unwrap();
    assert!(
        close(p.estimate.lo, 0.1) && close(p.estimate.hi, 0.1),
        "{p:?}"
    );
    let values = |r: &[(u64, f64)]| r.iter().map(|x| x.1).collect::<Vec<_>>();
    let (ea, eb) = (
        mean_ci(&values(&a), &boot()).unwrap(),
        mean_ci(&values(&b), &boot()).unwrap(),
    );
    assert!(ea.lo < eb.hi, "{ea:?} {eb:?}");
}

#[test]
fn paired_difference_refuses_bad_runs() {
    let e = paired_difference(&[(1, 0.0), (1, 1.0)], &[(1, 0.0)], &boot()).unwrap_err();
    assert_eq!(e, StatsError::DuplicateSeed { seed: 1 });
    let e = paired_difference(&[(1, 0.0)], &[(2, 0.0)], &boot()).unwrap_err();
    assert_eq!(e, StatsError::NoCommonSeed);
    let e = paired_difference(&[(1, 0.0)], &[(1, f64::INFINITY)], &boot()).unwrap_err();
    assert_eq!(
        e,
        StatsError::NotFinite {
            index: 0,
            value: f64::INFINITY
        }
    );
}

#[test]
fn auc_is_the_mean_success_over_iterations() {
    assert!(close(success_auc(&[0.0, 0.5, 1.0, 1.0]).unwrap(), 0.625));
    assert!(close(success_auc(&[1.0; 7]).unwrap(), 1.0));
    assert!(close(success_auc(&[0.2]).unwrap(), 0.2));
    assert_eq!(success_auc(&[]).unwrap_err(), StatsError::Empty);
    assert_eq!(
        success_auc(&[0.5, 1.2]).unwrap_err(),
        StatsError::NotARate {
            iteration: 2,
            value: 1.2
        }
    );
    assert!(success_auc(&[0.5, -0.1]).is_err());
}

#[test]
fn iterations_to_counts_from_one_and_includes_the_threshold() {
    assert_eq!(iterations_to(&[0.2, 0.9, 1.0], 0.9).unwrap(), Some(2));
    assert_eq!(iterations_to(&[1.0, 0.0], 0.9).unwrap(), Some(1));
    assert_eq!(iterations_to(&[0.89, 0.899], 0.9).unwrap(), None);
    assert_eq!(iterations_to_censored(&[0.89, 0.899], 0.9).unwrap(), 3.0);
    assert_eq!(iterations_to_censored(&[0.0, 0.0, 0.95], 0.9).unwrap(), 3.0);
    assert!(iterations_to(&[], 0.9).is_err());
}

#[test]
fn iterations_to_over_seeds_reports_reached_and_censored() {
    let curves: [&[f64]; 4] = [
        &[0.0, 1.0, 1.0],
        &[1.0, 1.0, 1.0],
        &[0.0, 0.0, 0.0],
        &[0.0, 0.2, 0.95],
    ];
    let it = iterations_to_over_seeds(&curves, 0.9, &boot()).unwrap();
    assert_eq!(it.per_seed, vec![Some(2), Some(1), None, Some(3)]);
    assert_eq!((it.reached_count, it.seeds()), (3, 4));
    // Reached: 2, 1, 3 -> mean 2, bounds the extremes (n = 3).
    let r = it.reached.unwrap();
    assert_eq!((r.n, r.lo, r.hi), (3, 1.0, 3.0));
    assert!(close(r.mean, 2.0));
    // Censored: 2, 1, 4 (N + 1), 3. Over the 256 resamples of {1, 2, 3, 4}
    // P(mean <= 1.25) = 5/256 = 0.0195 < 0.025 <= P(mean <= 1.5) =
    // 15/256 = 0.0586, so the bounds are 1.5 and (by symmetry) 3.5.
    assert_eq!(exact_bounds(&[2.0, 1.0, 4.0, 3.0]).0, 1.5);
    let c = it.censored;
    assert_eq!((c.n, c.lo, c.hi), (4, 1.5, 3.5));
    assert!(close(c.mean, 2.5));
    assert_eq!(
        it.to_string(),
        "2.000 [1.000, 3.000] (3/4 reached; mean over those; never-reached as N+1: \
         2.500 [1.500, 3.500])"
    );
    let all = iterations_to_over_seeds(&curves[..2], 0.9, &boot()).unwrap();
    assert_eq!(all.to_string(), "1.500 [1.000, 2.000] (2/2 reached)");
    let none = iterations_to_over_seeds(&curves[2..3], 0.9, &boot()).unwrap();
    assert_eq!(none.to_string(), "never (0/1 reached)");
    assert_eq!(none.censored.mean, 4.0);
    assert!(iterations_to_over_seeds(&[], 0.9, &boot()).is_err());
}
