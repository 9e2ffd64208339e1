//! Checks a parsed program and compiles it to instructions in one pass: names resolve
//! to registers and label slots, every operator and call is type-checked, constant
//! arithmetic is folded, and the rectangle count of every region is bounded statically
//! so the scratch buffer can be sized before the first frame.

use super::ast::{Ast, BinOp, CmpOp, ExprId, ExprKind, Function, LogicOp, Span, Stmt};
use super::builtins::{self, Builtin, Param, Signature};
use super::suggest;
use super::types::Ty;
use crate::error::{CompileErrorKind as Kind, Diag};
use crate::instruction::{Arith, BoxAttr, Instr, SetOp};
use crate::labels::LabelTable;
use crate::limits::ProgramLimits;
use crate::scratch::Layout;

/// Which box table a subscript reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Table {
    Current,
    Initial,
}

/// A value while compiling: a constant or the register holding it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Val {
    Num(Option<f64>, u32),
    Bool(Option<bool>, u32),
    Point(u32),
    Box(u32),
    Region(u32),
    Table(Table),
    Str(u32),
}

impl Val {
    fn num(v: f64) -> Val {
        Val::Num(Some(v), u32::MAX)
    }

    fn ty(self) -> Option<Ty> {
        Some(match self {
            Val::Num(..) => Ty::Number,
            Val::Bool(..) => Ty::Bool,
            Val::Point(_) => Ty::Point,
            Val::Box(_) => Ty::Box,
            Val::Region(_) => Ty::Region,
            Val::Table(_) | Val::Str(_) => return None,
        })
    }

    fn describe(self) -> &'static str {
        match self {
            Val::Table(Table::Current) => "the box table `boxes`",
            Val::Table(Table::Initial) => "the box table `initial`",
            Val::Str(_) => "a string",
            other => other.ty().map_or("?", Ty::name),
        }
    }
}

/// The output of compilation.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Compiled {
    pub(crate) code: Vec<Instr>,
    /// Region register of `satisfied`'s result.
    pub(crate) satisfied: u32,
    /// Region register of `unsatisfied`'s result.
    pub(crate) unsatisfied: u32,
    /// Whether the program defines `unsatisfied` (else it is `workspace() - satisfied`).
    pub(crate) unsatisfied_given: bool,
    pub(crate) layout: Layout,
    /// One more than the highest slot read.
    pub(crate) slots_read: usize,
    /// Rectangle operations one evaluation takes at most.
    pub(crate) worst_case_cost: u64,
}

const BOX_ATTRIBUTES: [&str; 7] = ["x1", "y1", "x2", "y2", "width", "height", "center"];

const RESERVED: &[&str] = &[
    "boxes",
    "initial",
    "satisfied",
    "unsatisfied",
    "True",
    "False",
    "None",
];

struct Compiler<'a> {
    src: &'a str,
    ast: &'a Ast,
    labels: &'a LabelTable,
    code: Vec<Instr>,
    layout: Layout,
    /// Static bound on the rectangles of each region register.
    region_bounds: Vec<usize>,
    /// Sum of the bounds of all region-producing instructions.
    arena: usize,
    /// Rectangle operations the emitted instructions take at most (see
    /// `AffordanceProgram::worst_case_cost`).
    work: u64,
    region_cap: usize,
    slots_read: usize,
    /// `satisfied`'s result, once compiled, for `unsatisfied` to call.
    satisfied: Option<u32>,
    /// Pure instructions already emitted (with `dst` blanked) and their registers, for
    /// reuse by identical later ones. Entries made inside a branch are dropped when the
    /// branch ends, so a reused value has always been computed on the way.
    memo: Vec<(Instr, u32)>,
}

/// The register file of an instruction's result; a region's carries its rectangle bound.
#[derive(Clone, Copy, Debug)]
enum Reg {
    Num,
    Bool,
    Point,
    Box,
    Region(usize),
}

/// How far back reuse is looked for, which bounds compile time on huge programs.
const MEMO_WINDOW: usize = 512;

/// Whether two pure instructions compute the same value; constants compare by bits so
/// that `0.0` and `-0.0` stay apart.
fn same(a: &Instr, b: &Instr) -> bool {
    match (a, b) {
        (Instr::LoadNum { value: x, .. }, Instr::LoadNum { value: y, .. }) => {
            x.to_bits() == y.to_bits()
        }
        (
            Instr::ArithImm {
                op,
                a,
                imm,
                imm_first,
                ..
            },
            Instr::ArithImm {
                op: op2,
                a: a2,
                imm: imm2,
                imm_first: f2,
                ..
            },
        ) => op == op2 && a == a2 && imm.to_bits() == imm2.to_bits() && imm_first == f2,
        _ => a == b,
    }
}

