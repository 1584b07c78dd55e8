//! Coordinate frames as zero-sized markers, and frame-tagged points and transforms.
//!
//! A transform is named `a_from_b` and typed `Isometry<A, B>`: it maps coordinates in frame
//! `B` to frame `A`, so `world_from_camera * camera_from_offset` shows the shared frame side
//! by side, and a chain with a missing link does not compile.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::fmt;
use std::marker::PhantomData;
use std::ops::Mul;

/// Field frame: origin at the field centre, x toward the opponent goal, y left, z up (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct World;
/// Robot ground frame: origin at the ground point between the feet, x forward, y left, z up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Robot;
/// Torso frame at the hip centre: x forward, y left, z up along the spine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Torso;
/// Head frame after the head yaw and pitch joints, origin at the neck joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Head;
/// Our camera frame: origin at the optical centre, x along the optical axis, y left in the
/// image, z up in the image (docs/conventions.md#frames).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera;
/// OpenCV's optical frame: z along the optical axis, x right, y down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraCv;

/// A point with coordinates in frame `F` (mm).
pub struct Point<F> {
    /// The raw coordinates.
    pub inner: Point3<f64>,
    frame: PhantomData<F>,
}

/// A direction or displacement in frame `F`.
pub struct Vector<F> {
    /// The raw components.
    pub inner: Vector3<f64>,
    frame: PhantomData<F>,
}

/// A rigid transform mapping coordinates in `From` to coordinates in `To`.
pub struct Isometry<To, From> {
    /// The raw transform.
    pub inner: Isometry3<f64>,
    frames: PhantomData<(To, From)>,
}

macro_rules! framed_common {
    ($name:ident < $($p:ident),+ >) => {
        impl<$($p),+> Clone for $name<$($p),+> {
            fn clone(&self) -> Self {
                *self
            }
        }
        impl<$($p),+> Copy for $name<$($p),+> {}
        impl<$($p),+> PartialEq for $name<$($p),+> {
            fn eq(&self, other: &Self) -> bool {
                self.inner == other.inner
            }
        }
        impl<$($p),+> fmt::Debug for $name<$($p),+> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{}({:?})", stringify!($name), self.inner)
            }
        }
    };
}
framed_common!(Point<F>);
framed_common!(Vector<F>);
framed_common!(Isometry<A, B>);

impl<F> Point<F> {
    /// A point from its coordinates.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self::wrap(Point3::new(x, y, z))
    }
    /// Tags raw coordinates with the frame.
    pub fn wrap(inner: Point3<f64>) -> Self {
        Self {
            inner,
            frame: PhantomData,
        }
    }
    /// x coordinate.
    pub fn x(&self) -> f64 {
        self.inner.x
    }
    /// y coordinate.
    pub fn y(&self) -> f64 {
        self.inner.y
    }
    /// z coordinate.
    pub fn z(&self) -> f64 {
        self.inner.z
    }
    /// The point moved by `v`.
    pub fn plus(&self, v: &Vector<F>) -> Point<F> {
        Point::wrap(self.inner + v.inner)
    }
}

impl<F> Vector<F> {
    /// A vector from its components.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self::wrap(Vector3::new(x, y, z))
    }
    /// Tags raw components with the frame.
    pub fn wrap(inner: Vector3<f64>) -> Self {
        Self {
            inner,
            frame: PhantomData,
        }
    }
}

impl<To, From> Isometry<To, From> {
    /// Tags a raw transform with its frames.
    pub fn wrap(inner: Isometry3<f64>) -> Self {
        Self {
            inner,
            frames: PhantomData,
        }
    }
    /// The identity between two frames that coincide.
    pub fn identity() -> Self {
        Self::wrap(Isometry3::identity())
    }
    /// From a rotation and the position of `From`'s origin in `To`.
    pub fn from_parts(translation: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Self {
        Self::wrap(Isometry3::from_parts(
            Translation3::from(translation),
            rotation,
        ))
    }
    /// A pure translation.
    pub fn translation(x: f64, y: f64, z: f64) -> Self {
        Self::wrap(Isometry3::translation(x, y, z))
    }
    /// A pure rotation.
    pub fn rotation(rotation: UnitQuaternion<f64>) -> Self {
        Self::wrap(Isometry3::from_parts(Translation3::identity(), rotation))
    }
    /// The reverse transform.
    pub fn inverse(&self) -> Isometry<From, To> {
        Isometry::wrap(self.inner.inverse())
    }
    /// The position of `From`'s origin in `To`.
    pub fn origin(&self) -> Point<To> {
        Point::wrap(Point3::from(self.inner.translation.vector))
    }
}

impl<A, B, C> Mul<Isometry<B, C>> for Isometry<A, B> {
    type Output = Isometry<A, C>;
    fn mul(self, rhs: Isometry<B, C>) -> Isometry<A, C> {
        Isometry::wrap(self.inner * rhs.inner)
    }
}

impl<A, B> Mul<Point<B>> for Isometry<A, B> {
    type Output = Point<A>;
    fn mul(self, rhs: Point<B>) -> Point<A> {
        Point::wrap(self.inner * rhs.inner)
    }
}

impl<A, B> Mul<&Point<B>> for &Isometry<A, B> {
    type Output = Point<A>;
    fn mul(self, rhs: &Point<B>) -> Point<A> {
        Point::wrap(self.inner * rhs.inner)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn composition_maps_through_the_shared_frame() {
        let world_from_robot: Isometry<World, Robot> = Isometry::translation(1000.0, 0.0, 0.0);
        let robot_from_camera: Isometry<Robot, Camera> = Isometry::translation(0.0, 0.0, 500.0);
        let world_from_camera = world_from_robot * robot_from_camera;
        let p = world_from_camera * Point::<Camera>::new(0.0, 0.0, 0.0);
        assert_eq!(p.inner, Point3::new(1000.0, 0.0, 500.0));
        let back = world_from_camera.inverse() * p;
        assert!((back.inner - Point3::origin()).norm() < 1e-12);
    }
}
