//! Tokens of the affordance language, and the logical lines Python's layout makes of
//! them.

use logos::{Lexer, Logos};

use crate::error::{CompileErrorKind, Diag};

/// Why the lexer stopped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) enum LexError {
    #[default]
    UnexpectedChar,
    UnterminatedString,
}

#[derive(Logos, Clone, Copy, Debug, PartialEq, Eq)]
#[logos(error = LexError)]
#[logos(skip r"[ \t\f\r]+")]
#[logos(skip r"\\\r?\n")]
#[logos(skip r"#[^\n]*")]
pub(crate) enum Tok {
    #[token("\n")]
    Newline,
    #[token("def")]
    Def,
    #[token("return")]
    Return,
    #[token("if")]
    If,
    #[token("else")]
    Else,
    #[token("and")]
    And,
    #[token("or")]
    Or,
    #[token("not")]
    Not,
    #[token("True")]
    True,
    #[token("False")]
    False,
    #[regex("[A-Za-z_][A-Za-z0-9_]*")]
    Name,
    #[regex(r"[0-9]+(\.[0-9]*)?([eE][+-]?[0-9]+)?")]
    #[regex(r"\.[0-9]+([eE][+-]?[0-9]+)?")]
    Number,
    #[token("\"", |lex| quoted(lex, b'"'))]
    #[token("'", |lex| quoted(lex, b'\''))]
    Str,
    #[token("(")]
    LParen,
    #[token(")")]
    RParen,
    #[token("[")]
    LBracket,
    #[token("]")]
    RBracket,
    #[token("{")]
    LBrace,
    #[token("}")]
    RBrace,
    #[token(",")]
    Comma,
    #[token(":")]
    Colon,
    #[token(".")]
    Dot,
    #[token("=")]
    Assign,
    #[token("+")]
    Plus,
    #[token("-")]
    Minus,
    #[token("*")]
    Star,
    #[token("/")]
    Slash,
    #[token("|")]
    Pipe,
    #[token("&")]
    Amp,
    #[token("<")]
    Lt,
    #[token("<=")]
    Le,
    #[token(">")]
    Gt,
    #[token(">=")]
    Ge,
    #[token("==")]
    EqEq,
    #[token("!=")]
    NotEq,
    /// `x += 1` and its kin.
    #[token("+=")]
    #[token("-=")]
    #[token("*=")]
    #[token("/=")]
    #[token("|=")]
    #[token("&=")]
    #[token("%=")]
    #[token("//=")]
    #[token("**=")]
    AugAssign,
    /// Python operators the language leaves out, lexed so errors can name them.
    #[token("**")]
    #[token("//")]
    #[token("%")]
    #[token("@")]
    #[token("^")]
    #[token("~")]
    #[token("<<")]
    #[token(">>")]
    #[token(";")]
    #[token("->")]
    #[token(":=")]
    Unsupported,
    /// End of input (added after lexing).
    End,
}

/// Scans a string literal after its opening quote: `"..."`, `'...'` or a triple-quoted
/// docstring. Backslash escapes the next character.
fn quoted(lex: &mut Lexer<'_, Tok>, quote: u8) -> Result<(), LexError> {
    let rest = lex.remainder().as_bytes();
    if rest.len() >= 2 && rest[0] == quote && rest[1] == quote {
        let body = &rest[2..];
        let close = body
            .windows(3)
            .position(|w| w == [quote, quote, quote])
            .ok_or(LexError::UnterminatedString)?;
        lex.bump(2 + close + 3);
        return Ok(());
    }
    let mut i = 0;
    while let Some(&b) = rest.get(i) {
        match b {
            b'\\' if rest.get(i + 1).is_some_and(|&n| n != b'\n') => i += 2,
            b'\n' => break,
            b if b == quote => {
                lex.bump(i + 1);
                return Ok(());
            }
            _ => i += 1,
        }
    }
    Err(LexError::UnterminatedString)
}

/// One token with its byte span. `indent` is the width of the leading whitespace when
/// the token starts a logical line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Token {
    pub(crate) tok: Tok,
    pub(crate) start: u32,
    pub(crate) end: u32,
    pub(crate) indent: Option<u32>,
}