/// Compiles a parsed program against the plan's labels.
/// Compiles a parsed program against the plan's labels. The program's structure (its
/// functions) is checked whole, every mistake reported; then `satisfied`, then
/// `unsatisfied`, each to its first error, `unsatisfied` also when `satisfied` failed
/// unless it calls `satisfied`.
pub(crate) fn compile_ast(
    src: &str,
    ast: &Ast,
    labels: &LabelTable,
    limits: &ProgramLimits,
) -> Result<Compiled, Vec<Diag>> {
    let mut diags = Vec::new();
    let mut satisfied_fn = None;
    let mut unsatisfied_fn = None;
    for f in &ast.functions {
        let name = f.name.text(src);
        let slot = match name {
            "satisfied" => &mut satisfied_fn,
            "unsatisfied" => &mut unsatisfied_fn,
            _ => {
                diags.push(Diag::new(
                    Kind::Structure,
                    f.name.start as usize,
                    format!(
                        "unknown function name `{name}`: a program defines \
                         `def satisfied(boxes):` and optionally `def unsatisfied(boxes):`"
                    ),
                ));
                continue;
            }
        };
        if slot.is_some() {
            diags.push(Diag::new(
                Kind::Structure,
                f.name.start as usize,
                format!("`{name}` is defined twice: define each function once"),
            ));
            continue;
        }
        *slot = Some(f);
    }
    if !diags.is_empty() {
        // A misnamed function is the likelier mistake than a missing one.
        return Err(diags);
    }
    let Some(satisfied_fn) = satisfied_fn else {
        let at = unsatisfied_fn.map_or(0, |f| f.at as usize);
        diags.push(Diag::new(
            Kind::Structure,
            at,
            "missing `def satisfied(boxes):`: a program defines `satisfied`, returning the \
             region where the target is when the subgoal holds, and optionally `unsatisfied`",
        ));
        return Err(diags);
    };

    let mut c = Compiler {
        src,
        ast,
        labels,
        code: Vec::new(),
        layout: Layout {
            region_cap: limits.max_region_rects,
            ..Layout::default()
        },
        region_bounds: Vec::new(),
        arena: 0,
        work: 0,
        region_cap: limits.max_region_rects,
        slots_read: 0,
        satisfied: None,
        memo: Vec::new(),
    };
    let satisfied = match c.function(satisfied_fn) {
        Ok(satisfied) => satisfied,
        Err(diag) => {
            diags.push(diag);
            // `unsatisfied` has its own mistakes to report, unless it builds on the
            // `satisfied` that failed.
            if let Some(f) = unsatisfied_fn.filter(|f| !calls_satisfied(src, ast, f))
                && let Err(diag) = c.function(f)
            {
                diags.push(diag);
            }
            return Err(diags);
        }
    };
    c.satisfied = Some(satisfied);
    let unsatisfied = match unsatisfied_fn {
        Some(f) => c.function(f).map_err(|d| vec![d])?,
        None => {
            // Everywhere in the image but the satisfied region.
            let ws = c.pure(Reg::Box, |dst| Instr::Workspace { dst });
            let ws = c.region_reg(Val::Box(ws));
            c.set_op(SetOp::Difference, ws, satisfied)
        }
    };
    c.layout.arena = c.arena.min(limits.max_evaluation_rects);
    // No region outgrows the arena, so work buffers need be no larger.
    c.layout.region_cap = c.layout.region_cap.min(c.layout.arena);
    // One operation per instruction besides the region work, and the two distances
    // measured after the run.
    let distances = (c.bound(satisfied) + c.bound(unsatisfied)) as u64;
    let worst_case_cost = c
        .work
        .saturating_add(c.code.len() as u64)
        .saturating_add(distances);
    Ok(Compiled {
        worst_case_cost,
        code: c.code,
        satisfied,
        unsatisfied,
        unsatisfied_given: unsatisfied_fn.is_some(),
        layout: c.layout,
        slots_read: c.slots_read,
    })
}

/// Whether `f` calls `satisfied(...)` anywhere in its body.
fn calls_satisfied(src: &str, ast: &Ast, f: &Function) -> bool {
    let mut stack: Vec<ExprId> = f
        .body
        .iter()
        .map(|stmt| match *stmt {
            Stmt::Assign { value, .. } | Stmt::Return { value, .. } => value,
        })
        .collect();
    while let Some(id) = stack.pop() {
        match ast.expr(id).kind {
            ExprKind::Call {
                callee,
                first,
                count,
            } => {
                let named = ast.expr(callee);
                if named.kind == ExprKind::Name && named.span.text(src) == "satisfied" {
                    return true;
                }
                stack.push(callee);
                stack.extend_from_slice(ast.call_args(first, count));
            }
            ExprKind::Attr { base, .. } | ExprKind::Neg(base) | ExprKind::Not(base) => {
                stack.push(base);
            }
            ExprKind::Index { base, index } => stack.extend([base, index]),
            ExprKind::Binary { lhs, rhs, .. } | ExprKind::Logic { lhs, rhs, .. } => {
                stack.extend([lhs, rhs]);
            }
            ExprKind::Compare {
                first,
                first_link,
                count,
            } => {
                stack.push(first);
                stack.extend(ast.compare_links(first_link, count).iter().map(|l| l.rhs));
            }
            ExprKind::IfElse {
                then,
                cond,
                otherwise,
            } => stack.extend([then, cond, otherwise]),
            ExprKind::Number(_) | ExprKind::Bool(_) | ExprKind::Str(_) | ExprKind::Name => {}
        }
    }
    false
}

fn err(kind: Kind, at: u32, message: impl Into<String>) -> Diag {
    Diag::new(kind, at as usize, message)
}

