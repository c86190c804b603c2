//! Command-line usage errors as one line: both binaries (`ridega`, `ridega-worker`) render
//! clap's multi-line errors through [`one_line`], so a usage error is one line naming the flag
//! and the value, then the `--help` hint. Plain text in, plain text out: the library itself has
//! no command-line parser.

/// clap's rendering of an error (`error: ...`, indented lists and tips, the usage, the hint) as
/// one line without the `error: ` prefix, the usage and the hint: a line ending in `:` takes
/// the indented lines after it as a comma-separated list, a tip goes in parentheses, and the
/// number parsers' wording names what is expected.
pub fn one_line(rendered: &str) -> String {
    let mut line = String::new();
    let mut list: Vec<&str> = Vec::new();
    let mut extra: Vec<String> = Vec::new();
    for l in rendered.lines().map(str::trim) {
        if l.starts_with("Usage:") || l.starts_with("For more information") {
            break;
        }
        if l.is_empty() {
            continue;
        }
        if line.is_empty() {
            line = l.strip_prefix("error: ").unwrap_or(l).to_string();
        } else if let Some(tip) = l.strip_prefix("tip: ") {
            extra.push(format!("({tip})"));
        } else if line.ends_with(':') {
            list.push(l);
        } else {
            extra.push(l.to_string());
        }
    }
    if !list.is_empty() {
        line = format!("{} {}", line, list.join(", "));
    }
    for x in extra {
        line = format!("{line} {x}");
    }
    line.replace(
        ": invalid digit found in string",
        ": not a whole number (0, 1, 2, ...)",
    )
    .replace(": invalid float literal", ": not a number")
    .replace(
        ": number too large to fit in target type",
        ": too large a whole number for this flag",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_usage_error_becomes_one_line() {
        let missing = "error: the following required arguments were not provided:\n  --length <M>\n  --class <C>\n\nUsage: ridega road generate --class <C> --length <M>\n\nFor more information, try '--help'.\n";
        assert_eq!(
            one_line(missing),
            "the following required arguments were not provided: --length <M>, --class <C>"
        );
        let unknown = "error: unexpected argument '--sed' found\n\n  tip: a similar argument exists: '--seed'\n\nUsage: ridega run\n";
        assert_eq!(
            one_line(unknown),
            "unexpected argument '--sed' found (a similar argument exists: '--seed')"
        );
        let negative =
            "error: invalid value '-1' for '--seed <N>': invalid digit found in string\n";
        assert_eq!(
            one_line(negative),
            "invalid value '-1' for '--seed <N>': not a whole number (0, 1, 2, ...)"
        );
    }
}
