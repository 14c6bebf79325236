//! The predictions document is read strictly (`eval::split::parse_predictions`):
//! unknown keys at every level and trailing data are errors naming where;
//! probabilities are finite, non-negative, and normalised (reported) when they
//! do not sum to 1 within 1e-6; huge ones never overflow brier-minFDE.

use eval::split::{PredictionsError, parse_predictions};
use eval::{Forecast, evaluate};
use frenet::Point2;

/// A document of one scenario with two 2-point modes and `probabilities`
/// (a JSON fragment) and `extra` appended inside the scenario object.
fn doc(probabilities: &str, extra: &str) -> String {
    format!(
        r#"{{"k": 6, "scenarios": [{{"id": "s1", "modes": [[[0, 0], [1, 0]], [[0, 0], [1, 3]]], "probabilities": {probabilities}{extra}}}]}}"#
    )
}

fn format_error(text: &str) -> (String, String) {
    match parse_predictions(text) {
        Err(PredictionsError::Format { path, message }) => (path, message),
        other => panic!("expected a format error, got {other:?}"),
    }
}

#[test]
fn a_misspelt_probabilities_key_is_rejected_with_its_path() {
    let text = r#"{"k": 6, "scenarios": [{"id": "s1", "modes": [[[0, 0]]], "probabilites": [1]}]}"#;
    let (path, message) = format_error(text);
    assert_eq!(path, "scenarios[0].probabilites");
    assert!(
        message.contains("unknown field `probabilites`"),
        "{message}"
    );
}

#[test]
fn an_uppercase_k_is_rejected_not_taken_for_the_default() {
    let text = r#"{"K": 1, "scenarios": []}"#;
    let (path, message) = format_error(text);
    assert_eq!(path, "K");
    assert!(message.contains("unknown field `K`"), "{message}");
    let e = parse_predictions(text).expect_err("K").to_string();
    assert!(
        e.contains("not a predictions file: at K: unknown field `K`"),
        "{e}"
    );
}