impl<'a> Compiler<'a> {
    fn text(&self, span: Span) -> &'a str {
        span.text(self.src)
    }

    fn span(&self, id: ExprId) -> Span {
        self.ast.expr(id).span
    }

    fn new_num(&mut self) -> u32 {
        bump(&mut self.layout.nums)
    }
    fn new_bool(&mut self) -> u32 {
        bump(&mut self.layout.bools)
    }
    fn new_point(&mut self) -> u32 {
        bump(&mut self.layout.points)
    }
    fn new_box(&mut self) -> u32 {
        bump(&mut self.layout.boxes)
    }
    /// A region register whose values hold at most `bound` rectangles; `produced` when
    /// the instruction writing it appends to the arena (not a mere move).
    fn new_region(&mut self, bound: usize, produced: bool) -> u32 {
        let bound = bound.min(self.region_cap);
        self.region_bounds.push(bound);
        if produced {
            self.arena = self.arena.saturating_add(bound);
        }
        bump(&mut self.layout.regions)
    }

    fn bound(&self, region: u32) -> usize {
        self.region_bounds
            .get(region as usize)
            .copied()
            .unwrap_or(self.region_cap)
    }

    /// Emits `make(dst)` into a new register, or reuses the register of an identical
    /// instruction that has already run by this point.
    fn pure(&mut self, reg: Reg, make: impl Fn(u32) -> Instr) -> u32 {
        let key = make(u32::MAX);
        let start = self.memo.len().saturating_sub(MEMO_WINDOW);
        if let Some((_, r)) = self.memo[start..].iter().rev().find(|(k, _)| same(k, &key)) {
            return *r;
        }
        let dst = match reg {
            Reg::Num => self.new_num(),
            Reg::Bool => self.new_bool(),
            Reg::Point => self.new_point(),
            Reg::Box => self.new_box(),
            Reg::Region(bound) => self.new_region(bound, true),
        };
        self.code.push(make(dst));
        self.memo.push((key, dst));
        dst
    }

    /// Starts a stretch of code that may be skipped at run time.
    fn open_branch(&self) -> usize {
        self.memo.len()
    }

    /// Ends it: values computed inside may not have been.
    fn close_branch(&mut self, mark: usize) {
        self.memo.truncate(mark);
    }

    fn num_reg(&mut self, v: Val) -> u32 {
        match v {
            Val::Num(Some(value), _) => self.pure(Reg::Num, |dst| Instr::LoadNum { dst, value }),
            Val::Num(None, r) => r,
            _ => u32::MAX,
        }
    }

    fn bool_reg(&mut self, v: Val) -> u32 {
        match v {
            Val::Bool(Some(value), _) => self.pure(Reg::Bool, |dst| Instr::LoadBool { dst, value }),
            Val::Bool(None, r) => r,
            _ => u32::MAX,
        }
    }

    fn box_reg(&mut self, v: Val) -> u32 {
        match v {
            Val::Point(p) => self.pure(Reg::Box, |dst| Instr::PointBox { dst, src: p }),
            Val::Box(b) => b,
            _ => u32::MAX,
        }
    }

    fn region_reg(&mut self, v: Val) -> u32 {
        match v {
            Val::Region(r) => r,
            Val::Box(src) => self.pure(Reg::Region(1), |dst| Instr::BoxRegion { dst, src }),
            Val::Point(src) => self.pure(Reg::Region(1), |dst| Instr::PointRegion { dst, src }),
            _ => u32::MAX,
        }
    }

    fn set_op(&mut self, op: SetOp, a: u32, b: u32) -> u32 {
        let (na, nb) = (self.bound(a), self.bound(b));
        let bound = match op {
            SetOp::Union => na.saturating_add(nb),
            SetOp::Intersection => na.saturating_mul(nb),
            // Each subtracted rectangle splits a piece into at most four.
            SetOp::Difference => {
                na.saturating_mul(4usize.saturating_pow(u32::try_from(nb).unwrap_or(u32::MAX)))
            }
        };
        // Union and intersection compare every pair of rectangles; a difference
        // subtracts each rectangle of `b` from every piece so far.
        let cap = self.region_cap as u64;
        let (na, nb) = ((na as u64).min(cap), (nb as u64).min(cap));
        let work = match op {
            SetOp::Union | SetOp::Intersection => na.saturating_mul(nb),
            SetOp::Difference => nb.saturating_mul(cap),
        };
        let emitted = self.code.len();
        let dst = self.pure(Reg::Region(bound), |dst| Instr::SetOp { op, dst, a, b });
        if self.code.len() > emitted {
            self.work = self.work.saturating_add(work);
        }
        dst
    }

    fn function(&mut self, f: &Function) -> Result<u32, Diag> {
        let name = self.text(f.name);
        let params: Vec<&str> = f.params.iter().map(|p| self.text(*p)).collect();
        if params != ["boxes"] && params != ["boxes", "initial"] {
            let at = f.params.first().map_or(f.name.end, |p| p.start);
            return Err(err(
                Kind::Structure,
                at,
                format!(
                    "`{name}` takes the parameter `boxes`: write `def {name}(boxes):` \
                     (`initial` is available without being a parameter)"
                ),
            ));
        }
        let mut env: Vec<(&'a str, Val)> = Vec::new();
        let mut result = None;
        for stmt in &f.body {
            if result.is_some() {
                let at = match *stmt {
                    Stmt::Assign { name, .. } => name.start,
                    Stmt::Return { at, .. } => at,
                };
                return Err(err(
                    Kind::Structure,
                    at,
                    format!(
                        "code after `return` never runs: `return` must be the last statement of `{name}`"
                    ),
                ));
            }
            match *stmt {
                Stmt::Assign {
                    name: target,
                    value,
                } => {
                    let target_name = self.text(target);
                    if RESERVED.contains(&target_name) || builtins::lookup(target_name).is_some() {
                        return Err(err(
                            Kind::Structure,
                            target.start,
                            format!(
                                "`{target_name}` is a built-in name and cannot be assigned: choose another name"
                            ),
                        ));
                    }
                    let v = self.expr(value, &env)?;
                    if v.ty().is_none() {
                        return Err(err(
                            Kind::Type,
                            self.span(value).start,
                            format!(
                                "cannot assign {}: assign numbers, bools, points, boxes or \
                                 regions, e.g. `bowl = boxes[\"red bowl\"]`",
                                v.describe()
                            ),
                        ));
                    }
                    env.push((target_name, v));
                }
                Stmt::Return { value, .. } => {
                    let v = self.expr(value, &env)?;
                    if !v.ty().is_some_and(Ty::is_shape) {
                        return Err(err(
                            Kind::Type,
                            self.span(value).start,
                            format!(
                                "`{name}` must return a region (a region, a box or a point), \
                                 found {}",
                                v.describe()
                            ),
                        ));
                    }
                    result = Some(self.region_reg(v));
                }
            }
        }
        result.ok_or_else(|| {
            err(
                Kind::MissingReturn,
                f.at,
                format!(
                    "`{name}` has no `return`: end its body with `return <region>`, e.g. \
                     `return shrink(boxes[\"red bowl\"], 10, 10)`"
                ),
            )
        })
    }

    fn expr(&mut self, id: ExprId, env: &[(&'a str, Val)]) -> Result<Val, Diag> {
        let e = *self.ast.expr(id);
        let at = e.span.start;
        match e.kind {
            ExprKind::Number(v) => Ok(Val::num(v)),
            ExprKind::Bool(b) => Ok(Val::Bool(Some(b), u32::MAX)),
            ExprKind::Str(i) => Ok(Val::Str(i)),
            ExprKind::Name => self.name(e.span, env),
            ExprKind::Attr { base, name } => {
                let v = self.expr(base, env)?;
                self.attribute(v, name)
            }
            ExprKind::Index { base, index } => {
                let v = self.expr(base, env)?;
                self.subscript(v, base, index)
            }
            ExprKind::Call {
                callee,
                first,
                count,
            } => self.call(callee, first, count, env, e.span),
            ExprKind::Neg(x) => {
                let v = self.expr(x, env)?;
                self.negate(v, at)
            }
            ExprKind::Not(x) => {
                let v = self.expr(x, env)?;
                self.invert(v, at)
            }
            ExprKind::Binary {
                op,
                lhs,
                rhs,
                op_at,
            } => {
                let a = self.expr(lhs, env)?;
                let b = self.expr(rhs, env)?;
                self.binary(op, a, b, op_at)
            }
            ExprKind::Compare {
                first,
                first_link,
                count,
            } => self.compare(first, first_link, count, env),
            ExprKind::Logic { op, lhs, rhs } => self.logic(op, lhs, rhs, env),
            ExprKind::IfElse {
                then,
                cond,
                otherwise,
            } => self.if_else(then, cond, otherwise, env),
        }
    }

    fn negate(&mut self, v: Val, at: u32) -> Result<Val, Diag> {
        match v {
            Val::Num(Some(x), _) => Ok(Val::num(-x)),
            Val::Num(None, src) => {
                let dst = self.pure(Reg::Num, |dst| Instr::Neg { dst, src });
                Ok(Val::Num(None, dst))
            }
            other => Err(operand_error(
                "unary `-` takes a number",
                other,
                at,
                "; to take a region away from another write `a - b`",
            )),
        }
    }

    fn invert(&mut self, v: Val, at: u32) -> Result<Val, Diag> {
        match v {
            Val::Bool(Some(b), _) => Ok(Val::Bool(Some(!b), u32::MAX)),
            Val::Bool(None, src) => {
                let dst = self.pure(Reg::Bool, |dst| Instr::Not { dst, src });
                Ok(Val::Bool(None, dst))
            }
            other => Err(operand_error(
                "`not` takes a bool (a comparison or True/False)",
                other,
                at,
                "",
            )),
        }
    }

    fn name(&mut self, span: Span, env: &[(&'a str, Val)]) -> Result<Val, Diag> {
        let name = self.text(span);
        if let Some((_, v)) = env.iter().rev().find(|(n, _)| *n == name) {
            return Ok(*v);
        }
        match name {
            "boxes" => return Ok(Val::Table(Table::Current)),
            "initial" => return Ok(Val::Table(Table::Initial)),
            _ => {}
        }
        if let Some(sig) = builtins::lookup(name) {
            return Err(err(
                Kind::Type,
                span.start,
                format!("`{name}` is a function: call it, as in `{}`", sig.text),
            ));
        }
        let defined: Vec<&str> = env.iter().map(|(n, _)| *n).collect();
        let hint = match name {
            "true" | "false" => format!("; write `{}{}`", name[..1].to_uppercase(), &name[1..]),
            _ => did_you_mean(name, defined.iter().copied().chain(["boxes", "initial"])),
        };
        let known = if defined.is_empty() {
            "no names are assigned before this point".to_string()
        } else {
            format!("names assigned before this point: {}", defined.join(", "))
        };
        Err(err(
            Kind::UnknownName,
            span.start,
            format!(
                "unknown name `{name}`{hint}: {known}; read a box with boxes[\"label\"] or \
                 initial[\"label\"]"
            ),
        ))
    }

    fn attribute(&mut self, v: Val, name: Span) -> Result<Val, Diag> {
        let attr = self.text(name);
        match v {
            Val::Box(src) => {
                let which = match attr {
                    "x1" => BoxAttr::X1,
                    "y1" => BoxAttr::Y1,
                    "x2" => BoxAttr::X2,
                    "y2" => BoxAttr::Y2,
                    "width" => BoxAttr::Width,
                    "height" => BoxAttr::Height,
                    "center" => {
                        let dst = self.pure(Reg::Point, |dst| Instr::Center { dst, src });
                        return Ok(Val::Point(dst));
                    }
                    _ => {
                        return Err(err(
                            Kind::UnknownAttribute,
                            name.start,
                            format!(
                                "a box has no attribute `{attr}`{}: its attributes are x1, y1, \
                                 x2, y2, width, height (numbers) and center (a point)",
                                did_you_mean(attr, BOX_ATTRIBUTES)
                            ),
                        ));
                    }
                };
                let dst = self.pure(Reg::Num, |dst| Instr::BoxAttr {
                    dst,
                    src,
                    attr: which,
                });
                Ok(Val::Num(None, dst))
            }
            Val::Point(src) => {
                let dst = match attr {
                    "x" => self.pure(Reg::Num, |dst| Instr::PointX { dst, src }),
                    "y" => self.pure(Reg::Num, |dst| Instr::PointY { dst, src }),
                    _ => {
                        return Err(err(
                            Kind::UnknownAttribute,
                            name.start,
                            format!(
                                "a point has no attribute `{attr}`: its attributes are x and y"
                            ),
                        ));
                    }
                };
                Ok(Val::Num(None, dst))
            }
            Val::Table(_) => Err(err(
                Kind::Type,
                name.start,
                format!("read a box with boxes[\"label\"], not with an attribute `.{attr}`"),
            )),
            other => Err(err(
                Kind::UnknownAttribute,
                name.start,
                format!(
                    "{} has no attribute `{attr}`: only boxes (x1, y1, x2, y2, width, height, \
                     center) and points (x, y) have attributes",
                    article(other.describe())
                ),
            )),
        }
    }

    fn subscript(&mut self, v: Val, base: ExprId, index: ExprId) -> Result<Val, Diag> {
        let Val::Table(table) = v else {
            return Err(err(
                Kind::Type,
                self.span(base).start,
                format!(
                    "only boxes[\"label\"] and initial[\"label\"] can be subscripted, found {}",
                    v.describe()
                ),
            ));
        };
        let index_span = self.span(index);
        let ExprKind::Str(i) = self.ast.expr(index).kind else {
            return Err(err(
                Kind::Type,
                index_span.start,
                "a label must be a string literal, as in boxes[\"red cube\"]",
            ));
        };
        let label = self.ast.strings.get(i as usize).map_or("", String::as_str);
        let Some(slot) = self.labels.slot(label) else {
            let known: Vec<String> = self
                .labels
                .labels()
                .iter()
                .map(|l| format!("{l:?}"))
                .collect();
            let known = if known.is_empty() {
                "none".to_string()
            } else {
                known.join(", ")
            };
            return Err(err(
                Kind::UnknownLabel,
                index_span.start,
                format!(
                    "unknown label {label:?}{}: the known labels are {known}",
                    did_you_mean_label(label, self.labels.labels().iter().map(String::as_str))
                ),
            ));
        };
        self.slots_read = self.slots_read.max(slot.index() + 1);
        let slot = u32::try_from(slot.index()).unwrap_or(u32::MAX);
        let dst = match table {
            Table::Current => self.pure(Reg::Box, |dst| Instr::Current { dst, slot }),
            Table::Initial => self.pure(Reg::Box, |dst| Instr::Initial { dst, slot }),
        };
        Ok(Val::Box(dst))
    }

    fn call(
        &mut self,
        callee: ExprId,
        first: u32,
        count: u32,
        env: &[(&'a str, Val)],
        span: Span,
    ) -> Result<Val, Diag> {
        let callee_expr = *self.ast.expr(callee);
        let ExprKind::Name = callee_expr.kind else {
            return Err(callee_error(self.src, &callee_expr));
        };
        let name = self.text(callee_expr.span);
        let args = self.ast.call_args(first, count);
        if name == "satisfied" {
            return self.call_satisfied(args, env, span);
        }
        if name == "unsatisfied" {
            return Err(err(
                Kind::Structure,
                span.start,
                "`unsatisfied` cannot be called; `unsatisfied` may call `satisfied(boxes)`",
            ));
        }
        let Some(sig) = builtins::lookup(name) else {
            return Err(unknown_function(name, env, span.start));
        };
        let n = args.len();
        if n < sig.min_args || (sig.rest.is_none() && n > sig.params.len()) {
            return Err(arity_error(sig, n, span.start));
        }
        let mut vals = Vec::with_capacity(n);
        for (i, &arg) in args.iter().enumerate() {
            let v = self.expr(arg, env)?;
            let param = sig.param(i).unwrap_or(Param::Number);
            if !v.ty().is_some_and(|t| param.accepts(t)) {
                return Err(argument_error(sig, i, param, v, self.span(arg).start));
            }
            vals.push(v);
        }
        Ok(self.builtin(sig, &vals))
    }

    fn call_satisfied(
        &mut self,
        args: &[ExprId],
        env: &[(&'a str, Val)],
        span: Span,
    ) -> Result<Val, Diag> {
        let Some(region) = self.satisfied else {
            return Err(err(
                Kind::Structure,
                span.start,
                "`satisfied` cannot call itself; only `unsatisfied` may call `satisfied(boxes)`",
            ));
        };
        let mut tables = Vec::with_capacity(args.len());
        for &a in args {
            tables.push(self.expr(a, env)?);
        }
        if tables != [Val::Table(Table::Current)]
            && tables != [Val::Table(Table::Current), Val::Table(Table::Initial)]
        {
            return Err(err(
                Kind::Type,
                span.start,
                "call `satisfied` as `satisfied(boxes)`: it reads the same boxes",
            ));
        }
        Ok(Val::Region(region))
    }

    fn builtin(&mut self, sig: &Signature, v: &[Val]) -> Val {
        let arg = |i: usize| v.get(i).copied().unwrap_or(Val::num(0.0));
        match sig.builtin {
            Builtin::Workspace => {
                let dst = self.pure(Reg::Box, |dst| Instr::Workspace { dst });
                Val::Box(dst)
            }
            Builtin::Rect => {
                let [x1, y1, x2, y2] = [0, 1, 2, 3].map(|i| self.num_reg(arg(i)));
                let dst = self.pure(Reg::Box, |dst| Instr::MakeRect {
                    dst,
                    x1,
                    y1,
                    x2,
                    y2,
                });
                Val::Box(dst)
            }
            Builtin::Point => {
                let (x, y) = (self.num_reg(arg(0)), self.num_reg(arg(1)));
                let dst = self.pure(Reg::Point, |dst| Instr::MakePoint { dst, x, y });
                Val::Point(dst)
            }
            Builtin::Adjust(op) => {
                let src = self.box_reg(arg(0));
                let (a, b) = (self.num_reg(arg(1)), self.num_reg(arg(2)));
                let dst = self.pure(Reg::Box, |dst| Instr::Adjust { op, dst, src, a, b });
                Val::Box(dst)
            }
            Builtin::Union => {
                let mut acc = self.region_reg(arg(0));
                for &next in v.iter().skip(1) {
                    let r = self.region_reg(next);
                    acc = self.set_op(SetOp::Union, acc, r);
                }
                Val::Region(acc)
            }
            Builtin::Min | Builtin::Max => {
                let op = if sig.builtin == Builtin::Min {
                    Arith::Min
                } else {
                    Arith::Max
                };
                let mut acc = arg(0);
                for &next in v.iter().skip(1) {
                    acc = self.arith(op, acc, next);
                }
                acc
            }
            Builtin::Abs => match arg(0) {
                Val::Num(Some(x), _) => Val::num(x.abs()),
                x => {
                    let src = self.num_reg(x);
                    let dst = self.pure(Reg::Num, |dst| Instr::Abs { dst, src });
                    Val::Num(None, dst)
                }
            },
            Builtin::Contains => {
                let region = self.region_reg(arg(0));
                let Val::Point(point) = arg(1) else {
                    return Val::Bool(Some(false), u32::MAX);
                };
                let emitted = self.code.len();
                let dst = self.pure(Reg::Bool, |dst| Instr::Contains { dst, region, point });
                if self.code.len() > emitted {
                    self.work = self.work.saturating_add(self.bound(region) as u64);
                }
                Val::Bool(None, dst)
            }
        }
    }

    /// Numbers in, number out; constants fold when the result is defined.
    fn arith(&mut self, op: Arith, a: Val, b: Val) -> Val {
        if let (Val::Num(Some(x), _), Val::Num(Some(y), _)) = (a, b)
            && let Some(r) = op.apply(x, y).filter(|r| r.is_finite())
        {
            return Val::num(r);
        }
        let dst = match (a, b) {
            (Val::Num(Some(imm), _), Val::Num(None, a)) => {
                self.pure(Reg::Num, |dst| Instr::ArithImm {
                    op,
                    dst,
                    a,
                    imm,
                    imm_first: true,
                })
            }
            (Val::Num(None, a), Val::Num(Some(imm), _)) => {
                self.pure(Reg::Num, |dst| Instr::ArithImm {
                    op,
                    dst,
                    a,
                    imm,
                    imm_first: false,
                })
            }
            _ => {
                let (a, b) = (self.num_reg(a), self.num_reg(b));
                self.pure(Reg::Num, |dst| Instr::Arith { op, dst, a, b })
            }
        };
        Val::Num(None, dst)
    }

    fn binary(&mut self, op: BinOp, a: Val, b: Val, at: u32) -> Result<Val, Diag> {
        let (ta, tb) = (a.ty(), b.ty());
        let numbers = ta == Some(Ty::Number) && tb == Some(Ty::Number);
        let shapes = ta.is_some_and(Ty::is_shape) && tb.is_some_and(Ty::is_shape);
        let arith = match op {
            BinOp::Add => Some(Arith::Add),
            BinOp::Sub => Some(Arith::Sub),
            BinOp::Mul => Some(Arith::Mul),
            BinOp::Div => Some(Arith::Div),
            BinOp::Or | BinOp::And => None,
        };
        let set = match op {
            BinOp::Sub => Some(SetOp::Difference),
            BinOp::Or => Some(SetOp::Union),
            BinOp::And => Some(SetOp::Intersection),
            _ => None,
        };
        if let (true, Some(arith)) = (numbers, arith) {
            return Ok(self.arith(arith, a, b));
        }
        if let (true, Some(set)) = (shapes, set) {
            let (ra, rb) = (self.region_reg(a), self.region_reg(b));
            return Ok(Val::Region(self.set_op(set, ra, rb)));
        }
        let sym = op.symbol();
        let found = format!("found {} and {}", a.describe(), b.describe());
        let message = match op {
            BinOp::Add if shapes => {
                format!("`+` adds numbers, {found}; to join regions write `a | b` or union(a, b)")
            }
            BinOp::Mul | BinOp::Div | BinOp::Add => format!("`{sym}` takes two numbers, {found}"),
            BinOp::Sub => {
                format!("`-` subtracts two numbers or takes a region away from a region, {found}")
            }
            BinOp::Or | BinOp::And if ta == Some(Ty::Bool) && tb == Some(Ty::Bool) => {
                let word = if op == BinOp::Or { "or" } else { "and" };
                format!("`{sym}` combines regions; for bools write `{word}`")
            }
            BinOp::Or => format!("`|` joins two regions (or boxes, points), {found}"),
            BinOp::And => format!("`&` intersects two regions (or boxes, points), {found}"),
        };
        Err(err(Kind::Type, at, message))
    }

    fn compare_pair(&mut self, op: CmpOp, a: Val, b: Val, dst: u32, at: u32) -> Result<(), Diag> {
        match (a, b) {
            (Val::Num(..), Val::Num(..)) => {
                let (a, b) = (self.num_reg(a), self.num_reg(b));
                self.code.push(Instr::Compare { op, dst, a, b });
                Ok(())
            }
            (Val::Bool(..), Val::Bool(..)) if matches!(op, CmpOp::Eq | CmpOp::Ne) => {
                let (a, b) = (self.bool_reg(a), self.bool_reg(b));
                self.code.push(Instr::BoolEq {
                    dst,
                    a,
                    b,
                    equal: op == CmpOp::Eq,
                });
                Ok(())
            }
            _ => Err(err(
                Kind::Type,
                at,
                format!(
                    "`{}` compares two numbers, found {} and {}; compare coordinates such as \
                     `a.x1 < b.x1`, or test a point with contains(region, point)",
                    op.symbol(),
                    a.describe(),
                    b.describe()
                ),
            )),
        }
    }

    fn compare(
        &mut self,
        first: ExprId,
        first_link: u32,
        count: u32,
        env: &[(&'a str, Val)],
    ) -> Result<Val, Diag> {
        let links = self.ast.compare_links(first_link, count);
        let mut left = self.expr(first, env)?;
        if let [link] = links {
            let right = self.expr(link.rhs, env)?;
            if let (Val::Num(Some(x), _), Val::Num(Some(y), _)) = (left, right) {
                return Ok(Val::Bool(Some(link.op.apply(x, y)), u32::MAX));
            }
            let dst = self.new_bool();
            self.compare_pair(link.op, left, right, dst, link.op_at)?;
            return Ok(Val::Bool(None, dst));
        }
        // Python's chain: `a < b < c` is `a < b and b < c`, with b evaluated once and c
        // only when a < b holds.
        let dst = self.new_bool();
        let mut exits = Vec::new();
        let mark = self.open_branch();
        for (i, link) in links.iter().enumerate() {
            let right = self.expr(link.rhs, env)?;
            self.compare_pair(link.op, left, right, dst, link.op_at)?;
            if i + 1 < links.len() {
                exits.push(self.code.len());
                self.code.push(Instr::JumpIf {
                    cond: dst,
                    when: false,
                    to: 0,
                });
            }
            left = right;
        }
        self.close_branch(mark);
        self.patch_jumps(&exits);
        Ok(Val::Bool(None, dst))
    }

    fn patch_jumps(&mut self, at: &[usize]) {
        let here = u32::try_from(self.code.len()).unwrap_or(u32::MAX);
        for &i in at {
            if let Some(Instr::JumpIf { to, .. } | Instr::Jump { to }) = self.code.get_mut(i) {
                *to = here;
            }
        }
    }

    fn expect_bool(&self, v: Val, at: u32, what: &str) -> Result<(), Diag> {
        if v.ty() == Some(Ty::Bool) {
            Ok(())
        } else {
            Err(not_bool_error(v, at, what))
        }
    }

    fn logic(
        &mut self,
        op: LogicOp,
        lhs: ExprId,
        rhs: ExprId,
        env: &[(&'a str, Val)],
    ) -> Result<Val, Diag> {
        let (left, right) = match op {
            LogicOp::And => ("the left operand of `and`", "the right operand of `and`"),
            LogicOp::Or => ("the left operand of `or`", "the right operand of `or`"),
        };
        let a = self.expr(lhs, env)?;
        self.expect_bool(a, self.span(lhs).start, left)?;
        let dst = self.new_bool();
        let store_a = self.store_instr(a, Ty::Bool, dst, self.span(lhs).start)?;
        self.code.push(store_a);
        // `and` stops at the first false, `or` at the first true.
        let exit = self.code.len();
        self.code.push(Instr::JumpIf {
            cond: dst,
            when: op == LogicOp::Or,
            to: 0,
        });
        let mark = self.open_branch();
        let b = self.expr(rhs, env)?;
        self.expect_bool(b, self.span(rhs).start, right)?;
        let store_b = self.store_instr(b, Ty::Bool, dst, self.span(rhs).start)?;
        self.code.push(store_b);
        self.close_branch(mark);
        self.patch_jumps(&[exit]);
        Ok(Val::Bool(None, dst))
    }

    fn if_else(
        &mut self,
        then: ExprId,
        cond: ExprId,
        otherwise: ExprId,
        env: &[(&'a str, Val)],
    ) -> Result<Val, Diag> {
        let c = self.expr(cond, env)?;
        self.expect_bool(
            c,
            self.span(cond).start,
            "the condition of `a if condition else b`",
        )?;
        let c = self.bool_reg(c);
        let to_else = self.code.len();
        self.code.push(Instr::JumpIf {
            cond: c,
            when: false,
            to: 0,
        });
        let mark = self.open_branch();
        let a = self.expr(then, env)?;
        self.close_branch(mark);
        // The store of the first branch waits for the second branch's type.
        let store_then = self.code.len();
        self.code.push(Instr::Jump { to: 0 });
        let to_end = self.code.len();
        self.code.push(Instr::Jump { to: 0 });
        self.patch_jumps(&[to_else]);
        let b = self.expr(otherwise, env)?;
        self.close_branch(mark);
        let joined = match (a.ty(), b.ty()) {
            (Some(ta), Some(tb)) => Ty::join(ta, tb),
            _ => None,
        };
        let Some(ty) = joined else {
            return Err(branch_error(a, b, self.span(then).start));
        };
        let dst = match ty {
            Ty::Number => self.new_num(),
            Ty::Bool => self.new_bool(),
            Ty::Point => self.new_point(),
            Ty::Box => self.new_box(),
            Ty::Region => {
                let bound = |c: &Self, v: Val| match v {
                    Val::Region(r) => c.bound(r),
                    _ => 1,
                };
                let bound = bound(self, a).max(bound(self, b));
                let converts = !matches!(a, Val::Region(_)) || !matches!(b, Val::Region(_));
                // A box or point stored into the merged register appends one rectangle.
                if converts {
                    self.arena = self.arena.saturating_add(1);
                }
                self.new_region(bound, false)
            }
        };
        let then_store = self.store_instr(a, ty, dst, self.span(then).start)?;
        if let Some(slot) = self.code.get_mut(store_then) {
            *slot = then_store;
        }
        let else_store = self.store_instr(b, ty, dst, self.span(otherwise).start)?;
        self.code.push(else_store);
        self.patch_jumps(&[to_end]);
        Ok(match ty {
            Ty::Number => Val::Num(None, dst),
            Ty::Bool => Val::Bool(None, dst),
            Ty::Point => Val::Point(dst),
            Ty::Box => Val::Box(dst),
            Ty::Region => Val::Region(dst),
        })
    }

    /// One instruction writing `v`, widened to `ty`, into register `dst`.
    fn store_instr(&self, v: Val, ty: Ty, dst: u32, at: u32) -> Result<Instr, Diag> {
        Ok(match (v, ty) {
            (Val::Num(Some(value), _), _) => Instr::LoadNum { dst, value },
            (Val::Num(None, src), _) => Instr::MoveNum { dst, src },
            (Val::Bool(Some(value), _), _) => Instr::LoadBool { dst, value },
            (Val::Bool(None, src), _) => Instr::MoveBool { dst, src },
            (Val::Point(src), Ty::Point) => Instr::MovePoint { dst, src },
            (Val::Point(src), Ty::Box) => Instr::PointBox { dst, src },
            (Val::Point(src), _) => Instr::PointRegion { dst, src },
            (Val::Box(src), Ty::Box) => Instr::MoveBox { dst, src },
            (Val::Box(src), _) => Instr::BoxRegion { dst, src },
            (Val::Region(src), _) => Instr::MoveRegion { dst, src },
            (Val::Table(_) | Val::Str(_), _) => {
                return Err(err(
                    Kind::Type,
                    at,
                    format!(
                        "{} is not a value; expected {}",
                        v.describe(),
                        article(ty.name())
                    ),
                ));
            }
        })
    }
}

fn bump(counter: &mut usize) -> u32 {
    let r = u32::try_from(*counter).unwrap_or(u32::MAX);
    *counter += 1;
    r
}

fn article(what: &str) -> String {
    match what.as_bytes().first() {
        Some(b'a' | b'e' | b'i' | b'o' | b'u') => format!("an {what}"),
        Some(b't') if what.starts_with("the ") => what.to_string(),
        _ if what.starts_with("a ") => what.to_string(),
        _ => format!("a {what}"),
    }
}

/// ` (did you mean `x`?)` for a near miss among `candidates`, else nothing.
fn did_you_mean<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    suggest::closest(word, candidates).map_or(String::new(), |c| format!(" (did you mean `{c}`?)"))
}

/// The same for labels, quoted as they are written.
fn did_you_mean_label<'a>(word: &str, labels: impl IntoIterator<Item = &'a str>) -> String {
    suggest::closest(word, labels).map_or(String::new(), |c| format!(" (did you mean {c:?}?)"))
}

// Error builders live outside the recursive functions, so that the recursion's stack
// frames stay small.

#[cold]
#[inline(never)]
fn operand_error(what: &str, v: Val, at: u32, hint: &str) -> Diag {
    err(
        Kind::Type,
        at,
        format!("{what}, found {}{hint}", v.describe()),
    )
}

#[cold]
#[inline(never)]
fn callee_error(src: &str, callee: &super::ast::Expr) -> Diag {
    if let ExprKind::Attr { name, .. } = callee.kind {
        let method = name.text(src);
        let hint = builtins::lookup(method).map_or(String::new(), |s| {
            format!(": call the function instead, `{}`", s.text)
        });
        return err(
            Kind::Unsupported,
            name.start,
            format!(
                "methods are not supported (`.{method}(...)`){hint}; the functions are {}",
                builtins::names()
            ),
        );
    }
    err(
        Kind::Type,
        callee.span.start,
        format!(
            "only built-in functions can be called: {}",
            builtins::names()
        ),
    )
}

#[cold]
#[inline(never)]
fn unknown_function(name: &str, env: &[(&str, Val)], at: u32) -> Diag {
    if let Some((_, v)) = env.iter().rev().find(|(n, _)| *n == name) {
        return err(
            Kind::Type,
            at,
            format!("`{name}` is {}, not a function", article(v.describe())),
        );
    }
    err(
        Kind::UnknownFunction,
        at,
        format!(
            "unknown function `{name}`{}: the built-in functions are {}",
            did_you_mean(name, builtins::BUILTINS.iter().map(|s| s.name)),
            builtins::signatures()
        ),
    )
}

#[cold]
#[inline(never)]
fn arity_error(sig: &Signature, found: usize, at: u32) -> Diag {
    let plural = if sig.min_args == 1 && sig.rest.is_none() {
        ""
    } else {
        "s"
    };
    err(
        Kind::ArgumentCount,
        at,
        format!(
            "`{}` takes {} argument{plural}, found {found}",
            sig.text,
            sig.arity_text()
        ),
    )
}

#[cold]
#[inline(never)]
fn argument_error(sig: &Signature, i: usize, param: Param, v: Val, at: u32) -> Diag {
    err(
        Kind::Type,
        at,
        format!(
            "argument {} of `{}` must be {}, found {}",
            i + 1,
            sig.text,
            param.describe(),
            v.describe()
        ),
    )
}

#[cold]
#[inline(never)]
fn branch_error(a: Val, b: Val, at: u32) -> Diag {
    err(
        Kind::Type,
        at,
        format!(
            "the two branches of `a if condition else b` must have the same type (numbers, \
             bools, or shapes: points, boxes and regions mix), found {} and {}",
            a.describe(),
            b.describe()
        ),
    )
}

#[cold]
#[inline(never)]
fn not_bool_error(v: Val, at: u32, what: &str) -> Diag {
    err(
        Kind::Type,
        at,
        format!(
            "{what} must be a bool (a comparison such as `b.width > 10`, or True/False), found {}",
            v.describe()
        ),
    )
}