/// Lexes `source` into logical lines: a `Newline` ends each line that has tokens
/// (blank and comment lines vanish), newlines inside brackets join lines as in Python,
/// and the stream ends with `End`.
pub(crate) fn tokenize(source: &str) -> Result<Vec<Token>, Diag> {
    let mut out: Vec<Token> = Vec::new();
    let mut brackets = 0usize;
    let mut line_begin = 0usize;
    let mut at_line_start = true;
    let mut lexer = Tok::lexer(source);
    while let Some(result) = lexer.next() {
        let span = lexer.span();
        let tok = match result {
            Ok(tok) => tok,
            Err(e) => return Err(lex_error(source, span.start, e)),
        };
        let (start, end) = (offset(span.start), offset(span.end));
        if tok == Tok::Newline {
            line_begin = span.end;
            if brackets == 0 {
                if out.last().is_some_and(|t| t.tok != Tok::Newline) {
                    out.push(Token {
                        tok,
                        start,
                        end,
                        indent: None,
                    });
                }
                at_line_start = true;
            }
            continue;
        }
        match tok {
            Tok::LParen | Tok::LBracket | Tok::LBrace => brackets += 1,
            Tok::RParen | Tok::RBracket | Tok::RBrace => brackets = brackets.saturating_sub(1),
            _ => {}
        }
        let indent = at_line_start.then(|| offset(span.start - line_begin));
        at_line_start = false;
        out.push(Token {
            tok,
            start,
            end,
            indent,
        });
    }
    let end = offset(source.len());
    if out.last().is_some_and(|t| t.tok != Tok::Newline) {
        out.push(Token {
            tok: Tok::Newline,
            start: end,
            end,
            indent: None,
        });
    }
    out.push(Token {
        tok: Tok::End,
        start: end,
        end,
        indent: Some(0),
    });
    Ok(out)
}

fn offset(i: usize) -> u32 {
    // Sources are bounded by `ProgramLimits::max_source_bytes` long before this matters.
    u32::try_from(i).unwrap_or(u32::MAX)
}

fn lex_error(source: &str, at: usize, e: LexError) -> Diag {
    let c = source
        .get(at..)
        .and_then(|s| s.chars().next())
        .unwrap_or(' ');
    let message = match e {
        LexError::UnterminatedString => {
            "string literal is not closed: expected a closing quote on the same line, \
             as in \"red cube\""
                .to_string()
        }
        LexError::UnexpectedChar if c == '`' => {
            "unexpected character '`': send the program alone, without Markdown code fences"
                .to_string()
        }
        LexError::UnexpectedChar if c == '!' => {
            "unexpected character '!': use `not x` for negation or `!=` for inequality".to_string()
        }
        LexError::UnexpectedChar => format!(
            "unexpected character {c:?}: expected names, numbers, \"strings\", operators \
             + - * / | & < <= > >= == != and ( ) [ ] , : . ="
        ),
    };
    Diag::new(CompileErrorKind::Syntax, at, message)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn kinds(src: &str) -> Vec<Tok> {
        tokenize(src).unwrap().into_iter().map(|t| t.tok).collect()
    }

    #[test]
    fn keywords_names_numbers_and_operators() {
        use Tok::*;
        assert_eq!(
            kinds("def f(b): return b.x1 <= 2.5e1 and not True"),
            [
                Def, Name, LParen, Name, RParen, Colon, Return, Name, Dot, Name, Le, Number, And,
                Not, True, Newline, End
            ]
        );
        assert_eq!(kinds(".5 10. 3"), [Number, Number, Number, Newline, End]);
        assert_eq!(
            kinds("a ** b // c"),
            [Name, Unsupported, Name, Unsupported, Name, Newline, End]
        );
        assert_eq!(kinds("x += 1"), [Name, AugAssign, Number, Newline, End]);
        assert_eq!(kinds("definitely"), [Name, Newline, End]);
    }

    #[test]
    fn strings_with_escapes_and_docstrings() {
        let toks = tokenize(r#"boxes["red \"x\" cube"] '' """doc "quoted" """"#).unwrap();
        let strs: Vec<_> = toks.iter().filter(|t| t.tok == Tok::Str).collect();
        assert_eq!(strs.len(), 3);
        assert_eq!(strs[0].end - strs[0].start, 16);
        assert_eq!(strs[1].end - strs[1].start, 2);
        assert_eq!(strs[2].end - strs[2].start, 19);
    }

    #[test]
    fn unterminated_strings_and_stray_characters_are_errors() {
        let e = tokenize("x = \"red cube\ny = 1").unwrap_err();
        assert_eq!(e.offset, 4);
        assert!(e.message.contains("not closed"));
        assert!(tokenize("\"\"\" never closed").is_err());
        let e = tokenize("a $ b").unwrap_err();
        assert_eq!(e.offset, 2);
        assert!(e.message.contains("'$'"));
        assert!(
            tokenize("```python")
                .unwrap_err()
                .message
                .contains("code fences")
        );
    }

    #[test]
    fn layout_joins_bracketed_lines_and_drops_blank_ones() {
        let toks = tokenize("def f(\n  b):\n\n    # note\n    return b\n").unwrap();
        let kinds: Vec<_> = toks.iter().map(|t| t.tok).collect();
        use Tok::*;
        assert_eq!(
            kinds,
            [
                Def, Name, LParen, Name, RParen, Colon, Newline, Return, Name, Newline, End
            ]
        );
        assert_eq!(toks[0].indent, Some(0));
        assert_eq!(toks[3].indent, None);
        assert_eq!(toks[7].indent, Some(4));
    }

    #[test]
    fn backslash_continues_a_line() {
        assert_eq!(
            kinds("a = 1 + \\\n  2"),
            [
                Tok::Name,
                Tok::Assign,
                Tok::Number,
                Tok::Plus,
                Tok::Number,
                Tok::Newline,
                Tok::End
            ]
        );
    }
}
