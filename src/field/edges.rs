//! The edges of the paint, which is what the pipeline sees (the thesis detects edges, not
//! line centres): the two long sides of every straight line, cut where other paint covers
//! them, the two rims of the centre circle, and the junctions where line centres meet.

use super::shapes::{PaintedCircle, PaintedLine};
use nalgebra::{Point2, Vector2};

/// Which side of its painted line an edge lies on, seen along the line's direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// Toward the line's normal (left of its direction).
    Left,
    /// Away from the normal.
    Right,
}

impl Side {
    /// +1 for left, -1 for right.
    pub fn sign(self) -> f64 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }
}

/// One straight edge of a painted line: an infinite ground line with the stretches where the
/// edge is visible (green on its outer side).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelEdge {
    /// Index into [`FieldModel::lines`](super::FieldModel::lines).
    pub line: usize,
    /// Which side of the line.
    pub side: Side,
    /// A point on the edge line (mm, world).
    pub origin: Point2<f64>,
    /// Unit direction (same as the painted line's).
    pub direction: Vector2<f64>,
    /// Unit normal pointing away from the paint.
    pub outward: Vector2<f64>,
    /// Visible stretches as (start, end) distances along `direction` from `origin` (mm).
    pub visible: Vec<(f64, f64)>,
}

impl ModelEdge {
    /// The ground point at distance `s` along the edge.
    pub fn at(&self, s: f64) -> Point2<f64> {
        self.origin + self.direction * s
    }
    /// Total visible length (mm).
    pub fn visible_length(&self) -> f64 {
        self.visible.iter().map(|(a, b)| b - a).sum()
    }
    /// Signed distance of a ground point from the edge line, positive outward (mm).
    pub fn distance(&self, p: &Point2<f64>) -> f64 {
        (p - self.origin).dot(&self.outward)
    }
}

/// What kind of meeting two line centres make.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JunctionKind {
    /// Both lines end here (a corner).
    L,
    /// One line ends on the other.
    T,
    /// Both lines go on.
    X,
}

/// Where the centres of two straight lines meet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Junction {
    /// Meeting point (mm, world).
    pub point: Point2<f64>,
    /// Indices into [`FieldModel::lines`](super::FieldModel::lines).
    pub lines: (usize, usize),
    /// Corner, T or crossing.
    pub kind: JunctionKind,
}

/// Step at which edges are probed for cover (mm); stretch ends are this exact.
const EDGE_PROBE_STEP_MM: f64 = 1.0;
/// How far outside an edge the probe looks for paint (mm).
const EDGE_PROBE_OUTSET_MM: f64 = 1.0;

/// Where one edge is probed for cover: a millimetre outside it, from half a width before
/// the line's start to half a width past its end.
struct Probes {
    origin: Point2<f64>,
    direction: Vector2<f64>,
    outward: Vector2<f64>,
    from: f64,
    to: f64,
}

impl Probes {
    fn of(line: &PaintedLine, side: Side) -> Self {
        let h = line.width_mm / 2.0;
        let outward = line.normal() * side.sign();
        Self {
            origin: line.start + outward * h,
            direction: line.direction(),
            outward,
            from: -h,
            to: line.length() + h,
        }
    }

    /// The probe at `s` along the edge (mm from the line's start).
    fn at(&self, s: f64) -> Point2<f64> {
        self.origin + self.direction * s + self.outward * EDGE_PROBE_OUTSET_MM
    }
}

/// One edge of a painted line, visible where `painted` finds no other paint beside it.
fn edge_of(
    index: usize,
    line: &PaintedLine,
    side: Side,
    painted: impl Fn(&Point2<f64>) -> bool,
) -> ModelEdge {
    let probes = Probes::of(line, side);
    let (from, to) = (probes.from, probes.to);
    let steps = ((to - from) / EDGE_PROBE_STEP_MM).ceil() as usize;
    let mut visible = Vec::new();
    let mut open: Option<f64> = None;
    for i in 0..=steps {
        let s = (from + i as f64 * EDGE_PROBE_STEP_MM).min(to);
        let seen = !painted(&probes.at(s));
        match (seen, open) {
            (true, None) => open = Some(s),
            (false, Some(a)) => {
                visible.push((a, s));
                open = None;
            }
            _ => {}
        }
    }
    if let Some(a) = open {
        visible.push((a, to));
    }
    ModelEdge {
        line: index,
        side,
        origin: probes.origin,
        direction: probes.direction,
        outward: probes.outward,
        visible,
    }
}

