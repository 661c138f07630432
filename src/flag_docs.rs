//! docs/commands.md documents every flag of every command: a test walks clap's command tree
//! (`Cli::command()`, no process started) and fails on a long flag that is not under its
//! command's heading (`` ### `rig CMD` ``) in the flag reference. The reference is generated from
//! the same tree: `RIG_UPDATE_DOCS=1 cargo test --release --bin rig flag_docs` rewrites it.

use clap::CommandFactory;

const DOC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/commands.md");
const BEGIN: &str = "<!-- flags:begin -->\n";
const END: &str = "<!-- flags:end -->";

/// Every command below `rig` as (its words, e.g. `rig run`, the command), depth first.
fn commands(cmd: &clap::Command, prefix: &str, out: &mut Vec<(String, clap::Command)>) {
    for sub in cmd.get_subcommands() {
        let words = format!("{prefix} {}", sub.get_name());
        out.push((words.clone(), sub.clone()));
        commands(sub, &words, out);
    }
}

/// The long flags of `cmd` a user types (`--help` and `--version` left out: every command has
/// them).
fn long_flags(cmd: &clap::Command) -> Vec<&clap::Arg> {
    cmd.get_arguments()
        .filter(|a| a.get_long().is_some_and(|l| l != "help" && l != "version"))
        .filter(|a| !a.is_hide_set())
        .collect()
}

fn cell(s: &str) -> String {
    s.split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace('|', "\\|")
}

/// The generated reference: one table per command, one row per long flag.
fn reference(all: &[(String, clap::Command)]) -> String {
    let mut s = String::new();
    for (words, cmd) in all {
        let flags = long_flags(cmd);
        s.push_str(&format!("### `{words}`\n\n"));
        if flags.is_empty() {
            s.push_str("No flags.\n\n");
            continue;
        }
        s.push_str("| flag | value | default | what it does |\n|---|---|---|---|\n");
        for a in flags {
            let long = a.get_long().unwrap_or_default();
            let short = a.get_short().map_or(String::new(), |c| format!(", `-{c}`"));
            let takes = a.get_num_args().is_none_or(|n| n.takes_values())
                && !matches!(
                    a.get_action(),
                    clap::ArgAction::SetTrue | clap::ArgAction::SetFalse | clap::ArgAction::Count
                );
            let value = if takes {
                a.get_value_names()
                    .map(|v| {
                        v.iter()
                            .map(|n| n.to_string())
                            .collect::<Vec<_>>()
                            .join(" ")
                    })
                    .unwrap_or_else(|| long.to_uppercase().replace('-', "_"))
            } else {
                String::new()
            };
            let possible: Vec<String> = if takes {
                a.get_possible_values()
                    .iter()
                    .filter(|p| !p.is_hide_set())
                    .map(|p| p.get_name().to_string())
                    .collect()
            } else {
                Vec::new()
            };
            let value = if possible.is_empty() {
                value
            } else {
                possible.join(" | ")
            };
            let default = a
                .get_default_values()
                .iter()
                .map(|v| v.to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join(",");
            let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
            s.push_str(&format!(
                "| `--{long}`{short} | {} | {} | {} |\n",
                if value.is_empty() {
                    String::new()
                } else {
                    format!("`{}`", cell(&value))
                },
                if default.is_empty() {
                    String::new()
                } else {
                    format!("`{}`", cell(&default))
                },
                cell(&help)
            ));
        }
        s.push('\n');
    }
    s
}

/// The part of `doc` under the heading `` ### `WORDS` `` up to the next heading.
fn section<'a>(doc: &'a str, words: &str) -> Option<&'a str> {
    let heading = format!("### `{words}`\n");
    let start = doc.find(&heading)? + heading.len();
    let rest = &doc[start..];
    let end = rest.find("\n#").map_or(rest.len(), |e| e + 1);
    Some(&rest[..end])
}

#[test]
fn every_long_flag_of_every_command_is_documented_under_its_command() {
    let mut all = Vec::new();
    commands(&crate::Cli::command(), "rig", &mut all);
    assert!(
        all.len() >= 20,
        "the command tree has {} commands",
        all.len()
    );
    let want = reference(&all);
    let mut doc = std::fs::read_to_string(DOC).expect("docs/commands.md");
    if std::env::var_os("RIG_UPDATE_DOCS").is_some() {
        let (head, tail) = match doc.split_once(BEGIN) {
            Some((h, rest)) => (
                h.to_string(),
                rest.split_once(END)
                    .map_or(String::new(), |(_, t)| t.to_string()),
            ),
            None => (doc.clone() + "\n", "\n".to_string()),
        };
        doc = format!("{head}{BEGIN}{want}{END}{tail}");
        std::fs::write(DOC, &doc).expect("writing docs/commands.md");
    }
    let mut missing = Vec::new();
    for (words, cmd) in &all {
        let text = section(&doc, words);
        for a in long_flags(cmd) {
            let flag = format!("`--{}`", a.get_long().unwrap_or_default());
            if !text.is_some_and(|t| t.contains(&flag)) {
                missing.push(format!("{words} {flag}"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "docs/commands.md does not document {} flag(s) under their command's heading:\n  {}\n\
         regenerate the flag reference: RIG_UPDATE_DOCS=1 cargo test --release --bin rig flag_docs",
        missing.len(),
        missing.join("\n  ")
    );
}

#[test]
fn a_flag_missing_from_its_section_is_found() {
    // The check itself: a flag under another command's heading does not count.
    let doc = "### `rig a`\n\n| `--x` |\n\n### `rig b`\n\nNo flags.\n";
    assert!(section(doc, "rig a").is_some_and(|t| t.contains("`--x`")));
    assert!(!section(doc, "rig b").is_some_and(|t| t.contains("`--x`")));
    assert!(section(doc, "rig c").is_none());
}
