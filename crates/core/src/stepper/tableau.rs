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
}
