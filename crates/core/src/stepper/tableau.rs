//! Butcher tableaus of the explicit Runge–Kutta methods used by the event-driven integrator.

use crate::settings::StepperKind;

/// An explicit Runge–Kutta method with an optional embedded error estimate.
pub struct Tableau {
    /// The stepper this tableau is: its name and the order of the propagated solution are
    /// the kind's ([`StepperKind::traits`]).
    pub kind: StepperKind,
    /// Order of the error estimator (the controller exponent is 1/(this + 1)).
    pub estimator_order: u32,
    /// Nodes c_s.
    pub c: &'static [f64],
    /// Coupling coefficients, row s holds a_{s,0..s}.
    pub a: &'static [&'static [f64]],
    /// Weights b_s.
    pub b: &'static [f64],
    /// Error weights over the stages plus the FSAL stage f(t+h, y1) (empty: no estimate).
    pub error: ErrorEstimate,
}

/// How a tableau estimates its local error.
pub enum ErrorEstimate {
    /// Fixed-step method.
    None,
    /// err = h Σ e_s k_s over the stages and the FSAL stage.
    Embedded(&'static [f64]),
    /// Hairer's DOP853 estimate from its 5th- and 3rd-order embedded weights.
    Dop853 {
        e5: &'static [f64],
        e3: &'static [f64],
    },
}

/// Classical RK4.
pub static RK4: Tableau = Tableau {
    kind: StepperKind::Rk4,
    estimator_order: 0,
    c: &[0.0, 0.5, 0.5, 1.0],
    a: &[&[], &[0.5], &[0.0, 0.5], &[0.0, 0.0, 1.0]],
    b: &[1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0],
    error: ErrorEstimate::None,
};

/// Dormand–Prince 5(4) (Dormand & Prince, J. Comp. Appl. Math. 6, 1980; "DOPRI5"), FSAL.
pub static DOPRI5: Tableau = Tableau {
    kind: StepperKind::Dopri5,
    estimator_order: 4,
    c: &[0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0],
    a: &[
        &[],
        &[1.0 / 5.0],
        &[3.0 / 40.0, 9.0 / 40.0],
        &[44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
        &[
            19372.0 / 6561.0,
            -25360.0 / 2187.0,
            64448.0 / 6561.0,
            -212.0 / 729.0,
        ],
        &[
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
        ],
    ],
    b: &[
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
    // b - b*, with b* = (5179/57600, 0, 7571/16695, 393/640, -92097/339200, 187/2100, 1/40).
    error: ErrorEstimate::Embedded(&[
        35.0 / 384.0 - 5179.0 / 57600.0,
        0.0,
        500.0 / 1113.0 - 7571.0 / 16695.0,
        125.0 / 192.0 - 393.0 / 640.0,
        -2187.0 / 6784.0 + 92097.0 / 339200.0,
        11.0 / 84.0 - 187.0 / 2100.0,
        -1.0 / 40.0,
    ]),
};

/// Dormand–Prince 8(5,3) as in Hairer's DOP853 (Hairer, Nørsett & Wanner, *Solving Ordinary
/// Differential Equations I*, 2nd ed., §II.10). 12 stages, FSAL error stage.
pub static DOP853: Tableau = Tableau {
    kind: StepperKind::Dop853,
    estimator_order: 7,
    c: &dop853::C,
    a: &[
        &dop853::A[0],
        &dop853::A[1],
        &dop853::A[2],
        &dop853::A[3],
        &dop853::A[4],
        &dop853::A[5],
        &dop853::A[6],
        &dop853::A[7],
        &dop853::A[8],
        &dop853::A[9],
        &dop853::A[10],
        &dop853::A[11],
    ],
    b: &dop853::B,
    error: ErrorEstimate::Dop853 {
        e5: &dop853::E5,
        e3: &dop853::E3,
    },
};

/// The continuous extension of DOP853 (Hairer, Nørsett & Wanner, *Solving ODEs I*, 2nd ed.,
/// §II.6 and the code DOP853's CONTD8): three more stages after an accepted step give a
/// 7th-order interpolant over the step,
///
/// ```text
/// y(t0 + s h) = y0 + s (F0 + (1-s) (F1 + s (F2 + (1-s) (F3 + s (F4 + (1-s) (F5 + s F6))))))
/// F0 = y1 - y0, F1 = h k0 - F0, F2 = 2 F0 - h (k12 + k0), F{3+r} = h Σ_j D[r][j] k_j,
/// ```
///
/// with k12 = f(t0 + h, y1) and k13..k15 the extra stages at `c_extra`.
pub struct DenseOutput {
    /// Nodes of the extra stages 13, 14, 15.
    pub c_extra: &'static [f64; 3],
    /// Their couplings over stages 0..16 (row r: stage 13 + r).
    pub a_extra: &'static [[f64; 16]; 3],
    /// The interpolant's rows F3..F6 over stages 0..16.
    pub d: &'static [[f64; 16]; 4],
}

/// DOP853's dense output.
pub static DOP853_DENSE: DenseOutput = DenseOutput {
    c_extra: &dop853::C_EXTRA,
    a_extra: &dop853::A_EXTRA,
    d: &dop853::D,
};

#[rustfmt::skip]
mod dop853 {
    // Dormand–Prince 8(5,3) coefficients (Hairer, Nørsett & Wanner, Solving ODEs I, 2nd ed., §II.10;
    // Dormand & Prince, J. Comp. Appl. Math. 6 (1980)), as f64. 12 stages; E5 and E3 give the
    // 5th- and 3rd-order error estimates combined as in Hairer's DOP853.
    pub(super) const C: [f64; 12] = [0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0];
    pub(super) const A: [[f64; 12]; 12] = [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.05260015195876773, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0197250569845379, 0.0591751709536137, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.02958758547680685, 0.0, 0.08876275643042054, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402, 0.008273789163814023, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671, 20.154067550477894, -43.48988418106996, 0.0, 0.0, 0.0, 0.0],
        [0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627, 0.0, 0.0, 0.0],
        [-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196, 0.0, 0.0],
        [2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636, 0.0],
    ];
    pub(super) const B: [f64; 12] = [0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259];
    pub(super) const E3: [f64; 13] = [-0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034, 0.02265179219836082, 0.0];
    pub(super) const E5: [f64; 13] = [0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502, 1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571, -0.022355307863886294, 0.0];
    // The dense output of DOP853 (Hairer's CONTD8; as in scipy's dop853_coefficients): the
    // three extra stages' nodes and couplings (over stages 0..12, stage 12 the FSAL
    // f(t + h, y1)), and the four rows D of the 7th-order interpolant's higher terms.
    pub(super) const C_EXTRA: [f64; 3] = [0.1, 0.2, 0.7777777777777778];
    pub(super) const A_EXTRA: [[f64; 16]; 3] = [
        [0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483, -0.2462390374708025, -0.12419142326381637, 0.15329179827876568, 0.00820105229563469, 0.007567897660545699, -0.008298, 0.0, 0.0, 0.0],
        [0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566, -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584, -0.00034046500868740456, 0.1413124436746325, 0.0, 0.0],
        [-0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599, 4.06898981839711, 0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145, 2.9475147891527724, -9.15095847217987, 0.0],
    ];
    pub(super) const D: [[f64; 16]; 4] = [
        [-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917, 2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883, 0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356, -4.436036387594894],
        [10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028, -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398, -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448, 35.81684148639408],
        [19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758, 527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838, 0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716, 11.99229113618279],
        [-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455, 357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623, 29.8402934266605, -43.53345659001114, 96.32455395918828, -39.17726167561544, -149.72683625798564],
    ];
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row sums of A equal c, and the weights sum to 1 (consistency), for every tableau.
    #[test]
    fn tableaus_are_consistent() {
        for t in [&RK4, &DOPRI5, &DOP853] {
            let sb: f64 = t.b.iter().sum();
            assert!((sb - 1.0).abs() < 1e-14, "{}: Σb = {sb}", t.kind);
            for (s, row) in t.a.iter().enumerate() {
                let sa: f64 = row.iter().sum();
                assert!(
                    (sa - t.c[s]).abs() < 1e-14,
                    "{} row {s}: Σa = {sa} vs c = {}",
                    t.kind,
                    t.c[s]
                );
            }
            if let ErrorEstimate::Embedded(e) = t.error {
                assert!(e.iter().sum::<f64>().abs() < 1e-14, "{}: Σe", t.kind);
            }
        }
    }

    /// The dense output's extra stages are consistent (row sums equal their nodes), and its
    /// rows D are orthogonal to a constant derivative (the F3..F6 terms vanish when every
    /// stage is the same, as for y' = const, where the interpolant is the straight line).
    #[test]
    fn dop853_dense_output_is_consistent() {
        let d = &DOP853_DENSE;
        for (r, row) in d.a_extra.iter().enumerate() {
            let sa: f64 = row.iter().sum();
            assert!(
                (sa - d.c_extra[r]).abs() < 1e-14,
                "extra row {r}: Σa = {sa}"
            );
        }
        for (r, row) in d.d.iter().enumerate() {
            let sd: f64 = row.iter().sum();
            assert!(sd.abs() < 1e-12, "D row {r}: Σd = {sd}");
        }
    }
}
