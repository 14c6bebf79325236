//! Table-driven metric cases with hand-computed values.

use eval::{
    Accumulator, EvalError, Forecast, Grouped, MISS_THRESHOLD_M, degradation_percent, evaluate,
};
use frenet::Point2;

fn line(points: &[(f64, f64)]) -> Vec<Point2> {
    points.iter().map(|&(x, y)| Point2::new(x, y)).collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

/// Ground truth: straight along x, 1 m per step, 3 steps.
fn gt() -> Vec<Point2> {
    line(&[(1.0, 0.0), (2.0, 0.0), (3.0, 0.0)])
}

#[test]
fn cases() {
    struct Case {
        name: &'static str,
        modes: Vec<Vec<Point2>>,
        probs: Option<Vec<f64>>,
        k: usize,
        gt: Vec<Point2>,
        best: usize,
        min_ade: f64,
        min_fde: f64,
        miss: bool,
        brier: Option<f64>,
    }
    let stationary_gt = line(&[(5.0, 5.0), (5.0, 5.0), (5.0, 5.0)]);
    let cases = vec![
        Case {
            name: "exact prediction",
            modes: vec![gt()],
            probs: None,
            k: 6,
            gt: gt(),
            best: 0,
            min_ade: 0.0,
            min_fde: 0.0,
            miss: false,
            brier: None,
        },
        Case {
            name: "stationary: constant offset 3-4-5",
            modes: vec![line(&[(8.0, 9.0), (8.0, 9.0), (8.0, 9.0)])],
            probs: None,
            k: 6,
            gt: stationary_gt.clone(),
            best: 0,
            min_ade: 5.0,
            min_fde: 5.0,
            miss: true,
            brier: None,
        },
        Case {
            name: "diagonal drift: errors 1, 2, 3 along the diagonal",
            modes: vec![line(&[
                (1.0 + 0.5f64.sqrt(), 0.5f64.sqrt()),
                (2.0 + 2.0f64.sqrt(), 2.0f64.sqrt()),
                (3.0 + 4.5f64.sqrt(), 4.5f64.sqrt()),
            ])],
            probs: None,
            k: 1,
            gt: gt(),
            best: 0,
            min_ade: 2.0,
            min_fde: 3.0,
            miss: true,
            brier: None,
        },
        Case {
            // Mode 0: ADE 0.5 but FDE 1.5; mode 1: ADE 1.0, FDE 1.0 -> j* = 1,
            // minADE is mode 1's ADE (1.0), not the smallest ADE (0.5).
            name: "minADE is the ADE of the min-FDE mode",
            modes: vec![
                line(&[(1.0, 0.0), (2.0, 0.0), (3.0, 1.5)]),
                line(&[(1.0, 1.0), (2.0, 1.0), (3.0, 1.0)]),
            ],
            probs: None,
            k: 6,
            gt: gt(),
            best: 1,
            min_ade: 1.0,
            min_fde: 1.0,
            miss: false,
            brier: None,
        },
        Case {
            name: "ties: the first minimum wins",
            modes: vec![
                line(&[(1.0, 2.0), (2.0, 2.0), (3.0, 1.0)]),
                line(&[(1.0, 0.0), (2.0, 0.0), (3.0, -1.0)]),
            ],
            probs: None,
            k: 6,
            gt: gt(),
            best: 0,
            min_ade: 5.0 / 3.0,
            min_fde: 1.0,
            miss: false,
            brier: None,
        },
        Case {
            name: "without probabilities only the first K count",
            modes: vec![line(&[(1.0, 3.0), (2.0, 3.0), (3.0, 3.0)]), gt()],
            probs: None,
            k: 1,
            gt: gt(),
            best: 0,
            min_ade: 3.0,
            min_fde: 3.0,
            miss: true,
            brier: None,
        },
        Case {
            name: "K larger than the number of trajectories uses them all",
            modes: vec![
                line(&[(1.0, 3.0), (2.0, 3.0), (3.0, 3.0)]),
                line(&[(1.0, 0.0), (2.0, 0.0), (3.0, 2.0)]),
            ],
            probs: None,
            k: 6,
            gt: gt(),
            best: 1,
            min_ade: 2.0 / 3.0,
            min_fde: 2.0,
            miss: false, // exactly 2.0 is not a miss
            brier: None,
        },
        Case {
            // Probabilities 0.1, 0.6, 0.3 with K = 2: modes 1 and 2 are kept and
            // renormalised to 2/3 and 1/3; mode 0 (exact) is dropped.
            name: "probabilities select the top K and are renormalised",
            modes: vec![
                gt(),
                line(&[(1.0, 1.0), (2.0, 1.0), (3.0, 1.0)]),
                line(&[(1.0, 0.5), (2.0, 0.5), (3.0, 0.5)]),
            ],
            probs: Some(vec![0.1, 0.6, 0.3]),
            k: 2,
            gt: gt(),
            best: 2,
            min_ade: 0.5,
            min_fde: 0.5,
            miss: false,
            brier: Some(0.5 + (1.0 - 1.0 / 3.0f64).powi(2)),
        },
        Case {
            name: "probabilities that do not sum to one",
            modes: vec![gt(), line(&[(1.0, 1.0), (2.0, 1.0), (3.0, 1.0)])],
            probs: Some(vec![2.0, 6.0]),
            k: 6,
            gt: gt(),
            best: 0,
            min_ade: 0.0,
            min_fde: 0.0,
            miss: false,
            brier: Some(0.0 + (1.0 - 0.25f64).powi(2)),
        },
        Case {
            name: "equal probabilities keep their order (stable)",
            modes: vec![
                line(&[(1.0, 1.0), (2.0, 1.0), (3.0, 1.0)]),
                gt(),
                line(&[(1.0, 1.0), (2.0, 1.0), (3.0, 1.0)]),
            ],
            probs: Some(vec![0.2, 0.2, 0.2]),
            k: 1,
            gt: gt(),
            best: 0,
            min_ade: 1.0,
            min_fde: 1.0,
            miss: false,
            brier: Some(1.0),
        },
    ];
    for c in cases {
        let f = Forecast {
            modes: &c.modes,
            probabilities: c.probs.as_deref(),
        };
        let m = evaluate(&f, &c.gt, c.k).unwrap_or_else(|e| panic!("{}: {e}", c.name));
        assert_eq!(m.best_mode, c.best, "{}", c.name);
        assert!(
            close(m.min_ade, c.min_ade),
            "{}: minADE {} vs {}",
            c.name,
            m.min_ade,
            c.min_ade
        );
        assert!(
            close(m.min_fde, c.min_fde),
            "{}: minFDE {} vs {}",
            c.name,
            m.min_fde,
            c.min_fde
        );
        assert_eq!(m.miss, c.miss, "{}", c.name);
        match (m.brier_min_fde, c.brier) {
            (None, None) => {}
            (Some(a), Some(b)) => assert!(close(a, b), "{}: brier {a} vs {b}", c.name),
            other => panic!("{}: brier {other:?}", c.name),
        }
    }
    assert_eq!(MISS_THRESHOLD_M, 2.0);
}

#[test]
fn bad_input_is_an_error() {
    let g = gt();
    let modes = vec![gt()];
    assert!(matches!(
        evaluate(
            &Forecast {
                modes: &[],
                probabilities: None
            },
            &g,
            6
        ),
        Err(EvalError::Empty(_))
    ));
    assert!(matches!(
        evaluate(
            &Forecast {
                modes: &modes,
                probabilities: None
            },
            &[],
            6
        ),
        Err(EvalError::Empty(_))
    ));
    let short = vec![line(&[(1.0, 0.0)])];
    assert!(matches!(
        evaluate(
            &Forecast {
                modes: &short,
                probabilities: None
            },
            &g,
            6
        ),
        Err(EvalError::Length {
            mode: 0,
            got: 1,
            want: 3
        })
    ));
    assert!(matches!(
        evaluate(
            &Forecast {
                modes: &modes,
                probabilities: Some(&[0.5, 0.5])
            },
            &g,
            6
        ),
        Err(EvalError::Probabilities(_))
    ));
    assert!(matches!(
        evaluate(
            &Forecast {
                modes: &modes,
                probabilities: Some(&[0.0])
            },
            &g,
            6
        ),
        Err(EvalError::Probabilities(_))
    ));
    assert!(matches!(
        evaluate(
            &Forecast {
                modes: &modes,
                probabilities: Some(&[f64::NAN])
            },
            &g,
            6
        ),
        Err(EvalError::Probabilities(_))
    ));
    let nan = vec![line(&[(1.0, 0.0), (f64::NAN, 0.0), (3.0, 0.0)])];
    assert!(matches!(
        evaluate(
            &Forecast {
                modes: &nan,
                probabilities: None
            },
            &g,
            6
        ),
        Err(EvalError::NonFinite(_))
    ));
    // A coordinate beyond ±1e9 m overflows the squares of the metrics: refused,
    // naming the trajectory.
    let huge = vec![line(&[(1.0, 0.0), (2.0, 0.0), (1e308, 0.0)])];
    let err = evaluate(
        &Forecast {
            modes: &huge,
            probabilities: None,
        },
        &g,
        6,
    )
    .expect_err("implausible");
    assert_eq!(err, EvalError::NonFinite("trajectory 0".into()));
    assert!(err.to_string().contains("beyond ±1e9 m"), "{err}");
}

#[test]
fn accumulators_average_and_group() {
    let g = gt();
    let good = vec![gt()];
    let bad = vec![line(&[(1.0, 3.0), (2.0, 3.0), (3.0, 3.0)])];
    let m_good = evaluate(
        &Forecast {
            modes: &good,
            probabilities: None,
        },
        &g,
        6,
    )
    .expect("good");
    let m_bad = evaluate(
        &Forecast {
            modes: &bad,
            probabilities: None,
        },
        &g,
        6,
    )
    .expect("bad");
    let mut acc = Accumulator::default();
    acc.add(&m_good);
    acc.add(&m_bad);
    let s = acc.summary();
    assert_eq!(
        (s.count, s.min_ade, s.min_fde, s.mr, s.brier_min_fde),
        (2, 1.5, 1.5, 0.5, None)
    );
    let mut by_domain: Grouped<usize> = Grouped::default();
    by_domain.add(0, &m_good);
    by_domain.add(8, &m_bad);
    by_domain.add(9, &m_bad);
    let seen = by_domain.combined(|d| *d < 7);
    let unseen = by_domain.combined(|d| *d >= 7);
    assert_eq!(
        (seen.count, seen.min_fde, unseen.count, unseen.mr),
        (1, 0.0, 2, 1.0)
    );
    assert_eq!(by_domain.summaries().len(), 3);
    assert!(close(degradation_percent(1.0, 1.25).expect("ratio"), 25.0));
    assert_eq!(degradation_percent(0.0, 3.0), None);
    assert_eq!(Accumulator::default().summary().count, 0);
}

#[test]
fn paired_bootstrap_interval_brackets_the_mean_and_is_seeded() {
    assert!(eval::bootstrap_mean_ci(&[], 100, 1).is_none());
    let constant = eval::bootstrap_mean_ci(&[0.3; 50], 500, 1).expect("ci");
    assert!((constant.lo - 0.3).abs() < 1e-12 && (constant.hi - 0.3).abs() < 1e-12);
    // Differences centred on −0.1 with spread 1: the interval is about ±1.96/√n wide.
    let d: Vec<f64> = (0..400)
        .map(|i| -0.1 + if i % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    let ci = eval::bootstrap_mean_ci(&d, 2000, 7).expect("ci");
    assert!((ci.mean + 0.1).abs() < 1e-12 && ci.count == 400);
    assert!(ci.lo < ci.mean && ci.mean < ci.hi);
    let half = 1.96 / 400f64.sqrt();
    assert!(((ci.hi - ci.lo) / 2.0 - half).abs() < 0.2 * half, "{ci:?}");
    assert_eq!(Some(ci), eval::bootstrap_mean_ci(&d, 2000, 7));
    // The interval is the one of the published tables: the draws and sums of
    // the original implementation, written out here, bit for bit.
    let reference = |diffs: &[f64], resamples: usize, seed: u64| -> (f64, f64) {
        let n = diffs.len();
        let mut rng = common::SplitMix64::new(seed ^ 0xB007_5742);
        let mut means: Vec<f64> = (0..resamples)
            .map(|_| (0..n).map(|_| diffs[rng.range(0, n - 1)]).sum::<f64>() / n as f64)
            .collect();
        means.sort_unstable_by(f64::total_cmp);
        let q = |p: f64| means[((means.len() - 1) as f64 * p).round() as usize];
        (q(0.025), q(0.975))
    };
    let uneven: Vec<f64> = (0..257)
        .map(|i| ((i * 37) % 101) as f64 / 7.3 - 6.0)
        .collect();
    for (diffs, seed) in [(&d[..], 7), (&uneven[..], 1), (&uneven[..50], 99)] {
        let ci = eval::bootstrap_mean_ci(diffs, 2000, seed).expect("ci");
        let (lo, hi) = reference(diffs, 2000, seed);
        assert_eq!(
            (ci.lo.to_bits(), ci.hi.to_bits()),
            (lo.to_bits(), hi.to_bits())
        );
    }
    // The shift gap compares the same scenarios: seen-only / oracle − 1.
    let s = |min_fde: f64, mr: f64| eval::Summary {
        min_ade: min_fde / 2.0,
        min_fde,
        mr,
        brier_min_fde: None,
        count: 10,
        brier_count: 0,
    };
    // Its interval over paired scenarios: the point is the ratio of the sums,
    // the interval brackets it, shrinks with more scenarios and is seeded.
    assert!(eval::bootstrap_gap_ci(&[], 100, 1).is_none());
    assert!(eval::bootstrap_gap_ci(&[(1.0, 0.0)], 100, 1).is_none());
    assert!(eval::bootstrap_gap_ci(&[(f64::NAN, 1.0), (1.0, 1.0)], 100, 1).is_none());
    let pairs = |n: usize| -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                let oracle = 1.0 + (i % 7) as f64 * 0.5;
                (oracle * if i % 3 == 0 { 1.3 } else { 1.0 }, oracle)
            })
            .collect()
    };
    let (few, many) = (pairs(90), pairs(9000));
    let g = eval::bootstrap_gap_ci(&few, 2000, 3).expect("ci");
    let (sa, sb) = few.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    assert!((g.gap_pct - 100.0 * (sa / sb - 1.0)).abs() < 1e-9 && g.count == 90);
    assert!(g.lo_pct < g.gap_pct && g.gap_pct < g.hi_pct, "{g:?}");
    let wide = eval::bootstrap_gap_ci(&many, 500, 3).expect("ci");
    assert!(
        wide.hi_pct - wide.lo_pct < 0.3 * (g.hi_pct - g.lo_pct),
        "{wide:?} {g:?}"
    );
    assert_eq!(Some(g), eval::bootstrap_gap_ci(&few, 2000, 3));
    let g = eval::shift_gap_percent(&s(2.2, 0.3), &s(2.0, 0.0));
    assert!((g.min_fde - 10.0).abs() < 1e-9 && (g.min_ade - 10.0).abs() < 1e-9);
    assert_eq!(
        g.mr, None,
        "no MR gap against an oracle that misses nothing"
    );
}

