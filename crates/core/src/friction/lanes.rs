//! The tangential law of [`super::gather`] over four touching pairs at once, in lanes
//! (structure of arrays, one array of four per quantity), written without branches so that
//! the compiler keeps the four pairs in vector registers: the scalar form spent most of its
//! instructions moving the components of 3-vectors between registers. Each lane performs
//! the operations of the law of `docs/MODEL.md` §Friction in the forms of `gather`'s module
//! documentation; its branches (a new spring, the series or the root of the re-projection,
//! sticking or sliding) are selects.

use nalgebra::Vector3;

/// Pairs per batch.
pub(super) const LANES: usize = 4;

type L = [f64; LANES];
type V = [L; 3];

/// The inputs of a batch of pairs (i, j), one lane each; a lane past `len` repeats lane 0
/// and its results are dropped.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Batch {
    /// Lanes in use.
    pub len: usize,
    /// The pair's lower slot and list entry (of that slot's row), counted from its chunk's.
    pub entry: [(usize, usize); LANES],
    /// d = c_i − c_j and |d|².
    pub dx: V,
    pub d2: L,
    /// v_i − v_j.
    pub v: V,
    /// r_i ω_i + r_j ω_j.
    pub spin: V,
    /// The spring before the step.
    pub old: V,
    /// r_i + r_j.
    pub rs: L,
    /// q_i + q_j: the normal force is 3 |d|²/r_s³ times it.
    pub q: L,
    /// μ, and k_t/k_n (4G*/E*), and K_i V0_i + K_j V0_j.
    pub mu: L,
    pub ratio: L,
    pub kv: L,
}

/// The results of a batch, per lane.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Done {
    /// The new spring, the tangential force on i, (d × F_t)/r_s.
    pub xi: V,
    pub force: V,
    pub arm: V,
    /// The slip's heat, and the stored energy ½ k_t |ξ|².
    pub heat: L,
    pub stored: L,
}

/// Below this share c of a spring's length along the new normal the re-projection's scale is
/// its series (`gather`'s module documentation).
const SERIES_BELOW: f64 = 1e-6;

impl Batch {
    /// Sets lane `k`'s pair: its slot and entry, d and |d|².
    #[inline(always)]
    pub fn lane_of(&mut self, k: usize, entry: (usize, usize), dx: Vector3<f64>, d2: f64) {
        self.entry[k] = entry;
        for a in 0..3 {
            self.dx[a][k] = dx[a];
        }
        self.d2[k] = d2;
    }

    /// Sets vector `x` of lane `k`.
    #[inline(always)]
    pub fn set(x: &mut V, k: usize, v: Vector3<f64>) {
        for a in 0..3 {
            x[a][k] = v[a];
        }
    }

    /// Fills the unused lanes with lane 0, so that they compute finite values.
    #[inline(always)]
    pub fn pad(&mut self) {
        for k in self.len..LANES {
            for a in 0..3 {
                self.dx[a][k] = self.dx[a][0];
                self.v[a][k] = self.v[a][0];
                self.spin[a][k] = self.spin[a][0];
                self.old[a][k] = self.old[a][0];
            }
            self.d2[k] = self.d2[0];
            self.rs[k] = self.rs[0];
            self.q[k] = self.q[0];
            self.mu[k] = self.mu[0];
            self.ratio[k] = self.ratio[0];
            self.kv[k] = self.kv[0];
        }
    }

