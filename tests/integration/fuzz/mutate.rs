//! Mutations of good inputs: what a careless edit, a bad copy or a hostile file does to one.
//! Positions are drawn as fractions of the input, so one strategy serves inputs of any size.

use proptest::prelude::*;
use std::time::{Duration, Instant};

/// Tokens that break parsers: extreme and non-finite numbers, quotes, brackets, table
/// headers, line breaks, bytes that are not UTF-8.
pub const TOKENS: &[&[u8]] = &[
    b"1e308",
    b"-1e308",
    b"1e-320",
    b"nan",
    b"inf",
    b"-inf",
    b"-0",
    b"0",
    b"9223372036854775807",
    b"-9223372036854775808",
    b"18446744073709551616",
    b"4294967296",
    b"\"",
    b"'''",
    b"[",
    b"]",
    b"[[view]]\n",
    b"[view.pose]\n",
    b"[camera]\n",
    b" = ",
    b"\n",
    b"\r\n",
    b"#",
    b"\0",
    b"\xff\xfe",
    b"\xc3",
    b"rad",
    b"deg",
    b"{",
    b"}",
    b";",
    b",",
];

/// One change to an input.
#[derive(Debug, Clone)]
pub enum Mutation {
    /// XOR the byte at the position with a mask.
    Flip(f64, u8),
    /// Remove a run of bytes.
    Delete(f64, usize),
    /// Insert a token.
    Insert(f64, usize),
    /// Replace the number starting at or after the position with a token.
    Number(f64, usize),
    /// Cut the input at the position.
    Truncate(f64),
    /// Copy a run of the input to another place (a view twice, a table split).
    Splice(f64, f64, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let at = 0.0..1.0f64;
    prop_oneof![
        (at.clone(), 1..=255u8).prop_map(|(p, m)| Mutation::Flip(p, m)),
        (at.clone(), 1..64usize).prop_map(|(p, n)| Mutation::Delete(p, n)),
        (at.clone(), 0..TOKENS.len()).prop_map(|(p, t)| Mutation::Insert(p, t)),
        (at.clone(), 0..TOKENS.len()).prop_map(|(p, t)| Mutation::Number(p, t)),
        at.clone().prop_map(Mutation::Truncate),
        (at.clone(), at, 1..400usize).prop_map(|(a, b, n)| Mutation::Splice(a, b, n)),
    ]
}

/// One to eight mutations.
pub fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    proptest::collection::vec(mutation(), 1..8)
}

fn index(len: usize, at: f64) -> usize {
    ((len as f64 * at) as usize).min(len)
}

/// `seed` with every mutation applied in turn.
pub fn apply(seed: &[u8], mutations: &[Mutation]) -> Vec<u8> {
    let mut bytes = seed.to_vec();
    for m in mutations {
        let len = bytes.len();
        match *m {
            Mutation::Flip(at, mask) => {
                if len > 0 {
                    let i = index(len - 1, at);
                    bytes[i] ^= mask;
                }
            }
            Mutation::Delete(at, n) => {
                let i = index(len, at);
                bytes.drain(i..(i + n).min(len));
            }
            Mutation::Insert(at, t) => {
                let i = index(len, at);
                bytes.splice(i..i, TOKENS[t].iter().copied());
            }
            Mutation::Number(at, t) => {
                let from = index(len, at);
                let start = (from..len).find(|&i| bytes[i].is_ascii_digit() || bytes[i] == b'-');
                if let Some(start) = start {
                    let end = (start + 1..len)
                        .find(|&i| {
                            !(bytes[i].is_ascii_alphanumeric() || b".-+".contains(&bytes[i]))
                        })
                        .unwrap_or(len);
                    bytes.splice(start..end, TOKENS[t].iter().copied());
                }
            }
            Mutation::Truncate(at) => bytes.truncate(index(len, at)),
            Mutation::Splice(from, to, n) => {
                let i = index(len, from);
                let run: Vec<u8> = bytes[i..(i + n).min(len)].to_vec();
                let j = index(len, to);
                bytes.splice(j..j, run);
            }
        }
    }
    bytes
}

/// Longest one parse may take: a parser that takes longer on a small input would hang on a
/// crafted one.
pub const CASE_LIMIT: Duration = Duration::from_secs(2);

/// Runs `parse` and fails the case when it takes longer than [`CASE_LIMIT`].
pub fn timed<T>(what: &str, parse: impl FnOnce() -> T) -> Result<T, TestCaseError> {
    let started = Instant::now();
    let out = parse();
    let took = started.elapsed();
    if took > CASE_LIMIT {
        return Err(TestCaseError::fail(format!("{what} took {took:?}")));
    }
    Ok(out)
}

/// The budget: `PROPTEST_CASES` cases (proptest's default 256 otherwise), no files of
/// failures written into the source tree (a failure is kept as a bad-input row instead).
pub fn config() -> ProptestConfig {
    ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// An error a person reads: one line, under 300 characters.
pub fn one_line(message: &str) -> Result<(), TestCaseError> {
    prop_assert!(!message.contains('\n'), "not one line: {message}");
    prop_assert!(
        message.chars().count() < 300,
        "{} characters: {message}",
        message.chars().count()
    );
    Ok(())
}
