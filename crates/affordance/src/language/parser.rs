//! Parses tokens into the flat syntax tree, enforcing the nesting and size bounds as it
//! goes.
//!
//! Expressions are parsed by precedence climbing: a chain of left-associative operators
//! (`1+1+1+...`) or of attributes and subscripts (`b.x1.x1...`) is built in a loop, not
//! by recursion, and each new node's height is checked against the depth bound, so such
//! a chain is rejected at its 65th link without the stack growing. Recursion happens
//! only for parentheses, prefix operators, call arguments, subscripts and the branches
//! of a conditional, and each recursive step passes the same depth check first.

use super::ast::{
    Ast, BinOp, CmpOp, CompareLink, Expr, ExprId, ExprKind, Function, LogicOp, Span, Stmt,
};
use super::builtins;
use super::lexer::{Tok, Token, tokenize};
use crate::error::{CompileErrorKind as Kind, Diag};
use crate::limits::ProgramLimits;

const BP_TERNARY: u8 = 1;
const BP_OR: u8 = 2;
const BP_AND: u8 = 3;
const BP_NOT: u8 = 4;
const BP_CMP: u8 = 5;
const BP_BITOR: u8 = 6;
const BP_BITAND: u8 = 7;
const BP_ADD: u8 = 8;
const BP_MUL: u8 = 9;
const BP_UNARY: u8 = 10;

enum Infix {
    Binary(BinOp),
    Logic(LogicOp),
    Compare,
}

fn infix(tok: Tok) -> Option<(Infix, u8)> {
    Some(match tok {
        Tok::Or => (Infix::Logic(LogicOp::Or), BP_OR),
        Tok::And => (Infix::Logic(LogicOp::And), BP_AND),
        Tok::Lt | Tok::Le | Tok::Gt | Tok::Ge | Tok::EqEq | Tok::NotEq => (Infix::Compare, BP_CMP),
        Tok::Pipe => (Infix::Binary(BinOp::Or), BP_BITOR),
        Tok::Amp => (Infix::Binary(BinOp::And), BP_BITAND),
        Tok::Plus => (Infix::Binary(BinOp::Add), BP_ADD),
        Tok::Minus => (Infix::Binary(BinOp::Sub), BP_ADD),
        Tok::Star => (Infix::Binary(BinOp::Mul), BP_MUL),
        Tok::Slash => (Infix::Binary(BinOp::Div), BP_MUL),
        _ => return None,
    })
}

fn compare_op(tok: Tok) -> Option<CmpOp> {
    Some(match tok {
        Tok::Lt => CmpOp::Lt,
        Tok::Le => CmpOp::Le,
        Tok::Gt => CmpOp::Gt,
        Tok::Ge => CmpOp::Ge,
        Tok::EqEq => CmpOp::Eq,
        Tok::NotEq => CmpOp::Ne,
        _ => return None,
    })
}

const BODY_RULE: &str = "a function body holds assignments `name = expression` and ends \
                         with `return expression`";

/// The message for a Python statement keyword the language leaves out.
fn unsupported_statement(word: &str) -> Option<String> {
    Some(match word {
        "for" | "while" => format!(
            "loops are not supported: {BODY_RULE}; to combine several regions use \
             union(a, b, ...) or `a | b`"
        ),
        "import" | "from" => format!(
            "imports are not supported: the built-in functions are always available, call \
             them directly: {}",
            builtins::names()
        ),
        "class" | "lambda" | "with" | "try" | "except" | "finally" | "raise" | "global"
        | "nonlocal" | "del" | "pass" | "assert" | "yield" | "async" | "await" | "break"
        | "continue" | "elif" => format!("`{word}` is not supported: {BODY_RULE}"),
        _ => return None,
    })
}

struct Parser<'s> {
    src: &'s str,
    toks: Vec<Token>,
    pos: usize,
    ast: Ast,
    heights: Vec<u32>,
    max_depth: usize,
    max_nodes: usize,
    depth: usize,
    /// Errors found so far; parsing goes on after each at the next statement or
    /// function, so that one report lists every mistake it can tell apart.
    diags: Vec<Diag>,
}

/// Errors one parse reports at most; past them the rest is not worth reading.
const MAX_DIAGS: usize = 16;

