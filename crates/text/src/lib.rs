//! How dol writes numbers in its messages, in every crate: one formatter, so that a value a user
//! gave comes back as they would write it (`1e308`, not 309 digits; `5e-324`, not 324 zeros).

/// A number as a message shows it: the shortest form that reads back to the same `f64`, plainly
/// when it is of ordinary size (`0.25`, `3600`, `-12.5`), in scientific notation otherwise
/// (`1e308`, `1.5e-7`), and `NaN`, `inf`, `-inf` as Rust writes them.
#[must_use]
pub fn number(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A whole number as a message shows it: plainly up to 15 digits, in scientific notation beyond
/// (a count of 10¹⁸ reads `1e18`).
#[must_use]
pub fn whole(v: u128) -> String {
    if v < 1_000_000_000_000_000 {
        v.to_string()
    } else {
        number(v as f64)
    }
}

/// Choices as a message lists them: `a`, `a or b`, `a, b or c`.
#[must_use]
pub fn either(choices: &[&str]) -> String {
    match choices {
        [] => String::new(),
        [one] => (*one).to_owned(),
        [rest @ .., last] => format!("{} or {last}", rest.join(", ")),
    }
}

/// `text` with every number written out in more than 24 digits (what `{}` makes of `1e308` or
/// `1e-320`, and what a decoder echoes of them) replaced by its [`number`] form. Shorter runs,
/// such as a `u64` seed of 20 digits, stay as they are. Every message dol prints passes through
/// it, so a number the code formats plainly cannot come out as hundreds of digits.
#[must_use]
pub fn shorten_numbers(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < bytes.len() {
        let start = i;
        let negative = bytes[i] == b'-' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit);
        let mut j = i + usize::from(negative);
        let mut digits = 0;
        while j < bytes.len() && (bytes[j].is_ascii_digit() || bytes[j] == b'.') {
            digits += usize::from(bytes[j].is_ascii_digit());
            j += 1;
        }
        // A run must start a number (not continue a word) to be one.
        let starts = start == 0 || !bytes[start - 1].is_ascii_alphanumeric();
        if digits > 24
            && starts
            && let Ok(v) = text[start..j].trim_end_matches('.').parse::<f64>()
        {
            out.push_str(&number(v));
            i = j;
            continue;
        }
        let step = if j > i {
            j - i
        } else {
            text[i..].chars().next().map_or(1, char::len_utf8)
        };
        out.push_str(&text[i..i + step]);
        i += step;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_as_a_user_writes_them() {
        for (v, want) in [
            (1e308, "1e308"),
            (5e-324, "5e-324"),
            (0.25, "0.25"),
            (3600.0, "3600"),
            (-12.5, "-12.5"),
            (1.5e-7, "1.5e-7"),
            (0.0, "0"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
            (1e15, "1e15"),
            (999_999_999_999_999.0, "999999999999999"),
        ] {
            assert_eq!(number(v), want);
            if v.is_finite() {
                assert_eq!(number(v).parse::<f64>().ok(), Some(v), "{want} reads back");
            }
        }
        let long = format!(
            "`x_m` = {} is out of range, and {} too; seed 18446744073709551615",
            1e300, 1e-320
        );
        assert_eq!(
            shorten_numbers(&long),
            "`x_m` = 1e300 is out of range, and 1e-320 too; seed 18446744073709551615"
        );
        assert_eq!(shorten_numbers(&format!("{}", -1e308)), "-1e308");
        assert_eq!(shorten_numbers("ünïcode 12 ✓"), "ünïcode 12 ✓");
        assert_eq!(whole(42), "42");
        assert_eq!(whole(10u128.pow(18)), "1e18");
    }
}