#[test]
fn a_repeated_key_is_rejected() {
    let (path, message) = format_error(r#"{"k": 1, "k": 6, "scenarios": []}"#);
    assert_eq!(path, ".");
    assert!(message.contains("duplicate field `k`"), "{message}");
}

#[test]
fn trailing_data_after_the_document_is_rejected() {
    let good = doc("null", "");
    assert!(parse_predictions(&format!("{good}\n  \n")).is_ok());
    for tail in [" {\"garbage\": 1}", "x", "]", "\n{}"] {
        let e = parse_predictions(&format!("{good}{tail}")).expect_err("trailing");
        assert!(matches!(e, PredictionsError::Trailing(_)), "{tail:?}: {e}");
        assert!(
            e.to_string().contains("data after the JSON document"),
            "{e}"
        );
    }
}

#[test]
fn a_leading_byte_order_mark_is_skipped() {
    let parsed = parse_predictions(&format!("\u{feff}{}", doc("[0.25, 0.75]", ""))).expect("bom");
    assert_eq!(parsed.predictions.scenarios.len(), 1);
}

#[test]
fn nan_like_and_out_of_range_probabilities_are_format_errors() {
    for (value, want) in [
        (r#"["NaN", 0.5]"#, "invalid type: string \"NaN\""),
        ("[NaN, 0.5]", "expected value"),
        (r#"["inf", 0.5]"#, "invalid type: string"),
        ("[1e999, 0.5]", "number out of range"),
        ("[null, 0.5]", "invalid type: null"),
    ] {
        let (path, message) = format_error(&doc(value, ""));
        assert_eq!(path, "scenarios[0].probabilities[0]", "{value}");
        assert!(message.contains(want), "{value}: {message}");
    }
}

#[test]
fn negative_probabilities_are_rejected_naming_the_scenario() {
    let e = parse_predictions(&doc("[1.2, -0.2]", ""))
        .expect_err("negative")
        .to_string();
    assert!(
        e.contains("scenario s1: probabilities: probability 1 is -0.2: each must be finite and non-negative"),
        "{e}"
    );
}

#[test]
fn probabilities_of_the_wrong_count_or_all_zero_are_rejected() {
    let e = parse_predictions(&doc("[1.0]", ""))
        .expect_err("count")
        .to_string();
    assert!(
        e.contains("scenario s1: probabilities: 1 for 2 trajectories"),
        "{e}"
    );
    let e = parse_predictions(&doc("[0, 0]", ""))
        .expect_err("zeros")
        .to_string();
    assert!(e.contains("scenario s1: probabilities: all 0"), "{e}");
}

#[test]
fn probabilities_summing_to_one_within_1e_6_are_kept_as_given() {
    let parsed = parse_predictions(&doc("[0.2500004, 0.75]", "")).expect("parse");
    assert!(parsed.normalised.is_empty());
    assert_eq!(
        parsed.predictions.scenarios[0].probabilities,
        Some(vec![0.2500004, 0.75])
    );
}

#[test]
fn probabilities_not_summing_to_one_are_normalised_and_reported() {
    let parsed = parse_predictions(&doc("[3, 1]", "")).expect("parse");
    assert_eq!(parsed.normalised.len(), 1);
    assert_eq!(parsed.normalised[0].scenario, "s1");
    assert_eq!(parsed.normalised[0].sum, 4.0);
    assert_eq!(
        parsed.normalised[0].to_string(),
        "scenario s1: probabilities sum to 4"
    );
    assert_eq!(
        parsed.predictions.scenarios[0].probabilities,
        Some(vec![0.75, 0.25])
    );
    // Just beyond the tolerance also counts.
    let parsed = parse_predictions(&doc("[0.250002, 0.75]", "")).expect("parse");
    assert_eq!(parsed.normalised.len(), 1);
}

#[test]
fn huge_probabilities_are_normalised_without_overflow() {
    let parsed = parse_predictions(&doc("[1e308, 1e308]", "")).expect("parse");
    assert_eq!(parsed.normalised.len(), 1);
    assert!(parsed.normalised[0].sum.is_infinite());
    assert!(
        parsed.normalised[0]
            .to_string()
            .contains("beyond the range of f64"),
        "{}",
        parsed.normalised[0]
    );
    assert_eq!(
        parsed.predictions.scenarios[0].probabilities,
        Some(vec![0.5, 0.5])
    );
    let m = eval::split::evaluate_split(&{
        let mut p = parsed.predictions;
        p.scenarios[0].ground_truth = vec![[0.0, 0.0], [1.0, 0.0]];
        p
    })
    .expect("score");
    let all = m.all(6).expect("k6");
    // The first mode is exact: brier-minFDE = 0 + (1 − 0.5)².
    assert_eq!(all.brier_min_fde, Some(0.25));
}

#[test]
fn evaluate_never_overflows_the_brier_term_with_huge_scores() {
    let gt = vec![Point2::new(1.0, 0.0), Point2::new(2.0, 0.0)];
    let modes = vec![
        vec![Point2::new(1.0, 0.0), Point2::new(2.0, 0.0)],
        vec![Point2::new(1.0, 1.0), Point2::new(2.0, 1.0)],
    ];
    for (p, want) in [
        ([f64::MAX, f64::MAX], 0.25),
        ([1e308, 1e308], 0.25),
        ([3e307, 1e307], 0.0625),
        ([f64::MAX, 0.0], 0.0),
    ] {
        let m = evaluate(
            &Forecast {
                modes: &modes,
                probabilities: Some(&p),
            },
            &gt,
            6,
        )
        .expect("evaluate");
        let brier = m.brier_min_fde.expect("brier");
        assert!((brier - want).abs() < 1e-12, "{p:?}: {brier}");
    }
}

#[test]
fn unknown_keys_inside_a_scenario_are_rejected_at_their_path() {
    let text = r#"{"k": 6, "scenarios": [{"id": "a", "modes": [[[0, 0]]]}, {"id": "b", "modes": [[[0, 0]]], "score": 1}]}"#;
    let (path, message) = format_error(text);
    assert_eq!(path, "scenarios[1].score");
    assert!(message.contains("unknown field `score`"), "{message}");
}
