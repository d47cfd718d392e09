//! The text of a figure's index entry, filled from what its runs measured.
//!
//! A template is prose with placeholders: `{name}` takes the value the figure's drawing put
//! into its [`Facts`] under that name (a number from a run or from its scenario, or a phrase
//! built from them), and `{thesis:TEXT}` writes TEXT, a number the thesis itself states, in a
//! sentence that says it is the thesis'. Anything else typed into a template must not be a
//! number ([`typed_numbers`] finds those, and the tests refuse them), so a caption cannot
//! state a measurement that did not come from the run that drew the figure.

use crate::numfmt::{fmt_about, fmt_num};

/// The values a figure's text is filled from, each formatted once.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Facts {
    entries: Vec<(String, String)>,
}

impl Facts {
    /// No facts.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// A measured number, with 4 significant digits.
    pub fn num(&mut self, name: impl Into<String>, x: f64) -> &mut Self {
        self.text(name, fmt_num(x))
    }

    /// A measured number for prose ("at about 5.4 s"), with 2 significant digits.
    pub fn about(&mut self, name: impl Into<String>, x: f64) -> &mut Self {
        self.text(name, fmt_about(x))
    }

    /// A number as the scenario writes it (a parameter), in full.
    pub fn param(&mut self, name: impl Into<String>, x: f64) -> &mut Self {
        self.text(name, format!("{x}"))
    }

    /// A phrase built from the runs' values ("never within 0.1 of z*", "faster").
    pub fn text(&mut self, name: impl Into<String>, text: impl Into<String>) -> &mut Self {
        let (name, text) = (name.into(), text.into());
        match self.entries.iter_mut().find(|(n, _)| *n == name) {
            Some(entry) => entry.1 = text,
            None => self.entries.push((name, text)),
        }
        self
    }

    /// The value under `name`.
    #[must_use]
    pub fn get(&self, name: &str) -> Option<&str> {
        self.entries
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| v.as_str())
    }

    /// The names, in the order they were set.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|(n, _)| n.as_str())
    }
}

/// One piece of a template.
#[derive(Debug, PartialEq)]
enum Piece<'a> {
    Literal(&'a str),
    Fact(&'a str),
    Thesis(&'a str),
}

/// Splits a template into literal text and placeholders; an unclosed `{` is an error.
fn pieces(template: &str) -> Result<Vec<Piece<'_>>, String> {
    let mut out = Vec::new();
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push(Piece::Literal(&rest[..open]));
        let close = rest[open..]
            .find('}')
            .ok_or_else(|| format!("unclosed `{{` in \"{template}\""))?;
        let inner = &rest[open + 1..open + close];
        out.push(match inner.strip_prefix("thesis:") {
            Some(cited) => Piece::Thesis(cited),
            None => Piece::Fact(inner),
        });
        rest = &rest[open + close + 1..];
    }
    out.push(Piece::Literal(rest));
    Ok(out)
}

/// The template with every placeholder filled; a placeholder without a fact is an error
/// naming it.
pub fn fill(template: &str, facts: &Facts) -> Result<String, String> {
    let mut out = String::with_capacity(template.len());
    for piece in pieces(template)? {
        match piece {
            Piece::Literal(s) | Piece::Thesis(s) => out.push_str(s),
            Piece::Fact(name) => out.push_str(
                facts
                    .get(name)
                    .ok_or_else(|| format!("no value for {{{name}}} in \"{template}\""))?,
            ),
        }
    }
    Ok(out)
}

/// The placeholders `{name}` of a template (not the thesis' numbers).
pub fn placeholders(template: &str) -> Result<Vec<&str>, String> {
    Ok(pieces(template)?
        .into_iter()
        .filter_map(|p| match p {
            Piece::Fact(name) => Some(name),
            _ => None,
        })
        .collect())
}

/// Words after which a number is a reference, not a value: `eq. 2.34`, `Fig. 4.1`, ...
const REFERENCES: [&str; 10] = [
    "eq. ",
    "eqs ",
    "Fig. ",
    "Figs ",
    "ch. ",
    "Theorem ",
    "Proposition ",
    "Remark ",
    "Scenario ",
    "scenario ",
];

