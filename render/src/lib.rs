//! The viewer (issue 5 fills it).
