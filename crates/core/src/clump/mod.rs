//! Rigid clumps of spheres (`docs/MODEL.md` §Clumps): a rigid body made of member spheres
//! that may overlap one another.
//!
//! A [`Clump`] holds its members in its body frame (origin at the centre of mass, axes along
//! the principal axes of inertia, moments in ascending order), its mass and principal moments,
//! and the rotation from the body frame to the frame the members were given in. The mass
//! properties come from the union of the members (`union.rs`, every point counted once) or
//! from the user. A [`RigidBody`] is one clump's dynamic state, advanced by the symplectic
//! splitting of `rotor.rs`.

mod rotor;
pub mod templates;
mod union;

pub use rotor::{free_rotor, RigidBody};
pub use union::{gauss_legendre, union_moments, Moments, Resolution};

use crate::error::{require_finite, require_positive, Error, Result};
use nalgebra::{Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};

/// A member sphere: its centre's offset in the clump's frame [m] and its radius [m].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Member {
    /// Offset of the centre [m].
    pub offset: Vector3<f64>,
    /// Radius [m].
    pub radius: f64,
}

/// Mass, centre of mass and inertia tensor (about the centre of mass) of a clump, in the
/// frame its members are given in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// Mass [kg].
    pub mass: f64,
    /// Centre of mass [m].
    pub centre: Vector3<f64>,
    /// Inertia tensor about the centre of mass [kg m²].
    pub inertia: Matrix3<f64>,
}

impl MassProperties {
    /// The mass properties of the union of `members` at uniform `density` [kg/m³], by the
    /// quadrature of `union.rs` at resolution `res`.
    pub fn of_union(members: &[Member], density: f64, res: Resolution) -> MassProperties {
        let balls: Vec<_> = members.iter().map(|m| (m.offset, m.radius)).collect();
        let m = union_moments(&balls, res);
        let j = m.second * density;
        MassProperties {
            mass: m.volume * density,
            centre: m.centroid,
            inertia: Matrix3::identity() * j.trace() - j,
        }
    }
}

/// A validated clump in its body frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Clump {
    /// The members, offsets in the body frame.
    members: Vec<Member>,
    /// Mass M [kg].
    mass: f64,
    /// Principal moments I1 ≤ I2 ≤ I3 [kg m²].
    moments: Vector3<f64>,
    /// Rotation from the body frame to the frame the members were given in.
    body_to_input: UnitQuaternion<f64>,
    /// Centre of mass in the frame the members were given in [m].
    centre: Vector3<f64>,
}

impl Clump {
    /// A clump of `members` (offsets in any frame) of uniform `density` [kg/m³], its mass
    /// properties from the union of the members.
    pub fn from_members(members: &[Member], density: f64) -> Result<Clump> {
        check_members(members)?;
        let density = require_positive("clump.density", density)?;
        let props = MassProperties::of_union(members, density, Resolution::default());
        Clump::with_mass_properties(members, props)
    }

    /// A clump of `members` with mass properties given by the user.
    pub fn with_mass_properties(members: &[Member], props: MassProperties) -> Result<Clump> {
        check_members(members)?;
        require_positive("clump.mass", props.mass)?;
        for d in 0..3 {
            require_finite(format!("clump.centre[{d}]"), props.centre[d])?;
        }
        let (moments, axes) = principal_axes(&props.inertia)?;
        let body_to_input = UnitQuaternion::from_rotation_matrix(&axes);
        let inv = body_to_input.inverse();
        let members = members
            .iter()
            .map(|m| Member {
                offset: inv * (m.offset - props.centre),
                radius: m.radius,
            })
            .collect();
        Ok(Clump {
            members,
            mass: props.mass,
            moments,
            body_to_input,
            centre: props.centre,
        })
    }

    /// The members, offsets in the body frame [m].
    pub fn members(&self) -> &[Member] {
        &self.members
    }
    /// Mass M [kg].
    pub fn mass(&self) -> f64 {
        self.mass
    }
    /// Principal moments I1 ≤ I2 ≤ I3 [kg m²].
    pub fn moments(&self) -> Vector3<f64> {
        self.moments
    }
    /// Rotation from the body frame to the frame the members were given in.
    pub fn body_to_input(&self) -> UnitQuaternion<f64> {
        self.body_to_input
    }
    /// Centre of mass in the frame the members were given in [m].
    pub fn centre(&self) -> Vector3<f64> {
        self.centre
    }

