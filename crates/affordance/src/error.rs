//! Compile errors, positioned and worded so a model can repair its program from them.

/// What kind of mistake a [`CompileError`] reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CompileErrorKind {
    /// Not valid syntax of the language (stray character, missing `)`, bad indentation).
    Syntax,
    /// Python that the language leaves out: loops, imports, `if` statements, lists,
    /// keyword arguments, other operators.
    Unsupported,
    /// A name that is neither assigned before nor `boxes`/`initial`.
    UnknownName,
    /// A call to a function that is not built in.
    UnknownFunction,
    /// `boxes["..."]` or `initial["..."]` with a label that is not one of the plan's.
    UnknownLabel,
    /// An attribute that the value does not have.
    UnknownAttribute,
    /// A call with too few or too many arguments.
    ArgumentCount,
    /// A value of the wrong type for an operator, argument, condition or return.
    Type,
    /// A function without a final `return`.
    MissingReturn,
    /// The program's outline: missing `satisfied`, a duplicate or unknown function, a
    /// wrong parameter list, code after `return`.
    Structure,
    /// A hard bound of [`ProgramLimits`](crate::ProgramLimits) was exceeded.
    Limit,
    /// The compile context itself is unusable (target not among the labels, zero-size
    /// image).
    Context,
}

impl CompileErrorKind {
    /// A stable lower-case name, for logs and metric labels.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Syntax => "syntax",
            Self::Unsupported => "unsupported",
            Self::UnknownName => "unknown_name",
            Self::UnknownFunction => "unknown_function",
            Self::UnknownLabel => "unknown_label",
            Self::UnknownAttribute => "unknown_attribute",
            Self::ArgumentCount => "argument_count",
            Self::Type => "type",
            Self::MissingReturn => "missing_return",
            Self::Structure => "structure",
            Self::Limit => "limit",
            Self::Context => "context",
        }
    }
}

/// Why a program did not compile. Displays as `line:column: message`, where the message
/// says what was wrong and what was expected instead, listing the known functions,
/// labels or attributes where that helps. Lines and columns count from 1; columns count
/// characters.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{line}:{column}: {message}")]
pub struct CompileError {
    /// The kind of mistake.
    pub kind: CompileErrorKind,
    /// Line of the offending text, from 1.
    pub line: u32,
    /// Column of the offending text, from 1, in characters.
    pub column: u32,
    /// What was wrong and what was expected.
    pub message: String,
}

/// An error located by byte offset, before the line and column are worked out.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Diag {
    pub(crate) kind: CompileErrorKind,
    pub(crate) offset: usize,
    pub(crate) message: String,
}

impl Diag {
    pub(crate) fn new(kind: CompileErrorKind, offset: usize, message: impl Into<String>) -> Self {
        Self {
            kind,
            offset,
            message: message.into(),
        }
    }

    /// Places the error in `source`, counting lines and characters up to its offset.
    pub(crate) fn locate(self, source: &str) -> CompileError {
        let mut offset = self.offset.min(source.len());
        while !source.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &source[..offset];
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let line = before.bytes().filter(|&b| b == b'\n').count() + 1;
        let column = before[line_start..].chars().count() + 1;
        CompileError {
            kind: self.kind,
            line: u32::try_from(line).unwrap_or(u32::MAX),
            column: u32::try_from(column).unwrap_or(u32::MAX),
            message: self.message,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locates_lines_and_character_columns() {
        let src = "ab\n\u{e9}\u{e9}x\n";
        let e = Diag::new(CompileErrorKind::Syntax, 7, "m").locate(src);
        assert_eq!((e.line, e.column), (2, 3));
        assert_eq!(e.to_string(), "2:3: m");
        let start = Diag::new(CompileErrorKind::Syntax, 0, "m").locate(src);
        assert_eq!((start.line, start.column), (1, 1));
        let past = Diag::new(CompileErrorKind::Syntax, 999, "m").locate(src);
        assert_eq!((past.line, past.column), (3, 1));
        // An offset inside a multi-byte character lands on the character.
        let mid = Diag::new(CompileErrorKind::Syntax, 4, "m").locate(src);
        assert_eq!((mid.line, mid.column), (2, 1));
    }
}
