//! What commissioning finds: [`Severity`] and [`Finding`], and how an axis is named in them.

/// How much a finding matters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// For the record.
    Note,
    /// Worth a look; the rig is usable.
    Warning,
    /// The rig is not ready for closed-loop control (the command exits non-zero).
    Problem,
    /// The procedure cannot start at all.
    Refusal,
}

impl Severity {
    /// The word printed before a finding: `note`, `WARNING`, `PROBLEM`, `REFUSED`.
    pub fn label(self) -> &'static str {
        match self {
            Severity::Note => "note",
            Severity::Warning => "WARNING",
            Severity::Problem => "PROBLEM",
            Severity::Refusal => "REFUSED",
        }
    }
}

/// One thing commissioning found.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// How much it matters.
    pub severity: Severity,
    /// What, with the figure and what was expected.
    pub text: String,
}

impl Finding {
    /// A finding of `severity` saying `text`.
    pub fn new(severity: Severity, text: impl Into<String>) -> Self {
        Finding {
            severity,
            text: text.into(),
        }
    }
}

/// "axis 1 (M1)" for axis index 0.
pub fn axis_name(axis: usize) -> String {
    format!("axis {} (M{})", axis + 1, axis + 1)
}