/// A split's metrics count every scenario once per K, also when K is 1, and
/// say over how many scenarios brier-minFDE is averaged.
#[test]
fn split_metrics_count_each_scenario_once_per_k() {
    use eval::split::{ScenarioPrediction, SplitPrediction, evaluate_split};
    let scenario = |id: &str, probabilities: Option<Vec<f64>>| ScenarioPrediction {
        id: id.into(),
        domain: 0,
        modes: vec![vec![[1.0, 0.0], [2.0, 0.0]], vec![[1.0, 1.0], [2.0, 1.0]]],
        probabilities,
        ground_truth: vec![[1.0, 0.0], [2.0, 0.5]],
    };
    let mut p = SplitPrediction {
        run: "r".into(),
        split: "test".into(),
        k: 1,
        scenarios: vec![scenario("a", Some(vec![0.5, 0.5])), scenario("b", None)],
    };
    let m = evaluate_split(&p).expect("scores");
    assert_eq!(m.by_k.keys().copied().collect::<Vec<_>>(), vec![1]);
    let all = m.all(1).expect("k1");
    assert_eq!((all.count, all.brier_count), (2, 1));
    p.k = 6;
    let m = evaluate_split(&p).expect("scores");
    assert_eq!(m.by_k.keys().copied().collect::<Vec<_>>(), vec![1, 6]);
    assert_eq!(m.all(6).expect("k6").count, 2);
    // A trajectory longer than the future is another horizon: refused, not cut.
    p.scenarios[0].modes[0].push([3.0, 0.0]);
    let err = evaluate_split(&p).expect_err("too long").to_string();
    assert_eq!(
        err,
        "scenario a: trajectory 0 has 3 points, the ground truth 2"
    );
    p.scenarios[0].modes[0].pop();
    // A bad scenario is named once, with the reason once.
    p.scenarios[1].modes[1][1] = [f64::NAN, 0.0];
    let err = evaluate_split(&p).expect_err("NaN").to_string();
    assert_eq!(
        err,
        "scenario b: trajectory 1 has a coordinate that is not finite or beyond ±1e9 m"
    );
}
