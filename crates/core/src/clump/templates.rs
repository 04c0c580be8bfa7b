//! Member lists of the common clump shapes, all members of radius r, centres a distance
//! `spacing` apart (spacing < 2 r overlaps them; their union's mass properties follow from
//! [`super::Clump::from_members`]).

use super::Member;
use crate::error::{require_positive, Error, Result};
use nalgebra::Vector3;

fn members(r: f64, spacing: f64, centres: &[Vector3<f64>]) -> Result<Vec<Member>> {
    require_positive("clump.radius", r)?;
    require_positive("clump.spacing", spacing)?;
    Ok(centres
        .iter()
        .map(|c| Member {
            offset: c * spacing,
            radius: r,
        })
        .collect())
}

/// Two spheres on the x axis at ±spacing/2.
pub fn dimer(r: f64, spacing: f64) -> Result<Vec<Member>> {
    rod(2, r, spacing)
}

/// Three spheres at the corners of an equilateral triangle of side `spacing` in the xy plane,
/// centred on the origin.
pub fn trimer(r: f64, spacing: f64) -> Result<Vec<Member>> {
    let c = 1.0 / 3f64.sqrt();
    let corners: Vec<_> = (0..3)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 3.0;
            Vector3::new(a.cos(), a.sin(), 0.0) * c
        })
        .collect();
    members(r, spacing, &corners)
}

/// Four spheres at the corners of a regular tetrahedron of edge `spacing`, centred on the
/// origin.
pub fn tetrahedron(r: f64, spacing: f64) -> Result<Vec<Member>> {
    let c = 1.0 / 8f64.sqrt();
    let corners = [
        Vector3::new(1.0, 1.0, 1.0) * c,
        Vector3::new(1.0, -1.0, -1.0) * c,
        Vector3::new(-1.0, 1.0, -1.0) * c,
        Vector3::new(-1.0, -1.0, 1.0) * c,
    ];
    members(r, spacing, &corners)
}

/// `n` spheres on the x axis, `spacing` apart, centred on the origin.
pub fn rod(n: usize, r: f64, spacing: f64) -> Result<Vec<Member>> {
    if n == 0 {
        return Err(Error::invalid(
            "clump.n",
            0usize,
            "a rod needs at least one member sphere",
        ));
    }
    let mid = 0.5 * (n as f64 - 1.0);
    let centres: Vec<_> = (0..n)
        .map(|k| Vector3::new(k as f64 - mid, 0.0, 0.0))
        .collect();
    members(r, spacing, &centres)
}
