//! Why a candidate was rejected, worded for people. Reasons are kept as
//! small values while the face tuples are tested and are only turned into
//! text for the candidates that are reported.

use nalgebra::Vector3;

use super::LocalizeOptions;
use super::intersect::line_miss;
use super::prepared::{FaceGeom, Prepared};

/// A failed test, with the numbers that made it fail (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Reason {
    /// Conditioning: the normals spread by only `angle` rad.
    Parallel { angle: f64 },
    /// Extent (point): outside the face rectangle in its plane by `by` m.
    Outside { reading: usize, by: f64 },
    /// Extent (point): `by` m off the face plane.
    OffPlane { reading: usize, by: f64 },
    /// Extent (line): the line does not pass through this reading's face.
    LineMisses { reading: usize },
    /// Extent (line): it passes through every face, but the parts inside
    /// the faces of readings `first` and `second` are `gap` m apart.
    Disjoint {
        first: usize,
        second: usize,
        gap: f64,
    },
    /// Energy: the angle residual (rad) exceeds the tolerance.
    Residual { reading: usize, residual: f64 },
    /// Energy: the force (N along the outward normal) pulls the face;
    /// `unobservable` when the force's free axis is parallel to the face.
    Pulls {
        reading: usize,
        along_normal: f64,
        unobservable: bool,
    },
    /// Energy: the point lies on every proximal pivot (no lever arm).
    NoLever { reading: usize },
}

/// What wording a reason needs besides its own numbers.
pub(super) struct Context<'a> {
    pub names: &'a [String],
    pub prepared: &'a [Prepared],
    pub geoms: &'a [FaceGeom],
    pub tuple: &'a [usize],
    pub line: Option<(Vector3<f64>, Vector3<f64>)>,
    pub opts: &'a LocalizeOptions,
}

impl Context<'_> {
    fn face(&self, reading: usize) -> &str {
        &self.names[self.tuple[reading]]
    }
}

fn mm(m: f64) -> f64 {
    m * 1e3
}

pub(super) fn describe(reason: &Reason, cx: &Context) -> String {
    match *reason {
        Reason::Parallel { angle } => format!(
            "planes within {:.2}° of parallel (< {:.2}°)",
            angle.to_degrees(),
            cx.opts.min_angle.to_degrees()
        ),
        Reason::Outside { reading, by } => format!(
            "outside {} in reading {reading} by {:.2} mm (> {:.2} mm)",
            cx.face(reading),
            mm(by),
            mm(cx.opts.extent_tolerance)
        ),
        Reason::OffPlane { reading, by } => format!(
            "{:.2} mm off the plane of {} in reading {reading} (> {:.2} mm)",
            mm(by),
            cx.face(reading),
            mm(cx.opts.extent_tolerance)
        ),
        Reason::LineMisses { reading } => {
            let g = &cx.geoms[cx.tuple[reading]];
            let miss = cx.line.map_or(f64::NAN, |(x0, dir)| {
                line_miss(&cx.prepared[reading].links[g.face.link], g, &x0, &dir)
            });
            format!(
                "the intersection line misses {} in reading {reading} by {:.2} mm (> {:.2} mm)",
                cx.face(reading),
                mm(miss),
                mm(cx.opts.extent_tolerance)
            )
        }
        Reason::Disjoint { first, second, gap } => format!(
            "the intersection line crosses {} (reading {first}) and {} (reading {second}) \
             {:.2} mm apart",
            cx.face(first),
            cx.face(second),
            mm(gap)
        ),
        Reason::Residual { reading, residual } => format!(
            "force residual {:.2}° > {:.2}° in reading {reading}",
            residual.to_degrees(),
            cx.opts.angle_tolerance.to_degrees()
        ),
        Reason::Pulls {
            reading,
            along_normal,
            unobservable,
        } => {
            let tail = if unobservable {
                ", and its unobservable axis is parallel to the face"
            } else {
                ""
            };
            format!(
                "force pulls away from {} in reading {reading} (F·n = {:+.4} N ≥ 0{tail})",
                cx.face(reading),
                along_normal
            )
        }
        Reason::NoLever { reading } => format!(
            "the point lies on the joint axes in reading {reading}: no lever arm for a force"
        ),
    }
}
