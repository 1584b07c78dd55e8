//! The field model: dimensions, painted shapes, and the edges and junctions derived from them.

mod dimensions;
mod edges;
mod model;
mod shapes;

pub use dimensions::{FieldDimensions, UnknownPreset};
pub use edges::{Junction, JunctionKind, ModelEdge, Side};
pub use model::FieldModel;
pub use shapes::{GoalPost, PaintedCircle, PaintedLine};
