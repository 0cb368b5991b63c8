//! "Did you mean …?": the one rule for suggesting a known name in place of a misspelt one.

/// The candidate closest to `bad`, if it is close enough to be a likely typo.
///
/// Names are compared without case, by Damerau–Levenshtein distance. A candidate counts when
/// it differs from `bad` and either its distance is at most a third of the longer of the two
/// names (at least 1; between one-letter names only a change of case counts, as every other
/// one-letter name is one edit away), or it starts with `bad` and `bad` has at least two
/// letters. The nearest such candidate wins; ties go to the earliest.
#[must_use]
pub fn nearest<'a>(bad: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let lower = bad.to_lowercase();
    let typed = lower.chars().count();
    candidates
        .into_iter()
        .filter(|c| *c != bad)
        .map(|c| {
            let cl = c.to_lowercase();
            (strsim::damerau_levenshtein(&lower, &cl), cl, c)
        })
        .filter(|(d, cl, _)| {
            let len = cl.chars().count().max(typed);
            let limit = if len <= 1 { 0 } else { (len / 3).max(1) };
            *d <= limit || cl.starts_with(&lower) && typed >= 2
        })
        .min_by_key(|(d, _, _)| *d)
        .map(|(_, _, c)| c)
}

/// `"; did you mean `x`?"` for the candidate nearest to `bad` ([`nearest`]), or nothing.
#[must_use]
pub fn did_you_mean<'a>(bad: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    nearest(bad, candidates).map(|n| format!("; did you mean `{n}`?")).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn typos_case_slips_and_prefixes() {
        let names = ["position", "radius", "rotation", "x", "y", "sin", "sqrt"];
        assert_eq!(nearest("postion", names), Some("position"));
        assert_eq!(nearest("Radius", names), Some("radius"));
        assert_eq!(nearest("rot", names), Some("rotation"));
        assert_eq!(nearest("X", names), Some("x"));
        assert_eq!(nearest("q", names), None, "one-letter names are all one edit apart");
        assert_eq!(nearest("sn", names), Some("sin"));
        assert_eq!(nearest("Rr", ["R", "t"]), Some("R"));
        assert_eq!(nearest("colour", names), None);
        assert_eq!(nearest("radius", names), None, "a name is not a typo of itself");
        assert_eq!(did_you_mean("sqr", names), "; did you mean `sqrt`?");
        assert_eq!(did_you_mean("zzz", names), "");
    }
}
