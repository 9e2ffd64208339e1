//! Runs compiled instructions against a scene, in caller-provided scratch memory.

use crate::geometry::algebra::{self, RectWriter};
use crate::geometry::{Point, Rect};
use crate::instruction::{Adjust, BoxAttr, Instr, SetOp};
use crate::outcome::UndefinedKind;
use crate::scene::SceneState;
use crate::scratch::{Layout, RegionSpan, Scratch};

/// What the instructions need beyond themselves.
pub(crate) struct Frame<'a> {
    pub(crate) code: &'a [Instr],
    pub(crate) layout: &'a Layout,
    pub(crate) workspace: Rect,
}

fn finite(v: f64) -> Result<f64, UndefinedKind> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(UndefinedKind::NonFinite)
    }
}

fn finite_rect(r: Rect) -> Result<Rect, UndefinedKind> {
    if r.is_finite() {
        Ok(r)
    } else {
        Err(UndefinedKind::NonFinite)
    }
}

fn finite_point(p: Point) -> Result<Point, UndefinedKind> {
    if p.x.is_finite() && p.y.is_finite() {
        Ok(p)
    } else {
        Err(UndefinedKind::NonFinite)
    }
}

/// Moves both edges of one axis inwards by `d` (outwards when negative); edges that
/// would cross meet at the middle.
fn inset_axis(lo: f64, hi: f64, d: f64) -> (f64, f64) {
    let (a, b) = (lo + d, hi - d);
    if a <= b {
        (a, b)
    } else {
        let mid = 0.5 * (lo + hi);
        (mid, mid)
    }
}

fn adjust(op: Adjust, b: Rect, p: f64, q: f64) -> Rect {
    match op {
        Adjust::Shrink | Adjust::Expand => {
            let (dx, dy) = if op == Adjust::Shrink {
                (p, q)
            } else {
                (-p, -q)
            };
            let (x1, x2) = inset_axis(b.x1(), b.x2(), dx);
            let (y1, y2) = inset_axis(b.y1(), b.y2(), dy);
            Rect::raw(x1, y1, x2, y2)
        }
        Adjust::Shift => Rect::raw(b.x1() + p, b.y1() + q, b.x2() + p, b.y2() + q),
        Adjust::Above => {
            let (gap, h) = (p, q.max(0.0));
            Rect::raw(b.x1(), b.y1() - gap - h, b.x2(), b.y1() - gap)
        }
        Adjust::Below => {
            let (gap, h) = (p, q.max(0.0));
            Rect::raw(b.x1(), b.y2() + gap, b.x2(), b.y2() + gap + h)
        }
        Adjust::LeftOf => {
            let (gap, w) = (p, q.max(0.0));
            Rect::raw(b.x1() - gap - w, b.y1(), b.x1() - gap, b.y2())
        }
        Adjust::RightOf => {
            let (gap, w) = (p, q.max(0.0));
            Rect::raw(b.x2() + gap, b.y1(), b.x2() + gap + w, b.y2())
        }
    }
}

fn span(start: usize, len: usize) -> RegionSpan {
    // The arena is bounded by `ProgramLimits::max_evaluation_rects`, far below u32::MAX.
    RegionSpan {
        start: start as u32,
        len: len as u32,
    }
}