/// Parses `source` (already checked against `max_source_bytes`).
pub(crate) fn parse(source: &str, limits: &ProgramLimits) -> Result<Ast, Vec<Diag>> {
    let toks = tokenize(source).map_err(|d| vec![d])?;
    let mut p = Parser {
        src: source,
        toks,
        pos: 0,
        ast: Ast::default(),
        heights: Vec::new(),
        max_depth: limits.depth(),
        max_nodes: limits.max_nodes,
        depth: 0,
        diags: Vec::new(),
    };
    if let Err(fatal) = p.module() {
        p.diags.push(fatal);
    }
    if p.diags.is_empty() {
        Ok(p.ast)
    } else {
        Err(p.diags)
    }
}

impl<'s> Parser<'s> {
    fn peek(&self) -> Token {
        self.peek_at(0)
    }

    fn peek_at(&self, ahead: usize) -> Token {
        let last = self.toks.len() - 1;
        self.toks[(self.pos + ahead).min(last)]
    }

    fn advance(&mut self) -> Token {
        let t = self.peek();
        if t.tok != Tok::End {
            self.pos += 1;
        }
        t
    }

    fn at(&self, tok: Tok) -> bool {
        self.peek().tok == tok
    }

    fn text(&self, t: Token) -> &'s str {
        Span {
            start: t.start,
            end: t.end,
        }
        .text(self.src)
    }

    fn describe(&self, t: Token) -> String {
        match t.tok {
            Tok::Newline => "end of line".into(),
            Tok::End => "end of input".into(),
            Tok::Name => format!("name `{}`", self.text(t)),
            Tok::Number => format!("number `{}`", self.text(t)),
            Tok::Str => "a string".into(),
            _ => format!("`{}`", self.text(t)),
        }
    }

    fn error(&self, kind: Kind, at: u32, message: impl Into<String>) -> Diag {
        Diag::new(kind, at as usize, message)
    }

    fn expect(&mut self, tok: Tok, what: &str) -> Result<Token, Diag> {
        let t = self.peek();
        if t.tok == tok {
            return Ok(self.advance());
        }
        Err(self.error(
            Kind::Syntax,
            t.start,
            format!("expected {what}, found {}", self.describe(t)),
        ))
    }

    fn end_of_line(&mut self) -> Result<(), Diag> {
        let t = self.peek();
        match t.tok {
            Tok::Newline => {
                self.advance();
                Ok(())
            }
            Tok::Comma => Err(self.error(
                Kind::Unsupported,
                t.start,
                "tuples are not supported: a function returns one region; combine regions \
                 with union(a, b) or `a | b`",
            )),
            Tok::Unsupported if self.text(t) == ";" => Err(self.error(
                Kind::Unsupported,
                t.start,
                "`;` is not supported: put each statement on its own line",
            )),
            _ => Err(self.error(
                Kind::Syntax,
                t.start,
                format!(
                    "expected end of line after the statement, found {}",
                    self.describe(t)
                ),
            )),
        }
    }

    fn span(&self, id: ExprId) -> Span {
        self.ast.expr(id).span
    }

    fn height(&self, id: ExprId) -> u32 {
        self.heights[id as usize]
    }

    fn too_deep(&self, at: u32) -> Diag {
        self.error(
            Kind::Limit,
            at,
            format!(
                "expression nested too deeply: more than {} levels of operators, calls, \
                 attributes, subscripts or parentheses; split it into assignments such as \
                 `a = ...` on separate lines",
                self.max_depth
            ),
        )
    }

    /// Adds a node of `height`, refusing it past the depth or node bound.
    fn node(&mut self, kind: ExprKind, span: Span, height: u32) -> Result<ExprId, Diag> {
        if height as usize > self.max_depth {
            return Err(self.too_deep(span.start));
        }
        if self.ast.exprs.len() >= self.max_nodes {
            return Err(self.error(
                Kind::Limit,
                span.start,
                format!(
                    "program too large: more than {} expression nodes; a program needs only \
                     a few assignments and one return per function",
                    self.max_nodes
                ),
            ));
        }
        let id = u32::try_from(self.ast.exprs.len()).unwrap_or(u32::MAX);
        self.ast.exprs.push(Expr { kind, span });
        self.heights.push(height);
        Ok(id)
    }

    /// Records `diag` and skips to the next line that starts at `indent` columns or
    /// fewer (the next statement of a body, or the next top-level line): the lines
    /// between belong to the construct that failed. Returns the error itself once too
    /// many have been found, or for a bound on the program's size, which ends parsing.
    fn recover(&mut self, diag: Diag, indent: u32) -> Result<(), Diag> {
        if diag.kind == Kind::Limit || self.diags.len() + 1 >= MAX_DIAGS {
            return Err(diag);
        }
        self.diags.push(diag);
        loop {
            let t = self.advance();
            if t.tok == Tok::End {
                return Ok(());
            }
            if t.tok == Tok::Newline {
                let next = self.peek();
                if next.tok == Tok::End || next.indent.is_some_and(|i| i <= indent) {
                    return Ok(());
                }
            }
        }
    }

    fn module(&mut self) -> Result<(), Diag> {
        loop {
            if let Err(diag) = self.top_level() {
                self.recover(diag, 0)?;
            } else if self.peek().tok == Tok::End {
                return Ok(());
            }
        }
    }

    /// One top-level line: a function, a docstring or a blank line.
    fn top_level(&mut self) -> Result<(), Diag> {
        {
            let t = self.peek();
            match t.tok {
                Tok::End => return Ok(()),
                Tok::Newline => {
                    self.advance();
                }
                _ if t.indent.is_some_and(|i| i > 0) => {
                    return Err(self.error(
                        Kind::Syntax,
                        t.start,
                        "unexpected indentation: each function starts with `def` at the \
                         start of a line, and only its body is indented",
                    ));
                }
                Tok::Def => {
                    let f = self.function()?;
                    self.ast.functions.push(f);
                }
                Tok::Str => {
                    // A module docstring.
                    self.advance();
                    self.end_of_line()?;
                }
                Tok::Name if unsupported_statement(self.text(t)).is_some() => {
                    let message = unsupported_statement(self.text(t)).unwrap_or_default();
                    return Err(self.error(Kind::Unsupported, t.start, message));
                }
                Tok::If => return Err(self.if_statement(t)),
                _ => {
                    return Err(self.error(
                        Kind::Structure,
                        t.start,
                        format!(
                            "expected `def satisfied(boxes):` or `def unsatisfied(boxes):`, \
                             found {}; all code goes inside these functions",
                            self.describe(t)
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    fn if_statement(&self, t: Token) -> Diag {
        self.error(
            Kind::Unsupported,
            t.start,
            "`if` statements are not supported: use a conditional expression, e.g. \
             `return a if condition else b`",
        )
    }

    fn function(&mut self) -> Result<Function, Diag> {
        let def = self.advance();
        let name = self.expect(
            Tok::Name,
            "a function name after `def` (`satisfied` or `unsatisfied`)",
        )?;
        self.expect(Tok::LParen, "`(` after the function name")?;
        let mut params = Vec::new();
        while !self.at(Tok::RParen) {
            let p = self.expect(Tok::Name, "a parameter name, as in `def satisfied(boxes):`")?;
            if self.at(Tok::Assign) || self.at(Tok::Colon) {
                let t = self.peek();
                return Err(self.error(
                    Kind::Unsupported,
                    t.start,
                    "parameter defaults and annotations are not supported: write \
                     `def satisfied(boxes):`",
                ));
            }
            params.push(Span {
                start: p.start,
                end: p.end,
            });
            if !self.at(Tok::Comma) {
                break;
            }
            self.advance();
        }
        self.expect(Tok::RParen, "`)` to close the parameter list")?;
        let t = self.peek();
        if t.tok == Tok::Unsupported && self.text(t) == "->" {
            return Err(self.error(
                Kind::Unsupported,
                t.start,
                "return annotations are not supported: write `def satisfied(boxes):`",
            ));
        }
        self.expect(Tok::Colon, "`:` after the parameter list")?;
        let mut body = Vec::new();
        if self.at(Tok::Newline) {
            self.advance();
            let first = self.peek();
            let indent = first.indent.unwrap_or(0);
            if indent == 0 {
                return Err(self.error(
                    Kind::Syntax,
                    first.start,
                    format!(
                        "expected the indented body of `{}` after `:`, found {}; indent its \
                         lines with 4 spaces",
                        self.text(name),
                        self.describe(first)
                    ),
                ));
            }
            loop {
                let t = self.peek();
                let line_indent = t.indent.unwrap_or(0);
                if t.tok == Tok::End || line_indent == 0 {
                    break;
                }
                let statement = if line_indent == indent {
                    self.statement(&mut body)
                } else {
                    Err(self.error(
                        Kind::Syntax,
                        t.start,
                        format!(
                            "inconsistent indentation: expected {indent} columns like the \
                             first line of the body, found {line_indent}"
                        ),
                    ))
                };
                if let Err(diag) = statement {
                    // The body goes on at its next line of the same indentation.
                    self.recover(diag, indent)?;
                }
            }
        } else {
            self.statement(&mut body)?;
        }
        Ok(Function {
            name: Span {
                start: name.start,
                end: name.end,
            },
            params,
            body,
            at: def.start,
        })
    }

    fn statement(&mut self, body: &mut Vec<Stmt>) -> Result<(), Diag> {
        let t = self.peek();
        match t.tok {
            Tok::Return => {
                self.advance();
                if matches!(self.peek().tok, Tok::Newline | Tok::End) {
                    return Err(self.error(
                        Kind::Syntax,
                        t.start,
                        "`return` needs a value: return a region, e.g. \
                         `return shrink(bowl, 10, 10)`",
                    ));
                }
                let value = self.expr()?;
                self.end_of_line()?;
                body.push(Stmt::Return { at: t.start, value });
                return Ok(());
            }
            Tok::If => return Err(self.if_statement(t)),
            Tok::Def => {
                return Err(self.error(
                    Kind::Unsupported,
                    t.start,
                    "nested functions are not supported: define `satisfied` and \
                     `unsatisfied` at the top level, each with its own body",
                ));
            }
            Tok::Str if body.is_empty() && self.peek_at(1).tok == Tok::Newline => {
                // A docstring.
                self.advance();
                self.advance();
                return Ok(());
            }
            Tok::Name => {
                if let Some(message) = unsupported_statement(self.text(t)) {
                    return Err(self.error(Kind::Unsupported, t.start, message));
                }
                match self.peek_at(1).tok {
                    Tok::Assign => {
                        self.advance();
                        self.advance();
                        let value = self.expr()?;
                        self.end_of_line()?;
                        body.push(Stmt::Assign {
                            name: Span {
                                start: t.start,
                                end: t.end,
                            },
                            value,
                        });
                        return Ok(());
                    }
                    Tok::AugAssign => {
                        let op = self.peek_at(1);
                        return Err(self.error(
                            Kind::Unsupported,
                            op.start,
                            format!(
                                "augmented assignment `{}` is not supported: write \
                                 `{name} = {name} {} ...`",
                                self.text(op),
                                self.text(op).trim_end_matches('='),
                                name = self.text(t)
                            ),
                        ));
                    }
                    _ => {}
                }
            }
            _ => {}
        }
        let e = self.expr()?;
        let next = self.peek();
        let (kind, message) = match next.tok {
            Tok::Assign => (
                Kind::Unsupported,
                "only a plain name can be assigned, as in `bowl = boxes[\"red bowl\"]`".to_string(),
            ),
            Tok::Comma => (
                Kind::Unsupported,
                "tuples and multiple assignment are not supported: assign one name per line"
                    .to_string(),
            ),
            Tok::Newline | Tok::End => (
                Kind::Structure,
                format!("this expression's value is not used: {BODY_RULE}"),
            ),
            _ => return self.end_of_line(),
        };
        let at = if next.tok == Tok::Assign || next.tok == Tok::Comma {
            next.start
        } else {
            self.span(e).start
        };
        Err(self.error(kind, at, message))
    }

    fn enter(&mut self, at: u32) -> Result<(), Diag> {
        if self.depth >= self.max_depth {
            return Err(self.too_deep(at));
        }
        self.depth += 1;
        Ok(())
    }

    fn expr(&mut self) -> Result<ExprId, Diag> {
        self.expr_bp(0)
    }

    fn expr_bp(&mut self, min_bp: u8) -> Result<ExprId, Diag> {
        self.enter(self.peek().start)?;
        let result = self.expr_bp_inner(min_bp);
        self.depth -= 1;
        result
    }

    fn expr_bp_inner(&mut self, min_bp: u8) -> Result<ExprId, Diag> {
        let mut lhs = self.prefix()?;
        loop {
            let t = self.peek();
            if t.tok == Tok::If {
                if min_bp > BP_TERNARY {
                    break;
                }
                self.advance();
                let cond = self.expr_bp(BP_OR)?;
                self.expect(
                    Tok::Else,
                    "`else` to finish the conditional `a if condition else b`",
                )?;
                let otherwise = self.expr_bp(BP_TERNARY)?;
                let height = 1 + self
                    .height(lhs)
                    .max(self.height(cond))
                    .max(self.height(otherwise));
                let span = self.span(lhs).to(self.span(otherwise));
                lhs = self.node(
                    ExprKind::IfElse {
                        then: lhs,
                        cond,
                        otherwise,
                    },
                    span,
                    height,
                )?;
                continue;
            }
            self.refuse_unsupported_infix(t)?;
            let Some((op, bp)) = infix(t.tok) else { break };
            if bp < min_bp {
                break;
            }
            lhs = match op {
                Infix::Compare => self.compare_chain(lhs)?,
                Infix::Binary(op) => {
                    self.advance();
                    let rhs = self.expr_bp(bp + 1)?;
                    let height = 1 + self.height(lhs).max(self.height(rhs));
                    let span = self.span(lhs).to(self.span(rhs));
                    self.node(
                        ExprKind::Binary {
                            op,
                            lhs,
                            rhs,
                            op_at: t.start,
                        },
                        span,
                        height,
                    )?
                }
                Infix::Logic(op) => {
                    self.advance();
                    let rhs = self.expr_bp(bp + 1)?;
                    let height = 1 + self.height(lhs).max(self.height(rhs));
                    let span = self.span(lhs).to(self.span(rhs));
                    self.node(ExprKind::Logic { op, lhs, rhs }, span, height)?
                }
            };
        }
        Ok(lhs)
    }

    /// Names an operator that may follow an operand in Python but not here.
    fn refuse_unsupported_infix(&self, t: Token) -> Result<(), Diag> {
        let word = self.text(t);
        let message = match t.tok {
            Tok::Unsupported if word != ";" && word != "->" => format!(
                "operator `{word}` is not supported: the operators are + - * / on numbers, \
                 | & - on regions, < <= > >= == != and `and` `or` `not`"
            ),
            Tok::Name if word == "in" || word == "is" => format!(
                "`{word}` is not supported: compare numbers with < <= > >= == !=, or test a \
                 point with contains(region, point)"
            ),
            Tok::Not => {
                "`not in` is not supported: test a point with contains(region, point)".to_string()
            }
            _ => return Ok(()),
        };
        Err(self.error(Kind::Unsupported, t.start, message))
    }

    fn compare_chain(&mut self, first: ExprId) -> Result<ExprId, Diag> {
        let mut links = Vec::new();
        let mut height = self.height(first);
        let mut end = self.span(first);
        while let Some(op) = compare_op(self.peek().tok) {
            let t = self.advance();
            let rhs = self.expr_bp(BP_CMP + 1)?;
            height = height.max(self.height(rhs));
            end = self.span(rhs);
            links.push(CompareLink {
                op,
                op_at: t.start,
                rhs,
            });
        }
        let first_link = u32::try_from(self.ast.links.len()).unwrap_or(u32::MAX);
        let count = u32::try_from(links.len()).unwrap_or(u32::MAX);
        self.ast.links.extend(links);
        let span = self.span(first).to(end);
        self.node(
            ExprKind::Compare {
                first,
                first_link,
                count,
            },
            span,
            height + 1,
        )
    }

    fn prefix(&mut self) -> Result<ExprId, Diag> {
        let t = self.peek();
        let span = Span {
            start: t.start,
            end: t.end,
        };
        let atom = match t.tok {
            Tok::Minus | Tok::Not => return self.prefix_operator(t),
            Tok::Plus => {
                self.advance();
                return self.expr_bp(BP_UNARY);
            }
            Tok::Number => {
                self.advance();
                let value = self.number(t)?;
                self.node(ExprKind::Number(value), span, 1)?
            }
            Tok::True | Tok::False => {
                self.advance();
                self.node(ExprKind::Bool(t.tok == Tok::True), span, 1)?
            }
            Tok::Str => {
                self.advance();
                let index = u32::try_from(self.ast.strings.len()).unwrap_or(u32::MAX);
                self.ast.strings.push(unescape(self.text(t)));
                self.node(ExprKind::Str(index), span, 1)?
            }
            Tok::Name if !matches!(self.text(t), "lambda" | "None") => {
                self.advance();
                self.node(ExprKind::Name, span, 1)?
            }
            Tok::LParen => {
                self.advance();
                let inner = self.expr()?;
                self.close_paren()?;
                inner
            }
            _ => return Err(self.prefix_error(t)),
        };
        self.postfix(atom)
    }

    fn prefix_operator(&mut self, t: Token) -> Result<ExprId, Diag> {
        self.advance();
        let minus = t.tok == Tok::Minus;
        let operand = self.expr_bp(if minus { BP_UNARY } else { BP_NOT })?;
        let kind = if minus {
            ExprKind::Neg(operand)
        } else {
            ExprKind::Not(operand)
        };
        let height = self.height(operand) + 1;
        let span = Span {
            start: t.start,
            end: t.end,
        }
        .to(self.span(operand));
        self.node(kind, span, height)
    }

    fn number(&self, t: Token) -> Result<f64, Diag> {
        match self.text(t).parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error(
                Kind::Syntax,
                t.start,
                "number out of range: expected a finite number",
            )),
        }
    }

    fn close_paren(&mut self) -> Result<(), Diag> {
        let c = self.peek();
        if c.tok == Tok::Comma {
            return Err(self.error(
                Kind::Unsupported,
                c.start,
                "tuples are not supported: values are numbers, True/False, points \
                 (point(x, y)), boxes and regions",
            ));
        }
        self.expect(Tok::RParen, "`)` to close `(`").map(|_| ())
    }

    // Error paths live outside the recursive functions, so that the recursion's stack
    // frames stay small.
    #[cold]
    #[inline(never)]
    fn prefix_error(&self, t: Token) -> Diag {
        let (kind, message) = match (t.tok, self.text(t)) {
            (Tok::Name, "lambda") => (
                Kind::Unsupported,
                "`lambda` is not supported: the only functions are `satisfied`, `unsatisfied` \
                 and the built-ins"
                    .to_string(),
            ),
            (Tok::Name, _) => (
                Kind::Unsupported,
                "`None` is not a value here: values are numbers, True/False, points, boxes \
                 and regions"
                    .to_string(),
            ),
            (Tok::LBracket, _) => (
                Kind::Unsupported,
                "lists are not supported: combine regions with union(a, b, ...) or `a | b`"
                    .to_string(),
            ),
            (Tok::LBrace, _) => (
                Kind::Unsupported,
                "dicts and sets are not supported: read boxes with boxes[\"label\"]".to_string(),
            ),
            _ => (
                Kind::Syntax,
                format!(
                    "expected an expression (a number, a name, boxes[\"label\"], a call such \
                     as workspace(), or `(`), found {}",
                    self.describe(t)
                ),
            ),
        };
        self.error(kind, t.start, message)
    }

    fn postfix(&mut self, mut e: ExprId) -> Result<ExprId, Diag> {
        loop {
            e = match self.peek().tok {
                Tok::Dot => self.attribute(e)?,
                Tok::LBracket => self.subscript(e)?,
                Tok::LParen => self.call(e)?,
                _ => return Ok(e),
            };
        }
    }

    fn attribute(&mut self, base: ExprId) -> Result<ExprId, Diag> {
        self.advance();
        let name = self.expect(
            Tok::Name,
            "an attribute name after `.`, such as x1 or center",
        )?;
        let name = Span {
            start: name.start,
            end: name.end,
        };
        let height = self.height(base) + 1;
        self.node(
            ExprKind::Attr { base, name },
            self.span(base).to(name),
            height,
        )
    }

    fn subscript(&mut self, base: ExprId) -> Result<ExprId, Diag> {
        self.advance();
        let index = self.expr()?;
        if self.at(Tok::Colon) {
            return Err(self.error(
                Kind::Unsupported,
                self.peek().start,
                "slices are not supported: write boxes[\"label\"]",
            ));
        }
        let close = self.expect(Tok::RBracket, "`]` to close the subscript")?;
        let height = 1 + self.height(base).max(self.height(index));
        let span = self.span(base).to(Span {
            start: close.start,
            end: close.end,
        });
        self.node(ExprKind::Index { base, index }, span, height)
    }

    fn call(&mut self, callee: ExprId) -> Result<ExprId, Diag> {
        self.advance();
        let mut args = Vec::new();
        let mut height = self.height(callee);
        while !self.at(Tok::RParen) {
            if let Some(e) = self.argument_error() {
                return Err(e);
            }
            let arg = self.expr()?;
            height = height.max(self.height(arg));
            args.push(arg);
            if !self.at(Tok::Comma) {
                break;
            }
            self.advance();
        }
        let close = self.expect(Tok::RParen, "`,` or `)` in the argument list")?;
        let first = u32::try_from(self.ast.args.len()).unwrap_or(u32::MAX);
        let count = u32::try_from(args.len()).unwrap_or(u32::MAX);
        self.ast.args.extend(args);
        let span = self.span(callee).to(Span {
            start: close.start,
            end: close.end,
        });
        self.node(
            ExprKind::Call {
                callee,
                first,
                count,
            },
            span,
            height + 1,
        )
    }

    /// Keyword and star arguments, which Python has and the language does not.
    #[inline(never)]
    fn argument_error(&self) -> Option<Diag> {
        let t = self.peek();
        if t.tok == Tok::Name && self.peek_at(1).tok == Tok::Assign {
            return Some(self.error(
                Kind::Unsupported,
                t.start,
                format!(
                    "keyword arguments are not supported: pass `{}` by position, in the \
                     order of the function's signature",
                    self.text(t)
                ),
            ));
        }
        if t.tok == Tok::Star || (t.tok == Tok::Unsupported && self.text(t) == "**") {
            return Some(self.error(
                Kind::Unsupported,
                t.start,
                "`*` and `**` arguments are not supported: pass each argument by position",
            ));
        }
        None
    }
}

/// The value of a string literal, quotes removed and escapes applied.
fn unescape(raw: &str) -> String {
    let body = if raw.len() >= 6 && (raw.starts_with("\"\"\"") || raw.starts_with("'''")) {
        &raw[3..raw.len() - 3]
    } else {
        raw.get(1..raw.len().saturating_sub(1)).unwrap_or("")
    };
    let mut out = String::with_capacity(body.len());
    let mut chars = body.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some('t') => out.push('\t'),
            Some(c @ ('\\' | '\'' | '"')) => out.push(c),
            Some(other) => {
                out.push('\\');
                out.push(other);
            }
            None => out.push('\\'),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn parse_ok(src: &str) -> Ast {
        parse(src, &ProgramLimits::default()).unwrap()
    }

    fn body_expr(ast: &Ast) -> ExprId {
        match ast.functions[0].body.last().unwrap() {
            Stmt::Return { value, .. } => *value,
            Stmt::Assign { value, .. } => *value,
        }
    }

    /// Renders an expression fully parenthesised, to check precedence.
    fn show(ast: &Ast, src: &str, id: ExprId) -> String {
        let e = ast.expr(id);
        match e.kind {
            ExprKind::Number(_) | ExprKind::Name | ExprKind::Bool(_) => {
                e.span.text(src).to_string()
            }
            ExprKind::Str(i) => format!("{:?}", ast.strings[i as usize]),
            ExprKind::Attr { base, name } => format!("{}.{}", show(ast, src, base), name.text(src)),
            ExprKind::Index { base, index } => {
                format!("{}[{}]", show(ast, src, base), show(ast, src, index))
            }
            ExprKind::Call {
                callee,
                first,
                count,
            } => {
                let args: Vec<_> = ast
                    .call_args(first, count)
                    .iter()
                    .map(|&a| show(ast, src, a))
                    .collect();
                format!("{}({})", show(ast, src, callee), args.join(", "))
            }
            ExprKind::Neg(x) => format!("(-{})", show(ast, src, x)),
            ExprKind::Not(x) => format!("(not {})", show(ast, src, x)),
            ExprKind::Binary { op, lhs, rhs, .. } => {
                format!(
                    "({} {} {})",
                    show(ast, src, lhs),
                    op.symbol(),
                    show(ast, src, rhs)
                )
            }
            ExprKind::Compare {
                first,
                first_link,
                count,
            } => {
                let mut s = format!("({}", show(ast, src, first));
                for l in ast.compare_links(first_link, count) {
                    s += &format!(" {} {}", l.op.symbol(), show(ast, src, l.rhs));
                }
                s + ")"
            }
            ExprKind::Logic { op, lhs, rhs } => {
                let w = if op == LogicOp::And { "and" } else { "or" };
                format!("({} {w} {})", show(ast, src, lhs), show(ast, src, rhs))
            }
            ExprKind::IfElse {
                then,
                cond,
                otherwise,
            } => format!(
                "({} if {} else {})",
                show(ast, src, then),
                show(ast, src, cond),
                show(ast, src, otherwise)
            ),
        }
    }

    fn shown(expr: &str) -> String {
        let src = format!("def satisfied(boxes):\n    return {expr}\n");
        let ast = parse_ok(&src);
        show(&ast, &src, body_expr(&ast))
    }

    #[test]
    fn precedence_follows_python() {
        assert_eq!(shown("1 + 2 * 3 - 4"), "((1 + (2 * 3)) - 4)");
        assert_eq!(shown("-a * b"), "((-a) * b)");
        assert_eq!(shown("a | b & c - d"), "(a | (b & (c - d)))");
        assert_eq!(
            shown("not a < b and c or d"),
            "(((not (a < b)) and c) or d)"
        );
        assert_eq!(shown("0 < x <= 10 == y"), "(0 < x <= 10 == y)");
        assert_eq!(
            shown("a if c else b if d else e"),
            "(a if c else (b if d else e))"
        );
        assert_eq!(
            shown("a + 1 if c or d else b"),
            "((a + 1) if (c or d) else b)"
        );
        assert_eq!(shown("+(1)"), "1");
        assert_eq!(
            shown("shrink(boxes['red bowl'], 0.25 * boxes[\"red bowl\"].width, 2,)"),
            "shrink(boxes[\"red bowl\"], (0.25 * boxes[\"red bowl\"].width), 2)"
        );
        assert_eq!(shown("b.center.x"), "b.center.x");
    }

    #[test]
    fn functions_docstrings_and_one_line_bodies() {
        let ast = parse_ok(
            "\"\"\"Module doc.\"\"\"\n\
             def satisfied(boxes):\n    \"\"\"Doc.\"\"\"\n    b = boxes['a']  # the bowl\n    return b\n\n\
             def unsatisfied(boxes, initial): return workspace() - boxes['a']\n",
        );
        assert_eq!(ast.functions.len(), 2);
        assert_eq!(ast.functions[0].body.len(), 2);
        assert_eq!(ast.functions[1].params.len(), 2);
        assert_eq!(ast.functions[1].body.len(), 1);
    }

    #[test]
    fn string_escapes() {
        assert_eq!(unescape(r#""a\"b\\c\n""#), "a\"b\\c\n");
        assert_eq!(unescape("'x'"), "x");
        assert_eq!(unescape(r#""\q""#), "\\q");
        assert_eq!(unescape("\"\"\"doc\"\"\""), "doc");
    }

    #[test]
    fn heights_count_chains_and_the_bound_holds() {
        let limits = ProgramLimits {
            max_depth: 4,
            ..ProgramLimits::default()
        };
        let ok = "def satisfied(boxes):\n    return 1 + 1 + 1\n";
        assert!(parse(ok, &limits).is_ok());
        let deep = "def satisfied(boxes):\n    return 1 + 1 + 1 + 1 + 1\n";
        // A bound on the size ends the parse at once: one error, the limit's.
        let limit_only = |source: &str, limits: &ProgramLimits| {
            let errors = parse(source, limits).unwrap_err();
            assert_eq!(errors.len(), 1, "{errors:?}");
            errors[0].kind
        };
        assert_eq!(limit_only(deep, &limits), Kind::Limit);
        let attrs = "def satisfied(boxes):\n    return b.x.x.x.x.x\n";
        assert_eq!(limit_only(attrs, &limits), Kind::Limit);
        let parens = "def satisfied(boxes):\n    return ((((((1))))))\n";
        assert_eq!(limit_only(parens, &limits), Kind::Limit);
        let nodes = ProgramLimits {
            max_nodes: 3,
            ..ProgramLimits::default()
        };
        assert_eq!(limit_only(ok, &nodes), Kind::Limit);
    }
}
