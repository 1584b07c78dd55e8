//! Fuzz target: B-Human's `cameraCalibration.cfg` reader (`BhumanCalibration::parse`), which
//! reads the file the daemon is about to replace (see main.rs for the budget).
//!
//! Whatever the text: no panic, no stack overflow; an error is one line naming a line when
//! it has one; a file that reads holds only finite angles within ±180° (issue 22: `1e308rad`
//! was read as infinite and written back as `infdeg`); and what reads is written by `to_cfg`
//! to a file that reads back to the same values (to the file's 1e-6°) and is then written
//! word for word the same.

use nao_camcal::store::bhuman::MAX_ANGLE_DEG;
use nao_camcal::store::BhumanCalibration;
use proptest::prelude::*;

/// A file as B-Human ships it, with comments and a key we do not read.
const GOOD: &str = "// cameraCalibration.cfg\ncameraRotationCorrections = {\n  \
                    upper = {x = 0.35deg; y = -0.061rad; z = 0;};\n  \
                    /* hand-tuned */ lower = {x = 0.6707deg; y = -3.08001deg; z = 0deg;};\n};\n\
                    bodyRotationCorrection = {x = 0.2°; y = -0.4deg;};\nother = [1, \"a;b\", {c = 2;},];\n";

/// What a number in the file may be replaced by: extremes, non-numbers, units alone.
const EXTREMES: &[&str] = &[
    "1e308",
    "1e308rad",
    "-1e308deg",
    "1e400deg",
    "NaN",
    "nan",
    "inf",
    "-infdeg",
    "infinity",
    "-0",
    "-0deg",
    "0x10",
    "99999999999999999999999",
    "1e-400",
    "180deg",
    "-180deg",
    "180.0000001deg",
    "3.14159rad",
    "3.15rad",
    "",
    "deg",
    "rad",
    "°",
    "1.5°",
    "+1deg",
    "1e3",
    "4.9e-324",
    "--1",
    "1..2deg",
    "\"1deg\"",
    "{}",
    "[]",
];

fn check(text: &str) -> Result<(), TestCaseError> {
    let parsed = match BhumanCalibration::parse(text) {
        Ok(parsed) => parsed,
        Err(e) => {
            let message = e.to_string();
            prop_assert!(!message.is_empty());
            prop_assert!(!message.contains('\n'), "a two-line error: {message:?}");
            prop_assert!(message.chars().count() < 300, "a long error: {message}");
            return Ok(());
        }
    };
    let all = parsed
        .upper_deg
        .iter()
        .chain(&parsed.lower_deg)
        .chain(&parsed.body_deg);
    for v in all.clone() {
        prop_assert!(
            v.is_finite() && v.abs() <= MAX_ANGLE_DEG,
            "read {v} from {text:?}"
        );
    }
    let written = parsed
        .to_cfg()
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let back = BhumanCalibration::parse(&written)
        .map_err(|e| TestCaseError::fail(format!("{e}: our own file {written:?}")))?;
    let again = back
        .upper_deg
        .iter()
        .chain(&back.lower_deg)
        .chain(&back.body_deg);
    for (a, b) in all.zip(again) {
        prop_assert!((a - b).abs() <= 5e-7, "{a} came back as {b}: {written}");
    }
    prop_assert_eq!(back.to_cfg().unwrap(), written);
    Ok(())
}

/// Byte offsets of the numbers of [`GOOD`] (a token starting with a digit, '-' or '.').
fn number_spans() -> Vec<(usize, usize)> {
    let bytes = GOOD.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let starts = (bytes[i].is_ascii_digit() || bytes[i] == b'-')
            && i > 0
            && (bytes[i - 1] == b' ' || bytes[i - 1] == b'[');
        if starts {
            let end = (i..bytes.len())
                .find(|&j| b";,] \n".contains(&bytes[j]))
                .unwrap_or(bytes.len());
            spans.push((i, end));
            i = end;
        } else {
            i += 1;
        }
    }
    spans
}

/// Cuts `text` at byte `at` rounded down to a character boundary.
fn floor(text: &str, at: usize) -> usize {
    (0..=at.min(text.len()))
        .rev()
        .find(|&i| text.is_char_boundary(i))
        .unwrap_or(0)
}

#[test]
fn the_good_file_reads_and_round_trips() {
    check(GOOD).unwrap();
    assert!(BhumanCalibration::parse(GOOD).is_ok());
    assert_eq!(number_spans().len(), 10, "{:?}", number_spans());
}

proptest! {
    #[test]
    fn raw_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..2048)) {
        check(&String::from_utf8_lossy(&bytes))?;
    }

    #[test]
    fn text_of_the_syntax_characters(text in "[{}\\[\\];=,a-z0-9.\"/* \n-]{0,400}") {
        check(&text)?;
    }

    #[test]
    fn a_number_replaced_by_an_extreme(
        which in any::<prop::sample::Index>(),
        extreme in prop::sample::select(EXTREMES),
    ) {
        let spans = number_spans();
        let (start, end) = spans[which.index(spans.len())];
        let text = format!("{}{extreme}{}", &GOOD[..start], &GOOD[end..]);
        let read = BhumanCalibration::parse(&text);
        // A number in the keys we read that is no finite angle within ±180° is refused.
        if let Ok(c) = &read {
            let all = c.upper_deg.iter().chain(&c.lower_deg).chain(&c.body_deg);
            prop_assert!(all.clone().all(|v| v.is_finite() && v.abs() <= MAX_ANGLE_DEG));
        }
        check(&text)?;
    }

    #[test]
    fn bytes_flipped(flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8)) {
        let mut bytes = GOOD.as_bytes().to_vec();
        for (at, byte) in flips {
            let i = at.index(bytes.len());
            bytes[i] = byte;
        }
        check(&String::from_utf8_lossy(&bytes))?;
    }

    #[test]
    fn cut_and_spliced(
        cut in any::<prop::sample::Index>(),
        from in any::<prop::sample::Index>(),
        len in 0usize..200,
        into in any::<prop::sample::Index>(),
    ) {
        let cut = floor(GOOD, cut.index(GOOD.len() + 1));
        check(&GOOD[..cut])?;
        let from = floor(GOOD, from.index(GOOD.len()));
        let to = floor(GOOD, from + len);
        let into = floor(GOOD, into.index(GOOD.len()));
        let spliced = format!("{}{}{}", &GOOD[..into], &GOOD[from..to], &GOOD[into..]);
        check(&spliced)?;
    }

    #[test]
    fn nested_deep(depth in 0usize..5000, open in prop::sample::select(&["{a = ", "[", "a = {"][..])) {
        check(&format!("x = {};", open.repeat(depth)))?;
    }
}