/// Runs `frame.code` to the end. `scratch` must fit `frame.layout` and `scene` must have
/// every slot the code reads (the caller checks both).
pub(crate) fn run(
    frame: &Frame<'_>,
    scene: &SceneState,
    scratch: &mut Scratch,
) -> Result<(), UndefinedKind> {
    let Scratch {
        nums,
        bools,
        points,
        boxes,
        regions,
        arena,
        ping,
        pong,
    } = scratch;
    let cap = frame.layout.region_cap;
    let arena_len = frame.layout.arena.min(arena.len());
    let ping = &mut ping[..cap];
    let pong = &mut pong[..cap];
    let mut top = 0usize;
    let mut pc = 0usize;
    let n = |r: u32| r as usize;

    while let Some(&instr) = frame.code.get(pc) {
        pc += 1;
        match instr {
            Instr::LoadNum { dst, value } => nums[n(dst)] = value,
            Instr::LoadBool { dst, value } => bools[n(dst)] = value,
            Instr::Workspace { dst } => boxes[n(dst)] = frame.workspace,
            Instr::Current { dst, slot } => {
                boxes[n(dst)] = scene
                    .current_at(n(slot))
                    .ok_or(UndefinedKind::LabelNeverSeen)?;
            }
            Instr::Initial { dst, slot } => {
                boxes[n(dst)] = scene
                    .initial_at(n(slot))
                    .ok_or(UndefinedKind::LabelNeverSeen)?;
            }
            Instr::BoxAttr { dst, src, attr } => {
                let b = &boxes[n(src)];
                nums[n(dst)] = finite(match attr {
                    BoxAttr::X1 => b.x1(),
                    BoxAttr::Y1 => b.y1(),
                    BoxAttr::X2 => b.x2(),
                    BoxAttr::Y2 => b.y2(),
                    BoxAttr::Width => b.width(),
                    BoxAttr::Height => b.height(),
                })?;
            }
            Instr::Center { dst, src } => points[n(dst)] = finite_point(boxes[n(src)].center())?,
            Instr::PointX { dst, src } => nums[n(dst)] = points[n(src)].x,
            Instr::PointY { dst, src } => nums[n(dst)] = points[n(src)].y,
            Instr::MakePoint { dst, x, y } => points[n(dst)] = Point::new(nums[n(x)], nums[n(y)]),
            Instr::MakeRect {
                dst,
                x1,
                y1,
                x2,
                y2,
            } => {
                let (a, b, c, d) = (nums[n(x1)], nums[n(y1)], nums[n(x2)], nums[n(y2)]);
                boxes[n(dst)] = Rect::raw(a.min(c), b.min(d), a.max(c), b.max(d));
            }
            Instr::Adjust { op, dst, src, a, b } => {
                boxes[n(dst)] = finite_rect(adjust(op, boxes[n(src)], nums[n(a)], nums[n(b)]))?;
            }
            Instr::PointBox { dst, src } => boxes[n(dst)] = Rect::at(points[n(src)]),
            Instr::Neg { dst, src } => nums[n(dst)] = -nums[n(src)],
            Instr::Abs { dst, src } => nums[n(dst)] = nums[n(src)].abs(),
            Instr::Arith { op, dst, a, b } => {
                let r = op
                    .apply(nums[n(a)], nums[n(b)])
                    .ok_or(UndefinedKind::DivisionByZero)?;
                nums[n(dst)] = finite(r)?;
            }
            Instr::ArithImm {
                op,
                dst,
                a,
                imm,
                imm_first,
            } => {
                let x = nums[n(a)];
                let (x, y) = if imm_first { (imm, x) } else { (x, imm) };
                nums[n(dst)] = finite(op.apply(x, y).ok_or(UndefinedKind::DivisionByZero)?)?;
            }
            Instr::Compare { op, dst, a, b } => bools[n(dst)] = op.apply(nums[n(a)], nums[n(b)]),
            Instr::BoolEq { dst, a, b, equal } => {
                bools[n(dst)] = (bools[n(a)] == bools[n(b)]) == equal;
            }
            Instr::Not { dst, src } => bools[n(dst)] = !bools[n(src)],
            Instr::Contains { dst, region, point } => {
                let rects = arena.get(regions[n(region)].range()).unwrap_or(&[]);
                bools[n(dst)] = algebra::contains(rects, points[n(point)]);
            }
            // Jumps only go forward, so nothing runs twice and every evaluation ends.
            Instr::Jump { to } => pc = pc.max(n(to)),
            Instr::JumpIf { cond, when, to } => {
                if bools[n(cond)] == when {
                    pc = pc.max(n(to));
                }
            }
            Instr::MoveNum { dst, src } => nums[n(dst)] = nums[n(src)],
            Instr::MoveBool { dst, src } => bools[n(dst)] = bools[n(src)],
            Instr::MovePoint { dst, src } => points[n(dst)] = points[n(src)],
            Instr::MoveBox { dst, src } => boxes[n(dst)] = boxes[n(src)],
            Instr::MoveRegion { dst, src } => regions[n(dst)] = regions[n(src)],
            Instr::BoxRegion { dst, src } | Instr::PointRegion { dst, src } => {
                let rect = match instr {
                    Instr::BoxRegion { .. } => boxes[n(src)],
                    _ => Rect::at(points[n(src)]),
                };
                let slot = arena[..arena_len]
                    .get_mut(top)
                    .ok_or(UndefinedKind::RectCap)?;
                *slot = rect;
                regions[n(dst)] = span(top, 1);
                top += 1;
            }
            Instr::SetOp { op, dst, a, b } => {
                let (ra, rb) = (regions[n(a)].range(), regions[n(b)].range());
                let (done, free) = arena[..arena_len].split_at_mut(top);
                let room = free.len().min(cap);
                let mut out = RectWriter::new(&mut free[..room]);
                let (Some(ra), Some(rb)) = (done.get(ra), done.get(rb)) else {
                    return Err(UndefinedKind::RectCap);
                };
                match op {
                    SetOp::Union => algebra::union_into(ra, rb, &mut out),
                    SetOp::Intersection => algebra::intersection_into(ra, rb, &mut out),
                    SetOp::Difference => algebra::difference_into(ra, rb, &mut out, ping, pong),
                }
                .map_err(|_| UndefinedKind::RectCap)?;
                regions[n(dst)] = span(top, out.len());
                top += out.len();
            }
        }
    }
    Ok(())
}

/// The rectangles of region register `region` after [`run`].
pub(crate) fn region(scratch: &Scratch, region: u32) -> &[Rect] {
    scratch
        .regions
        .get(region as usize)
        .and_then(|s| scratch.arena.get(s.range()))
        .unwrap_or(&[])
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn r(x1: f64, y1: f64, x2: f64, y2: f64) -> Rect {
        Rect::new(x1, y1, x2, y2).unwrap()
    }

    #[test]
    fn adjustments() {
        let b = r(10.0, 20.0, 30.0, 60.0);
        let cases = [
            (Adjust::Shrink, 2.0, 5.0, r(12.0, 25.0, 28.0, 55.0)),
            (Adjust::Shrink, 50.0, 5.0, r(20.0, 25.0, 20.0, 55.0)),
            (Adjust::Expand, 2.0, 5.0, r(8.0, 15.0, 32.0, 65.0)),
            (Adjust::Expand, -2.0, 0.0, r(12.0, 20.0, 28.0, 60.0)),
            (Adjust::Shift, 5.0, -10.0, r(15.0, 10.0, 35.0, 50.0)),
            (Adjust::Above, 2.0, 8.0, r(10.0, 10.0, 30.0, 18.0)),
            (Adjust::Below, 2.0, 8.0, r(10.0, 62.0, 30.0, 70.0)),
            (Adjust::LeftOf, 1.0, 4.0, r(5.0, 20.0, 9.0, 60.0)),
            (Adjust::RightOf, 1.0, 4.0, r(31.0, 20.0, 35.0, 60.0)),
            // Negative sizes count as zero.
            (Adjust::Above, 0.0, -5.0, r(10.0, 20.0, 30.0, 20.0)),
        ];
        for (op, p, q, expected) in cases {
            assert_eq!(adjust(op, b, p, q), expected, "{op:?} {p} {q}");
        }
    }
}
