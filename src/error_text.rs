//! How the command line prints an error: the message, then each cause its message does not
//! already hold.
//!
//! anyhow's `{:#}` joins every error of the chain with `: `. The workspace's errors name their
//! cause in their own message *and* return it as their `source()` (a
//! [`controller::FileError`] says `PATH: cannot read: No such file or directory (os error 2)` and
//! its source is that `io::Error`), so a plain `{:#}` would print the OS's reason twice.

/// `e` and its causes joined by `: `, each cause left out when the text so far already holds it.
pub fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if text.is_empty() {
            text = part;
        } else if !part.is_empty() && !text.contains(&part) {
            text.push_str(": ");
            text.push_str(&part);
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::error_text;
    use anyhow::Context as _;

    #[test]
    fn the_os_reason_is_printed_once() {
        let missing = std::env::temp_dir().join("rig-error-text-no-such-file.toml");
        let e = controller::arx::ArxModel::from_toml_file(&missing).expect_err("no such file");
        let plain = format!("{:#}", anyhow::Error::new(e.clone()));
        let os = std::error::Error::source(&e)
            .expect("an io source")
            .to_string();
        // anyhow alone repeats it; ours does not.
        assert_eq!(plain.matches(&os).count(), 2, "{plain}");
        let ours = error_text(&anyhow::Error::new(e));
        assert_eq!(ours.matches(&os).count(), 1, "{ours}");
        assert!(ours.contains("rig-error-text-no-such-file.toml"), "{ours}");
        assert!(ours.contains("cannot read"), "{ours}");
    }

    #[test]
    fn a_context_and_a_cause_that_adds_something_are_kept() {
        let e = anyhow::Error::from(std::io::Error::other("disk full"))
            .context("writing out/metrics.json")
            .context("run `paper-vs`");
        assert_eq!(
            error_text(&e),
            "run `paper-vs`: writing out/metrics.json: disk full"
        );
        let r: anyhow::Result<()> = Err(anyhow::anyhow!("inner")).context("outer");
        assert_eq!(error_text(&r.unwrap_err()), "outer: inner");
    }
}