    /// The law over the four lanes, for a step `h` whose drift's middle lies `back` times
    /// the relative velocity behind d (h/2 after a drift, 0 for positions that did not
    /// move): in stages, each a loop over the lanes (few live values per stage, so the lanes
    /// stay in vector registers).
    #[inline(always)]
    pub fn run(&self, h: f64, back: f64) -> Done {
        let mut o = Done::default();
        let hh = back;
        let (mut inv_rs, mut k_t, mut limit, mut inv_d2, mut inv_m2) = (
            [0.0; LANES],
            [0.0; LANES],
            [0.0; LANES],
            [0.0; LANES],
            [0.0; LANES],
        );
        let mut mid: V = [[0.0; LANES]; 3];
        // k_t and the Coulomb limit (a length), as `pass::pair_stiffness` makes k_t; the
        // middle of the drift.
        for l in 0..LANES {
            let d2 = self.d2[l];
            inv_rs[l] = 1.0 / self.rs[l];
            let g0 = 3.0 * inv_rs[l];
            k_t[l] = self.ratio[l] * (g0 * g0 * self.kv[l]);
            let f_n = 3.0 * d2 * (inv_rs[l] * inv_rs[l] * inv_rs[l]) * self.q[l];
            limit[l] = self.mu[l] * f_n.max(0.0) / k_t[l];
            inv_d2[l] = 1.0 / d2;
            for a in 0..3 {
                mid[a][l] = self.dx[a][l] - self.v[a][l] * hh;
            }
            inv_m2[l] =
                1.0 / (mid[0][l] * mid[0][l] + mid[1][l] * mid[1][l] + mid[2][l] * mid[2][l]);
        }
        // The slide h v_t, v_t the relative tangential velocity at the middle of the drift.
        let mut slide: V = [[0.0; LANES]; 3];
        for l in 0..LANES {
            let m = [mid[0][l], mid[1][l], mid[2][l]];
            let spin = [
                self.spin[0][l] * inv_rs[l],
                self.spin[1][l] * inv_rs[l],
                self.spin[2][l] * inv_rs[l],
            ];
            let sm = cross(spin, m);
            let vrel = [
                self.v[0][l] - sm[0],
                self.v[1][l] - sm[1],
                self.v[2][l] - sm[2],
            ];
            let t = dot(m, vrel) * inv_m2[l];
            for a in 0..3 {
                slide[a][l] = (vrel[a] - m[a] * t) * h;
            }
        }
        // The old spring in the new tangent plane, at its length.
        let (mut xi, mut len2) = ([[0.0; LANES]; 3], [0.0; LANES]);
        for l in 0..LANES {
            let dx = [self.dx[0][l], self.dx[1][l], self.dx[2][l]];
            let old = [self.old[0][l], self.old[1][l], self.old[2][l]];
            len2[l] = dot(old, old);
            let s = dot(dx, old);
            let sd = s * inv_d2[l];
            let proj = [
                old[0] - dx[0] * sd,
                old[1] - dx[1] * sd,
                old[2] - dx[2] * sd,
            ];
            let c = s * s * inv_d2[l] / if len2[l] > 0.0 { len2[l] } else { 1.0 };
            let proj2 = dot(proj, proj);
            let exact = (len2[l] / if proj2 > 0.0 { proj2 } else { 1.0 }).sqrt();
            let scale = if c < SERIES_BELOW {
                1.0 + c * (0.5 + 0.375 * c)
            } else if proj2 > 0.0 {
                exact
            } else {
                1.0
            };
            let keep = len2[l] > 0.0;
            for a in 0..3 {
                xi[a][l] = if keep { proj[a] * scale } else { old[a] };
            }
        }
        // Moved by the slide's part in the plane, and held to the Coulomb limit.
        for l in 0..LANES {
            let dx = [self.dx[0][l], self.dx[1][l], self.dx[2][l]];
            let sl = [slide[0][l], slide[1][l], slide[2][l]];
            let sn = dot(dx, sl) * inv_d2[l];
            let mut x = [
                xi[0][l] + (sl[0] - dx[0] * sn),
                xi[1][l] + (sl[1] - dx[1] * sn),
                xi[2][l] + (sl[2] - dx[2] * sn),
            ];
            let stretch2 = dot(x, x);
            let lim = limit[l];
            let sliding = stretch2 > lim * lim;
            let (len, stretch) = (len2[l].sqrt(), stretch2.sqrt());
            let cut = lim / if stretch > 0.0 { stretch } else { 1.0 };
            o.heat[l] = if sliding {
                0.5 * k_t[l] * (len + lim) * (stretch - lim)
            } else {
                0.0
            };
            for v in &mut x {
                *v = if sliding { *v * cut } else { *v };
            }
            let f = [x[0] * -k_t[l], x[1] * -k_t[l], x[2] * -k_t[l]];
            let arm = cross(dx, f);
            for a in 0..3 {
                o.xi[a][l] = x[a];
                o.force[a][l] = f[a];
                o.arm[a][l] = arm[a] * inv_rs[l];
            }
            o.stored[l] = 0.5 * k_t[l] * dot(x, x);
        }
        o
    }
}

#[inline(always)]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl Done {
    /// Vector `x` of lane `k`.
    #[inline(always)]
    pub fn get(x: &V, k: usize) -> Vector3<f64> {
        Vector3::new(x[0][k], x[1][k], x[2][k])
    }
}