/// The paint that may cover the probes along one edge: the shapes whose bounding boxes meet
/// the probes' path, but the edge's own line, which its probes stay a millimetre outside.
/// [`FieldModel::is_painted`](super::FieldModel::is_painted) over these alone gives the same answer for every probe, and
/// tries a few shapes instead of all (probing every shape a millimetre apart along every
/// edge, the spl2020 model took 21 ms to build on a quiet machine; now 3-5 ms).
struct Cover<'a> {
    lines: Vec<&'a PaintedLine>,
    circle: Option<&'a PaintedCircle>,
}

impl<'a> Cover<'a> {
    /// The cover beside `side` of `lines[own]`, among the lines, the penalty marks' bars and
    /// the circle.
    fn beside(
        lines: &'a [PaintedLine],
        marks: &'a [PaintedLine],
        circle: Option<&'a PaintedCircle>,
        own: usize,
        side: Side,
    ) -> Self {
        let probes = Probes::of(&lines[own], side);
        let (a, b) = (probes.at(probes.from), probes.at(probes.to));
        let (lo, hi) = (a.inf(&b), a.sup(&b));
        let meets = |min: Point2<f64>, max: Point2<f64>| {
            min.x <= hi.x && max.x >= lo.x && min.y <= hi.y && max.y >= lo.y
        };
        // A line's paint lies within half a width of its centre segment, beyond its ends
        // too, so within h·√2 of the segment's box; a margin keeps rounding on the safe side.
        let line_meets = |l: &PaintedLine| {
            let r = Vector2::repeat(l.width_mm / 2.0 * std::f64::consts::SQRT_2 + 1.0);
            meets(l.start.inf(&l.end) - r, l.start.sup(&l.end) + r)
        };
        let lines = lines
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != own)
            .map(|(_, l)| l)
            .chain(marks)
            .filter(|l| line_meets(l))
            .collect();
        let circle = circle.filter(|c| {
            let r = Vector2::repeat(c.radius_mm + c.width_mm / 2.0 + 1.0);
            meets(c.centre - r, c.centre + r)
        });
        Self { lines, circle }
    }

    fn is_painted(&self, p: &Point2<f64>) -> bool {
        self.lines.iter().any(|l| l.contains(p)) || self.circle.is_some_and(|c| c.contains(p))
    }
}

/// The straight edges of `lines`, found by probing every line's sides for cover by the
/// other lines, the penalty marks' bars and the circle (done once, by
/// [`FieldModel::new`](super::FieldModel::new)).
pub(super) fn straight_edges(
    lines: &[PaintedLine],
    marks: &[PaintedLine],
    circle: Option<&PaintedCircle>,
) -> Vec<ModelEdge> {
    let mut edges = Vec::new();
    for (index, line) in lines.iter().enumerate() {
        for side in [Side::Left, Side::Right] {
            let cover = Cover::beside(lines, marks, circle, index, side);
            edges.push(edge_of(index, line, side, |p| cover.is_painted(p)));
        }
    }
    edges
}

/// Where the centres of `lines` meet, with the kind of meeting.
pub(super) fn junctions(lines: &[PaintedLine]) -> Vec<Junction> {
    let mut out = Vec::new();
    for i in 0..lines.len() {
        for j in i + 1..lines.len() {
            let (a, b) = (&lines[i], &lines[j]);
            let Some((ta, tb)) = intersect(a, b) else {
                continue;
            };
            let tol = a.width_mm;
            let inside = |t: f64, l: &PaintedLine| t >= -tol && t <= l.length() + tol;
            if !inside(ta, a) || !inside(tb, b) {
                continue;
            }
            let at_end = |t: f64, l: &PaintedLine| t < tol || t > l.length() - tol;
            let kind = match (at_end(ta, a), at_end(tb, b)) {
                (true, true) => JunctionKind::L,
                (false, false) => JunctionKind::X,
                _ => JunctionKind::T,
            };
            out.push(Junction {
                point: a.start + a.direction() * ta,
                lines: (i, j),
                kind,
            });
        }
    }
    out
}