    /// The body at rest whose members sit where they were given, moved by `position` and
    /// turned by `orientation` (from the input frame to the world) about the input frame's
    /// origin, with velocity `velocity` [m/s] and angular velocity `omega` [rad/s] (world).
    pub fn place(
        &self,
        position: Vector3<f64>,
        orientation: UnitQuaternion<f64>,
        velocity: Vector3<f64>,
        omega: Vector3<f64>,
    ) -> RigidBody {
        let q = orientation * self.body_to_input;
        let omega_body = q.inverse() * omega;
        RigidBody {
            position: position + orientation * self.centre,
            momentum: velocity * self.mass,
            orientation: q,
            angular_momentum: omega_body.component_mul(&self.moments),
        }
    }

    /// The force and the torque about the centre of mass [N, N m] of member forces
    /// `forces` applied at the members' centres of `body` (world frame).
    pub fn resultant(
        &self,
        body: &RigidBody,
        forces: &[Vector3<f64>],
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut f = Vector3::zeros();
        let mut tau = Vector3::zeros();
        for (m, fi) in self.members.iter().zip(forces) {
            f += fi;
            tau += (body.orientation * m.offset).cross(fi);
        }
        (f, tau)
    }

    /// Member k's centre [m] and velocity [m/s] in the world.
    pub fn member_motion(&self, body: &RigidBody, k: usize) -> (Vector3<f64>, Vector3<f64>) {
        let arm = body.orientation * self.members[k].offset;
        let v = body.momentum / self.mass + body.angular_velocity(self.moments).cross(&arm);
        (body.position + arm, v)
    }
}

/// Checks that a clump has members, each of finite offset and positive radius, no two at
/// the same centre.
fn check_members(members: &[Member]) -> Result<()> {
    if members.is_empty() {
        return Err(Error::invalid(
            "clump.spheres",
            "[]",
            "a clump needs at least one member sphere",
        ));
    }
    for (k, m) in members.iter().enumerate() {
        require_positive(format!("clump.spheres[{k}].radius"), m.radius)?;
        for d in 0..3 {
            require_finite(format!("clump.spheres[{k}].offset[{d}]"), m.offset[d])?;
        }
        for (j, o) in members[..k].iter().enumerate() {
            // Centres closer than a part in 10⁹ of the smaller radius are one sphere twice.
            if (m.offset - o.offset).norm() <= 1e-9 * m.radius.min(o.radius) {
                return Err(Error::invalid(
                    format!("clump.spheres[{k}].offset"),
                    format!("{:?}", m.offset.as_slice()),
                    format!("coincides with the centre of member {j}"),
                ));
            }
        }
    }
    Ok(())
}

/// The principal moments, ascending, and the rotation whose columns are the principal axes
/// (right-handed) of a symmetric positive definite inertia tensor; a tensor that is not
/// symmetric, not positive definite or breaks the triangle inequality of moments
/// (I_a + I_b ≥ I_c, true of every mass distribution) is refused, naming `clump.inertia`.
fn principal_axes(inertia: &Matrix3<f64>) -> Result<(Vector3<f64>, Rotation3<f64>)> {
    let shown = || format!("{:?}", inertia.as_slice());
    let scale = inertia.abs().max();
    if !inertia.iter().all(|x| x.is_finite())
        || (inertia - inertia.transpose()).abs().max() > 1e-12 * scale
    {
        return Err(Error::invalid(
            "clump.inertia",
            shown(),
            "must be a finite symmetric 3x3 tensor",
        ));
    }
    let eig = SymmetricEigen::new(*inertia);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let moments = Vector3::from_fn(|k, _| eig.eigenvalues[order[k]]);
    if moments[0] <= 0.0 {
        return Err(Error::invalid(
            "clump.inertia",
            shown(),
            format!(
                "is not positive definite (smallest principal moment {:e})",
                moments[0]
            ),
        ));
    }
    if moments[0] + moments[1] < moments[2] * (1.0 - 1e-12) {
        return Err(Error::invalid(
            "clump.inertia",
            shown(),
            "breaks the triangle inequality of principal moments I1 + I2 >= I3",
        ));
    }
    let mut axes = Matrix3::from_fn(|r, c| eig.eigenvectors[(r, order[c])]);
    if axes.determinant() < 0.0 {
        axes.set_column(2, &(-axes.column(2)));
    }
    Ok((moments, Rotation3::from_matrix_unchecked(axes)))
}

#[cfg(test)]
mod rotor_tests;
#[cfg(test)]
mod tests;
