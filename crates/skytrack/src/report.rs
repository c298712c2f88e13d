//! The one line a failed command prints: the error and each of its causes, each once.
//!
//! Library errors name what they are about (the file, the topic, the key) and many also show
//! their cause in their own message, which the cause then repeats in the error chain; printed
//! with `{:#}`, a missing bag read "…: no such bag: …: no such bag". Here a cause whose text the
//! line already holds is left out.

/// `e` and its causes, outermost first, joined by ": ", each cause once, on one line.
pub fn one_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string().replace('\n', " ");
        if text.is_empty() || line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

#[cfg(test)]
mod tests {
    use anyhow::Context;

    use super::*;

    /// An error that shows its cause in its message and also returns it as its source, as a
    /// thiserror variant `#[error("input {path}: {source}")]` does.
    #[derive(Debug)]
    struct Input {
        path: String,
        source: std::io::Error,
    }

    impl std::fmt::Display for Input {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "input {}: {}", self.path, self.source)
        }
    }

    impl std::error::Error for Input {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.source)
        }
    }

    #[test]
    fn a_cause_already_in_its_parents_message_is_printed_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "bag.mcap: no such bag");
        let e = Err::<(), _>(Input {
            path: "bag.mcap".into(),
            source: io,
        })
        .context("replay of bag.mcap")
        .unwrap_err();
        assert_eq!(
            format!("{e:#}"),
            "replay of bag.mcap: input bag.mcap: bag.mcap: no such bag: bag.mcap: no such bag"
        );
        assert_eq!(
            one_line(&e),
            "replay of bag.mcap: input bag.mcap: bag.mcap: no such bag"
        );
    }

    #[test]
    fn causes_not_in_the_message_are_all_kept() {
        let e = anyhow::anyhow!("disk full")
            .context("writing out.mcap")
            .context("replay");
        assert_eq!(one_line(&e), "replay: writing out.mcap: disk full");
    }
}