/// The numbers typed into a template's own text (outside its placeholders) that are not
/// references: equation, figure, chapter, scenario and citation numbers (`eq. 2.34`, `eqs 4.22-4.24`,
/// `[1]`), indices and exponents of symbols (`x1`, `σ2`, `mu^2`, `B^-1`), the time of a
/// signal's value (`v(0)`) and `3-D` are references.
/// A `{thesis:...}` number counts as typed unless its sentence names the thesis.
#[must_use]
pub fn typed_numbers(template: &str) -> Vec<String> {
    let Ok(pieces) = pieces(template) else {
        return vec![template.to_string()];
    };
    let mut typed = Vec::new();
    // The text with each placeholder as one neutral character, to see the sentences.
    let flat: String = pieces
        .iter()
        .map(|p| match p {
            Piece::Literal(s) => (*s).to_string(),
            Piece::Fact(_) => "_".into(),
            Piece::Thesis(s) => format!("<{s}>"),
        })
        .collect();
    for piece in &pieces {
        match piece {
            Piece::Literal(s) => typed.extend(bare_numbers(s)),
            Piece::Thesis(cited) => {
                let at = flat.find(&format!("<{cited}>")).unwrap_or(0);
                let start = flat[..at].rfind(". ").map_or(0, |i| i + 2);
                let end = flat[at..].find(". ").map_or(flat.len(), |i| at + i);
                if !flat[start..end].contains("thesis") {
                    typed.push(format!("{{thesis:{cited}}}"));
                }
            }
            Piece::Fact(_) => {}
        }
    }
    typed
}

/// The numbers of `s` that are not references.
fn bare_numbers(s: &str) -> Vec<String> {
    let chars: Vec<(usize, char)> = s.char_indices().collect();
    let mut out = Vec::new();
    let mut k = 0;
    let mut last_was_reference_end = None;
    while k < chars.len() {
        let (at, c) = chars[k];
        if !c.is_ascii_digit() {
            k += 1;
            continue;
        }
        let mut j = k;
        while j < chars.len()
            && (chars[j].1.is_ascii_digit()
                || (chars[j].1 == '.' && chars.get(j + 1).is_some_and(|n| n.1.is_ascii_digit())))
        {
            j += 1;
        }
        let end = chars.get(j).map_or(s.len(), |c| c.0);
        let token = &s[at..end];
        let before = &s[..at];
        let mut back = before.chars().rev();
        let (prev, prev2) = (back.next(), back.next());
        let after = &s[end..];
        let reference = prev.is_some_and(|p| p.is_alphabetic() || p == '^' || p == '[')
            || (prev == Some('-') && prev2 == Some('^'))
            || (prev == Some('(')
                && prev2.is_some_and(char::is_alphabetic)
                && after.starts_with(')'))
            || REFERENCES.iter().any(|r| before.ends_with(r))
            || after.starts_with("-D")
            || (prev == Some('-') && last_was_reference_end == Some(at - 1));
        if reference {
            last_was_reference_end = Some(end);
        } else {
            out.push(token.to_string());
        }
        k = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fill_takes_every_value_from_the_facts() {
        let mut f = Facts::new();
        f.num("y", 4.94217).about("t", 242.9).param("mu", 0.1);
        f.text("reach", "never within 0.1 of z*");
        let out = fill(
            "ends at y = {y} ({reach}) and meets z* at about {t} s; mu = {mu}, y* = {thesis:5}",
            &f,
        )
        .unwrap();
        assert_eq!(
            out,
            "ends at y = 4.942 (never within 0.1 of z*) and meets z* at about 240 s; mu = 0.1, y* = 5"
        );
        let e = fill("ends at y = {y_final}", &f).unwrap_err();
        assert!(e.contains("{y_final}"), "{e}");
        assert!(fill("ends at {y", &f).is_err());
        assert_eq!(placeholders("a {x} b {thesis:3} {y}").unwrap(), ["x", "y"]);
        f.num("y", 5.0);
        assert_eq!(
            f.get("y"),
            Some("5.000"),
            "a fact set twice keeps the last value"
        );
        assert_eq!(f.names().count(), 4);
    }

    #[test]
    fn typed_measurements_are_found_and_references_are_not() {
        // A value the run measured, typed into the caption.
        assert_eq!(
            typed_numbers("This run ends at y = 4.942 with ||z|| = 0.236, the open loop at {y}"),
            ["4.942", "0.236"]
        );
        assert_eq!(typed_numbers("as printed, v(0) = 0"), ["0"]);
        assert!(typed_numbers(
            "eq. 2.34, eqs 4.22-4.24, Figs 2.6-2.11, ch. 3.4, Theorem 1, Proposition 1(a), \
             [1], scenario 2, x1, z2^2, σ1, ν2, dh/dx1, O(mu^2), a 3-D surface, -B^-1 A x(0), y = {y}"
        )
        .is_empty());
        // The thesis' own numbers pass in a sentence that says whose they are.
        assert!(typed_numbers("The thesis shows a transient of about {thesis:50 s}.").is_empty());
        assert_eq!(
            typed_numbers("The thesis shows y = {y}. A transient of {thesis:50 s} follows."),
            ["{thesis:50 s}"]
        );
    }
}
