//! Frames from the upper camera: V4L2 capture (the `v4l` crate) and the frame-source trait.
