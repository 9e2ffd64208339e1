//! The hard bounds on a program, checked while compiling and while evaluating.

/// Bounds that keep a hostile or runaway program cheap: the first four are checked while
/// compiling (before any deep recursion can happen), the rectangle caps on every frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProgramLimits {
    /// Longest source accepted, in bytes. Default 16 KiB; real programs are under 2 KiB.
    pub max_source_bytes: usize,
    /// Deepest expression nesting: every operator, call, attribute and subscript adds a
    /// level, so left-deep chains such as `1+1+1+...` or `b.x1.x1...` count as deep as
    /// parentheses do. Default 64. Parsing and compiling recurse once per level, always
    /// checking the bound first: at the default, compiling needs under 64 KiB of stack
    /// in an optimised build (about 400 KiB unoptimised). Values above
    /// [`ProgramLimits::HARD_MAX_DEPTH`] count as it.
    pub max_depth: usize,
    /// Most expression nodes (literals, names, operators, calls...) in one program.
    /// Default 2048.
    pub max_nodes: usize,
    /// Most rectangles in one region value at run time. An operation whose result would
    /// need more makes the frame undefined (`rect_cap`). Default 64.
    pub max_region_rects: usize,
    /// Most rectangles all region values of one evaluation hold together; it sizes the
    /// scratch buffer. Default 1024.
    pub max_evaluation_rects: usize,
}

impl ProgramLimits {
    /// The ceiling on [`max_depth`](Self::max_depth), whatever it is set to.
    pub const HARD_MAX_DEPTH: usize = 128;

    /// `max_depth` with the hard ceiling applied.
    pub(crate) fn depth(&self) -> usize {
        self.max_depth.min(Self::HARD_MAX_DEPTH)
    }
}

impl Default for ProgramLimits {
    fn default() -> Self {
        Self {
            max_source_bytes: 16 * 1024,
            max_depth: 64,
            max_nodes: 2048,
            max_region_rects: 64,
            max_evaluation_rects: 1024,
        }
    }
}