/// Distances along both centre lines to their crossing; `None` when parallel.
fn intersect(a: &PaintedLine, b: &PaintedLine) -> Option<(f64, f64)> {
    let (da, db) = (a.direction(), b.direction());
    let cross = da.x * db.y - da.y * db.x;
    if cross.abs() < 1e-9 {
        return None;
    }
    let r = b.start - a.start;
    let ta = (r.x * db.y - r.y * db.x) / cross;
    let tb = (r.x * da.y - r.y * da.x) / cross;
    Some((ta, tb))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::{FieldDimensions, FieldModel};

    fn model(preset: &str) -> FieldModel {
        FieldModel::new(FieldDimensions::preset(preset).unwrap())
    }

    /// The shortcut of [`Cover`] is exact: every edge of both presets, and of a field whose
    /// penalty marks lie on the penalty areas' front lines and whose circle crosses the
    /// touch lines and the penalty areas, is cut where probing the whole model cuts it.
    #[test]
    fn the_paint_beside_each_edge_cuts_it_where_the_whole_model_does() {
        let crowded = FieldDimensions {
            penalty_mark_distance_mm: FieldDimensions::preset("spl2020")
                .unwrap()
                .penalty_area_length_mm,
            center_circle_diameter_mm: 7600.0,
            ..FieldDimensions::preset("spl2020").unwrap()
        };
        for m in [model("spl2020"), model("spl2019"), FieldModel::new(crowded)] {
            let mut cuts = 0;
            for e in m.straight_edges() {
                let whole = edge_of(e.line, &m.lines[e.line], e.side, |p| m.is_painted(p));
                assert_eq!(
                    e.visible, whole.visible,
                    "{} {:?}",
                    m.lines[e.line].name, e.side
                );
                cuts += e.visible.len();
            }
            assert!(cuts > m.straight_edges().len(), "some edges are cut");
        }
    }

    #[test]
    fn touch_line_inner_edge_is_cut_by_the_halfway_line() {
        let m = model("spl2020");
        let edges = m.straight_edges();
        // Left touch line runs along +x at y = 3000; its right side faces the field.
        let inner = edges
            .iter()
            .find(|e| e.line == 0 && e.side == Side::Right)
            .unwrap();
        assert_eq!(inner.visible.len(), 2, "{:?}", inner.visible);
        // Visible from the goal line's inner edge (x = -4475) to the halfway line's edge
        // (x = -25), within the 1 mm probe step.
        let (a, b) = inner.visible[0];
        assert!(
            (a - 25.0).abs() <= 1.5 && (b - 4475.0).abs() <= 1.5,
            "{a} {b}"
        );
        let outer = edges
            .iter()
            .find(|e| e.line == 0 && e.side == Side::Left)
            .unwrap();
        assert_eq!(outer.visible.len(), 1);
        assert!((outer.visible_length() - 9050.0).abs() <= 2.0);
    }

    #[test]
    fn junctions_have_the_right_kinds() {
        let m = model("spl2020");
        let j = m.junctions();
        let count = |k| j.iter().filter(|x| x.kind == k).count();
        // 4 field corners + 4 box corners per box (2 boxes × 2 sides × 2 corners).
        assert_eq!(count(JunctionKind::L), 4 + 8);
        // Halfway line on the touch lines, 4 box side lines per goal line.
        assert_eq!(count(JunctionKind::T), 2 + 8);
        assert_eq!(count(JunctionKind::X), 0);
        let m = model("spl2019");
        assert_eq!(m.lines.len(), 5 + 6);
    }
}
